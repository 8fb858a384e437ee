// The post chain (workloads/post/): tone-map check values (techniques.md), input guards, the sanitising
// pass, bloom, auto-exposure, grade (.cube LUTs), depth of field and motion blur against closed forms,
// run in process on small images through the `tessera post` frame (ImageInputWorkload), and the CLI.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <fstream>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include "analysis/image_io.h"
#include "sim/common.h"
#include "sim/device.h"
#include "test_support.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/post.h"
#include "workloads/post/cube_lut.h"
#include "workloads/post/image_input.h"
#include "workloads/post/post_common.h"

namespace tessera {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

// ---------------------------------------------------------------------------------------------
// Tone-map operators: the check values of techniques.md (grey input, an independent implementation).

TEST(ToneMap, CheckValuesOfEveryOperator) {
  struct Row {
    float x, reinhard, narkowicz, narkowicz06, hill_scaled, hable, agx, neutral;
  };
  const Row rows[] = {{0.18f, 0.15254f, 0.26690f, 0.14012f, 0.21311f, 0.12834f, 0.21452f, 0.14000f},
                      {1.0f, 0.5f, 0.80380f, 0.67329f, 0.76340f, 0.49292f, 0.59020f, 0.86909f},
                      {4.0f, 0.8f, 0.97342f, 0.93421f, 0.95224f, 0.91803f, 0.86100f, 0.98326f}};
  const float tol = 1e-4f;
  for (const Row& r : rows) {
    const glm::vec3 g(r.x);
    SCOPED_TRACE(r.x);
    EXPECT_NEAR(tone_map(ToneOperator::Reinhard, g).g, r.reinhard, tol);
    EXPECT_NEAR(tone_map(ToneOperator::AcesNarkowicz, g).g, r.narkowicz, tol);
    EXPECT_NEAR(tone_map(ToneOperator::AcesNarkowicz, g * 0.6f).g, r.narkowicz06, tol);
    // aces-hill keeps three.js's x / 0.6 (the default image does not change).
    const glm::vec3 hill = tone_map(ToneOperator::AcesHill, g);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(hill[c], r.hill_scaled, tol);
    EXPECT_NEAR(tone_map(ToneOperator::Uncharted2, g).g, r.hable, tol);
    const glm::vec3 agx = tone_map(ToneOperator::Agx, g);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(agx[c], r.agx, tol) << "AgX channel " << c;
    const glm::vec3 neutral = tone_map(ToneOperator::PbrNeutral, g);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(neutral[c], r.neutral, tol);
  }
  // The Hill row without the 1/0.6 scaling (the published fit): 0.6 x in, same as the table's "Hill".
  EXPECT_NEAR(tone_map(ToneOperator::AcesHill, glm::vec3(0.18f * 0.6f)).g, 0.10559f, 1e-4f);
  EXPECT_NEAR(tone_map(ToneOperator::AcesHill, glm::vec3(0.6f)).g, 0.61912f, 1e-4f);
  EXPECT_NEAR(tone_map(ToneOperator::AcesHill, glm::vec3(2.4f)).g, 0.90901f, 1e-4f);
  // Hable's white point maps to 1: U2(2 W / 2) / U2(W).
  EXPECT_NEAR(tone_map(ToneOperator::Uncharted2, glm::vec3(5.6f)).g, 1.0f, 1e-6f);
}

TEST(ToneMap, ReinhardExtendedWhitePointAndClamp) {
  // L (1 + L / Lw^2) / (1 + L): 1 at L = Lw, above it exceeds 1 (x = 16, Lw = 4 -> 1.882) and is clamped.
  EXPECT_NEAR(tone_reinhard_extended(1.0f, 4.0f), 1.0f * (1.0f + 1.0f / 16.0f) / 2.0f, 1e-6f);
  EXPECT_NEAR(tone_reinhard_extended(4.0f, 4.0f), 1.0f, 1e-6f);
  EXPECT_EQ(tone_reinhard_extended(16.0f, 4.0f), 1.0f);
  EXPECT_NEAR(tone_reinhard_extended(2.0f, 2.0f), 1.0f, 1e-6f);
}

TEST(ToneMap, EveryOperatorGuardsNegativeNanAndInf) {
  const float nan = std::nanf(""), inf = INFINITY;
  for (size_t i = 0; i < tone_operator_names().size(); ++i) {
    const ToneOperator op = ToneOperator(i);
    SCOPED_TRACE(tone_operator_names()[i]);
    // Hable's denominator vanishes at -0.1247 and -3.209, Reinhard's at -1: all must be guarded.
    for (float x : {nan, -inf, -3.209f, -1.0f, -0.1247f, -0.0f}) {
      const glm::vec3 m = tone_map(op, glm::vec3(x));
      for (int c = 0; c < 3; ++c) {
        EXPECT_TRUE(std::isfinite(m[c])) << x;
        EXPECT_LE(m[c], 1e-3f) << x;  // treated as black
        EXPECT_GE(m[c], 0.0f) << x;
      }
    }
    for (float x : {inf, FLT_MAX, 65504.0f}) {
      // White on the display: 255 after the sRGB encode (AgX's own white is 0.997 linear).
      const glm::vec3 m = tone_map(op, glm::vec3(x));
      for (int c = 0; c < 3; ++c) EXPECT_GE(srgb_encode(m[c]) * 255.0f, 254.5f) << x << ": overflow ends white";
    }
    // A negative channel next to positive ones (out-of-gamut colour) stays finite and in range.
    const glm::vec3 m = tone_map(op, glm::vec3(-5.0f, 2.0f, nan));
    for (int c = 0; c < 3; ++c) EXPECT_TRUE(m[c] >= 0.0f && m[c] <= 1.0f);
  }
}

TEST(ToneMap, UnknownOperatorIsBadInput) { EXPECT_THROW(parse_tone_operator("filmic"), InputError); }

// ---------------------------------------------------------------------------------------------
// .cube files

std::string identity_cube(int n, const std::string& extra = "") {
  std::string s = "# identity\nTITLE \"id\"\nLUT_3D_SIZE " + std::to_string(n) + "\n" + extra;
  for (int b = 0; b < n; ++b)
    for (int g = 0; g < n; ++g)
      for (int r = 0; r < n; ++r)
        s += std::to_string(float(r) / float(n - 1)) + " " + std::to_string(float(g) / float(n - 1)) + " " +
             std::to_string(float(b) / float(n - 1)) + "\n";
  return s;
}

TEST(CubeLut, ParsesSizeDomainAndRedFastestOrder) {
  const CubeLut l = parse_cube_lut(identity_cube(3, "DOMAIN_MIN 0 0 0\nDOMAIN_MAX 2 2 2\n"), "t.cube");
  EXPECT_EQ(l.title, "id");
  EXPECT_EQ(l.size, 3u);
  EXPECT_EQ(l.domain_max, glm::vec3(2.0f));
  ASSERT_EQ(l.table.size(), 27u);
  EXPECT_EQ(l.table[1], glm::vec3(0.5f, 0.0f, 0.0f));  // index r + 3 (g + 3 b)
  EXPECT_EQ(l.table[3], glm::vec3(0.0f, 0.5f, 0.0f));
  EXPECT_EQ(l.table[9], glm::vec3(0.0f, 0.0f, 0.5f));
}

TEST(CubeLut, MalformedFilesNameTheLine) {
  auto message = [](const std::string& text) {
    try {
      parse_cube_lut(text, "bad.cube");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("LUT_3D_SIZE 2\n0 0 0\n1 0 x\n"), "bad.cube:3: table line: 'x' is not a finite number");
  EXPECT_NE(message("LUT_3D_SIZE 2\n0 0 0\n").find("bad.cube:2: 1 table lines, LUT_3D_SIZE 2 needs 8"), std::string::npos);
  EXPECT_EQ(message("0 0 0\n"), "bad.cube:1: table data before LUT_3D_SIZE");
  EXPECT_EQ(message("LUT_3D_SIZE 1\n"), "bad.cube:1: LUT_3D_SIZE must be an integer 2..256");
  EXPECT_NE(message("LUT_1D_SIZE 16\n").find("bad.cube:1: 1D LUTs are not supported"), std::string::npos);
  EXPECT_EQ(message("\nFOO 1\n"), "bad.cube:2: unknown keyword 'FOO'");
  EXPECT_EQ(message("LUT_3D_SIZE 2\n0 0 0 0\n"), "bad.cube:2: table line: unexpected '0' after 3 numbers");
  EXPECT_NE(message(identity_cube(2, "DOMAIN_MIN 1 1 1\n")).find("DOMAIN_MAX must exceed DOMAIN_MIN"), std::string::npos);
  EXPECT_EQ(message(identity_cube(2) + "0 0 0\n"), "bad.cube:12: more than LUT_3D_SIZE^3 table lines");
}

// ---------------------------------------------------------------------------------------------
// In-process post chain on small images.

PostImage make_image(uint32_t w, uint32_t h, std::function<glm::vec4(uint32_t, uint32_t)> colour,
                     std::function<float(uint32_t, uint32_t)> z = nullptr) {
  PostImage img;
  img.path = "test.exr";
  img.width = w;
  img.height = h;
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) {
      img.rgba.push_back(colour(x, y));
      if (z) img.z.push_back(z(x, y));
    }
  return img;
}

// A probe effect for tests: reads the names in g_probe and copies them to the host when its pass runs.
std::vector<std::string> g_probe;
std::map<std::string, std::vector<glm::vec4>> g_probe_textures;
std::map<std::string, std::vector<uint8_t>> g_probe_buffers;

class Probe final : public Effect {
 public:
  std::string name() const override { return "test-probe"; }
  std::string description() const override { return "test probe"; }
  Stage stage() const override { return Stage::Grade; }
  std::vector<std::string> reads() const override { return g_probe; }
  std::vector<std::string> writes() const override { return {}; }
  void build(FrameBuild& f) override {
    struct Data {
      std::vector<std::pair<std::string, RenderGraph::Handle>> h;
    };
    std::vector<std::pair<std::string, RenderGraph::Handle>> hs;
    for (const auto& n : g_probe) hs.push_back({n, f.board.get(n)});
    f.graph.add_pass<Data>(
        "test_probe", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& d) {
          d.h = hs;
          for (const auto& [n, h] : hs) b.read(h);
          b.side_effect();
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          for (const auto& [n, h] : d.h) {
            const ResourceId id = ctx(h);
            if (!dev.is_texture(id)) {
              g_probe_buffers[n] = dev.buffer(id).bytes;
              continue;
            }
            const Texture& t = dev.texture(id);
            std::vector<glm::vec4> px;
            for (uint32_t y = 0; y < t.height(); ++y)
              for (uint32_t x = 0; x < t.width(); ++x) px.push_back(t.load(0, 0, x, y));
            g_probe_textures[n] = px;
          }
        });
  }
};
const bool probe_registered = (register_effect("test-probe", [] { return std::make_unique<Probe>(); }), true);

struct PostResult {
  uint32_t width = 0, height = 0;
  std::vector<glm::vec4> hdr;      // frame.exr: the colour the tone map read
  std::vector<glm::u8vec4> display;
  std::vector<PassRecord> passes;  // of the last frame
  std::vector<std::string> order;
  const PassRecord* pass(const std::string& name) const {
    for (const auto& p : passes)
      if (p.name == name) return &p;
    return nullptr;
  }
  glm::vec4 at(uint32_t x, uint32_t y) const { return hdr[size_t(y) * width + x]; }
};

// Runs `frames` frames of the post chain on `img`; `next` (optional) changes the image after each frame;
// `view_of(frame)` (optional) sets the camera's view matrix.
PostResult run_post(PostImage img, const std::string& effects, std::map<std::string, std::string> sets = {}, int frames = 1,
                    std::function<PostImage(int)> next = nullptr, std::function<glm::mat4(int)> view_of = nullptr) {
  std::vector<std::unique_ptr<Effect>> fx = make_effects(effects);
  const FrameInput first = post_frame_input(img, 60.0f);
  ImageInputWorkload workload(std::move(img));
  const FrameOptions options = resolve_frame_options(workload, fx, sets);
  for (auto& e : fx) e->configure(options.effects.at(e->name()));
  Device dev;
  FrameRenderer frame(workload, std::move(fx));
  Scene scene;
  frame.prepare(dev, scene);
  PostResult r;
  for (int f = 0; f < frames; ++f) {
    if (f > 0 && next) workload.replace_image(next(f));
    FrameInput in = first;
    in.frame = f;
    in.time_s = float(f) / 30.0f;
    if (view_of) in.view = view_of(f);
    dev.clear_passes();
    const FrameOutput out = frame.render(dev, in);
    const Texture& hdr = dev.texture(out.hdr);
    const Texture& disp = dev.texture(out.display);
    r.width = hdr.width();
    r.height = hdr.height();
    r.hdr.clear();
    r.display.clear();
    for (uint32_t y = 0; y < r.height; ++y)
      for (uint32_t x = 0; x < r.width; ++x) {
        r.hdr.push_back(hdr.load(0, 0, x, y));
        // The stored bytes (sRGB-encoded for RGBA8_SRGB), not the decoded value load() returns.
        const uint8_t* b = disp.data(disp.offset(0, 0, x, y, 0));
        r.display.push_back(glm::u8vec4(b[0], b[1], b[2], b[3]));
      }
    r.passes = dev.passes();
    r.order = frame.order();
  }
  return r;
}

glm::vec3 soft_knee(glm::vec3 c, float t, float k) {
  // Bloom's bright pass as documented (Unity/Bevy form), written out independently.
  const float b = std::max(c.r, std::max(c.g, c.b));
  float s = std::min(std::max(b - t + k, 0.0f), 2.0f * k);
  s = s * s / (4.0f * k + 1e-4f);
  return c * (std::max(s, b - t) / std::max(b, 1e-4f));
}

TEST(Bloom, UniformImageGetsIntensityTimesItsBrightPartBack) {
  // Every level of a uniform image holds its thresholded colour, so hdr + intensity x mean(levels) is
  // the colour plus intensity x soft_knee(colour), for both filters and any level count.
  const glm::vec4 c(4.0f, 2.0f, 0.5f, 1.0f);
  for (const char* filter : {"jimenez", "gaussian"})
    for (const char* levels : {"1", "4"}) {
      SCOPED_TRACE(std::string(filter) + " levels " + levels);
      const PostResult r = run_post(make_image(40, 24, [&](uint32_t, uint32_t) { return c; }), "bloom",
                                    {{"bloom.filter", filter}, {"bloom.levels", levels}, {"bloom.intensity", "0.5"}});
      const glm::vec3 want = glm::vec3(c) + 0.5f * soft_knee(glm::vec3(c), 1.0f, 0.5f);
      for (uint32_t y : {0u, 11u, 23u})
        for (uint32_t x : {0u, 17u, 39u})
          for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(r.at(x, y)[ch], want[ch], want[ch] * 2e-3f) << x << "," << y;
      ASSERT_TRUE(r.pass("bloom_downsample"));
      EXPECT_EQ(r.order, (std::vector<std::string>{"image", "bloom", "tonemap"}));
    }
}

TEST(Bloom, BelowTheKneeNothingIsAdded) {
  const glm::vec4 c(0.4f, 0.3f, 0.2f, 1.0f);  // max 0.4 < threshold - knee
  const PostResult r = run_post(make_image(32, 16, [&](uint32_t, uint32_t) { return c; }), "bloom");
  for (const glm::vec4& p : r.hdr)
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(p[ch], c[ch], 1e-3f);
}

TEST(Bloom, KarisAverageTamesAFirefly) {
  // One very bright pixel: the Karis-weighted first level spreads far less of it than plain averaging.
  auto img = [] {
    return make_image(64, 64, [](uint32_t x, uint32_t y) {
      return x == 32 && y == 32 ? glm::vec4(10000.0f, 10000.0f, 10000.0f, 1.0f) : glm::vec4(0.1f, 0.1f, 0.1f, 1.0f);
    });
  };
  const PostResult j = run_post(img(), "bloom", {{"bloom.filter", "jimenez"}});
  const PostResult g = run_post(img(), "bloom", {{"bloom.filter", "gaussian"}});
  EXPECT_LT(j.at(36, 32).r, g.at(36, 32).r);
  EXPECT_GT(j.at(36, 32).r, 0.1f);  // but it still blooms
  // Energy: the box filters keep the firefly's (the Gaussian's added light is its bright part times the
  // intensity); the Karis weights of the boxes holding it (about 1e-4 of the others') remove most of it.
  double added_j = 0.0, added_g = 0.0;
  for (uint32_t i = 0; i < 64 * 64; ++i)
    if (i != 32 * 64 + 32) added_j += j.hdr[i].r - 0.1, added_g += g.hdr[i].r - 0.1;
  EXPECT_LT(added_j, 0.5 * added_g);
}

// ---------------------------------------------------------------------------------------------
// Sanitising: one NaN or Inf pixel must not poison any effect.

TEST(Sanitise, NanAndInfPixelsAreCountedReplacedAndEndWhiteOrBlack) {
  auto img = [] {
    return make_image(48, 32, [](uint32_t x, uint32_t y) {
      if (x == 10 && y == 10) return glm::vec4(std::nanf(""), 1.0f, 1.0f, 1.0f);
      if (x == 30 && y == 20) return glm::vec4(INFINITY, INFINITY, INFINITY, 1.0f);
      if (x == 5 && y == 25) return glm::vec4(-INFINITY, 0.5f, 0.5f, 1.0f);
      return glm::vec4(0.5f, 0.4f, 0.3f, 1.0f);
    }, [](uint32_t, uint32_t) { return 5.0f; });
  };
  for (const char* fx : {"tonemap", "bloom", "auto-exposure", "dof", "grade"}) {
    SCOPED_TRACE(fx);
    std::map<std::string, std::string> sets;
    if (std::string(fx) == "tonemap") sets["tonemap.operator"] = "reinhard";
    const PostResult r = run_post(img(), fx, sets);
    const PassRecord* s = r.pass("post_sanitise");
    ASSERT_TRUE(s);
    EXPECT_EQ(s->counters.nonfinite_pixels, 3u);
    EXPECT_EQ(s->counters.nonfinite_checked, 48u * 32u);
    EXPECT_EQ(r.order.at(1), std::string(fx) == "grade" ? "tonemap" : fx);
    for (const glm::vec4& p : r.hdr)
      for (int ch = 0; ch < 4; ++ch) ASSERT_TRUE(std::isfinite(p[ch]));
    if (std::string(fx) != "dof") {
      EXPECT_EQ(r.at(30, 20).r, 65504.0f) << "+Inf becomes RGBA16F's largest finite value";
    }
    EXPECT_EQ(r.display[20 * 48 + 30], glm::u8vec4(255)) << "Inf ends white";
    // The pixel next to the NaN is not poisoned.
    EXPECT_GT(r.display[10 * 48 + 11].g, 0);
  }
}

TEST(Sanitise, DefaultFrameHasNoSanitisingPass) {
  const PostResult r = run_post(make_image(16, 8, [](uint32_t, uint32_t) { return glm::vec4(0.5f); }), "");
  EXPECT_FALSE(r.pass("post_sanitise"));
  ASSERT_TRUE(r.pass("tonemap"));
  const glm::vec3 want = tonemap_aces_hill(glm::vec3(0.5f));
  EXPECT_NEAR(r.display[0].r, std::round(srgb_encode(want.r) * 255.0f), 1.0f);
}

// ---------------------------------------------------------------------------------------------
// Auto-exposure

ExposureRecord probe_exposure() {
  ExposureRecord e;
  const auto& b = g_probe_buffers.at("exposure");
  std::memcpy(&e, b.data(), sizeof e);
  return e;
}

TEST(AutoExposure, UniformImageClosedForms) {
  g_probe = {"exposure"};
  const float L = 2.0f;
  auto img = [&] { return make_image(40, 20, [&](uint32_t, uint32_t) { return glm::vec4(L, L, L, 1.0f); }); };
  run_post(img(), "auto-exposure,test-probe", {{"auto-exposure.method", "log-average"}});
  ExposureRecord e = probe_exposure();
  EXPECT_NEAR(e.average_luminance, L + 1e-4f, 1e-4f);  // exp(mean log(delta + L))
  EXPECT_NEAR(e.exposure, 0.18f / (L + 1e-4f), 1e-5f);
  run_post(img(), "auto-exposure,test-probe", {{"auto-exposure.method", "ev100"}});
  e = probe_exposure();
  // EV100 = log2(L 100 / 12.5), exposure = 1 / (1.2 2^EV100) = 12.5 / (120 L).
  EXPECT_NEAR(e.exposure, 12.5f / (120.0f * (L + 1e-4f)), 1e-5f);
  run_post(img(), "auto-exposure,test-probe", {{"auto-exposure.method", "histogram"}, {"auto-exposure.bins", "64"}});
  e = probe_exposure();
  // All pixels in one bin: its centre, within half a bin (24 EV / 64 bins) of log2 L.
  const float bin_ev = 24.0f / 64.0f;
  const float centre = -12.0f + (std::floor((1.0f + 12.0f) / bin_ev) + 0.5f) * bin_ev;
  EXPECT_NEAR(std::log2(e.average_luminance), centre, 1e-4f);
  EXPECT_NEAR(e.exposure, 0.18f / std::exp2(centre), 1e-4f);
}

TEST(AutoExposure, HistogramBandIgnoresTheBrightestFivePercent) {
  g_probe = {"exposure"};
  // 4% of the pixels at 1000, the rest at 0.25: the 50..95% band holds only 0.25's pixels, so the mean is
  // 0.25's bin centre; the log average is dragged up by the bright ones.
  auto img = [] {
    return make_image(100, 10, [](uint32_t x, uint32_t) { return glm::vec4(x < 4 ? 1000.0f : 0.25f); });
  };
  run_post(img(), "auto-exposure,test-probe", {{"auto-exposure.method", "histogram"}, {"auto-exposure.bins", "256"}});
  const float bin_ev = 24.0f / 256.0f;
  const float centre = -12.0f + (std::floor((-2.0f + 12.0f) / bin_ev) + 0.5f) * bin_ev;
  EXPECT_NEAR(std::log2(probe_exposure().average_luminance), centre, 1e-3f);
  run_post(img(), "auto-exposure,test-probe", {{"auto-exposure.method", "log-average"}});
  EXPECT_NEAR(std::log(probe_exposure().average_luminance), 0.04f * std::log(1000.0001f) + 0.96f * std::log(0.2501f), 1e-4f);
  // With 10% bright pixels the band (50..95%) takes 40% dark and 5% bright ones: mean of the two bins.
  run_post(make_image(100, 10, [](uint32_t x, uint32_t) { return glm::vec4(x < 10 ? 1000.0f : 0.25f); }), "auto-exposure,test-probe",
           {{"auto-exposure.method", "histogram"}, {"auto-exposure.bins", "256"}});
  const float bright = -12.0f + (std::floor((std::log2(1000.0f) + 12.0f) / bin_ev) + 0.5f) * bin_ev;
  EXPECT_NEAR(std::log2(probe_exposure().average_luminance), (40.0f * centre + 5.0f * bright) / 45.0f, 1e-3f);
}

TEST(AutoExposure, AdaptsOverFramesAtTheSpeed) {
  g_probe = {"exposure"};
  auto grey = [](float L) { return make_image(32, 16, [=](uint32_t, uint32_t) { return glm::vec4(L, L, L, 1.0f); }); };
  // Frame 0 at L = 1 (no history: adapted = 1), frame 1 (dt = 1/30 s) at L = 4.
  run_post(grey(1.0f), "auto-exposure,test-probe", {{"auto-exposure.method", "log-average"}, {"auto-exposure.speed", "3"}}, 2,
           [&](int) { return grey(4.0f); });
  const ExposureRecord e = probe_exposure();
  const float want = (1.0f + 1e-4f) + ((4.0f + 1e-4f) - (1.0f + 1e-4f)) * (1.0f - std::exp(-3.0f / 30.0f));
  EXPECT_NEAR(e.adapted_luminance, want, 1e-4f);
  EXPECT_NEAR(e.exposure, 0.18f / want, 1e-5f);
}

TEST(AutoExposure, ToneMapReadsTheBuffer) {
  // A uniform image of any brightness maps mid grey to the key: reinhard(0.18) on every pixel.
  for (float L : {0.01f, 50.0f}) {
    const PostResult r = run_post(make_image(16, 16, [&](uint32_t, uint32_t) { return glm::vec4(L, L, L, 1.0f); }),
                                  "auto-exposure", {{"auto-exposure.method", "log-average"}, {"tonemap.operator", "reinhard"}});
    const float want = srgb_encode(tone_reinhard(0.18f * L / (L + 1e-4f))) * 255.0f;
    EXPECT_NEAR(r.display[0].r, want, 1.0f) << L;
  }
}

// ---------------------------------------------------------------------------------------------
// Grade

std::string write_cube(const std::string& name, const std::string& text) {
  const std::string p = test::tmp_dir("post") + "/" + name;
  std::ofstream(p) << text;
  return p;
}

TEST(Grade, IdentityLutKeepsTheImageAndAnInvertingLutInverts) {
  auto img = [] {
    return make_image(16, 8, [](uint32_t x, uint32_t) { return glm::vec4(float(x) / 15.0f * 0.8f, 0.3f, 0.05f, 1.0f); });
  };
  const PostResult plain = run_post(img(), "tonemap", {{"tonemap.operator", "reinhard"}});
  const PostResult id = run_post(img(), "grade", {{"tonemap.operator", "reinhard"}, {"grade.lut", write_cube("id.cube", identity_cube(17))}});
  for (size_t i = 0; i < plain.display.size(); ++i)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(int(id.display[i][c]), int(plain.display[i][c]), 1);
  // 1 - x in the encoded domain: a 2^3 LUT is exactly linear, so trilinear sampling is exact.
  std::string inv = "LUT_3D_SIZE 2\n";
  for (int b = 0; b < 2; ++b)
    for (int g = 0; g < 2; ++g)
      for (int r = 0; r < 2; ++r) inv += std::to_string(1 - r) + " " + std::to_string(1 - g) + " " + std::to_string(1 - b) + "\n";
  const PostResult iv = run_post(img(), "grade", {{"tonemap.operator", "reinhard"}, {"grade.lut", write_cube("inv.cube", inv)}});
  for (size_t i = 0; i < plain.display.size(); ++i)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(int(iv.display[i][c]), 255 - int(plain.display[i][c]), 1);
  // DOMAIN_MAX 2: encoded input e is looked up at e / 2, so the identity table halves it.
  const PostResult half =
      run_post(img(), "grade", {{"tonemap.operator", "reinhard"}, {"grade.lut", write_cube("half.cube", identity_cube(2, "DOMAIN_MAX 2 2 2\n"))}});
  for (size_t i = 0; i < plain.display.size(); ++i) EXPECT_NEAR(int(half.display[i].g), std::round(plain.display[i].g * 0.5f), 1);
}

TEST(Grade, SaturationZeroIsGreyAndGainScales) {
  auto img = [] { return make_image(8, 8, [](uint32_t, uint32_t) { return glm::vec4(0.6f, 0.2f, 0.1f, 1.0f); }); };
  const PostResult grey = run_post(img(), "grade", {{"grade.saturation", "0"}});
  EXPECT_EQ(grey.display[0].r, grey.display[0].g);
  EXPECT_EQ(grey.display[0].g, grey.display[0].b);
  const PostResult plain = run_post(img(), "tonemap");
  const PostResult gain = run_post(img(), "grade", {{"grade.gain", "0.5,1,1"}});
  EXPECT_NEAR(int(gain.display[0].r), std::round(plain.display[0].r * 0.5f), 1);
  EXPECT_NEAR(int(gain.display[0].g), int(plain.display[0].g), 1);
}

TEST(Grade, SubpassMergeGivesTheSameImageInOneRenderPass) {
  auto img = [] {
    return make_image(24, 12, [](uint32_t x, uint32_t y) { return glm::vec4(float(x) * 0.2f, float(y) * 0.1f, 0.4f, 1.0f); });
  };
  const std::string lut = write_cube("merge.cube", identity_cube(5, "DOMAIN_MAX 1.5 1.5 1.5\n"));
  const std::map<std::string, std::string> sets = {{"grade.lut", lut}, {"grade.saturation", "1.3"}, {"tonemap.operator", "agx"}};
  std::map<std::string, std::string> merged_sets = sets;
  merged_sets["grade.merge"] = "subpass";
  const PostResult apart = run_post(img(), "grade", sets);
  const PostResult merged = run_post(img(), "grade", merged_sets);
  EXPECT_EQ(merged.display, apart.display);  // the same RGBA16F intermediate, kept in the render pass
  ASSERT_TRUE(apart.pass("tonemap") && apart.pass("grade"));
  EXPECT_FALSE(merged.pass("tonemap") || merged.pass("grade"));
  const PassRecord* p = merged.pass("tonemap_grade");
  ASSERT_TRUE(p);
  ASSERT_EQ(p->attachments.size(), 2u);
  EXPECT_TRUE(p->attachments[0].transient);  // the intermediate: memoryless on a tiler
  EXPECT_EQ(p->draws, 2u);
}

TEST(Grade, MalformedLutIsBadInputAtConfigure) {
  std::vector<std::unique_ptr<Effect>> fx = make_effects("grade");
  const std::string p = write_cube("bad.cube", "LUT_3D_SIZE 2\n0 0\n");
  ImageInputWorkload w(make_image(2, 2, [](uint32_t, uint32_t) { return glm::vec4(0); }));
  const FrameOptions o = resolve_frame_options(w, fx, {{"grade.lut", p}});
  try {
    fx[0]->configure(o.effects.at("grade"));
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), p + ":2: table line: expected 3 numbers");
  }
}

// ---------------------------------------------------------------------------------------------
// Depth of field

TEST(Dof, ThinLensCheckValue) {
  // f = 50 mm, N = 1.4, focus 2 m, object 4 m: 0.4579 mm, 24.42 px on a 36 mm / 1920 px sensor.
  const float c = thin_lens_coc_mm(50.0f, 1.4f, 2000.0f, 4000.0f);
  EXPECT_NEAR(c, 0.4579f, 1e-4f);
  EXPECT_NEAR(c * 1920.0f / 36.0f, 24.42f, 0.01f);
  EXPECT_LT(thin_lens_coc_mm(50.0f, 1.4f, 2000.0f, 1000.0f), 0.0f);  // near field: negative
  EXPECT_EQ(thin_lens_coc_mm(50.0f, 1.4f, 2000.0f, 2000.0f), 0.0f);
}

TEST(Dof, InFocusImageIsUnchangedAndUniformColourStaysUniform) {
  for (const char* method : {"gather", "separable", "scatter"}) {
    SCOPED_TRACE(method);
    auto ramp = [](uint32_t x, uint32_t y) { return glm::vec4(float(x % 7) * 0.3f, float(y % 5) * 0.2f, 0.5f, 1.0f); };
    // Everything at the focus distance: CoC 0 everywhere.
    const PostResult focus = run_post(make_image(40, 24, ramp, [](uint32_t, uint32_t) { return 5.0f; }), "dof",
                                      {{"dof.method", method}, {"dof.focus_m", "5"}, {"dof.fstop", "1.4"}});
    PostImage src = make_image(40, 24, ramp);
    for (uint32_t i = 0; i < 40 * 24; ++i)
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(focus.hdr[i][c], src.rgba[i][c], 2e-3f) << i;
    // One colour at any depth mix: still that colour.
    const PostResult uni = run_post(make_image(40, 24, [](uint32_t, uint32_t) { return glm::vec4(0.7f, 0.2f, 0.1f, 1.0f); },
                                               [](uint32_t x, uint32_t) { return x < 20 ? 0.5f : 50.0f; }),
                                    "dof", {{"dof.method", method}, {"dof.fstop", "1.4"}});
    for (const glm::vec4& p : uni.hdr) ASSERT_NEAR(p.r, 0.7f, 2e-3f);
  }
}

TEST(Dof, FarFieldBlursAStepEdge) {
  for (const char* method : {"gather", "separable", "scatter"}) {
    SCOPED_TRACE(method);
    // Black | white halves, all far behind the 1 m focus of a 200 mm lens at f/1.4: a CoC of
    // 142 x 200 x 99000 / (100000 x 800) = 35 mm on the sensor, clamped to 8 px: the edge spreads.
    const PostResult r = run_post(make_image(64, 16, [](uint32_t x, uint32_t) { return glm::vec4(x < 32 ? 0.0f : 1.0f); },
                                             [](uint32_t, uint32_t) { return 100.0f; }),
                                  "dof", {{"dof.method", method}, {"dof.focus_m", "1"}, {"dof.fstop", "1.4"}, {"dof.focal_mm", "200"},
                                          {"dof.max_coc_px", "8"}});
    EXPECT_GT(r.at(30, 8).r, 0.1f);
    EXPECT_LT(r.at(33, 8).r, 0.9f);
    EXPECT_NEAR(r.at(2, 8).r, 0.0f, 1e-3f);
    EXPECT_NEAR(r.at(61, 8).r, 1.0f, 2e-3f);
  }
}

TEST(Dof, NeedsDepthInPostAndFocusBeyondTheFocalLength) {
  EXPECT_THROW(run_post(make_image(8, 8, [](uint32_t, uint32_t) { return glm::vec4(1); }), "dof"), InputError);
  try {
    run_post(make_image(8, 8, [](uint32_t, uint32_t) { return glm::vec4(1); }), "dof");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("has no Z channel"), std::string::npos) << e.what();
  }
  EXPECT_THROW(run_post(make_image(8, 8, [](uint32_t, uint32_t) { return glm::vec4(1); }, [](uint32_t, uint32_t) { return 1.0f; }),
                        "dof", {{"dof.focus_m", "0.01"}}),
               InputError);
}

// ---------------------------------------------------------------------------------------------
// Motion blur

TEST(MotionBlur, CameraVelocityOfAPlaneInClosedForm) {
  g_probe = {"velocity"};
  // A plane 4 m in front; the camera moves 0.1 m to the right between frames: every point moves left by
  // 0.1 f_px / 4 pixels, f_px = (H / 2) / tan(fovy / 2); V = motion x shutter / 2.
  const uint32_t W = 64, H = 32;
  auto img = [&] { return make_image(W, H, [](uint32_t, uint32_t) { return glm::vec4(0.5f); }, [](uint32_t, uint32_t) { return 4.0f; }); };
  auto view = [](int f) {
    const glm::vec3 eye(0.1f * float(f), 0.0f, 0.0f);
    return glm::lookAt(eye, eye + glm::vec3(0, 0, -1), glm::vec3(0, 1, 0));
  };
  // Frame 0 has no previous frame: zero velocity.
  run_post(img(), "motion-blur,test-probe", {}, 1, nullptr, view);
  for (const glm::vec4& v : g_probe_textures.at("velocity")) ASSERT_EQ(glm::vec2(v), glm::vec2(0.0f));
  run_post(img(), "motion-blur,test-probe", {{"motion-blur.shutter", "1"}, {"motion-blur.max_px", "64"}}, 2, nullptr, view);
  const float f_px = (float(H) / 2.0f) / std::tan(glm::radians(30.0f));
  const float want = -0.1f * f_px / 4.0f * 0.5f;
  const auto& vel = g_probe_textures.at("velocity");
  for (uint32_t i : {0u, 17u * W + 40u, W * H - 1}) {
    EXPECT_NEAR(vel[i].x, want, std::abs(want) * 2e-3f);
    EXPECT_NEAR(vel[i].y, 0.0f, 1e-3f);
    EXPECT_NEAR(vel[i].z, 4.0f, 4e-3f);
  }
}

TEST(MotionBlur, PreviousPositionBehindTheCameraGivesNoVelocity) {
  g_probe = {"velocity"};
  // The camera backs up 5 m through the plane: in frame 0 (eye at z = -5) the plane, 4 m in front of
  // frame 1's eye (z = -4), lies 1 m behind the camera (w < 0): no velocity rather than a wild one.
  auto view = [](int f) {
    const glm::vec3 eye(0.0f, 0.0f, f == 0 ? -5.0f : 0.0f);
    return glm::lookAt(eye, eye + glm::vec3(0, 0, -1), glm::vec3(0, 1, 0));
  };
  run_post(make_image(32, 16, [](uint32_t, uint32_t) { return glm::vec4(0.5f); }, [](uint32_t, uint32_t) { return 4.0f; }),
           "motion-blur,test-probe", {}, 2, nullptr, view);
  for (const glm::vec4& v : g_probe_textures.at("velocity")) ASSERT_EQ(glm::vec2(v), glm::vec2(0.0f));
}

TEST(MotionBlur, StepEdgeBecomesARampOfTheMotionsWidth) {
  const uint32_t W = 96, H = 32;
  auto img = [&] { return make_image(W, H, [](uint32_t x, uint32_t) { return glm::vec4(x < 48 ? 0.0f : 1.0f); }, [](uint32_t, uint32_t) { return 4.0f; }); };
  auto view = [](int f) {
    const glm::vec3 eye(1.0f * float(f), 0.0f, 0.0f);
    return glm::lookAt(eye, eye + glm::vec3(0, 0, -1), glm::vec3(0, 1, 0));
  };
  const float v = 1.0f * ((float(H) / 2.0f) / std::tan(glm::radians(30.0f))) / 4.0f * 0.5f;  // |V| px (shutter 1)
  ASSERT_GT(v, 0.5f);
  for (const char* method : {"simple", "reconstruction"}) {
    SCOPED_TRACE(method);
    const PostResult r = run_post(img(), "motion-blur",
                                  {{"motion-blur.method", method}, {"motion-blur.shutter", "1"}, {"motion-blur.samples", "32"}}, 2,
                                  nullptr, view);
    // Far from the edge nothing changes; at the edge the taps straddle both sides.
    EXPECT_NEAR(r.at(10, 16).r, 0.0f, 1e-3f);
    EXPECT_NEAR(r.at(85, 16).r, 1.0f, 1e-3f);
    EXPECT_GT(r.at(48, 16).r, 0.2f);
    EXPECT_LT(r.at(47, 16).r, 0.8f);
    if (std::string(method) == "simple") {
      // Pixel 48 (centre 48.5, the edge at 48): taps at 48.5 + t v, t in [-1, 1]; the fraction with
      // position >= 48 is (1 + 0.5 / v) / 2.
      EXPECT_NEAR(r.at(48, 16).r, 0.5f + 0.25f / v, 1.0f / 32.0f + 1e-3f);
    }
  }
}

TEST(MotionBlur, IsBadInputInPost) {
  const std::string d = test::tmp_dir("post/mb");
  ExrImage e;
  e.width = e.height = 4;
  e.names = {"R", "G", "B", "Z"};
  e.planes.assign(4, std::vector<float>(16, 1.0f));
  write_exr(d + "/in.exr", e, ExrPixel::Float);
  const std::string cmd = std::string(TESSERA_BINARY) + " post " + d + "/in.exr --effects motion-blur --out " + d + "/out 2>" + d + "/err";
  const int status = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(status), 2);
  EXPECT_FALSE(fs::exists(d + "/out/stats.json"));
}

// ---------------------------------------------------------------------------------------------
// The issue's command, small: every pass costed, in the seed's order, and each effect changes the frame.

TEST(PostCli, TheWholeChainOnTheMovingCamera) {
  const std::string d = test::tmp_dir("post/chain");
  auto run = [&](const std::string& name, const std::string& effects) {
    fs::remove_all(d + "/" + name);
    const std::string cmd = std::string(TESSERA_BINARY) + " run --camera 1 --workload deferred --frames 3 --width 320 --height 180" +
                            (effects.empty() ? "" : " --effects " + effects) + " --out " + d + "/" + name + " >/dev/null 2>&1";
    return WEXITSTATUS(std::system(cmd.c_str()));
  };
  // At 320x180 the dolly's pan moves the image ~2.5 px a frame: a full-frame shutter blurs over ~1.2 px.
  ASSERT_EQ(run("all", "gtao,bloom,auto-exposure,tonemap,grade,dof,motion-blur --set motion-blur.shutter=1"), 0);
  ASSERT_EQ(run("no_mb", "gtao,bloom,auto-exposure,tonemap,grade,dof"), 0);
  std::ifstream f(d + "/all/stats.json");
  const json s = json::parse(f);
  std::vector<std::string> names;
  for (const auto& p : s["passes"]) {
    names.push_back(p["name"]);
    EXPECT_GT(p["cycles"].get<double>(), 0.0) << p["name"];
  }
  const std::vector<std::string> want = {"gbuffer", "gtao", "gtao_denoise", "lighting", "transparent", "post_sanitise",
                                         "dof_coc", "dof_gather", "motion_blur_velocity", "motion_blur_tiles", "motion_blur",
                                         "bloom_downsample", "bloom_upsample", "bloom_composite", "auto_exposure", "tonemap", "grade"};
  EXPECT_EQ(names, want);
  EXPECT_EQ(s["passes"][5]["nonfinite_pixels"], 0);
  const ExrImage a = read_exr(d + "/all/frame.exr"), b = read_exr(d + "/no_mb/frame.exr");
  ASSERT_EQ(a.planes.size(), b.planes.size());
  size_t differ = 0;
  for (size_t c = 0; c < 3; ++c)
    for (size_t i = 0; i < a.planes[c].size(); ++i) {
      ASSERT_TRUE(std::isfinite(a.planes[c][i]));
      differ += a.planes[c][i] != b.planes[c][i];
    }
  EXPECT_GT(differ, a.planes[0].size() / 4) << "camera 1 moves: motion blur changes much of the frame";
}

// ---------------------------------------------------------------------------------------------
// tessera post on a user's EXR

TEST(PostCli, RunsTheChainOnAnExrAndCostsIt) {
  const std::string d = test::tmp_dir("post/cli");
  fs::remove_all(d + "/out");
  ExrImage e;
  e.width = 32;
  e.height = 16;
  e.names = {"R", "G", "B", "Z"};
  e.planes.assign(4, std::vector<float>(32 * 16));
  for (uint32_t i = 0; i < 32 * 16; ++i) {
    e.planes[0][i] = e.planes[1][i] = e.planes[2][i] = (i % 32) < 16 ? 0.2f : 8.0f;
    e.planes[3][i] = (i % 32) < 16 ? 2.0f : 20.0f;
  }
  e.planes[0][5] = std::nanf("");
  write_exr(d + "/in.exr", e, ExrPixel::Float);
  const std::string cmd = std::string(TESSERA_BINARY) + " post " + d + "/in.exr --effects bloom,dof,auto-exposure,grade " +
                          "--set tonemap.operator=agx --arch desktop-imr --frames 2 --out " + d + "/out >/dev/null 2>" + d + "/err";
  ASSERT_EQ(WEXITSTATUS(std::system(cmd.c_str())), 0);
  std::ifstream f(d + "/out/stats.json");
  const json s = json::parse(f);
  std::vector<std::string> names;
  for (const auto& p : s["passes"]) names.push_back(p["name"]);
  const std::vector<std::string> want = {"post_sanitise", "dof_coc", "dof_gather", "bloom_downsample", "bloom_upsample",
                                         "bloom_composite", "auto_exposure", "tonemap", "grade"};
  EXPECT_EQ(names, want);
  for (const auto& p : s["passes"]) EXPECT_GT(p["cycles"].get<double>(), 0.0) << p["name"];
  EXPECT_EQ(s["passes"][0]["nonfinite_pixels"], 1);
  EXPECT_TRUE(fs::exists(d + "/out/frame.png"));
  EXPECT_TRUE(fs::exists(d + "/out/frame.exr"));
  // Without Z, dof is bad input naming the file.
  ExrImage noz = e;
  noz.names.pop_back();
  noz.planes.pop_back();
  write_exr(d + "/noz.exr", noz, ExrPixel::Half);
  const std::string bad = std::string(TESSERA_BINARY) + " post " + d + "/noz.exr --effects dof --out " + d + "/out2 2>" + d + "/err2";
  EXPECT_EQ(WEXITSTATUS(std::system(bad.c_str())), 2);
  std::ifstream err(d + "/err2");
  std::string line;
  std::getline(err, line);
  EXPECT_NE(line.find("noz.exr has no Z channel"), std::string::npos) << line;
  EXPECT_FALSE(fs::exists(d + "/out2/stats.json"));
}

}  // namespace
}  // namespace tessera
