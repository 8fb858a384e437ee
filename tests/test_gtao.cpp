// The gtao effect (workloads/screen_space/gtao.cpp) against closed forms derived here, the ray-traced
// reference, exact counters, its options and the command line. Expected values come from geometry and
// the formulas below, never from the effect.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <sstream>
#include <utility>

#include "sim/common.h"
#include "tests/ao_test_support.h"
#include "tests/test_support.h"

using namespace tessera;
using namespace tessera::test;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kHalfR8 = 0.5 / 255.0;  // an r8 value rounds to 1 when within this of it

// The camera of look_at_frame (fovy 60 degrees, up +y): the ray through pixel centre (x, y).
struct LookAt {
  glm::dvec3 eye, fwd, right, up;
  double tan_half = std::tan(kPi / 6.0), aspect = 1.0;
  uint32_t w = 0, h = 0;
  LookAt(glm::vec3 e, glm::vec3 target, uint32_t w_, uint32_t h_) : eye(e), w(w_), h(h_) {
    fwd = glm::normalize(glm::dvec3(target) - eye);
    right = glm::normalize(glm::cross(fwd, glm::dvec3(0, 1, 0)));
    up = glm::cross(right, fwd);
    aspect = double(w) / double(h);
  }
  glm::dvec3 ray(uint32_t x, uint32_t y) const {
    const double nx = (x + 0.5) / w * 2.0 - 1.0, ny = 1.0 - (y + 0.5) / h * 2.0;
    return glm::normalize(fwd + right * (nx * tan_half * aspect) + up * (ny * tan_half));
  }
};

// GTAO on an unoccluded plane. With the normal at angle alpha to the view vector v and the slice at
// angle psi around v from the plane that holds v and the normal: the projected normal has length
// |pn| = sqrt(cos^2 alpha + sin^2 alpha cos^2 psi) and angle n to v with |pn| cos n = cos alpha,
// |pn| sin n = sin alpha cos psi. Both horizons lie on the tangent plane, h = n -+ pi/2, so
// a0 + a1 = (2 cos n + (2n - pi) sin n)/4 + (2 cos n + (2n + pi) sin n)/4 = cos n + n sin n, and the slice
// contributes |pn| (a0 + a1) = cos alpha + n sin alpha cos psi. That is not 1 per slice: only its mean
// over psi is (the whole cosine lobe), so S slices give an S-point quadrature of it.
double open_slice(double alpha, double psi) {
  const double c = std::sin(alpha) * std::cos(psi);
  return std::cos(alpha) + std::atan2(c, std::cos(alpha)) * c;
}
// The lowest and highest mean of S evenly spaced slices over every rotation of the set.
std::pair<double, double> quadrature_range(double alpha, int slices) {
  double lo = 1e9, hi = -1e9;
  for (int r = 0; r < 2000; ++r) {
    double m = 0.0;
    for (int k = 0; k < slices; ++k) m += open_slice(alpha, (k + r / 2000.0) / slices * kPi);
    lo = std::min(lo, m / slices);
    hi = std::max(hi, m / slices);
  }
  return {lo, hi};
}

// Floor y = 0 next to the wall x = 0 of height H (facing -x, infinitely wide), a floor point at distance
// d from the wall, normal up. Around the normal, azimuth phi from the wall's direction: the wall is
// d / cos phi away horizontally for |phi| < pi/2 and hides the sky up to elevation atan(H cos phi / d),
// i.e. up to theta_h = atan(d / (H cos phi)) from the normal. In GTAO's terms a vertical slice has
// n = 0 and per side a = (1 - cos 2h) / 4: the open side gives 1/2, the wall side sin^2(theta_h) / 2,
// so the slice sees 1/2 + sin^2(theta_h) / 2 with sin^2 theta_h = d^2 / (d^2 + H^2 cos^2 phi). Its mean over
// phi in (-pi/2, pi/2), with int_{-pi/2}^{pi/2} dphi / (k^2 + cos^2 phi) = pi / (k sqrt(1 + k^2)), k = d / H:
//   V(d) = 1/2 + k / (2 sqrt(1 + k^2)) = (1 + d / sqrt(d^2 + H^2)) / 2.
// (GTAO's own slices contain v, not the normal, but in each of them too the wall blocks one arc from
// the floor up to the wall's top edge, so the horizon integral is exact and equals this.)
// It is also cosine-weighted RTAO with infinite rays: V(0) = 1/2, V -> 1 far away.
double wall_closed_form(double d, double H) { return 0.5 * (1.0 + d / std::sqrt(d * d + H * H)); }
// The same with rays (and horizon samples) of length R: along azimuth phi the wall only counts where
// it is nearer than R, up to elevation acos(d / (R cos phi)), and not at all when d / cos phi >= R;
// V = 1 - (1 / 2 pi) int sin^2(e_max(phi)) dphi by midpoint quadrature.
double wall_finite_radius(double d, double H, double R) {
  if (d >= R) return 1.0;
  const double phi_max = std::acos(d / R);
  const int n = 20000;
  double s = 0.0;
  for (int i = 0; i < n; ++i) {
    const double phi = -phi_max + (i + 0.5) / n * 2.0 * phi_max;
    const double c = std::cos(phi);
    const double e = std::min(std::atan(H * c / d), std::acos(std::min(1.0, d / (R * c))));
    s += std::sin(e) * std::sin(e);
  }
  return 1.0 - s * (2.0 * phi_max / n) / (2.0 * kPi);
}

// The open plane: a 80 m floor seen from (0, 3, 4) looking at the origin.
struct OpenPlane {
  Scene scene = quads_scene({floor_quad(40.0f)});
  FrameInput in = look_at_frame(scene, 160, 90, {0, 3, 4}, {0, 0, 0});
  LookAt cam{{0, 3, 4}, {0, 0, 0}, 160, 90};
  // The largest angle between the floor's normal and the view vector over the image (its top corners).
  double max_alpha() const {
    double a = 0.0;
    for (uint32_t y = 0; y < cam.h; ++y)
      for (uint32_t x = 0; x < cam.w; ++x) {
        const glm::dvec3 d = cam.ray(x, y);
        if (d.y < 0.0) a = std::max(a, std::acos(-d.y));
      }
    return a;
  }
};

// Pixels of `r` with geometry whose ao lies outside [lo, hi]; prints the first few.
size_t count_outside(const AoRun& r, float lo, float hi, const std::string& tag) {
  size_t bad = 0;
  for (size_t i = 0; i < r.ao.size(); ++i) {
    if (!r.mask[i] || (r.ao[i] >= lo && r.ao[i] <= hi)) continue;
    if (bad++ < 3)
      ADD_FAILURE() << tag << ": pixel (" << i % r.width << ", " << i / r.width << ") ao " << r.ao[i] << " outside [" << lo
                    << ", " << hi << "]";
  }
  return bad;
}

size_t geometry_pixels(const AoRun& r) { return size_t(std::count(r.mask.begin(), r.mask.end(), 1)); }

const PassRecord* find_pass(const AoRun& r, const std::string& name) {
  for (const PassRecord& p : r.passes)
    if (p.name == name) return &p;
  return nullptr;
}

}  // namespace

// The derivation above, checked numerically: the open-plane slice integral averages to 1 over psi.
TEST(GtaoClosedForms, OpenSliceMeanIsOneAndWallFormHasItsLimits) {
  for (double deg : {0.0, 30.0, 60.0, 85.0}) {
    const double a = deg * kPi / 180.0;
    double m = 0.0;
    for (int i = 0; i < 100000; ++i) m += open_slice(a, (i + 0.5) / 100000 * kPi);
    EXPECT_NEAR(m / 100000, 1.0, 1e-9) << deg;
  }
  EXPECT_DOUBLE_EQ(wall_closed_form(0.0, 1.0), 0.5);
  EXPECT_NEAR(wall_closed_form(1e6, 1.0), 1.0, 1e-9);
  // The finite-radius form tends to the closed form as R grows.
  EXPECT_NEAR(wall_finite_radius(0.7, 1.0, 1e4), wall_closed_form(0.7, 1.0), 1e-4);
}

// An open plane with 16 slices: every horizon is the tangent plane (samples on the floor, or faded to
// it), so each slice gives exactly the open-plane integral above; its 16-slice quadrature stays within
// half an r8 step of 1 even after the final power, at the most grazing pixel of the view. Precision
// cannot pull a horizon below the tangent (the horizon starts there), and one pushed above it by
// rounding costs only the square of that angle (the cosine weight vanishes at the tangent).
TEST(GtaoOpenPlane, SixteenSlicesReadExactlyOneOnEveryWorkloadAndDepthConvention) {
  const OpenPlane op;
  const auto [lo, hi] = quadrature_range(op.max_alpha(), 16);
  ASSERT_GT(std::pow(lo, 2.2), 1.0 - kHalfR8) << "premise: the 16-slice quadrature error rounds away in r8";
  (void)hi;  // above 1: the r8 store clamps
  for (const char* wl : {"forward", "deferred"})
    for (const char* depth : {"standard", "reversed"}) {
      const AoRun r = run_ao(op.scene, op.in, wl, "gtao", {{"depth", depth}, {"gtao.slices", "16"}});
      ASSERT_EQ(r.ao.size(), size_t(160 * 90));
      EXPECT_EQ(geometry_pixels(r), size_t(160 * 90)) << "the floor fills the view";
      EXPECT_EQ(count_outside(r, 1.0f, 1.0f, std::string(wl) + " " + depth), 0u);
    }
}

TEST(GtaoOpenPlane, SixteenSlicesReadExactlyOneWithEveryNormalEncoding) {
  const OpenPlane op;
  for (const char* enc : {"xyz-rgb10a2", "oct-rgb10a2", "xyz-rgba16f"}) {
    const AoRun r = run_ao(op.scene, op.in, "deferred", "gtao", {{"normals", enc}, {"gtao.slices", "16"}});
    EXPECT_EQ(count_outside(r, 1.0f, 1.0f, enc), 0u);
  }
}

// With XeGTAO's 3 slices the open plane is only 1 on average: a pixel's raw value is the 3-point
// quadrature (at worst `lo` at the most grazing pixel), raised to 2.2; the blur averages neighbours
// (a convex combination, so no lower), and the r8 store clamps at 1. Tolerance: that bound.
TEST(GtaoOpenPlane, DefaultsStayWithinTheThreeSliceQuadrature) {
  const OpenPlane op;
  const double lo = std::pow(quadrature_range(op.max_alpha(), 3).first, 2.2) - kHalfR8;
  for (const char* wl : {"forward", "deferred"}) {
    const AoRun r = run_ao(op.scene, op.in, wl, "gtao");
    EXPECT_EQ(count_outside(r, float(lo), 1.0f, wl), 0u);
    // The rotations spread the quadrature error evenly about 1; only what the clamp cut off is lost.
    EXPECT_GT(masked_mean(r, r.ao), 0.99) << wl;
  }
}

// XeGTAO's nearest-centre sampling pushes samples off the slice plane, above the tangent on one side:
// an open plane reads a little below 1 (documented in gtao.cpp).
TEST(GtaoOpenPlane, NearestSamplingDarkensAnOpenPlaneSlightly) {
  const OpenPlane op;
  const AoRun r = run_ao(op.scene, op.in, "deferred", "gtao", {{"gtao.slices", "16"}, {"gtao.depth_sampling", "nearest"}});
  EXPECT_EQ(count_outside(r, 0.8f, 1.0f, "nearest"), 0u);
  const double m = masked_mean(r, r.ao);
  EXPECT_LT(m, 1.0);
  EXPECT_GT(m, 0.95);
}

namespace {

struct WallScene {
  static constexpr float kH = 1.0f;
  Scene scene = quads_scene({floor_quad(30.0f), wall_quad(0.0f, kH, 30.0f)});
  glm::vec3 eye{-4.0f, 2.5f, 0.0f}, target{0.0f, 0.4f, 0.0f};
  // The distance to the wall of the floor point pixel (x, y) shows; negative when the pixel is not floor.
  static double floor_distance(const LookAt& cam, uint32_t x, uint32_t y) {
    const glm::dvec3 d = cam.ray(x, y);
    if (d.y >= 0.0) return -1.0;
    const glm::dvec3 p = cam.eye + d * (-cam.eye.y / d.y);
    return p.x < 0.0 ? -p.x : -1.0;
  }
};

// Mean ao and mean expected value per 0.1 m bin of d over the floor pixels of the image's central
// columns (the wall is widest there on screen), for d in [d0, d1).
struct Bins {
  std::vector<double> ao, expected, closed;
  std::vector<int> n;
};
Bins bin_by_distance(const AoRun& r, const LookAt& cam, double d0, double d1, double R) {
  const int nb = int(std::lround((d1 - d0) / 0.1));
  Bins b{std::vector<double>(nb), std::vector<double>(nb), std::vector<double>(nb), std::vector<int>(nb)};
  for (uint32_t y = 0; y < cam.h; ++y)
    for (uint32_t x = cam.w / 2 - cam.w / 16; x < cam.w / 2 + cam.w / 16; ++x) {
      const double d = WallScene::floor_distance(cam, x, y);
      if (d < d0 || d >= d1 || !r.mask[y * cam.w + x]) continue;
      const int i = int((d - d0) / 0.1);
      b.ao[i] += r.ao[y * cam.w + x];
      b.expected[i] += wall_finite_radius(d, WallScene::kH, R);
      b.closed[i] += wall_closed_form(d, WallScene::kH);
      b.n[i]++;
    }
  for (int i = 0; i < nb; ++i)
    if (b.n[i]) b.ao[i] /= b.n[i], b.expected[i] /= b.n[i], b.closed[i] /= b.n[i];
  return b;
}

}  // namespace

// GTAO at a large radius (4 m, no multiplier, falloff 0.1% of it, no final power, 16 slices, uniform
// steps, no blur) against the closed form. The radius is "large": the finite-radius form differs from
// the infinite one by < 0.01 on these bins, and the test compares with the finite-radius form.
// Screen-space discretisation: the wall-side horizon is the highest of `steps` samples spaced about
// s = R / steps = 0.125 m apart, so the top edge is missed by up to s / l (l >= sqrt(d^2 + H^2) > 1 m),
// about 0.12 rad; a wall-side arc loses at most half the missed angle (d a / d h = sin 2h / 2), and
// only the slices' wall sides count: at most 0.03 brighter, never darker (tolerance +0.03 / -0.01 for
// noise). The miss shrinks as 1/steps, so the Richardson extrapolation 2 V(32) - V(16) must land on the
// closed form to 0.01.
TEST(GtaoWall, ConvergesToTheClosedFormAsTheStepsGrow) {
  const WallScene ws;
  const uint32_t W = 320, H = 180;
  const FrameInput in = look_at_frame(ws.scene, W, H, ws.eye, ws.target);
  const LookAt cam(ws.eye, ws.target, W, H);
  const double R = 4.0;
  std::map<std::string, std::string> sets = {{"gtao.slices", "16"},       {"gtao.radius", "4"},
                                             {"gtao.radius_multiplier", "1"}, {"gtao.falloff", "0.001"},
                                             {"gtao.distribution_power", "1"}, {"gtao.final_power", "1"},
                                             {"gtao.blur_radius", "0"},        {"gtao.format", "r16f"}};
  sets["gtao.steps"] = "16";
  const Bins b16 = bin_by_distance(run_ao(ws.scene, in, "deferred", "gtao", sets), cam, 0.3, 1.5, R);
  sets["gtao.steps"] = "32";
  const Bins b32 = bin_by_distance(run_ao(ws.scene, in, "deferred", "gtao", sets), cam, 0.3, 1.5, R);
  for (size_t i = 0; i < b32.n.size(); ++i) {
    ASSERT_GT(b32.n[i], 10) << "bin " << i;
    const double d = 0.3 + 0.1 * (i + 0.5);
    EXPECT_LT(std::abs(b32.expected[i] - b32.closed[i]), 0.01) << "R = 4 m is large at d " << d;
    EXPECT_LT(b32.ao[i] - b32.expected[i], 0.03) << "d " << d;
    EXPECT_GT(b32.ao[i] - b32.expected[i], -0.01) << "d " << d;
    EXPECT_NEAR(2.0 * b32.ao[i] - b16.ao[i], b32.expected[i], 0.01) << "d " << d;
  }
}

// Against the ray-traced reference (cosine-weighted RTAO, rays of `radius`) with XeGTAO's defaults and
// final_power = 1. Tolerance 0.03 on mean_abs: the reference's noise at 256 spp (sigma <= 1/32 per
// pixel, and only occluded pixels have any) plus GTAO's under-occlusion with 3 steps (the 1/steps
// horizon miss of the test above, and the falloff that fades samples from 0.385 R on), so GTAO is
// brighter on average. XeGTAO tuned final_power 2.2 against RTAO: it must do better.
TEST(GtaoWall, TracksTheRayTracedReference) {
  const WallScene ws;
  const FrameInput in = look_at_frame(ws.scene, 160, 90, ws.eye, ws.target);
  // The plain horizon integral (final_power 1) searched to radius R (multiplier 1) against RTAO of R.
  const AoRun r1 =
      run_ao(ws.scene, in, "deferred", "gtao", {{"gtao.final_power", "1"}, {"gtao.radius_multiplier", "1"}}, 256);
  ASSERT_FALSE(r1.error.is_null());
  EXPECT_EQ(r1.error["radius_m"].get<double>(), 0.5);
  EXPECT_EQ(r1.error["pixels"].get<size_t>(), geometry_pixels(r1));
  EXPECT_LT(r1.error["mean_abs"].get<double>(), 0.03);
  EXPECT_GT(r1.error["mean_signed"].get<double>(), 0.0);
  // The reference's rays reach as far as the effect's search: radius x radius_multiplier.
  const AoRun r22 = run_ao(ws.scene, in, "deferred", "gtao", {}, 256);
  EXPECT_EQ(r22.error["radius_m"].get<double>(), double(0.5f * 1.457f));
  printf("[ note     ] final_power 1, multiplier 1: mean_abs %.4f signed %+.4f; defaults: mean_abs %.4f signed %+.4f\n",
         r1.error["mean_abs"].get<double>(), r1.error["mean_signed"].get<double>(), r22.error["mean_abs"].get<double>(),
         r22.error["mean_signed"].get<double>());
}

// Every lighting workload and both depth conventions see the same occlusion (the forward family adds a
// depth/normal pre-pass for it): means agree to 0.01 (normal encodings and depth precision differ).
TEST(GtaoWall, SameOcclusionOnEveryWorkloadAndDepthConvention) {
  const WallScene ws;
  const FrameInput in = look_at_frame(ws.scene, 160, 90, ws.eye, ws.target);
  const AoRun base = run_ao(ws.scene, in, "deferred", "gtao");
  const double m0 = masked_mean(base, base.ao);
  EXPECT_LT(m0, 0.99);  // the corner is occluded
  for (const char* wl : {"forward", "forward-plus", "clustered", "deferred"})
    for (const char* depth : {"standard", "reversed"}) {
      const AoRun r = run_ao(ws.scene, in, wl, "gtao", {{"depth", depth}});
      const std::string tag = std::string(wl) + " " + depth;
      ASSERT_EQ(r.ao.size(), size_t(160 * 90)) << tag;
      EXPECT_EQ(count_outside(r, 0.03f, 1.0f, tag), 0u);
      EXPECT_NEAR(masked_mean(r, r.ao), m0, 0.01) << tag;
      EXPECT_NE(find_pass(r, "gtao"), nullptr) << tag;
      EXPECT_NE(find_pass(r, "gtao_denoise"), nullptr) << tag;
    }
}

// Jimenez's fit max(x, ((a x + b) x + c) x), a = 2.0404 rho - 0.3324, b = -4.7951 rho + 0.6417,
// c = 2.7552 rho + 0.6903, applied per pixel: without a G-buffer with the `albedo` option, on the
// deferred workload with the G-buffer's albedo (the quads' base colour 1, so rho = 1). No blur and
// r16f, so the comparison is per pixel to half-float precision.
TEST(GtaoMultibounce, AppliesTheFitWithTheAlbedo) {
  const WallScene ws;
  const FrameInput in = look_at_frame(ws.scene, 160, 90, ws.eye, ws.target);
  auto fit = [](double x, double rho) {
    const double a = 2.0404 * rho - 0.3324, b = -4.7951 * rho + 0.6417, c = 2.7552 * rho + 0.6903;
    return std::max(x, ((a * x + b) * x + c) * x);
  };
  const std::map<std::string, std::string> base = {{"gtao.blur_radius", "0"}, {"gtao.format", "r16f"}};
  for (const auto& [wl, rho] : {std::pair<const char*, double>{"forward", 0.3}, {"deferred", 1.0}}) {
    auto sets = base;
    const AoRun off = run_ao(ws.scene, in, wl, "gtao", sets);
    sets["gtao.multibounce"] = "on";
    sets["gtao.albedo"] = "0.3";
    const AoRun on = run_ao(ws.scene, in, wl, "gtao", sets);
    size_t bad = 0, brighter = 0;
    for (size_t i = 0; i < on.ao.size(); ++i) {
      if (!on.mask[i]) continue;
      const double want = fit(off.ao[i], rho);
      if (std::abs(on.ao[i] - want) > 2e-3 * want) ++bad;  // r16f rounding of both runs
      brighter += on.ao[i] > off.ao[i] + 1e-3f;
    }
    EXPECT_EQ(bad, 0u) << wl;
    EXPECT_GT(brighter, 100u) << wl;
  }
}

namespace {

// A background-only view: a small floor behind the camera.
struct EmptyView {
  Scene scene = quads_scene({floor_quad(1.0f)});
  FrameInput in = look_at_frame(scene, 160, 90, {0, 3, 4}, {0, 6, 12});
};

}  // namespace

// Counters in closed form. The gtao pass runs ceil(W/8) x ceil(H/8) workgroups of 64 invocations over
// its resolution and stores one texel per pixel into the raw target (R16F, 2 bytes); a background
// pixel reads only its depth. gtao_denoise stores the horizontal blur (R16F tmp), the vertical blur
// (into `ao` at full resolution, or back into raw at half) and at half resolution the upsample into `ao`.
TEST(GtaoCounters, BackgroundOnlyViewInClosedForm) {
  const EmptyView ev;
  const uint64_t W = 160, H = 90, px = W * H;
  struct Case {
    std::map<std::string, std::string> sets;
    uint64_t out_w, out_h, raw_bytes, denoise_bytes;  // denoise_bytes 0: no denoise pass
  };
  const std::vector<Case> cases = {
      {{}, W, H, px * 2, px * 2 + px * 1},
      {{{"gtao.format", "r16f"}}, W, H, px * 2, px * 2 + px * 2},
      {{{"gtao.blur_radius", "0"}}, W, H, px * 1, 0},  // the pass writes `ao` (r8) itself
      {{{"gtao.resolution", "half"}}, W / 2, (H + 1) / 2, (W / 2) * ((H + 1) / 2) * 2,
       (W / 2) * ((H + 1) / 2) * 2 * 2 + px * 1},
  };
  for (const Case& c : cases) {
    const AoRun r = run_ao(ev.scene, ev.in, "deferred", "gtao", c.sets);
    EXPECT_EQ(geometry_pixels(r), 0u);
    const PassRecord* p = find_pass(r, "gtao");
    ASSERT_NE(p, nullptr);
    const uint64_t groups = ((c.out_w + 7) / 8) * ((c.out_h + 7) / 8);
    EXPECT_EQ(p->counters.workgroups, groups);
    EXPECT_EQ(p->counters.invocations, groups * 64);
    EXPECT_EQ(p->counters.texel_fetches, c.out_w * c.out_h);
    EXPECT_EQ(p->counters.texture_bytes_written, c.raw_bytes);
    const PassRecord* dn = find_pass(r, "gtao_denoise");
    if (c.denoise_bytes == 0) {
      EXPECT_EQ(dn, nullptr);
    } else {
      ASSERT_NE(dn, nullptr);
      EXPECT_EQ(dn->counters.texture_bytes_written, c.denoise_bytes);
    }
    for (float v : r.ao) ASSERT_EQ(v, 1.0f);
  }
}

// With geometry everywhere: each pixel reads its depth and normal, and each of its 2 x slices x steps
// samples at most one depth texel (nearest) or a 2x2 block (bilinear); out-of-image samples read none.
TEST(GtaoCounters, TexelFetchesBoundedBySamples) {
  const OpenPlane op;
  const uint64_t px = 160 * 90;
  for (const auto& [mode, per_sample] : {std::pair<const char*, uint64_t>{"nearest", 1}, {"bilinear", 4}}) {
    const AoRun r = run_ao(op.scene, op.in, "deferred", "gtao", {{"gtao.depth_sampling", mode}, {"gtao.slices", "2"},
                                                                  {"gtao.steps", "5"}});
    const PassRecord* p = find_pass(r, "gtao");
    ASSERT_NE(p, nullptr);
    EXPECT_GE(p->counters.texel_fetches, px * 2) << mode;
    EXPECT_LE(p->counters.texel_fetches, px * (2 + per_sample * 2 * 2 * 5)) << mode;
    // Most samples of the 20 land inside the image: well above the two fetches of the centre alone.
    EXPECT_GT(p->counters.texel_fetches, px * (2 + per_sample * 10)) << mode;
  }
}

// The dispatch's cost follows its uniforms: texture samples = centre depth + normal + one depth tap per
// side per step, and the ALU estimate is affine in slices and in steps per slice, growing in both.
TEST(GtaoCounters, DispatchCostScalesWithSlicesAndSteps) {
  const EmptyView ev;
  auto cost_for = [&](int slices, int steps) {
    Device dev;
    auto w = make_workload("deferred");
    auto fx = make_effects("gtao");
    const FrameOptions o =
        resolve_frame_options(*w, fx, {{"gtao.slices", std::to_string(slices)}, {"gtao.steps", std::to_string(steps)}});
    w->configure(o.workload);
    for (auto& e : fx) e->configure(o.effects.at(e->name()));
    struct Obs final : PipelineObserver {
      ShaderCost cost;
      int seen = 0;
      void on_dispatch(const DispatchCommand& cmd) override {
        if (std::string(cmd.cs->name()) != "gtao.ao") return;
        cost = cmd.cs->dispatch_cost(cmd.bindings.uniforms);
        ++seen;
      }
    } obs;
    dev.set_observer(&obs);
    FrameRenderer renderer(*w, std::move(fx));
    renderer.prepare(dev, ev.scene);
    renderer.render(dev, ev.in, 0);
    dev.set_observer(nullptr);
    EXPECT_EQ(obs.seen, 1);
    return obs.cost;
  };
  const ShaderCost c11 = cost_for(1, 1), c12 = cost_for(1, 2), c21 = cost_for(2, 1), c22 = cost_for(2, 2);
  const ShaderCost c57 = cost_for(5, 7);
  EXPECT_EQ(c11.texture_samples, 2u + 2u);
  EXPECT_EQ(c57.texture_samples, 2u + 2u * 5u * 7u);
  EXPECT_GT(c12.alu_ops, c11.alu_ops);
  EXPECT_GT(c21.alu_ops, c11.alu_ops);
  // alu = a + slices (b + steps c): the mixed difference is c, and 5 x 7 follows from the four.
  const int64_t c = int64_t(c22.alu_ops) - c21.alu_ops - c12.alu_ops + c11.alu_ops;
  EXPECT_GT(c, 0);
  const int64_t b = int64_t(c21.alu_ops) - c11.alu_ops - c;
  const int64_t a = int64_t(c11.alu_ops) - b - c;
  EXPECT_EQ(int64_t(c57.alu_ops), a + 5 * (b + 7 * c));
  EXPECT_GT(c57.alu_ops, 1000u);  // 70 samples of ~50 ops each, at least
}

// Bad option values are InputErrors that name the key.
TEST(GtaoOptions, BadValuesAreRejectedNamingTheKey) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"slices", "0"},           {"slices", "17"},       {"slices", "two"},        {"steps", "0"},
      {"steps", "33"},           {"radius", "0"},        {"radius", "-1"},         {"radius", "x"},
      {"radius_multiplier", "0"}, {"radius_multiplier", "11"}, {"falloff", "1.5"}, {"falloff", "-0.1"},
      {"distribution_power", "0"}, {"distribution_power", "9"}, {"final_power", "0"}, {"final_power", "nan"},
      {"albedo", "1.2"},         {"multibounce", "yes"}, {"depth_sampling", "linear"}, {"blur_radius", "17"},
      {"resolution", "quarter"}};
  for (const auto& [key, value] : bad) {
    auto w = make_workload("deferred");
    auto fx = make_effects("gtao");
    try {
      const FrameOptions o = resolve_frame_options(*w, fx, {{"gtao." + key, value}});
      for (auto& e : fx) e->configure(o.effects.at(e->name()));
      ADD_FAILURE() << "gtao." << key << "=" << value << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
  // The limits themselves are accepted.
  auto w = make_workload("deferred");
  auto fx = make_effects("gtao");
  const FrameOptions o = resolve_frame_options(*w, fx, {{"gtao.slices", "16"}, {"gtao.steps", "32"}, {"gtao.falloff", "0"},
                                                         {"gtao.albedo", "1"}, {"gtao.final_power", "8"}});
  EXPECT_NO_THROW(fx[0]->configure(o.effects.at("gtao")));
}

TEST(GtaoOptions, ParseErrorsNameTheEffectsKey) {
  auto w = make_workload("deferred");
  auto fx = make_effects("gtao");
  const FrameOptions o = resolve_frame_options(*w, fx, {{"gtao.slices", "99"}});
  try {
    fx[0]->configure(o.effects.at("gtao"));
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("gtao.slices"), std::string::npos) << e.what();
  }
}

// `tessera effects --verbose` lists gtao, what it reads and writes, and every option with its default.
TEST(GtaoCli, EffectsVerboseListsTheOptions) {
  const std::string out = test::tmp_dir("gtao") + "/effects.txt";
  const std::string cmd = std::string("'") + TESSERA_BINARY + "' effects --verbose > '" + out + "' 2>&1";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  std::ifstream f(out);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string text = "\n" + ss.str();  // every listing line starts after a newline
  const size_t at = text.find("\ngtao ");
  ASSERT_NE(at, std::string::npos) << text;
  const std::string block = text.substr(at, text.find("\nssao", at) - at);
  EXPECT_NE(block.find("reads: depth, normals; writes: ao; ray-traced reference"), std::string::npos) << block;
  for (const char* o : {"--set gtao.slices=VALUE  (default 3)", "--set gtao.steps=VALUE  (default 3)",
                        "--set gtao.radius=VALUE  (default 0.5)", "--set gtao.radius_multiplier=VALUE  (default 1.457)",
                        "--set gtao.falloff=VALUE  (default 0.615)", "--set gtao.distribution_power=VALUE  (default 2)",
                        "--set gtao.final_power=VALUE  (default 2.2)", "--set gtao.multibounce=off|on  (default off)",
                        "--set gtao.albedo=VALUE  (default 0.5)", "--set gtao.depth_sampling=bilinear|nearest  (default bilinear)",
                        "--set gtao.resolution=full|half  (default full)", "--set gtao.blur_radius=VALUE  (default 2)",
                        "--set gtao.blur_sharpness=VALUE  (default 16)", "--set gtao.format=r8|r16f  (default r8)"})
    EXPECT_NE(block.find(o), std::string::npos) << o << "\n" << block;
}
