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
  c.show->add_option("--arch-set", c.show_arch_set, "override a parameter KEY=VALUE (repeatable), as `run --arch-set` does");
}

bool run_arch_commands(const ArchCommands& c, int& exit_code) {
  if (c.list && *c.list) {
    for (const PresetInfo& p : arch_presets())
      std::printf("%-18s %s%s\n", p.name.c_str(), p.abstract ? "(base) " : "", p.description.c_str());
    exit_code = 0;
    return true;
  }
  if (c.show && *c.show) {
    const std::vector<ArchSet> sets = parse_arch_sets(c.show_arch_set);
    ArchConfig a = load_arch(c.show_what);
    apply_arch_sets(a, sets);
    if (c.show_json) {
      std::printf("%s\n", a.to_json().dump(2).c_str());
      exit_code = 0;
      return true;
    }
    std::printf("%s: %s\n", a.name.c_str(), a.description.c_str());
    std::string chain;
    for (const auto& s : a.chain) chain += (chain.empty() ? "" : " <- ") + s;
    std::printf("sources: %s\n", chain.c_str());
    // "read by": the model kinds that read a parameter; on another kind it is accepted and does nothing.
    std::printf("model.kind %s: parameters marked (unused) are not read by this kind\n\n", a.s("model.kind").c_str());
    std::printf("%-36s %-12s %-16s %-10s %s\n", "parameter", "value", "unit", "read by", "doc  [set by]");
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
      const bool unused = !(p.kinds & kind_bit(a.s("model.kind")));
      std::string doc = p.doc;
      if (!p.deprecated.empty()) doc = "(deprecated: use " + p.deprecated + ") " + doc;
      if (unused) doc = "(unused) " + doc;
      std::printf("%-36s %-12s %-16s %-10s %s%s\n", p.key.c_str(), v.c_str(), p.unit.c_str(), kinds_string(p.kinds).c_str(),
                  doc.c_str(), by == "default" ? "" : ("  [" + by + "]").c_str());
    }
    for (const UnusedParam& u : a.unused)
      std::printf("unused: %s=%s (%s; read by %s only)\n", u.key.c_str(), u.value.c_str(), u.set_by.c_str(),
                  kinds_string(find_param(u.key)->kinds).c_str());
    exit_code = 0;
    return true;
  }
  return false;
}

}  // namespace tessera
