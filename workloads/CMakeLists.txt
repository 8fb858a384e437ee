# The frame (frame/), the lighting techniques (top level) and the effects (screen_space/, post/).
file(GLOB_RECURSE TESSERA_WORKLOAD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER TESSERA_WORKLOAD_SOURCES EXCLUDE REGEX "/volume/vdb_module\\.cpp$")
add_library(tessera_workloads OBJECT ${TESSERA_WORKLOAD_SOURCES})
target_link_libraries(tessera_workloads PUBLIC tessera_sim tessera_analysis nlohmann_json::nlohmann_json PRIVATE tessera_warnings)
# An object library: workloads register themselves from static initialisers, which a static archive would drop.
# The light loop's pre-test has SSE2 and AVX-512 versions that must give the same masks, and its BRDF
# must give the same radiance however the generic vectors are lowered: no FMA contraction there.
# -Wno-psabi: without AVX, GCC notes that 32-byte vector arguments pass differently; they never cross
# the file's boundary.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/lighting.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-Wno-psabi")
# OpenVDB grids in media files (workloads/volume/media.cpp): Debian's libopenvdb-dev ships its own
# FindOpenVDB.cmake. Without it, a media file naming a .vdb is bad input saying so. The reader is a module
# (vdb_module.cpp) that media.cpp loads with dlopen on first use, so no executable links libopenvdb: it was
# three quarters of every process's start-up (docs/fidelity.md).
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB /usr/lib/cmake/OpenVDB)
find_package(OpenVDB QUIET)
if(OpenVDB_FOUND)
  add_library(tessera_vdb MODULE ${CMAKE_CURRENT_SOURCE_DIR}/volume/vdb_module.cpp)
  target_link_libraries(tessera_vdb PRIVATE OpenVDB::openvdb glm::glm tessera_warnings)
  target_include_directories(tessera_vdb PRIVATE ${CMAKE_SOURCE_DIR})
  target_compile_definitions(tessera_workloads PUBLIC TESSERA_HAVE_OPENVDB=1)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/volume/media.cpp PROPERTIES
                              COMPILE_DEFINITIONS "TESSERA_VDB_MODULE=\"$<TARGET_FILE:tessera_vdb>\"")
  target_link_libraries(tessera_workloads PUBLIC ${CMAKE_DL_LIBS})
  # Whatever links the workloads can read .vdb media: the module is built with them.
  add_dependencies(tessera_workloads tessera_vdb)
else()
  message(STATUS "Tessera: OpenVDB not found; media files cannot use .vdb grids (install libopenvdb-dev)")
endif()
target_link_libraries(tessera_workloads PRIVATE tomlplusplus::tomlplusplus)
