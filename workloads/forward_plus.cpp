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

class ForwardPlus final : public LightGridWorkload {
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
  uint32_t tile_ = 16;
};

FrameOutput ForwardPlus::render(Device& dev, const FrameInput& in) {
  const std::vector<GpuLight> lights = pack_lights(in.lights);
  const ForwardDraws draws = collect_draws(*scene_, in);
  upload_lights(dev, lights, light_buffers_);

  LightGridParams p = grid_params(in, uint32_t(lights.size()));
  p.tile_px = tile_;
  p.tiles_x = (in.width + tile_ - 1) / tile_;
  p.tiles_y = (in.height + tile_ - 1) / tile_;
  const size_t tiles = size_t(p.tiles_x) * p.tiles_y;
  recreate_grid_buffers(dev, p, "light_grid", tiles * sizeof(TileHeader), "light_lists", tiles * 2 * p.capacity * 4);

  RenderGraph g(dev);
  const ForwardTargets t = make_forward_targets(g, in.width, in.height, common_.msaa);
  ForwardDrawer drawer = make_drawer(*scene_, gpu_, light_buffers_, in, common_.ambient, LightSource::Tiles);
  bind_lists(drawer, p);

  g.add_pass(
      "depth_prepass", PassKind::Geometry, [&](RenderGraph::Builder& b) { b.attach(t.depth_attachment(LoadOp::Clear)); },
      [&](Device& d, const RenderGraph::Context&) { drawer.draw(d, draws.opaque, DrawPhase::DepthOnly); });
  add_light_bounds_pass(g, p);
  g.add_pass(
      "light_culling", PassKind::Compute,
      [&](RenderGraph::Builder& b) {
        b.read(t.depth);
        b.side_effect();
      },
      [&](Device& d, const RenderGraph::Context& ctx) {
        DispatchCommand cmd = list_dispatch(tile_culling_cs(), glm::uvec3(p.tiles_x, p.tiles_y, 1), p);
        cmd.bindings.textures[0] = ctx(t.depth);
        d.dispatch("light_culling", cmd);
        d.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
  add_forward_pass(g, "forward_plus", t, drawer, draws, DrawPhase::ShadeEqual, LoadOp::Load);
  return finish_forward_frame(g, t, common_.exposure);
}

const bool registered = (register_workload("forward-plus", [] { return std::make_unique<ForwardPlus>(); }), true);

}  // namespace

}  // namespace tessera
