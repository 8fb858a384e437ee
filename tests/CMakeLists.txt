# One executable per test file, so a part can be built and run on its own (e.g. --target test_formats).
file(GLOB TESSERA_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
include(GoogleTest)
foreach(src ${TESSERA_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/test_support.h)
  target_link_libraries(${name} PRIVATE tessera_traces tessera_workloads tessera_analysis tessera_arch tessera_sim
                        GTest::gtest_main nlohmann_json::nlohmann_json tessera_warnings)
  target_compile_definitions(${name} PRIVATE
    TESSERA_SCENES_DIR="${TESSERA_SCENES_DIR}"
    TESSERA_BINARY="$<TARGET_FILE:tessera>"
    TESSERA_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
    TESSERA_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  if(TARGET glref)
    target_compile_definitions(${name} PRIVATE TESSERA_GLREF_BINARY="$<TARGET_FILE:glref>")
    add_dependencies(${name} glref)
  else()
    target_compile_definitions(${name} PRIVATE TESSERA_GLREF_BINARY="")
  endif()
  add_dependencies(${name} tessera)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()
if(NOT EXISTS "${TESSERA_SCENES_DIR}")
  message(STATUS "Tessera: scene folder ${TESSERA_SCENES_DIR} not found; tests on real scenes will be skipped")
endif()
