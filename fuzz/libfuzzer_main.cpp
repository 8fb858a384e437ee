// One libFuzzer executable per target: TESSERA_FUZZ_TARGET names the function (fuzz/CMakeLists.txt).
// With TESSERA_FUZZ_PRINT set, each input's outcome is printed after libFuzzer's "Running: FILE" line,
// which is how minimised corpora are named valid_* / bad_* (docs/robustness.md, "Fuzzing").
#include <cstdio>
#include <cstdlib>

#include "targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool print = std::getenv("TESSERA_FUZZ_PRINT") != nullptr;
  const bool parsed = tessera::fuzz::TESSERA_FUZZ_TARGET(data, size);
  if (print) std::fprintf(stderr, "tessera_fuzz: %s\n", parsed ? "parsed" : "refused");
  return 0;
}
