// The `media_toml` fuzz target (targets.h); one file per target so each libFuzzer executable links only its parser.
#include "targets.h"

#include "sim/common.h"
#include "workloads/volume/media.h"

#include "common.h"

namespace tessera::fuzz {

bool media_toml(const uint8_t* data, size_t size) {
  try {
    (void)parse_media_text(text_of(data, size), "fuzz.toml", scratch_dir());
    return true;
  } catch (const InputError& e) {
    note_refusal(e.what());
    return false;
  }
}

}  // namespace tessera::fuzz
