// Workload "forward": one geometry pass, opaque and masked draws in glTF node order, then blended draws
// sorted back to front; RGBA16F HDR colour with D32F depth (optionally MSAA, resolved); ACES (Hill)
// tone mapping to sRGB. lights=culled gives each draw the lights whose range reaches its world bounds
// (which cannot change the image); lights=all evaluates every light for every fragment, the brute-force
// oracle of the tiled and clustered workloads.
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
  FrameOutput render(Device& dev, const FrameInput& in) override;

 private:
  bool all_lights_ = false;
  ResourceId index_buffer_ = kNoResource;
};

FrameOutput Forward::render(Device& dev, const FrameInput& in) {
  const std::vector<GpuLight> lights = pack_lights(in.lights);
  ForwardDraws draws = collect_draws(*scene_, in);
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
  if (indices.empty()) indices.push_back(0);

  upload_lights(dev, lights, light_buffers_);
  recreate_buffer(dev, index_buffer_, "light_indices", indices.size() * 4);
  dev.upload_buffer(index_buffer_, 0, indices.data(), indices.size() * 4);

  RenderGraph g(dev);
  const ForwardTargets t = make_forward_targets(g, in.width, in.height, common_.msaa);
  ForwardDrawer drawer = make_drawer(*scene_, gpu_, light_buffers_, in, common_.ambient, LightSource::DrawRange);
  drawer.light_indices = index_buffer_;

  add_forward_pass(g, "forward", t, drawer, draws, DrawPhase::Shade, LoadOp::Clear);
  return finish_forward_frame(g, t, common_.exposure);
}

const bool registered = (register_workload("forward", [] { return std::make_unique<Forward>(); }), true);

}  // namespace

}  // namespace tessera
