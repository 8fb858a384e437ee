// The deferred workload: G-buffer encodings against the reference angular errors, the image against a
// brute-force forward render (within the G-buffer's quantisation, bound per encoding), subpass merging
// (same image, transient G-buffer), light volumes with the stencil test (exactly the lit pixels), MSAA
// and the light counts per pixel.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <cstdio>

#include "sim/device.h"
#include "sim/scene.h"
#include "test_support.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/gbuffer.h"
#include "workloads/workload.h"

using namespace tessera;

namespace {

struct Result {
  uint32_t width = 0, height = 0;
  std::vector<glm::vec4> hdr;
  std::vector<PassRecord> passes;
  Counters frame;
  const PassRecord* pass(const std::string& name) const {
    for (const PassRecord& p : passes)
      if (p.name == name) return &p;
    return nullptr;
  }
};

Result render(const Scene& scene, const std::string& workload, const std::map<std::string, std::string>& set,
              const ViewRequest& view) {
  Device dev;
  auto w = make_workload(workload);
  w->configure(resolve_options(*w, set));
  FrameRenderer renderer(*w, make_effects(""));
  renderer.prepare(dev, scene);
  const FrameInput in = make_frame_input(scene, scene.evaluate(0.0f), view, 0, 0.0f);
  FrameOutput out = renderer.render(dev, in);
  Result r;
  r.width = view.width;
  r.height = view.height;
  const Texture& t = dev.texture(out.hdr);
  for (uint32_t y = 0; y < view.height; ++y)
    for (uint32_t x = 0; x < view.width; ++x) r.hdr.push_back(t.load(0, 0, x, y));
  r.passes = dev.passes();
  for (const PassRecord& p : r.passes) r.frame += p.counters;
  return r;
}

struct ImageError {
  double psnr_db = 0.0, max_abs = 0.0, peak = 0.0;
};
// PSNR over RGB with the reference's peak value as the signal range, and the largest absolute error.
ImageError compare(const Result& ref, const Result& test) {
  ImageError e;
  double se = 0.0;
  for (size_t i = 0; i < ref.hdr.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double d = double(test.hdr[i][c]) - double(ref.hdr[i][c]);
      se += d * d;
      e.max_abs = std::max(e.max_abs, std::abs(d));
      e.peak = std::max(e.peak, double(ref.hdr[i][c]));
    }
  const double mse = se / double(ref.hdr.size() * 3);
  e.psnr_db = mse > 0.0 ? 10.0 * std::log10(e.peak * e.peak / mse) : 999.0;
  return e;
}

ViewRequest small_view(int lights) {
  ViewRequest v;
  v.width = 320;
  v.height = 180;
  v.generated_lights = lights;
  return v;
}

// A square floor of side `size` at y = 0 facing +Y, grey dielectric, and one point light above it.
Scene floor_scene(float size, glm::vec3 light_pos, float range) {
  Scene s;
  s.name = "floor";
  Mesh m;
  m.name = "floor";
  Primitive p;
  const float h = size * 0.5f;
  p.positions = {{-h, 0, -h}, {-h, 0, h}, {h, 0, h}, {h, 0, -h}};
  p.normals = {{0, 1, 0}, {0, 1, 0}, {0, 1, 0}, {0, 1, 0}};
  p.uv0 = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};
  p.indices = {0, 1, 2, 0, 2, 3};
  p.material = 0;
  p.bounds_min = {-h, 0, -h};
  p.bounds_max = {h, 0, h};
  m.primitives.push_back(p);
  s.meshes.push_back(m);
  Material mat;
  mat.base_color_factor = glm::vec4(0.5f, 0.5f, 0.5f, 1.0f);
  mat.metallic_factor = 0.0f;
  mat.roughness_factor = 0.5f;
  s.materials.push_back(mat);
  Light l;
  l.type = LightType::Point;
  l.range = range;
  l.intensity = 4.0f;
  s.lights.push_back(l);
  Node floor_node;
  floor_node.mesh = 0;
  Node light_node;
  light_node.light = 0;
  light_node.translation = light_pos;
  s.nodes = {floor_node, light_node};
  s.roots = {0, 1};
  return s;
}

// Camera straight down onto the floor from height `eye_y`.
ViewRequest top_view(float eye_y, uint32_t w, uint32_t h) {
  ViewRequest v;
  v.width = w;
  v.height = h;
  v.eye = glm::vec3(0.0f, eye_y, 0.0f);
  v.target = glm::vec3(0.0f);
  v.up = glm::vec3(0.0f, 0.0f, -1.0f);
  v.fovy_deg = 60.0f;
  v.znear = 0.1f;
  v.zfar = 100.0f;
  return v;
}

}  // namespace

// Round trip of each RT1 encoding through its real format, against the angular errors in
// ../shared/reference/techniques.md (Cigolle et al. 2014): oct 10+10 0.083 / 0.235 deg, xyz RGB10A2
// 0.042 / 0.095, xyz RGBA16F 0.006 / 0.022 (mean / max over 200k directions). Our 200k directions are a
// Fibonacci sphere, not the paper's random set; measured here: 0.0836 / 0.2350, 0.0423 / 0.0954,
// 0.0061 / 0.0222.
TEST(GBufferEncoding, AngularErrorMatchesTheReferenceTable) {
  struct Case {
    NormalEncoding e;
    double mean_deg, max_deg;
  } cases[] = {{NormalEncoding::OctRgb10a2, 0.083, 0.235},
               {NormalEncoding::XyzRgb10a2, 0.042, 0.095},
               {NormalEncoding::XyzRgba16f, 0.006, 0.022}};
  const int n = 200000;
  for (const Case& c : cases) {
    double sum = 0.0, worst = 0.0;
    uint8_t bytes[16];
    for (int i = 0; i < n; ++i) {
      const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - z * z), phi = 2.39996322972865332 * i;
      const glm::vec3 dir(float(r * std::cos(phi)), float(r * std::sin(phi)), float(z));
      const glm::vec3 nrm = glm::normalize(dir);
      glm::vec4 t;
      switch (c.e) {
        case NormalEncoding::XyzRgb10a2: t = encode_rt1<NormalEncoding::XyzRgb10a2>(nrm, 0.5f); break;
        case NormalEncoding::OctRgb10a2: t = encode_rt1<NormalEncoding::OctRgb10a2>(nrm, 0.5f); break;
        default: t = encode_rt1<NormalEncoding::XyzRgba16f>(nrm, 0.5f); break;
      }
      const Format f = rt1_format(c.e);
      encode_color(f, t, bytes);
      const glm::vec4 back = decode_color(f, bytes);
      glm::vec3 out;
      float rough;
      switch (c.e) {
        case NormalEncoding::XyzRgb10a2: decode_rt1<NormalEncoding::XyzRgb10a2>(back, out, rough); break;
        case NormalEncoding::OctRgb10a2: decode_rt1<NormalEncoding::OctRgb10a2>(back, out, rough); break;
        default: decode_rt1<NormalEncoding::XyzRgba16f>(back, out, rough); break;
      }
      // atan2 of |cross| and dot in double: acos of a float dot would add ~0.02 deg of its own error.
      const glm::dvec3 a = glm::normalize(glm::dvec3(out)), b = glm::normalize(glm::dvec3(nrm));
      const double deg = std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b)) * 180.0 / 3.14159265358979;
      sum += deg;
      worst = std::max(worst, deg);
    }
    const double mean = sum / n;
    std::printf("%s: mean %.4f max %.4f deg\n", kEncodingNames[int(c.e)], mean, worst);
    // The table prints three decimals: maxima may exceed it by half a unit of the last digit; means
    // come from a different set of directions, so within 5%.
    EXPECT_LE(worst, c.max_deg + 0.0005) << kEncodingNames[int(c.e)];
    EXPECT_NEAR(mean, c.mean_deg, c.mean_deg * 0.05) << kEncodingNames[int(c.e)];
  }
}

TEST(GBufferEncoding, OctahedralFoldKeepsTheAxesAndTheLowerHemisphere) {
  for (glm::vec3 n : {glm::vec3(0, 0, 1), glm::vec3(0, 0, -1), glm::vec3(1, 0, 0), glm::vec3(0, -1, 0),
                      glm::normalize(glm::vec3(-1, -1, -1)), glm::normalize(glm::vec3(0.3f, -0.2f, -0.9f))}) {
    const glm::vec3 back = oct_decode(oct_encode(n));
    EXPECT_NEAR(glm::dot(back, n), 1.0f, 1e-6f) << n.x << "," << n.y << "," << n.z;
  }
}

namespace {

// The brute-force reference: forward with every light per fragment (`lights=all` where the forward
// workload has it; its per-draw range culling cannot change the image either).
std::map<std::string, std::string> brute_force(std::map<std::string, std::string> set = {}) {
  auto w = make_workload("forward");
  for (const OptionSpec& o : w->options())
    if (o.key == "lights") set["lights"] = "all";
  return set;
}

struct OracleCase {
  std::string scene;  // "default" or a path under the scenes folder
  std::string normals;
  std::string lighting;
  double min_psnr_db;
};

Scene load_case_scene(const std::string& name) {
  return name == "default" ? make_default_scene() : load_gltf(test::scene_path(name));
}

}  // namespace

// Deferred against brute-force forward with the same 24 generated lights (plus the scene's own). The
// error is the G-buffer's quantisation: albedo in 8-bit sRGB, metallic 8-bit, emissive and AO 8-bit, the
// normal per encoding, roughness 2 bits (xyz-rgb10a2) or 10 bits (oct) or half (rgba16f), and position
// from depth (D32F; D24S8 with volumes, whose half-float additive blending per light adds rounding).
// PSNR uses the reference's peak (emissive panels make it 25.6 on the default scene).
// The bound is stated where the quantisation acts, per channel, in closed form: each compact channel
// within half its step (GBufferEncoding.CompactChannelsRoundTripWithinHalfAStep, the normals' angular
// table), and nothing else lost on the way through the G-buffer (gbuffer=float32 without lights equals
// forward bit for bit, DeferredOracle.Float32GBufferWithoutLightsEqualsForwardBitForBit). An image-level
// PSNR bound cannot follow from those steps alone: the lit image's sensitivity to a normal or roughness
// step is GGX's, which grows as 1/roughness^2 at a highlight (and a 2-bit roughness step is 1/6), so it
// depends on each pixel's material and lights. The floors below are therefore regression guards, not
// bounds: the values measured on 2026-12-13 (default 90.8 / 83.9 / 66.8 / 84.0 dB for rgba16f / oct /
// xyz10 / volumes, DamagedHelmet 78.3 / 78.2 / 64.7 / 78.2, MetalRoughSpheres 93.7 / 90.5 / 60.8 / 90.5,
// AlphaBlendModeTest oct 84.6) less 3 dB for last-bit differences between compilers. The order is the
// physics: the 2-bit roughness of xyz-rgb10a2 costs 13-30 dB; octahedral 10+10 and half xyz are close.
namespace {
// Runs the cases of one scene against brute-force forward; the scene must exist (callers skip otherwise).
void expect_oracle_cases(const std::string& scene_name, const std::vector<OracleCase>& cases) {
  const Scene scene = load_case_scene(scene_name);
  const ViewRequest view = small_view(24);
  const Result ref = render(scene, "forward", brute_force(), view);
  std::map<std::string, double> psnr;
  for (const OracleCase& c : cases) {
    const Result d = render(scene, "deferred", {{"normals", c.normals}, {"lighting", c.lighting}}, view);
    const ImageError e = compare(ref, d);
    std::printf("%s %s %s: PSNR %.2f dB, max abs error %.5f (peak %.3f)\n", scene_name.c_str(), c.normals.c_str(),
                c.lighting.c_str(), e.psnr_db, e.max_abs, e.peak);
    EXPECT_GE(e.psnr_db, c.min_psnr_db) << scene_name << " " << c.normals << " " << c.lighting;
    if (c.lighting == "fullscreen") psnr[c.normals] = e.psnr_db;
  }
  if (psnr.count("xyz-rgb10a2") && psnr.count("oct-rgb10a2")) {
    EXPECT_GT(psnr["oct-rgb10a2"] - psnr["xyz-rgb10a2"], 5.0) << scene_name << ": 2-bit roughness should cost the most";
  }
}
const char* const kHelmet = "DamagedHelmet/glTF-Binary/DamagedHelmet.glb";
const char* const kSpheres = "MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb";
const char* const kAlphaBlend = "AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb";
}  // namespace

TEST(DeferredOracle, MatchesBruteForceForwardWithinTheGBufferQuantisation) {
  expect_oracle_cases("default", {{"default", "xyz-rgba16f", "fullscreen", 87},
                                  {"default", "oct-rgb10a2", "fullscreen", 80},
                                  {"default", "xyz-rgb10a2", "fullscreen", 63},
                                  {"default", "oct-rgb10a2", "volumes", 80}});
}

// The same on the third-party scenes, one test each so a missing scene shows as a skip.
TEST(DeferredOracle, DamagedHelmetWithinTheGBufferQuantisation) {
  TESSERA_REQUIRE_SCENE(test::scene_path(kHelmet));
  expect_oracle_cases(kHelmet, {{kHelmet, "xyz-rgba16f", "fullscreen", 75},
                                {kHelmet, "oct-rgb10a2", "fullscreen", 75},
                                {kHelmet, "xyz-rgb10a2", "fullscreen", 61},
                                {kHelmet, "oct-rgb10a2", "volumes", 75}});
}

TEST(DeferredOracle, MetalRoughSpheresWithinTheGBufferQuantisation) {
  TESSERA_REQUIRE_SCENE(test::scene_path(kSpheres));
  expect_oracle_cases(kSpheres, {{kSpheres, "xyz-rgba16f", "fullscreen", 90},
                                 {kSpheres, "oct-rgb10a2", "fullscreen", 87},
                                 {kSpheres, "xyz-rgb10a2", "fullscreen", 57},
                                 {kSpheres, "oct-rgb10a2", "volumes", 87}});
}

TEST(DeferredOracle, AlphaBlendModeTestWithinTheGBufferQuantisation) {
  TESSERA_REQUIRE_SCENE(test::scene_path(kAlphaBlend));
  expect_oracle_cases(kAlphaBlend, {{kAlphaBlend, "oct-rgb10a2", "fullscreen", 81}});
}

// The compact G-buffer's error, taken apart. With every target RGBA32F (gbuffer=float32) nothing is
// quantised on the way through the G-buffer, so without lights (ambient x albedo x AO + emissive, which
// read RT0 and RT2 and classify background by depth) deferred equals brute-force forward bit for bit.
// The light loop adds the position reconstructed from depth instead of the interpolated one (the view and
// light vectors move by the depth's rounding, which a highlight or a falloff amplifies); the compact
// encodings add each channel's rounding, within half its step (GBufferEncoding.CompactChannelsRound-
// TripWithinHalfAStep and the normals' angular table).
namespace {
void expect_float32_gbuffer_exact_without_lights(const std::string& scene_name) {
  Scene scene = load_case_scene(scene_name);
  for (Light& l : scene.lights) l.intensity = 0.0f;
  // A scene without lights would get the default directional light: give it one that is dark instead.
  if (scene.lights.empty()) {
    Light dark;
    dark.type = LightType::Directional;
    dark.intensity = 0.0f;
    scene.lights.push_back(dark);
    Node n;
    n.light = 0;
    scene.nodes.push_back(n);
    scene.roots.push_back(int(scene.nodes.size() - 1));
  }
  ViewRequest view = small_view(0);
  view.width = 160;
  view.height = 90;
  const Result ref = render(scene, "forward", brute_force(), view);
  for (const char* n : {"xyz-rgb10a2", "oct-rgb10a2", "xyz-rgba16f"}) {
    const Result d = render(scene, "deferred", {{"normals", n}, {"gbuffer", "float32"}}, view);
    ASSERT_EQ(ref.hdr.size(), d.hdr.size());
    size_t differ = 0, lit = 0;
    for (size_t i = 0; i < ref.hdr.size(); ++i) {
      differ += glm::vec3(ref.hdr[i]) != glm::vec3(d.hdr[i]);
      lit += glm::vec3(ref.hdr[i]) != glm::vec3(0.0f);
    }
    EXPECT_EQ(differ, 0u) << scene_name << " " << n;
    EXPECT_GT(lit, 500u) << scene_name << ": the view must show the scene";
  }
}
}  // namespace

TEST(DeferredOracle, Float32GBufferWithoutLightsEqualsForwardBitForBit) {
  expect_float32_gbuffer_exact_without_lights("default");
  for (const char* name : {kHelmet, kSpheres, kAlphaBlend}) {
    if (!std::filesystem::exists(test::scene_path(name))) GTEST_SKIP() << "scene not found: " << test::scene_path(name);
    expect_float32_gbuffer_exact_without_lights(name);
  }
}

// The compact channels through their real formats, against half a step of each (closed forms):
// RGBA8_SRGB albedo and emissive within 0.5/255 in sRGB space (the format stores the sRGB code), metallic
// and AO (linear alpha) within 0.5/255, roughness within 1/6 in the 2-bit alpha of xyz-rgb10a2 (levels
// 0, 1/3, 2/3, 1), 0.5/1023 in oct-rgb10a2's 10-bit blue, and a half's rounding (2^-11 relative, 2^-25
// absolute below 2^-14) in xyz-rgba16f.
TEST(GBufferEncoding, CompactChannelsRoundTripWithinHalfAStep) {
  auto to_srgb = [](double v) { return v <= 0.0031308 ? v * 12.92 : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055; };
  uint8_t bytes[16];
  const int n = 4097;
  double worst_srgb = 0.0, worst_alpha = 0.0, worst_r[3] = {0, 0, 0};
  for (int i = 0; i < n; ++i) {
    const float v = float(i) / float(n - 1);
    encode_color(Format::RGBA8_SRGB, glm::vec4(v, v * v, std::sqrt(v), v), bytes);
    const glm::vec4 back = decode_color(Format::RGBA8_SRGB, bytes);
    for (int c = 0; c < 3; ++c) {
      const double in = c == 0 ? v : c == 1 ? double(v) * v : std::sqrt(double(v));
      worst_srgb = std::max(worst_srgb, std::abs(to_srgb(back[c]) - to_srgb(in)));
    }
    worst_alpha = std::max(worst_alpha, std::abs(double(back.a) - v));
    const glm::vec3 nrm = glm::normalize(glm::vec3(0.3f, -0.5f, 0.8f));
    for (NormalEncoding e : {NormalEncoding::XyzRgb10a2, NormalEncoding::OctRgb10a2, NormalEncoding::XyzRgba16f}) {
      glm::vec4 t;
      switch (e) {
        case NormalEncoding::XyzRgb10a2: t = encode_rt1<NormalEncoding::XyzRgb10a2>(nrm, v); break;
        case NormalEncoding::OctRgb10a2: t = encode_rt1<NormalEncoding::OctRgb10a2>(nrm, v); break;
        default: t = encode_rt1<NormalEncoding::XyzRgba16f>(nrm, v); break;
      }
      encode_color(rt1_format(e), t, bytes);
      const glm::vec4 b = decode_color(rt1_format(e), bytes);
      glm::vec3 out;
      float rough = 0.0f;
      switch (e) {
        case NormalEncoding::XyzRgb10a2: decode_rt1<NormalEncoding::XyzRgb10a2>(b, out, rough); break;
        case NormalEncoding::OctRgb10a2: decode_rt1<NormalEncoding::OctRgb10a2>(b, out, rough); break;
        default: decode_rt1<NormalEncoding::XyzRgba16f>(b, out, rough); break;
      }
      const double err = std::abs(double(rough) - v);
      const double allowed = e == NormalEncoding::XyzRgb10a2 ? 1.0 / 6.0
                             : e == NormalEncoding::OctRgb10a2 ? 0.5 / 1023.0
                                                               : std::max(std::ldexp(double(v), -11), std::ldexp(1.0, -25));
      worst_r[int(e)] = std::max(worst_r[int(e)], err / allowed);
    }
  }
  const double eps = 1e-6;  // float arithmetic of the conversions
  std::printf("sRGB %.3g of 0.5/255, alpha %.3g of 0.5/255, roughness %.3f / %.3f / %.3f of half a step\n",
              worst_srgb / (0.5 / 255), worst_alpha / (0.5 / 255), worst_r[0], worst_r[1], worst_r[2]);
  EXPECT_LE(worst_srgb, 0.5 / 255 + eps);
  EXPECT_LE(worst_alpha, 0.5 / 255 + eps);
  for (double w : worst_r) EXPECT_LE(w, 1.0 + 1e-4);
  // The steps are reached (the bounds are tight, not loose): the 2-bit alpha's worst error is its half step.
  EXPECT_GT(worst_r[int(NormalEncoding::XyzRgb10a2)], 0.99);
}

namespace {

struct ClosedForm {
  uint64_t inside = 0, ambiguous = 0;  // pixels whose floor point is surely lit / within 1e-4 of the edge
};
// Independent count of the floor pixels a light reaches: ray through each pixel centre onto y = 0, then
// the light's range (and cone) in double precision.
ClosedForm lit_pixels(const ViewRequest& v, glm::dvec3 light, double range, bool spot, double cos_outer) {
  ClosedForm c;
  const double t = std::tan(double(*v.fovy_deg) * 3.14159265358979 / 360.0), aspect = double(v.width) / v.height;
  for (uint32_t y = 0; y < v.height; ++y)
    for (uint32_t x = 0; x < v.width; ++x) {
      const double nx = (x + 0.5) / v.width * 2.0 - 1.0, ny = 1.0 - (y + 0.5) / v.height * 2.0;
      // Looking down -Y with up = -Z: screen right is +X, screen up is -Z.
      const glm::dvec3 dir(nx * t * aspect, -1.0, -ny * t);
      const glm::dvec3 p = glm::dvec3(*v.eye) + dir * (double(v.eye->y) / 1.0);
      const glm::dvec3 lv = light - p;
      const double d = glm::length(lv);
      double margin = std::abs(d - range) / range;
      bool in = d < range;
      if (spot) {
        const double cd = glm::dot(glm::dvec3(0, -1, 0), -lv / d);
        margin = std::min(margin, std::abs(cd - cos_outer));
        in = in && cd > cos_outer;
      }
      if (margin < 1e-4) ++c.ambiguous;
      else if (in) ++c.inside;
    }
  return c;
}

}  // namespace

// Light volumes with the stencil test shade exactly the pixels whose surface the light reaches (and
// full-screen lighting finds the same ones): counted against the closed form above, for a point light
// (sphere volume) and a spot (cone volume), with the camera outside and inside the volume.
TEST(DeferredVolumes, StencilMarksExactlyTheLitPixels) {
  struct Case {
    glm::vec3 pos;
    float range;
    bool spot;
    float eye_y;
  } cases[] = {{{0.3f, 1.0f, -0.2f}, 1.5f, false, 3.0f},   // camera outside the sphere
               {{0.2f, 1.2f, 0.1f}, 2.5f, false, 2.0f},    // camera inside it
               {{-0.4f, 1.0f, 0.3f}, 2.0f, true, 3.0f}};   // cone
  for (const Case& c : cases) {
    Scene s = floor_scene(40.0f, c.pos, c.range);
    if (c.spot) {
      s.lights[0].type = LightType::Spot;
      s.lights[0].inner_cone_rad = 0.3f;
      s.lights[0].outer_cone_rad = 0.5f;
      s.nodes[1].rotation = glm::angleAxis(-1.5707963f, glm::vec3(1, 0, 0));  // -Z (spot axis) to -Y
    }
    const ViewRequest v = top_view(c.eye_y, 160, 90);
    const ClosedForm cf = lit_pixels(v, glm::dvec3(c.pos), c.range, c.spot, std::cos(0.5));
    ASSERT_GT(cf.inside, 100u);
    for (const char* lighting : {"volumes", "fullscreen"}) {
      const Result r = render(s, "deferred", {{"lighting", lighting}}, v);
      const PassRecord* p = r.pass("lighting");
      ASSERT_TRUE(p);
      const uint64_t useful = p->counters.lights_evaluated - p->counters.lights_zero_contribution;
      EXPECT_GE(useful, cf.inside) << lighting << " range " << c.range;
      EXPECT_LE(useful, cf.inside + cf.ambiguous) << lighting << " range " << c.range;
      EXPECT_EQ(p->counters.lit_fragments, uint64_t(v.width) * v.height) << "the floor fills the view";
      if (std::string(lighting) == "volumes") {
        EXPECT_EQ(p->counters.light_volume_fragments, p->counters.lights_evaluated);
        EXPECT_GE(p->counters.light_volume_fragments, useful);  // the volume mesh contains the range
        if (!c.spot) {
          // ... and not much more: the icosphere's vertices lie within 1.1 x the range.
          const ClosedForm outer = lit_pixels(v, glm::dvec3(c.pos), c.range * 1.1, false, 0.0);
          EXPECT_LE(p->counters.light_volume_fragments, outer.inside + outer.ambiguous);
        }
      } else {
        EXPECT_EQ(p->counters.lights_evaluated, p->counters.lit_fragments);  // one light, every pixel
      }
    }
  }
}

// Subpass merging changes where the G-buffer lives, not what is computed: bit-identical images, and the
// G-buffer and depth are transient (never stored) in the one render pass.
TEST(DeferredMerge, SubpassMergeGivesTheSameImageWithATransientGBuffer) {
  const Scene scene = make_default_scene();
  const ViewRequest view = small_view(16);
  for (const char* lighting : {"fullscreen", "volumes"}) {
    const Result a = render(scene, "deferred", {{"lighting", lighting}}, view);
    const Result b = render(scene, "deferred", {{"lighting", lighting}, {"merge", "subpass"}}, view);
    ASSERT_EQ(a.hdr.size(), b.hdr.size());
    size_t differ = 0;
    for (size_t i = 0; i < a.hdr.size(); ++i) differ += a.hdr[i] != b.hdr[i];
    EXPECT_EQ(differ, 0u) << lighting;
    const PassRecord* merged = b.pass("deferred");
    ASSERT_TRUE(merged);
    EXPECT_EQ(b.pass("gbuffer"), nullptr);
    int transient = 0;
    for (const AttachmentDesc& att : merged->attachments) {
      if (att.name.rfind("gbuffer.", 0) == 0 || att.name == "depth") {
        EXPECT_TRUE(att.transient) << att.name;
        EXPECT_EQ(att.store, StoreOp::DontCare) << att.name;
        ++transient;
      }
    }
    EXPECT_EQ(transient, 4);
    EXPECT_EQ(a.frame.lights_evaluated, b.frame.lights_evaluated);
  }
}

// Full-screen lighting evaluates every light at every lit pixel: the mean is the light count exactly
// (the seed's O(pixels x lights)); volumes evaluate far fewer.
TEST(DeferredCounts, LightsPerPixelShowTheCostOfEachVariant) {
  const Scene scene = make_default_scene();
  const ViewRequest view = small_view(64);
  const Result f = render(scene, "deferred", {}, view);
  const PassRecord* fl = f.pass("lighting");
  ASSERT_TRUE(fl);
  ASSERT_GT(fl->counters.lit_fragments, 0u);
  // The light count from the scene, not from the counters under test: its own lights at t = 0 plus the
  // 64 generated ones.
  const uint64_t lights = scene.evaluate(0.0f).lights.size() + 64;
  EXPECT_EQ(fl->counters.lights_evaluated, fl->counters.lit_fragments * lights);
  EXPECT_EQ(fl->counters.lights_per_pixel_max, lights);
  const Result v = render(scene, "deferred", {{"lighting", "volumes"}}, view);
  const PassRecord* vl = v.pass("lighting");
  ASSERT_TRUE(vl);
  EXPECT_EQ(vl->counters.lit_fragments, fl->counters.lit_fragments);  // the same lit pixels
  EXPECT_LT(vl->counters.lights_evaluated, fl->counters.lights_evaluated / 4);
  // Both find the same contributing (pixel, light) pairs up to D24S8 vs D32F depth at range edges.
  const double useful_f = double(fl->counters.lights_evaluated - fl->counters.lights_zero_contribution);
  const double useful_v = double(vl->counters.lights_evaluated - vl->counters.lights_zero_contribution);
  EXPECT_NEAR(useful_v / useful_f, 1.0, 0.002);
}

// MSAA: per-sample G-buffer; full-screen lighting shades every sample, so on a fully covered view it
// evaluates exactly samples x the lights of the single-sampled frame.
TEST(DeferredMsaa, FullScreenLightingShadesEverySample) {
  const Scene s = floor_scene(40.0f, {0.3f, 1.0f, -0.2f}, 1.5f);
  const ViewRequest v = top_view(3.0f, 160, 90);
  const Result one = render(s, "deferred", {}, v);
  const Result four = render(s, "deferred", {{"msaa", "4"}}, v);
  const PassRecord* g = four.pass("gbuffer");
  ASSERT_TRUE(g);
  for (const auto& info : g->attachment_info) EXPECT_EQ(info.samples, 4u);
  EXPECT_EQ(four.pass("lighting")->counters.lights_evaluated, 4 * one.pass("lighting")->counters.lights_evaluated);
  // The flat floor is the same at every sample: the resolved image equals the single-sampled one up to
  // the sample positions' depth (reconstructed at the pixel centre) and half-float rounding.
  const ImageError e = compare(one, four);
  EXPECT_GE(e.psnr_db, 60.0);
}

// MSAA deferred against MSAA brute-force forward: away from edges both shade the same surface; at edges
// forward shades once per pixel (at the centre, replicated to the covered samples) and deferred once
// per sample (from that sample's G-buffer data), so edge pixels differ by more than the quantisation.
// Floors: measured 2026-12-13 (default 55.3 dB, max error 4.4 at emissive panel edges; DamagedHelmet
// 68.9 dB) less 3 dB, as above.
namespace {
void expect_msaa_oracle(const std::string& scene_name, double min_psnr_db) {
  const Scene scene = load_case_scene(scene_name);
  const ViewRequest view = small_view(24);
  auto ref_set = brute_force();
  ref_set["msaa"] = "4";
  const Result ref = render(scene, "forward", ref_set, view);
  const Result d = render(scene, "deferred", {{"msaa", "4"}}, view);
  const ImageError e = compare(ref, d);
  std::printf("%s msaa=4: PSNR %.2f dB, max abs error %.5f (peak %.3f)\n", scene_name.c_str(), e.psnr_db, e.max_abs, e.peak);
  EXPECT_GE(e.psnr_db, min_psnr_db) << scene_name;
}
}  // namespace

TEST(DeferredOracle, MsaaMatchesBruteForceForwardMsaa) { expect_msaa_oracle("default", 52); }

TEST(DeferredOracle, MsaaMatchesBruteForceForwardMsaaOnDamagedHelmet) {
  TESSERA_REQUIRE_SCENE(test::scene_path(kHelmet));
  expect_msaa_oracle(kHelmet, 65);
}
