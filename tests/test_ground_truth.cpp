// Ray-traced AO ground truth: closed forms on an open floor and a floor with a wall, the 1/sqrt(spp)-or-
// better convergence, alpha-mask and blend handling, determinism across thread counts and degenerate input.
// Every scene is built in code; expected values come from closed forms or an independent quadrature.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>

#include "analysis/ground_truth/rtao.h"
#include "sim/common.h"
#include "sim/scene.h"
#include "tests/test_support.h"

namespace tessera {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// Scene construction

struct Quad {
  glm::vec3 corner{0.0f}, edge_u{1.0f, 0.0f, 0.0f}, edge_v{0.0f, 1.0f, 0.0f};
  // Per vertex, in order corner, corner + u, corner + u + v, corner + v.
  std::array<glm::vec2, 4> uv{glm::vec2(0.0f), glm::vec2(0.0f), glm::vec2(0.0f), glm::vec2(0.0f)};
  std::vector<glm::vec4> colors;  // empty = no COLOR_0
};

int add_quad_mesh(Scene& s, const Quad& q, int material) {
  Primitive p;
  p.positions = {q.corner, q.corner + q.edge_u, q.corner + q.edge_u + q.edge_v, q.corner + q.edge_v};
  p.normals.assign(4, glm::normalize(glm::cross(q.edge_u, q.edge_v)));
  p.uv0.assign(q.uv.begin(), q.uv.end());
  p.colors = q.colors;
  p.indices = {0, 1, 2, 0, 2, 3};
  p.material = material;
  p.bounds_min = p.bounds_max = p.positions[0];
  for (const glm::vec3& v : p.positions) {
    p.bounds_min = glm::min(p.bounds_min, v);
    p.bounds_max = glm::max(p.bounds_max, v);
  }
  Mesh m;
  m.primitives.push_back(std::move(p));
  s.meshes.push_back(std::move(m));
  return int(s.meshes.size()) - 1;
}

void add_root(Scene& s, int mesh, glm::vec3 translation = glm::vec3(0.0f),
              glm::quat rotation = glm::quat(1.0f, 0.0f, 0.0f, 0.0f)) {
  Node n;
  n.mesh = mesh;
  n.translation = translation;
  n.rotation = rotation;
  s.nodes.push_back(n);
  s.roots.push_back(int(s.nodes.size()) - 1);
}

int add_material(Scene& s, AlphaMode mode, int image = -1, float factor_alpha = 1.0f, float cutoff = 0.5f,
                 Wrap wrap_u = Wrap::Repeat, Wrap wrap_v = Wrap::Repeat) {
  Material m;
  m.alpha_mode = mode;
  m.alpha_cutoff = cutoff;
  m.base_color_factor.a = factor_alpha;
  m.base_color.image = image;
  m.base_color.sampler.wrap_u = wrap_u;
  m.base_color.sampler.wrap_v = wrap_v;
  s.materials.push_back(m);
  return int(s.materials.size()) - 1;
}

// An image whose texel (x, y) has alpha alpha_of(x, y), row 0 at the top.
template <typename F>
int add_image(Scene& s, uint32_t w, uint32_t h, F alpha_of) {
  Image im;
  im.width = w, im.height = h;
  im.rgba8.resize(size_t(w) * h * 4, 255);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) im.rgba8[(size_t(y) * w + x) * 4 + 3] = uint8_t(alpha_of(x, y));
  s.images.push_back(std::move(im));
  return int(s.images.size()) - 1;
}

// The floor: a 1000 m quad at y = 0, front face up.
void add_floor(Scene& s) {
  Quad q;
  q.corner = glm::vec3(-500.0f, 0.0f, -500.0f);
  q.edge_u = glm::vec3(0.0f, 0.0f, 1000.0f);
  q.edge_v = glm::vec3(1000.0f, 0.0f, 0.0f);
  add_root(s, add_quad_mesh(s, q, add_material(s, AlphaMode::Opaque)));
}

// A wall, built in its local z = 0 plane (x in [-500, 500], y in [y_lo, y_hi]) and placed by its node: a
// quarter turn about +Y takes local z = 0 to world x = 0 (and local x to world -z), then x = d. Texture
// v runs from 0 at the top edge (y_hi) to 1 at the bottom (y_lo), u = 0.3 (inside a texel for the widths
// used, 1 to 8), unless uv overrides it.
void add_wall(Scene& s, float d_m, int material, float y_lo = -500.0f, float y_hi = 500.0f,
              const std::array<glm::vec2, 4>* uv = nullptr, std::vector<glm::vec4> colors = {}) {
  Quad q;
  q.corner = glm::vec3(-500.0f, y_lo, 0.0f);
  q.edge_u = glm::vec3(1000.0f, 0.0f, 0.0f);
  q.edge_v = glm::vec3(0.0f, y_hi - y_lo, 0.0f);
  q.uv = uv ? *uv : std::array<glm::vec2, 4>{glm::vec2(0.3f, 1.0f), glm::vec2(0.3f, 1.0f), glm::vec2(0.3f, 0.0f),
                                             glm::vec2(0.3f, 0.0f)};
  q.colors = std::move(colors);
  const glm::quat quarter_turn = glm::angleAxis(float(kPi / 2), glm::vec3(0.0f, 1.0f, 0.0f));
  add_root(s, add_quad_mesh(s, q, material), glm::vec3(d_m, 0.0f, 0.0f), quarter_turn);
}

// Pixels on the floor at x = 0 spread along the wall (z in [-10, 10] m), normal +Y: all at distance d from
// a wall at x = d, each with its own pixel index (so its own sample rotation).
struct Pixels {
  std::vector<glm::vec3> positions, normals;
  std::vector<uint8_t> mask;
};

Pixels floor_pixels(size_t count) {
  Pixels p;
  for (size_t i = 0; i < count; ++i) {
    p.positions.push_back(glm::vec3(0.0f, 0.0f, -10.0f + 20.0f * (float(i) + 0.5f) / float(count)));
    p.normals.push_back(glm::vec3(0.0f, 1.0f, 0.0f));
    p.mask.push_back(1);
  }
  return p;
}

std::vector<float> trace(const Scene& s, const Pixels& px, const RtaoOptions& o, RtaoStats* stats = nullptr) {
  const RayTracedScene rts(s, s.evaluate(0.0f), o);
  return ray_traced_ao(rts, px.positions, px.normals, px.mask, o, stats);
}

double mean(const std::vector<float>& v) {
  double sum = 0.0;
  for (float x : v) sum += x;
  return sum / double(v.size());
}

double rms_error(const std::vector<float>& v, double expected) {
  double sum = 0.0;
  for (float x : v) sum += (x - expected) * (x - expected);
  return std::sqrt(sum / double(v.size()));
}

// ---------------------------------------------------------------------------------------------
// Expected values
//
// The floor point sees a wall, the plane x = d, infinite in y and z. Directions are cosine-weighted
// around +Y: w = (sin t cos f, cos t, sin t sin f), pdf cos t / pi per steradian. A ray hits the wall when
// w_x = sin t cos f > 0 at t_hit = d / w_x, and the hit counts when t_hit <= r, i.e. when w_x >= a = d / r.
// Closed form: project w onto the floor, (x, z) = (w_x, w_z). The disk's area element is
// dA = r' dr' df with r' = sin t, dr' = cos t dt, so dA = cos t sin t dt df = cos t dw: the cosine-weighted
// directions project to the uniform distribution on the unit disk (density 1 / pi). The occluded fraction
// is the disk's area right of the chord x = a over pi, the circular segment:
//   occluded(a) = (acos(a) - a sqrt(1 - a^2)) / pi  for 0 <= a <= 1,  0 for a >= 1;  AO = 1 - occluded.
// (occluded(0) = 1/2: half the hemisphere faces the wall.)
double wall_occluded_closed_form(double d_m, double r_m) {
  const double a = d_m / r_m;
  if (a >= 1.0) return 0.0;
  return (std::acos(a) - a * std::sqrt(1.0 - a * a)) / kPi;
}

// Independent reference by quadrature in the polar angle t (no disk argument): for fixed t, the ray hits
// when cos f >= c(t) = (d / r) / sin t (the length condition), and, for a wall opaque only up to height
// h above the ray origin, when the hit height t_hit cos t = d cos t / (sin t cos f) <= h, i.e.
// cos f >= (d / h) cot t. With c = the larger bound, the azimuth range is 2 acos(c) when c < 1, so
//   occluded = int_0^(pi/2) 2 acos(min(1, c(t))) cos t sin t / pi dt  (midpoint rule, 400k intervals).
double wall_occluded_quadrature(double d_m, double r_m, double opaque_height_m = INFINITY) {
  const int n = 400000;
  const double dt = (kPi / 2) / n;
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double t = (i + 0.5) * dt;
    double c = (d_m / r_m) / std::sin(t);
    if (std::isfinite(opaque_height_m)) c = std::max(c, d_m / opaque_height_m * std::cos(t) / std::sin(t));
    if (c < 1.0) sum += 2.0 * std::acos(std::max(c, -1.0)) * std::cos(t) * std::sin(t);
  }
  return sum * dt / kPi;
}

// Standard error of a mean of `pixels` independent AO estimates of spp binary rays each, when the true
// unoccluded fraction is p: plain Monte Carlo's; the stratified sequence can only do better (tested below).
double mc_sigma(double p, uint32_t spp, size_t pixels) {
  return std::sqrt(p * (1.0 - p) / (double(spp) * double(pixels)));
}

// ---------------------------------------------------------------------------------------------
// Closed-form scenes

TEST(GroundTruth, QuadratureMatchesClosedForm) {
  for (double a : {0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 1.0, 2.0})
    EXPECT_NEAR(wall_occluded_quadrature(a, 1.0), wall_occluded_closed_form(a, 1.0), 1e-6) << "d/r " << a;
  EXPECT_NEAR(wall_occluded_closed_form(0.0, 1.0), 0.5, 1e-12);
}

TEST(GroundTruth, OpenPlaneIsUnoccluded) {
  Scene s;
  add_floor(s);
  Pixels px;
  for (int i = 0; i < 2000; ++i) {
    px.positions.push_back(glm::vec3(-400.0f + 0.4f * float(i), 0.0f, 300.0f - 0.3f * float(i)));
    px.normals.push_back(glm::vec3(0.0f, 1.0f, 0.0f));
    px.mask.push_back(1);
  }
  for (float radius : {0.01f, 1.0f, 100.0f}) {
    RtaoOptions o;
    o.radius_m = radius;
    o.spp = radius == 1.0f ? 255 : 256;  // also a count that is no power of two: all clear is still exactly 1
    RtaoStats st;
    const std::vector<float> ao = trace(s, px, o, &st);
    EXPECT_EQ(st.traced_pixels, px.mask.size());
    EXPECT_EQ(st.rays, uint64_t(px.mask.size()) * o.spp);
    for (float v : ao) ASSERT_EQ(v, 1.0f) << "radius " << radius;
  }
}

TEST(GroundTruth, EmptySceneIsUnoccluded) {
  Scene s;
  const Pixels px = floor_pixels(500);
  const RtaoOptions o;
  const RayTracedScene rts(s, s.evaluate(0.0f), o);
  EXPECT_EQ(rts.geometry_count(), 0u);
  EXPECT_EQ(rts.scene_diagonal_m(), 0.0f);
  for (float v : ray_traced_ao(rts, px.positions, px.normals, px.mask, o)) ASSERT_EQ(v, 1.0f);
}

// Floor and wall at several d / r: the mean over 4096 pixels within 3 sigma of the closed form; at d >= r
// no ray can reach the wall, so every pixel is exactly 1. At d = 0 the ray origins lie on the wall's
// plane (within the rounding of the node's quarter turn): whichever side of it a point falls, the wall
// covers half its hemisphere, and both faces occlude, so the crease gives the limit 1/2 too; d = 1e-4 r
// checks the approach to it.
TEST(GroundTruth, FloorAndWallMatchClosedForm) {
  struct Case {
    float d_m, r_m;
  };
  for (const Case c : {Case{0.0f, 1.0f}, Case{1e-4f, 1.0f}, Case{0.25f, 1.0f}, Case{0.5f, 1.0f}, Case{0.9f, 1.0f},
                       Case{1.0f, 2.0f}, Case{1.0f, 1.0f}, Case{2.0f, 1.0f}}) {
    Scene s;
    add_floor(s);
    add_wall(s, c.d_m, add_material(s, AlphaMode::Opaque));
    const Pixels px = floor_pixels(4096);
    RtaoOptions o;
    o.radius_m = c.r_m;
    o.seed = 7;
    const std::vector<float> ao = trace(s, px, o);
    const double expected = 1.0 - wall_occluded_closed_form(c.d_m, c.r_m);
    if (c.d_m >= c.r_m) {
      for (float v : ao) ASSERT_EQ(v, 1.0f) << "d " << c.d_m << " r " << c.r_m;
      continue;
    }
    const double sigma = mc_sigma(expected, o.spp, ao.size());
    EXPECT_NEAR(mean(ao), expected, 3.0 * sigma) << "d " << c.d_m << " r " << c.r_m;
    // Per pixel, the stratified sequence is at least as accurate as independent rays.
    const double pixel_sigma = rtao_standard_error(float(expected), o.spp);
    EXPECT_LT(rms_error(ao, expected), pixel_sigma) << "d " << c.d_m << " r " << c.r_m;
    std::printf("d/r %.4f: AO mean %.6f, closed form %.6f, 3 sigma %.2e; per-pixel RMS error %.4f vs MC %.4f\n",
                double(c.d_m / c.r_m), mean(ao), expected, 3.0 * sigma, rms_error(ao, expected), pixel_sigma);
  }
}

// RMS per-pixel error against the closed form at 64 and 1024 spp over 4096 pixels (each its own rotation)
// at three distances. Independent rays would give a ratio of sqrt(16) = 4. The rotated (0,2)-sequence
// integrates the wall's indicator (a set with a smooth boundary in the unit square) with a variance
// falling as spp^-1.5 asymptotically, a ratio of 16^0.75 = 8 (measured: 6.1 to 6.7, not yet asymptotic
// at 64 spp). Accepted: 3.5 (the Monte Carlo rate, less a margin for the ~2% noise of an RMS over 4096
// pixels) to 10 (the asymptotic stratified rate plus margin; beyond it the errors would not be
// Monte Carlo errors at all, e.g. a bias cancelling at one spp).
TEST(GroundTruth, ErrorShrinksAtLeastAsOneOverSqrtSpp) {
  for (float d : {0.25f, 0.5f, 0.75f}) {
    Scene s;
    add_floor(s);
    add_wall(s, d, add_material(s, AlphaMode::Opaque));
    const RayTracedScene rts(s, s.evaluate(0.0f), RtaoOptions{});
    const Pixels px = floor_pixels(4096);
    const double expected = 1.0 - wall_occluded_closed_form(d, 1.0);
    double rms[2];
    const uint32_t spps[2] = {64, 1024};
    for (int k = 0; k < 2; ++k) {
      RtaoOptions o;
      o.spp = spps[k];
      o.seed = 11;
      const std::vector<float> ao = ray_traced_ao(rts, px.positions, px.normals, px.mask, o);
      rms[k] = rms_error(ao, expected);
      EXPECT_LT(rms[k], rtao_standard_error(float(expected), o.spp)) << "d " << d << " spp " << o.spp;
      EXPECT_NEAR(mean(ao), expected, 3.0 * mc_sigma(expected, o.spp, ao.size())) << "d " << d << " spp " << o.spp;
    }
    const double ratio = rms[0] / rms[1];
    std::printf("d %.2f: RMS error %.5f at 64 spp, %.5f at 1024 spp, ratio %.2f\n", double(d), rms[0], rms[1], ratio);
    EXPECT_GE(ratio, 3.5) << "d " << d;
    EXPECT_LE(ratio, 10.0) << "d " << d;
  }
}

// ---------------------------------------------------------------------------------------------
// Materials

std::vector<float> wall_ao(Scene& s, int wall_material, const RtaoOptions& o = RtaoOptions{}, float y_lo = -500.0f,
                           float y_hi = 500.0f, const std::array<glm::vec2, 4>* uv = nullptr,
                           std::vector<glm::vec4> colors = {}) {
  add_floor(s);
  add_wall(s, 0.5f, wall_material, y_lo, y_hi, uv, std::move(colors));
  return trace(s, floor_pixels(1024), o);
}

std::vector<float> opaque_wall_ao(const RtaoOptions& o = RtaoOptions{}, float y_lo = -500.0f, float y_hi = 500.0f) {
  Scene s;
  return wall_ao(s, add_material(s, AlphaMode::Opaque), o, y_lo, y_hi);
}

bool all_one(const std::vector<float>& v) {
  for (float x : v)
    if (x != 1.0f) return false;
  return true;
}

TEST(GroundTruth, AlphaMaskTransparentWallIsIgnored) {
  Scene s;
  const int img = add_image(s, 4, 4, [](uint32_t, uint32_t) { return 0; });
  const std::vector<float> ao = wall_ao(s, add_material(s, AlphaMode::Mask, img));
  EXPECT_TRUE(all_one(ao));
}

TEST(GroundTruth, AlphaMaskOpaqueWallOccludesLikeOpaque) {
  const std::vector<float> reference = opaque_wall_ao();
  EXPECT_FALSE(all_one(reference));
  Scene s;
  const int img = add_image(s, 4, 4, [](uint32_t, uint32_t) { return 255; });
  // The same rays (same seed, pixels and geometry) so the results agree exactly.
  EXPECT_EQ(wall_ao(s, add_material(s, AlphaMode::Mask, img)), reference);
}

// Alpha is texture x factor x COLOR_0 against the cutoff, opaque when >= cutoff.
TEST(GroundTruth, AlphaMaskCombinesTextureFactorAndVertexColour) {
  const std::vector<float> reference = opaque_wall_ao();
  struct Case {
    int texel_alpha;
    float factor, vertex_alpha, cutoff;
    bool opaque;
  };
  for (const Case c : {Case{255, 1.0f, 1.0f, 0.5f, true}, Case{128, 1.0f, 1.0f, 0.5f, true},
                       Case{127, 1.0f, 1.0f, 0.5f, false}, Case{255, 0.4f, 1.0f, 0.5f, false},
                       Case{255, 1.0f, 0.3f, 0.5f, false}, Case{255, 0.6f, 0.9f, 0.5f, true},
                       Case{255, 0.6f, 0.8f, 0.5f, false}, Case{52, 1.0f, 1.0f, 0.2f, true},
                       Case{-1, 0.4f, 1.0f, 0.5f, false}, Case{-1, 0.6f, 1.0f, 0.5f, true}}) {
    Scene s;
    const int img = c.texel_alpha < 0 ? -1 : add_image(s, 2, 2, [&](uint32_t, uint32_t) { return c.texel_alpha; });
    const std::vector<glm::vec4> colors(4, glm::vec4(1.0f, 1.0f, 1.0f, c.vertex_alpha));
    const std::vector<float> ao =
        wall_ao(s, add_material(s, AlphaMode::Mask, img, c.factor, c.cutoff), RtaoOptions{}, -500.0f, 500.0f,
                nullptr, colors);
    EXPECT_EQ(ao, c.opaque ? reference : std::vector<float>(ao.size(), 1.0f))
        << "texel " << c.texel_alpha << " factor " << c.factor << " vertex " << c.vertex_alpha;
  }
}

// One uv for the whole wall outside [0, 1]; the texture is two texels along the tested axis, the first
// (u < 0.5, or v < 0.5 = the top row) opaque, the second transparent. Which texel the wrap mode picks
// decides whether the wall occludes.
TEST(GroundTruth, AlphaMaskWrapModesAndTopLeftOrigin) {
  const std::vector<float> reference = opaque_wall_ao();
  struct Case {
    Wrap wrap;
    float coord;
    bool opaque;
  };
  const Case cases[] = {{Wrap::Repeat, 0.25f, true},         {Wrap::Repeat, 0.75f, false},
                        {Wrap::Repeat, 1.25f, true},         {Wrap::Repeat, -0.25f, false},
                        {Wrap::Repeat, -0.75f, true},        {Wrap::ClampToEdge, 1.25f, false},
                        {Wrap::ClampToEdge, -0.25f, true},   {Wrap::ClampToEdge, 7.25f, false},
                        {Wrap::MirroredRepeat, 1.25f, false}, {Wrap::MirroredRepeat, 1.75f, true},
                        {Wrap::MirroredRepeat, -0.25f, true}, {Wrap::MirroredRepeat, -0.75f, false},
                        {Wrap::MirroredRepeat, 2.25f, true}};
  for (int axis = 0; axis < 2; ++axis) {
    for (const Case& c : cases) {
      Scene s;
      const int img = axis == 0 ? add_image(s, 2, 1, [](uint32_t x, uint32_t) { return x == 0 ? 255 : 0; })
                                : add_image(s, 1, 2, [](uint32_t, uint32_t y) { return y == 0 ? 255 : 0; });
      const glm::vec2 uv = axis == 0 ? glm::vec2(c.coord, 0.5f) : glm::vec2(0.5f, c.coord);
      const std::array<glm::vec2, 4> uvs{uv, uv, uv, uv};
      const int mat = axis == 0 ? add_material(s, AlphaMode::Mask, img, 1.0f, 0.5f, c.wrap, Wrap::Repeat)
                                : add_material(s, AlphaMode::Mask, img, 1.0f, 0.5f, Wrap::Repeat, c.wrap);
      const std::vector<float> ao = wall_ao(s, mat, RtaoOptions{}, -500.0f, 500.0f, &uvs);
      const char* axis_name = axis == 0 ? "u" : "v";
      EXPECT_EQ(ao, c.opaque ? reference : std::vector<float>(ao.size(), 1.0f))
          << axis_name << " " << c.coord << " wrap " << int(c.wrap);
    }
  }
}

// A wall 0.5 m away whose texture is transparent on its top row and opaque on its bottom row: with v = 0
// at the top edge (y = 1.4 m) and 1 at the bottom (y = -0.6 m), the wall is opaque up to h = 0.4 m above
// the floor. Checks the barycentric uv interpolation and the image orientation against the quadrature
// (h is measured from the ray origin, which sits origin_offset_m above the floor). Rays of 1 m never
// reach the wall's top edge.
TEST(GroundTruth, AlphaMaskPartialWallMatchesQuadrature) {
  Scene s;
  const int img = add_image(s, 1, 2, [](uint32_t, uint32_t y) { return y == 0 ? 0 : 255; });
  RtaoOptions o;
  o.origin_offset_m = 1e-4f;
  o.seed = 3;
  const std::vector<float> ao = wall_ao(s, add_material(s, AlphaMode::Mask, img), o, -0.6f, 1.4f);
  const double expected = 1.0 - wall_occluded_quadrature(0.5, 1.0, 0.4 - 1e-4);
  const double full_wall = 1.0 - wall_occluded_closed_form(0.5, 1.0);
  EXPECT_GT(expected - full_wall, 0.02);  // the transparent top must make a visible difference
  EXPECT_NEAR(mean(ao), expected, 3.0 * mc_sigma(expected, o.spp, ao.size()));
}

TEST(GroundTruth, BlendedWallExcludedByDefault) {
  {
    Scene s;
    add_floor(s);
    add_wall(s, 0.5f, add_material(s, AlphaMode::Blend));
    const RtaoOptions o;
    const RayTracedScene rts(s, s.evaluate(0.0f), o);
    EXPECT_EQ(rts.blended_draws_skipped(), 1u);
    EXPECT_EQ(rts.geometry_count(), 1u);
    const Pixels px = floor_pixels(1024);
    EXPECT_TRUE(all_one(ray_traced_ao(rts, px.positions, px.normals, px.mask, o)));
  }
  RtaoOptions o;
  o.include_blended = true;
  Scene s;
  EXPECT_EQ(wall_ao(s, add_material(s, AlphaMode::Blend), o), opaque_wall_ao(o));
}

// ---------------------------------------------------------------------------------------------
// Determinism, sampling, degenerate input

// Floor, an opaque wall at x = 0.3 and a masked wall at x = -0.4 with a checker of 0.1 m texels (boundaries
// off the floor line), and pixels with tilted normals too, so rays reach both walls from many frames.
Scene checker_scene(bool masked) {
  Scene s;
  add_floor(s);
  add_wall(s, 0.3f, add_material(s, AlphaMode::Opaque));
  const int img = add_image(s, 8, 8, [](uint32_t x, uint32_t y) { return (x + y) % 2 ? 255 : 0; });
  // Local x = +-500 m -> u = +-625 (8 texels per 0.8 m); y = -500 .. 500 m -> v = 625.03125 .. -624.96875.
  const std::array<glm::vec2, 4> uv{glm::vec2(-625.0f, 625.03125f), glm::vec2(625.0f, 625.03125f),
                                    glm::vec2(625.0f, -624.96875f), glm::vec2(-625.0f, -624.96875f)};
  add_wall(s, -0.4f, add_material(s, masked ? AlphaMode::Mask : AlphaMode::Opaque, img), -500.0f, 500.0f, &uv);
  return s;
}

Pixels tilted_pixels() {
  Pixels px = floor_pixels(3000);
  for (size_t i = 0; i < px.normals.size(); i += 3) px.normals[i] = glm::normalize(glm::vec3(0.3f, 1.0f, -0.2f));
  return px;
}

TEST(GroundTruth, DeterministicAcrossThreadCountsAndSeeds) {
  const Scene s = checker_scene(true);
  const Pixels px = tilted_pixels();
  RtaoOptions o;
  o.seed = 5;
  o.spp = 100;  // not a multiple of the packet width
  for (uint32_t width : {0u, 1u}) {
    o.packet_width = width;
    std::vector<float> by_threads[2];
    for (int t = 0; t < 2; ++t) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(t + 1));
      by_threads[t] = trace(s, px, o);
    }
    ASSERT_EQ(by_threads[0].size(), by_threads[1].size());
    EXPECT_EQ(std::memcmp(by_threads[0].data(), by_threads[1].data(), by_threads[0].size() * sizeof(float)), 0)
        << "packet width " << width;
    EXPECT_EQ(trace(s, px, o), by_threads[0]) << "packet width " << width;
  }
  o.packet_width = 0;
  const std::vector<float> reference = trace(s, px, o);
  o.seed = 6;
  const std::vector<float> other = trace(s, px, o);
  size_t differ = 0;
  for (size_t i = 0; i < other.size(); ++i) differ += other[i] != reference[i];
  EXPECT_GT(differ, other.size() / 4);
}

// The packet width changes only which Embree kernel tests a ray. On opaque geometry every width gives the
// same bits here; on a masked surface a hit within rounding of a texel boundary gets barycentrics that
// differ in the last bits between kernels, so rare rays can flip: a few pixels by a ray or two.
TEST(GroundTruth, PacketWidthChangesOnlyTies) {
  const Pixels px = tilted_pixels();
  RtaoOptions o;
  o.seed = 5;
  o.spp = 100;
  for (bool masked : {false, true}) {
    const Scene s = checker_scene(masked);
    const std::vector<float> native = trace(s, px, o);
    for (uint32_t width : {1u, 4u, 8u, 16u}) {
      RtaoOptions w = o;
      w.packet_width = width;
      const std::vector<float> ao = trace(s, px, w);
      size_t differ = 0;
      float worst = 0.0f;
      for (size_t i = 0; i < ao.size(); ++i) {
        differ += ao[i] != native[i];
        worst = std::max(worst, std::fabs(ao[i] - native[i]));
      }
      std::printf("%s wall, packet width %u: %zu of %zu pixels differ from the native width, by at most %g\n",
                  masked ? "masked" : "opaque", width, differ, ao.size(), double(worst));
      if (!masked) {
        EXPECT_EQ(ao, native) << "packet width " << width;
      } else {
        EXPECT_LE(differ, ao.size() / 100) << "packet width " << width;  // measured: 2 pixels at width 1
        EXPECT_LE(worst, 2.0f / float(o.spp) + 1e-6f) << "packet width " << width;
        EXPECT_NEAR(mean(ao), mean(native), 1e-3) << "packet width " << width;
      }
    }
  }
}

// Directions are unit, in the normal's hemisphere, and cosine distributed: E[cos] = 2/3, E[cos^2] = 1/2.
TEST(GroundTruth, DirectionsAreCosineWeighted) {
  for (glm::vec3 n : {glm::vec3(0, 1, 0), glm::vec3(0, 0, 1), glm::vec3(0, 0, -1), glm::vec3(1, 0, 0),
                      glm::normalize(glm::vec3(0.3f, -0.8f, 0.52f)), glm::normalize(glm::vec3(1e-4f, 0.0f, -1.0f))}) {
    double c1 = 0.0, c2 = 0.0;
    const int pixels = 64, spp = 1024;
    for (int p = 0; p < pixels; ++p) {
      for (int i = 0; i < spp; ++i) {
        const glm::vec3 d = rtao_direction(n, 1, uint64_t(p), uint32_t(i));
        ASSERT_NEAR(glm::length(d), 1.0f, 1e-5f);
        const float c = glm::dot(d, n);
        ASSERT_GE(c, -1e-6f);
        c1 += c;
        c2 += double(c) * c;
      }
    }
    EXPECT_NEAR(c1 / (pixels * spp), 2.0 / 3.0, 2e-3) << n.x << " " << n.y << " " << n.z;
    EXPECT_NEAR(c2 / (pixels * spp), 0.5, 2e-3) << n.x << " " << n.y << " " << n.z;
    EXPECT_EQ(rtao_direction(n, 1, 3, 17), rtao_direction(n, 1, 3, 17));
    EXPECT_NE(rtao_direction(n, 1, 3, 17), rtao_direction(n, 2, 3, 17));
  }
}

TEST(GroundTruth, DegenerateInputGivesOneAndIsCounted) {
  Scene s;
  add_floor(s);
  add_wall(s, 0.2f, add_material(s, AlphaMode::Opaque));
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  Pixels px;
  auto add = [&](glm::vec3 p, glm::vec3 n, uint8_t m) {
    px.positions.push_back(p);
    px.normals.push_back(n);
    px.mask.push_back(m);
  };
  add(glm::vec3(0.0f), glm::vec3(0, 1, 0), 1);         // traced, occluded by the wall
  add(glm::vec3(0.0f), glm::vec3(0, 1, 0), 0);         // masked out
  add(glm::vec3(0.0f), glm::vec3(0.0f), 1);            // zero normal
  add(glm::vec3(0.0f), glm::vec3(nan, 1, 0), 1);       // NaN normal
  add(glm::vec3(0.0f), glm::vec3(inf, 1, 0), 1);       // infinite normal
  add(glm::vec3(nan, 0, 0), glm::vec3(0, 1, 0), 1);    // NaN position
  add(glm::vec3(0, -inf, 0), glm::vec3(0, 1, 0), 1);   // infinite position
  add(glm::vec3(nan, 0, 0), glm::vec3(0.0f), 0);       // garbage under mask 0: not counted
  add(glm::vec3(0.0f), glm::vec3(0, 1e-3f, 0), 1);     // short but usable normal: traced
  RtaoStats st;
  const std::vector<float> ao = trace(s, px, RtaoOptions{}, &st);
  EXPECT_EQ(st.traced_pixels, 2u);
  EXPECT_EQ(st.degenerate_pixels, 5u);
  EXPECT_LT(ao[0], 1.0f);
  EXPECT_LT(ao[8], 1.0f);
  for (size_t i = 1; i < 8; ++i) EXPECT_EQ(ao[i], 1.0f) << i;
}

TEST(GroundTruth, MisuseIsReported) {
  Scene s;
  add_floor(s);
  const RtaoOptions o;
  const RayTracedScene rts(s, s.evaluate(0.0f), o);
  const Pixels px = floor_pixels(4);
  std::vector<uint8_t> short_mask(3, 1);
  EXPECT_THROW(ray_traced_ao(rts, px.positions, px.normals, short_mask, o), InternalError);
  RtaoOptions bad = o;
  bad.include_blended = true;
  EXPECT_THROW(ray_traced_ao(rts, px.positions, px.normals, px.mask, bad), InternalError);
  for (float r : {0.0f, -1.0f, std::numeric_limits<float>::infinity(), std::numeric_limits<float>::quiet_NaN()}) {
    bad = o;
    bad.radius_m = r;
    EXPECT_THROW(ray_traced_ao(rts, px.positions, px.normals, px.mask, bad), InputError) << r;
  }
  bad = o;
  bad.spp = 0;
  EXPECT_THROW(ray_traced_ao(rts, px.positions, px.normals, px.mask, bad), InputError);
  bad = o;
  bad.origin_offset_m = std::numeric_limits<float>::infinity();
  EXPECT_THROW(ray_traced_ao(rts, px.positions, px.normals, px.mask, bad), InputError);
  bad = o;
  bad.packet_width = 2;
  EXPECT_THROW(ray_traced_ao(rts, px.positions, px.normals, px.mask, bad), InputError);
}

TEST(GroundTruth, StandardErrorAndOffset) {
  EXPECT_FLOAT_EQ(rtao_standard_error(0.5f, 256), 0.03125f);
  EXPECT_EQ(rtao_standard_error(1.0f, 256), 0.0f);
  EXPECT_EQ(rtao_standard_error(0.0f, 256), 0.0f);
  EXPECT_EQ(rtao_standard_error(std::vector<float>{0.5f, 1.0f}, 64), (std::vector<float>{0.0625f, 0.0f}));
  Scene s;
  add_floor(s);
  const RtaoOptions automatic;
  const RayTracedScene rts(s, s.evaluate(0.0f), automatic);
  EXPECT_NEAR(rts.scene_diagonal_m(), std::sqrt(2.0f) * 1000.0f, 1e-2f);
  EXPECT_NEAR(rts.origin_offset_m(glm::vec3(0.0f), automatic), 1e-5f * rts.scene_diagonal_m(), 1e-9f);
  EXPECT_NEAR(rts.origin_offset_m(glm::vec3(0.0f, -5e3f, 0.0f), automatic), 5e-2f, 1e-7f);
  RtaoOptions fixed;
  fixed.origin_offset_m = 0.25f;
  EXPECT_EQ(rts.origin_offset_m(glm::vec3(1e6f), fixed), 0.25f);
}

// Primary rays: nearest hit, the glTF front-face normal, and the alpha mask applied to them too.
TEST(GroundTruth, IntersectFindsNearestHit) {
  Scene s;
  add_floor(s);
  add_wall(s, 2.0f, add_material(s, AlphaMode::Opaque));
  const int img = add_image(s, 1, 1, [](uint32_t, uint32_t) { return 0; });
  add_wall(s, 1.0f, add_material(s, AlphaMode::Mask, img));  // invisible
  const RayTracedScene rts(s, s.evaluate(0.0f), RtaoOptions{});
  EXPECT_EQ(rts.triangle_count(), 6u);
  EXPECT_EQ(rts.masked_geometry_count(), 1u);
  RtHit hit;
  ASSERT_TRUE(rts.intersect(glm::vec3(0.0f, 3.0f, 0.0f), glm::vec3(0, -1, 0), 100.0f, hit));
  EXPECT_NEAR(hit.t_m, 3.0f, 1e-5f);
  EXPECT_EQ(hit.draw, 0u);
  EXPECT_NEAR(hit.geometric_normal.y, 1.0f, 1e-6f);
  ASSERT_TRUE(rts.intersect(glm::vec3(0.0f, 0.5f, 0.0f), glm::vec3(1, 0, 0), 100.0f, hit));
  EXPECT_NEAR(hit.t_m, 2.0f, 1e-5f);
  EXPECT_EQ(hit.draw, 1u);
  EXPECT_NEAR(std::fabs(hit.geometric_normal.x), 1.0f, 1e-6f);
  EXPECT_FALSE(rts.intersect(glm::vec3(0.0f, 0.5f, 0.0f), glm::vec3(1, 0, 0), 1.5f, hit));
  EXPECT_FALSE(rts.occluded(glm::vec3(0.0f, 0.5f, 0.0f), glm::vec3(1, 0, 0), 1.5f));
  EXPECT_TRUE(rts.occluded(glm::vec3(0.0f, 0.5f, 0.0f), glm::vec3(1, 0, 0), 2.5f));
  EXPECT_FALSE(rts.intersect(glm::vec3(0.0f, 0.5f, 0.0f), glm::vec3(0, 1, 0), 100.0f, hit));

  // A mirroring node reverses the winding, and glTF's front face with it: the floor still faces up.
  Scene mirrored;
  add_floor(mirrored);
  mirrored.nodes[0].scale = glm::vec3(1.0f, 1.0f, -1.0f);
  const RayTracedScene rtm(mirrored, mirrored.evaluate(0.0f), RtaoOptions{});
  ASSERT_TRUE(rtm.intersect(glm::vec3(0.0f, 3.0f, 0.0f), glm::vec3(0, -1, 0), 100.0f, hit));
  EXPECT_NEAR(hit.geometric_normal.y, 1.0f, 1e-6f);
}

// ---------------------------------------------------------------------------------------------
// A real scene: points and normals from primary rays through a camera framing the scene from +Z (as the
// effects' G-buffer would give them), normals faced toward the camera.

struct View {
  Pixels px;
  uint32_t width, height;
};

// distance scales the eye's distance from the bounds' centre (1.1 = the bounding sphere fits the frame).
View primary_view(const RayTracedScene& rts, const SceneInstant& in, uint32_t w, uint32_t h, float distance = 1.1f) {
  const glm::vec3 center = 0.5f * (in.bounds_min + in.bounds_max);
  const float radius = 0.5f * glm::length(in.bounds_max - in.bounds_min);
  const float tan_half = std::tan(0.5f * 0.7854f);  // 45 degree vertical field of view
  const glm::vec3 eye = center + glm::vec3(0.0f, 0.0f, distance * radius / std::sin(0.5f * 0.7854f));
  const float aspect = float(w) / float(h);
  View v{{}, w, h};
  v.px.positions.resize(size_t(w) * h);
  v.px.normals.resize(size_t(w) * h);
  v.px.mask.assign(size_t(w) * h, 0);
  for (uint32_t y = 0; y < h; ++y) {
    for (uint32_t x = 0; x < w; ++x) {
      const glm::vec3 dir = glm::normalize(glm::vec3((2.0f * (float(x) + 0.5f) / float(w) - 1.0f) * aspect * tan_half,
                                                     (1.0f - 2.0f * (float(y) + 0.5f) / float(h)) * tan_half, -1.0f));
      RtHit hit;
      const size_t i = size_t(y) * w + x;
      if (!rts.intersect(eye, dir, 1e30f, hit)) continue;
      v.px.positions[i] = hit.position;
      v.px.normals[i] = glm::dot(hit.geometric_normal, dir) > 0.0f ? -hit.geometric_normal : hit.geometric_normal;
      v.px.mask[i] = 1;
    }
  }
  return v;
}

TEST(GroundTruth, DamagedHelmetSmoke) {
  const std::string path = test::scene_path("DamagedHelmet/glTF-Binary/DamagedHelmet.glb");
  TESSERA_REQUIRE_SCENE(path);
  const Scene s = load_gltf(path);
  const SceneInstant in = s.evaluate(0.0f);
  RtaoOptions o;
  o.spp = 32;
  o.radius_m = 0.25f;
  const RayTracedScene rts(s, in, o);
  EXPECT_EQ(rts.triangle_count(), s.triangle_count());
  const View v = primary_view(rts, in, 160, 90);
  RtaoStats st;
  const std::vector<float> ao = ray_traced_ao(rts, v.px.positions, v.px.normals, v.px.mask, o, &st);
  EXPECT_GT(st.traced_pixels, 1000u);
  EXPECT_EQ(st.degenerate_pixels, 0u);
  double sum = 0.0;
  size_t occluded = 0;
  for (size_t i = 0; i < ao.size(); ++i) {
    ASSERT_GE(ao[i], 0.0f);
    ASSERT_LE(ao[i], 1.0f);
    if (!v.px.mask[i]) {
      EXPECT_EQ(ao[i], 1.0f);
      continue;
    }
    sum += ao[i];
    occluded += ao[i] < 1.0f;
  }
  const double mean_ao = sum / double(st.traced_pixels);
  std::printf("DamagedHelmet 160x90, 32 spp, r 0.25 m: %llu pixels, mean AO %.3f, %zu partly occluded\n",
              (unsigned long long)st.traced_pixels, mean_ao, occluded);
  EXPECT_GT(mean_ao, 0.5);
  EXPECT_LT(mean_ao, 0.99);
  EXPECT_GT(occluded, st.traced_pixels / 10);
}

// By hand (speed is never a unit test's business):
//   test_ground_truth --gtest_also_run_disabled_tests --gtest_filter='*Benchmark*'
// 1920x1080 primary hits on DamagedHelmet, then 256 spp of RTAO at XeGTAO's default radius (0.5 x 1.457),
// in two views: the scene's bounds framed from +Z (the helmet covers a tenth of the frame) and a close-up
// where it covers most pixels.
TEST(GroundTruth, DISABLED_BenchmarkDamagedHelmet1080p) {
  const std::string path = test::scene_path("DamagedHelmet/glTF-Binary/DamagedHelmet.glb");
  TESSERA_REQUIRE_SCENE(path);
  const Scene s = load_gltf(path);
  const SceneInstant in = s.evaluate(0.0f);
  RtaoOptions o;
  o.spp = 256;
  o.radius_m = 0.5f * 1.457f;
  using clock = std::chrono::steady_clock;
  auto sec = [](clock::duration d) { return std::chrono::duration<double>(d).count(); };
  const auto t0 = clock::now();
  const RayTracedScene rts(s, in, o);
  std::printf("DamagedHelmet: %zu triangles, BVH build %.3f s\n", rts.triangle_count(), sec(clock::now() - t0));
  for (const float distance : {1.1f, 0.3f}) {
    const auto t1 = clock::now();
    const View v = primary_view(rts, in, 1920, 1080, distance);
    const auto t2 = clock::now();
    RtaoStats st;
    const std::vector<float> ao = ray_traced_ao(rts, v.px.positions, v.px.normals, v.px.mask, o, &st);
    const auto t3 = clock::now();
    double covered_sum = 0.0;
    for (size_t i = 0; i < ao.size(); ++i) covered_sum += v.px.mask[i] ? ao[i] : 0.0f;
    const double mrays_per_s = double(st.rays) / sec(t3 - t2) * 1e-6;
    std::printf("view at %.1f x framing distance: primary rays %.3f s; RTAO %u spp, r %.3f m: %llu covered pixels, "
                "%.2f s, %.2f Mrays/s (a fully covered 1920x1080 frame: %.1f s), mean AO of covered %.4f\n",
                double(distance), sec(t2 - t1), o.spp, double(o.radius_m), (unsigned long long)st.traced_pixels,
                sec(t3 - t2), mrays_per_s, 1920.0 * 1080.0 * o.spp / (mrays_per_s * 1e6),
                covered_sum / double(st.traced_pixels));
  }
}

}  // namespace
}  // namespace tessera
