// "Skip what is not needed" and the sampled fidelity (docs/fidelity.md), against closed forms computed here:
// a pass whose only draw covers one cost tile skips every other tile and spends nothing on them; the
// sampled fidelity at rate 1 equals the detailed fidelity exactly on every preset; below 1 it samples
// ceil(rate N_h) (at least 2) tiles of each stratum, reports its intervals and is the same for any
// thread count.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "arch/model.h"
#include "sim/device.h"
#include "sim/scene.h"
#include "arch_test_support.h"
#include "test_support.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/workload.h"

using namespace tessera;
using tessera::test::tmp_dir;

namespace {

using test::kWhiteFS;
const test::PositionVS& kClipVS = test::kPositionVS;

ArchConfig arch(const std::string& base, const std::string& overrides) {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n" + overrides, "test.toml");
}

// One RGBA8 pass of W x H with one opaque rectangle [x0, x1) x [y0, y1) (pixel edges).
PassCost rect_pass(const ArchConfig& cfg, uint32_t W, uint32_t H, float x0, float y0, float x1, float y1) {
  Device dev;
  auto model = make_arch_model(cfg);
  model->attach_device(&dev);
  dev.set_observer(model.get());
  model->begin_frame(0);
  dev.begin_render_pass(test::colour_pass(dev, W, H, StoreOp::Store));
  auto px = [&](float x, float y) { return glm::vec4(x / float(W) * 2.0f - 1.0f, 1.0f - y / float(H) * 2.0f, 0.5f, 1.0f); };
  const std::vector<glm::vec4> pos = {px(x0, y0), px(x0, y1), px(x1, y1), px(x0, y0), px(x1, y1), px(x1, y0)};
  const ResourceId b = dev.create_buffer("pos", pos.size() * 16);
  dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  DrawCommand cmd;
  cmd.pipeline.vs = &kClipVS;
  cmd.pipeline.fs = &kWhiteFS;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
  cmd.count = uint32_t(pos.size());
  cmd.label = "rect";
  dev.draw(cmd);
  dev.end_render_pass();
  return model->last_pass();
}

}  // namespace

TEST(Skipping, EmptyTilesAreCountedAndCostNoCycles) {
  // 64 x 48 px on 16 x 16 cost tiles: 4 x 3 = 12 tiles; the rectangle [2, 14) x [3, 13) lies inside tile 0
  // (its bounds too, so no other tile has a primitive to set up): 11 tiles are empty.
  const uint32_t W = 64, H = 48;
  const ArchConfig imr = arch("desktop-imr", "[core]\nwork_block_px = 16\n");
  const ArchConfig tbr = arch("mali-g710-like", "[tile]\nsizing = \"fixed\"\nwidth_px = 16\nheight_px = 16\noverhead_cycles = 50\n");
  for (const ArchConfig* cfg : {&imr, &tbr}) {
    const PassCost c = rect_pass(*cfg, W, H, 2, 3, 14, 13);
    ASSERT_EQ(c.cycles_per_tile.size(), 12u) << cfg->name;
    EXPECT_EQ(c.skipped_empty_tiles, 11u) << cfg->name;
    EXPECT_GT(c.cycles_per_tile[0], 0.0) << cfg->name;
    for (size_t t = 1; t < 12; ++t) EXPECT_EQ(c.cycles_per_tile[t], 0.0) << cfg->name << " tile " << t;
    EXPECT_EQ(c.to_json()["skipped"]["empty_tiles"], 11u);
    // The rectangle over all 12 tiles: none skipped.
    EXPECT_EQ(rect_pass(*cfg, W, H, 0, 0, 64, 48).skipped_empty_tiles, 0u) << cfg->name;
  }
  // The rectangle [2, 17) x [3, 13) covers pixel column 16 of tile 1 too: 10 empty tiles.
  for (const ArchConfig* cfg : {&imr, &tbr}) EXPECT_EQ(rect_pass(*cfg, W, H, 2, 3, 17, 13).skipped_empty_tiles, 10u) << cfg->name;
}

namespace {
std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}
// `tessera ARGS` with stdout in DIR/stdout.txt: exit code and stdout.
std::pair<int, std::string> run_tessera(const std::string& args, const std::string& dir) {
  const std::string cmd = std::string(TESSERA_BINARY) + " " + args + " > " + dir + "/stdout.txt 2> " + dir + "/stderr.txt";
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(dir + "/stdout.txt")};
}
}  // namespace

TEST(Skipping, CulledPassesAreCountedPerFrameAndOnStdout) {
  // `hiz` alone publishes a pyramid nothing reads: the graph culls its one pass in every frame.
  const std::string d = tmp_dir("skipping");
  const auto [rc, out] = run_tessera("run --width 32 --height 32 --frames 2 --effects hiz --out " + d + "/hiz", d);
  ASSERT_EQ(rc, 0);
  const nlohmann::json s = nlohmann::json::parse(slurp(d + "/hiz/stats.json"));
  ASSERT_EQ(s["culled_passes"].size(), 1u);
  EXPECT_EQ(s["culled_passes"][0]["name"], "hiz");
  EXPECT_EQ(s["frame"]["skipped"]["culled_passes"], 1u);
  for (const auto& f : s["frames"]) EXPECT_EQ(f["frame_counters"]["skipped"]["culled_passes"], 1u);
  EXPECT_NE(out.find("2 culled passes (over 2 frames)"), std::string::npos) << out;
  // Without it nothing is culled; the empty tiles on stdout are the frame's sum.
  const auto [rc2, out2] = run_tessera("run --width 32 --height 32 --out " + d + "/plain", d);
  ASSERT_EQ(rc2, 0);
  const nlohmann::json p = nlohmann::json::parse(slurp(d + "/plain/stats.json"));
  EXPECT_EQ(p["frame"]["skipped"]["culled_passes"], 0u);
  uint64_t empty = 0;
  for (const auto& pass : p["passes"]) empty += pass["skipped"]["empty_tiles"].get<uint64_t>();
  EXPECT_EQ(p["frame"]["skipped"]["empty_tiles"].get<uint64_t>(), empty);
  EXPECT_NE(out2.find(std::to_string(empty) + " empty tiles (desktop-imr); 0 culled passes (over 1 frame)"), std::string::npos) << out2;
}

namespace {
// The forward workload on the default scene; each pass's JSON and the frame's.
nlohmann::json scene_costs(const std::string& preset, const std::string& overrides, int threads, uint32_t W, uint32_t H) {
  return test::forward_default_scene_costs(arch(preset, overrides), threads, W, H);
}
const char* kPresets[] = {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"};
}  // namespace

TEST(SampledFidelity, RateOneEqualsDetailedExactly) {
  for (const char* preset : kPresets) {
    nlohmann::json s = scene_costs(preset, "[model]\nfidelity = \"sampled\"\nsampling_rate = 1.0\n", 2, 160, 96);
    const nlohmann::json d = scene_costs(preset, "[model]\nfidelity = \"detailed\"\n", 2, 160, 96);
    bool any = false;
    for (auto& [name, pass] : s.items()) {
      if (!pass.contains("tile_sampling")) continue;
      any = true;
      EXPECT_EQ(pass["tile_sampling"]["tiles_sampled"], pass["tile_sampling"]["tiles"]) << preset << " " << name;
      EXPECT_EQ(pass["dram_bytes_ci95"].get<double>(), 0.0) << preset << " " << name;
      EXPECT_EQ(pass["cycles_ci95"].get<double>(), 0.0) << preset << " " << name;
      for (const char* k : {"tile_sampling", "dram_bytes_ci95", "cycles_ci95"}) pass.erase(k);
    }
    EXPECT_TRUE(any) << preset;
    EXPECT_EQ(s.dump(), d.dump()) << preset;
  }
}

TEST(SampledFidelity, SamplesEachStratumOfEveryPass) {
  const nlohmann::json j = scene_costs("desktop-imr", "[model]\nfidelity = \"sampled\"\nsampling_rate = 0.25\n", 2, 320, 180);
  for (auto& [name, pass] : j.items()) {
    if (name == "frame" || !pass.contains("tile_sampling")) continue;
    const uint64_t tiles = pass["tile_sampling"]["tiles"], sampled = pass["tile_sampling"]["tiles_sampled"];
    const uint64_t strata = pass["tile_sampling"]["strata"];
    // ceil(0.25 N_h), at least min(N_h, 2), per stratum: from a quarter of the tiles to that plus 2 per stratum.
    EXPECT_EQ(tiles, 10u * 6u) << name;  // 320 x 180 px in 32 px work blocks
    EXPECT_GE(double(sampled), 0.25 * double(tiles)) << name;
    EXPECT_LE(double(sampled), 0.25 * double(tiles) + 2.0 * double(strata)) << name;
    EXPECT_LT(sampled, tiles) << name;
  }
}

namespace {
nlohmann::json without_host(nlohmann::json j) {
  if (j.is_object()) {
    j.erase("host_ms");
    for (auto& [k, v] : j.items()) v = without_host(v);
  } else if (j.is_array()) {
    for (auto& v : j) v = without_host(v);
  }
  return j;
}
}  // namespace

TEST(SampledFidelity, IntervalsOnATexturedSceneAndTheSameForAnyThreadCount) {
  const std::string helmet = tessera::test::scene_path("DamagedHelmet/glTF-Binary/DamagedHelmet.glb");
  if (!std::filesystem::exists(helmet)) GTEST_SKIP() << "scene not found: " << helmet;
  const std::string d = tmp_dir("tile_sampling");
  // Recorded once; the sampled fidelity re-costs the recording (recost equals run, tests/test_recost.cpp).
  ASSERT_EQ(run_tessera("run --scene " + helmet + " --width 640 --height 360 --arch apple-like --out " + d +
                            "/run --record-events " + d + "/helmet.tsev",
                        d).first,
            0);
  const std::string base = "recost " + d + "/helmet.tsev --arch apple-like --arch-set model.fidelity=sampled "
                           "--arch-set model.sampling_rate=0.25 --out " + d;
  ASSERT_EQ(run_tessera(base + "/t1 --threads 1", d).first, 0);
  ASSERT_EQ(run_tessera(base + "/t2 --threads 2", d).first, 0);
  ASSERT_EQ(run_tessera(base + "/seed --threads 2 --arch-set model.sampling_seed=9", d).first, 0);
  const nlohmann::json one = nlohmann::json::parse(slurp(d + "/t1/stats.json"));
  const nlohmann::json two = nlohmann::json::parse(slurp(d + "/t2/stats.json"));
  const nlohmann::json seed = nlohmann::json::parse(slurp(d + "/seed/stats.json"));
  EXPECT_EQ(without_host(one).dump(), without_host(two).dump());
  // The helmet's textures miss the fast filter and the detailed cache differently, tile by tile: the
  // sample's variance gives a non-zero interval and another seed another estimate.
  EXPECT_GT(one["frame"]["dram_bytes_ci95"].get<double>(), 0.0);
  EXPECT_NE(seed["frame"]["dram_bytes"]["texture"], one["frame"]["dram_bytes"]["texture"]);
}

// Draw sampling (model.draw_sampling_rate, IMR render targets). At rate 1 (with tile sampling at 1) the
// sampled fidelity equals the detailed one exactly on the desktop IMR.
TEST(DrawSampling, RateOneEqualsDetailedExactly) {
  nlohmann::json s =
      scene_costs("desktop-imr", "[model]\nfidelity = \"sampled\"\nsampling_rate = 1.0\ndraw_sampling_rate = 1.0\n", 2, 160, 96);
  const nlohmann::json d = scene_costs("desktop-imr", "[model]\nfidelity = \"detailed\"\n", 2, 160, 96);
  bool any = false;
  for (auto& [name, pass] : s.items()) {
    if (!pass.contains("draw_sampling")) continue;
    any = true;
    EXPECT_EQ(pass["draw_sampling"]["draws_sampled"], pass["draw_sampling"]["draws"]) << name;
    EXPECT_EQ(pass["draw_sampling"]["dram_bytes_ci95"].get<double>(), 0.0) << name;
    EXPECT_EQ(pass["dram_bytes_ci95"].get<double>(), 0.0) << name;
    for (const char* k : {"tile_sampling", "draw_sampling", "dram_bytes_ci95", "cycles_ci95"}) pass.erase(k);
  }
  EXPECT_TRUE(any);
  EXPECT_EQ(s.dump(), d.dump());
}

// Eight draws of two triangles each (one stratum, N = 8) over 24 x 32 rectangles 32 px apart of a
// 256 x 32 RGBA8 target on the desktop IMR, no compression, fast-cleared: each draw costs exactly its
// rectangle, 24 x 32 x 4 = 3072 bytes written back (the 32 KiB surface fits the ROP caches). (The 8 px
// gaps keep a draw's inclusive pixel bounds off the next one's ROP blocks: the replay hands a block's
// touches to the first primitive whose bounds cover it.) At rate 0.25 the stratum samples
// max(2, ceil(0.25 x 8)) = 2 draws; the estimate 8 x mean(3072, 3072) is the exact total with a zero
// interval, and the ROP caches see the two sampled rectangles only.
TEST(DrawSampling, EqualDrawsInAStratumAreEstimatedExactlyFromTheSample) {
  const uint32_t W = 256, H = 32;
  const ArchConfig cfg = arch("desktop-imr", "[model]\nfidelity = \"sampled\"\ndraw_sampling_rate = 0.25\n"
                                             "[compression]\ncolour = \"none\"\ndepth = \"none\"\n");
  Device dev;
  auto model = make_arch_model(cfg);
  model->attach_device(&dev);
  dev.set_observer(model.get());
  model->begin_frame(0);
  dev.begin_render_pass(test::colour_pass(dev, W, H, StoreOp::Store));
  auto px = [&](float x, float y) { return glm::vec4(x / float(W) * 2.0f - 1.0f, 1.0f - y / float(H) * 2.0f, 0.5f, 1.0f); };
  for (int i = 0; i < 8; ++i) {
    const float x0 = 32.0f * float(i), x1 = x0 + 24.0f;
    const std::vector<glm::vec4> pos = {px(x0, 0), px(x0, 32), px(x1, 32), px(x0, 0), px(x1, 32), px(x1, 0)};
    const ResourceId b = dev.create_buffer("pos", pos.size() * 16);
    dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
    DrawCommand cmd;
    cmd.pipeline.vs = &kClipVS;
    cmd.pipeline.fs = &kWhiteFS;
    cmd.pipeline.raster.cull = CullMode::None;
    cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
    cmd.count = uint32_t(pos.size());
    cmd.label = "square";
    dev.draw(cmd);
  }
  dev.end_render_pass();
  const PassCost p = model->last_pass();
  ASSERT_TRUE(p.draw_sampling.on);
  EXPECT_EQ(p.draw_sampling.draws, 8u);
  EXPECT_EQ(p.draw_sampling.draws_sampled, 2u);
  EXPECT_EQ(p.draw_sampling.strata, 1u);
  EXPECT_EQ(p.dram_bytes[int(Traffic::AttachmentStore)], 8u * 24u * 32u * 4u);
  EXPECT_EQ(p.draw_sampling.dram_bytes_ci95, 0.0);
  const uint64_t line = uint64_t(cfg.i("cache.rop_line_bytes"));
  EXPECT_EQ(p.caches.at("rop_colour").accesses, 2u * 24u * 32u * 4u / line);
}
