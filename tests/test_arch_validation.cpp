// Relative results vendors and papers published, as regression tests: the direction, and the size within
// a factor of two (the sources measured other scenes on phones; ours are small frames of the project's
// own passes). Each test names its source figure; docs/arch-models.md ("Validation") gives ours and the gap.
#include <gtest/gtest.h>

#include <cstdio>

#include "arch/model.h"
#include "sim/device.h"
#include "sim/observers.h"
#include "sim/scene.h"
#include "test_support.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/workload.h"

using namespace tessera;

namespace {

ArchConfig arch(const std::string& base, const std::string& overrides = "") {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n" + overrides, "test.toml");
}

uint64_t bytes(const PassCost& c, Traffic t) { return c.dram_bytes[int(t)]; }

struct Target {
  Format format = Format::RGBA8;
  uint32_t samples = 1;
  LoadOp load = LoadOp::Clear;
  StoreOp store = StoreOp::Store;
  bool resolve = false;  // resolved at the end of the pass into a 1x target of the same format
};

// One render pass with no draws over W x H on `cfg`, one attachment per target; its cost.
PassCost pass(const ArchConfig& cfg, uint32_t W, uint32_t H, const std::vector<Target>& targets) {
  Device dev;
  std::unique_ptr<ArchModel> model = make_arch_model(cfg);
  model->attach_device(&dev);
  dev.set_observer(model.get());
  model->begin_frame(0);
  RenderPassDesc rp;
  rp.name = "pass";
  for (size_t i = 0; i < targets.size(); ++i) {
    TextureDesc td;
    td.name = "t" + std::to_string(i);
    td.format = targets[i].format;
    td.width = W;
    td.height = H;
    td.samples = targets[i].samples;
    AttachmentDesc a;
    a.name = td.name;
    a.texture = dev.create_texture(td);
    a.load = targets[i].load;
    a.store = targets[i].store;
    if (targets[i].resolve) {
      td.name += ".resolved";
      td.samples = 1;
      a.resolve_to = dev.create_texture(td);
    }
    rp.attachments.push_back(a);
  }
  dev.begin_render_pass(rp);
  dev.end_render_pass();
  dev.set_observer(nullptr);
  return model->last_pass();
}

constexpr double kMiB = 1024.0 * 1024.0;

// Checks `ours` against the source's figure: same sign, and within a factor of two.
void expect_within_factor_two(double ours, double source, const std::string& what) {
  std::printf("%s: ours %.4g, source %.4g, ratio %.2f\n", what.c_str(), ours, source, ours / source);
  EXPECT_GT(ours * source, 0.0) << what << ": ours " << ours << ", source " << source << " (direction)";
  EXPECT_GE(std::abs(ours), std::abs(source) / 2) << what << ": ours " << ours << ", source " << source;
  EXPECT_LE(std::abs(ours), std::abs(source) * 2) << what << ": ours " << ours << ", source " << source;
}

}  // namespace

// Vulkan-Samples `render_passes` (Arm, Mali, 2220x1080 at 60 fps): colour loadOp LOAD instead of CLEAR
// costs about 600 MiB/s of reads; depth storeOp STORE instead of DONT_CARE about 555 MiB/s of writes
// (the tutorial expects 2220 x 1080 x 4 B x 60 = 575 MB/s). Ours on mali-g710-like, per frame x 60.
TEST(ArchValidation, ArmRenderPassesLoadAndStoreOps) {
  const uint32_t W = 2220, H = 1080;
  const ArchConfig mali = arch("mali-g710-like", "[compression]\ntransaction_elimination = false\n");
  const PassCost clear = pass(mali, W, H, {{Format::RGBA8, 1, LoadOp::Clear, StoreOp::Store}, {Format::D32F, 1, LoadOp::Clear, StoreOp::DontCare}});
  const PassCost load = pass(mali, W, H, {{Format::RGBA8, 1, LoadOp::Load, StoreOp::Store}, {Format::D32F, 1, LoadOp::Clear, StoreOp::DontCare}});
  const PassCost store_depth = pass(mali, W, H, {{Format::RGBA8, 1, LoadOp::Clear, StoreOp::Store}, {Format::D32F, 1, LoadOp::Clear, StoreOp::Store}});
  // A LOAD of a surface never stored compressed reads it raw: 2220 x 1080 x 4 B.
  const double load_reads = double(load.dram_read_bytes) - double(clear.dram_read_bytes);
  expect_within_factor_two(load_reads * 60 / kMiB, 600.0, "LOAD vs CLEAR reads, MiB/s");
  const double depth_writes = double(store_depth.dram_write_bytes) - double(clear.dram_write_bytes);
  expect_within_factor_two(depth_writes * 60 / kMiB, 555.0, "depth STORE vs DONT_CARE writes, MiB/s");
}

// Vulkan-Samples `msaa` (Arm): resolving 4x MSAA in the tile write-back at 1080p60 costs about 500 MB/s;
// storing the samples and resolving them separately (vkCmdResolveImage) about 3.9 GB/s. Ours: a 4x RGBA8
// pass resolved on write-back, against the same pass storing its samples plus a resolve pass that loads
// them and writes the 1x target. Arm's 500 MB/s is the raw 1x target at 60 fps (1920 x 1080 x 4 B x 60 =
// 498 MB/s), so AFBC is off here: our passes draw nothing, and a constant target would compress to
// almost nothing.
TEST(ArchValidation, ArmMsaaResolveInTileAgainstSeparate) {
  const uint32_t W = 1920, H = 1080;
  const ArchConfig mali = arch("mali-g710-like", "[compression]\ncolour = \"none\"\ntransaction_elimination = false\n");
  const PassCost inline_resolve = pass(mali, W, H, {{Format::RGBA8, 4, LoadOp::Clear, StoreOp::DontCare, true}});
  const PassCost stored = pass(mali, W, H, {{Format::RGBA8, 4, LoadOp::Clear, StoreOp::Store}});
  const PassCost resolve_pass = pass(mali, W, H, {{Format::RGBA8, 4, LoadOp::Load, StoreOp::DontCare, true}});
  expect_within_factor_two(double(inline_resolve.dram_total_bytes()) * 60 / 1e6, 500.0, "inline resolve, MB/s");
  expect_within_factor_two(double(stored.dram_total_bytes() + resolve_pass.dram_total_bytes()) * 60 / 1e9, 3.9,
                           "separate resolve, GB/s");
}

namespace {
// The frame cost of the deferred workload on the default scene at 480x270 with the given options.
PassCost deferred_frame(const ArchConfig& cfg, const std::map<std::string, std::string>& options) {
  static const Scene scene = make_default_scene();
  Device dev;
  std::unique_ptr<ArchModel> model = make_arch_model(cfg);
  model->attach_device(&dev);
  auto w = make_workload("deferred");
  w->configure(resolve_options(*w, options));
  FrameRenderer renderer(*w, make_effects(""));
  renderer.prepare(dev, scene);
  ViewRequest view;
  view.width = 480;
  view.height = 270;
  dev.set_observer(model.get());
  model->begin_frame(0);
  renderer.render(dev, make_frame_input(scene, scene.evaluate(0.0f), view, 0, 0.0f));
  dev.set_observer(nullptr);
  return model->frame();
}
}  // namespace

// Vulkan-Samples `render_subpasses` (Arm): deferred shading with the G-buffer in merged subpasses, against
// separate render passes, about 70% less bandwidth at 2220x1080 (SnapdragonGameStudios `sub_pass`: 60%).
// Ours: the deferred workload's merge = subpass against none on mali-g710-like, frame DRAM.
TEST(ArchValidation, ArmSubpassMergeSavesBandwidth) {
  const ArchConfig mali = arch("mali-g710-like", "[compression]\ntransaction_elimination = false\n");
  const PassCost none = deferred_frame(mali, {{"merge", "none"}});
  const PassCost merged = deferred_frame(mali, {{"merge", "subpass"}});
  // The frame total: direction only. Ours saves 22 % at 480x270, a third of Arm's 70 %: the default
  // scene covers about 10 % of the screen, so binning, textures and the tonemap pass, which the merge
  // does not touch, dilute the saving (the gap is in docs/arch-models.md, "Validation").
  EXPECT_LT(merged.dram_total_bytes(), none.dram_total_bytes());
  // The traffic the merge addresses, attachments (G-buffer stores and their reloads by lighting):
  // within a factor of two of Arm's figure.
  auto attachments = [](const PassCost& c) {
    return double(bytes(c, Traffic::AttachmentLoad) + bytes(c, Traffic::AttachmentStore) + bytes(c, Traffic::CompressionMetadata));
  };
  expect_within_factor_two((attachments(none) - attachments(merged)) / attachments(none), 0.70,
                           "subpass merge, share of attachment DRAM saved");
}

namespace {
// One functional frame of the forward workload on `scene` at 480x270 (the camera framing its bounds),
// observed by `observer` (the models must have begun their frame).
void render_forward_480x270(Device& dev, const Scene& scene, PipelineObserver* observer) {
  auto w = make_workload("forward");
  w->configure(resolve_options(*w, {}));
  FrameRenderer renderer(*w, make_effects(""));
  renderer.prepare(dev, scene);
  ViewRequest view;
  view.width = 480;
  view.height = 270;
  dev.set_observer(observer);
  renderer.render(dev, make_frame_input(scene, scene.evaluate(0.0f), view, 0, 0.0f));
  dev.set_observer(nullptr);
}
}  // namespace

// Antochi et al., LNCS 3133 (2004): the scene buffer (binned primitives) grows as tiles shrink, by the
// overlap factor (1 + w/tw)(1 + h/th) of a w x h bounding box on tw x th tiles. Ours: fixed tiles of 16,
// 32 and 64 px on the default scene (forward, 480x270, flat tiler): the (primitive, tile) pairs and the
// polygon-list bytes fall as tiles grow (direction only: the size depends on the scene's boxes).
TEST(ArchValidation, AntochiSceneBufferFallsWithTileSize) {
  static const Scene scene = make_default_scene();
  uint64_t previous_pb = ~0ull, previous_pairs = ~0ull;
  for (int side : {16, 32, 64}) {
    const std::string s = std::to_string(side);
    const ArchConfig cfg = arch("mali-g710-like", "[tile]\nsizing = \"fixed\"\nwidth_px = " + s + "\nheight_px = " + s +
                                                      "\n[geometry]\ntiler = \"flat\"\n");
    Device dev;
    std::unique_ptr<ArchModel> model = make_arch_model(cfg);
    model->attach_device(&dev);
    model->begin_frame(0);
    render_forward_480x270(dev, scene, model.get());
    const uint64_t pb = bytes(model->frame(), Traffic::ParameterBuffer), pairs = model->frame().binning.primitive_tile_pairs;
    EXPECT_LT(pb, previous_pb) << side << " px tiles";
    EXPECT_LT(pairs, previous_pairs) << side << " px tiles";
    EXPECT_GT(pairs, 0u);
    previous_pb = pb, previous_pairs = pairs;
  }
}

namespace {
// AFBC on against off on mali-g710-like (transaction elimination off, so every store is counted), both
// models observing one functional render of the forward workload on `scene` at 480x270 (the camera
// framing its bounds): the frame's relative change of DRAM bytes.
double afbc_delta(const Scene& scene) {
  Device dev;
  std::unique_ptr<ArchModel> on = make_arch_model(arch("mali-g710-like", "[compression]\ntransaction_elimination = false\n"));
  std::unique_ptr<ArchModel> off =
      make_arch_model(arch("mali-g710-like", "[compression]\ncolour = \"none\"\ntransaction_elimination = false\n"));
  ObserverFanOut fan;
  for (ArchModel* m : {on.get(), off.get()}) {
    m->attach_device(&dev);
    fan.add(m);
  }
  on->begin_frame(0);
  off->begin_frame(0);
  render_forward_480x270(dev, scene, &fan);
  const PassCost& a = on->frame();
  const PassCost& b = off->frame();
  EXPECT_LT(bytes(a, Traffic::AttachmentStore), bytes(b, Traffic::AttachmentStore));
  return (double(a.dram_total_bytes()) - double(b.dram_total_bytes())) / double(b.dram_total_bytes());
}
}  // namespace

// Vulkan-Samples `afbc` (Arm, Mali, Sponza, 2220x1080): AFBC on the swapchain takes the external
// bandwidth from 788 to 528.6 MiB/s, -33 % of the frame's traffic. Ours: the forward frame (its HDR target
// and the display target are the colour targets AFBC compresses; the tonemap pass then samples the HDR
// target compressed) on the default scene and on DamagedHelmet, against AFBC off, frame DRAM.
TEST(ArchValidation, ArmAfbcOnOff) {
  static const Scene scene = make_default_scene();
  expect_within_factor_two(afbc_delta(scene), -0.33, "AFBC on vs off, default scene, share of frame DRAM");
  const std::string helmet = test::scene_path("DamagedHelmet/glTF-Binary/DamagedHelmet.glb");
  TESSERA_REQUIRE_SCENE(helmet);
  expect_within_factor_two(afbc_delta(load_gltf(helmet)), -0.33, "AFBC on vs off, DamagedHelmet, share of frame DRAM");
}
