#include "arch.h"

#include <algorithm>

#include "sim/common.h"

namespace tessera {

const std::vector<std::string>& arch_preset_names() {
  static const std::vector<std::string> names = {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"};
  return names;
}

void check_arch_name(const std::string& name) {
  const auto& n = arch_preset_names();
  if (std::find(n.begin(), n.end(), name) != n.end()) return;
  std::string known;
  for (const auto& k : n) known += (known.empty() ? "" : ", ") + k;
  throw InputError("--arch: unknown architecture '" + name + "' (known: " + known + ")");
}

}  // namespace tessera
