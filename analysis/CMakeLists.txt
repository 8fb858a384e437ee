file(GLOB TESSERA_ANALYSIS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/ground_truth/*.cpp)
find_package(ZLIB REQUIRED)  # write_png
add_library(tessera_analysis STATIC ${TESSERA_ANALYSIS_SOURCES})
target_link_libraries(tessera_analysis PUBLIC tessera_sim nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS} PRIVATE tessera_warnings OpenEXR::OpenEXR stb::stb ZLIB::ZLIB)
# Embree's headers only: ground_truth/embree_on_use.cpp loads the library when rays are first traced, so
# no executable maps it at start-up (a recost never traces a ray).
target_include_directories(tessera_analysis PRIVATE $<TARGET_PROPERTY:embree,INTERFACE_INCLUDE_DIRECTORIES>)
target_compile_definitions(tessera_analysis PRIVATE $<TARGET_PROPERTY:embree,INTERFACE_COMPILE_DEFINITIONS>)
# Metrics: no FMA contraction, so figures are the same with or without FMA hardware and SSIM of identical
# images is exactly 1.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/metrics.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
