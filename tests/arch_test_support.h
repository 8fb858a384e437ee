// What the architecture-model tests share beyond test_support.h: the forward workload's default-scene
// frame costed on one architecture, per pass and for the frame.
#pragma once

#include <tbb/global_control.h>

#include <memory>

#include <nlohmann/json.hpp>

#include "arch/model.h"
#include "sim/device.h"
#include "sim/scene.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/workload.h"

namespace tessera::test {

// Zero-cost shaders for hand-built draws whose costs are worked out by hand: the position from
// attribute 0 with no varyings, and a white colour.
class PositionVS final : public VertexShader {
 public:
  const char* name() const override { return "test.position_vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override { out.clip = in.attr[0]; }
};
class WhiteFS final : public FragmentShader {
 public:
  const char* name() const override { return "test.white_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(1.0f);
  }
};
inline const PositionVS kPositionVS;
inline const WhiteFS kWhiteFS;

// A cleared W x H attachment `name` of `format` (a new texture on `dev`, named like it).
inline AttachmentDesc cleared_attachment(Device& dev, const char* name, Format format, uint32_t W, uint32_t H, StoreOp store) {
  TextureDesc td;
  td.name = name;
  td.format = format;
  td.width = W;
  td.height = H;
  AttachmentDesc a;
  a.name = name;
  a.texture = dev.create_texture(td);
  a.load = LoadOp::Clear;
  a.store = store;
  return a;
}

// A render pass "pass" with one cleared W x H RGBA8 attachment "colour".
inline RenderPassDesc colour_pass(Device& dev, uint32_t W, uint32_t H, StoreOp store) {
  RenderPassDesc rp;
  rp.name = "pass";
  rp.attachments = {cleared_attachment(dev, "colour", Format::RGBA8, W, H, store)};
  return rp;
}

// Adds a cleared, not stored W x H D32F attachment "depth" to `rp`.
inline void add_depth(Device& dev, RenderPassDesc& rp, uint32_t W, uint32_t H) {
  rp.attachments.push_back(cleared_attachment(dev, "depth", Format::D32F, W, H, StoreOp::DontCare));
}

// A model of `cfg` observing a fresh device, in frame 0 (detached again when destroyed).
struct ObservedModel {
  explicit ObservedModel(const ArchConfig& cfg) : model(make_arch_model(cfg)) {
    model->attach_device(&dev);
    dev.set_observer(model.get());
    model->begin_frame(0);
  }
  ~ObservedModel() { dev.set_observer(nullptr); }
  Device dev;
  std::unique_ptr<ArchModel> model;
};

// A draw of `count` vertices whose clip positions are the Float4 attribute 0 of `vb` (stride 16), shaded
// white, no culling, depth test and writes as given.
inline DrawCommand position_draw(ResourceId vb, uint32_t count, bool depth, const char* label) {
  DrawCommand cmd;
  cmd.pipeline.vs = &kPositionVS;
  cmd.pipeline.fs = &kWhiteFS;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.pipeline.depth_stencil.depth_test = depth;
  cmd.pipeline.depth_stencil.depth_write = depth;
  cmd.attributes[0] = {vb, 0, 16, AttribFormat::Float4, false};
  cmd.count = count;
  cmd.label = label;
  return cmd;
}

// The forward workload on the default scene at W x H on `threads` threads, costed on `cfg`: each pass's
// JSON under its name and the frame's under "frame".
inline nlohmann::json forward_default_scene_costs(const ArchConfig& cfg, int threads, uint32_t W, uint32_t H) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  static const Scene scene = make_default_scene();
  Device dev;
  auto model = make_arch_model(cfg);
  model->attach_device(&dev);
  auto w = make_workload("forward");
  w->configure(resolve_options(*w, {}));
  FrameRenderer renderer(*w, make_effects(""));
  renderer.prepare(dev, scene);
  ViewRequest view;
  view.width = W;
  view.height = H;
  const FrameInput in = make_frame_input(scene, scene.evaluate(0.0f), view, 0, 0.0f);
  dev.set_observer(model.get());
  model->begin_frame(0);
  renderer.render(dev, in);
  nlohmann::json j;
  for (const PassCost& p : model->pass_costs()) j[p.name] = p.to_json();
  j["frame"] = model->frame().to_json();
  return j;
}

}  // namespace tessera::test
