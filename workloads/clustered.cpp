// Workload "clustered" (Olsson et al. 2012): the view frustum cut into X x Y screen tiles and Z depth
// slices (a special near slice, then exponential slices to the far plane); "light_bounds" puts every
// light's bounding sphere in view space, "light_assignment" (one workgroup per cluster) tests each sphere
// against the cluster's view-space box and writes the cluster's list; one forward pass (no pre-pass)
// shades opaque, masked and blended draws, each fragment reading the list of the cluster its pixel and
// view depth fall in. Layouts and conservativeness: docs/forward-plus-clustered.md.
#include <algorithm>
#include <cmath>

#include "forward_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

class Clustered final : public LightGridWorkload {
 public:
  std::string name() const override { return "clustered"; }
  std::string description() const override {
    return "clustered forward: per-cluster light lists (screen tiles x exponential depth slices) from a compute pass";
  }
  std::vector<OptionSpec> options() const override {
    std::vector<OptionSpec> o = forward_common_options();
    o.push_back({"clusters", "16x9x24", {}, "clusters XxYxZ: screen columns, rows (1..256) and depth slices (1..64)"});
    o.push_back({"near_slice", "auto", {},
                 "view distance where the special near slice ends ('auto' = near x (far/near)^(1/4))"});
    o.push_back(list_capacity_option("cluster", "cluster"));
    return o;
  }
  void configure(const std::map<std::string, std::string>& v) override {
    common_ = parse_forward_common(v);
    const std::string& c = v.at("clusters");
    const size_t a = c.find('x'), b = a == std::string::npos ? a : c.find('x', a + 1);
    if (a == std::string::npos || b == std::string::npos)
      throw InputError("--set: bad value '" + c + "' for clusters (XxYxZ, e.g. 16x9x24)");
    cx_ = parse_count(c.substr(0, a), "clusters (X)", 1, 256);
    cy_ = parse_count(c.substr(a + 1, b - a - 1), "clusters (Y)", 1, 256);
    cz_ = parse_count(c.substr(b + 1), "clusters (Z)", 1, kMaxClusterSlices);
    near_slice_ = v.at("near_slice") == "auto" ? 0.0f : parse_number(v.at("near_slice"), "near_slice");
    capacity_ = parse_list_capacity(v.at("list_capacity"));
  }
  std::vector<FrameNode> frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) override;

 private:
  uint32_t cx_ = 16, cy_ = 9, cz_ = 24;
  float near_slice_ = 0.0f;  // 0: auto
};

std::vector<FrameNode> Clustered::frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) {
  begin_frame(dev, in, LightSource::Clusters);
  LightGridParams& p = grid_;
  p = grid_params(in, uint32_t(in.lights.size()));
  p.clusters_x = std::min(cx_, in.width);
  p.clusters_y = std::min(cy_, in.height);
  p.clusters_z = cz_;
  const float split = near_slice_ > 0.0f ? near_slice_ : p.znear * std::pow(p.zfar / p.znear, 0.25f);
  set_cluster_slices(p, split);
  std::vector<FrameNode> nodes;
  if (prepass_wanted(wanted)) nodes.push_back(prepass_node(wanted.count("normals") > 0, wanted.count("gbuffer.albedo_metallic") > 0));
  nodes.push_back(lit_node("clustered", [this](FrameBuild& f) {
    const size_t clusters = size_t(grid_.clusters_x) * grid_.clusters_y * grid_.clusters_z;
    add_light_bounds_pass(f, "cluster_grid", clusters * sizeof(ClusterHeader), "cluster_lists",
                          clusters * grid_.capacity * 4);
    f.graph.add_pass(
        "light_assignment", PassKind::Compute,
        [&](RenderGraph::Builder& b) {
          b.read(spheres_h_);
          b.write(grid_h_);
          b.write(lists_h_);
        },
        [this](Device& d, const RenderGraph::Context& ctx) {
          const DispatchCommand cmd = list_dispatch(
              cluster_assignment_cs(), glm::uvec3(grid_.clusters_x, grid_.clusters_y, grid_.clusters_z), ctx);
          d.dispatch(cmd);
          d.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        });
  }));
  return nodes;
}

const bool registered = (register_workload("clustered", [] { return std::make_unique<Clustered>(); }), true);

}  // namespace

}  // namespace tessera
