// Workload "forward": one geometry pass, opaque and masked draws in glTF node order, then blended draws
// sorted back to front; RGBA16F HDR colour with D32F depth (optionally MSAA, resolved); ACES (Hill)
// tone mapping to sRGB. lights=culled gives each draw the lights whose range reaches its world bounds
// (which cannot change the image); lights=all evaluates every light for every fragment, the brute-force
// oracle of the tiled and clustered workloads. When an effect reads depth or normals, a depth/normal
// pre-pass runs first and the lit pass tests EQUAL against its depth.
#include "forward_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

class Forward final : public ForwardFamilyWorkload {
 public:
  std::string name() const override { return "forward"; }
  std::string description() const override {
    return "forward shading: GGX + Lambert, lights culled per draw (or all), opaque/masked then sorted blended, ACES";
  }
  std::vector<OptionSpec> options() const override {
    std::vector<OptionSpec> o = forward_common_options();
    o.push_back({"lights", "culled", {"culled", "all"},
                 "culled: per-draw list of lights whose range reaches the draw's world bounds; all: every light "
                 "for every fragment (brute-force oracle)"});
    return o;
  }
  void configure(const std::map<std::string, std::string>& v) override {
    common_ = parse_forward_common(v);
    all_lights_ = v.at("lights") == "all";
  }
  std::vector<FrameNode> frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) override;

 private:
  bool all_lights_ = false;
};

std::vector<FrameNode> Forward::frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) {
  begin_frame(dev, in, LightSource::DrawRange);
  const std::vector<GpuLight>& lights = frame_.lights;
  ForwardDraws& draws = frame_.draws;
  // Each draw's list of lights that can reach its bounds (ascending), or all of them.
  std::vector<uint32_t> indices;
  for (auto* items : {&draws.opaque, &draws.blended}) {
    if (!all_lights_) {
      assign_draw_lights(*items, lights, indices);
      continue;
    }
    for (ForwardItem& it : *items) {
      it.light_offset = kListAllLights;
      it.light_count = uint32_t(lights.size());
    }
  }
  upload_draw_lights(dev, std::move(indices));

  std::vector<FrameNode> nodes;
  if (prepass_wanted(wanted)) nodes.push_back(prepass_node(wanted.count("normals") > 0, wanted.count("gbuffer.albedo_metallic") > 0));
  nodes.push_back(lit_node("forward"));
  return nodes;
}

const bool registered = (register_workload("forward", [] { return std::make_unique<Forward>(); }), true);

}  // namespace

}  // namespace tessera
