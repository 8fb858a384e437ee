#include "targets.h"

namespace tessera::fuzz {

const std::vector<Target>& targets() {
  static const std::vector<Target> t = {{"gltf", &gltf},   {"arch_toml", &arch_toml}, {"media_toml", &media_toml},
                                        {"cube_lut", &cube_lut}, {"trace", &trace}, {"tsev", &tsev}};
  return t;
}

}  // namespace tessera::fuzz
