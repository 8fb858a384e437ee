# One executable per test file, so a part can be built and run on its own (e.g. --target test_formats).
file(GLOB TESSERA_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
include(GoogleTest)
# The sanitizer leg's subset (label `sanitize`): every parser (glTF, arch TOML, media TOML, .cube, traces,
# images, fuzz corpora), the pipeline and the models, at the tests' small sizes. The TESSERA_SANITIZE build
# compiles only these.
set(TESSERA_SANITIZE_TESTS test_scene test_arch_config test_arch_config_sets test_arch_params test_traces
    test_image_io test_fuzz_corpus test_formats test_raster test_device test_graph test_sampler test_compute_pass
    test_frame test_arch_models test_arch_caches test_tiling test_compute_cost test_post test_volume test_cli
    test_recost test_sampling test_arch_binning test_arch_validation test_spirv)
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
# What the sanitizer leg builds (`cmake --build build-sanitize --target tessera_sanitize_tests`, .ci/run):
# the labelled tests and the tessera binary they run, not the capture layer, glref or the benchmarks.
if(TESSERA_SANITIZE)
  add_custom_target(tessera_sanitize_tests)
  add_dependencies(tessera_sanitize_tests ${TESSERA_SANITIZE_TESTS} tessera)
endif()
# test_volume writes .vdb files with OpenVDB itself (the executables load it only as a module).
if(TARGET test_volume)
  list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB /usr/lib/cmake/OpenVDB)
  find_package(OpenVDB QUIET)
  if(OpenVDB_FOUND)
    target_link_libraries(test_volume PRIVATE OpenVDB::openvdb)
  endif()
endif()
if(NOT EXISTS "${TESSERA_SCENES_DIR}")
  message(STATUS "Tessera: scene folder ${TESSERA_SCENES_DIR} not found; tests on real scenes will be skipped")
endif()

# SPIR-V: the interpreter's tests run GLSL compiled by glslang at build time; the capture tests run
# vkcube under Xvfb on lavapipe with the layer (both skip visibly without their tools).
find_program(TESSERA_GLSLANG glslangValidator)
set(_spirv_dir "${CMAKE_CURRENT_BINARY_DIR}/spirv")
set(_spirv_outputs "")
if(TESSERA_GLSLANG)
  foreach(_shader basic.vert quad.frag gather.frag group.comp counter.frag words.comp stores.comp load.frag vload.vert vcount.vert)
    add_custom_command(OUTPUT "${_spirv_dir}/${_shader}.spv"
                       COMMAND ${CMAKE_COMMAND} -E make_directory "${_spirv_dir}"
                       COMMAND ${TESSERA_GLSLANG} -V -o "${_spirv_dir}/${_shader}.spv" "${CMAKE_CURRENT_SOURCE_DIR}/spirv/${_shader}" > /dev/null
                       DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/spirv/${_shader}" VERBATIM)
    list(APPEND _spirv_outputs "${_spirv_dir}/${_shader}.spv")
  endforeach()
  add_custom_target(tessera_test_spirv DEPENDS ${_spirv_outputs})
  add_dependencies(test_spirv tessera_test_spirv)
endif()
target_compile_definitions(test_spirv PRIVATE TESSERA_SPIRV_TEST_DIR="${_spirv_dir}")
if(TARGET tessera_spirv)
  target_link_libraries(test_spirv PRIVATE tessera_spirv)
  target_compile_definitions(test_spirv PRIVATE TESSERA_HAVE_SPIRV)
endif()
# The capture tests (lavapipe, Xvfb) stay out of the sanitizer leg, which builds only its subset.
if(NOT TARGET test_vulkan_capture)
  return()
endif()
if(TARGET VkLayer_tessera_capture)
  add_dependencies(test_vulkan_capture VkLayer_tessera_capture)
  target_compile_definitions(test_vulkan_capture PRIVATE TESSERA_CAPTURE_LAYER_DIR="$<TARGET_FILE_DIR:VkLayer_tessera_capture>")
else()
  target_compile_definitions(test_vulkan_capture PRIVATE TESSERA_CAPTURE_LAYER_DIR="")
endif()

# The offscreen Vulkan test application (no window; its frame is its one submission).
if(TARGET VkLayer_tessera_capture AND TESSERA_GLSLANG)
  find_package(Vulkan QUIET)
  if(TARGET Vulkan::Vulkan)
    foreach(_shader flat.vert flat.frag particles.comp pulled.vert pulled.frag gbuffer.vert gbuffer.frag light.vert light.frag formats.vert
                    state.vert state.frag show.vert show.frag)
      add_custom_command(OUTPUT "${_spirv_dir}/${_shader}.spv"
                         COMMAND ${CMAKE_COMMAND} -E make_directory "${_spirv_dir}"
                         COMMAND ${TESSERA_GLSLANG} -V -o "${_spirv_dir}/${_shader}.spv" "${CMAKE_CURRENT_SOURCE_DIR}/vulkan_apps/${_shader}" > /dev/null
                         DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/vulkan_apps/${_shader}" VERBATIM)
    endforeach()
    add_executable(tessera_vk_offscreen vulkan_apps/offscreen.cpp "${_spirv_dir}/flat.vert.spv" "${_spirv_dir}/flat.frag.spv")
    target_link_libraries(tessera_vk_offscreen PRIVATE Vulkan::Vulkan)
    add_dependencies(test_vulkan_capture tessera_vk_offscreen)
    target_compile_definitions(test_vulkan_capture PRIVATE TESSERA_VK_OFFSCREEN="$<TARGET_FILE:tessera_vk_offscreen>" TESSERA_SPIRV_TEST_DIR="${_spirv_dir}")
    # The compute -> storage buffer -> draw and the two-subpass deferred applications.
    set(_passes_spv "")
    foreach(_shader particles.comp pulled.vert pulled.frag gbuffer.vert gbuffer.frag light.vert light.frag formats.vert
                    state.vert state.frag show.vert show.frag)
      list(APPEND _passes_spv "${_spirv_dir}/${_shader}.spv")
    endforeach()
    add_executable(tessera_vk_passes vulkan_apps/passes.cpp ${_passes_spv})
    target_link_libraries(tessera_vk_passes PRIVATE Vulkan::Vulkan)
    add_dependencies(test_vulkan_capture tessera_vk_passes)
    target_compile_definitions(test_vulkan_capture PRIVATE TESSERA_VK_PASSES="$<TARGET_FILE:tessera_vk_passes>")
  endif()
endif()
