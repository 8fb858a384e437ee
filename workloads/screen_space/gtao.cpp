// Effect "gtao": Ground-Truth Ambient Occlusion (Jimenez et al. 2016, "Practical Realtime Strategies for
// Accurate Indirect Occlusion") in the form of Intel's XeGTAO (GameTechDev/XeGTAO,
// Source/Rendering/Shaders/XeGTAO.hlsli; formulas and defaults from there, the code is this project's).
//
// Per pixel, from the view-space position p and normal of ao_surface() and the view vector v = -p/|p|:
// `slices` slice planes through v at angles psi_k = (k + noise) / slices * pi around it; the normal
// projected onto a slice (length |pn|, signed angle n to v); `steps` samples each side along the slice's
// line on screen at offsets ((j + step noise) / steps)^distribution_power * r_px + 1.3 px, r_px the
// searched radius R = radius x radius_multiplier projected at p's depth. Each sample's horizon cosine
// dot(normalize(s - p), v) is faded towards the side's tangent-plane cosine cos(n +- pi/2) by XeGTAO's
// falloff weight saturate((R - |s - p|) / (falloff R)), and the maximum per side kept. Horizons
// h_i = n + clamp(h_i - n, -pi/2, pi/2); arc a_i = (cos n + 2 h_i sin n - cos(2 h_i - n)) / 4;
// visibility = sum_k |pn| (a_0 + a_1) / slices, then pow(., final_power), at least 0.03 (XeGTAO), and
// optionally Jimenez's multi-bounce fit. Then the depth-aware bilateral blur (ao_common.h, pass
// gtao_denoise) and `ao` is published.
//
// Noise: XeGTAO's, without a temporal index: the output pixel's index on a 64x64 Hilbert curve drives
// the R2 sequence, (slice, sample) noise = frac(0.5 + i (0.7548776662, 0.5698402910)); each step adds
// (slice + step * steps) x 0.6180339887 (R1) to the sample noise. Neighbouring pixels get well-spread
// rotations, which the blur then averages.
//
// Where this differs from XeGTAO, and why:
// - Slices are spaced evenly in angle around v and walked along their image on screen. XeGTAO spaces
//   the screen directions evenly, which away from the image centre spaces the slices unevenly around v:
//   an open floor then reads 0.94..1.05 instead of 1 across a 60 degree view (16 slices, final_power 1).
// - Depth is read at full resolution (no depth MIP chain, no prefilter pass). depth_sampling=nearest is
//   XeGTAO's snap to the nearest pixel centre, which moves a sample off its slice plane (an open floor
//   then reads ~0.98 after the final power). The default, bilinear, interpolates window depth between the four pixel centres
//   around the unsnapped sample when the four hold geometry and lie on one plane (window depth is affine
//   in screen space on a plane, so the point is exact there and stays in the slice); otherwise the
//   nearest centre, as XeGTAO.
// - Samples outside the image or on background pixels are skipped (no occluder), not clamped to the edge.
// - Exact acos (XeGTAO: a polynomial); no "projected normal length lerp 0.05" fudge and no fade for
//   screen radii under 10 px (empirical brightenings that the closed forms in test_gtao would see).
// - No 1.5 packing scale: the raw target is R16F, so values above 1 (a 3-slice quadrature of an open
//   surface overshoots or undershoots 1 by a few %) survive until the blur averages them, as XeGTAO
//   intends; the r8 `ao` clamps to 1.
// - The multi-bounce fit runs in this pass (per pixel, with its own albedo), before the blur.
// - The ground truth (--reference) is RTAO with rays of the effect's world radius after the multiplier,
//   radius x radius_multiplier, the distance the horizon search reaches: so the error measured is the
//   screen-space approximation alone (docs/screen-space.md). XeGTAO's own reference traces rays of
//   length `radius` (TotalRaysLength = Radius) and tunes the multiplier, falloff and final power to
//   match it; docs/screen-space.md gives the error against that convention too.
//
// final_power: 2.2 (XeGTAO's default) darkens the integral; with XeGTAO's radius multiplier and falloff
// it was tuned so that the result tracks RTAO. final_power = 1 gives the plain cosine-weighted horizon
// integral: it converges to RTAO of the same radius where the depth buffer is the scene, as the steps
// grow and the falloff shrinks (radius_multiplier = 1), and with 3 steps it is brighter than RTAO.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <numbers>

#include "ao_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

constexpr int kGtaoAlbedo = 3;  // texture binding of gbuffer.albedo_metallic (multi-bounce)
constexpr float kPi = std::numbers::pi_v<float>;
constexpr float kHalfPi = 0.5f * std::numbers::pi_v<float>;
// XeGTAO: samples start 1.3 px out (the centre pixel tells nothing), and the centre moves 1e-5 of its
// depth towards the camera against fp32 depth noise.
constexpr float kMinOffsetPx = 1.3f;
constexpr float kCentreNudge = 0.99999f;

struct GtaoUniforms {
  AoFrame frame;
  float radius = 0.5f * 1.457f;    // effect radius (m): radius x radius_multiplier
  float falloff = 0.615f;          // fraction of the radius over which samples fade out
  float distribution_power = 2.0f;
  float final_power = 2.2f;
  uint32_t slices = 3, steps = 3;
  uint32_t multibounce = 0;
  uint32_t has_albedo = 0;         // gbuffer.albedo_metallic bound at kGtaoAlbedo
  float albedo = 0.5f;             // rho of the multi-bounce fit without a G-buffer
  uint32_t bilinear = 1;           // depth_sampling
  uint32_t pad[2] = {0, 0};
};

// Index of (x, y) on the Hilbert curve filling a 64x64 tile (the iterative xy-to-d conversion: per
// level the quadrant's index, then the quadrant rotated into the canonical orientation).
uint32_t hilbert_index(uint32_t x, uint32_t y) {
  constexpr uint32_t n = 64;
  x %= n;
  y %= n;
  uint32_t d = 0;
  for (uint32_t s = n / 2; s > 0; s /= 2) {
    const uint32_t rx = (x & s) ? 1u : 0u, ry = (y & s) ? 1u : 0u;
    d += s * s * ((3u * rx) ^ ry);
    if (ry == 0) {
      if (rx == 1) {
        x = n - 1 - x;
        y = n - 1 - y;
      }
      std::swap(x, y);
    }
  }
  return d;
}

float frac(double x) { return float(x - std::floor(x)); }

// A sample's view-space position at full-resolution window position q (pixel centres at +0.5); false
// when nothing is there (outside the image, background).
bool sample_position(const ComputeContext& ctx, const ViewUniforms& v, const GtaoUniforms& u, glm::vec2 q,
                     glm::vec3& pos) {
  const int w = int(u.frame.width), h = int(u.frame.height);
  if (!(q.x >= 0.0f && q.y >= 0.0f && q.x < float(w) && q.y < float(h))) return false;
  if (u.bilinear && w > 1 && h > 1) {
    const float bx = q.x - 0.5f, by = q.y - 0.5f;
    // In the outer half pixel the 2x2 block stays inside and extrapolates (still exact on a plane).
    const int i0 = std::clamp(int(std::floor(bx)), 0, w - 2), j0 = std::clamp(int(std::floor(by)), 0, h - 2);
    {
      const float d00 = ctx.fetch(kAoDepth, glm::ivec2(i0, j0)).r, d10 = ctx.fetch(kAoDepth, glm::ivec2(i0 + 1, j0)).r;
      const float d01 = ctx.fetch(kAoDepth, glm::ivec2(i0, j0 + 1)).r, d11 = ctx.fetch(kAoDepth, glm::ivec2(i0 + 1, j0 + 1)).r;
      const bool all = !is_background(v, d00) && !is_background(v, d10) && !is_background(v, d01) && !is_background(v, d11);
      // depth + A is proportional to 1/z, which is affine in screen space on a plane: its second
      // difference vanishes there; more than 1e-3 of 1/z means an edge or a crease.
      const float A = v.proj[2][2];
      if (all && std::abs(d00 + d11 - d10 - d01) <= 1e-3f * std::abs(d00 + A)) {
        const float tx = bx - float(i0), ty = by - float(j0);
        const float d0 = d00 + (d10 - d00) * tx, d1 = d01 + (d11 - d01) * tx;
        pos = view_position(v, q.x, q.y, d0 + (d1 - d0) * ty);
        return true;
      }
      // Not one plane: the nearest of the four, already read.
      const int ni = int(q.x) - i0, nj = int(q.y) - j0;  // the pixel holding q
      const float d = nj ? (ni ? d11 : d01) : (ni ? d10 : d00);
      if (is_background(v, d)) return false;
      pos = view_position(v, float(i0 + ni) + 0.5f, float(j0 + nj) + 0.5f, d);
      return true;
    }
  }
  const int ix = int(q.x), iy = int(q.y);  // the pixel holding q: its centre is the nearest
  const float d = ctx.fetch(kAoDepth, glm::ivec2(ix, iy)).r;
  if (is_background(v, d)) return false;
  pos = view_position(v, float(ix) + 0.5f, float(iy) + 0.5f, d);
  return true;
}

// Jimenez et al. 2016's multi-bounce fit: visibility x and albedo rho to the occlusion with
// interreflections, never below x.
float multibounce(float x, float rho) {
  const float a = 2.0404f * rho - 0.3324f, b = -4.7951f * rho + 0.6417f, c = 2.7552f * rho + 0.6903f;
  return std::max(x, ((a * x + b) * x + c) * x);
}

class GtaoCS final : public ComputeShader {
 public:
  const char* name() const override { return "gtao.ao"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  // ALU per invocation, counted from the code below as a GPU would run it (FMA = 1; sqrt, rcp, sin, cos
  // 1 each; acos ~8, a short polynomial):
  //   setup ~120: centre position (inverse projection 16 + divide 3), normal decode and view transform
  //     ~40, view vector 6, slice basis 12, screen radius 4, Hilbert index 6 levels x ~5, R2 4, final
  //     power, clamp and store ~10;
  //   per slice ~115: sincos 2, slice direction 6, its screen direction 10, axis 6, projected normal 6,
  //     its length and cosine 6, sign 2, acos 8, low horizons 2, two end acos 16, clamps 4, sin n 1,
  //     arcs 2 x 8, accumulate 3, loop ~25;
  //   per step ~20 for its offset (noise frac 3, distribution pow 4, offset 4, loop 9), and per side ~45:
  //     addressing and range test 8, reconstruction 19, delta 3, length 4, normalise 4, dot 3, falloff 3,
  //     lerp 2, max 1; bilinear depth adds ~12 per side (four background tests, planarity, lerps).
  // Texture samples: the centre depth and normal (+ albedo with multi-bounce), one depth tap per side
  // per step (a 2x2 gather when bilinear).
  static ShaderCost cost_of(uint32_t slices, uint32_t steps, bool bilinear, bool albedo) {
    const uint32_t side = 45 + (bilinear ? 12 : 0);
    return {120 + slices * (115 + steps * (20 + 2 * side)), 2 + (albedo ? 1 : 0) + 2 * slices * steps, 0, 0};
  }
  ShaderCost cost() const override { return cost_of(3, 3, true, false); }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(GtaoUniforms)) return cost();
    GtaoUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    return cost_of(u.slices, u.steps, u.bilinear != 0, u.multibounce && u.has_albedo);
  }
  void run_group(ComputeContext& ctx) const override {
    const GtaoUniforms& u = ctx.res->u<GtaoUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const AoFrame& f = u.frame;
    // View-space metres per pixel at unit distance (square pixels): 2 tan(fovy/2) / height.
    const float pixel_at_1m = 2.0f * v.tan_half_fovy / float(f.height);
    const float R = u.radius;
    const float falloff_range = u.falloff * R;
    for_group_pixels(ctx, f.out_width, f.out_height, [&](uint32_t x, uint32_t y) {
      const int fx = int(x * f.scale), fy = int(y * f.scale);
      glm::vec3 p, nrm;
      if (!ao_surface(ctx, v, f, fx, fy, p, nrm)) {
        ctx.store(kAoOut, 0, 0, x, y, glm::vec4(1.0f));
        return;
      }
      p *= kCentreNudge;
      const glm::vec3 view_vec = glm::normalize(-p);
      const float r_px = R / (-p.z * pixel_at_1m);
      const float min_s = kMinOffsetPx / r_px;
      const uint32_t index = hilbert_index(x, y);
      const float noise_slice = frac(0.5 + index * 0.75487766624669276005);
      const float noise_sample = frac(0.5 + index * 0.5698402909980532659114);
      const glm::vec2 centre(float(fx) + 0.5f, float(fy) + 0.5f);

      // Slices evenly spaced around v (basis e1, e2 orthogonal to v), each walked along its image on
      // screen: the slice plane holds the eye, so that image is a line through the pixel.
      const glm::vec3 e1 = glm::normalize(glm::vec3(1.0f, 0.0f, 0.0f) - view_vec * view_vec.x);
      const glm::vec3 e2 = glm::cross(view_vec, e1);
      float visibility = 0.0f;
      for (uint32_t slice = 0; slice < u.slices; ++slice) {
        const float psi = (float(slice) + noise_slice) / float(u.slices) * kPi;
        const glm::vec3 ortho = e1 * std::cos(psi) + e2 * std::sin(psi);  // unit, orthogonal to v
        // Screen direction of P + t ortho at t = 0 (view x right, y up): d/dt of (x, y) / -z.
        const glm::vec2 sdir = glm::normalize(glm::vec2(-p.z * ortho.x + p.x * ortho.z, -p.z * ortho.y + p.y * ortho.z));
        const glm::vec2 omega = glm::vec2(sdir.x, -sdir.y) * r_px;  // pixels, y down
        const glm::vec3 axis = glm::cross(ortho, view_vec);
        const glm::vec3 proj_n = nrm - axis * glm::dot(nrm, axis);
        const float proj_len = glm::length(proj_n);
        if (!(proj_len > 1e-6f)) continue;  // normal along the slice axis: the slice carries no weight
        const float sd = glm::dot(ortho, proj_n);
        const float sign_n = sd > 0.0f ? 1.0f : (sd < 0.0f ? -1.0f : 0.0f);
        const float cos_n = std::clamp(glm::dot(proj_n, view_vec) / proj_len, 0.0f, 1.0f);
        const float n = sign_n * std::acos(cos_n);
        // The tangent plane's cosines on each side: where a side's horizon starts, and what a faded
        // sample falls back to.
        const float low0 = std::cos(n + kHalfPi), low1 = std::cos(n - kHalfPi);
        float hc0 = low0, hc1 = low1;
        for (uint32_t step = 0; step < u.steps; ++step) {
          const float step_noise = frac(double(noise_sample) + double(slice + step * u.steps) * 0.6180339887498948482);
          float s = (float(step) + step_noise) / float(u.steps);
          s = std::pow(s, u.distribution_power) + min_s;
          const glm::vec2 offset = omega * s;
          for (int side = 0; side < 2; ++side) {
            glm::vec3 sp;
            if (!sample_position(ctx, v, u, side == 0 ? centre + offset : centre - offset, sp)) continue;
            const glm::vec3 delta = sp - p;
            const float dist = glm::length(delta);
            if (!(dist > 0.0f)) continue;
            const float shc = glm::dot(delta / dist, view_vec);
            // falloff 0: a hard cut at the radius.
            const float weight = falloff_range > 0.0f ? std::clamp((R - dist) / falloff_range, 0.0f, 1.0f)
                                                      : (dist < R ? 1.0f : 0.0f);
            if (side == 0) hc0 = std::max(hc0, low0 + (shc - low0) * weight);
            else hc1 = std::max(hc1, low1 + (shc - low1) * weight);
          }
        }
        float h0 = -std::acos(std::clamp(hc1, -1.0f, 1.0f));
        float h1 = std::acos(std::clamp(hc0, -1.0f, 1.0f));
        h0 = n + std::clamp(h0 - n, -kHalfPi, kHalfPi);
        h1 = n + std::clamp(h1 - n, -kHalfPi, kHalfPi);
        const float sin_n = std::sin(n);
        const float a0 = (cos_n + 2.0f * h0 * sin_n - std::cos(2.0f * h0 - n)) * 0.25f;
        const float a1 = (cos_n + 2.0f * h1 * sin_n - std::cos(2.0f * h1 - n)) * 0.25f;
        visibility += proj_len * (a0 + a1);
      }
      visibility /= float(u.slices);
      visibility = std::pow(std::max(visibility, 0.0f), u.final_power);
      visibility = std::max(visibility, 0.03f);  // XeGTAO: a visible pixel is never fully occluded
      if (u.multibounce) {
        float rho = u.albedo;
        if (u.has_albedo) rho = glm::dot(glm::vec3(ctx.fetch(kGtaoAlbedo, glm::ivec2(fx, fy))), glm::vec3(0.2126f, 0.7152f, 0.0722f));
        visibility = multibounce(visibility, rho);
      }
      ctx.store(kAoOut, 0, 0, x, y, glm::vec4(visibility));
    });
  }
};

const GtaoCS* gtao_cs() {
  static const GtaoCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shaders_registered = (gtao_cs(), true);

// A number in [lo, hi] (lo > 0 unless allow_zero), or an InputError naming the key.
float parse_bounded(const std::string& s, const std::string& key, bool allow_zero, float hi) {
  const float x = parse_number(s, key, allow_zero);
  if (x > hi) {
    char limit[32];
    std::snprintf(limit, sizeof limit, "%g", double(hi));
    throw InputError("--set: bad value '" + s + "' for " + key + " (a number up to " + limit + ")");
  }
  return x;
}

class Gtao final : public AoEffect {
 public:
  std::string name() const override { return "gtao"; }
  std::string description() const override {
    return "ground-truth AO (Jimenez 2016, as XeGTAO): horizon search in screen-space slices, cosine-weighted arc "
           "integral, falloff, final power, optional multi-bounce, bilateral denoise";
  }
  std::vector<OptionSpec> options() const override {
    return {{"slices", "3", {}, "slice directions per pixel, 1..16 (XeGTAO High: 3)"},
            {"steps", "3", {}, "horizon samples per side of a slice, 1..32 (XeGTAO High: 3)"},
            {"radius", "0.5", {}, "world-space radius of the occlusion (m), before radius_multiplier"},
            {"radius_multiplier", "1.457", {}, "the horizon search reaches radius x this (XeGTAO's screen-space correction), "
                                               "up to 10"},
            {"falloff", "0.615", {}, "fraction of the searched radius over which samples fade to the tangent plane, 0..1 "
                                     "(0: a hard cut)"},
            {"distribution_power", "2", {}, "sample offsets along a slice go as (i/steps)^power: > 1 packs them near the "
                                            "pixel; up to 8"},
            {"final_power", "2.2", {}, "visibility^power, up to 8: XeGTAO's 2.2 darkens the horizon integral (tuned "
                                       "against RTAO of `radius`); 1: the plain integral (brighter than RTAO with few steps)"},
            {"multibounce", "off", {"off", "on"}, "Jimenez's multi-bounce fit with the albedo of gbuffer.albedo_metallic "
                                                   "(when published) or `albedo`"},
            {"albedo", "0.5", {}, "albedo for the multi-bounce fit without a G-buffer, 0..1"},
            {"depth_sampling", "bilinear", {"bilinear", "nearest"},
             "bilinear: window depth interpolated between the four pixel centres when they lie on one plane (samples "
             "stay in the slice); nearest: XeGTAO's snap to the nearest pixel centre"},
            ao_resolution_option(), ao_blur_option("2"), ao_sharpness_option(), ao_format_option()};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    common_ = parse_ao_common(v, "gtao");
    slices_ = parse_count(v.at("slices"), "gtao.slices", 1, 16);
    steps_ = parse_count(v.at("steps"), "gtao.steps", 1, 32);
    radius_ = parse_number(v.at("radius"), "gtao.radius");
    multiplier_ = parse_bounded(v.at("radius_multiplier"), "gtao.radius_multiplier", false, 10.0f);
    falloff_ = parse_bounded(v.at("falloff"), "gtao.falloff", true, 1.0f);
    power_ = parse_bounded(v.at("distribution_power"), "gtao.distribution_power", false, 8.0f);
    final_power_ = parse_bounded(v.at("final_power"), "gtao.final_power", false, 8.0f);
    multibounce_ = v.at("multibounce") == "on";
    albedo_ = parse_bounded(v.at("albedo"), "gtao.albedo", true, 1.0f);
    bilinear_ = v.at("depth_sampling") == "bilinear";
  }
  std::vector<std::string> optional_reads() const override {
    if (multibounce_) return {"gbuffer.albedo_metallic"};
    return {};
  }

 protected:
  const ComputeShader* shader() const override { return gtao_cs(); }
  std::string blur_pass() const override { return "gtao_denoise"; }
  float reference_radius_m() const override { return radius_ * multiplier_; }
  std::vector<std::pair<int, std::string>> optional_inputs() const override {
    if (multibounce_) return {{kGtaoAlbedo, "gbuffer.albedo_metallic"}};
    return {};
  }
  std::vector<uint8_t> uniforms(const FrameBuild& f, const AoFrame& frame) const override {
    GtaoUniforms u;
    u.frame = frame;
    u.radius = radius_ * multiplier_;
    u.falloff = falloff_;
    u.distribution_power = power_;
    u.final_power = final_power_;
    u.slices = slices_;
    u.steps = steps_;
    u.multibounce = multibounce_ ? 1 : 0;
    u.has_albedo = multibounce_ && f.board.has("gbuffer.albedo_metallic") ? 1 : 0;
    u.albedo = albedo_;
    u.bilinear = bilinear_ ? 1 : 0;
    return bytes_of(u);
  }

 private:
  uint32_t slices_ = 3, steps_ = 3;
  float radius_ = 0.5f, multiplier_ = 1.457f, falloff_ = 0.615f, power_ = 2.0f, final_power_ = 2.2f, albedo_ = 0.5f;
  bool multibounce_ = false, bilinear_ = true;
};

const bool registered = (register_effect("gtao", [] { return std::make_unique<Gtao>(); }), true);

}  // namespace

}  // namespace tessera
