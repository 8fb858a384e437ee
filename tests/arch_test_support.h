// What the architecture-model tests share beyond test_support.h: the forward workload's default-scene
// frame costed on one architecture, per pass and for the frame.
#pragma once

#include <tbb/global_control.h>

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

// A render pass "pass" with one cleared W x H RGBA8 attachment "colour" (a new texture on `dev`).
inline RenderPassDesc colour_pass(Device& dev, uint32_t W, uint32_t H, StoreOp store) {
  TextureDesc td;
  td.name = "colour";
  td.format = Format::RGBA8;
  td.width = W;
  td.height = H;
  RenderPassDesc rp;
  rp.name = "pass";
  AttachmentDesc a;
  a.name = "colour";
  a.texture = dev.create_texture(td);
  a.load = LoadOp::Clear;
  a.store = store;
  rp.attachments = {a};
  return rp;
}

// Adds a cleared, not stored W x H D32F attachment "depth" (a new texture on `dev`) to `rp`.
inline void add_depth(Device& dev, RenderPassDesc& rp, uint32_t W, uint32_t H) {
  TextureDesc td;
  td.name = "depth";
  td.format = Format::D32F;
  td.width = W;
  td.height = H;
  AttachmentDesc d;
  d.name = "depth";
  d.texture = dev.create_texture(td);
  d.load = LoadOp::Clear;
  d.store = StoreOp::DontCare;
  rp.attachments.push_back(d);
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
