// Effect "tonemap": the display image. Reads the frame's `hdr` (one texel per pixel), multiplies by the
// workload's fixed exposure, maps with the chosen operator and writes `display` (RGBA8_SRGB, the sRGB
// encode is the target format's). Always in the frame: added when --effects does not list it.
#include "sim/common.h"
#include "workloads/frame/feature.h"
#include "workloads/post.h"

namespace tessera {

namespace {

class Tonemap final : public Effect {
 public:
  std::string name() const override { return "tonemap"; }
  std::string description() const override {
    return "tone mapping of hdr to the sRGB display image (always in the frame)";
  }
  std::vector<OptionSpec> options() const override {
    return {{"operator", "aces-hill", {"aces-hill"}, "tone-map operator: ACES fit by Stephen Hill (three.js scaling x/0.6)"}};
  }
  Stage stage() const override { return Stage::ToneMap; }
  std::vector<std::string> reads() const override { return {"hdr"}; }
  std::vector<std::string> writes() const override { return {"display"}; }
  void build(FrameBuild& f) override {
    const RenderGraph::Handle hdr = f.board.get("hdr");
    const RenderGraph::Handle display = f.graph.create_texture(f.texture("display", Format::RGBA8_SRGB));
    struct Data {
      RenderGraph::Handle hdr = -1;
      float exposure = 1.0f;
      ResourceId view = kNoResource;
    };
    f.graph.add_pass<Data>(
        "tonemap", PassKind::Fullscreen,
        [&](RenderGraph::Builder& b, Data& d) {
          d.hdr = hdr;
          d.exposure = f.exposure;
          d.view = f.view_buffer;
          b.read(hdr);
          RenderGraph::Attachment a;
          a.texture = display;
          a.load = LoadOp::DontCare;  // every pixel is written
          b.attach(a);
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          Bindings b;
          TonemapUniforms u;
          u.exposure = d.exposure;
          b.set_uniforms(u);
          b.view = d.view;
          b.textures[0] = ctx(d.hdr);
          b.samplers[0].mag = b.samplers[0].min = Filter::Nearest;
          b.samplers[0].mip = MipFilter::None;
          draw_fullscreen(dev, tonemap_aces_hill_fs(), b, "tonemap");
        });
    f.board.put("display", display);
  }
};

const bool registered = (register_effect("tonemap", [] { return std::make_unique<Tonemap>(); }), true);

}  // namespace

}  // namespace tessera
