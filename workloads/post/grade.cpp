// Effect "grade": colour grading of the tone-mapped image, then the sRGB output. Reads `display` (the
// tone map leaves it in RGBA16F, linear display-referred, when grade follows), encodes it with the sRGB
// curve (the domain grading LUTs are made for), applies
//  1. a user's 3D LUT (grade.lut=FILE.cube): input scaled from DOMAIN_MIN..DOMAIN_MAX to 0..1, sampled
//     trilinearly from a 3D texture at texel centres (N-1)/N scaling, as the LUT's lattice points;
//  2. lift/gamma/gain (ASC-CDL-like: gain (e + lift (1 - e)), then ^(1/gamma)), saturation around the
//     Rec. 709 luma, contrast around 0.5;
// and writes `display` again as RGBA8_SRGB (decoded to linear, the target encodes once).
#include <algorithm>
#include <cmath>

#include "cube_lut.h"
#include "post_common.h"
#include "sim/common.h"
#include "workloads/post.h"

namespace tessera {

namespace {

struct GradeUniforms {
  glm::vec4 lift{0.0f}, gamma{1.0f}, gain{1.0f};
  glm::vec4 domain_min{0.0f}, domain_max{1.0f};
  float saturation = 1.0f, contrast = 1.0f;
  uint32_t lut_size = 0;  // 0: no LUT
  uint32_t pad = 0;
};

glm::vec3 grade_encoded(glm::vec3 e, const GradeUniforms& u, const Texture* lut, SampleContext* sc) {
  if (u.lut_size && lut) {
    const glm::vec3 n = glm::clamp((e - glm::vec3(u.domain_min)) / (glm::vec3(u.domain_max) - glm::vec3(u.domain_min)), 0.0f, 1.0f);
    const float N = float(u.lut_size);
    SamplerDesc s = linear_clamp_sampler(MipFilter::Nearest);
    s.mip = MipFilter::None;
    e = glm::vec3(sample_3d(*lut, s, (n * (N - 1.0f) + 0.5f) / N, 0.0f, *sc));
  }
  e = glm::vec3(u.gain) * (e + glm::vec3(u.lift) * (1.0f - e));
  for (int i = 0; i < 3; ++i) e[i] = std::pow(std::max(e[i], 0.0f), 1.0f / u.gamma[i]);
  const float luma = 0.2126f * e.r + 0.7152f * e.g + 0.0722f * e.b;
  e = glm::vec3(luma) + u.saturation * (e - luma);
  e = (e - 0.5f) * u.contrast + 0.5f;
  return glm::clamp(e, 0.0f, 1.0f);
}

class GradeFS final : public FragmentShader {
 public:
  const char* name() const override { return "grade.lut_lgg"; }
  ShaderCost cost() const override { return {70, 2, 2, 0}; }
  void run(FragmentQuad& q) const override {
    const GradeUniforms& u = q.res->u<GradeUniforms>();
    for (int lane = 0; lane < 4; ++lane) {
      const glm::vec4 c = fetch_texel(*q.res->textures[0], glm::ivec2(q.x + (lane & 1), q.y + (lane >> 1)), 0, 0, 0,
                                      *q.sampling);
      glm::vec3 e(srgb_encode(c.r), srgb_encode(c.g), srgb_encode(c.b));
      e = grade_encoded(e, u, q.res->textures[1], q.sampling);
      q.color[0][lane] = glm::vec4(srgb_decode(e.r), srgb_decode(e.g), srgb_decode(e.b), 1.0f);
    }
  }
};

// The same grade on the tone-mapped colour of input attachment 0 (grade.merge=subpass).
class GradeSubpassFS final : public FragmentShader {
 public:
  const char* name() const override { return "grade.lut_lgg_subpass"; }
  ShaderCost cost() const override { return {70, 1, 2, 0}; }
  void run(FragmentQuad& q) const override {
    const GradeUniforms& u = q.res->u<GradeUniforms>();
    for (int lane = 0; lane < 4; ++lane) {
      const glm::vec4 c = q.input(0, lane);
      glm::vec3 e(srgb_encode(c.r), srgb_encode(c.g), srgb_encode(c.b));
      e = grade_encoded(e, u, q.res->textures[1], q.sampling);
      q.color[0][lane] = glm::vec4(srgb_decode(e.r), srgb_decode(e.g), srgb_decode(e.b), 1.0f);
    }
  }
};

const GradeFS* grade_fs() {
  static const GradeFS fs;
  static const bool r = (register_shader(&fs), true);
  (void)r;
  return &fs;
}
}  // namespace

const FragmentShader* grade_subpass_fs() {
  static const GradeSubpassFS fs;
  static const bool r = (register_shader(&fs), true);
  (void)r;
  return &fs;
}

namespace {

const bool shader_registered = (grade_fs(), grade_subpass_fs(), true);

glm::vec4 parse_rgb(const std::string& s, const std::string& key, bool positive) {
  float v[3];
  int n = 0;
  std::string rest = s;
  while (n < 3) {
    const size_t comma = rest.find(',');
    const std::string tok = rest.substr(0, comma);
    char* end = nullptr;
    v[n] = std::strtof(tok.c_str(), &end);
    if (tok.empty() || *end || !std::isfinite(v[n]) || (positive && !(v[n] > 0.0f)))
      throw InputError("--set " + key + ": expected a " + (positive ? "positive " : "") + "number or R,G,B, got '" + s + "'");
    ++n;
    if (comma == std::string::npos) break;
    rest = rest.substr(comma + 1);
    if (n == 3) throw InputError("--set " + key + ": expected a number or R,G,B, got '" + s + "'");
  }
  if (n == 1) return glm::vec4(v[0], v[0], v[0], 0.0f);
  if (n != 3) throw InputError("--set " + key + ": expected a number or R,G,B, got '" + s + "'");
  return glm::vec4(v[0], v[1], v[2], 0.0f);
}

class Grade final : public Effect {
 public:
  std::string name() const override { return "grade"; }
  std::string description() const override {
    return "colour grading in sRGB encoding: a .cube 3D LUT (trilinear, DOMAIN_MIN/MAX), lift/gamma/gain, saturation, "
           "contrast; then the sRGB display image";
  }
  std::vector<OptionSpec> options() const override {
    return {{"lut", "none", {}, "an Adobe .cube 3D LUT file applied to the sRGB-encoded tone-mapped colour (none: no LUT)"},
            {"lift", "0", {}, "lift (number or R,G,B): raises the blacks, e + lift (1 - e)"},
            {"gamma", "1", {}, "gamma (positive number or R,G,B): e^(1/gamma)"},
            {"gain", "1", {}, "gain (number or R,G,B): multiplies"},
            {"saturation", "1", {}, "saturation around the Rec. 709 luma (>= 0; 0: grey)"},
            {"contrast", "1", {}, "contrast around 0.5 of the encoded value (>= 0)"},
            {"merge", "off", {"off", "subpass"},
             "off: a pass of its own reading the tone map's RGBA16F output; subpass: the tone map's second subpass, "
             "reading it as an input attachment (the intermediate stays in tile memory)"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    lut_path_ = v.at("lut") == "none" ? "" : v.at("lut");
    u_.lift = parse_rgb(v.at("lift"), "grade.lift", false);
    u_.gamma = parse_rgb(v.at("gamma"), "grade.gamma", true);
    u_.gain = parse_rgb(v.at("gain"), "grade.gain", false);
    u_.saturation = parse_number(v.at("saturation"), "grade.saturation", true);
    u_.contrast = parse_number(v.at("contrast"), "grade.contrast", true);
    merge_ = v.at("merge") == "subpass";
    // Read now: a malformed file is bad input before anything is rendered or written.
    if (!lut_path_.empty()) lut_ = read_cube_lut(lut_path_);
  }
  Stage stage() const override { return Stage::Grade; }
  std::vector<std::string> reads() const override { return {"display"}; }
  // Merged: tells the tone map (through the frame's wanted names) to render the grade as its subpass.
  std::vector<std::string> optional_reads() const override {
    return merge_ ? std::vector<std::string>{"grade.merge"} : std::vector<std::string>{};
  }
  std::vector<std::string> writes() const override { return {"display"}; }
  ~Grade() override {
    if (registered_dev_) register_merged_grade(registered_dev_, nullptr);
  }
  void prepare(Device& dev, const Scene&) override {
    prepare_lut(dev);
    if (merge_) {
      merged_.uniforms = post_bytes(u_);
      merged_.lut = lut_tex_;
      register_merged_grade(&dev, &merged_);
      registered_dev_ = &dev;
    }
  }
  void prepare_lut(Device& dev) {
    if (lut_path_.empty()) return;
    TextureDesc d;
    d.name = "grade.lut";
    d.format = Format::RGBA32F;  // the file's values as given (a 33^3 LUT is 575 KB)
    d.width = d.height = d.depth = lut_.size;
    lut_tex_ = dev.create_texture(d);
    const size_t n = size_t(lut_.size) * lut_.size;
    std::vector<float> slice(n * 4);
    for (uint32_t b = 0; b < lut_.size; ++b) {
      for (size_t i = 0; i < n; ++i) {
        const glm::vec3 c = lut_.table[b * n + i];
        for (int k = 0; k < 3; ++k) slice[4 * i + k] = c[k];
        slice[4 * i + 3] = 1.0f;
      }
      dev.upload_texture(lut_tex_, 0, b, slice.data(), slice.size() * sizeof(float));
    }
    u_.lut_size = lut_.size;
    u_.domain_min = glm::vec4(lut_.domain_min, 0.0f);
    u_.domain_max = glm::vec4(lut_.domain_max, 1.0f);
  }
  void build(FrameBuild& f) override {
    if (merge_) return;  // the tone map's render pass did it; `display` is already the final image
    const RenderGraph::Handle in = f.board.get("display");
    const RenderGraph::Handle lut = lut_tex_ != kNoResource ? f.graph.import_texture("grade.lut", lut_tex_) : -1;
    const RenderGraph::Handle out = f.graph.create_texture(f.texture("display", Format::RGBA8_SRGB));
    struct Data {
      RenderGraph::Handle in = -1, lut = -1;
      GradeUniforms u;
    };
    f.graph.add_pass<Data>(
        "grade", PassKind::Fullscreen,
        [&](RenderGraph::Builder& b, Data& d) {
          d.in = in;
          d.lut = lut;
          d.u = u_;
          b.read(in);
          if (lut >= 0) b.read(lut);
          RenderGraph::Attachment a;
          a.texture = out;
          a.load = LoadOp::DontCare;
          b.attach(a);
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          Bindings b;
          b.set_uniforms(d.u);
          b.textures[0] = ctx(d.in);
          b.samplers[0] = nearest_clamp_sampler();
          if (d.lut >= 0) {
            b.textures[1] = ctx(d.lut);
            b.samplers[1] = linear_clamp_sampler(MipFilter::Nearest);
          }
          draw_fullscreen(dev, grade_fs(), b, "grade");
        });
    f.board.put("display", out);
  }

 private:
  std::string lut_path_;
  CubeLut lut_;
  ResourceId lut_tex_ = kNoResource;
  GradeUniforms u_;
  bool merge_ = false;
  MergedGrade merged_;
  const Device* registered_dev_ = nullptr;
};

const bool registered = (register_effect("grade", [] { return std::make_unique<Grade>(); }), true);

}  // namespace

}  // namespace tessera
