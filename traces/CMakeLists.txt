# Trace recorder, file format, reader, validator and replayer (all driven by commands.inc).
find_package(ZLIB REQUIRED)
add_library(tessera_traces STATIC trace.cpp codec.cpp events.cpp)
target_link_libraries(tessera_traces PUBLIC tessera_sim nlohmann_json::nlohmann_json PRIVATE ZLIB::ZLIB TBB::tbb tessera_warnings)

# libFuzzer target for the reader and validator: only with -DTESSERA_FUZZ=ON and clang, never in CI.
option(TESSERA_FUZZ "Build the libFuzzer target fuzz_trace_reader (needs clang)" OFF)
if(TESSERA_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TESSERA_FUZZ needs CMAKE_CXX_COMPILER=clang++")
  endif()
  target_compile_definitions(tessera_traces PRIVATE TESSERA_FUZZ_SKIP_CHECKSUMS)
  add_executable(fuzz_trace_reader fuzz_trace_reader.cpp)
  target_compile_options(fuzz_trace_reader PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_trace_reader PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_trace_reader PRIVATE tessera_traces tessera_workloads tessera_sim tessera_warnings)
endif()
