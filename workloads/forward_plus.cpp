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
  std::vector<FrameNode> frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) override;

 private:
  uint32_t tile_ = 16;
};

std::vector<FrameNode> ForwardPlus::frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) {
  begin_frame(dev, in, LightSource::Tiles);
  grid_ = grid_params(in, uint32_t(in.lights.size()));
  grid_.tile_px = tile_;
  grid_.tiles_x = (in.width + tile_ - 1) / tile_;
  grid_.tiles_y = (in.height + tile_ - 1) / tile_;
  std::vector<FrameNode> nodes;
  nodes.push_back(prepass_node(wanted.count("normals") > 0, wanted.count("gbuffer.albedo_metallic") > 0));
  nodes.push_back(lit_node("forward_plus", [this](FrameBuild& f) {
    const size_t tiles = size_t(grid_.tiles_x) * grid_.tiles_y;
    add_light_bounds_pass(f, "light_grid", tiles * sizeof(TileHeader), "light_lists", tiles * 2 * grid_.capacity * 4);
    const RenderGraph::Handle depth = frame_.targets.depth;
    f.graph.add_pass(
        "light_culling", PassKind::Compute,
        [&](RenderGraph::Builder& b) {
          b.read(depth);
          b.read(spheres_h_);
          b.write(grid_h_);
          b.write(lists_h_);
        },
        [this, depth](Device& d, const RenderGraph::Context& ctx) {
          DispatchCommand cmd = list_dispatch(tile_culling_cs(), glm::uvec3(grid_.tiles_x, grid_.tiles_y, 1), ctx);
          cmd.bindings.textures[0] = ctx(depth);
          d.dispatch(cmd);
          d.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        });
  }));
  return nodes;
}

const bool registered = (register_workload("forward-plus", [] { return std::make_unique<ForwardPlus>(); }), true);

}  // namespace

}  // namespace tessera
