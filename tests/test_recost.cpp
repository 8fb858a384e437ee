// Model events end to end through the command line: `run --record-events` then `recost` on the same
// architectures at the same fidelity gives the run's stats.json exactly (host_* timings aside), on every
// workload and with effects; on other architectures it equals a live run there; damaged, truncated and
// wrong-version files exit 2 with one line. `--fidelity` overrides the presets (config.json says so).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>
#include <zlib.h>

#include "arch/fast_inputs_codec.h"
#include "sim/common.h"
#include "sim/crc32c.h"
#include "test_support.h"

namespace fs = std::filesystem;
using tessera::test::tmp_dir;

namespace {

struct Result {
  int code;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

Result tessera(const std::string& args, const std::string& dir) {
  const std::string out = dir + "/stdout.txt", err = dir + "/stderr.txt";
  const std::string cmd = std::string(TESSERA_BINARY) + " " + args + " > " + out + " 2> " + err;
  int rc = std::system(cmd.c_str());
  Result r{WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out), slurp(err)};
  if (r.code != 0) std::fprintf(stderr, "[command] %s\n[stderr] %s", cmd.c_str(), r.err.c_str());
  return r;
}

nlohmann::json strip_host(const nlohmann::json& j) {
  if (j.is_object()) {
    nlohmann::json o = nlohmann::json::object();
    for (auto it = j.begin(); it != j.end(); ++it)
      if (it.key().rfind("host_", 0) != 0) o[it.key()] = strip_host(it.value());
    return o;
  }
  if (j.is_array()) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& x : j) a.push_back(strip_host(x));
    return a;
  }
  return j;
}

nlohmann::json stats(const fs::path& p) { return strip_host(nlohmann::json::parse(slurp(p))); }

// A version-5 or 6 file's checksum (CRC-32C) of n bytes at p.
uint32_t crc5(const void* p, size_t n) { return tessera::crc32c(static_cast<const uint8_t*>(p), n); }

// recost's line "costed from recorded fast inputs: X of Y passes": {X, Y}, {-1, -1} without it.
std::pair<long, long> fast_passes(const std::string& out) {
  const std::string key = "costed from recorded fast inputs: ";
  const size_t at = out.find(key);
  if (at == std::string::npos) return {-1, -1};
  long x = -1, y = -1;
  if (std::sscanf(out.c_str() + at + key.size(), "%ld of %ld passes", &x, &y) != 2) return {-1, -1};
  return {x, y};
}

// Runs with --record-events, re-costs on the same architectures and compares every stats.json (and,
// for several architectures, compare.csv). Returns the event file.
std::string record_and_recost(const std::string& name, const std::string& run_args, const std::string& arch) {
  const std::string d = tmp_dir("recost/" + name);
  fs::remove_all(d + "/live");
  fs::remove_all(d + "/recost");
  const std::string ev = d + "/run.tsev";
  Result r = tessera("run " + run_args + " --arch " + arch + " --out " + d + "/live --record-events " + ev, d);
  EXPECT_EQ(r.code, 0);
  Result c = tessera("recost " + ev + " --out " + d + "/recost", d);
  EXPECT_EQ(c.code, 0);
  if (r.code || c.code) return ev;
  // At the recorded (fast) fidelity every pass is costed from the recorded fast inputs; at detailed or
  // sampled (which replay the tile ops), none.
  const auto [fast, passes] = fast_passes(c.out);
  EXPECT_GT(passes, 0) << c.out;
  const bool fast_fidelity = run_args.find("detailed") == std::string::npos && run_args.find("sampled") == std::string::npos;
  EXPECT_EQ(fast, fast_fidelity ? passes : 0) << c.out;
  size_t compared = 0;
  for (const auto& e : fs::recursive_directory_iterator(d + "/live")) {
    if (e.path().filename() != "stats.json") continue;
    const fs::path rel = fs::relative(e.path(), d + "/live");
    EXPECT_TRUE(fs::exists(fs::path(d + "/recost") / rel)) << rel;
    if (!fs::exists(fs::path(d + "/recost") / rel)) continue;
    EXPECT_EQ(stats(e.path()), stats(fs::path(d + "/recost") / rel)) << name << ": " << rel;
    ++compared;
  }
  EXPECT_GE(compared, 1u);
  if (fs::exists(d + "/live/compare.csv")) {
    EXPECT_EQ(slurp(d + "/live/compare.csv"), slurp(d + "/recost/compare.csv"));
  }
  // No images are rendered by a re-cost.
  EXPECT_FALSE(fs::exists(d + "/recost/frame.exr"));
  return ev;
}

const std::string kSmall = "--camera 0 --width 96 --height 64 --lights 6";
const std::string kFour = "desktop-imr,mali-g710-like,adreno-740-like,apple-like";

TEST(Recost, ForwardOnFourPresetsEqualsTheRun) { record_and_recost("forward", kSmall, kFour); }
TEST(Recost, DeferredUnmergedAndMerged) {
  record_and_recost("deferred", kSmall + " --workload deferred", "desktop-imr,mali-g710-like");
  record_and_recost("deferred_merged", kSmall + " --workload deferred --set merge=subpass", "mali-g710-like,apple-like");
}
TEST(Recost, ForwardPlusAndClustered) {
  record_and_recost("fplus", kSmall + " --workload forward-plus", "desktop-imr,adreno-740-like");
  record_and_recost("clustered", kSmall + " --workload clustered", "mali-g710-like,apple-like");
}
TEST(Recost, EffectsMsaaAndFrames) {
  record_and_recost("effects", kSmall + " --workload deferred --effects ssao,bloom", "desktop-imr,mali-g710-like");
  record_and_recost("msaa_frames", "--width 64 --height 48 --frames 2 --set msaa=4", "apple-like,adreno-740-like");
}
TEST(Recost, DetailedFidelityEqualsTheRun) {
  record_and_recost("detailed", kSmall + " --fidelity detailed", "desktop-imr,mali-g710-like");
}
// Shader buffer reads per access (the light loop's lists, cull and light records, tile and cluster
// headers): recorded as their own op, replayed at the detailed fidelity, so a re-cost equals the run.
TEST(Recost, DetailedBufferReadsEqualTheRun) {
  record_and_recost("fplus_detailed", kSmall + " --workload forward-plus --fidelity detailed", "desktop-imr,mali-g710-like");
  record_and_recost("clustered_detailed", kSmall + " --workload clustered --fidelity detailed", "adreno-740-like");
  // Compute passes' reads (light bounds, culling, auto exposure) and every draw's uniform fetches too.
  record_and_recost("compute_detailed", kSmall + " --workload forward-plus --effects auto-exposure --fidelity detailed",
                    "desktop-imr,apple-like");
}
// Adreno at the fast (from recorded fast inputs), detailed and sampled fidelities with binning on (no sysmem autotune; bins of at most
// 96x64 px: 2x2 bins at 192x128, so the visibility stream and LRZ buffer are replayed per bin), once with
// the preset's L2 and once with a 16 KiB one that cannot hold the binned data.
TEST(Recost, AdrenoBinnedEqualsTheRunAtEachFidelity) {
  const std::string args = "--camera 0 --width 192 --height 128 --lights 6 --workload deferred --arch-set gmem.sysmem_autotune=false "
                           "--arch-set tile.width_px=96 --arch-set tile.height_px=64";
  for (const auto& [name, extra] : std::vector<std::pair<std::string, std::string>>{
           {"adreno_fast", ""},
           {"adreno_detailed", " --fidelity detailed"},
           {"adreno_detailed_l2", " --fidelity detailed --arch-set cache.l2_bytes=16384"},
           {"adreno_sampled", " --arch-set model.fidelity=sampled"}}) {
    record_and_recost(name, args + extra, "adreno-740-like");
    // The replays ran: the G-buffer pass binned (no sysmem) and wrote a visibility stream.
    const nlohmann::json live = stats(tmp_dir("recost/" + name) + "/live/stats.json");
    ASSERT_TRUE(live.contains("passes")) << name;
    const nlohmann::json& g = live["passes"][0];
    EXPECT_EQ(g["name"], "gbuffer") << name;
    EXPECT_EQ(g["render_mode"], "tbr") << name;
    EXPECT_GT(g["binning"]["visibility_stream_write_bytes"].get<uint64_t>(), 0u) << name;
  }
}
// DVS (geometry.mode = dvs) at the detailed fidelity: its fragment-phase re-fetch of each binned vertex
// needs the primitives' indices, which the events carry since format 4.
TEST(Recost, DeferredVertexShadingInDetailEqualsTheRun) {
  record_and_recost("dvs_detailed", kSmall + " --fidelity detailed --arch-set geometry.mode=dvs", "apple-like,adreno-740-like");
}
// DVS at the fast fidelity: the re-fetch's vertex line share and its lines' re-fetch distances
// (dvs-lines/v2) come from the recorded fast inputs, so the re-cost equals the run; a damaged blob is
// refused, an older recording's v1 blob still read (tested below).
TEST(Recost, FastDeferredVertexShadingEqualsTheRun) {
  record_and_recost("dvs_fast", kSmall + " --arch-set geometry.mode=dvs", "apple-like,adreno-740-like");
}
TEST(Recost, DrawSampledMergedDeferredEqualsTheRun) {
  // Tile and draw sampling (the recorded --arch-set) on the IMR's per-subpass attachment touches.
  record_and_recost("draw_sampled",
                    kSmall + " --workload deferred --set merge=subpass --arch-set model.fidelity=sampled "
                             "--arch-set model.draw_sampling_rate=0.25",
                    "desktop-imr,adreno-740-like");
}

// Issue 15 on the direct renderers (the IMR, and Adreno's sysmem passes: the same render-target rule): every
// workload at both fidelities. A merged pass costs each attachment from the fragments of the subpasses
// that write it; before targets/v1 a fast re-cost, without pixel planes, let every fragment touch every
// attachment (96x64 default cam0 merged deferred: desktop-imr attachment_store differed).
TEST(Recost, EveryWorkloadOnTheDirectRenderersEqualsTheRunAtEachFidelity) {
  const std::vector<std::pair<std::string, std::string>> workloads = {
      {"forward", ""},
      {"deferred", " --workload deferred"},
      {"merged", " --workload deferred --set merge=subpass"},
      {"fplus", " --workload forward-plus"},
      {"clustered", " --workload clustered"},
      {"effects", " --workload deferred --effects ssao,bloom"},
      {"gtao", " --workload forward --effects gtao"}};
  for (const auto& [name, args] : workloads)
    for (const std::string fidelity : {"fast", "detailed"})
      record_and_recost("direct_" + name + "_" + fidelity, kSmall + args + " --fidelity " + fidelity,
                        "desktop-imr,adreno-740-like");
}

const std::string kHelmetMerged = "--width 96 --height 64 --workload deferred --set merge=subpass --scene " +
                                  tessera::test::scene_path("DamagedHelmet/glTF-Binary/DamagedHelmet.glb");

TEST(Recost, MergedDeferredInSysmemEqualsTheRunAtEachFidelity) {
  // DamagedHelmet has one draw: Adreno renders its merged pass in sysmem (turnip's autotune, <= 5 draws).
  for (const std::string fidelity : {"fast", "detailed"}) {
    const std::string ev = record_and_recost("helmet_merged_" + fidelity, kHelmetMerged + " --fidelity " + fidelity,
                                             "desktop-imr,adreno-740-like");
    const nlohmann::json s = stats(fs::path(ev).parent_path() / "live/adreno-740-like/stats.json");
    EXPECT_EQ(s["passes"][0]["render_mode"], "sysmem") << fidelity;
  }
}

// vertex-reads/v1 (session 12): three varints, by hand: 19200 B read, 300 first-level misses, 300 lines
// no quad reads = 80 96 01, AC 02, AC 02. Refused: no bytes, no misses, more lines than misses, a byte after.
TEST(Recost, VertexReadsBlobByHand) {
  using namespace tessera::arch;
  const std::vector<uint8_t> b = encode_vertex_reads(19200, 300, 300);
  EXPECT_EQ(b, (std::vector<uint8_t>{0x80, 0x96, 0x01, 0xAC, 0x02, 0xAC, 0x02}));
  uint64_t bytes = 0, misses = 0, lines = 0;
  decode_vertex_reads(Blob(b.data(), b.size()), bytes, misses, lines, "t");
  EXPECT_EQ(bytes, 19200u);
  EXPECT_EQ(misses, 300u);
  EXPECT_EQ(lines, 300u);
  decode_vertex_reads(Blob(encode_vertex_reads(64, 1, 0)), bytes, misses, lines, "t");  // its line read by a quad too
  EXPECT_EQ(lines, 0u);
  for (const std::vector<uint8_t>& bad : {encode_vertex_reads(0, 1, 1), encode_vertex_reads(64, 0, 0),
                                          encode_vertex_reads(64, 1, 2), std::vector<uint8_t>{64, 1, 1, 0}})
    EXPECT_THROW(decode_vertex_reads(Blob(bad.data(), bad.size()), bytes, misses, lines, "t"), tessera::InputError);
}

TEST(Recost, TargetsBlobByHand) {
  using namespace tessera::arch;
  // No pixel planes: 0 attachments, 0 groups.
  EXPECT_EQ(encode_targets(0, {}), (std::vector<uint8_t>{0, 0}));
  // One group of one cost tile, crossing blocks of that tile: 3 attachments, 1 group, 1 tile and its
  // sizeof(FragTile) / 8 words (all 0 but covered = 300: varint AC 02), 1 crossing entry of 2 x 11 words
  // (all 0 but [1][3] = 5).
  std::vector<FragTile> tiles(1);
  tiles[0].covered = 300;
  std::vector<TileBlocks> crossing(1);
  crossing[0][1][3] = 5;
  const std::vector<uint8_t> b = encode_targets(3, {{&tiles, &crossing}});
  const size_t words = sizeof(FragTile) / 8;
  ASSERT_EQ(b.size(), 3 + words + 1 + 1 + 22);  // the covered word takes 2 bytes, every other word 1
  EXPECT_EQ(b[0], 3);
  EXPECT_EQ(b[1], 1);
  EXPECT_EQ(b[2], 1);
  EXPECT_EQ(b[b.size() - 22 - 1], 1);  // the crossing count
  EXPECT_EQ(b[b.size() - 22 + 11 + 3], 5);
  std::vector<TargetGroup> g;
  EXPECT_EQ(decode_targets(b, 1, "by hand", g), 3u);
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].tiles[0].covered, 300u);
  EXPECT_EQ(g[0].crossing[0][1][3], 5u);
  EXPECT_EQ(g[0].crossing[0][0][3], 0u);
  // Refused: another tile count, a byte short, a byte after, more groups than attachments.
  EXPECT_THROW(decode_targets(b, 2, "by hand", g), tessera::InputError);
  std::vector<uint8_t> cut(b.begin(), b.end() - 1), more = b, groups = b;
  more.push_back(0);
  groups[0] = 0;
  EXPECT_THROW(decode_targets(cut, 1, "by hand", g), tessera::InputError);
  EXPECT_THROW(decode_targets(more, 1, "by hand", g), tessera::InputError);
  EXPECT_THROW(decode_targets(groups, 1, "by hand", g), tessera::InputError);
}

TEST(Recost, OtherArchitectureAndFidelityEqualALiveRunThere) {
  // Recorded on desktop-imr (fast); re-costed on a tiler at the detailed fidelity: the stats of a live
  // run there, because the models see the same events.
  const std::string d = tmp_dir("recost/other");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run " + kSmall + " --out " + d + "/rec --record-events " + ev, d).code, 0);
  ASSERT_EQ(tessera("run " + kSmall + " --arch mali-g710-like --fidelity detailed --out " + d + "/live", d).code, 0);
  ASSERT_EQ(tessera("recost " + ev + " --arch mali-g710-like --fidelity detailed --out " + d + "/recost", d).code, 0);
  EXPECT_EQ(stats(d + "/live/stats.json"), stats(d + "/recost/stats.json"));
  // Fast on the tiler: the recording has no fast inputs for its cost grid, so every pass replays its
  // tile ops and texels, and the stats are a live fast run's there.
  ASSERT_EQ(tessera("run " + kSmall + " --arch mali-g710-like --out " + d + "/live_fast", d).code, 0);
  const Result rf = tessera("recost " + ev + " --arch mali-g710-like --out " + d + "/recost_fast", d);
  ASSERT_EQ(rf.code, 0);
  nlohmann::json rs = stats(d + "/recost_fast/stats.json");
  // It says why, once on stderr and in its stats ("recost"), which a live run does not have.
  ASSERT_TRUE(rs.contains("recost")) << rs.dump();
  EXPECT_EQ(rs["recost"]["fast_inputs_recorded"], false);
  EXPECT_EQ(rs["recost"]["passes_from_fast_inputs"], 0);
  EXPECT_EQ(rs["recost"]["passes"], fast_passes(rf.out).second);
  EXPECT_EQ(std::count(rf.err.begin(), rf.err.end(), '\n'), 1) << rf.err;
  EXPECT_NE(rf.err.find("no fast inputs for mali-g710-like"), std::string::npos) << rf.err;
  EXPECT_NE(rf.err.find(ev), std::string::npos) << rf.err;
  rs.erase("recost");
  EXPECT_EQ(stats(d + "/live_fast/stats.json"), rs);
  EXPECT_EQ(fast_passes(rf.out).first, 0) << rf.out;
  EXPECT_GT(fast_passes(rf.out).second, 0) << rf.out;
  // On the recorded architecture nothing is said: its fast inputs are there.
  const Result same = tessera("recost " + ev + " --out " + d + "/recost_same", d);
  ASSERT_EQ(same.code, 0);
  EXPECT_EQ(same.err.find("no fast inputs"), std::string::npos) << same.err;
  EXPECT_FALSE(stats(d + "/recost_same/stats.json").contains("recost"));
  // The recorded arch's costs differ from the tiler's: the comparison above is not vacuous.
  EXPECT_NE(stats(d + "/rec/stats.json")["frame"]["cycles"], stats(d + "/live/stats.json")["frame"]["cycles"]);
  const auto cfg = nlohmann::json::parse(slurp(d + "/recost/config.json"));
  EXPECT_EQ(cfg["arch"]["parameters"]["model.fidelity"]["value"], "detailed");
  EXPECT_EQ(cfg["arch"]["parameters"]["model.fidelity"]["set_by"], "--fidelity");
}

TEST(Recost, FidelityFlagIsCheckedAndOverridesThePreset) {
  const std::string d = tmp_dir("recost/fidelity");
  fs::remove_all(d);
  fs::create_directories(d);
  Result bad = tessera("run --width 32 --height 32 --fidelity exact --out " + d + "/bad", d);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--fidelity"), std::string::npos);
  EXPECT_NE(bad.err.find("exact"), std::string::npos);
  EXPECT_FALSE(fs::exists(d + "/bad/stats.json"));
  Result nodir = tessera("run --width 32 --height 32 --out " + d + "/nodir --record-events " + d + "/no/such/x.tsev", d);
  EXPECT_EQ(nodir.code, 2);
  EXPECT_NE(nodir.err.find("--record-events"), std::string::npos);
  EXPECT_FALSE(fs::exists(d + "/nodir/stats.json"));
  ASSERT_EQ(tessera("run --width 32 --height 32 --fidelity detailed --out " + d + "/ok", d).code, 0);
  const auto cfg = nlohmann::json::parse(slurp(d + "/ok/config.json"));
  EXPECT_EQ(cfg["arch"]["parameters"]["model.fidelity"]["value"], "detailed");
}

TEST(Recost, SampledFramesClusterCostTwoAndEstimateTheTotal) {
  // Four frames of a static scene are functionally identical. The first frame starts from cold model
  // state and is a stratum of its own; frames 1-3 form one cluster, two of them costed (detailed), the
  // third given their costs: 2 clusters, 3 frames costed. desktop-imr keeps no state across frames: every
  // frame's stats equal the detailed re-cost's, exact total, zero interval. (The interval's coverage on a
  // varying population is tested in test_sampling.)
  const std::string d = tmp_dir("recost/sampled");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run --width 64 --height 48 --frames 4 --arch desktop-imr,mali-g710-like --out " + d +
                        "/rec --record-events " + ev, d).code, 0);
  ASSERT_EQ(tessera("recost " + ev + " --fidelity detailed --out " + d + "/det", d).code, 0);
  ASSERT_EQ(tessera("recost " + ev + " --fidelity sampled --out " + d + "/smp", d).code, 0);
  for (const std::string arch : {"desktop-imr", "mali-g710-like"}) {
    const auto det = stats(d + "/det/" + arch + "/stats.json"), smp = stats(d + "/smp/" + arch + "/stats.json");
    const auto& s = smp["sampling"];
    EXPECT_EQ(s["clusters"], 2);
    EXPECT_EQ(s["frames_costed"], 3);
    EXPECT_EQ(s["costed_frames"][0], 0);
    double cycles = 0, dram = 0;
    for (const auto& f : det["frames"]) {
      cycles += f["frame_counters"]["cycles"].get<double>();
      dram += f["frame_counters"]["dram_read_bytes"].get<double>() + f["frame_counters"]["dram_write_bytes"].get<double>();
    }
    if (arch == "desktop-imr") {
      EXPECT_EQ(det["frames"], smp["frames"]);
      EXPECT_EQ(s["frames_cycles_ci95"].get<double>(), 0.0);
      EXPECT_EQ(s["frames_dram_bytes_ci95"].get<double>(), 0.0);
      EXPECT_NEAR(s["frames_cycles"].get<double>(), cycles, 4 * 0.5);  // stats round each frame's cycles
      EXPECT_EQ(s["frames_dram_bytes"].get<double>(), dram);
      continue;
    }
    // mali-g710-like carries state across frames (caches, transaction-elimination signatures), so frames
    // 1-3 cost a little differently. The costed frames are 0, a, b (replayed in order, so a and b see the
    // same history as in the run): the stratified estimate in closed form from the detailed per-frame
    // costs is f0 + 3 (fa + fb) / 2, variance 3^2 (1 - 2/3) s^2 / 2 with s^2 = (fa - fb)^2 / 2, one degree of
    // freedom (t = 12.706): half-width 12.706 * sqrt(0.75) * |fa - fb|.
    ASSERT_EQ(s["costed_frames"].size(), 3u);
    const int a = s["costed_frames"][1], b = s["costed_frames"][2];
    auto fc = [&](int f) { return det["frames"][f]["frame_counters"]["cycles"].get<double>(); };
    auto fd = [&](int f) {
      return det["frames"][f]["frame_counters"]["dram_read_bytes"].get<double>() + det["frames"][f]["frame_counters"]["dram_write_bytes"].get<double>();
    };
    const double k = 12.706 * std::sqrt(0.75);
    // Cycles in stats are rounded per frame (0.5 each): 2 on the total, k * 1 on the half-width.
    EXPECT_NEAR(s["frames_cycles"].get<double>(), fc(0) + 1.5 * (fc(a) + fc(b)), 2.0);
    EXPECT_NEAR(s["frames_cycles_ci95"].get<double>(), k * std::abs(fc(a) - fc(b)), k * 1.0);
    EXPECT_DOUBLE_EQ(s["frames_dram_bytes"].get<double>(), fd(0) + 1.5 * (fd(a) + fd(b)));
    EXPECT_NEAR(s["frames_dram_bytes_ci95"].get<double>(), k * std::abs(fd(a) - fd(b)), 1e-3 * k);
  }
  const auto cfg = nlohmann::json::parse(slurp(d + "/smp/desktop-imr/config.json"));
  EXPECT_EQ(cfg["arch"]["parameters"]["model.fidelity"]["set_by"], "--fidelity sampled");
  // On run, sampled means tile sampling inside the passes (model.fidelity = sampled).
  const Result r = tessera("run --width 32 --height 32 --fidelity sampled --out " + d + "/run_sampled", d);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto run_cfg = nlohmann::json::parse(slurp(d + "/run_sampled/config.json"));
  EXPECT_EQ(run_cfg["arch"]["parameters"]["model.fidelity"]["value"], "sampled");
  EXPECT_EQ(tessera("recost " + ev + " --fidelity sampled --sampling-threshold -1 --out " + d + "/bad", d).code, 2);
}

// One line on stderr, exit 2, no output directory.
void expect_refused(const std::string& file, const std::string& d, const std::string& what) {
  fs::remove_all(d + "/out");
  Result r = tessera("recost " + file + " --out " + d + "/out", d);
  EXPECT_EQ(r.code, 2) << what;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << what << ": " << r.err;
  EXPECT_NE(r.err.find(file), std::string::npos) << what << ": " << r.err;
  EXPECT_FALSE(fs::exists(d + "/out/stats.json")) << what;
}

TEST(Recost, DamagedTruncatedAndWrongVersionFilesAreRefused) {
  const std::string d = tmp_dir("recost/damaged");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run --width 48 --height 32 --out " + d + "/rec --record-events " + ev, d).code, 0);
  const std::string good = slurp(ev);
  ASSERT_GT(good.size(), 200u);
  auto write = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(d + "/" + name, std::ios::binary) << bytes;
    return d + "/" + name;
  };
  std::string truncated = good.substr(0, good.size() - 17);
  expect_refused(write("truncated.tsev", truncated), d, "truncated");
  expect_refused(write("header_only.tsev", good.substr(0, 40)), d, "cut in the header");
  std::string flipped = good;
  flipped[flipped.size() / 2] ^= 0x10;
  expect_refused(write("flipped.tsev", flipped), d, "a flipped bit in the events");
  std::string version = good;
  version[8] = 9;  // u32 version at offset 8
  expect_refused(write("version.tsev", version), d, "unknown version");
  const Result v = tessera("recost " + d + "/version.tsev --out " + d + "/out", d);
  EXPECT_NE(v.err.find("version 9"), std::string::npos) << v.err;
  expect_refused(write("magic.tsev", "not a tsev file at all"), d, "bad magic");
  expect_refused(d + "/missing.tsev", d, "missing file");
  // A flipped bit in each section of its own: the tile ops, the views and the fast inputs (the last
  // three; header: per section u64 offset, u64 stored bytes, u64 raw bytes, u32 CRC-32C from offset 16).
  ASSERT_EQ(uint8_t(good[8]), 6u);  // the current format (6: version 5's layout plus the buffer-write op)
  ASSERT_EQ(uint8_t(good[12]), 6u);
  const char* names[] = {"tiles", "views", "fast_inputs"};
  for (int k = 3; k < 6; ++k) {
    uint64_t off = 0, n = 0;
    std::memcpy(&off, good.data() + 16 + 28 * k, 8);
    std::memcpy(&n, good.data() + 16 + 28 * k + 8, 8);
    ASSERT_GT(n, 0u) << names[k - 3];
    ASSERT_LE(off + n, good.size());
    std::string bad = good;
    bad[size_t(off + n / 2)] ^= 0x04;
    expect_refused(write(std::string("flipped_") + names[k - 3] + ".tsev", bad), d, names[k - 3]);
  }
  // The untouched file still works.
  EXPECT_EQ(tessera("recost " + ev + " --out " + d + "/fine", d).code, 0);
}

// Rewrites the fast-inputs section of a version-5 or 6 file (the last section, stored as it is) with `edit`
// applied to each (key, blob) in order (an edit that empties the key drops the item), then its sizes and
// checksums, so only what `edit` changed is wrong.
void rewrite_fast_inputs(std::string& f, const std::function<void(std::string&, std::vector<uint8_t>&)>& edit) {
  ASSERT_EQ(uint8_t(f[8]), 6u);  // version 6 has version 5's sections
  ASSERT_EQ(uint8_t(f[12]), 6u);
  const size_t at = 16 + 28 * 5;  // the last section: fast inputs
  uint64_t off = 0, n = 0, raw = 0;
  std::memcpy(&off, f.data() + at, 8), std::memcpy(&n, f.data() + at + 8, 8), std::memcpy(&raw, f.data() + at + 16, 8);
  ASSERT_EQ(off + n, f.size());
  ASSERT_EQ(n, raw);
  const std::vector<uint8_t> in(f.begin() + long(off), f.end());
  size_t p = 0;
  auto get = [&] {
    uint64_t v = 0;
    for (int sh = 0;; sh += 7) {
      const uint8_t c = in.at(p++);
      v |= uint64_t(c & 0x7F) << sh;
      if (!(c & 0x80)) return v;
    }
  };
  std::vector<uint8_t> out;
  auto put = [&](uint64_t v) {
    for (; v >= 0x80; v >>= 7) out.push_back(uint8_t(v) | 0x80);
    out.push_back(uint8_t(v));
  };
  const uint64_t items = get();
  std::vector<uint8_t> body;
  uint64_t kept = 0;
  for (uint64_t k = 0; k < items; ++k) {
    const uint64_t pass = get();
    const uint64_t kn = get();
    std::string key(in.begin() + long(p), in.begin() + long(p + kn));
    p += kn;
    const uint64_t bn = get();
    std::vector<uint8_t> blob(in.begin() + long(p), in.begin() + long(p + bn));
    p += bn;
    edit(key, blob);
    if (key.empty()) continue;
    std::swap(out, body);
    put(pass), put(key.size());
    out.insert(out.end(), key.begin(), key.end());
    put(blob.size());
    out.insert(out.end(), blob.begin(), blob.end());
    std::swap(out, body);
    ++kept;
  }
  put(kept);
  out.insert(out.end(), body.begin(), body.end());
  f.resize(off);
  f.append(reinterpret_cast<const char*>(out.data()), out.size());
  const uint64_t stored = out.size(), raw_n = out.size();
  const uint32_t sc = crc5(out.data(), out.size());
  std::memcpy(f.data() + at + 8, &stored, 8), std::memcpy(f.data() + at + 16, &raw_n, 8), std::memcpy(f.data() + at + 24, &sc, 4);
  const size_t head = 16 + 28 * 6;
  const uint32_t hc = crc5(f.data(), head);
  std::memcpy(f.data() + head, &hc, 4);
}

TEST(Recost, FastInputsThatDoNotDecodeAreRefused) {
  // A fast-inputs section with valid checksums whose first render blob is one byte short: the model
  // that decodes it refuses the file (one line naming it, exit 2), rather than costing from garbage.
  const std::string d = tmp_dir("recost/bad_blob");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run --width 48 --height 32 --out " + d + "/rec --record-events " + ev, d).code, 0);
  std::string f = slurp(ev);
  bool cut = false;
  rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (!cut && key.rfind("render/v4", 0) == 0) blob.pop_back(), cut = true;
  });
  ASSERT_TRUE(cut);
  const std::string bad = d + "/bad_blob.tsev";
  std::ofstream(bad, std::ios::binary) << f;
  expect_refused(bad, d, "a fast-inputs blob that does not decode");
  const Result r = tessera("recost " + bad + " --out " + d + "/out", d);
  EXPECT_NE(r.err.find("fast inputs of pass"), std::string::npos) << r.err;
}

TEST(Recost, DamagedDvsLinesAreRefused) {
  // dvs-lines/v2 (fetched lines, surviving lines, then the runs of re-fetch distances) with a byte after
  // it, with more surviving lines than fetched ones, or without its last byte (the last run's count):
  // refused with one line naming the pass (exit 2).
  const std::string d = tmp_dir("recost/dvs_lines");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run " + kSmall + " --arch apple-like --arch-set geometry.mode=dvs --out " + d + "/rec --record-events " + ev, d).code, 0);
  const std::string good = slurp(ev);
  for (const int change : {0, 1, 2}) {
    std::string f = good;
    size_t blobs = 0;
    bool done = false;
    rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>& blob) {
      if (key.rfind("dvs-lines/v2 l2_line=", 0) != 0) return;
      ++blobs;
      if (done || blob.empty()) return;
      if (change == 0) blob.push_back(0);
      else if (change == 1) {  // the fetched lines as they were, then 2^63 - 1 surviving lines
        size_t n = 1;
        while (blob.at(n - 1) & 0x80) ++n;
        blob.resize(n);
        blob.insert(blob.end(), 8, uint8_t(0xFF));
        blob.push_back(0x7F);
      } else {
        blob.pop_back();
      }
      done = true;
    });
    EXPECT_GT(blobs, 0u);
    ASSERT_TRUE(done);
    const std::string bad = d + "/bad.tsev";
    std::ofstream(bad, std::ios::binary) << f;
    expect_refused(bad, d, "a damaged dvs-lines/v2 blob");
    const Result r = tessera("recost " + bad + " --out " + d + "/out", d);
    EXPECT_NE(r.err.find("fast inputs of pass"), std::string::npos) << r.err;
  }
}

TEST(Recost, DvsLinesV1FromAnOlderRecordingStillRead) {
  // A recording from before dvs-lines/v2 holds dvs-lines/v1 (fetched, then surviving lines) under
  // "dvs-lines/v1 l2_line=N of <render key>": written here from each v2 blob's first two varints. The
  // re-cost reads it (exit 0; the share alone, every first re-fetch at D - 1 as before), and refuses a
  // damaged one (a byte after).
  const std::string d = tmp_dir("recost/dvs_lines_v1");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run " + kSmall + " --arch apple-like --arch-set geometry.mode=dvs --out " + d + "/rec --record-events " + ev, d).code, 0);
  for (const bool damage : {false, true}) {
    std::string f = slurp(ev);
    size_t blobs = 0;
    rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>& blob) {
      if (key.rfind("dvs-lines/v2 l2_line=", 0) != 0) return;
      ++blobs;
      const size_t sp = key.find(' ', std::string("dvs-lines/v2 ").size()), of = key.find(" of ");
      key = "dvs-lines/v1 " + key.substr(13, sp - 13) + key.substr(of);
      size_t n = 0;
      for (int v = 0; v < 2; ++v) {
        while (blob.at(n) & 0x80) ++n;
        ++n;
      }
      blob.resize(n);
      if (damage) blob.push_back(0);
    });
    EXPECT_GT(blobs, 0u);
    const std::string old = d + "/v1.tsev";
    std::ofstream(old, std::ios::binary) << f;
    if (damage) {
      expect_refused(old, d, "a damaged dvs-lines/v1 blob");
    } else {
      fs::remove_all(d + "/out");
      EXPECT_EQ(tessera("recost " + old + " --out " + d + "/out", d).code, 0);
      EXPECT_TRUE(fs::exists(d + "/out/stats.json"));
    }
  }
}

TEST(Recost, PerAttachmentFragmentsMissingOrDamaged) {
  // The helmet's merged pass (pass 0) on desktop-imr and Adreno sysmem, recorded at fast: a targets/v1
  // blob per render key (their cost grids differ) for pass 0, none for the one-subpass tonemap pass.
  const std::string d = tmp_dir("recost/targets");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run " + kHelmetMerged + " --arch desktop-imr,adreno-740-like --out " + d + "/live --record-events " + ev, d).code, 0);
  const std::string good = slurp(ev);
  // Without the key (a file from before it): pass 0 replays its streams, the tonemap pass does not; the
  // stats still equal the run's.
  std::string f = good;
  int dropped = 0;
  rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>&) {
    if (key.rfind("targets/v1 of render/v4", 0) == 0) key.clear(), ++dropped;
  });
  EXPECT_GE(dropped, 1);
  const std::string old = d + "/no_targets.tsev";
  std::ofstream(old, std::ios::binary) << f;
  fs::remove_all(d + "/old");
  const Result r = tessera("recost " + old + " --out " + d + "/old", d);
  ASSERT_EQ(r.code, 0);
  EXPECT_EQ(fast_passes(r.out), std::make_pair(1L, 2L)) << r.out;
  for (const std::string arch : {"desktop-imr", "adreno-740-like"})
    EXPECT_EQ(stats(d + "/live/" + arch + "/stats.json"), stats(d + "/old/" + arch + "/stats.json")) << arch;
  // A blob a byte short, or with a byte after it: refused with one line naming the pass.
  for (const int change : {-1, +1}) {
    f = good;
    bool done = false;
    rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>& blob) {
      if (done || key.rfind("targets/v1", 0) != 0) return;
      if (change < 0) blob.pop_back();
      else blob.push_back(0);
      done = true;
    });
    ASSERT_TRUE(done);
    const std::string bad = d + "/bad_targets.tsev";
    std::ofstream(bad, std::ios::binary) << f;
    expect_refused(bad, d, "a damaged targets/v1 blob");
    const Result b = tessera("recost " + bad + " --out " + d + "/out", d);
    EXPECT_NE(b.err.find("fast inputs of pass 0"), std::string::npos) << b.err;
  }
}

TEST(Recost, GeometryBlobByHand) {
  using namespace tessera::arch;
  // Two draws (an indexed one of 3 shaded vertices, 1 instance; a dispatch: -1, unknown, 0 instances),
  // a known fetch whose only non-zero sum is index_accessed = 2.0 (IEEE-754 0x4000000000000000 = 2^62:
  // nine varint bytes, eight 0x80 and 0x40), index reuse lines {0, 0, 5} (runs (0, 2), (5, 1)), no
  // vertex reuse lines. Bytes: 2 | 6 1 1 (zigzag 3 = 6) | 1 0 0 (zigzag -1 = 1) | 1 | 0, 2^62, 0 0 0 0 |
  // 2, 0 2, 5 1 | 0: 1 + 3 + 3 + 1 + 14 + 5 + 1 = 28 bytes.
  ObservingModel::GeometryFetch g;
  g.known = true;
  g.index_accessed = 2.0;
  g.index_reuse_lines = {0, 0, 5};
  const std::vector<uint8_t> b = encode_geometry({{3, true, 1}, {-1, false, 0}}, g);
  const std::vector<uint8_t> want = {2, 6, 1, 1, 1, 0, 0, 1, 0, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x40,
                                     0, 0, 0, 0, 2, 0, 2, 5, 1, 0};
  EXPECT_EQ(b, want);
  ObservingModel::GeometryFetch back;
  const std::vector<GeometryDraw> d = decode_geometry(b, 2, "by hand", back);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d[0].vertices_shaded, 3);
  EXPECT_TRUE(d[0].fetch_known);
  EXPECT_EQ(d[0].fetch_instances, 1u);
  EXPECT_EQ(d[1].vertices_shaded, -1);
  EXPECT_FALSE(d[1].fetch_known);
  EXPECT_TRUE(back.known);
  EXPECT_EQ(back.index_accessed, 2.0);
  EXPECT_EQ(back.vertex_distinct, 0.0);
  EXPECT_EQ(back.index_reuse_lines, (std::vector<uint32_t>{0, 0, 5}));
  EXPECT_TRUE(back.vertex_reuse_lines.empty());
  // Refused: another draw count, a byte short, a byte after, a run of length 0, a run repeating the value
  // before it (the list would not be in runs), a fetch_known of 2.
  EXPECT_THROW(decode_geometry(b, 3, "by hand", back), tessera::InputError);
  std::vector<uint8_t> cut(b.begin(), b.end() - 1), more = b, empty_run = b, repeated = b, known2 = b;
  more.push_back(0);
  empty_run[24] = 0;  // run (0, 2) -> (0, 0)
  repeated[25] = 0;   // run (5, 1) -> (0 + 0, 1): the value of the run before
  known2[2] = 2;
  for (const auto* x : {&cut, &more, &empty_run, &repeated, &known2})
    EXPECT_THROW(decode_geometry(*x, 2, "by hand", back), tessera::InputError);
  // The binned-data replay's blob: argument count, arguments, then the two results.
  EXPECT_EQ(encode_binned({16, 300}, 128, 0), (std::vector<uint8_t>{2, 16, 0xAC, 0x02, 128, 0x01, 0}));
}

TEST(Recost, GeometryAndBinnedFastInputsAreUsedAndOptional) {
  // A fast recording on desktop-imr and mali-g710-like has, per render pass, one geometry/v1 blob per
  // (L2 line, post-transform cache) pair and a binned/v1 blob for the tiler's binned pass.
  const std::string d = tmp_dir("recost/geometry");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  const std::string archs = "desktop-imr,mali-g710-like";
  ASSERT_EQ(tessera("run " + kSmall + " --arch " + archs + " --out " + d + "/live --record-events " + ev, d).code, 0);
  const std::string good = slurp(ev);
  auto recost_equals_run = [&](const std::string& file, const std::string& what) {
    fs::remove_all(d + "/rc");
    const Result r = tessera("recost " + file + " --out " + d + "/rc", d);
    ASSERT_EQ(r.code, 0) << what << ": " << r.err;
    for (const std::string arch : {"desktop-imr", "mali-g710-like"})
      EXPECT_EQ(stats(d + "/live/" + arch + "/stats.json"), stats(d + "/rc/" + arch + "/stats.json")) << what << ", " << arch;
  };
  std::string f = good;
  int geometry = 0, binned = 0;
  rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>&) {
    if (key.rfind("geometry/v1 l2_line=", 0) == 0) ++geometry, key.clear();
    else if (key.rfind("binned/v1 of surfaces/v1 config=", 0) == 0) ++binned, key.clear();
  });
  EXPECT_GE(geometry, 1);
  EXPECT_GE(binned, 1);
  recost_equals_run(ev, "as recorded");
  // Without both (a file from before session 12): computed from the recorded draws and primitives.
  const std::string old = d + "/old.tsev";
  std::ofstream(old, std::ios::binary) << f;
  recost_equals_run(old, "without geometry/v1 and binned/v1");
  // A binned blob whose recorded arguments differ from the pass's is not used (computed instead).
  f = good;
  bool changed = false;
  rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (changed || key.rfind("binned/v1", 0) != 0) return;
    ASSERT_GE(blob.size(), 2u);
    blob[1] ^= 0x01;  // tile_w: a one-byte varint, another value
    changed = true;
  });
  ASSERT_TRUE(changed);
  const std::string other = d + "/other_args.tsev";
  std::ofstream(other, std::ios::binary) << f;
  recost_equals_run(other, "binned/v1 of other arguments");
  // Its result is what the recost charges: 64 B more parameter-buffer misses in the blob are exactly 64 B
  // more of the pass's parameter_buffer DRAM reads (cost.add_read of the result, nothing else from it).
  f = good;
  changed = false;
  rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (changed || key.rfind("binned/v1", 0) != 0) return;
    std::vector<uint64_t> args;
    uint64_t pb = 0, vx = 0;
    tessera::arch::decode_binned(blob, args, pb, vx, "test");
    blob = tessera::arch::encode_binned(args, pb + 64, vx);
    changed = true;
  });
  ASSERT_TRUE(changed);
  const std::string more = d + "/more_pb.tsev";
  std::ofstream(more, std::ios::binary) << f;
  fs::remove_all(d + "/rc");
  ASSERT_EQ(tessera("recost " + more + " --out " + d + "/rc", d).code, 0);
  const auto live = nlohmann::json::parse(slurp(d + "/live/mali-g710-like/stats.json"));
  const auto rc = nlohmann::json::parse(slurp(d + "/rc/mali-g710-like/stats.json"));
  EXPECT_EQ(rc["frame"]["dram_bytes"]["parameter_buffer"].get<uint64_t>(),
            live["frame"]["dram_bytes"]["parameter_buffer"].get<uint64_t>() + 64);
  // A geometry blob with a byte after it: refused with one line naming the pass.
  f = good;
  changed = false;
  rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (!changed && key.rfind("geometry/v1", 0) == 0) blob.push_back(0), changed = true;
  });
  ASSERT_TRUE(changed);
  const std::string bad = d + "/bad_geometry.tsev";
  std::ofstream(bad, std::ios::binary) << f;
  expect_refused(bad, d, "a damaged geometry/v1 blob");
  const Result b = tessera("recost " + bad + " --out " + d + "/out", d);
  EXPECT_NE(b.err.find("fast inputs of pass"), std::string::npos) << b.err;
}

TEST(Recost, ASurfaceWriteThatDoesNotMatchItsPassIsRefused) {
  // A recorded surface write (compression / transaction elimination of a stored attachment) carries the
  // call's arguments; one whose texture address differs from the pass's store is refused with one line
  // naming the file and the pass (exit 2), and no output folder is made.
  const std::string d = tmp_dir("recost/bad_surface");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run --width 48 --height 32 --out " + d + "/rec --record-events " + ev, d).code, 0);
  std::string f = slurp(ev);
  bool changed = false;
  rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>& blob) {
    // A surfaces blob: per write, varint argument count, then the arguments (texture address first).
    if (changed || key.rfind("surfaces/v1", 0) != 0 || blob.size() < 2) return;
    ASSERT_GE(blob[0], 1u);
    blob[1] ^= 0x01;  // the address's lowest bits: same varint length, another texture address
    changed = true;
  });
  ASSERT_TRUE(changed);
  const std::string bad = d + "/bad_surface.tsev";
  std::ofstream(bad, std::ios::binary) << f;
  fs::remove_all(d + "/out");
  const Result r = tessera("recost " + bad + " --out " + d + "/out", d);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(bad + ": fast inputs of pass "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("a recorded surface write does not match the pass's"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(d + "/out"));
  // The same file with the byte put back is accepted: the refusal is the argument check's.
  std::string fixed = slurp(ev);
  rewrite_fast_inputs(fixed, [](std::string&, std::vector<uint8_t>&) {});
  std::ofstream(d + "/fixed.tsev", std::ios::binary) << fixed;
  EXPECT_EQ(tessera("recost " + d + "/fixed.tsev --out " + d + "/fixed", d).code, 0);
}

// Inflates section k (deflated in version 5: tiles 3, views 4) of a version-5 or 6 file, applies `edit` to
// its raw bytes and writes it back with its sizes, the later sections' offsets and the checksums.
void rewrite_section(std::string& f, int k, const std::function<void(std::vector<uint8_t>&)>& edit) {
  ASSERT_EQ(uint8_t(f[8]), 6u);
  ASSERT_EQ(uint8_t(f[12]), 6u);
  ASSERT_TRUE(k == 3 || k == 4);
  auto field = [&](int s, int w) { uint64_t v = 0; std::memcpy(&v, f.data() + 16 + 28 * s + 8 * w, 8); return v; };
  const uint64_t off = field(k, 0), n = field(k, 1), raw = field(k, 2);
  std::vector<uint8_t> in(raw);
  uLongf in_n = uLongf(raw);
  ASSERT_EQ(uncompress(in.data(), &in_n, reinterpret_cast<const Bytef*>(f.data() + off), uLong(n)), Z_OK);
  edit(in);
  std::vector<uint8_t> z(compressBound(uLong(in.size())));
  uLongf zn = uLongf(z.size());
  ASSERT_EQ(compress2(z.data(), &zn, in.data(), uLong(in.size()), 6), Z_OK);
  std::string out = f.substr(0, off) + std::string(reinterpret_cast<const char*>(z.data()), zn) + f.substr(off + n);
  const uint64_t stored = zn, raw_n = in.size();
  const uint32_t sc = crc5(z.data(), zn);
  std::memcpy(out.data() + 16 + 28 * k + 8, &stored, 8), std::memcpy(out.data() + 16 + 28 * k + 16, &raw_n, 8);
  std::memcpy(out.data() + 16 + 28 * k + 24, &sc, 4);
  for (int s = k + 1; s < 6; ++s) {
    const uint64_t moved = field(s, 0) - n + zn;
    std::memcpy(out.data() + 16 + 28 * s, &moved, 8);
  }
  const size_t head = 16 + 28 * 6;
  const uint32_t hc = crc5(out.data(), head);
  std::memcpy(out.data() + head, &hc, 4);
  f = out;
}

// Walks the tile ops (tiles section) and calls `at` with each kOpBuffers op's position and the position
// of its bytes-per-read varint. Op layout: traces/events.cpp (sink 1; quad 2: x, y, bits, 8 bytes of
// depth when bit 8, counters; texels 3 and buffers 5: count, bytes, count deltas; tile 4: 5 words, counters).
void each_buffer_op(const std::vector<uint8_t>& t, const std::function<void(size_t, size_t)>& at) {
  size_t p = 0;
  auto v = [&] {
    uint64_t x = 0;
    for (int sh = 0;; sh += 7) {
      const uint8_t c = t.at(p++);
      x |= uint64_t(c & 0x7F) << sh;
      if (!(c & 0x80)) return x;
    }
  };
  auto counters = [&] {
    const uint64_t mask = v();
    for (int b = 0; b < 64; ++b)
      if (mask >> b & 1) v();
  };
  while (p < t.size()) {
    const size_t op_at = p;
    const uint8_t op = t[p++];
    if (op == 1) continue;
    if (op == 2) {
      v(), v();
      const uint64_t bits = v();
      if (bits >> 8 & 1) p += 8;
      counters();
    } else if (op == 3 || op == 5) {
      const uint64_t count = v();
      const size_t bytes_at = p;
      v();
      for (uint64_t i = 0; i < count; ++i) v();
      if (op == 5) at(op_at, bytes_at);
    } else if (op == 4) {
      for (int i = 0; i < 5; ++i) v();
      counters();
    } else {
      FAIL() << "unknown tile op " << int(op) << " at " << op_at;
    }
  }
}

TEST(Recost, DamagedBufferReadsAndTheirMetaAreRefused) {
  // A buffer-read op whose bytes per read is 0 (the section's checksums made valid again) and a meta
  // buffer_reads that is not a boolean: each refused with one line, exit 2; the file rewritten without
  // a change is accepted.
  const std::string d = tmp_dir("recost/bad_buffer_reads");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run " + kSmall + " --workload forward-plus --fidelity detailed --out " + d + "/rec --record-events " + ev, d).code, 0);
  const std::string good = slurp(ev);
  std::string zero = good;
  bool changed = false;
  rewrite_section(zero, 3, [&](std::vector<uint8_t>& t) {
    each_buffer_op(t, [&](size_t, size_t bytes_at) {
      if (changed || t[bytes_at] == 0 || (t[bytes_at] & 0x80)) return;
      t[bytes_at] = 0, changed = true;  // one-byte varint: the same length
    });
  });
  ASSERT_TRUE(changed);
  std::ofstream(d + "/zero.tsev", std::ios::binary) << zero;
  expect_refused(d + "/zero.tsev", d, "a buffer read of 0 bytes");
  const Result r = tessera("recost " + d + "/zero.tsev --out " + d + "/out", d);
  EXPECT_NE(r.err.find("buffer read of 0 bytes"), std::string::npos) << r.err;
  std::string same = good;
  rewrite_section(same, 3, [](std::vector<uint8_t>&) {});
  std::ofstream(d + "/same.tsev", std::ios::binary) << same;
  EXPECT_EQ(tessera("recost " + d + "/same.tsev --out " + d + "/same", d).code, 0);
  EXPECT_EQ(stats(d + "/rec/stats.json"), stats(d + "/same/stats.json"));
  // Meta (section 0, stored as it is): "buffer_reads":true -> "buffer_reads":1234, the same length.
  std::string meta = good;
  uint64_t off = 0, n = 0;
  std::memcpy(&off, meta.data() + 16, 8), std::memcpy(&n, meta.data() + 24, 8);
  const size_t at = meta.find("\"buffer_reads\":true", off);
  ASSERT_NE(at, std::string::npos);
  ASSERT_LT(at, off + n);
  meta.replace(at + 15, 4, "1234");
  const uint32_t sc = crc5(meta.data() + off, n);
  std::memcpy(meta.data() + 16 + 24, &sc, 4);
  const uint32_t hc = crc5(meta.data(), 16 + 28 * 6);
  std::memcpy(meta.data() + 16 + 28 * 6, &hc, 4);
  std::ofstream(d + "/meta.tsev", std::ios::binary) << meta;
  expect_refused(d + "/meta.tsev", d, "meta buffer_reads not a boolean");
  const Result m = tessera("recost " + d + "/meta.tsev --out " + d + "/out", d);
  EXPECT_NE(m.err.find("buffer_reads is not true or false"), std::string::npos) << m.err;
}

TEST(Recost, ComputeBufferFirstLevelMissesAreRecordedAndChecked) {
  // A fast Forward+ recording keeps, per compute pass whose buffer reads all came with an address, the
  // chunks' first-level figures (buffer-l1/v1: addressed bytes, first-level misses, new lines, re-reference
  // distances, conflict misses); the re-cost equals the run. A byte after the blob, or a blob whose new
  // lines exceed its misses (a cold first level misses each new line), is refused: one line, exit 2.
  const std::string d = tmp_dir("recost/buffer_l1");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run " + kSmall + " --workload forward-plus --arch adreno-740-like --out " + d + "/rec --record-events " + ev, d).code, 0);
  const std::string good = slurp(ev);
  ASSERT_EQ(tessera("recost " + ev + " --out " + d + "/same", d).code, 0);
  EXPECT_EQ(stats(d + "/rec/stats.json"), stats(d + "/same/stats.json"));
  size_t blobs = 0;
  std::string after = good, impossible = good;
  rewrite_fast_inputs(after, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (key.rfind("buffer-l1/v1 of compute/", 0) != 0) return;
    if (blobs++ == 0) blob.push_back(0);
  });
  EXPECT_GE(blobs, 1u);  // light_culling at least
  std::ofstream(d + "/after.tsev", std::ios::binary) << after;
  expect_refused(d + "/after.tsev", d, "a byte after the buffer first-level misses");
  Result r = tessera("recost " + d + "/after.tsev --out " + d + "/out", d);
  EXPECT_NE(r.err.find("bytes after the buffer first-level misses"), std::string::npos) << r.err;
  bool changed = false;
  rewrite_fast_inputs(impossible, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (changed || key.rfind("buffer-l1/v1 of compute/", 0) != 0) return;
    // addressed, misses, new lines, ...: misses 0 (one byte) in place of its varint.
    size_t p = 0;
    while (blob.at(p) & 0x80) ++p;
    size_t q = p + 1;
    while (blob.at(q) & 0x80) ++q;
    blob.erase(blob.begin() + long(p + 1), blob.begin() + long(q + 1));
    blob.insert(blob.begin() + long(p + 1), uint8_t(0));
    changed = true;
  });
  ASSERT_TRUE(changed);
  std::ofstream(d + "/impossible.tsev", std::ios::binary) << impossible;
  expect_refused(d + "/impossible.tsev", d, "new lines beyond the first-level misses");
  r = tessera("recost " + d + "/impossible.tsev --out " + d + "/out", d);
  EXPECT_NE(r.err.find("buffer first-level misses impossible"), std::string::npos) << r.err;
}

TEST(Recost, RecordedL2TablesAreUsedAndChecked) {
  // A fast recording keeps, per pass, the fast texture L2's table (l2-table/v1: per texture and stack
  // distance its accesses; it depends only on the recorded misses, the L2 line and the textures'
  // addresses) and distinct lines (l2-distinct/v1), not the distances themselves, and a fast re-cost
  // sums the table instead of recomputing it: one cold access of the file's first table made distance 0
  // (a hit) lowers the re-cost's texture bytes; a distance as long as the accesses, or a distinct count
  // of 0 for a pass with accesses, is refused with one line naming the file and the pass (exit 2).
  const std::string d = tmp_dir("recost/l2_distances");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run --width 48 --height 32 --out " + d + "/rec --record-events " + ev, d).code, 0);
  const std::string good = slurp(ev);
  auto varint_len = [](const std::vector<uint8_t>& b, size_t at) {
    size_t n = 1;
    while (b.at(at + n - 1) & 0x80) ++n;
    return n;
  };
  // A table as (texture code, rows of (distance code, count)), without the reader's checks.
  using Table = std::vector<std::pair<uint64_t, std::vector<std::pair<uint64_t, uint64_t>>>>;
  auto parse = [](const std::vector<uint8_t>& b) {
    size_t p = 0;
    auto get = [&] {
      uint64_t v = 0;
      for (int sh = 0;; sh += 7) {
        const uint8_t c = b.at(p++);
        v |= uint64_t(c & 0x7F) << sh;
        if (!(c & 0x80)) return v;
      }
    };
    Table t(get());
    for (auto& [cls, rows] : t) {
      cls = get();
      rows.resize(get());
      uint64_t code = 0;
      for (auto& [c, n] : rows) code += get(), c = code, n = get();
    }
    return t;
  };
  auto code = [](const Table& t) {
    std::vector<uint8_t> b;
    auto put = [&](uint64_t v) {
      for (; v >= 0x80; v >>= 7) b.push_back(uint8_t(v) | 0x80);
      b.push_back(uint8_t(v));
    };
    put(t.size());
    for (const auto& [cls, rows] : t) {
      put(cls), put(rows.size());
      uint64_t prev = 0;
      for (const auto& [c, n] : rows) put(c - prev), put(n), prev = c;
    }
    return b;
  };
  size_t tables = 0, dist_blobs = 0, distinct_blobs = 0;
  std::string same = good;
  rewrite_fast_inputs(same, [&](std::string& key, std::vector<uint8_t>& blob) {
    tables += key.rfind("l2-table/v1 l2_line=", 0) == 0 && blob.size() > 1;
    dist_blobs += key.rfind("l2-distances/v1", 0) == 0;
    distinct_blobs += key.rfind("l2-distinct/v1 l2_line=", 0) == 0;
    if (key.rfind("l2-table/v1", 0) == 0) {
      EXPECT_EQ(code(parse(blob)), blob) << key;  // the test's coder is the file's
    }
  });
  EXPECT_GT(tables, 0u);
  EXPECT_EQ(dist_blobs, 0u);
  EXPECT_GT(distinct_blobs, 0u);
  // The first texture of the first table whose cold row counts 2 or more: one of them at distance 0.
  std::string warm = good;
  bool changed = false;
  rewrite_fast_inputs(warm, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (changed || key.rfind("l2-table/v1", 0) != 0) return;
    Table t = parse(blob);
    for (auto& [cls, rows] : t) {
      if (rows.empty() || rows[0].first != 0 || rows[0].second < 2) continue;
      --rows[0].second;
      if (rows.size() > 1 && rows[1].first == 1) ++rows[1].second;
      else rows.insert(rows.begin() + 1, {1, 1});
      changed = true;
      break;
    }
    if (changed) blob = code(t);
  });
  ASSERT_TRUE(changed);
  std::ofstream(d + "/warm.tsev", std::ios::binary) << warm;
  ASSERT_EQ(tessera("recost " + d + "/warm.tsev --out " + d + "/warm", d).code, 0);
  const auto run = stats(d + "/rec/stats.json"), warmed = stats(d + "/warm/stats.json");
  EXPECT_LT(warmed["frame"]["dram_bytes"]["texture"].get<double>(), run["frame"]["dram_bytes"]["texture"].get<double>());
  ASSERT_EQ(tessera("recost " + ev + " --out " + d + "/fine", d).code, 0);
  EXPECT_EQ(run, stats(d + "/fine/stats.json"));
  // The last row of a table at a distance of as many lines as the pass has accesses: impossible.
  std::string longer = good;
  changed = false;
  rewrite_fast_inputs(longer, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (changed || key.rfind("l2-table/v1", 0) != 0 || blob.size() < 2) return;
    Table t = parse(blob);
    uint64_t accesses = 0;
    for (const auto& [cls, rows] : t)
      for (const auto& [c, n] : rows) accesses += n;
    t.back().second.back().first = accesses + 1;  // distance code: the distance + 1
    blob = code(t), changed = true;
  });
  ASSERT_TRUE(changed);
  std::ofstream(d + "/longer.tsev", std::ios::binary) << longer;
  expect_refused(d + "/longer.tsev", d, "an impossible stack distance");
  Result r = tessera("recost " + d + "/longer.tsev --out " + d + "/out", d);
  EXPECT_NE(r.err.find("fast inputs of pass"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("an L2 table distance out of order or longer than the accesses"), std::string::npos) << r.err;
  std::string none = good;
  changed = false;
  rewrite_fast_inputs(none, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (changed || key.rfind("l2-distinct/v1", 0) != 0 || blob.empty() || blob[0] == 0) return;
    blob.resize(varint_len(blob, 0) + 1);  // the accesses as they were, then 0 distinct lines
    blob.back() = 0, changed = true;
  });
  ASSERT_TRUE(changed);
  std::ofstream(d + "/none.tsev", std::ios::binary) << none;
  expect_refused(d + "/none.tsev", d, "no distinct lines for a pass with accesses");
  r = tessera("recost " + d + "/none.tsev --out " + d + "/out", d);
  EXPECT_NE(r.err.find("distinct L2 lines"), std::string::npos) << r.err;
  // The footprint's runs (l2-runs/v1: accesses, distinct lines, sum of the runs' squared lengths): a
  // sum below the lines (a run shorter than one line) is impossible.
  std::string shorter = good;
  changed = false;
  size_t runs_blobs = 0;
  rewrite_fast_inputs(shorter, [&](std::string& key, std::vector<uint8_t>& blob) {
    if (key.rfind("l2-runs/v1 l2_line=", 0) != 0) return;
    ++runs_blobs;
    if (changed || blob.empty() || blob[0] == 0) return;
    const size_t a = varint_len(blob, 0), l = varint_len(blob, a);
    blob.resize(a + l + 1);  // the accesses and lines as they were, then a sum of 0
    blob.back() = 0, changed = true;
  });
  EXPECT_GT(runs_blobs, 0u);
  ASSERT_TRUE(changed);
  std::ofstream(d + "/shorter.tsev", std::ios::binary) << shorter;
  expect_refused(d + "/shorter.tsev", d, "runs shorter than a line");
  r = tessera("recost " + d + "/shorter.tsev --out " + d + "/out", d);
  EXPECT_NE(r.err.find("L2 line runs impossible"), std::string::npos) << r.err;
}

TEST(Recost, RenderBlobKeepsTheMissAddressesAfterTheCountsByHand) {
  // render/v4 (format 5): one cost tile, two cache domains; domain 0 has 5 accesses, 3 hits and misses
  // at 64 and 128, domain 1 1 access, 0 hits and a miss at 4096. Per domain: tile, accesses, hits,
  // texel bytes, miss count = 0 5 3 0 2 and 0 1 0 0 1; then the two empty buffer lists (0, 0); then
  // the address block: its byte length and the zigzag deltas running across domains, 64 -> 128 (2 x 64:
  // varint 80 01), 64 -> 128 again, 3968 -> 7936 = 0x1F00 (varint 80 3E): 6 bytes.
  using namespace tessera::arch;
  using tessera::DeferredMisses;
  FragmentResult r;
  r.tiles.resize(1);
  r.domains.resize(2);
  r.domain_tiles = {0, 0};
  r.domains[0].stats.accesses = 5, r.domains[0].stats.hits = 3, r.domains[0].miss_addresses = {64, 128};
  r.domains[1].stats.accesses = 1, r.domains[1].miss_addresses = {4096};
  const std::vector<uint8_t> blob = encode_fragments(r);
  const std::vector<uint8_t> tail = {2, 0, 5, 3, 0, 2, 0, 1, 0, 0, 1, 0, 0, 6, 0x80, 0x01, 0x80, 0x01, 0x80, 0x3E};
  ASSERT_GT(blob.size(), tail.size());
  EXPECT_EQ(std::vector<uint8_t>(blob.end() - long(tail.size()), blob.end()), tail);
  // Decoded: the counts only (no address decoded), and where the addresses are.
  DeferredMisses deferred;
  FragmentResult d = decode_fragments(blob, 1, "test", 4, deferred);
  ASSERT_EQ(d.domains.size(), 2u);
  EXPECT_TRUE(d.domains[0].miss_addresses.empty());
  EXPECT_EQ(d.domains[0].stats.accesses, 5u);
  EXPECT_EQ(d.domains[0].stats.hits, 3u);
  EXPECT_EQ(deferred.counts, (std::vector<uint64_t>{2, 1}));
  EXPECT_EQ(deferred.at, blob.size() - 7);
  decode_miss_addresses(blob, deferred, {&d.domains[0], &d.domains[1]}, "test");
  EXPECT_EQ(d.domains[0].miss_addresses, (std::vector<uint64_t>{64, 128}));
  EXPECT_EQ(d.domains[1].miss_addresses, (std::vector<uint64_t>{4096}));
  // The block one byte short: refused when the counts are read (its length is checked, not its content).
  std::vector<uint8_t> cut = blob;
  cut.pop_back();
  DeferredMisses ignored;
  EXPECT_THROW(decode_fragments(cut, 1, "test", 4, ignored), tessera::InputError);
  // Counts that want more addresses than the block holds (domain 1 says 2): refused once decoded.
  DeferredMisses more = deferred;
  more.counts[1] = 2;
  FragmentResult e = decode_fragments(blob, 1, "test", 4, ignored);
  EXPECT_THROW(decode_miss_addresses(blob, more, {&e.domains[0], &e.domains[1]}, "test"), tessera::InputError);
}

TEST(Recost, MissAddressesAreDecodedOnlyForAModelThatNeedsThem) {
  // A plain fast re-cost reads the recorded L2 table and distinct lines, so it needs only the miss
  // counts; with those two items taken out of the file it makes them again from the recorded miss
  // addresses (decoded then), as the run did: the same stats either way.
  const std::string d = tmp_dir("recost/deferred_misses");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string ev = d + "/run.tsev";
  ASSERT_EQ(tessera("run --width 96 --height 64 --workload deferred --effects ssao --out " + d + "/rec --record-events " + ev, d).code, 0);
  std::string f = slurp(ev);
  size_t dropped = 0, render = 0, compute = 0;
  rewrite_fast_inputs(f, [&](std::string& key, std::vector<uint8_t>&) {
    render += key.rfind("render/v4", 0) == 0;
    compute += key.rfind("compute/v3", 0) == 0;
    if (key.rfind("l2-table/v1", 0) == 0 || key.rfind("l2-distinct/v1", 0) == 0) key.clear(), ++dropped;
  });
  EXPECT_GT(render, 0u);
  EXPECT_GT(compute, 0u);
  EXPECT_GT(dropped, 0u);
  std::ofstream(d + "/no_tables.tsev", std::ios::binary) << f;
  const Result c = tessera("recost " + d + "/no_tables.tsev --out " + d + "/no_tables", d);
  ASSERT_EQ(c.code, 0) << c.err;
  const auto [fast, passes] = fast_passes(c.out);
  EXPECT_EQ(fast, passes) << c.out;
  EXPECT_EQ(stats(d + "/rec/stats.json"), stats(d + "/no_tables/stats.json"));
  ASSERT_EQ(tessera("recost " + ev + " --out " + d + "/fine", d).code, 0);
  EXPECT_EQ(stats(d + "/rec/stats.json"), stats(d + "/fine/stats.json"));
}

TEST(Recost, SectionChecksumsAreCrc32cOnLongBuffers) {
  // Format 5's checksum. Check value of "123456789": 0xE3069283 (CRC-32C's catalogue entry). Any message
  // followed by its CRC-32C (little-endian) has the CRC 0x48674BC7 (the catalogue's residue 0xB798B438,
  // xor the final 0xFFFFFFFF), whatever its length: on long buffers that takes the three-stream loop
  // (3 x 4096-byte blocks) and its joins. And on every length around those blocks, continued or not, the
  // result equals the portable table code's.
  const auto* s = reinterpret_cast<const uint8_t*>("123456789");
  EXPECT_EQ(tessera::crc32c(s, 9), 0xE3069283u);
  std::vector<uint8_t> m(3 * 4096 * 5 + 77);
  for (size_t i = 0; i < m.size(); ++i) m[i] = uint8_t((i * 2654435761u) >> 11);
  for (size_t n : {size_t(0), size_t(100), size_t(3 * 4096), size_t(3 * 4096 * 2 + 5), m.size() - 4}) {
    std::vector<uint8_t> b(m.begin(), m.begin() + long(n));
    const uint32_t c = tessera::crc32c(b.data(), b.size());
    for (int k = 0; k < 4; ++k) b.push_back(uint8_t(c >> (8 * k)));
    EXPECT_EQ(tessera::crc32c(b.data(), b.size()), 0x48674BC7u) << n;
  }
  for (size_t at : {size_t(0), size_t(3)})
    for (size_t n : {size_t(3 * 4096 - 1), size_t(3 * 4096), size_t(3 * 4096 + 9), size_t(6 * 4096 + 8), size_t(9 * 4096 + 1)}) {
      EXPECT_EQ(tessera::crc32c(m.data() + at, n), tessera::crc32c_table(m.data() + at, n)) << at << " " << n;
      EXPECT_EQ(tessera::crc32c(m.data() + at + n, 4096, tessera::crc32c(m.data() + at, n)), tessera::crc32c(m.data() + at, n + 4096))
          << at << " " << n;
    }
}

TEST(Recost, Version4FilesAreStillRead) {
  // tests/data/events_v4_deferred_ssao_64x48.tsev: recorded by the format-4 writer (main at a141eac) with
  // `run --width 64 --height 48 --lights 2 --arch desktop-imr --workload deferred --effects ssao
  // --record-events` (zlib CRC-32 checksums, every section but meta and resources deflated, render/v3 and
  // compute/v2 fast inputs with the miss addresses inline). It re-costs at both fidelities; at fast every
  // pass from the file's fast inputs under their old keys (until a FragTile layout change, whose size the
  // keys name: then those passes replay their tile ops instead, still exact).
  const std::string d = tmp_dir("recost/v4");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string v4 = std::string(TESSERA_SOURCE_DIR) + "/tests/data/events_v4_deferred_ssao_64x48.tsev";
  ASSERT_EQ(slurp(v4).substr(8, 1), std::string(1, '\x04'));
  for (const char* fidelity : {"fast", "detailed"}) {
    const Result c = tessera("recost " + v4 + " --fidelity " + fidelity + " --out " + d + "/" + fidelity, d);
    ASSERT_EQ(c.code, 0) << c.err;
    const auto [fast, passes] = fast_passes(c.out);
    EXPECT_GT(passes, 0) << c.out;
    // Fast: FragTile grew (session 11: touched_blocks, 22 words), so the 4 render passes (gbuffer,
    // lighting, transparent, tonemap) replay their tile ops; the 2 compute passes (ssao, ssao_blur) still
    // come from their compute/v2 fast inputs, which name no FragTile.
    EXPECT_EQ(passes, 6) << c.out;
    EXPECT_EQ(fast, std::string(fidelity) == "fast" ? 2 : 0) << c.out;
    const nlohmann::json st = stats(d + "/" + fidelity + "/stats.json");
    EXPECT_GT(st["frame"]["cycles"].get<double>(), 0.0) << fidelity;
    EXPECT_GT(st["frame"]["dram_bytes"]["texture"].get<double>(), 0.0) << fidelity;
  }
  // A damaged byte in its fast inputs (the last section) is still refused by its CRC-32.
  std::string bad = slurp(v4);
  bad[bad.size() - 10] ^= 0x01;
  std::ofstream(d + "/bad.tsev", std::ios::binary) << bad;
  expect_refused(d + "/bad.tsev", d, "a flipped bit in a version-4 file");
}

TEST(Recost, Version5FilesAreStillRead) {
  // tests/data/events_v5_deferred_ssao_64x48.tsev: recorded by the format-5 writer (main at f3b66a1, session
  // 10's merged tree) with `run --width 64 --height 48 --lights 2 --arch desktop-imr --workload deferred
  // --effects ssao --record-events` (no buffer-write ops, no buffer-writes fast inputs: its shaders write
  // buffers without addresses, which keep the per-byte rule anyway). It re-costs at both fidelities to a live
  // run's figures. At fast its 2 compute passes (ssao, ssao_blur) come from their compute/v3 fast inputs; its
  // 4 render passes (gbuffer, lighting, transparent, tonemap) replay their tile ops, because FragTile grew
  // after it was recorded (session 11: touched_blocks, 22 words), so its render/v4 keys name another size.
  const std::string d = tmp_dir("recost/v5");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string v5 = std::string(TESSERA_SOURCE_DIR) + "/tests/data/events_v5_deferred_ssao_64x48.tsev";
  ASSERT_EQ(slurp(v5).substr(8, 1), std::string(1, '\x05'));
  for (const char* fidelity : {"fast", "detailed"}) {
    const Result c = tessera("recost " + v5 + " --fidelity " + fidelity + " --out " + d + "/" + fidelity, d);
    ASSERT_EQ(c.code, 0) << c.err;
    const auto [fast, passes] = fast_passes(c.out);
    EXPECT_EQ(passes, 6) << c.out;
    EXPECT_EQ(fast, std::string(fidelity) == "fast" ? 2 : 0) << c.out;
    const nlohmann::json st = stats(d + "/" + fidelity + "/stats.json");
    EXPECT_GT(st["frame"]["cycles"].get<double>(), 0.0) << fidelity;
    EXPECT_GT(st["frame"]["dram_bytes"]["buffer"].get<double>(), 0.0) << fidelity;
  }
  // The file's own run at fast: the same frame figures (only the per-byte write rule applies to it).
  ASSERT_EQ(tessera("run --width 64 --height 48 --lights 2 --arch desktop-imr --workload deferred --effects ssao --outputs minimal --out " +
                        d + "/live", d).code, 0);
  EXPECT_EQ(stats(d + "/live/stats.json")["frame"], stats(d + "/fast/stats.json")["frame"]);
}

TEST(Recost, Version3FilesAreStillRead) {
  // tests/data/events_v3_forward_64x48.tsev: recorded by the format-3 writer (main at 0a52023) with
  // `run --width 64 --height 48 --lights 2 --arch adreno-740-like --arch-set gmem.sysmem_autotune=false
  // --arch-set tile.sizing=fixed --arch-set tile.width_px=32 --arch-set tile.height_px=32 --record-events`
  // (the forward pass binned in 2x2 bins). Its Primitives records have no primitive indices: it re-costs,
  // the detailed fidelity's per-bin re-fetch by the closed form.
  const std::string d = tmp_dir("recost/v3");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string v3 = std::string(TESSERA_SOURCE_DIR) + "/tests/data/events_v3_forward_64x48.tsev";
  ASSERT_EQ(slurp(v3).substr(8, 1), std::string(1, '\x03'));
  for (const char* fidelity : {"fast", "detailed"}) {
    const Result c = tessera("recost " + v3 + " --fidelity " + fidelity + " --out " + d + "/" + fidelity, d);
    ASSERT_EQ(c.code, 0) << c.err;
    const nlohmann::json s = stats(d + "/" + fidelity + "/stats.json");
    EXPECT_GT(s["frame"]["cycles"].get<double>(), 0.0) << fidelity;
    EXPECT_GT(s["frame"]["dram_bytes"]["vertex"].get<double>(), 0.0) << fidelity;
  }
}

TEST(Recost, Version2FilesAreStillRead) {
  // tests/data/events_v2_forward_64x48.tsev: recorded by the format-2 writer (main at 3c6cd4a) with
  // `run --width 64 --height 48 --lights 2 --arch desktop-imr,mali-g710-like --record-events`. It has no
  // fast inputs: every pass replays its tile ops, and it gives the passes and costs of that run.
  const std::string d = tmp_dir("recost/v2");
  fs::remove_all(d);
  fs::create_directories(d);
  const std::string v2 = std::string(TESSERA_SOURCE_DIR) + "/tests/data/events_v2_forward_64x48.tsev";
  ASSERT_EQ(slurp(v2).substr(8, 1), std::string(1, '\x02'));
  const Result c = tessera("recost " + v2 + " --out " + d + "/recost", d);
  ASSERT_EQ(c.code, 0) << c.err;
  const auto [fast, passes] = fast_passes(c.out);
  EXPECT_EQ(fast, 0) << c.out;
  EXPECT_GT(passes, 0) << c.out;
  const nlohmann::json s = stats(d + "/recost/desktop-imr/stats.json");
  EXPECT_GT(s["frame"]["cycles"].get<double>(), 0.0);
  EXPECT_GT(s["frame"]["dram_bytes"]["texture"].get<double>(), 0.0);
  EXPECT_TRUE(fs::exists(d + "/recost/mali-g710-like/stats.json"));
}

}  // namespace

