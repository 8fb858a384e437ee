// Effect "tonemap": the display image. Reads the frame's `hdr` (one texel per pixel), multiplies by the
// exposure (the `exposure` buffer auto-exposure writes when it is in the frame, else the workload's fixed
// --set exposure), maps with the chosen operator and writes `display` (RGBA8_SRGB, the sRGB encode is the
// target format's; RGBA16F when grade follows and encodes). Always in the frame: added when --effects does
// not list it. The default (aces-hill, fixed exposure) draws with the original shader, so images without
// post effects do not change; every other configuration starts the chain with the sanitising pass.
#include <cmath>

#include "post_common.h"
#include "sim/common.h"
#include "workloads/frame/feature.h"
#include "workloads/post.h"

namespace tessera {

namespace {

struct ToneUniforms {
  uint32_t op = 0;
  uint32_t use_buffer = 0;  // 1: exposure from buffer 0 (auto-exposure)
  float exposure = 1.0f;    // fixed exposure when use_buffer is 0
  float white = 4.0f;
};

// Any operator; the exposure from the uniforms or from the `exposure` buffer (binding 0).
class ToneFS final : public FragmentShader {
 public:
  const char* name() const override { return "tonemap.operator"; }
  ShaderCost cost() const override { return {60, 1, 2, 0}; }
  void run(FragmentQuad& q) const override {
    const ToneUniforms& u = q.res->u<ToneUniforms>();
    float exposure = u.exposure;
    if (u.use_buffer) {
      ExposureRecord r;
      std::memcpy(&r, q.res->buffers[0]->bytes.data(), sizeof r);
      exposure = r.exposure;
      q.counters->buffer_bytes_read += 4 * sizeof(float);  // one load per quad (uniform across it)
      if (TexelSink* bs = buffer_sink(q.sampling)) {
        const uint64_t at = q.res->buffers[0]->base_address;
        bs->on_buffer_reads(&at, 1, 4 * sizeof(float));
      }
    }
    for (int lane = 0; lane < 4; ++lane) {
      const glm::vec4 c = fetch_texel(*q.res->textures[0], glm::ivec2(q.x + (lane & 1), q.y + (lane >> 1)), 0, 0, 0,
                                      *q.sampling);
      const glm::vec3 m = tone_map(ToneOperator(u.op), glm::vec3(c) * exposure, u.white);
      q.color[0][lane] = glm::vec4(m, 1.0f);
    }
  }
};

const ToneFS* tone_fs() {
  static const ToneFS fs;
  static const bool r = (register_shader(&fs), true);
  (void)r;
  return &fs;
}
const bool shader_registered = (tone_fs(), true);

class Tonemap final : public Effect {
 public:
  std::string name() const override { return "tonemap"; }
  std::string description() const override {
    return "tone mapping of hdr to the sRGB display image (always in the frame): seven operators, fixed or automatic "
           "exposure";
  }
  std::vector<OptionSpec> options() const override {
    return {{"operator", "aces-hill", tone_operator_names(),
             "tone-map operator: aces-hill (Stephen Hill's ACES fit, three.js scaling x/0.6), reinhard, reinhard-extended "
             "(white point tonemap.white), aces-narkowicz (Narkowicz 2015 fit on x), uncharted2 (Hable), agx (three.js, "
             "Rec.2020 round trip), pbr-neutral (Khronos 2024)"},
            {"white", "4", {}, "reinhard-extended: the linear value that maps to 1 (> 0)"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    op_ = parse_tone_operator(v.at("operator"));
    white_ = parse_number(v.at("white"), "tonemap.white");
  }
  Stage stage() const override { return Stage::ToneMap; }
  std::vector<std::string> reads() const override { return {"hdr"}; }
  std::vector<std::string> optional_reads() const override { return {"exposure"}; }
  std::vector<std::string> writes() const override { return {"display"}; }
  void build(FrameBuild& f) override {
    const RenderGraph::Handle exposure = f.board.find("exposure");
    // Any post effect in the frame (auto-exposure's buffer, grade reading `display`) or another operator:
    // the chain with its sanitising pass. Otherwise the original shader and passes.
    const bool legacy = op_ == ToneOperator::AcesHill && exposure < 0 && !f.wanted("display");
    const MergedGrade* merged = f.wanted("grade.merge") ? find_merged_grade(&f.dev) : nullptr;
    TESSERA_CHECK(!f.wanted("grade.merge") || merged, "grade.merge=subpass registered its grade before the frame");
    if (!legacy) sanitise_hdr(f);
    const RenderGraph::Handle hdr = f.board.get("hdr");
    if (merged) {
      add_merged_grade_pass(f, hdr, exposure, *merged);
      return;
    }
    // Grade reads `display` and encodes it: keep the tone-mapped colour in half float until then.
    const Format fmt = f.wanted("display") ? Format::RGBA16F : Format::RGBA8_SRGB;
    const RenderGraph::Handle display = f.graph.create_texture(f.texture("display", fmt));
    struct Data {
      RenderGraph::Handle hdr = -1, exposure = -1;
      bool legacy = true;
      ToneUniforms u;
      float exposure_fixed = 1.0f;
      ResourceId view = kNoResource;
    };
    f.graph.add_pass<Data>(
        "tonemap", PassKind::Fullscreen,
        [&](RenderGraph::Builder& b, Data& d) {
          d.hdr = hdr;
          d.exposure = exposure;
          d.legacy = legacy;
          d.exposure_fixed = f.exposure;
          d.u.op = uint32_t(op_);
          d.u.use_buffer = exposure >= 0 ? 1u : 0u;
          d.u.exposure = f.exposure;
          d.u.white = white_;
          d.view = f.view_buffer;
          b.read(hdr);
          if (exposure >= 0) b.read(exposure);
          RenderGraph::Attachment a;
          a.texture = display;
          a.load = LoadOp::DontCare;  // every pixel is written
          b.attach(a);
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          Bindings b;
          b.view = d.view;
          b.textures[0] = ctx(d.hdr);
          b.samplers[0].mag = b.samplers[0].min = Filter::Nearest;
          b.samplers[0].mip = MipFilter::None;
          if (d.legacy) {
            TonemapUniforms u;
            u.exposure = d.exposure_fixed;
            b.set_uniforms(u);
            draw_fullscreen(dev, tonemap_aces_hill_fs(), b, "tonemap");
            return;
          }
          b.set_uniforms(d.u);
          if (d.exposure >= 0) b.buffers[0] = ctx(d.exposure);
          draw_fullscreen(dev, tone_fs(), b, "tonemap");
        });
    f.board.put("display", display);
  }

 private:
  // One render pass: subpass 0 tone-maps into a transient RGBA16F attachment, subpass 1 grades it (read
  // as an input attachment) into the RGBA8_SRGB `display`.
  void add_merged_grade_pass(FrameBuild& f, RenderGraph::Handle hdr, RenderGraph::Handle exposure, const MergedGrade& g) {
    const RenderGraph::Handle ldr = f.graph.create_texture(f.texture("tonemap.ldr", Format::RGBA16F));
    const RenderGraph::Handle display = f.graph.create_texture(f.texture("display", Format::RGBA8_SRGB));
    const RenderGraph::Handle lut = g.lut != kNoResource ? f.graph.import_texture("grade.lut", g.lut) : -1;
    struct Data {
      RenderGraph::Handle hdr = -1, exposure = -1, lut = -1;
      ToneUniforms u;
      std::vector<uint8_t> grade_uniforms;
    };
    f.graph.add_pass<Data>(
        "tonemap_grade", PassKind::Fullscreen,
        [&](RenderGraph::Builder& b, Data& d) {
          d.hdr = hdr;
          d.exposure = exposure;
          d.lut = lut;
          d.u.op = uint32_t(op_);
          d.u.use_buffer = exposure >= 0 ? 1u : 0u;
          d.u.exposure = f.exposure;
          d.u.white = white_;
          d.grade_uniforms = g.uniforms;
          b.read(hdr);
          if (exposure >= 0) b.read(exposure);
          if (lut >= 0) b.read(lut);
          RenderGraph::Attachment a;
          a.load = LoadOp::DontCare;
          a.texture = ldr;
          b.attach(a);  // 0
          a.texture = display;
          b.attach(a);  // 1
          SubpassDesc s0, s1;
          s0.colors = {0};
          s1.colors = {1};
          s1.inputs = {0};
          b.subpasses({s0, s1});
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          Bindings b;
          b.set_uniforms(d.u);
          b.textures[0] = ctx(d.hdr);
          b.samplers[0].mag = b.samplers[0].min = Filter::Nearest;
          b.samplers[0].mip = MipFilter::None;
          if (d.exposure >= 0) b.buffers[0] = ctx(d.exposure);
          draw_fullscreen(dev, tone_fs(), b, "tonemap");
          dev.next_subpass();
          Bindings g;
          g.uniforms = d.grade_uniforms;
          if (d.lut >= 0) {
            g.textures[1] = ctx(d.lut);
            g.samplers[1] = linear_clamp_sampler(MipFilter::Nearest);
          }
          draw_fullscreen(dev, grade_subpass_fs(), g, "grade");
        });
    f.board.put("display", display);
  }

  ToneOperator op_ = ToneOperator::AcesHill;
  float white_ = 4.0f;
};

const bool registered = (register_effect("tonemap", [] { return std::make_unique<Tonemap>(); }), true);

}  // namespace

}  // namespace tessera
