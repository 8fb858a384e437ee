// Issue 14, items 4 and 5 (latency hidden by occupancy, at the end) and the IMR compressed stores, against closed forms worked out by hand:
// one L2 shared by every client of a pass (binned data beside the tile stores: fits alone, not with
// them), an IMR surface stored with DCC read back compressed by a later pass's texture sampling, tile
// double-buffering (a tile memory that cannot hold two tiles serialises each tile's stores with its
// shading) and the binning of a render pass hidden behind the previous pass's fragment phase.
#include <gtest/gtest.h>

#include <cmath>

#include "arch/model.h"
#include "arch/model_parts.h"
#include "sim/common.h"
#include "sim/device.h"

using namespace tessera;

namespace {

class PositionVS final : public VertexShader {
 public:
  const char* name() const override { return "test_shared_l2.vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override { out.clip = in.attr[0]; }
};

class WhiteFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_shared_l2.white_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(1.0f);
  }
};

// Reads texture binding 0 at the pixel: every texel of a same-sized texture once.
class SampleFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_shared_l2.sample_fs"; }
  ShaderCost cost() const override { return {0, 1, 0, 0}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane)
      q.color[0][lane] = fetch_texel(*q.res->textures[0], {q.x + (lane & 1), q.y + (lane >> 1)}, 0, 0, 0, *q.sampling);
  }
};

// Reads its pixel's texel of binding 0 16 times (4 bilinear samples' worth of texels, so a warp issues
// more load instructions than the texture has lines), behind `alu` ops per lane.
class LoadsFS final : public FragmentShader {
 public:
  explicit LoadsFS(uint32_t alu) : alu_(alu) {}
  const char* name() const override { return "test_shared_l2.loads_fs"; }
  ShaderCost cost() const override { return {alu_, 4, 0, 0}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) {
      glm::vec4 sum(0.0f);
      for (int i = 0; i < 16; ++i)
        sum += fetch_texel(*q.res->textures[0], {q.x + (lane & 1), q.y + (lane >> 1)}, 0, 0, 0, *q.sampling);
      q.color[0][lane] = sum / 16.0f;
    }
  }

 private:
  uint32_t alu_;
};

const PositionVS kVS;
const LoadsFS kLoadsFS(0), kHeavyLoadsFS(100000);
const WhiteFS kWhiteFS;
const SampleFS kSampleFS;

ArchConfig preset(const std::string& base, const std::string& overrides) {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n" + overrides, "test.toml");
}

glm::vec4 px(float x, float y, uint32_t W, uint32_t H) { return {x / W * 2.0f - 1.0f, 1.0f - y / H * 2.0f, 0.5f, 1.0f}; }
std::vector<glm::vec4> rect(float x0, float y0, float x1, float y1, uint32_t W, uint32_t H) {
  const glm::vec4 a = px(x0, y0, W, H), b = px(x0, y1, W, H), c = px(x1, y1, W, H), d = px(x1, y0, W, H);
  return {a, b, c, a, c, d};
}

struct Rig {
  Device dev;
  std::unique_ptr<ArchModel> model;
  explicit Rig(const ArchConfig& cfg) : model(make_arch_model(cfg)) {
    model->attach_device(&dev);
    dev.set_observer(model.get());
    model->begin_frame(0);
  }
  ~Rig() { dev.set_observer(nullptr); }
  ResourceId target(uint32_t W, uint32_t H) {
    TextureDesc td;
    td.name = "colour";
    td.format = Format::RGBA8;
    td.width = W;
    td.height = H;
    return dev.create_texture(td);
  }
  // One render pass on `t` (CLEAR, `store`) drawing each vertex list with `fs` (binding 0 = `sampled`).
  const PassCost& pass(ResourceId t, StoreOp store, const std::vector<std::vector<glm::vec4>>& draws,
                       const FragmentShader& fs = kWhiteFS, ResourceId sampled = kNoResource) {
    RenderPassDesc rp;
    rp.name = "pass" + std::to_string(model->pass_costs().size());
    AttachmentDesc a;
    a.name = "colour";
    a.texture = t;
    a.load = LoadOp::Clear;
    a.store = store;
    rp.attachments = {a};
    dev.begin_render_pass(rp);
    for (const std::vector<glm::vec4>& pos : draws) {
      const ResourceId b = dev.create_buffer("pos", pos.size() * 16);
      dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
      DrawCommand cmd;
      cmd.pipeline.vs = &kVS;
      cmd.pipeline.fs = &fs;
      cmd.pipeline.raster.cull = CullMode::None;
      cmd.pipeline.depth_stencil.depth_test = false;
      cmd.pipeline.depth_stencil.depth_write = false;
      cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
      cmd.count = uint32_t(pos.size());
      if (sampled != kNoResource) cmd.bindings.textures[0] = sampled;
      cmd.label = "test";
      dev.draw(cmd);
    }
    dev.end_render_pass();
    return model->last_pass();
  }
};

uint64_t bytes(const PassCost& c, Traffic t) { return c.dram_bytes[int(t)]; }

// A flat tiler on fixed 16x16 tiles, full vertex output, no compression or TE, no overlap.
std::string flat_tiler(uint64_t l2_bytes, const std::string& tile_lines = "") {
  return "[tile]\nsizing = \"fixed\"\nwidth_px = 16\nheight_px = 16\n" + tile_lines + "[geometry]\nmode = \"full\"\ntiler = \"flat\"\n"
         "overlaps_fragments = false\n[compression]\ncolour = \"none\"\ntransaction_elimination = false\n[cache]\nl2_bytes = " +
         std::to_string(l2_bytes) + "\n";
}

}  // namespace

// The sharing rule (Che's approximation), C = 100. Fits: (30 B) beside (50 B) counts on 100 - 50 = 50.
// Equal access rates (every line read twice): 60 B and 90 B hold 100 x 60/150 = 40 and 60, and a
// resident re-read then misses 1 - 40/60. A hot 50 B client (each line 1000 times) beside a 1000 B
// stream read once keeps almost all of its lines (exp(-1000 T/A) of them out, T/A about 0.05).
TEST(ArchSharedL2, CapacityRule) {
  arch::SharedL2 fits;
  const size_t a = fits.add(30, 30);
  fits.add(50, 50);
  fits.solve(100);
  EXPECT_TRUE(fits.fits());
  EXPECT_DOUBLE_EQ(fits.capacity_of(a), 50.0);

  arch::SharedL2 equal;
  const size_t x = equal.add(60, 120), y = equal.add(90, 180);
  equal.solve(100);
  EXPECT_FALSE(equal.fits());
  EXPECT_NEAR(equal.capacity_of(x), 40.0, 1e-9);
  EXPECT_NEAR(equal.capacity_of(y), 60.0, 1e-9);
  EXPECT_NEAR(arch::resident_misses(300, 60, equal.capacity_of(x)), 300.0 * (1.0 - 40.0 / 60.0), 1e-7);

  arch::SharedL2 hot;
  const size_t h = hot.add(50, 50000), st = hot.add(1000, 1000);
  hot.solve(100);
  EXPECT_NEAR(hot.capacity_of(h) + hot.capacity_of(st), 100.0, 1e-9);
  EXPECT_GT(hot.capacity_of(h), 49.99);
}

// One full-screen draw (2 triangles, 6 vertices, non-indexed) on a 256x256 RGBA8 target of 16x16 tiles
// (256 tiles), with a 16 or 32 KiB L2. Binned data, by hand: each triangle's bounds cover every tile, so
// 512 (primitive, tile) pairs; polygon lists 512 x 8 + 256 x 8 = 6144 B written and read back once
// (each line accessed twice); vertex outputs 6 x 16 = 96 B written, read back 512 x 3 x 16 = 24576 B.
// The other clients, each byte once: 6 x 4 = 24 B of indices, 6 x 16 = 96 B of attributes and, with
// STORE, 256 x 256 x 4 = 262144 B of tile stores. Without the store the footprints (6144 + 96 + 24 + 96
// = 6360 B) fit: nothing is read back from DRAM. With it they overflow, and each read-back misses with
// the share of its client's lines Che's equation evicts; both fidelities read the binned data back
// through LRUs of those shares (replay_binned), so they agree. The two vertex-record lines stay held
// (an LRU of a share holds at least one set of 16 ways): no varyings read back. The polygon lists
// (96 lines, written in two sweeps of the 256 lists) do not: the tile stores push most of them out.
TEST(ArchSharedL2, BinnedDataFitsAloneButNotBesideTheTileStores) {
  const uint32_t W = 256, H = 256;
  for (uint64_t C : {16384ull, 32768ull}) {
    {
      Rig rig(preset("mali-g710-like", flat_tiler(C)));
      const PassCost& p = rig.pass(rig.target(W, H), StoreOp::DontCare, {rect(0, 0, W, H, W, H)});
      EXPECT_EQ(p.binning.primitive_tile_pairs, 512u);
      EXPECT_EQ(bytes(p, Traffic::ParameterBuffer), 6144u) << "written, none read back";
      EXPECT_EQ(bytes(p, Traffic::Varyings), 96u) << "written, none read back";
    }
    uint64_t pb_read[2] = {}, varyings_read[2] = {};
    int i = 0;
    for (const std::string fidelity : {"fast", "detailed"}) {
      Rig rig(preset("mali-g710-like", "[model]\nfidelity = \"" + fidelity + "\"\n" + flat_tiler(C)));
      const PassCost& p = rig.pass(rig.target(W, H), StoreOp::Store, {rect(0, 0, W, H, W, H)});
      EXPECT_EQ(bytes(p, Traffic::AttachmentStore), 262144u);
      pb_read[i] = bytes(p, Traffic::ParameterBuffer) - 6144;
      varyings_read[i] = bytes(p, Traffic::Varyings) - 96;
      EXPECT_EQ(varyings_read[i], 0u) << fidelity << " " << C;
      EXPECT_GT(pb_read[i], 1000u) << "the tile stores push the polygon lists out";
      EXPECT_LE(pb_read[i], 6144u) << "each list line missed at most once (read in one walk)";
      ++i;
    }
    EXPECT_EQ(pb_read[0], pb_read[1]) << C;
  }
}

// desktop-imr (DCC, fast clears): pass 1 clears a 64x64 RGBA8 target and paints it white (every 8x8
// block constant: DCC's 8:1 mode, 32 B of 256, and half a byte of metadata per block, 64 blocks: 32 B);
// pass 2 samples every texel of it once. Cold caches: the whole surface is fetched, compressed:
// 16384 / 8 = 2048 B of payload and 16384 x 32 / 16384 = 32 B of metadata, not 16384 B raw. Without
// compression it is read raw.
TEST(ArchSharedL2, ImrSurfaceStoredWithDccIsSampledCompressed) {
  const uint32_t W = 64, H = 64;
  for (bool dcc : {true, false}) {
    Rig rig(preset("desktop-imr", dcc ? "" : "[compression]\ncolour = \"none\"\n"));
    const ResourceId painted = rig.target(W, H), out = rig.target(W, H);
    rig.pass(painted, StoreOp::Store, {rect(0, 0, W, H, W, H)});
    const PassCost& read = rig.pass(out, StoreOp::Store, {rect(0, 0, W, H, W, H)}, kSampleFS, painted);
    EXPECT_EQ(bytes(read, Traffic::Texture), dcc ? 2048u : 16384u) << dcc;
    // Metadata: the sampled surface's (DCC) besides the pass's own target's: its fast clear (64 x 64 x 4
    // / 256 = 64 B, with or without DCC) and, with DCC, half a byte per 8x8 block it wrote (32 B).
    const uint64_t own = 64u + (dcc ? 32u : 0u);
    EXPECT_EQ(bytes(read, Traffic::CompressionMetadata), own + (dcc ? 32u : 0u)) << dcc;
  }
}

// A 64x64 RGBA8 pass on fixed 16x16 tiles (16 tiles of 1024 B) and one core. With a 2048 B tile memory
// a tile's store overlaps the next tile's shading; with 1024 B it cannot: each tile stores its 1024 B
// at the full bandwidth before its core goes on, 16 x dram_cycles(1024) more cycles.
TEST(ArchSharedL2, SingleBufferedTilesStoreOnTheirCoresTime) {
  const uint32_t W = 64, H = 64;
  auto run = [&](uint32_t buffer_bytes) {
    Rig rig(preset("mali-g710-like", flat_tiler(2097152, "buffer_bytes = " + std::to_string(buffer_bytes) + "\n") +
                                         "[core]\nshader_cores = 1\n"));
    return rig.pass(rig.target(W, H), StoreOp::Store, {rect(0, 0, W, H, W, H)});
  };
  const PassCost two = run(2048), one = run(1024);
  const ArchConfig cfg = preset("mali-g710-like", "");
  const double bytes_per_clk = cfg.f("dram.bandwidth_gbps") * cfg.f("dram.efficiency") * 1e3 / cfg.f("core.clock_mhz");
  const double serial = 16.0 * 1024.0 / bytes_per_clk;
  EXPECT_EQ(two.schedule.single_buffered_tiles, 0u);
  EXPECT_EQ(one.schedule.single_buffered_tiles, 16u);
  EXPECT_NEAR(one.schedule.tile_io_serial_cycles, serial, 1e-6);
  EXPECT_NEAR(one.cycles - two.cycles, serial, 1e-6) << "the pass is shading-bound, so the stores add";
  EXPECT_EQ(one.dram_total_bytes(), two.dram_total_bytes());
}

// Two render passes in a row on a pipelining tiler: the second pass's binning runs during the first's
// fragment phase, hidden as far as that lasts: overlapped = min(binning of pass 2, fragment phase of
// pass 1 = its cycles - its binning - the fill latency). Cases: a light pass then a heavy-geometry one
// (the first's fragments bound it), and the reverse (the binning hides whole).
TEST(ArchSharedL2, BinningHidesBehindThePreviousFragmentPhase) {
  const uint32_t W = 64, H = 64;
  std::vector<std::vector<glm::vec4>> heavy;  // 200 full-screen draws: 400 primitives to bin
  for (int i = 0; i < 200; ++i) heavy.push_back(rect(0, 0, W, H, W, H));
  const std::vector<std::vector<glm::vec4>> light = {rect(0, 0, 4, 4, W, H)};
  bool clamped_by_fragments = false, hidden_whole = false;
  for (int order = 0; order < 2; ++order) {
    const auto& first = order == 0 ? light : heavy;
    const auto& second = order == 0 ? heavy : light;
    PassCost on[2], off[2];
    for (bool overlap : {true, false}) {
      Rig rig(preset("mali-g710-like", std::string("[core]\nshader_cores = 1\n[geometry]\noverlaps_fragments = ") +
                                         (overlap ? "true" : "false") + "\n"));
      (overlap ? on : off)[0] = rig.pass(rig.target(W, H), StoreOp::Store, first);
      (overlap ? on : off)[1] = rig.pass(rig.target(W, H), StoreOp::Store, second);
    }
    const ArchConfig cfg = preset("mali-g710-like", "");
    const double fill = cfg.f("dram.latency_ns") * cfg.f("core.clock_mhz") / 1e3;
    const double fragment_1 = off[0].cycles - off[0].binning_cycles - fill;
    const double expect = std::min(off[1].binning_cycles, fragment_1);
    EXPECT_EQ(on[0].binning.overlapped_cycles, 0.0) << "nothing before the first pass";
    EXPECT_DOUBLE_EQ(on[0].cycles, off[0].cycles);
    EXPECT_NEAR(on[1].binning.overlapped_cycles, expect, 1e-6) << order;
    EXPECT_NEAR(off[1].cycles - on[1].cycles, expect, 1e-6) << order;
    EXPECT_EQ(off[1].binning.overlapped_cycles, 0.0);
    clamped_by_fragments = clamped_by_fragments || fragment_1 < off[1].binning_cycles;
    hidden_whole = hidden_whole || off[1].binning_cycles < fragment_1;
  }
  EXPECT_TRUE(clamped_by_fragments && hidden_whole) << "the cases cover both sides of the min";
}

// Latency hidden by occupancy (issue 14 item 5). desktop-imr on one SM, a 64x64 RGBA8 target reading
// every texel of a 64x64 RGBA8 texture 16 times (LoadsFS): 16384 B = 256 lines of 64 B, each missed once by the one
// 32x32 work block that reads it (16-texel lines never straddle a block), and by the cold L2: 256 L2
// requests, 256 DRAM misses. The blocks have 256 quads, and the two on the rectangle's diagonal 16 more
// (both triangles shade the quads it cuts): 2 x 1024 / 32 + 2 x 1088 / 32 = 132 warps, with 4 x 132 =
// 528 load instructions: more than the 256 lines, so each line is one wait. Resident per SM:
// min(1536 / 32, 262144 / (32 x 4 x 32)) = min(48, 64) = 48, all in flight. DRAM latency 10000 ns at
// 1777 MHz = 17770 cycles, L2 200: exposed = 256 x (200 + 17770) / 48 = 95840 cycles, far above the
// ALU (the shader declares no ALU op) and bandwidth (about 200) roofs, so cycles = 95840 + the fill (17770).
// Halving the register file: 32 resident, x 48/32. 128 registers per thread: 16 resident, x 3. Double
// DRAM latency: 256 x (200 + 35540) / 48. The same changes do nothing to an ALU-bound or a
// bandwidth-bound pass (but the fill), nor to a 16x16 pass whose 9 warps (72 quads) are fewer than
// either capacity.
TEST(ArchLatency, ExposedLatencyFollowsOccupancyAndLatency) {
  // `lines` may begin with [core] keys (they follow shader_cores), then other tables.
  auto run = [](uint32_t W, const std::string& lines, const FragmentShader& fs = kLoadsFS) {
    Rig rig(preset("desktop-imr", "[core]\nshader_cores = 1\n" + lines));
    const ResourceId tex = rig.target(W, W), out = rig.target(W, W);
    return rig.pass(out, StoreOp::Store, {rect(0, 0, float(W), float(W), W, W)}, fs, tex);
  };
  const ArchConfig cfg = preset("desktop-imr", "");
  ASSERT_EQ(cfg.f("core.clock_mhz"), 1777.0);
  ASSERT_EQ(cfg.i("core.warp_lanes"), 32);
  ASSERT_EQ(cfg.i("core.max_threads"), 1536);
  ASSERT_EQ(cfg.i("core.register_file_bytes"), 262144);
  ASSERT_EQ(cfg.i("core.registers_per_thread"), 32);
  ASSERT_EQ(cfg.i("cache.l2_latency_cycles"), 200);
  const std::string lat = "[dram]\nlatency_ns = 10000\n";
  const double fill = 17770.0;
  const PassCost base = run(64, "[dram]\nlatency_ns = 10000\n");
  EXPECT_EQ(base.latency.l2_requests, 256.0);
  EXPECT_EQ(base.latency.dram_misses, 256.0);
  EXPECT_EQ(base.latency.warps_issued, 132.0);
  EXPECT_EQ(base.latency.warp_loads, 528.0);
  EXPECT_EQ(base.latency.resident_warps_per_core, 48.0);
  EXPECT_EQ(base.latency.warps_in_flight, 48.0);
  EXPECT_NEAR(base.latency.exposed_cycles, 95840.0, 1e-6);
  EXPECT_NEAR(base.cycles, 95840.0 + fill, 1e-6);
  EXPECT_EQ(base.bottleneck, "memory_latency");

  const PassCost half_rf = run(64, "register_file_bytes = 131072\n" + lat);
  EXPECT_EQ(half_rf.latency.resident_warps_per_core, 32.0);
  EXPECT_NEAR(half_rf.cycles, 95840.0 * 48.0 / 32.0 + fill, 1e-6);
  const PassCost fat = run(64, "registers_per_thread = 128\n" + lat);
  EXPECT_EQ(fat.latency.resident_warps_per_core, 16.0);
  EXPECT_NEAR(fat.cycles, 95840.0 * 3.0 + fill, 1e-6);
  const PassCost slow = run(64, "[dram]\nlatency_ns = 20000\n");
  EXPECT_NEAR(slow.cycles, 256.0 * (200.0 + 35540.0) / 48.0 + 35540.0, 1e-6);
  EXPECT_EQ(slow.dram_total_bytes(), base.dram_total_bytes()) << "latency moves time, not bytes";

  // ALU-bound (10^5 ops per lane: 132 x 32 x 10^5 / 128 = 3.3 M cycles): occupancy changes nothing, a
  // longer latency only its fill.
  const PassCost a0 = run(64, lat, kHeavyLoadsFS);
  const PassCost a_rf = run(64, "register_file_bytes = 131072\n" + lat, kHeavyLoadsFS);
  const PassCost a_slow = run(64, "[dram]\nlatency_ns = 20000\n", kHeavyLoadsFS);
  EXPECT_EQ(a0.bottleneck, "shader");
  EXPECT_EQ(a_rf.cycles, a0.cycles);
  EXPECT_NEAR(a_slow.cycles - a0.cycles, 35540.0 - fill, 1e-6);
  // Bandwidth-bound (0.1 GB/s: 0.045 B per cycle, the pass's 30+ KB take 700 k cycles).
  const std::string bw = "[dram]\nlatency_ns = 10000\nbandwidth_gbps = 0.1\n";
  const PassCost b0 = run(64, bw);
  const PassCost b_rf = run(64, "register_file_bytes = 131072\n" + bw);
  EXPECT_EQ(b0.bottleneck, "dram");
  EXPECT_EQ(b_rf.cycles, b0.cycles);
  EXPECT_GT(b0.units.at("dram").busy_cycles, 4.0 * b0.latency.exposed_cycles);
  // 16x16: one block of 64 + 8 quads, 9 warps, all in flight whatever the capacity; 1024 B = 16 lines.
  const PassCost small = run(16, lat);
  const PassCost small_rf = run(16, "register_file_bytes = 131072\n" + lat);
  EXPECT_EQ(small.latency.warps_in_flight, 9.0);
  EXPECT_NEAR(small.latency.exposed_cycles, 16.0 * (200.0 + 17770.0) / 9.0, 1e-6);
  EXPECT_EQ(small_rf.cycles, small.cycles);
}

// Detailed fidelity: binned vertex data access by access (issue 14 item 4). A flat tiler on 16x16 tiles
// of a 64x64 target (16 tiles), full vertex output, 200 full-screen rectangles: 400 primitives, each in
// every tile, 6 vertices shaded per rectangle of a 16 B position (the test's vertex shader writes no
// varyings): records of 3 x 16 = 48 B, a footprint of 400 x 48 = 19200 B = 300 lines of 64 B,
// which every tile reads whole, in the same order. In a 2 MiB L2 it stays resident from binning: no
// read misses, in either fidelity. In a 16 KiB L2 (the tile stores, polygon lists and vertex fetch beside
// it) LRU loses every line before its next use, a cyclic sweep longer than the cache: every tile misses
// all 300 lines, 16 x 300 x 64 = 307200 B. The fast fidelity reads binned data through the same
// replay (whole lines; a footprint rule, reads x (1 - H / F), kept part of the sweep resident).
TEST(ArchSharedL2, DetailedBinnedVertexDataIsReplayedAccessByAccess) {
  const uint32_t W = 64, H = 64;
  std::vector<std::vector<glm::vec4>> layers;
  for (int i = 0; i < 200; ++i) layers.push_back(rect(0, 0, W, H, W, H));
  auto run = [&](const std::string& fidelity, uint64_t l2) {
    Rig rig(preset("mali-g710-like", "[model]\nfidelity = \"" + fidelity + "\"\n" + flat_tiler(l2)));
    return rig.pass(rig.target(W, H), StoreOp::Store, layers);
  };
  for (const std::string fidelity : {"fast", "detailed"}) {
    const PassCost fits = run(fidelity, 2097152);
    EXPECT_EQ(fits.binning.primitive_tile_pairs, 400u * 16u);
    EXPECT_EQ(bytes(fits, Traffic::Varyings), 19200u) << fidelity << ": written once, read back from L2";
  }
  const PassCost detailed = run("detailed", 16384), fast = run("fast", 16384);
  // Varyings' DRAM bytes are writes (19200) plus read misses.
  EXPECT_EQ(bytes(detailed, Traffic::Varyings), 19200u + 307200u);
  EXPECT_EQ(bytes(fast, Traffic::Varyings), 19200u + 307200u);
}
