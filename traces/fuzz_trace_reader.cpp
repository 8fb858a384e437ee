// libFuzzer target: any byte string given to the trace reader and validator must end in a TraceError
// (or success), never a crash, hang or sanitizer report. Built only with -DTESSERA_FUZZ=ON and clang.
#include <cstdio>

#include "traces/trace.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  // fmemopen needs a writable buffer; the reader only reads it.
  std::vector<uint8_t> copy(data, data + size);
  std::FILE* f = fmemopen(copy.data(), copy.size(), "rb");
  if (!f) return 0;
  try {
    tessera::trace::TraceReader reader(f, "fuzz.tstrace", true);
    tessera::trace::validate(reader, true);
  } catch (const tessera::InputError&) {
    // Expected for nearly every input: reported in one line.
  }
  return 0;
}
