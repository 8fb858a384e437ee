cmake_minimum_required(VERSION 3.25)
project(tessera VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# Real third-party glTF scenes used by tests and benchmarks; tests that need them skip visibly when absent.
set(TESSERA_SCENES_DIR "${CMAKE_SOURCE_DIR}/../shared/scenes" CACHE PATH "Folder of third-party glTF test scenes")
# The independent llvmpipe reference rasterizer, built beside Tessera when its source and GL/EGL are present.
set(TESSERA_GLREF_DIR "${CMAKE_SOURCE_DIR}/../shared/tools/glref" CACHE PATH "Source folder of the glref reference rasterizer")

# The hot paths are written for SIMD; x86-64-v3 (AVX2+FMA) when the build machine has it.
set(_tessera_default_march "")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND EXISTS /proc/cpuinfo)
  file(READ /proc/cpuinfo _cpuinfo)
  if(_cpuinfo MATCHES "avx2" AND _cpuinfo MATCHES " fma")
    set(_tessera_default_march "x86-64-v3")
  endif()
endif()
set(TESSERA_MARCH "${_tessera_default_march}" CACHE STRING "Value for -march (empty: compiler default)")

find_package(glm REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(embree 3 REQUIRED)
find_package(TBB REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
# stb ships no CMake package in Debian; its headers and library are found directly.
find_path(STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)
find_library(STB_LIBRARY stb REQUIRED)
add_library(stb::stb UNKNOWN IMPORTED)
set_target_properties(stb::stb PROPERTIES IMPORTED_LOCATION "${STB_LIBRARY}" INTERFACE_INCLUDE_DIRECTORIES "${STB_INCLUDE_DIR}")

# ASan + UBSan build for .ci/run's second leg (docs/robustness.md): its own build folder, -O1 -g, only the
# tests labelled `sanitize`; TESSERA_SANITIZED lets bit-identity tests against optimised output skip.
option(TESSERA_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer (tests labelled sanitize only)" OFF)
if(TESSERA_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -O1 -g)
  # The CI leg (GCC): -g1, line tables for the reports' stack traces without the full debug information,
  # which costs compile and link time there. The fuzz build (clang) keeps -g.
  if(NOT TESSERA_FUZZ)
    add_compile_options(-g1)
  endif()
  add_link_options(-fsanitize=address,undefined)
  add_compile_definitions(TESSERA_SANITIZED=1)
endif()
# libFuzzer executables (fuzz/): clang only, every library instrumented for coverage.
option(TESSERA_FUZZ "Build the libFuzzer executables in fuzz/ (clang; scripts/setup.sh --fuzz)" OFF)
if(TESSERA_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

add_library(tessera_warnings INTERFACE)
# -fno-math-errno lets sqrt vectorize; Tessera never reads errno.
target_compile_options(tessera_warnings INTERFACE -Wall -Wextra -fno-math-errno)
if(TESSERA_MARCH)
  target_compile_options(tessera_warnings INTERFACE -march=${TESSERA_MARCH})
endif()

add_subdirectory(sim)
add_subdirectory(arch)
add_subdirectory(analysis)
add_subdirectory(workloads)
add_subdirectory(traces)
add_subdirectory(spirv)
add_subdirectory(capture)
add_subdirectory(apps)

# glref needs OpenGL/EGL (Mesa llvmpipe); without them the tests that compare against it skip visibly.
find_package(OpenGL COMPONENTS OpenGL EGL QUIET)
if(EXISTS "${TESSERA_GLREF_DIR}/CMakeLists.txt" AND OpenGL_OpenGL_FOUND AND OpenGL_EGL_FOUND AND NOT TESSERA_SANITIZE)
  add_subdirectory("${TESSERA_GLREF_DIR}" "${CMAKE_BINARY_DIR}/glref")
else()
  message(STATUS "Tessera: glref not built (source or OpenGL/EGL missing); comparisons against llvmpipe will be skipped")
endif()

enable_testing()
add_subdirectory(tests)
if(NOT TESSERA_SANITIZE)
  add_subdirectory(bench)
endif()
add_subdirectory(fuzz)
