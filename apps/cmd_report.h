// `tessera report DIR [DIR...] --out FILE.html` and `tessera sweep FILE.toml --out DIR [--jobs N | --slurm
// [--partition P]]` (docs/report.md).
#pragma once
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace tessera {

struct ReportArgs {
  CLI::App* cmd = nullptr;
  std::vector<std::string> dirs;
  std::string out;
};

struct SweepArgs {
  CLI::App* cmd = nullptr;
  std::string file, out, partition;
  int jobs = 0;      // 0: the cores
  bool slurm = false;
  int point = -1;    // internal: run this one point (a Slurm array task)
  bool merge = false;  // internal: write sweep.csv and report.html from the finished points (the merge job)
  std::string outputs = "default";  // --outputs minimal|default, given to every point's `tessera run`
};

void add_report_commands(CLI::App& app, ReportArgs& report, SweepArgs& sweep);
int cmd_report(const ReportArgs& a);
int cmd_sweep(const SweepArgs& a);

}  // namespace tessera
