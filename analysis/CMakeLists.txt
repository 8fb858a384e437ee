file(GLOB TESSERA_ANALYSIS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/ground_truth/*.cpp)
find_package(ZLIB REQUIRED)  # write_png
list(FILTER TESSERA_ANALYSIS_SOURCES EXCLUDE REGEX "/exr_module\\.cpp$")
add_library(tessera_analysis STATIC ${TESSERA_ANALYSIS_SOURCES})
target_link_libraries(tessera_analysis PUBLIC tessera_sim nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS} PRIVATE tessera_warnings stb::stb ZLIB::ZLIB)
# EXR files through a module (exr_module.cpp) that image_io.cpp loads with dlopen on the first one, so no
# executable links OpenEXR (about 3 ms of every process's start-up; a recost writes no EXR).
add_library(tessera_exr MODULE ${CMAKE_CURRENT_SOURCE_DIR}/exr_module.cpp)
target_link_libraries(tessera_exr PRIVATE OpenEXR::OpenEXR tessera_warnings)
target_include_directories(tessera_exr PRIVATE ${CMAKE_SOURCE_DIR})
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/image_io.cpp PROPERTIES
                            COMPILE_DEFINITIONS "TESSERA_EXR_MODULE=\"$<TARGET_FILE:tessera_exr>\"")
add_dependencies(tessera_analysis tessera_exr)
# Embree's headers only: ground_truth/embree_on_use.cpp loads the library when rays are first traced, so
# no executable maps it at start-up (a recost never traces a ray).
target_include_directories(tessera_analysis PRIVATE $<TARGET_PROPERTY:embree,INTERFACE_INCLUDE_DIRECTORIES>)
target_compile_definitions(tessera_analysis PRIVATE $<TARGET_PROPERTY:embree,INTERFACE_COMPILE_DEFINITIONS>)
# Metrics: no FMA contraction, so figures are the same with or without FMA hardware and SSIM of identical
# images is exactly 1.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/metrics.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
