// The architecture models against closed-form expectations computed here by hand: render-pass load/store
// traffic on TBR and IMR, a transient G-buffer in subpasses, hidden-surface removal (HSR, FPK, LRZ, Hi-Z)
// in both submission orders, transaction elimination and AFBC from the data, fill-rate and bandwidth
// rooflines, and determinism across thread counts.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "analysis/compare.h"
#include "arch/model.h"
#include "sim/common.h"
#include "sim/device.h"
#include "sim/scene.h"
#include "arch_test_support.h"
#include "test_support.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/workload.h"

using namespace tessera;

namespace {

class ClipVS final : public VertexShader {
 public:
  const char* name() const override { return "test_arch.clip_vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override { out.clip = in.attr[0]; }
};

// The colour in the uniforms; no ALU cost, so passes are bound by fixed function or memory.
class ColourFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_arch.colour_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    const glm::vec4 c = q.res->u<glm::vec4>();
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = c;
  }
};

// Writes (x, y, 0.25, 1): a G-buffer whose content varies per pixel.
class PositionFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_arch.position_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(float(q.x + (lane & 1)), float(q.y + (lane >> 1)), 0.25f, 1.0f);
  }
};

class InputFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_arch.input_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = q.input(0, lane) * (1.0f / 256.0f);
  }
};

const ClipVS kClipVS;
const ColourFS kColourFS;
const PositionFS kPositionFS;
const InputFS kInputFS;

// A preset with overrides, e.g. arch("mali-g710-like", "[compression]\ncolour = \"none\"").
ArchConfig arch(const std::string& base, const std::string& overrides = "") {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n" + overrides, "test.toml");
}

struct Rig {
  Device dev;
  std::unique_ptr<ArchModel> model;
  explicit Rig(const ArchConfig& cfg) : model(make_arch_model(cfg)) {
    model->attach_device(&dev);
    dev.set_observer(model.get());
    model->begin_frame(0);
  }
  ResourceId texture(Format f, uint32_t w, uint32_t h, uint32_t samples = 1) {
    TextureDesc d;
    d.name = "t" + std::to_string(dev.resource_count());
    d.format = f;
    d.width = w;
    d.height = h;
    d.samples = samples;
    return dev.create_texture(d);
  }
  void draw(const std::vector<glm::vec4>& pos, const FragmentShader* fs, bool depth, const glm::vec4& colour = glm::vec4(1.0f)) {
    ResourceId b = dev.create_buffer("pos", pos.size() * 16);
    dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
    DrawCommand cmd;
    cmd.pipeline.vs = &kClipVS;
    cmd.pipeline.fs = fs;
    cmd.pipeline.raster.cull = CullMode::None;
    cmd.pipeline.depth_stencil.depth_test = depth;
    cmd.pipeline.depth_stencil.depth_write = depth;
    cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
    cmd.count = uint32_t(pos.size());
    cmd.bindings.set_uniforms(colour);
    cmd.label = "test";
    dev.draw(cmd);  // the device reports the draw to the model (on_draw)
  }
};

AttachmentDesc att(const std::string& name, ResourceId t, LoadOp load, StoreOp store, bool transient = false) {
  AttachmentDesc a;
  a.name = name;
  a.texture = t;
  a.load = load;
  a.store = store;
  a.transient = transient;
  return a;
}

RenderPassDesc pass(std::vector<AttachmentDesc> atts, std::vector<SubpassDesc> subpasses = {}) {
  RenderPassDesc rp;
  rp.name = "pass";
  rp.attachments = std::move(atts);
  rp.subpasses = std::move(subpasses);
  return rp;
}

glm::vec4 px(float x, float y, float z, uint32_t W, uint32_t H) { return {x / W * 2.0f - 1.0f, 1.0f - y / H * 2.0f, z, 1.0f}; }
std::vector<glm::vec4> rect(float x0, float y0, float x1, float y1, float z, uint32_t W, uint32_t H) {
  glm::vec4 a = px(x0, y0, z, W, H), b = px(x0, y1, z, W, H), c = px(x1, y1, z, W, H), d = px(x1, y0, z, W, H);
  return {a, b, c, a, c, d};
}

uint64_t bytes(const PassCost& c, Traffic t) { return c.dram_bytes[int(t)]; }

const char* kNoCompression = "[compression]\ncolour = \"none\"\ndepth = \"none\"\ntransaction_elimination = false\n";

// One pass with a single RGBA8 attachment and no draws.
PassCost empty_pass(const ArchConfig& cfg, uint32_t W, uint32_t H, LoadOp load, StoreOp store, bool transient) {
  Rig rig(cfg);
  ResourceId t = rig.texture(Format::RGBA8, W, H);
  rig.dev.begin_render_pass(pass({att("colour", t, load, store, transient)}));
  rig.dev.end_render_pass();
  return rig.model->last_pass();
}

}  // namespace

TEST(ArchModels, RegistryPicksTheConfiguredModel) {
  EXPECT_EQ(make_arch_model(load_arch("desktop-imr"))->name(), "imr/fast");
  EXPECT_EQ(make_arch_model(load_arch("mali-g710-like"))->name(), "tbr/fast");
  EXPECT_EQ(make_arch_model(load_arch("apple-like"))->name(), "tbdr/fast");
  EXPECT_EQ(make_arch_model(arch("desktop-imr", "[model]\nfidelity = \"detailed\"\n"))->name(), "imr/detailed");
  EXPECT_EQ(make_arch_model(arch("mali-g710-like", "[model]\nfidelity = \"detailed\"\n"))->name(), "tbr/detailed");
  EXPECT_EQ(make_arch_model(arch("apple-like", "[model]\nfidelity = \"detailed\"\n"))->name(), "tbdr/detailed");
  EXPECT_THROW(arch("desktop-imr", "[model]\nfidelity = \"exact\"\n"), InputError);
}

TEST(ArchModels, TbrLoadStoreTrafficIsClosedForm) {
  const uint32_t W = 100, H = 60;
  const ArchConfig mali = arch("mali-g710-like", kNoCompression);
  const PassCost store = empty_pass(mali, W, H, LoadOp::Clear, StoreOp::Store, false);
  EXPECT_EQ(bytes(store, Traffic::AttachmentStore), uint64_t(W) * H * 4);
  EXPECT_EQ(store.dram_write_bytes, uint64_t(W) * H * 4);
  EXPECT_EQ(store.dram_read_bytes, 0u);
  const PassCost load = empty_pass(mali, W, H, LoadOp::Load, StoreOp::Store, false);
  EXPECT_EQ(bytes(load, Traffic::AttachmentLoad), uint64_t(W) * H * 4);
  EXPECT_EQ(load.dram_read_bytes, uint64_t(W) * H * 4);
  EXPECT_EQ(load.dram_write_bytes, uint64_t(W) * H * 4);
  EXPECT_EQ(empty_pass(mali, W, H, LoadOp::Clear, StoreOp::DontCare, false).dram_total_bytes(), 0u);
  EXPECT_EQ(empty_pass(mali, W, H, LoadOp::DontCare, StoreOp::DontCare, false).dram_total_bytes(), 0u);
  EXPECT_EQ(empty_pass(mali, W, H, LoadOp::Clear, StoreOp::Store, true).dram_total_bytes(), 0u);
  // Panfrost sizing: RGBA8 = 4 B/px -> 32 KiB >> 2 = 8192 px, limited to 32x32 by the preset.
  EXPECT_EQ(store.onchip.tile_width, 32u);
  EXPECT_EQ(store.onchip.tiles, uint64_t((W + 31) / 32) * ((H + 31) / 32));
  EXPECT_EQ(store.onchip.bytes_per_pixel, 4u);
}

TEST(ArchModels, ImrClearsThroughFastClearMetadataOrFullWrites) {
  const uint32_t W = 128, H = 64;
  const PassCost fast = empty_pass(arch("desktop-imr", "[compression]\ncolour = \"none\"\n"), W, H, LoadOp::Clear, StoreOp::Store, false);
  // One metadata byte per 256 bytes of surface.
  EXPECT_EQ(bytes(fast, Traffic::CompressionMetadata), uint64_t(W) * H * 4 / 256);
  EXPECT_EQ(bytes(fast, Traffic::AttachmentStore), 0u);
  const PassCost slow = empty_pass(arch("desktop-imr", "[compression]\ncolour = \"none\"\nfast_clear = false\n"), W, H, LoadOp::Clear,
                                   StoreOp::Store, false);
  EXPECT_EQ(bytes(slow, Traffic::AttachmentStore), uint64_t(W) * H * 4);
  // A transient attachment still lives in DRAM on an IMR.
  EXPECT_EQ(empty_pass(arch("desktop-imr", "[compression]\ncolour = \"none\"\nfast_clear = false\n"), W, H, LoadOp::Clear,
                       StoreOp::DontCare, true).dram_write_bytes, uint64_t(W) * H * 4);
}

// Subpass 0 writes a transient RGBA16F G-buffer, subpass 1 reads it as an input attachment into an
// RGBA8 target that is stored.
PassCost deferred(const ArchConfig& cfg, uint32_t W, uint32_t H) {
  Rig rig(cfg);
  ResourceId g = rig.texture(Format::RGBA16F, W, H), out = rig.texture(Format::RGBA8, W, H);
  SubpassDesc s0, s1;
  s0.colors = {0};
  s1.colors = {1};
  s1.inputs = {0};
  rig.dev.begin_render_pass(pass({att("gbuffer", g, LoadOp::Clear, StoreOp::DontCare, true), att("out", out, LoadOp::Clear, StoreOp::Store)},
                                 {s0, s1}));
  rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kPositionFS, false);
  rig.dev.next_subpass();
  rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kInputFS, false);
  rig.dev.end_render_pass();
  return rig.model->last_pass();
}

TEST(ArchModels, TransientGBufferStaysOnChipOnTbrAndGoesThroughDramOnImr) {
  const uint32_t W = 96, H = 64;
  const PassCost tbr = deferred(arch("mali-g710-like", kNoCompression), W, H);
  EXPECT_EQ(bytes(tbr, Traffic::AttachmentLoad), 0u);
  EXPECT_EQ(bytes(tbr, Traffic::AttachmentStore), uint64_t(W) * H * 4) << "only the RGBA8 output leaves the chip";
  const PassCost imr = deferred(arch("desktop-imr", "[compression]\ncolour = \"none\"\n"), W, H);
  // Written once (the 64x64 raster tile footprint fits the ROP caches) and read once by subpass 1.
  EXPECT_EQ(bytes(imr, Traffic::AttachmentStore), uint64_t(W) * H * 8 + uint64_t(W) * H * 4);
  EXPECT_EQ(bytes(imr, Traffic::AttachmentLoad), uint64_t(W) * H * 8);
}

// Three opaque full-screen layers at depths 0.2, 0.5, 0.8, front to back or back to front.
PassCost layers(const ArchConfig& cfg, uint32_t W, uint32_t H, bool front_to_back) {
  Rig rig(cfg);
  ResourceId c = rig.texture(Format::RGBA8, W, H), d = rig.texture(Format::D32F, W, H);
  rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store), att("depth", d, LoadOp::Clear, StoreOp::DontCare)}));
  const float z[3] = {0.2f, 0.5f, 0.8f};
  for (int i = 0; i < 3; ++i) rig.draw(rect(0, 0, float(W), float(H), z[front_to_back ? i : 2 - i], W, H), &kColourFS, true);
  rig.dev.end_render_pass();
  return rig.model->last_pass();
}

TEST(ArchModels, HiddenSurfaceRemovalByMechanismInBothOrders) {
  const uint32_t W = 128, H = 64;
  const uint64_t P = uint64_t(W) * H;
  // TBDR HSR: one shaded fragment per pixel whatever the order.
  const ArchConfig apple = load_arch("apple-like");
  PassCost f2b = layers(apple, W, H, true), b2f = layers(apple, W, H, false);
  EXPECT_EQ(f2b.modelled_fragments_shaded, P);
  EXPECT_EQ(b2f.modelled_fragments_shaded, P);
  EXPECT_EQ(f2b.kills.early_z, 2 * P);
  EXPECT_EQ(f2b.kills.hsr, 0u);
  EXPECT_EQ(b2f.kills.early_z, 0u);
  EXPECT_EQ(b2f.kills.hsr, 2 * P);
  // Mali FPK: front to back early Z does it all. Back to front, a 32x32 tile holds 256 quads of each
  // layer, plus the d quads on the rectangle's diagonal that both of its triangles shade in part, so the
  // quad of the next layer over a pixel comes 256 + d quads after the one it hides. With the default
  // queue of 256 quads, the 4 of 8 tiles the diagonal (0,0)-(128,64) misses kill both hidden layers
  // (2 P / 2 fragments); a queue of 1024 kills them everywhere; one of 255 nowhere.
  const ArchConfig mali = load_arch("mali-g710-like");
  f2b = layers(mali, W, H, true), b2f = layers(mali, W, H, false);
  ASSERT_EQ(b2f.onchip.tile_width * b2f.onchip.tile_height, 1024u);
  EXPECT_EQ(f2b.kills.early_z, 2 * P);
  EXPECT_EQ(f2b.kills.fpk, 0u);
  EXPECT_EQ(f2b.modelled_fragments_shaded, P);
  EXPECT_EQ(b2f.kills.early_z, 0u);
  EXPECT_EQ(b2f.kills.fpk, P);
  EXPECT_EQ(b2f.modelled_fragments_shaded, 2 * P);
  const PassCost long_queue = layers(arch("mali-g710-like", "[hsr]\nfpk_queue_depth = 1024\n"), W, H, false);
  EXPECT_EQ(long_queue.kills.fpk, 2 * P);
  EXPECT_EQ(long_queue.modelled_fragments_shaded, P);
  const PassCost short_queue = layers(arch("mali-g710-like", "[hsr]\nfpk_queue_depth = 255\n"), W, H, false);
  EXPECT_EQ(short_queue.kills.fpk, 0u);
  EXPECT_EQ(short_queue.modelled_fragments_shaded, 3 * P);
  // Killed quads read no texels and evaluate no lights: FPK's shading cycles fall with its kills.
  EXPECT_LT(long_queue.units.at("rop").busy_cycles, b2f.units.at("rop").busy_cycles);
  EXPECT_LT(b2f.units.at("rop").busy_cycles, short_queue.units.at("rop").busy_cycles);
  // Adreno LRZ: every 8x8 block ends covered by the 0.2 layer, the bound the binning pass leaves; the
  // 0.5 and 0.8 layers lie beyond it and are rejected in either order (those early Z would also have
  // rejected count as LRZ's).
  const ArchConfig adreno = load_arch("adreno-740-like");
  f2b = layers(adreno, W, H, true), b2f = layers(adreno, W, H, false);
  EXPECT_EQ(f2b.kills.lrz, 2 * P);
  EXPECT_EQ(b2f.kills.lrz, 2 * P);
  EXPECT_EQ(b2f.kills.early_z, 0u);
  EXPECT_EQ(b2f.modelled_fragments_shaded, P);
  // Desktop Hi-Z: front to back, every depth-failed fragment is in a covered block.
  const ArchConfig imr = load_arch("desktop-imr");
  f2b = layers(imr, W, H, true), b2f = layers(imr, W, H, false);
  EXPECT_EQ(f2b.kills.hiz, 2 * P);
  EXPECT_EQ(f2b.kills.early_z, 0u);
  EXPECT_EQ(b2f.kills.hiz + b2f.kills.early_z, 0u);
  EXPECT_EQ(b2f.modelled_fragments_shaded, 3 * P);
}

TEST(ArchModels, TransactionEliminationSkipsUnchangedBlocks) {
  const uint32_t W = 64, H = 48;
  const uint64_t blocks = (W / 16) * (H / 16);
  Rig rig(arch("mali-g710-like", "[compression]\ncolour = \"none\"\ntransaction_elimination = true\n"));
  ResourceId c = rig.texture(Format::RGBA8, W, H);
  auto frame = [&](const glm::vec4& colour) {
    rig.model->begin_frame(rig.model->frame_index() + 1);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
    rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kColourFS, false, colour);
    rig.dev.end_render_pass();
    return rig.model->last_pass();
  };
  const PassCost first = frame(glm::vec4(1, 0, 0, 1));
  EXPECT_EQ(first.te_blocks, blocks);
  EXPECT_EQ(first.te_skipped_blocks, 0u);
  EXPECT_EQ(bytes(first, Traffic::AttachmentStore), uint64_t(W) * H * 4);
  const PassCost same = frame(glm::vec4(1, 0, 0, 1));
  EXPECT_EQ(same.te_skipped_blocks, blocks);
  EXPECT_EQ(bytes(same, Traffic::AttachmentStore), 0u);
  const PassCost changed = frame(glm::vec4(0, 1, 0, 1));
  EXPECT_EQ(changed.te_skipped_blocks, 0u);
  EXPECT_EQ(bytes(changed, Traffic::AttachmentStore), uint64_t(W) * H * 4);
}

TEST(ArchModels, AfbcFromTheData) {
  const uint32_t W = 64, H = 48;
  const uint64_t superblocks = (W / 16) * (H / 16);
  const ArchConfig afbc = arch("mali-g710-like", "[compression]\ntransaction_elimination = false\n");
  {
    // A constant image: header only (16 B per 16x16 superblock).
    Rig rig(afbc);
    ResourceId c = rig.texture(Format::RGBA8, W, H);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
    rig.dev.end_render_pass();
    EXPECT_EQ(bytes(rig.model->last_pass(), Traffic::AttachmentStore), 0u);
    EXPECT_EQ(bytes(rig.model->last_pass(), Traffic::CompressionMetadata), superblocks * 16);
  }
  {
    // (x, y, 0.25, 1) in RGBA16F: within a 16x16 block x and y vary in their low bits only, so the
    // payload is smaller than raw but not zero.
    Rig rig(afbc);
    ResourceId c = rig.texture(Format::RGBA16F, W, H);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
    rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kPositionFS, false);
    rig.dev.end_render_pass();
    const uint64_t stored = bytes(rig.model->last_pass(), Traffic::AttachmentStore);
    EXPECT_GT(stored, 0u);
    EXPECT_LT(stored, uint64_t(W) * H * 8);
  }
}

TEST(ArchModels, FillRateAndBandwidthRooflines) {
  const uint32_t W = 1024, H = 1024;
  const double P = double(W) * H;
  const ArchConfig mali = arch("mali-g710-like", kNoCompression);
  {
    // Fill-rate bound: one constant-colour full-screen rect, CLEAR and DONT_CARE (no memory traffic).
    Rig rig(mali);
    ResourceId c = rig.texture(Format::RGBA8, W, H);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::DontCare)}));
    rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kColourFS, false);
    rig.dev.end_render_pass();
    // Per 32x32 tile on one core: the slower of its ROP (4 px/clk) and its share of the rasterizer
    // (40 px/clk over 10 cores), 1024 / 4 cycles, plus tile.overhead_cycles (64); 1024 tiles over 10
    // cores: the busiest core renders 103 of them.
    const PassCost& pc = rig.model->last_pass();
    const double roof = 103 * (1024 / 4.0 + 64);
    EXPECT_NEAR(pc.schedule.makespan_cycles, roof, 1e-6 * roof) << pc.to_json().dump();
    EXPECT_NEAR(pc.schedule.balanced_cycles, 1024 * (1024 / 4.0 + 64) / 10, 1e-6 * roof);
    // The pass: the binning phase (bound by DRAM: vertex and index reads, vertex output and polygon-list
    // writes, the only writes as the target is cleared on chip and not stored), then the fragment phase,
    // then one DRAM latency.
    const double fill = 250 * 850e6 / 1e9;  // dram.latency_ns at 850 MHz
    const double binning = double(pc.dram_write_bytes + bytes(pc, Traffic::Index) + bytes(pc, Traffic::Vertex)) / (51.2e9 * 0.8 / 850e6);
    EXPECT_NEAR(pc.cycles, binning + roof + fill, 1e-6 * roof) << pc.to_json().dump();
  }
  {
    // Bandwidth bound: LOAD and STORE an RGBA16F target with no draws: 2 x 8 B per pixel at 51.2 GB/s
    // x dram.efficiency (0.8) and 850 MHz.
    Rig rig(mali);
    ResourceId c = rig.texture(Format::RGBA16F, W, H);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Load, StoreOp::Store)}));
    rig.dev.end_render_pass();
    // Then one DRAM latency, as above: roof + fill exactly (no geometry, nothing else in the pass).
    const double roof = 2 * 8 * P / (51.2e9 * 0.8 / 850e6);
    const double fill = 250 * 850e6 / 1e9;
    const PassCost& pc = rig.model->last_pass();
    EXPECT_NEAR(pc.cycles, roof + fill, 1e-6 * roof) << pc.to_json().dump();
    EXPECT_EQ(pc.bottleneck, "dram");
    // time_ms = cycles / core.clock_mhz (850) / 1000; DRAM energy = bytes x 8 x energy.dram_pj_per_bit (the
    // preset's 12.5, LPDDR5-class).
    EXPECT_NEAR(pc.time_ms, pc.cycles / 850e3, 1e-12 * pc.time_ms);
    EXPECT_EQ(pc.dram_total_bytes(), uint64_t(2 * 8 * P));
    EXPECT_EQ(mali.f("energy.dram_pj_per_bit"), 12.5);
    EXPECT_NEAR(pc.energy_dram_pj, 2 * 8 * P * 8 * 12.5, 1e-9 * 2 * 8 * P * 8 * 12.5);
    const nlohmann::json j = pc.to_json();
    EXPECT_EQ(j["energy_pj"]["dram"].get<double>(), pc.energy_dram_pj);
    EXPECT_EQ(j["time_ms"].get<double>(), pc.time_ms);
  }
}

namespace {
// The forward workload on the default scene at a small size; the model's JSON for the frame.
nlohmann::json default_scene_costs(const std::string& preset, int threads, uint32_t W, uint32_t H,
                                   const std::string& overrides = "") {
  return test::forward_default_scene_costs(overrides.empty() ? load_arch(preset) : arch(preset, overrides), threads, W, H);
}
}  // namespace

TEST(ArchModels, DeterministicAcrossThreadCounts) {
  for (const char* fidelity : {"fast", "detailed"})
    for (const char* preset : {"desktop-imr", "mali-g710-like", "adreno-740-like"}) {
      const std::string o = std::string("[model]\nfidelity = \"") + fidelity + "\"\n";
      const nlohmann::json one = default_scene_costs(preset, 1, 320, 180, o), two = default_scene_costs(preset, 2, 320, 180, o);
      const nlohmann::json four = default_scene_costs(preset, 4, 320, 180, o);
      EXPECT_EQ(one.dump(), two.dump()) << preset << " " << fidelity;
      EXPECT_EQ(one.dump(), four.dump()) << preset << " " << fidelity;
      // The frame is the sum of its passes (a check of the JSON compared above, not a figure from it).
      uint64_t dram = 0;
      for (auto it = one.begin(); it != one.end(); ++it)
        if (it.key() != "frame") dram += it.value()["dram_read_bytes"].get<uint64_t>() + it.value()["dram_write_bytes"].get<uint64_t>();
      EXPECT_EQ(one["frame"]["dram_read_bytes"].get<uint64_t>() + one["frame"]["dram_write_bytes"].get<uint64_t>(), dram) << preset;
      EXPECT_GT(dram, 0u) << preset;
    }
}

// compare.csv / compare.md from hand-written stats (not a model's output): every column of every row,
// the union of the passes in first-seen order, empty cells where an architecture lacks a pass, the
// frame row last, integers printed exactly and doubles with %.6g.
TEST(ArchModels, CompareWritesCsvAndMarkdown) {
  const nlohmann::json a = nlohmann::json::parse(R"({
    "passes": [{"name": "gbuffer", "cycles": 1000, "time_ms": 0.25, "bottleneck": "dram", "dram_read_bytes": 64,
                "dram_write_bytes": 36, "energy_pj": {"dram": 1.5e6}},
               {"name": "lighting", "cycles": 7, "time_ms": 1.0e-6, "bottleneck": "alu", "dram_read_bytes": 0,
                "dram_write_bytes": 0, "energy_pj": {"dram": 0}}],
    "frame": {"cycles": 1007, "time_ms": 0.250001, "bottleneck": "dram", "dram_read_bytes": 64, "dram_write_bytes": 36,
              "energy_pj": {"dram": 1.5e6}}})");
  const nlohmann::json b = nlohmann::json::parse(R"({
    "passes": [{"name": "merged", "cycles": 5, "time_ms": 0.125, "bottleneck": "rop", "dram_read_bytes": 1,
                "dram_write_bytes": 2, "energy_pj": {"dram": 3}}],
    "frame": {"cycles": 5, "time_ms": 0.125, "bottleneck": "rop", "dram_read_bytes": 1, "dram_write_bytes": 2,
              "energy_pj": {"dram": 3}}})");
  const std::string dir = test::tmp_dir("arch_compare");
  write_arch_comparison({{"imr", a}, {"tbr", b}}, dir);
  const std::string cols = "cycles,{0}:time_ms,{0}:bottleneck,{0}:dram_bytes,{0}:dram_read_bytes,{0}:dram_write_bytes,{0}:energy_pj_dram";
  auto header = [&](const std::string& arch) {
    std::string h = arch + ":" + cols;
    for (size_t at; (at = h.find("{0}")) != std::string::npos;) h.replace(at, 3, arch);
    return h;
  };
  const std::string expected_csv = "pass," + header("imr") + "," + header("tbr") + "\n" +
                                   "gbuffer,1000,0.25,dram,100,64,36,1.5e+06,,,,,,,\n"
                                   "lighting,7,1e-06,alu,0,0,0,0,,,,,,,\n"
                                   "merged,,,,,,,,5,0.125,rop,3,1,2,3\n"
                                   "frame,1007,0.250001,dram,100,64,36,1.5e+06,5,0.125,rop,3,1,2,3\n";
  std::ifstream csv(dir + "/compare.csv");
  const std::string got((std::istreambuf_iterator<char>(csv)), std::istreambuf_iterator<char>());
  EXPECT_EQ(got, expected_csv);
  std::ifstream md(dir + "/compare.md");
  const std::string got_md((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  EXPECT_EQ(got_md.rfind("# Architecture comparison\n\n| pass | imr cycles | imr time_ms |", 0), 0u) << got_md;
  std::string rule = "\n|---|";
  for (int i = 0; i < 14; ++i) rule += "---:|";
  EXPECT_NE(got_md.find(rule + "\n| gbuffer | 1000 |"), std::string::npos) << got_md;
  EXPECT_NE(got_md.find("\n| merged |  |  |  |  |  |  |  | 5 | 0.125 | rop | 3 | 1 | 2 | 3 |\n"), std::string::npos) << got_md;
  EXPECT_NE(got_md.find("\n| frame | 1007 | 0.250001 | dram | 100 | 64 | 36 | 1.5e+06 | 5 | 0.125 | rop | 3 | 1 | 2 | 3 |\n"),
            std::string::npos) << got_md;
  EXPECT_FALSE(std::filesystem::exists(dir + "/compare.csv.tmp"));
}


// ---- fidelities: caches against hand-computed hit counts, fast against detailed ----

namespace {
// L opaque full-screen RGBA8 layers (no depth, no blending) on an IMR with one 16 KiB ROP partition and
// a 16 KiB L2 (8 KiB share for the one target), no compression.
PassCost imr_layers(const std::string& fidelity, uint32_t W, uint32_t H, int L) {
  Rig rig(arch("desktop-imr", std::string("[model]\nfidelity = \"") + fidelity + "\"\n" +
                                  "[compression]\ncolour = \"none\"\ndepth = \"none\"\n"
                                  "[cache]\nrop_partitions = 1\ncolour_bytes = 16384\nl2_bytes = 16384\n"));
  ResourceId c = rig.texture(Format::RGBA8, W, H);
  rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
  for (int i = 0; i < L; ++i) rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kColourFS, false, glm::vec4(0.1f * i));
  rig.dev.end_render_pass();
  return rig.model->last_pass();
}
}  // namespace

// Overdraw on an IMR, both fidelities. A surface that fits the ROP cache is written once whatever the
// overdraw. A 256 KiB surface swept L times: the detailed LRU caches (16 KiB ROP, the target's part H of
// the 16 KiB shared L2) keep nothing of a sweep larger than themselves, so every layer is written to
// DRAM: exactly L x S. H: the target shares L2 only with the draws' indices and positions (4 x 6 x (4 +
// 16) = 480 B, read once), so 16384 - 480 <= H <= 16384 (docs/arch-models.md, "One shared L2"). Fast:
// a block's first two primitives over it are the first layer's two triangles, whose bounds are the whole
// 64 x 64 lines, so the second starts 4096 lines after the first, beyond the (16384 + H) / 64 <= 512
// lines of both caches: every block's pair is far, so every re-touch misses, S + (L-1) S = L x S, as
// detailed. (The old footprint rule gave S + (L-1) S (1 - 16/256)(1 - H/S), within (L-1)(C_rop + C_l2).)
TEST(ArchFidelity, ImrOverdrawFastAgreesWithDetailedWithinTheCacheCapacity) {
  const int L = 4;
  {
    const uint32_t W = 32, H = 32;  // 4 KiB: fits the ROP cache
    for (const char* f : {"fast", "detailed"}) {
      const PassCost p = imr_layers(f, W, H, L);
      EXPECT_EQ(bytes(p, Traffic::AttachmentStore), uint64_t(W) * H * 4) << f;
      EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), 0u) << f;
    }
  }
  const uint32_t W = 256, H = 256;
  const double S = double(W) * H * 4;
  const PassCost detailed = imr_layers("detailed", W, H, L);
  const PassCost fast = imr_layers("fast", W, H, L);
  EXPECT_EQ(bytes(detailed, Traffic::AttachmentStore), uint64_t(L) * W * H * 4);
  EXPECT_EQ(bytes(detailed, Traffic::AttachmentLoad), 0u) << "no blending, fast-cleared: nothing to read";
  EXPECT_EQ(detailed.caches.at("rop_colour").accesses, uint64_t(L) * W * H / 16) << "one access per 4x4 line per layer";
  EXPECT_EQ(detailed.caches.at("rop_colour").hits, 0u);
  EXPECT_EQ(double(bytes(fast, Traffic::AttachmentStore)), double(L) * S);
  EXPECT_EQ(bytes(fast, Traffic::AttachmentLoad), 0u);
}

// Hi-Z kills save depth traffic: back to front every layer passes and touches depth; front to back the
// two hidden layers are Hi-Z kills (blocks covered) and touch nothing. Colour: one shaded layer.
TEST(ArchFidelity, HiZKillsSaveImrDepthTraffic) {
  const uint32_t W = 256, H = 256;
  for (const char* f : {"fast", "detailed"}) {
    const std::string o = std::string("[model]\nfidelity = \"") + f + "\"\n" + kNoCompression +
                          "[cache]\nrop_partitions = 1\ncolour_bytes = 16384\ndepth_bytes = 16384\nl2_bytes = 16384\n";
    const PassCost ftb = layers(arch("desktop-imr", o), W, H, true);
    const PassCost btf = layers(arch("desktop-imr", o), W, H, false);
    EXPECT_EQ(ftb.kills.hiz, 2ull * W * H) << f;
    // Front to back: colour and depth each written once (S each), nothing re-read.
    EXPECT_EQ(bytes(ftb, Traffic::AttachmentStore), 2ull * W * H * 4) << f;
    EXPECT_EQ(bytes(ftb, Traffic::AttachmentLoad), 0u) << f;
    EXPECT_GT(bytes(btf, Traffic::AttachmentStore), bytes(ftb, Traffic::AttachmentStore)) << f;
    EXPECT_GT(bytes(btf, Traffic::AttachmentLoad), 0u) << f << ": evicted depth lines are read back";
  }
}

// Shader buffer traffic: writes reach DRAM once; reads cost at most the footprint of the buffers bound
// to the pass's draws (it fits L2 here), every byte when nothing is bound.
class BufferFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_arch.buffer_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(1.0f);
    q.counters->buffer_bytes_read += 4 * 64;     // 64 B per fragment
    q.counters->buffer_bytes_written += 4 * 16;  // 16 B per fragment
  }
};
const BufferFS kBufferFS;

TEST(ArchFidelity, BufferReadsBoundedByTheBoundBuffers) {
  const uint32_t W = 64, H = 64;
  for (const char* f : {"fast", "detailed"})
    for (bool bound : {true, false}) {
      Rig rig(arch("desktop-imr", std::string("[model]\nfidelity = \"") + f + "\"\n"));
      ResourceId c = rig.texture(Format::RGBA8, W, H);
      const ResourceId lights = rig.dev.create_buffer("lights", 1024);
      rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
      const std::vector<glm::vec4> pos = rect(0, 0, float(W), float(H), 0.5f, W, H);
      const ResourceId b = rig.dev.create_buffer("pos", pos.size() * 16);
      rig.dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
      DrawCommand cmd;
      cmd.pipeline.vs = &kClipVS;
      cmd.pipeline.fs = &kBufferFS;
      cmd.pipeline.raster.cull = CullMode::None;
      cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
      cmd.count = uint32_t(pos.size());
      if (bound) cmd.bindings.buffers[0] = lights;
      cmd.label = "test";
      rig.dev.draw(cmd);
      rig.dev.end_render_pass();
      const PassCost& p = rig.model->last_pass();
      // Quads on the diagonal run once per triangle, so the functional bytes exceed 64 B x pixels.
      const Counters& fc = rig.dev.passes().back().counters;
      ASSERT_GE(fc.buffer_bytes_read, uint64_t(W) * H * 64);
      ASSERT_EQ(fc.buffer_bytes_written * 4, fc.buffer_bytes_read);
      EXPECT_EQ(p.dram_bytes[int(Traffic::Buffer)], fc.buffer_bytes_written + (bound ? 1024 : fc.buffer_bytes_read)) << f << bound;
      EXPECT_EQ(p.dram_write_bytes - bytes(p, Traffic::AttachmentStore) - bytes(p, Traffic::CompressionMetadata), fc.buffer_bytes_written);
    }
}

// Shader buffer reads per access (detailed fidelity): each shaded lane reads uniforms.y bytes of buffer
// binding 0 at offset uniforms.x x (its pixel's index y * 64 + x), counted and reported with its address.
class AddressedBufferFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_arch.addressed_buffer_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    const glm::uvec4 u = q.res->u<glm::uvec4>();
    TexelSink* sink = buffer_sink(q.sampling);
    for (int lane = 0; lane < 4; ++lane) {
      q.color[0][lane] = glm::vec4(1.0f);
      if (!((q.live >> lane) & 1)) continue;
      const uint64_t pixel = uint64_t(q.y + (lane >> 1)) * 64 + uint64_t(q.x + (lane & 1));
      q.counters->buffer_bytes_read += u.y;
      const uint64_t at = q.res->buffers[0]->base_address + u.x * pixel;
      if (sink) sink->on_buffer_reads(&at, 1, u.y);
    }
  }
};
const AddressedBufferFS kAddressedBufferFS;

// A full-screen 64x64 rect drawn with `fs`, buffer binding 0 = `buffer` and `uniforms`.
void buffer_draw(Rig& rig, const FragmentShader* fs, ResourceId buffer, glm::uvec4 uniforms, const char* label) {
  const std::vector<glm::vec4> pos = rect(0, 0, 64, 64, 0.5f, 64, 64);
  const ResourceId b = rig.dev.create_buffer("pos", pos.size() * 16);
  rig.dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  DrawCommand cmd;
  cmd.pipeline.vs = &kClipVS;
  cmd.pipeline.fs = fs;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
  cmd.count = uint32_t(pos.size());
  cmd.bindings.buffers[0] = buffer;
  cmd.bindings.set_uniforms(uniforms);
  cmd.label = label;
  rig.dev.draw(cmd);
}

// The same rect reading `buffer` with the given stride and read size (AddressedBufferFS).
void addressed_draw(Rig& rig, ResourceId buffer, uint32_t stride, uint32_t read_bytes) {
  buffer_draw(rig, &kAddressedBufferFS, buffer, glm::uvec4(stride, read_bytes, 0, 0), "test");
}

const char* kBufferCaches = "[model]\nfidelity = \"detailed\"\n[cache]\ntexture_bytes = 32768\ntexture_line_bytes = 64\nl2_line_bytes = 64\n";

// By hand: 4096 fragments (64x64) all read one 256-B block (64-B lines, the block line-aligned): 4 lines
// (and the draw fetches its 16 B of uniforms: one more line from DRAM, 64 B).
// Each cost tile's L1 misses them once, L2 (1 MiB+ share of nothing else) once in all: 256 B from DRAM,
// and the L2 sees 4 lines per cost tile that shaded. The footprint rule would say the same DRAM bytes
// (the bound buffer is 256 B); what only the replay gives is the per-tile L1 misses.
TEST(ArchBufferReads, OneBlockReadByEveryFragmentMissesItsFourLinesOnce) {
  Rig rig(arch("desktop-imr", kBufferCaches));
  const ResourceId c = rig.texture(Format::RGBA8, 64, 64);
  const ResourceId block = rig.dev.create_buffer("block", 256);
  ASSERT_EQ(rig.dev.buffer(block).base_address % 64, 0u);
  rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
  addressed_draw(rig, block, 0, 256);
  rig.dev.end_render_pass();
  const PassCost& p = rig.model->last_pass();
  ASSERT_EQ(rig.dev.passes().back().counters.buffer_bytes_read, 4096u * 256);
  // + the draw's 16 B of uniforms: one fresh 64-B line (tests/test_arch_compute_buffers.cpp).
  EXPECT_EQ(p.uniform_reads.dram_bytes, 64u);
  EXPECT_EQ(bytes(p, Traffic::Buffer), 256u + 64u);
  EXPECT_GT(p.latency.l2_requests, 4.0);
  EXPECT_EQ(std::fmod(p.latency.l2_requests, 4.0), 0.0);
  EXPECT_EQ(p.latency.dram_misses, 4.0);
}

// By hand: each fragment reads 4 B at 64 x its pixel index of a 256-KiB storage buffer, so every
// fragment has a line of its own: 4096 lines = 262144 B from DRAM (the counted bytes are 16 KiB, and the
// footprint rule, which cannot see the stride, would charge at most those). On apple-like (HSR) a second
// full-screen layer drawn over the first, reading another such buffer, hides every fragment of the first:
// their reads never happen, so DRAM still reads 262144 B (524288 if the kills did not remove them), plus
// 64 B of uniforms per draw.
TEST(ArchBufferReads, PerPixelAddressesReadTheirLinesAndHiddenQuadsReadNothing) {
  {
    Rig rig(arch("desktop-imr", kBufferCaches));
    const ResourceId c = rig.texture(Format::RGBA8, 64, 64);
    const ResourceId storage = rig.dev.create_buffer("storage", 4096 * 64);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
    addressed_draw(rig, storage, 64, 4);
    rig.dev.end_render_pass();
    ASSERT_EQ(rig.dev.passes().back().counters.buffer_bytes_read, 4096u * 4);
    EXPECT_EQ(bytes(rig.model->last_pass(), Traffic::Buffer), 262144u + 64u);  // + the draw's uniform line
  }
  {
    Rig rig(arch("apple-like", kBufferCaches));
    const ResourceId c = rig.texture(Format::RGBA8, 64, 64);
    const ResourceId under = rig.dev.create_buffer("under", 4096 * 64), over = rig.dev.create_buffer("over", 4096 * 64);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
    addressed_draw(rig, under, 64, 4);
    addressed_draw(rig, over, 64, 4);
    rig.dev.end_render_pass();
    const PassCost& p = rig.model->last_pass();
    ASSERT_EQ(rig.dev.passes().back().counters.buffer_bytes_read, 2u * 4096 * 4);
    ASSERT_EQ(p.kills.hsr, 4096u);
    EXPECT_EQ(bytes(p, Traffic::Buffer), 262144u + 2 * 64u);  // + two draws' uniform lines (HSR does not kill them)
  }
}

// Every shaded lane reads the same list: uniforms.x records of uniforms.z bytes at uniforms.y-byte steps
// of buffer binding 0, in that order (a light loop over one tile's list).
class SameListFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_arch.same_list_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    const glm::uvec4 u = q.res->u<glm::uvec4>();
    TexelSink* sink = buffer_sink(q.sampling);
    for (int lane = 0; lane < 4; ++lane) {
      q.color[0][lane] = glm::vec4(1.0f);
      if (!((q.live >> lane) & 1)) continue;
      for (uint32_t k = 0; k < u.x; ++k) {
        q.counters->buffer_bytes_read += u.z;
        const uint64_t at = q.res->buffers[0]->base_address + uint64_t(k) * u.y;
        if (sink) sink->on_buffer_reads(&at, 1, u.z);
      }
    }
  }
};
const SameListFS kSameListFS;

// The fast fidelity's buffer rule against the detailed LRU replay, by hand. L1 4096 B, 4 ways, 64-B lines:
// 16 sets. Every fragment of a 64x64 full-screen rect reads the same `records` 16-B records at `step` B.
// A quad reads each line once (its lanes read the same records), so the first level sees
// records x quads lines. At a 1024-B step the records are 16 lines apart, all in one set: 4 fit its 4 ways
// (each of the 4 cost tiles, 32x32 work blocks, misses them once: 16 L2 requests), 5 do not and the
// cyclic order misses on every read (5 x quads requests). At a 64-B step 5 records are 5 lines in 5 sets:
// 5 per cost tile. L2 holds the few lines, so DRAM reads each distinct line once. Both fidelities alike.
TEST(ArchBufferReads, FastRuleMatchesTheLruWhenEveryFragmentReadsTheSameList) {
  struct Case {
    uint32_t records, step;
    bool per_quad;          // expected first-level misses: records x quads (else records x 4 cost tiles)
  } cases[] = {{4, 1024, false}, {5, 1024, true}, {5, 64, false}};
  for (const char* fidelity : {"detailed", "fast"})
    for (const Case& k : cases) {
      Rig rig(arch("desktop-imr", std::string("[model]\nfidelity = \"") + fidelity +
                                      "\"\n[cache]\ntexture_bytes = 4096\ntexture_ways = 4\ntexture_line_bytes = 64\nl2_line_bytes = 64\n"));
      const ResourceId c = rig.texture(Format::RGBA8, 64, 64);
      const ResourceId list = rig.dev.create_buffer("list", 8192);
      const uint64_t base = rig.dev.buffer(list).base_address;
      ASSERT_EQ(base % 64, 0u);
      // The precondition of "one set": the hash's high term (line >> 17) is the same for every line read.
      ASSERT_EQ((base >> 6) >> 17, ((base + 4 * 1024) >> 6) >> 17);
      rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
      buffer_draw(rig, &kSameListFS, list, glm::uvec4(k.records, k.step, 16, 0), "list");
      rig.dev.end_render_pass();
      const Counters& fc = rig.dev.passes().back().counters;
      ASSERT_EQ(fc.buffer_bytes_read, 4096u * k.records * 16);
      const PassCost& p = rig.model->last_pass();
      const double expected = k.per_quad ? double(k.records) * double(fc.quads) : double(k.records) * 4;
      EXPECT_EQ(p.latency.l2_requests, expected) << fidelity << " " << k.records << " @" << k.step;
      // Both fidelities also fetch the draw's 16-B uniform block, a fresh line that misses (docs/arch-models.md
      // "Buffers", uniform blocks).
      const uint64_t uniform_bytes = 64;
      EXPECT_EQ(bytes(p, Traffic::Buffer), uint64_t(k.records) * 64 + uniform_bytes) << fidelity << " " << k.records << " @" << k.step;
      EXPECT_EQ(p.latency.dram_misses, double(k.records)) << fidelity;
    }
}

// The per-pixel and hidden-layer cases of the replay, at the fast fidelity: the same bytes by hand, with
// the same 64 B of uniforms per draw (each draw's 16 B block is a fresh line: it misses).
TEST(ArchBufferReads, FastRuleReadsPerPixelLinesAndNothingForHiddenQuads) {
  const std::string fast = "[model]\nfidelity = \"fast\"\n[cache]\ntexture_bytes = 32768\ntexture_line_bytes = 64\nl2_line_bytes = 64\n";
  {
    Rig rig(arch("desktop-imr", fast));
    const ResourceId c = rig.texture(Format::RGBA8, 64, 64);
    const ResourceId storage = rig.dev.create_buffer("storage", 4096 * 64);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
    addressed_draw(rig, storage, 64, 4);
    rig.dev.end_render_pass();
    EXPECT_EQ(bytes(rig.model->last_pass(), Traffic::Buffer), 262144u + 64u);
  }
  {
    Rig rig(arch("apple-like", fast));
    const ResourceId c = rig.texture(Format::RGBA8, 64, 64);
    const ResourceId under = rig.dev.create_buffer("under", 4096 * 64), over = rig.dev.create_buffer("over", 4096 * 64);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
    addressed_draw(rig, under, 64, 4);
    addressed_draw(rig, over, 64, 4);
    rig.dev.end_render_pass();
    const PassCost& p = rig.model->last_pass();
    ASSERT_EQ(p.kills.hsr, 4096u);
    EXPECT_EQ(bytes(p, Traffic::Buffer), 262144u + 2 * 64u);
  }
}

namespace {
// Reads texture binding 0 at the pixel (as a texture, not an input attachment).
class SampleOwnTargetFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_arch.sample_own_fs"; }
  ShaderCost cost() const override { return {0, 1, 0, 0}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane)
      q.color[0][lane] = fetch_texel(*q.res->textures[0], {q.x + (lane & 1), q.y + (lane >> 1)}, 0, 0, 0, *q.sampling);
  }
};
const SampleOwnTargetFS kSampleOwnFS;

// A pass: CLEAR colour (+ optional depth), draw 1 writes colour, draw 2 samples `sampled` as a texture.
PassCost feedback_pass(const ArchConfig& cfg, bool sample_depth, uint32_t W, uint32_t H) {
  Rig rig(cfg);
  ResourceId c = rig.texture(Format::RGBA8, W, H), z = rig.texture(Format::D32F, W, H);
  rig.dev.begin_render_pass(pass({att("color", c, LoadOp::Clear, StoreOp::Store), att("depth", z, LoadOp::Load, StoreOp::Store)}));
  rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kColourFS, false);
  ResourceId b = rig.dev.create_buffer("pos2", 6 * 16);
  const std::vector<glm::vec4> pos = rect(0, 0, float(W), float(H), 0.5f, W, H);
  rig.dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  DrawCommand cmd;
  cmd.pipeline.vs = &kClipVS;
  cmd.pipeline.fs = &kSampleOwnFS;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.pipeline.depth_stencil.depth_test = false;
  cmd.pipeline.depth_stencil.depth_write = false;
  cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
  cmd.count = 6;
  cmd.bindings.textures[0] = sample_depth ? z : c;
  cmd.label = "feedback";
  rig.dev.draw(cmd);
  rig.dev.end_render_pass();
  return rig.model->last_pass();
}
}  // namespace

// Sampling a written attachment of the same render pass splits it on a tiler: every tile's written
// attachments are stored and all attachments reloaded (closed form: one split adds W*H*4 colour stores,
// and W*H*4 colour + W*H*4 depth reloads). A read-only depth attachment (LOAD, no depth writes) can be
// sampled without a split; an IMR has no tiles to flush.
TEST(ArchModels, SamplingAnAttachmentOfTheSamePassSplitsItOnTilers) {
  const uint32_t W = 128, H = 64;
  const uint64_t px = uint64_t(W) * H;
  for (const char* tiler : {"mali-g710-like", "apple-like"}) {
    const ArchConfig cfg = arch(tiler, kNoCompression);
    const PassCost clean = feedback_pass(cfg, true, W, H);
    EXPECT_EQ(clean.render_pass_splits, 0u) << tiler;
    const PassCost split = feedback_pass(cfg, false, W, H);
    EXPECT_EQ(split.render_pass_splits, 1u) << tiler;
    EXPECT_EQ(bytes(split, Traffic::AttachmentStore), bytes(clean, Traffic::AttachmentStore) + px * 4) << tiler;
    EXPECT_EQ(bytes(split, Traffic::AttachmentLoad), bytes(clean, Traffic::AttachmentLoad) + px * 4 + px * 4) << tiler;
    EXPECT_EQ(split.to_json()["render_pass_splits"], 1);
  }
  const PassCost imr = feedback_pass(arch("desktop-imr"), false, W, H);
  EXPECT_EQ(imr.render_pass_splits, 0u);
}

// ---- DRAM categories in closed form (issue 17) ----

namespace {
// Four varyings per vertex, so the geometry modes differ in what they write.
class VaryingVS final : public VertexShader {
 public:
  const char* name() const override { return "test_arch.varying_vs"; }
  int varying_count() const override { return 4; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override {
    out.clip = in.attr[0];
    for (int i = 0; i < 4; ++i) out.varyings[i] = 0.5f;
  }
};
const VaryingVS kVaryingVS;

// One non-indexed draw of two triangles: one inside the first 16x16 tile of the 64x64 target (one bin
// entry whatever the tile size), one wholly left of the target (culled, not binned), so 6 vertices are
// fetched and shaded, 2 primitives go in and 1 is rasterized.
PassCost two_triangles(const ArchConfig& cfg) {
  Rig rig(cfg);
  const uint32_t W = 64, H = 64;
  ResourceId c = rig.texture(Format::RGBA8, W, H);
  rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
  std::vector<glm::vec4> pos = {px(2, 2, 0.5f, W, H), px(2, 14, 0.5f, W, H), px(14, 14, 0.5f, W, H),
                                px(-90, 4, 0.5f, W, H), px(-90, 40, 0.5f, W, H), px(-70, 40, 0.5f, W, H)};
  ResourceId b = rig.dev.create_buffer("pos", pos.size() * 16);
  rig.dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  DrawCommand cmd;
  cmd.pipeline.vs = &kVaryingVS;
  cmd.pipeline.fs = &kColourFS;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.pipeline.depth_stencil.depth_test = false;
  cmd.pipeline.depth_stencil.depth_write = false;
  cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
  cmd.count = 6;
  cmd.bindings.set_uniforms(glm::vec4(1.0f));
  cmd.label = "two";
  rig.dev.draw(cmd);
  rig.dev.end_render_pass();
  const PassCost p = rig.model->last_pass();
  return p;
}
}  // namespace

// Vertex, index and varying bytes by geometry.mode, from the documented rules (docs/arch-models.md): the
// draw is non-indexed (no index reads) and its 6 x 16 B of positions are two 64-byte L2 lines (128 B),
// each read from DRAM once; binning writes
// per shaded vertex its 16-byte position plus 4 x 4 bytes of varyings (full), the varyings only of the
// vertices of surviving primitives (idvs: 3 of 6), or no varyings at all (dvs), which then shades the
// survivors again in the fragment phase from fresh inputs: half of the 2 lines (1 of 2 primitives
// survives) fetched again after the binning fetch, at stack distance 1 line, which the vertex share of
// L2 holds (the pass's few hundred bytes fit L2), so no DRAM byte (until session 10: 3 x 16 B read raw).
// The fragment
// phase reads back, per bin entry (1 here), its share of the shaded vertices (6 / 2 primitives = 3) with
// what binning stored of them; binned data goes through L2 and is read back from it while its footprint
// fits the binned share of L2 (half of it), so these few hundred bytes are never read from DRAM.
TEST(ArchTraffic, GeometryModesInClosedForm) {
  const uint64_t V = 6, survivors = 3, pos_bytes = 16, varying_bytes = 16, per_entry = 3;
  const uint64_t fetched = 2 * 64;  // V x input_bytes = 96 B in two L2 lines
  struct Case {
    const char* mode;
    uint64_t varyings, vertex_read;
  } cases[] = {{"full", V * (pos_bytes + varying_bytes), fetched},
               {"idvs", V * pos_bytes + survivors * varying_bytes, fetched},
               {"dvs", V * pos_bytes, fetched}};
  (void)per_entry;  // read back from L2 (above), so it adds no DRAM bytes
  for (const Case& c : cases) {
    const PassCost p = two_triangles(arch("mali-g710-like", std::string(kNoCompression) + "[geometry]\nmode = \"" + c.mode + "\"\n"));
    EXPECT_EQ(bytes(p, Traffic::Varyings), c.varyings) << c.mode;
    EXPECT_EQ(bytes(p, Traffic::Vertex), c.vertex_read) << c.mode;
    EXPECT_EQ(bytes(p, Traffic::Index), 0u) << c.mode;
  }
  // An IMR has no binning: no varyings or parameter buffer in memory, the same vertex and index reads.
  const PassCost imr = two_triangles(arch("desktop-imr", kNoCompression));
  EXPECT_EQ(bytes(imr, Traffic::Varyings), 0u);
  EXPECT_EQ(bytes(imr, Traffic::ParameterBuffer), 0u);
  EXPECT_EQ(bytes(imr, Traffic::Vertex), fetched);
  EXPECT_EQ(bytes(imr, Traffic::Index), 0u);
}

// MSAA resolve on an IMR: the 4x RGBA8 target (16 B a pixel) is read once and the 1x one (4 B) written.
// An IMR renders into memory, so its samples are written as they are drawn whatever the store op.
TEST(ArchTraffic, MsaaResolveReadsEverySampleAndWritesThePixel) {
  const uint32_t W = 64, H = 32;
  Rig rig(arch("desktop-imr", kNoCompression));
  ResourceId ms = rig.texture(Format::RGBA8, W, H, 4), one = rig.texture(Format::RGBA8, W, H);
  AttachmentDesc a = att("colour", ms, LoadOp::Clear, StoreOp::DontCare);
  a.resolve_to = one;
  rig.dev.begin_render_pass(pass({a}));
  rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kColourFS, false);
  rig.dev.end_render_pass();
  const PassCost& p = rig.model->last_pass();
  EXPECT_EQ(bytes(p, Traffic::Resolve), uint64_t(W) * H * (16 + 4));
  EXPECT_EQ(bytes(p, Traffic::AttachmentStore), uint64_t(W) * H * 16) << "one write of every sample";
}

// Parameter-buffer overflow: with a 64 KiB parameter buffer, P bytes of polygon lists force ceil(P / 64 Ki)
// - 1 partial renders, each storing and reloading every attachment (here 4 B a pixel). Mali's
// hierarchical lists on 256x256: 8 B per (primitive, bin) pair plus a 64 B prologue and an 8 B header
// per bin of every level (16 px: 256 bins, 32: 64, 64: 16, 128: 4, 256 to 4096: 1 each, 345 in all), so
// P = 8 x pairs + 64 + 345 x 8. The lists are written to DRAM once and read back through the shared L2
// (P <= DRAM parameter-buffer bytes <= 2P).
TEST(ArchTraffic, ParameterBufferOverflowCausesPartialRenders) {
  const uint32_t W = 256, H = 256;
  Rig rig(arch("mali-g710-like", std::string(kNoCompression) + "[geometry]\nparameter_buffer_bytes = 65536\n"));
  ResourceId c = rig.texture(Format::RGBA8, W, H);
  rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
  // 150,000 one-pixel triangles spread over the tiles: one bin entry each, few fragments.
  std::vector<glm::vec4> pos;
  for (uint32_t i = 0; i < 150000; ++i) {
    const float x = float(i % W) + 0.25f, y = float((i / W) % H) + 0.25f;
    for (const glm::vec4& v : {px(x, y, 0.5f, W, H), px(x, y + 1.0f, 0.5f, W, H), px(x + 1.0f, y + 1.0f, 0.5f, W, H)}) pos.push_back(v);
  }
  rig.draw(pos, &kColourFS, false);
  rig.dev.end_render_pass();
  const PassCost& p = rig.model->last_pass();
  const uint64_t P = 8 * p.binning.primitive_tile_pairs + 64 + 345 * 8, cap = 65536;
  EXPECT_GE(bytes(p, Traffic::ParameterBuffer), P);
  EXPECT_LE(bytes(p, Traffic::ParameterBuffer), 2 * P);
  ASSERT_GT(P, 2 * cap) << "the test needs an overflow";
  const uint64_t partial = (P + cap - 1) / cap - 1;
  EXPECT_EQ(p.partial_renders, partial);
  EXPECT_EQ(bytes(p, Traffic::AttachmentStore), (partial + 1) * W * H * 4) << "the final store and one per flush";
  EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), partial * W * H * 4);
}

// ---- texture, depth_metadata and the sysmem path in closed form (issue 17) ----

namespace {
// One full-screen draw (two triangles) whose fragments fetch texture binding 0 at their own pixel
// (nearest, level 0): every texel of a W x H texture is read, those on the diagonal twice (its quads run
// for both triangles).
PassCost sample_every_texel(const ArchConfig& cfg, uint32_t W, uint32_t H, Format tex_format) {
  Rig rig(cfg);
  ResourceId c = rig.texture(Format::RGBA8, W, H), tex = rig.texture(tex_format, W, H);
  rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
  const std::vector<glm::vec4> pos = rect(0, 0, float(W), float(H), 0.5f, W, H);
  ResourceId b = rig.dev.create_buffer("pos", pos.size() * 16);
  rig.dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  DrawCommand cmd;
  cmd.pipeline.vs = &kClipVS;
  cmd.pipeline.fs = &kSampleOwnFS;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
  cmd.count = 6;
  cmd.bindings.textures[0] = tex;
  cmd.label = "sample";
  rig.dev.draw(cmd);
  rig.dev.end_render_pass();
  return rig.model->last_pass();
}
}  // namespace

// Texture bytes: a texture much smaller than L2 (16 or 32 KiB against 2-3 MiB) is read from DRAM once,
// line by line, however many cores' texture caches miss on it and however often the diagonal re-reads
// it: DRAM texture bytes = its size (whole 64-byte lines, since the rows are multiples of 64 bytes).
TEST(ArchTraffic, TextureReadsAreTheTextureOnceWhenItFitsL2) {
  const uint32_t W = 64, H = 64;
  for (const char* a : {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"})
    for (Format f : {Format::RGBA8, Format::RGBA16F}) {
      const PassCost p = sample_every_texel(arch(a, kNoCompression), W, H, f);
      EXPECT_EQ(bytes(p, Traffic::Texture), uint64_t(W) * H * format_info(f).bytes) << a << " " << format_info(f).bytes << " B/texel";
    }
}

// Adreno's LRZ buffer: with a binning pass (more than 2 bins) and hsr.mode = "lrz", one Z16 per 8x8 block
// of the depth attachment is written by the binning pass: ceil(W / 8) x ceil(H / 8) x 2 bytes (x samples);
// the bins read it back through L2, and a buffer this small (well under half of L2) is resident, so no
// DRAM reads. No depth attachment, or an architecture without LRZ: no depth metadata.
TEST(ArchTraffic, LrzDepthMetadataIsOneZ16PerBlock) {
  const uint32_t W = 2000, H = 1000;  // 2000 / 8 = 250, 1000 / 8 = 125 blocks
  // L2 is shared by every client (Che's approximation): with the preset's L2 the 8 MB colour store
  // stream evicts part of the LRZ buffer between its write and its read-back. A 16 MiB L2 holds both,
  // so the read-back hits and DRAM sees the buffer written once.
  const ArchConfig cfg = arch("adreno-740-like", std::string(kNoCompression) +
                                                     "[gmem]\nsysmem_autotune = false\n[cache]\nl2_bytes = 16777216\n");
  ASSERT_EQ(cfg.i("hsr.lrz_block_px"), 8);
  ASSERT_LE(uint64_t(W) * H * 4 + 250ull * 125 * 2, uint64_t(cfg.i("cache.l2_bytes"))) << "every client fits L2";
  Rig rig(cfg);
  ResourceId c = rig.texture(Format::RGBA8, W, H), d = rig.texture(Format::D32F, W, H);
  rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store), att("depth", d, LoadOp::Clear, StoreOp::DontCare)}));
  rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kColourFS, true);
  rig.dev.end_render_pass();
  const PassCost& p = rig.model->last_pass();
  ASSERT_GT(p.onchip.tiles, 2u) << "the test needs a binning pass";
  const uint64_t lrz = 250ull * 125 * 2;
  ASSERT_LE(lrz, uint64_t(cfg.i("cache.l2_bytes")) / 2);
  EXPECT_EQ(p.dram_bytes[int(Traffic::DepthMetadata)], lrz);
  EXPECT_EQ(bytes(p, Traffic::AttachmentStore), uint64_t(W) * H * 4) << "colour stored once, depth not stored";
  EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), 0u);
  const PassCost mali = layers(arch("mali-g710-like", kNoCompression), 256, 256, true);
  EXPECT_EQ(bytes(mali, Traffic::DepthMetadata), 0u) << "no LRZ buffer on Mali";
}

// turnip's sysmem path: one draw, one sample, no history, so the autotune renders straight to memory
// (tu_autotune.cc: GMEM only for MSAA or more than 5 draws), costed like an IMR without fast clears:
// the clear writes each surface once (colour and depth, 4 B a pixel each), the full-screen draw writes
// the colour again and reads and writes depth (depth tests read the old value; DontCare does not keep
// an IMR from writing it); the surfaces (32 KiB each) fit the ROP caches, so nothing is written twice.
// The draw is non-indexed, so it reads no indices, and its 6 x 16 B of vertices are two 64-byte L2 lines
// (128 B); its 16 B of uniforms (the colour) are one fresh 64-B line, read from DRAM (buffer). The same
// pass with 6 draws is binned in GMEM instead: colour stored once.
TEST(ArchTraffic, TurnipSysmemPassBytesInClosedForm) {
  const uint32_t W = 128, H = 64;
  const uint64_t px = uint64_t(W) * H;
  const ArchConfig cfg = arch("adreno-740-like", std::string(kNoCompression) + "fast_clear = false\n");
  for (int draws : {1, 6}) {
    Rig rig(cfg);
    ResourceId c = rig.texture(Format::RGBA8, W, H), d = rig.texture(Format::D32F, W, H);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store), att("depth", d, LoadOp::Clear, StoreOp::DontCare)}));
    for (int i = 0; i < draws; ++i) rig.draw(rect(0, 0, float(W), float(H), 0.5f - 0.01f * float(i), W, H), &kColourFS, true);
    rig.dev.end_render_pass();
    const PassCost& p = rig.model->last_pass();
    if (draws == 1) {
      EXPECT_EQ(p.mode, "sysmem");
      EXPECT_EQ(bytes(p, Traffic::AttachmentStore), px * 4 * 2 + px * 4 * 2) << "clear + draw, colour and depth";
      EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), px * 4) << "the depth test's reads";
      ASSERT_EQ(cfg.i("cache.l2_line_bytes"), 64);
      EXPECT_EQ(bytes(p, Traffic::Index), 0u);
      EXPECT_EQ(bytes(p, Traffic::Vertex), 2u * 64);
      EXPECT_EQ(bytes(p, Traffic::Buffer), 64u) << "the draw's uniform line";
      EXPECT_EQ(p.dram_total_bytes(), px * 4 * 5 + 2 * 64 + 64);
    } else {
      EXPECT_NE(p.mode, "sysmem");
      EXPECT_EQ(bytes(p, Traffic::AttachmentStore), px * 4) << "GMEM: only the stored colour leaves the chip";
      EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), 0u);
    }
  }
}

// A render pass with two subpasses on an IMR: subpass 0 writes A (RGBA8) and depth over the left half
// (x < 128), subpass 1 writes B (RGBA8) over x >= 64, 256x128 pixels, no compression, fast-cleared. A
// subpass's fragments touch only the attachments it writes, so each attachment is written once at the
// pixels of its own subpass: A and depth 128 x 128 x 4 bytes, B 192 x 128 x 4, nothing read (cleared
// fast, no blending), in both fidelities. (Counting every fragment of the pass as a touch of every
// attachment would write all three over the 256 x 128 union.) Detailed: one ROP access per line of each
// attachment's own pixels, none a hit.
TEST(ArchFidelity, ImrSubpassTouchesOnlyTheAttachmentsItWrites) {
  const uint32_t W = 256, H = 128;
  for (const char* f : {"fast", "detailed"}) {
    const ArchConfig cfg = arch("desktop-imr", std::string("[model]\nfidelity = \"") + f + "\"\n" + kNoCompression);
    Rig rig(cfg);
    ResourceId a = rig.texture(Format::RGBA8, W, H), b = rig.texture(Format::RGBA8, W, H), d = rig.texture(Format::D32F, W, H);
    SubpassDesc s0, s1;
    s0.colors = {0};
    s0.depth_stencil = 2;
    s1.colors = {1};
    rig.dev.begin_render_pass(pass({att("a", a, LoadOp::Clear, StoreOp::Store), att("b", b, LoadOp::Clear, StoreOp::Store),
                                    att("depth", d, LoadOp::Clear, StoreOp::DontCare)},
                                   {s0, s1}));
    rig.draw(rect(0, 0, 128, float(H), 0.5f, W, H), &kColourFS, true);
    rig.dev.next_subpass();
    rig.draw(rect(64, 0, float(W), float(H), 0.5f, W, H), &kColourFS, false);
    rig.dev.end_render_pass();
    const PassCost p = rig.model->last_pass();
    EXPECT_EQ(bytes(p, Traffic::AttachmentStore), uint64_t(128 * 128 + 192 * 128 + 128 * 128) * 4) << f;
    EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), 0u) << f;
    if (std::string(f) == "detailed") {
      const uint64_t line = uint64_t(cfg.i("cache.rop_line_bytes"));
      EXPECT_EQ(p.caches.at("rop_colour").accesses, uint64_t(128 * 128 + 192 * 128) * 4 / line);
      EXPECT_EQ(p.caches.at("rop_colour").hits, 0u);
      EXPECT_EQ(p.caches.at("rop_depth").accesses, uint64_t(128 * 128) * 4 / line);
    }
  }
}

// An IMR pass writes back whole ROP lines, however few of their pixels a fragment touched, in both
// fidelities. A 64-byte line holds 2^k pixels as a block 2^ceil(k/2) wide: 4x4 of RGBA8 (4 B), 4x2 of
// RGBA16F (8 B). An 8x6 rectangle at (2, 1) covers pixels x 2..9, y 1..6: block columns 2/4 = 0 .. 9/4 = 2
// (3), block rows 1/4 = 0 .. 6/4 = 1 (2) of RGBA8: 6 lines = 384 B (192 B of pixels); rows 1/2 = 0 .. 6/2 =
// 3 (4) of RGBA16F: 12 lines = 768 B (384 B of pixels). Fast-cleared, no blending: nothing read.
TEST(ArchFidelity, ImrWritesBackWholeLinesOfTheTouchedPixels) {
  const uint32_t W = 64, H = 32;
  for (const char* f : {"fast", "detailed"})
    for (const auto& [format, line_bytes] : {std::pair{Format::RGBA8, 384ull}, std::pair{Format::RGBA16F, 768ull}}) {
      Rig rig(arch("desktop-imr", std::string("[model]\nfidelity = \"") + f + "\"\n" + kNoCompression));
      ResourceId c = rig.texture(format, W, H);
      rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
      rig.draw(rect(2, 1, 10, 7, 0.5f, W, H), &kColourFS, false);
      rig.dev.end_render_pass();
      const PassCost p = rig.model->last_pass();
      EXPECT_EQ(p.modelled_fragments_shaded, 48u) << f;
      EXPECT_EQ(bytes(p, Traffic::AttachmentStore), line_bytes) << f << " " << int(format);
      EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), 0u) << f;
    }
}

// Two subpasses write the same 256x256 RGBA8 target (S = 256 KiB) over the whole screen, one draw each,
// through a 16 KiB ROP cache and a 16 KiB L2 (the target's share H: 16384 - 480 <= H <= 16384, as in
// ImrOverdrawFastAgreesWithDetailedWithinTheCacheCapacity). Detailed: the second subpass's sweep finds
// none of the first's lines (a cyclic sweep larger than both caches), so every line is written twice:
// 2 S = 524288 B. Fast: S of lines, plus the S the second subpass touches again after the first touched
// all of it, each missing with (1 - 16384 / S)(1 - H / S): at H = 16384, (15/16)(15/16) = 0.87890625 ->
// S x 1.87890625 = 492544 B; at H = 15904, (15/16)(1 - 15904 / 262144) = 0.88062286 -> 492992.6 B. No
// re-touch inside a subpass (one layer each), so the primitive-pair term adds nothing.
TEST(ArchFidelity, ImrLaterSubpassRetouchesMissAsTheFootprint) {
  const uint32_t W = 256, H = 256;
  for (const char* f : {"fast", "detailed"}) {
    Rig rig(arch("desktop-imr", std::string("[model]\nfidelity = \"") + f + "\"\n" + kNoCompression +
                                    "[cache]\nrop_partitions = 1\ncolour_bytes = 16384\nl2_bytes = 16384\n"));
    ResourceId c = rig.texture(Format::RGBA8, W, H);
    SubpassDesc s0, s1;
    s0.colors = {0};
    s1.colors = {0};
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}, {s0, s1}));
    rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kColourFS, false);
    rig.dev.next_subpass();
    rig.draw(rect(0, 0, float(W), float(H), 0.5f, W, H), &kColourFS, false, glm::vec4(0.5f));
    rig.dev.end_render_pass();
    const PassCost p = rig.model->last_pass();
    EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), 0u) << f;
    if (std::string(f) == "detailed") {
      EXPECT_EQ(bytes(p, Traffic::AttachmentStore), 524288u);
    } else {
      EXPECT_GE(bytes(p, Traffic::AttachmentStore), 492544u);
      EXPECT_LE(bytes(p, Traffic::AttachmentStore), 492993u);
    }
  }
}

// Re-touches by near primitives hit, in both fidelities. Two layers over a 256x256 RGBA8 target (S = 256
// KiB; 16 KiB ROP cache, 16 KiB L2), each one draw of 1024 rectangles of 8x8 pixels (2 triangles each):
// every pixel gets two fragments. The replay gives a block's two touches to the first two primitives
// whose bounds cover it: the two triangles of its first-layer rectangle, one after the other (the
// second starts 2 x 2 = 4 lines after the first, far inside the (16384 + H) / 64 >= 504 lines of the
// caches), so the second touch hits and each line is written once: S = 262144 B, in both fidelities
// (the old fast rule charged S + S (15/16)(1 - H/S) ~ 492.5 KB for the same re-touches).
TEST(ArchFidelity, ImrRetouchesByTheNextPrimitiveOverABlockHit) {
  const uint32_t W = 256, H = 256;
  std::vector<glm::vec4> layer;
  for (uint32_t y = 0; y < H; y += 8)
    for (uint32_t x = 0; x < W; x += 8)
      for (const glm::vec4& v : rect(float(x), float(y), float(x + 8), float(y + 8), 0.5f, W, H)) layer.push_back(v);
  for (const char* f : {"fast", "detailed"}) {
    Rig rig(arch("desktop-imr", std::string("[model]\nfidelity = \"") + f + "\"\n" + kNoCompression +
                                    "[cache]\nrop_partitions = 1\ncolour_bytes = 16384\nl2_bytes = 16384\n"));
    ResourceId c = rig.texture(Format::RGBA8, W, H);
    rig.dev.begin_render_pass(pass({att("colour", c, LoadOp::Clear, StoreOp::Store)}));
    rig.draw(layer, &kColourFS, false);
    rig.draw(layer, &kColourFS, false, glm::vec4(0.5f));
    rig.dev.end_render_pass();
    const PassCost p = rig.model->last_pass();
    EXPECT_EQ(p.modelled_fragments_shaded, 2ull * W * H) << f;
    EXPECT_EQ(bytes(p, Traffic::AttachmentStore), 262144u) << f;
    EXPECT_EQ(bytes(p, Traffic::AttachmentLoad), 0u) << f;
  }
}
