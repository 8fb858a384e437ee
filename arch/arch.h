// Entry points the command line uses before the architecture models exist: checking an --arch value.
#pragma once
#include <string>

#include "config.h"

namespace tessera {

// Throws InputError (naming the value, file and line) unless `name` is a built-in preset or a valid .toml file.
inline void check_arch_name(const std::string& name) { (void)load_arch(name); }

}  // namespace tessera
