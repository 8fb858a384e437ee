// The `trace` fuzz target (targets.h); one file per target so each libFuzzer executable links only its parser.
#include "targets.h"

#include <cstdio>

#include "sim/common.h"
#include "traces/trace.h"

#include "common.h"

namespace tessera::fuzz {

bool trace(const uint8_t* data, size_t size) {
  // fmemopen needs a non-empty buffer; an empty file is refused by the reader like any short one.
  static const uint8_t kEmpty = 0;
  std::FILE* f = fmemopen(const_cast<uint8_t*>(size ? data : &kEmpty), size ? size : 1, "rb");
  if (!f) return false;
  try {
    trace::TraceReader reader(f, "fuzz.tstrace", true);
    (void)trace::validate(reader, true);
    return true;
  } catch (const InputError& e) {
    note_refusal(e.what());
    return false;
  }
}

}  // namespace tessera::fuzz
