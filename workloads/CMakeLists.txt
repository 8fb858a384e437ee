file(GLOB TESSERA_WORKLOAD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(tessera_workloads OBJECT ${TESSERA_WORKLOAD_SOURCES})
target_link_libraries(tessera_workloads PUBLIC tessera_sim PRIVATE tessera_warnings)
# An object library: workloads register themselves from static initialisers, which a static archive would drop.
