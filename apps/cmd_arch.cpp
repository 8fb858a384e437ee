#include "cmd_arch.h"

#include <cstdio>
#include <variant>

#include "arch/config.h"

namespace tessera {

void add_arch_commands(CLI::App& app, ArchCommands& c) {
  CLI::App* arch = app.add_subcommand("arch", "architecture presets");
  arch->require_subcommand(1);
  c.list = arch->add_subcommand("list", "list the built-in architecture presets");
  c.show = arch->add_subcommand("show", "print a preset's or file's resolved parameters with units and docs");
  c.show->add_option("what", c.show_what, "preset name or .toml file")->required();
  c.show->add_flag("--json", c.show_json, "print JSON (as written to config.json)");
}

bool run_arch_commands(const ArchCommands& c, int& exit_code) {
  if (c.list && *c.list) {
    for (const PresetInfo& p : arch_presets())
      std::printf("%-18s %s%s\n", p.name.c_str(), p.abstract ? "(base) " : "", p.description.c_str());
    exit_code = 0;
    return true;
  }
  if (c.show && *c.show) {
    const ArchConfig a = load_arch(c.show_what);
    if (c.show_json) {
      std::printf("%s\n", a.to_json().dump(2).c_str());
      exit_code = 0;
      return true;
    }
    std::printf("%s: %s\n", a.name.c_str(), a.description.c_str());
    std::string chain;
    for (const auto& s : a.chain) chain += (chain.empty() ? "" : " <- ") + s;
    std::printf("sources: %s\n\n", chain.c_str());
    for (const ParamSpec& p : arch_params()) {
      std::string v;
      std::visit(
          [&](const auto& x) {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_same_v<T, std::string>) v = x;
            else if constexpr (std::is_same_v<T, bool>) v = x ? "true" : "false";
            else if constexpr (std::is_same_v<T, double>) {
              char b[64];
              std::snprintf(b, sizeof b, "%g", x);
              v = b;
            } else v = std::to_string(x);
          },
          a.values.at(p.key));
      const std::string& by = a.set_by.at(p.key);
      std::printf("%-36s %-12s %-16s %s%s\n", p.key.c_str(), v.c_str(), p.unit.c_str(), p.doc.c_str(),
                  by == "default" ? "" : ("  [" + by + "]").c_str());
    }
    exit_code = 0;
    return true;
  }
  return false;
}

}  // namespace tessera
