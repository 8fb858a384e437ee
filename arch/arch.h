// Architecture models cost what the functional pipeline reports (see sim/device.h PipelineObserver).
// The models and their TOML presets arrive with the architecture issue; until then a run records the
// preset name it was asked for and no architecture counters.
#pragma once
#include <string>
#include <vector>

namespace tessera {

// Preset names accepted by --arch.
const std::vector<std::string>& arch_preset_names();
// Throws InputError naming the value and the known presets when `name` is not one of them.
void check_arch_name(const std::string& name);

}  // namespace tessera
