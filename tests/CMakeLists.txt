# One executable per test file, so a part can be built and run on its own (e.g. --target test_formats).
file(GLOB TESSERA_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
include(GoogleTest)
# The sanitizer leg's subset (label `sanitize`): every parser (glTF, arch TOML, media TOML, .cube, traces,
# images, fuzz corpora), the pipeline and the models, at the tests' small sizes. The TESSERA_SANITIZE build
# compiles only these.
set(TESSERA_SANITIZE_TESTS test_scene test_arch_config test_arch_config_sets test_arch_params test_traces
    test_image_io test_fuzz_corpus test_formats test_raster test_device test_graph test_sampler test_compute_pass
    test_frame test_arch_models test_arch_caches test_tiling test_compute_cost test_post test_volume test_cli)
foreach(src ${TESSERA_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  list(FIND TESSERA_SANITIZE_TESTS ${name} _sanitize_index)
  if(TESSERA_SANITIZE AND _sanitize_index EQUAL -1)
    continue()
  endif()
  add_executable(${name} ${src} ${CMAKE_CURRENT_SOURCE_DIR}/test_support.h)
  target_link_libraries(${name} PRIVATE tessera_traces tessera_workloads tessera_analysis tessera_arch tessera_sim
                        GTest::gtest_main nlohmann_json::nlohmann_json tessera_warnings)
  target_compile_definitions(${name} PRIVATE
    TESSERA_SCENES_DIR="${TESSERA_SCENES_DIR}"
    TESSERA_BINARY="$<TARGET_FILE:tessera>"
    TESSERA_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
    TESSERA_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  if(name STREQUAL "test_fuzz_corpus")
    target_link_libraries(${name} PRIVATE tessera_fuzz_targets)
    target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/fuzz)
  endif()
  if(TARGET glref)
    target_compile_definitions(${name} PRIVATE TESSERA_GLREF_BINARY="$<TARGET_FILE:glref>")
    add_dependencies(${name} glref)
  else()
    target_compile_definitions(${name} PRIVATE TESSERA_GLREF_BINARY="")
  endif()
  add_dependencies(${name} tessera)
  if(_sanitize_index EQUAL -1)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS sanitize)
  endif()
endforeach()
if(NOT EXISTS "${TESSERA_SCENES_DIR}")
  message(STATUS "Tessera: scene folder ${TESSERA_SCENES_DIR} not found; tests on real scenes will be skipped")
endif()
