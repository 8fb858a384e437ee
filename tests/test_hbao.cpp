// The `hbao` effect (HBAO+): an open plane is unoccluded, a floor beside a wall matches HBAO+'s
// expected AO derived by hand, counters in closed form, options and the CLI listing.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "sim/common.h"
#include "tests/ao_test_support.h"

using namespace tessera;
using namespace tessera::test;

namespace {

constexpr double kPi = std::numbers::pi;

const PassRecord* find_pass(const AoRun& r, const std::string& name) {
  for (const PassRecord& p : r.passes)
    if (p.name == name) return &p;
  return nullptr;
}

// ---------------------------------------------------------------------------------------------------
// An open plane: every sample lies in the tangent plane, dot(N, V) / |V| = 0 up to the depth
// reconstruction and normal quantisation (~1e-3 here), under the bias 0.1, so no sample adds anything
// and AO is 1 before and after the blur (a weighted mean of ones is one: sum and weight sum add the same
// numbers in the same order) and after pow: exactly 1.

TEST(Hbao, OpenPlaneIsUnoccluded) {
  const Scene scene = quads_scene({floor_quad(10.0f)});
  const FrameInput in = look_at_frame(scene, 160, 90, {0, 3, 4}, {0, 0, 0});
  for (const std::string workload : {"forward", "deferred"})
    for (const std::string depth : {"standard", "reversed"}) {
      SCOPED_TRACE(workload + " " + depth);
      const AoRun r = run_ao(scene, in, workload, "hbao", {{"depth", depth}});
      ASSERT_EQ(r.ao.size(), size_t(160) * 90);
      size_t geometry = 0, not_one = 0;
      for (size_t i = 0; i < r.ao.size(); ++i) {
        if (!r.mask[i]) continue;
        ++geometry;
        if (r.ao[i] != 1.0f) ++not_one;
      }
      EXPECT_GT(geometry, size_t(160) * 90 / 2);  // the floor fills the lower part of the image and more
      EXPECT_EQ(not_one, 0u);
    }
}

// ---------------------------------------------------------------------------------------------------
// Floor y = 0 beside the wall x = 0 (facing -x), seen from the -x side looking down at angle theta with
// no yaw: view direction D = (cos t, -sin t, 0), screen up U = (sin t, cos t, 0), screen right = z.
//
// Derivation (HBAO+ with bias 0, exponent 1, intensity 1, small_scale 0.5 so that every step weighs
// 1 / (directions steps); then AO = 1 - E[g], linear in the raw sum):
//   Orthographic limit (camera distance L >> R): a screen offset (a along z, b along U) from the floor
//   point P = (-d, 0, z), in metres at P's depth, holds the surface met along D from P + a z + b U. It is
//   floor for b <= d sin t (those samples are in P's tangent plane: g = 0), else wall at height
//   h = (b - d sin t) / cos t, with V = (d, h, a). Each sample gives g = h / |V| * max(0, 1 - |V|^2 / R^2).
//   Sampling: direction phi uniform on the circle (32 directions, a rotation per pixel), radius rho
//   uniform on [rho0, rho1] (the step jitter spreads step i over [rho0 + i s, rho0 + (i + 1) s]),
//   rho0 = 1 px, s = R / (steps + 1): rho1 = rho0 + R steps / (steps + 1). a = rho cos phi,
//   b = rho sin phi; only 0 < phi < pi can reach the wall.
//   Per direction, with u = h: rho = (u cos t + d sin t) / sin phi, d rho = cos t / sin phi du and
//   |V|^2 = Q(u) = A u^2 + B u + C, c2 = cot^2 phi, A = 1 + c2 cos^2 t, B = 2 c2 d sin t cos t,
//   C = d^2 (1 + c2 sin^2 t):
//     I(phi) = cos t / (sin phi (rho1 - rho0)) * [F1(u) - F2(u) / R^2] from u_lo to u_hi,
//     F1 = int u / sqrt(Q) = sqrt(Q) / A - B / (2A) Lg,       Lg = ln(2 sqrt(A Q) + 2 A u + B) / sqrt(A),
//     F2 = int u sqrt(Q)   = Q^(3/2) / (3A) - B / (2A) G,     G = (2Au + B) / (4A) sqrt(Q) + (4AC - B^2) / (8A) Lg,
//   u_lo = max(0, (rho0 sin phi - d sin t) / cos t), u_hi = min((rho1 sin phi - d sin t) / cos t, u_R),
//   Q(u_R) = R^2 (the falloff's end). E[g] = 1 / (2 pi) int_0^pi I(phi) d phi (midpoint rule).
//   Limit d -> 0, rho0 -> 0, rho1 -> R: h = rho sin phi / cos t, |V| = rho m, m^2 = sin^2 phi / cos^2 t +
//   cos^2 phi >= 1, the radial mean of (1 - rho^2 m^2 / R^2) over [0, R / m] is 2 / (3 m), and
//     E[g] = 1 / (3 pi cos t) int_0^pi sin phi / m^2 d phi = (2 / (3 pi)) cot t artanh(sin t)
//   (0.18704 at t = 45 deg): AO(d -> 0) = 1 - (2 / (3 pi)) cot t artanh(sin t), the closed form.
double wall_ao_model(double d, double t, double R, double rho0, double rho1, int nphi = 20000) {
  const double st = std::sin(t), ct = std::cos(t);
  double sum = 0.0;
  for (int k = 0; k < nphi; ++k) {
    const double phi = kPi * (k + 0.5) / nphi;
    const double sp = std::sin(phi), c2 = 1.0 / std::tan(phi) / std::tan(phi);
    const double A = 1.0 + c2 * ct * ct, B = 2.0 * c2 * d * st * ct, C = d * d * (1.0 + c2 * st * st);
    if (C >= R * R) continue;
    const double uR = (-B + std::sqrt(B * B - 4.0 * A * (C - R * R))) / (2.0 * A);
    const double lo = std::max(0.0, (rho0 * sp - d * st) / ct), hi = std::min((rho1 * sp - d * st) / ct, uR);
    if (!(hi > lo)) continue;
    auto F = [&](double u) {
      const double Q = (A * u + B) * u + C, sq = std::sqrt(Q);
      const double Lg = std::log(2.0 * std::sqrt(A * Q) + 2.0 * A * u + B) / std::sqrt(A);
      const double F1 = sq / A - B / (2.0 * A) * Lg;
      const double G = (2.0 * A * u + B) / (4.0 * A) * sq + (4.0 * A * C - B * B) / (8.0 * A) * Lg;
      const double F2 = Q * sq / (3.0 * A) - B / (2.0 * A) * G;
      return F1 - F2 / (R * R);
    };
    sum += ct / (sp * (rho1 - rho0)) * (F(hi) - F(lo));
  }
  return 1.0 - sum * (kPi / nphi) / (2.0 * kPi);
}

// The model's algebra against brute force (midpoint sums of g over phi and rho) and the closed-form
// limit: checks the test's own derivation, not the effect.
TEST(Hbao, WallModelMatchesBruteForceAndLimit) {
  const double t = kPi / 4, R = 2.0;
  for (double d : {0.05, 0.3, 1.0}) {
    const double rho0 = 0.03, rho1 = 1.9;
    double s = 0.0;
    const int np = 2000, nr = 2000;
    for (int i = 0; i < np; ++i) {
      const double phi = 2 * kPi * (i + 0.5) / np;
      for (int j = 0; j < nr; ++j) {
        const double rho = rho0 + (rho1 - rho0) * (j + 0.5) / nr;
        const double b = rho * std::sin(phi), a = rho * std::cos(phi);
        if (b <= d * std::sin(t)) continue;
        const double h = (b - d * std::sin(t)) / std::cos(t), vv = d * d + h * h + a * a;
        s += h / std::sqrt(vv) * std::max(0.0, 1.0 - vv / (R * R));
      }
    }
    EXPECT_NEAR(wall_ao_model(d, t, R, rho0, rho1), 1.0 - s / (double(np) * nr), 2e-4) << d;
  }
  const double limit = 1.0 - 2.0 / (3.0 * kPi) / std::tan(t) * std::atanh(std::sin(t));
  EXPECT_NEAR(limit, 1.0 - 0.18704, 1e-5);
  EXPECT_NEAR(wall_ao_model(1e-6, t, R, 0.0, R), limit, 1e-4);
}

struct WallSetup {
  Scene scene = quads_scene({floor_quad(10.0f), wall_quad(0.0f, 10.0f, 10.0f)});
  double theta = kPi / 4, L = 100.0;
  uint32_t size = 256;
  FrameInput in;
  WallSetup() {
    const glm::vec3 dir(float(std::cos(theta)), float(-std::sin(theta)), 0.0f);
    in = look_at_frame(scene, size, size, -float(L) * dir, {0, 0, 0}, float(L) * 0.5f, float(L) * 2.0f, 4.0f);
  }
  // Floor point of pixel row y at the central column (exact ray-plane intersection) and its view depth.
  void floor_point(uint32_t y, double& d, double& view_depth) const {
    const glm::mat4 inv = glm::inverse(in.proj * in.view);
    const float nx = 0.0f, ny = 1.0f - 2.0f * (float(y) + 0.5f) / float(size);
    glm::vec4 a = inv * glm::vec4(nx, ny, 0.25f, 1.0f), b = inv * glm::vec4(nx, ny, 0.75f, 1.0f);
    const glm::dvec3 pa = glm::dvec3(glm::vec3(a) / a.w), pb = glm::dvec3(glm::vec3(b) / b.w);
    const glm::dvec3 p = pa + (pb - pa) * (-pa.y / (pb.y - pa.y));
    d = -p.x;
    view_depth = -(glm::dmat4(in.view) * glm::dvec4(p, 1.0)).z;
  }
};

// Mean AO of row y over the central columns [size/2 - 32, size/2 + 32): 16 periods of the 4x4 jitter.
double row_mean(const AoRun& r, uint32_t y) {
  double s = 0.0;
  for (uint32_t x = r.width / 2 - 32; x < r.width / 2 + 32; ++x) s += r.ao[size_t(y) * r.width + x];
  return s / 64.0;
}

// Tolerance 0.005: the model's limits leave (a) perspective: samples up to R = 2 m nearer or farther than
// P at L = 100 m scale their offsets by up to 2%, and AO changes by ~0.06 per unit of ln(d / R) here, so
// ~1e-3; (b) discretisation: 32 directions x 16 steps with 4 of the 16 jitters in a row and offsets
// rounded to pixels, a Riemann sum of a smooth integrand (g is 0 where the wall begins), a few 1e-3;
// (c) R16F storage of the result (<= 2.5e-4). Measured: within 1.5e-3 on every row.
TEST(Hbao, FloorBesideWallMatchesHbaoPlusModel) {
  const WallSetup w;
  const double R = 2.0;
  const uint32_t steps = 16;
  const AoRun r = run_ao(w.scene, w.in, "deferred", "hbao",
                         {{"normals", "xyz-rgba16f"}, {"hbao.radius", "2"}, {"hbao.bias", "0"}, {"hbao.exponent", "1"},
                          {"hbao.intensity", "1"}, {"hbao.small_scale", "0.5"}, {"hbao.directions", "32"},
                          {"hbao.steps", "16"}, {"hbao.blur_radius", "0"}, {"hbao.max_radius_px", "1000"},
                          {"hbao.format", "r16f"}});
  ASSERT_EQ(r.ao.size(), size_t(w.size) * w.size);
  const double tan_half = std::tan(2.0 * kPi / 180.0);
  double prev = -1.0, prev_model = -1.0;
  int rows = 0;
  for (uint32_t y = w.size / 2 + 2; y < w.size; ++y) {
    double d, z;
    w.floor_point(y, d, z);
    if (d > 0.8) break;
    const double px = 2.0 * z * tan_half / w.size;  // metres per pixel at P's depth
    // Samples reach rho1 above and beside P: keep them on screen (the model has no image border).
    ASSERT_LT(R / px, double(y)) << y;
    const double expected = wall_ao_model(d, w.theta, R, px, px + R * steps / (steps + 1.0));
    const double got = row_mean(r, y);
    EXPECT_NEAR(got, expected, 0.005) << "row " << y << " d " << d;
    // AO decreases monotonically as d decreases (rows go away from the wall).
    EXPECT_GT(got, prev) << "row " << y << " d " << d;
    EXPECT_GT(expected, prev_model);
    prev = got;
    prev_model = expected;
    ++rows;
  }
  EXPECT_GE(rows, 10);
}

// The same scene with the defaults (8 x 4, bias, intensity 2, exponent 2, blur): means over bins of 4
// rows (one period of the jitter tile) increase with d, and the nearest bins are darkened.
TEST(Hbao, DefaultsDarkenTowardsTheWall) {
  const WallSetup w;
  const AoRun r = run_ao(w.scene, w.in, "deferred", "hbao", {{"hbao.radius", "2"}, {"hbao.max_radius_px", "1000"}});
  double prev = -1.0;
  for (uint32_t y0 = w.size / 2 + 1; y0 + 4 <= w.size / 2 + 41; y0 += 4) {
    double s = 0.0;
    for (uint32_t y = y0; y < y0 + 4; ++y) s += row_mean(r, y);
    s /= 4.0;
    EXPECT_GT(s, prev) << "rows from " << y0;
    if (y0 == w.size / 2 + 1) {
      EXPECT_LT(s, 0.5);
    }
    prev = s;
  }
}

// Every lighting workload (the forward family adds a depth/normal pre-pass), both depth conventions and
// every deferred normal encoding give the same AO up to depth precision and normal quantisation, which
// move the odd pixel across an R8 rounding boundary: at most 2 steps (1/255) anywhere, a mean far below
// one step (measured: 1 step at a few pixels, mean < 3e-5).
TEST(Hbao, SameOnEveryWorkloadDepthAndEncoding) {
  const Scene scene = quads_scene({floor_quad(10.0f), wall_quad(1.0f, 3.0f, 10.0f)});
  const FrameInput in = look_at_frame(scene, 160, 90, {-3, 2.5f, 3}, {0.5f, 0, 0});
  const AoRun base = run_ao(scene, in, "deferred", "hbao");
  ASSERT_EQ(base.ao.size(), size_t(160) * 90);
  EXPECT_LT(masked_mean(base, base.ao), 0.97);  // the wall occludes part of the floor
  std::vector<std::pair<std::string, std::map<std::string, std::string>>> runs;
  for (const std::string w : {"forward", "forward-plus", "clustered", "deferred"})
    for (const std::string d : {"standard", "reversed"}) runs.push_back({w, {{"depth", d}}});
  for (const std::string n : {"xyz-rgb10a2", "oct-rgb10a2", "xyz-rgba16f"})
    runs.push_back({"deferred", {{"normals", n}, {"depth", "reversed"}}});
  for (const auto& [w, sets] : runs) {
    SCOPED_TRACE(w + " " + sets.at("depth") + (sets.count("normals") ? " " + sets.at("normals") : ""));
    const AoRun r = run_ao(scene, in, w, "hbao", sets);
    ASSERT_EQ(r.ao.size(), base.ao.size());
    ASSERT_EQ(r.mask, base.mask);
    double sum = 0.0, worst = 0.0;
    size_t n = 0;
    for (size_t i = 0; i < r.ao.size(); ++i) {
      if (!r.mask[i]) continue;
      const double e = std::abs(double(r.ao[i]) - base.ao[i]);
      sum += e;
      worst = std::max(worst, e);
      ++n;
    }
    EXPECT_LT(sum / double(n), 0.1 / 255.0);
    EXPECT_LE(worst, 2.0 / 255.0 + 1e-6);
  }
}

// ---------------------------------------------------------------------------------------------------
// Counters.

uint64_t groups(uint32_t w, uint32_t h) { return uint64_t((w + 7) / 8) * ((h + 7) / 8); }

TEST(Hbao, CountersInClosedForm) {
  const Scene scene = quads_scene({floor_quad(10.0f), wall_quad(2.0f, 3.0f, 10.0f)});
  const uint32_t W = 100, H = 60;  // not multiples of 8: partial workgroups
  const FrameInput in = look_at_frame(scene, W, H, {-3, 3, 4}, {0, 0, 0});
  const uint64_t px = uint64_t(W) * H;
  {  // full resolution, blur: raw R16F from hbao; hbao_blur writes tmp R16F then ao R8
    const AoRun r = run_ao(scene, in, "deferred", "hbao");
    const PassRecord* a = find_pass(r, "hbao");
    const PassRecord* b = find_pass(r, "hbao_blur");
    ASSERT_TRUE(a && b);
    EXPECT_EQ(a->counters.workgroups, groups(W, H));
    EXPECT_EQ(a->counters.invocations, groups(W, H) * 64);
    EXPECT_EQ(a->dispatches, 1u);
    EXPECT_EQ(a->counters.texture_bytes_written, px * 2);
    EXPECT_EQ(b->counters.texture_bytes_written, px * 2 + px * 1);
    EXPECT_EQ(b->counters.workgroups, 2 * groups(W, H));
  }
  {  // half resolution: 50 x 30 raw; blur tmp and raw R16F at half, upsample to full R8
    const AoRun r = run_ao(scene, in, "deferred", "hbao", {{"hbao.resolution", "half"}});
    const PassRecord* a = find_pass(r, "hbao");
    const PassRecord* b = find_pass(r, "hbao_blur");
    ASSERT_TRUE(a && b);
    const uint64_t hp = 50 * 30;
    EXPECT_EQ(a->counters.workgroups, groups(50, 30));
    EXPECT_EQ(a->counters.invocations, groups(50, 30) * 64);
    EXPECT_EQ(a->counters.texture_bytes_written, hp * 2);
    EXPECT_EQ(b->counters.texture_bytes_written, hp * 2 + hp * 2 + px * 1);
  }
  {  // no blur at full resolution: hbao writes ao directly (R16F), no blur pass
    const AoRun r = run_ao(scene, in, "deferred", "hbao", {{"hbao.blur_radius", "0"}, {"hbao.format", "r16f"}});
    const PassRecord* a = find_pass(r, "hbao");
    ASSERT_TRUE(a);
    EXPECT_EQ(find_pass(r, "hbao_blur"), nullptr);
    EXPECT_EQ(a->counters.texture_bytes_written, px * 2);
  }
}

// Background only (the floor behind the camera): the AO pass fetches the centre's depth once per pixel
// and returns (no normal, no steps); each blur direction fetches the centre depth once per pixel.
TEST(Hbao, BackgroundFetchesOneDepthPerInvocation) {
  const Scene scene = quads_scene({{{-1, 0, 9}, {1, 0, 9}, {1, 0, 8}, {-1, 0, 8}}});
  const uint32_t W = 100, H = 60;
  const FrameInput in = look_at_frame(scene, W, H, {0, 1, 4}, {0, 1, 0});
  for (const std::string workload : {"forward", "deferred"}) {
    SCOPED_TRACE(workload);
    const AoRun r = run_ao(scene, in, workload, "hbao");
    ASSERT_EQ(r.mask.size(), size_t(W) * H);
    for (uint8_t m : r.mask) ASSERT_EQ(m, 0);
    const PassRecord* a = find_pass(r, "hbao");
    const PassRecord* b = find_pass(r, "hbao_blur");
    ASSERT_TRUE(a && b);
    EXPECT_EQ(a->counters.texel_fetches, uint64_t(W) * H);
    EXPECT_EQ(b->counters.texel_fetches, 2 * uint64_t(W) * H);
    for (float v : r.ao) ASSERT_EQ(v, 1.0f);
  }
  // Half resolution: 50 x 30 AO invocations and blur taps, then the upsample's centre depth per full pixel.
  const AoRun r = run_ao(scene, in, "deferred", "hbao", {{"hbao.resolution", "half"}});
  const PassRecord* a = find_pass(r, "hbao");
  const PassRecord* b = find_pass(r, "hbao_blur");
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->counters.texel_fetches, 50u * 30u);
  EXPECT_EQ(b->counters.texel_fetches, 2u * 50u * 30u + uint64_t(W) * H);
}

// The cost the architecture models get for the hbao dispatch (dispatch_cost of its uniforms).
ShaderCost hbao_dispatch_cost(const Scene& scene, const FrameInput& in, const std::map<std::string, std::string>& sets) {
  Device dev;
  auto w = make_workload("deferred");
  auto fx = make_effects("hbao");
  const FrameOptions o = resolve_frame_options(*w, fx, sets);
  w->configure(o.workload);
  for (auto& e : fx) e->configure(o.effects.at(e->name()));
  struct Costs final : PipelineObserver {
    std::vector<ShaderCost> seen;
    void on_dispatch(const DispatchCommand& cmd) override {
      if (cmd.cs && std::string(cmd.cs->name()) == "hbao.ao") seen.push_back(cmd.cs->dispatch_cost(cmd.bindings.uniforms));
    }
  } costs;
  dev.set_observer(&costs);
  FrameRenderer renderer(*w, std::move(fx));
  renderer.prepare(dev, scene);
  renderer.render(dev, in, 0);
  dev.set_observer(nullptr);
  EXPECT_EQ(costs.seen.size(), 1u);
  return costs.seen.empty() ? ShaderCost{} : costs.seen[0];
}

// Texture samples: the centre's depth and normal plus one depth per step; ALU: affine in directions and
// in directions x steps (so doubling the steps adds twice as much at 16 directions as at 8).
TEST(Hbao, DispatchCostScalesWithDirectionsTimesSteps) {
  const Scene scene = quads_scene({floor_quad(10.0f)});
  const FrameInput in = look_at_frame(scene, 32, 18, {0, 3, 4}, {0, 0, 0});
  auto cost = [&](int d, int s) {
    return hbao_dispatch_cost(scene, in, {{"hbao.directions", std::to_string(d)}, {"hbao.steps", std::to_string(s)}});
  };
  const ShaderCost c84 = cost(8, 4), c88 = cost(8, 8), c164 = cost(16, 4), c168 = cost(16, 8), c11 = cost(1, 1);
  EXPECT_EQ(c84.texture_samples, 2u + 32u);
  EXPECT_EQ(c168.texture_samples, 2u + 128u);
  EXPECT_EQ(c11.texture_samples, 3u);
  const ShaderCost def = find_compute_shader("hbao.ao")->cost();
  EXPECT_EQ(def.alu_ops, c84.alu_ops);
  EXPECT_EQ(def.texture_samples, c84.texture_samples);
  const uint32_t per_step8 = c88.alu_ops - c84.alu_ops, per_step16 = c168.alu_ops - c164.alu_ops;
  EXPECT_GT(per_step8, 0u);
  EXPECT_EQ(per_step16, 2 * per_step8);
  EXPECT_GT(per_step8 / 32, 20u);  // a step is a reconstruction and an N.V term: tens of operations
}

// ---------------------------------------------------------------------------------------------------
// Options.

TEST(Hbao, BadOptionsAreRejectedNamingTheKey) {
  const Scene scene = quads_scene({floor_quad(10.0f)});
  const FrameInput in = look_at_frame(scene, 32, 18, {0, 3, 4}, {0, 0, 0});
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"hbao.directions", "0"}, {"hbao.directions", "33"}, {"hbao.directions", "x"}, {"hbao.steps", "0"},
      {"hbao.steps", "4.5"},    {"hbao.radius", "0"},      {"hbao.radius", "-1"},    {"hbao.bias", "0.6"},
      {"hbao.bias", "-0.1"},    {"hbao.exponent", "0.5"},  {"hbao.exponent", "5"},   {"hbao.intensity", "9"},
      {"hbao.small_scale", "3"}, {"hbao.large_scale", "-1"}, {"hbao.max_radius_px", "0.5"},
      {"hbao.blur_radius", "17"}, {"hbao.blur_sharpness", "-1"}, {"hbao.resolution", "quarter"},
      {"hbao.format", "rgba8"}, {"hbao.radius", "nan"}};
  for (const auto& [k, v] : bad) {
    try {
      run_ao(scene, in, "deferred", "hbao", {{k, v}});
      ADD_FAILURE() << k << "=" << v << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(k), std::string::npos) << e.what();
    }
  }
  // Edges of the ranges are accepted.
  EXPECT_NO_THROW(run_ao(scene, in, "deferred", "hbao",
                         {{"hbao.directions", "1"}, {"hbao.steps", "32"}, {"hbao.bias", "0.5"}, {"hbao.exponent", "4"},
                          {"hbao.intensity", "0"}, {"hbao.max_radius_px", "1"}}));
}

TEST(Hbao, CliListsEffectWithOptions) {
  const std::string cmd = std::string("'") + TESSERA_BINARY + "' effects --verbose 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << out;
  EXPECT_NE(("\n" + out).find("\nhbao "), std::string::npos) << out;
  EXPECT_NE(out.find("ray-traced reference"), std::string::npos);
  for (const char* o : {"--set hbao.directions=VALUE  (default 8)", "--set hbao.steps=VALUE  (default 4)",
                        "--set hbao.radius=VALUE  (default 1)", "--set hbao.bias=VALUE  (default 0.1)",
                        "--set hbao.exponent=VALUE  (default 2)", "--set hbao.intensity=VALUE  (default 2)",
                        "--set hbao.small_scale=VALUE  (default 1)", "--set hbao.large_scale=VALUE  (default 1)",
                        "--set hbao.max_radius_px=VALUE  (default 128)", "--set hbao.resolution=full|half  (default full)",
                        "--set hbao.blur_radius=VALUE  (default 4)", "--set hbao.blur_sharpness=VALUE  (default 16)",
                        "--set hbao.format=r8|r16f  (default r8)"})
    EXPECT_NE(out.find(o), std::string::npos) << o;
}

}  // namespace
