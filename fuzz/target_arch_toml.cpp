// The `arch_toml` fuzz target (targets.h); one file per target so each libFuzzer executable links only its parser.
#include "targets.h"

#include "arch/config.h"
#include "sim/common.h"

#include "common.h"

namespace tessera::fuzz {

bool arch_toml(const uint8_t* data, size_t size) {
  try {
    (void)load_arch_text(text_of(data, size), "fuzz.toml");
    return true;
  } catch (const InputError& e) {
    note_refusal(e.what());
    return false;
  }
}

}  // namespace tessera::fuzz
