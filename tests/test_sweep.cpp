// `tessera sweep`: strict sweep files (exit code 2 naming file and key), the grid's points run in
// parallel, sweep.csv's columns (contract) and values against each point's stats.json, resuming (only a
// deleted point runs again), and the same sweep on a real single-node Slurm (tests/slurm/slurm_sweep.sh).
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <map>
#include <thread>

#include "analysis/html_report.h"
#include "tests/report_test_support.h"

using namespace tessera;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const char* kSweep = R"([run]
width = 48
height = 32
camera = 0
arch = ["desktop-imr", "mali-g710-like"]

[grid]
"arch.tile.buffer_bytes" = [8192, 32768]
"set.msaa" = [1, 4]
)";

void write(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

std::map<std::string, size_t> columns(const std::vector<std::string>& header) {
  std::map<std::string, size_t> c;
  for (size_t i = 0; i < header.size(); ++i) c[header[i]] = i;
  return c;
}

TEST(Sweep, RunsEveryPointWritesTheCsvAndResumes) {
  const std::string dir = test::fresh_dir("sweep");
  write(dir + "/s.toml", kSweep);
  auto r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out", "--jobs", "2"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("4 point(s): 4 to run, 0 already finished"), std::string::npos) << r.out;
  EXPECT_TRUE(r.err.empty()) << "nothing on a pipe: " << r.err;
  const auto rows = read_csv(dir + "/out/sweep.csv");
  ASSERT_FALSE(rows.empty());
  const std::vector<std::string> lead(rows[0].begin(), rows[0].begin() + 5);
  EXPECT_EQ(lead, (std::vector<std::string>{"point", "arch.tile.buffer_bytes", "set.msaa", "arch", "pass"}));
  auto col = columns(rows[0]);
  for (const char* c : {"cycles", "time_ms", "bottleneck", "dram_read_bytes", "dram_bytes.texture", "onchip.tile_width",
                        "energy_pj.dram", "fragments_shaded", "overdraw"})
    EXPECT_TRUE(col.count(c)) << c;
  for (const auto& [k, i] : col) EXPECT_NE(k.rfind("host_", 0), 0u) << "wall-clock times are not figures: " << k;
  // Rows: per point (first grid key slowest), per architecture, its passes then the frame.
  size_t row = 1;
  const std::string values[4][2] = {{"8192", "1"}, {"8192", "4"}, {"32768", "1"}, {"32768", "4"}};
  for (int p = 0; p < 4; ++p) {
    char pd[32];
    std::snprintf(pd, sizeof pd, "/out/points/%04d", p);
    ASSERT_TRUE(fs::exists(dir + pd + "/done"));
    for (const std::string arch : {"desktop-imr", "mali-g710-like"}) {
      const json st = test::read_json(dir + pd + "/run/" + arch + "/stats.json");
      const json cfg = test::read_json(dir + pd + "/run/" + arch + "/config.json");
      std::vector<json> expect(st["passes"].begin(), st["passes"].end());
      expect.push_back(st["frame"]);
      for (size_t i = 0; i < expect.size(); ++i, ++row) {
        ASSERT_LT(row, rows.size());
        const auto& f = rows[row];
        ASSERT_EQ(f.size(), rows[0].size()) << "row " << row;
        EXPECT_EQ(f[0], std::to_string(p));
        EXPECT_EQ(f[1], values[p][0]);
        EXPECT_EQ(f[2], values[p][1]);
        EXPECT_EQ(f[3], arch);
        EXPECT_EQ(f[4], i + 1 < expect.size() ? expect[i]["name"].get<std::string>() : std::string("frame"));
        EXPECT_EQ(f[col["cycles"]], expect[i]["cycles"].dump());
        EXPECT_EQ(f[col["time_ms"]], expect[i]["time_ms"].dump());
        EXPECT_EQ(f[col["dram_bytes.texture"]], expect[i]["dram_bytes"]["texture"].dump());
        EXPECT_EQ(f[col["bottleneck"]], expect[i]["bottleneck"].get<std::string>());
      }
      // The grid reached the run: the tile buffer in the config.
      // (an IMR reads no tile parameter: the value is recorded under "unused")
      if (arch == "mali-g710-like") {
        const json& tb = cfg["arch"]["parameters"]["tile.buffer_bytes"];
        EXPECT_EQ(tb["value"].get<int64_t>(), std::stoll(values[p][0]));
        EXPECT_EQ(tb["set_by"], "--arch-set");
      } else {
        ASSERT_EQ(cfg["arch"]["unused"].size(), 1u);
        EXPECT_EQ(cfg["arch"]["unused"][0]["key"], "tile.buffer_bytes");
        EXPECT_EQ(cfg["arch"]["unused"][0]["value"], values[p][0]);
      }
    }
  }
  EXPECT_EQ(row, rows.size());
  EXPECT_TRUE(fs::exists(dir + "/out/report.html"));
  EXPECT_NE(test::slurp(dir + "/out/report.html").find("time_ms vs arch.tile.buffer_bytes"), std::string::npos);
  const std::string csv = test::slurp(dir + "/out/sweep.csv");

  // Resume: delete one point; only it runs again, the others' files stay untouched.
  std::map<int, fs::file_time_type> done_times;
  for (int p : {0, 1, 3}) {
    char pd[32];
    std::snprintf(pd, sizeof pd, "/out/points/%04d/done", p);
    done_times[p] = fs::last_write_time(dir + pd);
  }
  fs::remove_all(dir + "/out/points/0002");
  r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("4 point(s): 1 to run, 3 already finished"), std::string::npos) << r.out;
  for (const auto& [p, t] : done_times) {
    char pd[32];
    std::snprintf(pd, sizeof pd, "/out/points/%04d/done", p);
    EXPECT_EQ(fs::last_write_time(dir + pd), t) << "point " << p << " ran again";
  }
  EXPECT_TRUE(fs::exists(dir + "/out/points/0002/done"));
  EXPECT_EQ(test::slurp(dir + "/out/sweep.csv"), csv) << "the same figures after resuming";
  // A point without its done marker (a killed run) is not finished: it runs again.
  fs::remove(dir + "/out/points/0001/done");
  r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("1 to run, 3 already finished"), std::string::npos) << r.out;
  EXPECT_EQ(test::slurp(dir + "/out/sweep.csv"), csv);
}

TEST(Sweep, KilledSweepLosesNoFinishedPoint) {
  // A sweep killed with SIGKILL (no chance to clean up, as when a job is pre-empted) while it runs its
  // points one at a time: the points finished before the kill keep their files and are not run again,
  // the rest run on the re-run, and the merged figures equal an uninterrupted sweep's.
  const std::string dir = test::fresh_dir("sweep");
  write(dir + "/s.toml", kSweep);
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    setpgid(0, 0);  // its own group, so the kill reaches the points' `tessera run` children too
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, 1), dup2(null, 2);
    execl(TESSERA_BINARY, TESSERA_BINARY, "sweep", (dir + "/s.toml").c_str(), "--out", (dir + "/out").c_str(), "--jobs", "1",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  setpgid(pid, pid);
  const std::string first_done = dir + "/out/points/0000/done";
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!fs::exists(first_done) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  kill(-pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(fs::exists(first_done)) << "the first point did not finish within 120 s";
  ASSERT_TRUE(WIFSIGNALED(status)) << "the sweep ended before it was killed: the test needs a slower point";
  std::map<int, fs::file_time_type> finished;
  for (int p = 0; p < 4; ++p) {
    char pd[48];
    std::snprintf(pd, sizeof pd, "/out/points/%04d/done", p);
    if (fs::exists(dir + pd)) finished[p] = fs::last_write_time(dir + pd);
  }
  ASSERT_GE(finished.size(), 1u);
  ASSERT_LT(finished.size(), 4u) << "every point finished before the kill";
  auto r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out", "--jobs", "1"});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string expect = "4 point(s): " + std::to_string(4 - finished.size()) + " to run, " +
                             std::to_string(finished.size()) + " already finished";
  EXPECT_NE(r.out.find(expect), std::string::npos) << r.out;
  for (const auto& [p, t] : finished) {
    char pd[48];
    std::snprintf(pd, sizeof pd, "/out/points/%04d/done", p);
    EXPECT_EQ(fs::last_write_time(dir + pd), t) << "point " << p << " ran again";
  }
  r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/whole", "--jobs", "2"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(test::slurp(dir + "/out/sweep.csv"), test::slurp(dir + "/whole/sweep.csv"));
}

TEST(Sweep, StrictFileOneLineExit2) {
  const std::string dir = test::fresh_dir("sweep");
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"[run]\nwidht = 4\n[grid]\n\"set.msaa\" = [1]\n", "widht"},
      {"[run]\nwidth = 4\n[grid]\ncolour = [1, 2]\n", "colour"},
      {"[grid]\n\"arch.tile.bufer_bytes\" = [1024]\n", "tile.bufer_bytes"},
      {"[grid]\n\"arch.tile.buffer_bytes\" = [\"big\"]\n", "tile.buffer_bytes"},
      {"[grid]\nwidth = []\n", "width"},
      {"[grid]\nwidth = [\"wide\"]\n", "width"},
      {"[run]\nwidth = 4\n", "no [grid]"},
      {"[run]\nout = \"x\"\n[grid]\nwidth = [4]\n", "out"},
      {"[extra]\n[grid]\nwidth = [4]\n", "extra"},
      {"[grid\nwidth = [4]\n", "s.toml:1"},
      {"[run]\narch = \"no-such-gpu\"\n[grid]\nwidth = [4]\n", "no-such-gpu"},
  };
  for (const auto& [text, what] : bad) {
    write(dir + "/s.toml", text);
    auto r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out"});
    EXPECT_EQ(r.code, 2) << text;
    EXPECT_NE(r.err.find(what), std::string::npos) << text << " -> " << r.err;
    EXPECT_NE(r.err.find("s.toml"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/out")) << text << ": wrote the output folder";
  }
  auto r = test::tessera_run(dir, {"sweep", dir + "/missing.toml", "--out", dir + "/out"});
  EXPECT_EQ(r.code, 2);
  r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out", "--jobs", "2", "--slurm"});
  EXPECT_EQ(r.code, 2) << "--jobs and --slurm exclude each other";
}

// [[points]]: a list of points instead of a grid; a key a point does not give keeps [run]'s value and an
// empty cell in its column.
TEST(Sweep, ListOfPoints) {
  const std::string dir = test::fresh_dir("sweep");
  write(dir + "/s.toml", "[run]\nwidth = 24\nheight = 16\narch = \"mali-g710-like\"\n"
                         "[[points]]\nwidth = 40\n\"arch.tile.buffer_bytes\" = 8192\n"
                         "[[points]]\n\"set.msaa\" = 4\n");
  auto r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out", "--jobs", "2"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rows = read_csv(dir + "/out/sweep.csv");
  ASSERT_GE(rows.size(), 3u);
  const std::vector<std::string> lead(rows[0].begin(), rows[0].begin() + 6);
  EXPECT_EQ(lead, (std::vector<std::string>{"point", "arch.tile.buffer_bytes", "set.msaa", "width", "arch", "pass"}));
  const json s0 = test::read_json(dir + "/out/points/0000/run/stats.json"), s1 = test::read_json(dir + "/out/points/0001/run/stats.json");
  EXPECT_EQ(s0["width"], 40);
  EXPECT_EQ(s1["width"], 24);
  const json c0 = test::read_json(dir + "/out/points/0000/run/config.json"), c1 = test::read_json(dir + "/out/points/0001/run/config.json");
  EXPECT_EQ(c0["arch"]["parameters"]["tile.buffer_bytes"]["value"], 8192);
  EXPECT_NE(c1["arch"]["parameters"]["tile.buffer_bytes"]["set_by"], "--arch-set");
  EXPECT_EQ(c1["workload"]["options"]["msaa"], "4");
  EXPECT_EQ(c0["workload"]["options"]["msaa"], "1");
  for (size_t i = 1; i < rows.size(); ++i) {
    const std::vector<std::string> got = {rows[i][1], rows[i][2], rows[i][3]};
    const std::vector<std::string> want = rows[i][0] == "0" ? std::vector<std::string>{"8192", "", "40"} : std::vector<std::string>{"", "4", ""};
    EXPECT_EQ(got, want) << "row " << i;
  }
  for (const auto& [text, what] : std::vector<std::pair<std::string, std::string>>{
           {"[grid]\nwidth = [4]\n[[points]]\nwidth = 8\n", "not both"},
           {"[[points]]\nwidth = [8, 16]\n", "one value"},
           {"[[points]]\nwidht = 8\n", "widht"},
           {"[[points]]\nwidth = 8\n[[points]]\nwidth = 8\n", "twice"}}) {
    write(dir + "/bad.toml", text);
    r = test::tessera_run(dir, {"sweep", dir + "/bad.toml", "--out", dir + "/bad"});
    EXPECT_EQ(r.code, 2) << text;
    EXPECT_NE(r.err.find(what), std::string::npos) << text << " -> " << r.err;
    EXPECT_FALSE(fs::exists(dir + "/bad"));
  }
}

// A point that fails (a bad workload option) stops the sweep with its message; no merge, no done marker.
TEST(Sweep, FailedPointIsReported) {
  const std::string dir = test::fresh_dir("sweep");
  write(dir + "/s.toml", "[run]\nwidth = 16\nheight = 16\n[grid]\n\"set.msaa\" = [1, 3]\n");
  auto r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out", "--jobs", "1"});
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("point 1 failed"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("msaa"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(dir + "/out/points/0000/done"));
  EXPECT_FALSE(fs::exists(dir + "/out/points/0001/done"));
  EXPECT_FALSE(fs::exists(dir + "/out/sweep.csv"));
}

// --outputs minimal reaches every point's run (no targets/, overdraw.png); a point run with the default
// set is not finished for a minimal sweep; a bad value is one line, exit 2, nothing written.
TEST(Sweep, MinimalOutputsReachEveryPoint) {
  const std::string dir = test::fresh_dir("sweep");
  write(dir + "/s.toml", "[run]\nwidth = 16\nheight = 16\n[grid]\n\"set.msaa\" = [1, 4]\n");
  auto r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out", "--jobs", "2"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir + "/out/points/0000/run/overdraw.png"));
  r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/out", "--jobs", "2", "--outputs", "minimal"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("2 point(s): 2 to run, 0 already finished"), std::string::npos) << r.out;
  for (const char* p : {"0000", "0001"}) {
    const std::string run = dir + "/out/points/" + p + "/run";
    EXPECT_TRUE(fs::exists(run + "/stats.json") && fs::exists(run + "/frame.png")) << p;
    EXPECT_FALSE(fs::exists(run + "/overdraw.png")) << p;
    EXPECT_FALSE(fs::exists(run + "/targets")) << p;
  }
  EXPECT_TRUE(fs::exists(dir + "/out/sweep.csv"));
  r = test::tessera_run(dir, {"sweep", dir + "/s.toml", "--out", dir + "/bad", "--outputs", "all"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--outputs"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'all'"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/bad"));
}

// The Slurm leg: tests/slurm/slurm_sweep.sh starts munged, slurmctld and slurmd on localhost (installing
// nothing), runs a 4-point sweep with --slurm and compares its sweep.csv with a local run's. Exit code 77
// means the daemons cannot run here: skipped, except under CI=true where it fails.
TEST(Sweep, SlurmArrayMatchesLocalRun) {
  const std::string dir = test::fresh_dir("sweep");
  const std::string script = std::string(TESSERA_SOURCE_DIR) + "/tests/slurm/slurm_sweep.sh";
  auto r = test::run_shell(dir, "timeout 300 bash " + test::shell_quote(script) + " " + test::shell_quote(TESSERA_BINARY) + " " +
                                    test::shell_quote(dir));
  std::printf("%s", r.out.c_str());
  if (r.code == 77) {
    const char* ci = std::getenv("CI");
    if (ci && std::string(ci) == "true") FAIL() << "Slurm could not start under CI=true: " << r.out << r.err;
    GTEST_SKIP() << "Slurm not available here: " << r.out.substr(r.out.rfind('\n', r.out.size() - 2) + 1);
  }
  EXPECT_EQ(r.code, 0) << r.out << r.err;
}

}  // namespace
