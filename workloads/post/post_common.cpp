#include "post_common.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <map>

#include "sim/common.h"
#include "workloads/post.h"

namespace tessera {

const std::vector<std::string>& tone_operator_names() {
  static const std::vector<std::string> n = {"aces-hill", "reinhard", "reinhard-extended", "aces-narkowicz",
                                             "uncharted2", "agx", "pbr-neutral"};
  return n;
}

ToneOperator parse_tone_operator(const std::string& name) {
  const auto& n = tone_operator_names();
  for (size_t i = 0; i < n.size(); ++i)
    if (n[i] == name) return ToneOperator(i);
  throw InputError("tonemap.operator: unknown operator '" + name + "'");
}

namespace {
// NaN -> 0, +Inf -> FLT_MAX, negative -> 0: what every operator sees.
float guard(float x) {
  if (std::isnan(x)) return 0.0f;
  return std::clamp(x, 0.0f, FLT_MAX);
}
glm::vec3 guard(glm::vec3 x) { return {guard(x.r), guard(x.g), guard(x.b)}; }
}  // namespace

float tone_reinhard(float x) {
  x = guard(x);
  // x / (1 + x) overflows to Inf / Inf for x near FLT_MAX: 1 - 1 / (1 + x) is the same value.
  return 1.0f - 1.0f / (1.0f + x);
}

float tone_reinhard_extended(float x, float white) {
  x = guard(x);
  // x (1 + x / w^2) / (1 + x) exceeds 1 above the white point (techniques.md): clamped. Above w^2 the
  // result is >= 1 anyway, which also keeps x^2 from overflowing.
  if (x >= white * white) return 1.0f;
  return std::min(1.0f, x * (1.0f + x / (white * white)) / (1.0f + x));
}

float tone_aces_narkowicz(float x) {
  x = guard(x);
  if (x > 1e6f) return 1.0f;  // the fit's limit is 2.51 / 2.43 > 1: saturated long before x^2 overflows
  return std::clamp(x * (2.51f * x + 0.03f) / (x * (2.43f * x + 0.59f) + 0.14f), 0.0f, 1.0f);
}

float tone_uncharted2(float x) {
  // Hable's curve on 2x (his exposure bias), normalised by its value at the white point W = 11.2.
  constexpr float A = 0.15f, B = 0.50f, C = 0.10f, D = 0.20f, E = 0.02f, F = 0.30f, W = 11.2f;
  auto u2 = [](double v) { return ((v * (A * v + C * B) + D * E) / (v * (A * v + B) + D * F)) - E / F; };
  const double v = std::min<double>(guard(x), 1e15);  // >= 0: the denominator's roots are negative
  return float(std::clamp(u2(2.0 * v) / u2(W), 0.0, 1.0));
}

glm::vec3 tone_agx(glm::vec3 x) {
  // three.js's AgX (tonemapping_pars_fragment): linear sRGB -> Rec.2020, inset, log2 encoding over
  // [-12.47393, 4.026069] EV, 6th-order sigmoid, outset, pow 2.2, back to linear sRGB. GLSL matrices are
  // column-major: glm::mat3 takes columns too.
  // three.js rounds the BT.2087 matrix to 4 digits, which tints grey by up to 1e-4; the full-precision
  // matrix (ITU-R BT.2087-0) and its inverse keep grey grey, as the round trip should.
  static const glm::mat3 srgb_to_2020(0.627403896f, 0.069097289f, 0.016391439f, 0.329283039f, 0.919540395f, 0.088013308f,
                                      0.043313065f, 0.011362316f, 0.895595253f);
  static const glm::mat3 rec2020_to_srgb = glm::inverse(srgb_to_2020);
  static const glm::mat3 inset(0.856627153315983f, 0.137318972929847f, 0.11189821299995f, 0.0951212405381588f,
                               0.761241990602591f, 0.0767994186031903f, 0.0482516061458583f, 0.101439036467562f,
                               0.811302368396859f);
  static const glm::mat3 outset = glm::inverse(glm::mat3(
      0.899796955911611f, 0.11142098895748f, 0.11142098895748f, 0.0871996192028351f, 0.875575586156966f,
      0.0871996192028349f, 0.013003424885555f, 0.0130034248855548f, 0.801379391839686f));
  constexpr float min_ev = -12.47393f, max_ev = 4.026069f;
  glm::vec3 c = inset * (srgb_to_2020 * guard(x));
  for (int i = 0; i < 3; ++i) {
    const float e = (std::log2(std::max(c[i], 1e-10f)) - min_ev) / (max_ev - min_ev);
    const float v = std::clamp(e, 0.0f, 1.0f);
    const float v2 = v * v, v4 = v2 * v2;
    c[i] = 15.5f * v4 * v2 - 40.14f * v4 * v + 31.96f * v4 - 6.868f * v2 * v + 0.4298f * v2 + 0.1191f * v - 0.00232f;
  }
  c = outset * c;
  for (int i = 0; i < 3; ++i) c[i] = std::pow(std::max(0.0f, c[i]), 2.2f);
  return glm::clamp(rec2020_to_srgb * c, 0.0f, 1.0f);
}

glm::vec3 tone_pbr_neutral(glm::vec3 c) {
  // Khronos PBR Neutral (2024 revision of KhronosGroup/ToneMapping).
  constexpr float start = 0.8f - 0.04f, desaturation = 0.15f;
  c = glm::min(guard(c), glm::vec3(1e18f));  // keeps (p - pn) and c / p finite
  const float x = std::min(c.r, std::min(c.g, c.b));
  const float offset = x < 0.08f ? x - 6.25f * x * x : 0.04f;
  c -= offset;
  const float peak = std::max(c.r, std::max(c.g, c.b));
  if (peak < start) return glm::clamp(c, 0.0f, 1.0f);
  const float d = 1.0f - start;
  const float new_peak = 1.0f - d * d / (peak + d - start);
  c *= new_peak / peak;
  const float g = 1.0f - 1.0f / (desaturation * (peak - new_peak) + 1.0f);
  return glm::clamp(glm::mix(c, glm::vec3(new_peak), g), 0.0f, 1.0f);
}

glm::vec3 tone_map(ToneOperator op, glm::vec3 x, float white) {
  switch (op) {
    case ToneOperator::AcesHill: {
      // The same function the default shader uses (post.h), on guarded input.
      return tonemap_aces_hill(glm::min(guard(x), glm::vec3(1e18f)));
    }
    case ToneOperator::Reinhard: return {tone_reinhard(x.r), tone_reinhard(x.g), tone_reinhard(x.b)};
    case ToneOperator::ReinhardExtended:
      return {tone_reinhard_extended(x.r, white), tone_reinhard_extended(x.g, white), tone_reinhard_extended(x.b, white)};
    case ToneOperator::AcesNarkowicz: return {tone_aces_narkowicz(x.r), tone_aces_narkowicz(x.g), tone_aces_narkowicz(x.b)};
    case ToneOperator::Uncharted2: return {tone_uncharted2(x.r), tone_uncharted2(x.g), tone_uncharted2(x.b)};
    case ToneOperator::Agx: return tone_agx(x);
    case ToneOperator::PbrNeutral: return tone_pbr_neutral(x);
  }
  return glm::vec3(0.0f);
}

float largest_finite(Format f) {
  switch (f) {
    case Format::R16F: case Format::RG16F: case Format::RGBA16F: return 65504.0f;
    case Format::R11G11B10F: return 65024.0f;  // 10-bit and 11-bit floats share the 5-bit exponent
    default: return FLT_MAX;
  }
}

bool sanitise(glm::vec4& c, float largest) {
  bool changed = false;
  for (int i = 0; i < 4; ++i) {
    if (std::isnan(c[i])) {
      c[i] = 0.0f;
      changed = true;
    } else if (std::isinf(c[i])) {
      // -Inf is no light either: 0, so a blur does not spread a huge negative value around it.
      c[i] = c[i] > 0.0f ? largest : 0.0f;
      changed = true;
    }
  }
  return changed;
}

namespace {

struct SanitiseUniforms {
  uint32_t width = 0, height = 0;
  float largest = 65504.0f;
  uint32_t pad = 0;
};

// In place on storage image 0: reads every texel, writes back only the ones it repairs.
class SanitiseCS final : public ComputeShader {
 public:
  const char* name() const override { return "post.sanitise"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {12, 1, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const SanitiseUniforms& u = ctx.res->u<SanitiseUniforms>();
    for_post_pixels(ctx, u.width, u.height, [&](uint32_t x, uint32_t y) {
      glm::vec4 c = ctx.load(0, 0, 0, x, y);
      ++ctx.counters->nonfinite_checked;
      if (!sanitise(c, u.largest)) return;
      ++ctx.counters->nonfinite_pixels;
      ctx.store(0, 0, 0, x, y, c);
    });
  }
};

const SanitiseCS* sanitise_cs() {
  static const SanitiseCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool registered = (sanitise_cs(), true);

}  // namespace

namespace {
std::map<const Device*, const MergedGrade*>& merged_grades() {
  static std::map<const Device*, const MergedGrade*> m;
  return m;
}
}  // namespace

void register_merged_grade(const Device* dev, const MergedGrade* g) {
  if (g) merged_grades()[dev] = g;
  else merged_grades().erase(dev);
}
const MergedGrade* find_merged_grade(const Device* dev) {
  auto it = merged_grades().find(dev);
  return it == merged_grades().end() ? nullptr : it->second;
}

void publish_sanitised_hdr(FrameBuild& f, RenderGraph::Handle hdr) {
  f.board.put("hdr", hdr);
  f.board.put("hdr.sanitised", hdr);
}

void sanitise_hdr(FrameBuild& f) {
  const RenderGraph::Handle hdr = f.board.get("hdr");
  if (f.board.find("hdr.sanitised") == hdr) return;
  struct Data {
    RenderGraph::Handle hdr = -1;
    SanitiseUniforms u;
  };
  f.graph.add_pass<Data>(
      "post_sanitise", PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.hdr = hdr;
        const TextureDesc& desc = f.graph.texture_desc(hdr);
        d.u.width = desc.width;
        d.u.height = desc.height;
        d.u.largest = largest_finite(desc.format);
        b.read(hdr);
        b.write(hdr);
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = sanitise_cs();
        cmd.groups = post_groups(d.u.width, d.u.height);
        cmd.bindings.set_uniforms(d.u);
        cmd.rw_textures[0] = ctx(d.hdr);
        dev.dispatch(cmd);
        dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
  publish_sanitised_hdr(f, hdr);
}

}  // namespace tessera
