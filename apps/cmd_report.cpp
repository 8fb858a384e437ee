#include "cmd_report.h"

#include <cstdio>

#include "analysis/html_report.h"

namespace tessera {

void add_report_commands(CLI::App& app, ReportArgs& r, SweepArgs& s) {
  r.cmd = app.add_subcommand("report", "one self-contained HTML report over run and sweep folders");
  r.cmd->add_option("dirs", r.dirs, "run folders (tessera run --out) or sweep folders (tessera sweep --out)")->required();
  r.cmd->add_option("--out", r.out, "the HTML file to write")->required();

  s.cmd = app.add_subcommand("sweep", "run every point of a TOML grid, locally in parallel or as a Slurm job array; "
                                      "writes sweep.csv and report.html");
  s.cmd->add_option("file", s.file, "sweep file (.toml: [run] flags, [grid] lists; see docs/report.md)")->required();
  s.cmd->add_option("--out", s.out, "output folder (points/NNNN/, sweep.csv, report.html); re-running resumes")->required();
  auto* jobs = s.cmd->add_option("--jobs", s.jobs, "points run at once (default: the cores)");
  auto* slurm = s.cmd->add_flag("--slurm", s.slurm, "submit the points as a Slurm job array (sbatch --array) and the "
                                                    "merge as a job that depends on it");
  s.cmd->add_option("--partition", s.partition, "Slurm partition (with --slurm)")->needs(slurm);
  jobs->excludes(slurm);
  s.cmd->add_option("--outputs", s.outputs,
                    "what each point's run writes: minimal (stats.json, config.json, frame images) or default (also "
                    "targets/, counters/, overdraw.png, per-architecture pictures)");
  s.cmd->add_option("--point", s.point, "internal: run point N only (what each array task does)");
  s.cmd->add_flag("--merge", s.merge, "internal: merge the finished points into sweep.csv and report.html");
}

int cmd_report(const ReportArgs& a) {
  write_html_report(a.dirs, a.out);
  std::printf("tessera: report of %zu folder(s) written to %s\n", a.dirs.size(), a.out.c_str());
  return 0;
}

}  // namespace tessera
