// Workload "forward-plus" (tiled forward, Harada et al. 2012): a depth pre-pass of the opaque and masked
// draws; "light_bounds" puts every light's bounding sphere in view space; "light_culling" (one workgroup
// per screen tile) reads the tile's depth samples for its min/max view depth and tests each sphere against
// the tile frustum, writing an opaque list ([min, max] depth) and a blended list ([0, max]) per tile;
// the shading pass (depth EQUAL, no writes) reads the list of each fragment's tile. Layouts and the
// argument why no contributing light is ever missed: docs/forward-plus-clustered.md.
#include <algorithm>

#include "forward_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

class ForwardPlus final : public ForwardFamilyWorkload {
 public:
  std::string name() const override { return "forward-plus"; }
  std::string description() const override {
    return "tiled forward (Forward+): depth pre-pass, per-tile light lists from a compute pass, then forward shading";
  }
  std::vector<OptionSpec> options() const override {
    std::vector<OptionSpec> o = forward_common_options();
    o.push_back({"tile", "16", {}, "screen tile size in pixels (4..64) for light culling"});
    o.push_back(list_capacity_option("tile list", "tile"));
    return o;
  }
  void configure(const std::map<std::string, std::string>& v) override {
    common_ = parse_forward_common(v);
    tile_ = parse_count(v.at("tile"), "tile", 4, 64);
    capacity_ = parse_list_capacity(v.at("list_capacity"));
  }
  FrameOutput render(Device& dev, const FrameInput& in) override;

 private:
  uint32_t tile_ = 16, capacity_ = 0xFFFFFFFFu;
  ResourceId spheres_ = kNoResource, grid_ = kNoResource, lists_ = kNoResource;
};

FrameOutput ForwardPlus::render(Device& dev, const FrameInput& in) {
  const std::vector<GpuLight> lights = pack_lights(in.lights);
  const ForwardDraws draws = collect_draws(*scene_, in);
  upload_lights(dev, lights, light_buffers_);

  LightGridParams p;
  p.view = in.view;
  p.proj = in.proj;
  p.width = in.width;
  p.height = in.height;
  p.tile_px = tile_;
  p.tiles_x = (in.width + tile_ - 1) / tile_;
  p.tiles_y = (in.height + tile_ - 1) / tile_;
  p.light_count = uint32_t(lights.size());
  p.capacity = std::min(p.light_count, capacity_);
  p.znear = in.camera.znear;
  p.zfar = in.camera.zfar;
  const size_t tiles = size_t(p.tiles_x) * p.tiles_y;
  recreate_buffer(dev, spheres_, "light_spheres", size_t(p.light_count) * 16);
  recreate_buffer(dev, grid_, "light_grid", tiles * sizeof(TileHeader));
  recreate_buffer(dev, lists_, "light_lists", tiles * 2 * p.capacity * 4);

  RenderGraph g(dev);
  const ForwardTargets t = make_forward_targets(g, in.width, in.height, common_.msaa);
  ForwardDrawer drawer = make_drawer(*scene_, gpu_, light_buffers_, in, common_.ambient, LightSource::Tiles);
  drawer.light_indices = lists_;
  drawer.light_grid = grid_;
  drawer.grid = &p;

  g.add_pass(
      "depth_prepass", PassKind::Geometry, [&](RenderGraph::Builder& b) { b.attach(t.depth_attachment(LoadOp::Clear)); },
      [&](Device& d, const RenderGraph::Context&) { drawer.draw(d, draws.opaque, DrawPhase::DepthOnly); });
  // The light buffers are not graph resources, so the culling passes declare their writes as side effects.
  g.add_pass(
      "light_bounds", PassKind::Compute, [](RenderGraph::Builder& b) { b.side_effect(); },
      [&](Device& d, const RenderGraph::Context&) {
        DispatchCommand cmd;
        cmd.cs = light_bounds_cs();
        cmd.groups = glm::uvec3(std::max(1u, (p.light_count + 63) / 64), 1, 1);
        cmd.bindings.set_uniforms(p);
        light_buffers_.bind(cmd.bindings);
        cmd.rw_buffers[kBufLightSpheres] = spheres_;
        d.dispatch("light_bounds", cmd);
        d.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
  g.add_pass(
      "light_culling", PassKind::Compute,
      [&](RenderGraph::Builder& b) {
        b.read(t.depth);
        b.side_effect();
      },
      [&](Device& d, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = tile_culling_cs();
        cmd.groups = glm::uvec3(p.tiles_x, p.tiles_y, 1);
        cmd.bindings.set_uniforms(p);
        cmd.bindings.textures[0] = ctx(t.depth);
        cmd.bindings.buffers[kBufLightSpheres] = spheres_;
        cmd.rw_buffers[kBufLightGrid] = grid_;
        cmd.rw_buffers[kBufLightIndices] = lists_;
        d.dispatch("light_culling", cmd);
        d.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
  add_forward_pass(g, "forward_plus", t, drawer, draws, DrawPhase::ShadeEqual, LoadOp::Load);
  return finish_forward_frame(g, t, common_.exposure);
}

const bool registered = (register_workload("forward-plus", [] { return std::make_unique<ForwardPlus>(); }), true);

}  // namespace

}  // namespace tessera
