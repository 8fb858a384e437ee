// `tessera arch list` and `tessera arch show PRESET|FILE.toml`.
#pragma once
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace tessera {

struct ArchCommands {
  CLI::App* list = nullptr;
  CLI::App* show = nullptr;
  std::string show_what;
  std::vector<std::string> show_arch_set;  // --arch-set KEY=VALUE, as for `run`
  bool show_json = false;
};

// Adds the `arch` command with its two subcommands to `app`.
void add_arch_commands(CLI::App& app, ArchCommands& cmds);
// Runs whichever of them was parsed; returns false when neither was.
bool run_arch_commands(const ArchCommands& cmds, int& exit_code);

}  // namespace tessera
