// The built-in presets: arch/presets/*.toml embedded at configure time, so the binary needs no data files.
#pragma once
#include <cstddef>

namespace tessera {

struct EmbeddedPreset {
  const char* name;  // file stem
  const char* toml;
};
extern const EmbeddedPreset kEmbeddedPresets[];
extern const size_t kEmbeddedPresetCount;

}  // namespace tessera
