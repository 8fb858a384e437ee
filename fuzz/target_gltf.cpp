// The `gltf` fuzz target (targets.h); one file per target so each libFuzzer executable links only its parser.
#include "targets.h"

#include <cstring>

#include "sim/common.h"
#include "sim/scene.h"

#include "common.h"

namespace tessera::fuzz {

bool gltf(const uint8_t* data, size_t size) {
  const bool glb = size >= 4 && std::memcmp(data, "glTF", 4) == 0;
  const std::string path = write_scratch(glb ? "input.glb" : "input.gltf", data, size);
  try {
    const Scene s = load_gltf(path);
    (void)s.evaluate(0.0f);  // the node tree, animations and bounds of what was accepted
    return true;
  } catch (const InputError& e) {
    note_refusal(e.what());
    return false;
  }
}

}  // namespace tessera::fuzz
