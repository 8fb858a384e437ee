// One libFuzzer executable per target: TESSERA_FUZZ_TARGET names the function (fuzz/CMakeLists.txt).
#include "targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  tessera::fuzz::TESSERA_FUZZ_TARGET(data, size);
  return 0;
}
