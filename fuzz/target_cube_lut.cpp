// The `cube_lut` fuzz target (targets.h); one file per target so each libFuzzer executable links only its parser.
#include "targets.h"

#include "sim/common.h"
#include "workloads/post/cube_lut.h"

#include "common.h"

namespace tessera::fuzz {

bool cube_lut(const uint8_t* data, size_t size) {
  try {
    (void)parse_cube_lut(text_of(data, size), "fuzz.cube");
    return true;
  } catch (const InputError& e) {
    note_refusal(e.what());
    return false;
  }
}

}  // namespace tessera::fuzz
