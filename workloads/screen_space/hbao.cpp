// Effect "hbao": horizon-based ambient occlusion in the form of NVIDIA HBAO+ (Bavoil et al. 2008,
// "Image-Space Horizon-Based Ambient Occlusion"; HBAO+ 4.0, NVIDIAGameWorks/HBAOPlus
// src/shaders/src/CoarseAO_PS.hlsl, src/ConstantBuffers.cpp). Per pixel, with P and N the view-space
// surface and normal (ao_surface):
//   - `directions` screen-space directions 2 pi k / D, all rotated by a per-pixel angle in [0, 2 pi / D);
//   - along each, `steps` samples at ray = 1 + jitter * step + i * step pixels (rounded to a pixel),
//     step = R_px / (steps + 1) (so the farthest sample is not fully attenuated; at least 1 px), where
//     R_px = R * (H / 2) / (tan(fovy / 2) * depth) is the world radius projected at P's view depth;
//   - each sample S is the depth buffer's surface at that pixel; V = S - P and
//     ao += saturate(dot(N, V) / |V| - bias) * saturate(1 - |V|^2 / R^2);
//   - the first step of a direction is HBAO+'s "small-scale" AO, the others the "large-scale" AO:
//     ao = (small * 2 small_scale + large * large_scale) / (1 - bias) / (directions * steps)
//     (ConstantBuffers.cpp: the 1 / (1 - bias) renormalises what the bias removes);
//   - result saturate(1 - intensity * ao) (HBAO+ fixes intensity = 2), then pow(result, exponent).
// HBAO+'s per-pixel jitter is a 4x4 table (one entry per deinterleaved quarter-resolution slice); here
// the same 4x4 tile over the output pixels, entry (x % 4, y % 4) = i: rotation 2 pi / D * h(9000 + 2 i),
// step jitter h(9001 + 2 i), h = ao_hash01 (deterministic, no RNG state). The 9-tap blur spans the tile.
// Differences from HBAO+, on purpose: full-resolution (or half) sampling of the depth buffer instead of
// 16 deinterleaved quarter-resolution slices (so the first sample is 1 full-resolution pixel out, not 4);
// samples off screen or on the background add nothing (HBAO+ clamps UVs to the edge); pow() is applied
// before the blur (HBAO+ applies it after, in BlurY_PS); `max_radius_px` is HBAO+'s ForegroundAO clamp
// expressed directly in pixels.
// Then the depth-aware bilateral blur (ao_common.h; HBAO+'s Blur_Common.hlsl form, radius 4,
// sharpness 16) into `ao`.
#include <charconv>
#include <cmath>
#include <cstring>
#include <numbers>

#include "ao_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

constexpr uint32_t kMaxDirections = 32, kMaxSteps = 32;

struct HbaoUniforms {
  AoFrame frame;
  glm::vec4 jitter[16];            // 4x4 tile: cos, sin of the rotation, step jitter in [0, 1), 0
  float radius = 1.0f;             // R (m): the falloff's radius
  float max_radius_px = 128.0f;    // clamp of the projected radius (full-resolution pixels)
  float bias = 0.1f;
  float small_amount = 2.0f / 0.9f, large_amount = 1.0f / 0.9f;  // weights of the first / other steps
  float intensity = 2.0f, exponent = 2.0f;
  uint32_t directions = 8, steps = 4;
  uint32_t pad[3] = {0, 0, 0};
};

// ALU estimate, counted as FP32 operations of this shader (FMA = 1, transcendental = 1):
//   per invocation ~72: the centre's view position through inv_proj (NDC 2, mat4 x vec4 16, perspective
//     divide 4), octahedral normal decode and normalise (~14), view-space rotation and normalise (15),
//     projected radius, max-radius clamp and step size (~12), weighting, 1 - intensity ao, saturate and
//     pow (log2, mul, exp2) (~9);
//   per direction ~6: cos/sin of the base angle (constants once unrolled) and the 2D rotation (4), ray start;
//   per step ~53: ray * dir, round, offset, bounds (~13); the sample's view position through inv_proj
//     (~22, where HBAO+ reads pre-linearised depth for 2); V, |V|^2, N.V, rsqrt, bias, two saturates,
//     the falloff FMA, product and sum (~17); the background test (1).
// Texture fetches: depth and normal at the centre, one depth per step (steps off screen fetch nothing).
constexpr uint32_t kAluInvocation = 72, kAluDirection = 6, kAluStep = 53;
ShaderCost hbao_cost(uint32_t directions, uint32_t steps) {
  return {kAluInvocation + kAluDirection * directions + kAluStep * directions * steps, 2 + directions * steps, 0, 0};
}

class HbaoCS final : public ComputeShader {
 public:
  const char* name() const override { return "hbao.ao"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return hbao_cost(8, 4); }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(HbaoUniforms)) return cost();
    uint32_t d = 0, s = 0;
    std::memcpy(&d, uniforms.data() + offsetof(HbaoUniforms, directions), 4);
    std::memcpy(&s, uniforms.data() + offsetof(HbaoUniforms, steps), 4);
    return hbao_cost(std::min(d, kMaxDirections), std::min(s, kMaxSteps));
  }
  void run_group(ComputeContext& ctx) const override {
    const HbaoUniforms& u = ctx.res->u<HbaoUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const AoFrame& f = u.frame;
    const uint32_t nd = std::min(u.directions, kMaxDirections), ns = std::min(u.steps, kMaxSteps);
    // HBAO+ fRadiusToScreen: R * 0.5 / tan(fovy / 2) * viewport height, divided by the view depth.
    const float radius_to_screen = u.radius * 0.5f * v.viewport.y / v.tan_half_fovy;
    const float alpha = 2.0f * std::numbers::pi_v<float> / float(nd);
    for_group_pixels(ctx, f.out_width, f.out_height, [&](uint32_t x, uint32_t y) {
      glm::vec3 p, n;
      const int fx = int(x * f.scale), fy = int(y * f.scale);
      if (!ao_surface(ctx, v, f, fx, fy, p, n)) {
        ctx.store(kAoOut, 0, 0, x, y, glm::vec4(1.0f));
        return;
      }
      float radius_px = radius_to_screen / -p.z;
      float neg_inv_r2 = -1.0f / (u.radius * u.radius);
      if (radius_px > u.max_radius_px) {
        // HBAO+ ScaleAORadius: the world radius shrinks with the screen radius, so the falloff still
        // reaches zero at the last sample.
        const float k = u.max_radius_px / radius_px;
        radius_px *= k;
        neg_inv_r2 /= k * k;
      }
      if (radius_px < 1.0f) {  // HBAO+: a footprint under a pixel is unoccluded
        ctx.store(kAoOut, 0, 0, x, y, glm::vec4(1.0f));
        return;
      }
      const float step = std::max(radius_px / float(ns + 1), 1.0f);
      const glm::vec4 j = u.jitter[(y % 4) * 4 + (x % 4)];
      float small = 0.0f, large = 0.0f;
      for (uint32_t d = 0; d < nd; ++d) {
        const float a = alpha * float(d);
        const float c = std::cos(a), s = std::sin(a);
        const glm::vec2 dir(c * j.x - s * j.y, c * j.y + s * j.x);
        float ray = 1.0f + j.z * step;
        for (uint32_t i = 0; i < ns; ++i, ray += step) {
          const int sx = fx + int(std::round(ray * dir.x)), sy = fy + int(std::round(ray * dir.y));
          if (sx < 0 || sy < 0 || uint32_t(sx) >= f.width || uint32_t(sy) >= f.height) continue;
          const float depth = ctx.fetch(kAoDepth, glm::ivec2(sx, sy)).r;
          if (is_background(v, depth)) continue;
          const glm::vec3 V = view_position(v, float(sx) + 0.5f, float(sy) + 0.5f, depth) - p;
          const float vv = glm::dot(V, V);
          if (!(vv > 0.0f)) continue;
          const float ndotv = glm::dot(n, V) / std::sqrt(vv);
          const float ao = std::clamp(ndotv - u.bias, 0.0f, 1.0f) * std::clamp(vv * neg_inv_r2 + 1.0f, 0.0f, 1.0f);
          (i == 0 ? small : large) += ao;
        }
      }
      const float ao = (small * u.small_amount + large * u.large_amount) / float(nd * ns);
      const float r = std::clamp(1.0f - u.intensity * ao, 0.0f, 1.0f);
      ctx.store(kAoOut, 0, 0, x, y, glm::vec4(std::pow(r, u.exponent)));
    });
  }
};

const HbaoCS* hbao_cs() {
  static const HbaoCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shaders_registered = (hbao_cs(), true);

std::string shortest(float x) {
  char b[32];
  return std::string(b, std::to_chars(b, b + sizeof b, x).ptr);
}
float parse_range(const std::string& s, const std::string& key, float lo, float hi) {
  const float x = parse_number(s, key, true);
  if (x < lo || x > hi)
    throw InputError("--set: bad value '" + s + "' for " + key + " (a number in " + shortest(lo) + ".." + shortest(hi) + ")");
  return x;
}

class Hbao final : public AoEffect {
 public:
  std::string name() const override { return "hbao"; }
  std::string description() const override {
    return "horizon-based AO as NVIDIA HBAO+: jittered screen-space directions and steps, N.V - bias with "
           "1 - V^2/R^2 falloff, bilateral blur";
  }
  // max_radius_px: HBAO+ leaves its ForegroundAO clamp off; 128 px keeps a close-up's samples within a
  // bounded screen footprint (texture-cache locality) while leaving most of a view alone: with a 60 deg
  // vertical field of view at 360 px, R = 1 m projects to 128 px at a view depth of 2.4 m.
  std::vector<OptionSpec> options() const override {
    return {{"directions", "8", {}, "screen-space directions per pixel, 1..32 (HBAO+: 8)"},
            {"steps", "4", {}, "samples per direction, 1..32 (HBAO+: 4 or 8)"},
            {"radius", "1", {}, "world-space radius R (m): of the falloff 1 - |V|^2/R^2 and, projected, of the march"},
            {"bias", "0.1", {}, "N.V bias, 0..0.5: samples within asin(bias) of the tangent plane add nothing"},
            {"intensity", "2", {}, "result = saturate(1 - intensity * ao), 0..8 (HBAO+ fixes 2)"},
            {"exponent", "2", {}, "power applied to the result, 1..4 (HBAO+ PowerExponent)"},
            {"small_scale", "1", {}, "weight of each direction's first step, 0..2 (HBAO+ SmallScaleAO)"},
            {"large_scale", "1", {}, "weight of the other steps, 0..2 (HBAO+ LargeScaleAO)"},
            {"max_radius_px", "128", {}, "largest projected radius in full-resolution pixels, >= 1; beyond it radius "
                                         "and falloff shrink together (HBAO+ ForegroundAO), bounding the footprint "
                                         "of surfaces near the camera"},
            ao_resolution_option(), ao_blur_option("4"), ao_sharpness_option(), ao_format_option()};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    common_ = parse_ao_common(v, "hbao");
    directions_ = parse_count(v.at("directions"), "hbao.directions", 1, kMaxDirections);
    steps_ = parse_count(v.at("steps"), "hbao.steps", 1, kMaxSteps);
    radius_ = parse_number(v.at("radius"), "hbao.radius");
    bias_ = parse_range(v.at("bias"), "hbao.bias", 0.0f, 0.5f);
    intensity_ = parse_range(v.at("intensity"), "hbao.intensity", 0.0f, 8.0f);
    exponent_ = parse_range(v.at("exponent"), "hbao.exponent", 1.0f, 4.0f);
    small_scale_ = parse_range(v.at("small_scale"), "hbao.small_scale", 0.0f, 2.0f);
    large_scale_ = parse_range(v.at("large_scale"), "hbao.large_scale", 0.0f, 2.0f);
    max_radius_px_ = parse_range(v.at("max_radius_px"), "hbao.max_radius_px", 1.0f, 65536.0f);
  }

 protected:
  const ComputeShader* shader() const override { return hbao_cs(); }
  std::vector<uint8_t> uniforms(const FrameBuild&, const AoFrame& frame) const override {
    HbaoUniforms u;
    u.frame = frame;
    u.radius = radius_;
    u.max_radius_px = max_radius_px_;
    u.bias = bias_;
    // HBAO+ SetAOParameters: the first step counts twice, both renormalised by 1 / (1 - bias).
    u.small_amount = small_scale_ * 2.0f / (1.0f - bias_);
    u.large_amount = large_scale_ / (1.0f - bias_);
    u.intensity = intensity_;
    u.exponent = exponent_;
    u.directions = directions_;
    u.steps = steps_;
    // HBAO+ RandomTexture: rotations in [0, 2 pi / D), so the D directions tile the circle.
    const float alpha = 2.0f * std::numbers::pi_v<float> / float(directions_);
    for (uint32_t i = 0; i < 16; ++i) {
      const float a = alpha * ao_hash01(9000 + 2 * i);
      u.jitter[i] = glm::vec4(std::cos(a), std::sin(a), ao_hash01(9001 + 2 * i), 0.0f);
    }
    return bytes_of(u);
  }

  // Against cosine-weighted RTAO of the same radius the HBAO+ defaults differ by design: the bias drops
  // occluders within asin(0.1) = 5.7 deg of the tangent plane (lighter on gentle slopes and coarse
  // tessellation), intensity 2 and exponent 2 darken the occlusion that remains ((1 - 2 ao)^2 where RTAO
  // is a visible fraction), and N.V weighting differs from a cosine-weighted hit test. On camera 0 of the
  // default scene (deferred, 640x360) the net is a lighter image (mean_signed +0.018, mean_abs 0.045);
  // bias 0 with exponent 2 turns it darker (-0.018) with a larger mean_abs (0.069).
  float reference_radius_m() const override { return radius_; }

 private:
  uint32_t directions_ = 8, steps_ = 4;
  float radius_ = 1.0f, bias_ = 0.1f, intensity_ = 2.0f, exponent_ = 2.0f;
  float small_scale_ = 1.0f, large_scale_ = 1.0f, max_radius_px_ = 128.0f;
};

const bool registered = (register_effect("hbao", [] { return std::make_unique<Hbao>(); }), true);

}  // namespace

}  // namespace tessera
