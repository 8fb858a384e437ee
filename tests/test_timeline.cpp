// timeline.json (Chrome trace-event format) and tiles.json against the run's stats.json: the format's
// documented fields (name, ph, ts, dur, pid, tid, args; "M" metadata naming processes and threads, "C"
// counters), ts monotone and slices disjoint on each track, and the pass slices equal to the stats' times.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "tests/report_test_support.h"

using namespace tessera;
using nlohmann::json;

namespace {

// Trace-event format (the "JSON Object Format" of Google's Trace Event Format document): complete events
// "X" need name, ph, ts, dur, pid, tid; counters "C" name, ph, ts, pid and numeric args; metadata "M"
// process_name/thread_name with args.name.
void check_structure(const json& t, const std::string& arch) {
  ASSERT_TRUE(t.is_object());
  ASSERT_TRUE(t.contains("traceEvents") && t["traceEvents"].is_array());
  std::set<std::pair<int, int>> named_threads;
  std::set<int> named_processes;
  std::map<std::pair<int, int>, std::vector<std::pair<double, double>>> slices;
  std::map<std::string, double> last_counter_ts;
  for (const json& e : t["traceEvents"]) {
    ASSERT_TRUE(e.contains("ph") && e["ph"].is_string()) << e.dump();
    ASSERT_TRUE(e.contains("name") && e["name"].is_string()) << e.dump();
    ASSERT_TRUE(e.contains("pid") && e["pid"].is_number_integer()) << e.dump();
    const std::string ph = e["ph"];
    if (ph == "M") {
      ASSERT_TRUE(e.contains("args") && e["args"].is_object()) << e.dump();
      if (e["name"] == "process_name") {
        named_processes.insert(e["pid"].get<int>());
        EXPECT_EQ(e["args"]["name"], arch);
      }
      if (e["name"] == "thread_name") named_threads.insert({e["pid"].get<int>(), e["tid"].get<int>()});
      continue;
    }
    ASSERT_TRUE(e.contains("ts") && e["ts"].is_number()) << e.dump();
    EXPECT_GE(e["ts"].get<double>(), 0.0);
    if (ph == "X") {
      ASSERT_TRUE(e.contains("tid") && e["tid"].is_number_integer()) << e.dump();
      ASSERT_TRUE(e.contains("dur") && e["dur"].is_number()) << e.dump();
      ASSERT_TRUE(e.contains("args") && e["args"].is_object()) << e.dump();
      EXPECT_GE(e["dur"].get<double>(), 0.0) << e.dump();
      slices[{e["pid"].get<int>(), e["tid"].get<int>()}].push_back({e["ts"].get<double>(), e["dur"].get<double>()});
    } else if (ph == "C") {
      ASSERT_TRUE(e.contains("args") && e["args"].is_object() && !e["args"].empty()) << e.dump();
      for (const auto& [k, v] : e["args"].items()) EXPECT_TRUE(v.is_number()) << k;
      const double ts = e["ts"];
      auto [it, fresh] = last_counter_ts.emplace(e["name"].get<std::string>(), ts);
      if (!fresh) {
        EXPECT_GE(ts, it->second) << "counter " << e["name"] << " goes back in time";
      }
      it->second = ts;
    } else {
      ADD_FAILURE() << "unexpected phase " << ph;
    }
  }
  EXPECT_EQ(named_processes.size(), 1u);
  for (const auto& [track, s] : slices) {
    EXPECT_TRUE(named_threads.count(track)) << "track " << track.second << " has no thread_name";
    // Monotone and disjoint: each slice starts at or after the end of the one before (up to the
    // rounding of a sum of doubles, 1e-6 us).
    for (size_t i = 1; i < s.size(); ++i) {
      EXPECT_GE(s[i].first, s[i - 1].first) << "track " << track.second << " slice " << i;
      EXPECT_GE(s[i].first, s[i - 1].first + s[i - 1].second - 1e-6) << "track " << track.second << " slice " << i << " overlaps";
    }
  }
  for (int tid : {0, 1, 2, 3, 4, 5}) EXPECT_TRUE(named_threads.count({1, tid})) << "track " << tid << " unnamed";
}

std::vector<json> events(const json& t, int tid) {
  std::vector<json> v;
  for (const json& e : t["traceEvents"])
    if (e["ph"] == "X" && e["tid"] == tid) v.push_back(e);
  return v;
}

TEST(Timeline, TracksAndPassTimesMatchStats) {
  const std::string out = test::fresh_dir("timeline");
  auto r = test::tessera_run(out, {"run", "--camera", "0", "--width", "96", "--height", "64", "--workload", "forward-plus",
                                   "--effects", "ssao", "--frames", "2", "--arch", "desktop-imr,mali-g710-like", "--out", out + "/run"});
  ASSERT_EQ(r.code, 0) << r.err;
  for (const std::string arch : {"desktop-imr", "mali-g710-like"}) {
    SCOPED_TRACE(arch);
    const json t = test::read_json(out + "/run/" + arch + "/timeline.json");
    const json st = test::read_json(out + "/run/" + arch + "/stats.json");
    check_structure(t, arch);
    // Frames in sequence: the passes track holds every frame's passes in order, each slice's duration is
    // exactly its stats time_ms x 1000.
    const std::vector<json> passes = events(t, 1);
    std::vector<json> expected;
    for (const json& f : st["frames"])
      for (const json& p : f["passes"]) expected.push_back(p);
    ASSERT_EQ(passes.size(), expected.size());
    double t_end = 0;
    for (size_t i = 0; i < passes.size(); ++i) {
      EXPECT_EQ(passes[i]["name"], expected[i]["name"]);
      EXPECT_EQ(passes[i]["dur"].get<double>(), expected[i]["time_ms"].get<double>() * 1000.0) << passes[i].dump();
      EXPECT_EQ(passes[i]["ts"].get<double>(), t_end) << "passes follow one another without gaps";
      t_end = passes[i]["ts"].get<double>() + passes[i]["dur"].get<double>();
    }
    // The unit tracks split each pass: binning + fragment (render passes) or compute, summing to its time.
    std::map<std::string, double> phase_sum_by_slot;
    size_t k = 0;
    std::vector<double> phase_sum(passes.size(), 0.0);
    for (int tid : {2, 3, 4})
      for (const json& e : events(t, tid)) {
        const double mid = e["ts"].get<double>() + e["dur"].get<double>() / 2;
        for (k = 0; k < passes.size(); ++k)
          if (mid >= passes[k]["ts"].get<double>() && mid <= passes[k]["ts"].get<double>() + passes[k]["dur"].get<double>()) break;
        ASSERT_LT(k, passes.size()) << "a unit slice outside every pass: " << e.dump();
        phase_sum[k] += e["dur"].get<double>();
        if (tid == 4) {
          EXPECT_EQ(passes[k]["args"]["kind"], "compute");
        }
        if (tid == 2) {
          EXPECT_NE(arch, "desktop-imr") << "an IMR has no binning phase";
        }
      }
    for (size_t i = 0; i < passes.size(); ++i) {
      const double d = passes[i]["dur"];
      if (d == 0.0) continue;
      EXPECT_NEAR(phase_sum[i], d, 1e-9 * d + 1e-9) << passes[i]["name"];
    }
    // The frames track: one slice per frame, the sum of its passes.
    const std::vector<json> frames = events(t, 0);
    ASSERT_EQ(frames.size(), st["frames"].size());
    for (size_t f = 0; f < frames.size(); ++f) {
      double sum = 0;
      for (const json& p : st["frames"][f]["passes"]) sum += p["time_ms"].get<double>() * 1000.0;
      EXPECT_NEAR(frames[f]["dur"].get<double>(), sum, 1e-9 * sum);
      EXPECT_NEAR(frames[f]["dur"].get<double>(), st["frames"][f]["frame_counters"]["time_ms"].get<double>() * 1000.0, 1e-9 * sum);
    }
    // Counters: DRAM bandwidth at each pass start = its bytes / its time; tile memory = its peak occupancy.
    size_t i = 0;
    for (const json& e : t["traceEvents"]) {
      if (e["ph"] != "C" || e["name"] != "dram_bandwidth") continue;
      if (i < passes.size() && e["ts"] == passes[i]["ts"]) {
        const json& p = expected[i];
        const double ms = p["time_ms"];
        const double bytes = double(p["dram_read_bytes"].get<uint64_t>() + p["dram_write_bytes"].get<uint64_t>());
        if (ms > 0) {
          EXPECT_NEAR(e["args"]["GB/s"].get<double>(), bytes / (ms * 1e-3) / 1e9, 1e-9 * bytes / (ms * 1e-3) / 1e9);
        }
        ++i;
      }
    }
    EXPECT_EQ(i, passes.size());
    // Tilers bin: the geometry pass has a binning slice, shorter than the pass.
    if (arch == "mali-g710-like") EXPECT_FALSE(events(t, 2).empty());
    else EXPECT_TRUE(events(t, 2).empty());
  }
}

// tiles.json: primitives per tile equal the stats' histogram and mean; cycles per tile cover the frame.
TEST(Timeline, TilesJsonMatchesStats) {
  const std::string out = test::fresh_dir("timeline");
  auto r = test::tessera_run(out, {"run", "--camera", "0", "--width", "96", "--height", "64", "--arch", "mali-g710-like",
                                   "--out", out + "/run"});
  ASSERT_EQ(r.code, 0) << r.err;
  const json tiles = test::read_json(out + "/run/tiles.json");
  const json st = test::read_json(out + "/run/stats.json");
  EXPECT_EQ(tiles["arch"], "mali-g710-like");
  EXPECT_EQ(tiles["width"], 96);
  bool saw_primitives = false;
  for (const json& p : tiles["passes"]) {
    const json* sp = nullptr;
    for (const json& q : st["passes"])
      if (q["name"] == p["name"]) sp = &q;
    ASSERT_NE(sp, nullptr) << p["name"];
    if (p.contains("primitives_per_tile")) {
      saw_primitives = true;
      const json& m = p["primitives_per_tile"];
      const uint64_t tx = m["tiles_x"], ty = m["tiles_y"];
      EXPECT_EQ(tx, (96 + m["tile_width_px"].get<uint64_t>() - 1) / m["tile_width_px"].get<uint64_t>());
      EXPECT_EQ(ty, (64 + m["tile_height_px"].get<uint64_t>() - 1) / m["tile_height_px"].get<uint64_t>());
      ASSERT_EQ(m["values"].size(), tx * ty);
      uint64_t sum = 0, max = 0;
      for (const json& v : m["values"]) sum += v.get<uint64_t>(), max = std::max(max, v.get<uint64_t>());
      EXPECT_EQ(max, (*sp)["primitives_per_tile"]["max"].get<uint64_t>());
      EXPECT_DOUBLE_EQ(double(sum) / double(tx * ty), (*sp)["primitives_per_tile"]["mean"].get<double>());
    }
    if (p.contains("cycles_per_tile")) {
      const json& m = p["cycles_per_tile"];
      EXPECT_EQ(m["values"].size(), m["tiles_x"].get<size_t>() * m["tiles_y"].get<size_t>());
      EXPECT_GE(m["tiles_x"].get<uint64_t>() * m["tile_width_px"].get<uint64_t>(), 96u);
      EXPECT_GE(m["tiles_y"].get<uint64_t>() * m["tile_height_px"].get<uint64_t>(), 64u);
      // No tile can take longer than its pass (the pass's cycles include every tile's).
      for (const json& v : m["values"]) EXPECT_LE(v.get<uint64_t>(), (*sp)["cycles"].get<uint64_t>());
    }
  }
  EXPECT_TRUE(saw_primitives);
}

}  // namespace
