// Ambient occlusion shared by the AO effects, checked on ssao: an open plane is unoccluded on every
// lighting workload and depth convention; a floor point farther than the radius from a wall is
// unoccluded and the crease is not; the counters of the AO passes in closed form; and the ray-traced
// reference, computed at the effect's own depth-reconstructed points, against the closed form of a
// floor beside an infinite wall.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "ao_test_support.h"
#include "sim/common.h"
#include "test_support.h"

using namespace tessera;
using namespace tessera::test;

namespace {

// World point on the plane y = 0 seen through the centre of pixel (x, y).
glm::vec3 floor_point(const FrameInput& in, uint32_t x, uint32_t y) {
  const glm::mat4 inv = glm::inverse(in.proj * in.view);
  const glm::vec2 ndc(2.0f * (float(x) + 0.5f) / float(in.width) - 1.0f, 1.0f - 2.0f * (float(y) + 0.5f) / float(in.height));
  glm::vec4 a = inv * glm::vec4(ndc, 0.0f, 1.0f), b = inv * glm::vec4(ndc, 1.0f, 1.0f);
  const glm::vec3 p0 = glm::vec3(a) / a.w, p1 = glm::vec3(b) / b.w;
  return p0 + (p1 - p0) * (p0.y / (p0.y - p1.y));
}

const PassRecord& pass(const AoRun& r, const std::string& name) {
  for (const PassRecord& p : r.passes)
    if (p.name == name) return p;
  throw std::runtime_error("no pass " + name);
}

}  // namespace

TEST(Ao, OpenPlaneIsUnoccludedEverywhere) {
  // Every kernel point lies above the plane, so the surface the camera ray through it meets lies behind
  // it. SSAO reads that surface at the pixel the point projects to, whose depth differs from the ray's by
  // up to the depth change across a pixel: 0.026 m pixels seen at 69 degrees or steeper (fov 30, looking
  // down) change by at most 0.01 m (0.02 m at half resolution), under the 0.025 m bias. At grazing
  // angles the pixel's depth can be in front of a low kernel point: SSAO's known self-occlusion.
  const Scene scene = quads_scene({floor_quad(50.0f)});
  const FrameInput in = look_at_frame(scene, 160, 90, {0, 4, 0.3f}, {0, 0, 0}, 0.05f, 200.0f, 30.0f);
  for (const char* workload : {"forward", "forward-plus", "clustered", "deferred"})
    for (const char* depth : {"standard", "reversed"})
      for (const char* res : {"full", "half"}) {
        const AoRun r = run_ao(scene, in, workload, "ssao", {{"depth", depth}, {"ssao.resolution", res}});
        ASSERT_EQ(r.ao.size(), size_t(160) * 90);
        size_t geometry = 0;
        for (size_t i = 0; i < r.ao.size(); ++i) {
          EXPECT_EQ(r.ao[i], 1.0f) << workload << " " << depth << " " << res << " pixel " << i;
          geometry += r.mask[i];
        }
        EXPECT_EQ(geometry, 160u * 90u) << "the plane covers the image";
      }
}

TEST(Ao, EveryInputFormTheLightingPublishes) {
  // Multisampled depth and normals (read at sample 0), the three G-buffer normal encodings and the
  // pre-pass normals: the open plane stays unoccluded in every one.
  const Scene scene = quads_scene({floor_quad(50.0f)});
  const FrameInput in = look_at_frame(scene, 96, 54, {0, 4, 0.3f}, {0, 0, 0}, 0.05f, 200.0f, 30.0f);
  const std::vector<std::pair<std::string, std::map<std::string, std::string>>> cases = {
      {"deferred", {{"msaa", "4"}}}, {"forward", {{"msaa", "4"}}}, {"forward-plus", {{"msaa", "2"}}},
      {"deferred", {{"normals", "xyz-rgb10a2"}}}, {"deferred", {{"normals", "xyz-rgba16f"}}},
      {"deferred", {{"normals", "oct-rgb10a2"}, {"lighting", "volumes"}}}};
  for (const auto& [workload, sets] : cases) {
    const AoRun r = run_ao(scene, in, workload, "ssao", sets);
    ASSERT_EQ(r.ao.size(), size_t(96) * 54);
    for (size_t i = 0; i < r.ao.size(); ++i) ASSERT_EQ(r.ao[i], 1.0f) << workload << " " << sets.begin()->first << " pixel " << i;
  }
}

TEST(Ao, FarFromTheWallUnoccludedInTheCreaseOccluded) {
  // The wall x = 1 faces the camera; a floor point farther than the radius from it has no kernel point
  // behind any surface. Near the crease about half the kernel lies inside the wall's half-space.
  // Seen from above (fov 30, floor at 58 degrees or steeper, 0.013 m pixels), so a pixel's depth
  // differs from the ray's by less than the bias (see OpenPlaneIsUnoccludedEverywhere).
  const Scene scene = quads_scene({floor_quad(20.0f), wall_quad(1.0f, 3.0f, 20.0f)});
  const FrameInput in = look_at_frame(scene, 320, 180, {-1, 4, 0}, {0.5f, 0, 0}, 0.05f, 200.0f, 30.0f);
  const float radius = 0.5f;
  for (const char* workload : {"deferred", "forward"}) {
    const AoRun r = run_ao(scene, in, workload, "ssao", {{"ssao.radius", "0.5"}, {"ssao.blur_radius", "0"}});
    // Mean AO of floor pixels in 5 cm bands of distance from the wall.
    double sum[10] = {};
    size_t count[10] = {}, n_far = 0;
    for (uint32_t y = 0; y < in.height; ++y)
      for (uint32_t x = 0; x < in.width; ++x) {
        const size_t i = size_t(y) * in.width + x;
        const glm::vec3 p = floor_point(in, x, y);
        if (!r.mask[i] || !(p.x < 1.0f)) continue;  // floor pixels only
        const float d = 1.0f - p.x;
        if (d > radius * 1.1f) {
          EXPECT_EQ(r.ao[i], 1.0f) << workload << " floor point at " << d << " m from the wall";
          ++n_far;
        } else if (d < 0.5f) {
          sum[int(d / 0.05f)] += r.ao[i];
          ++count[int(d / 0.05f)];
        }
      }
    ASSERT_GT(n_far, 1000u);
    // Occlusion grows towards the wall (bands of a few hundred pixels: within 0.01 of monotonic). The
    // bias hides kernel points less than about 2.5 cm inside the wall, so even the nearest band keeps
    // much of its light (about 0.85 here, against 0.53 for ray-traced AO).
    for (int b = 0; b < 10; ++b) ASSERT_GT(count[b], 100u) << b;
    for (int b = 1; b < 10; ++b) EXPECT_GE(sum[b] / count[b] + 0.01, sum[b - 1] / count[b - 1]) << workload << " band " << b;
    EXPECT_LT(sum[0] / count[0], 0.9) << workload << ": the crease is occluded";
  }
}

TEST(Ao, PassCountersInClosedForm) {
  const uint32_t W = 100, H = 60;  // partial workgroups on both axes
  const Scene scene = quads_scene({floor_quad(20.0f), wall_quad(1.0f, 3.0f, 20.0f)});
  const FrameInput in = look_at_frame(scene, W, H, {-3, 2, 0}, {1, 0, 0});
  const uint64_t groups = uint64_t((W + 7) / 8) * ((H + 7) / 8);
  {
    const AoRun r = run_ao(scene, in, "deferred", "ssao", {{"ssao.format", "r8"}});
    const PassRecord& ao = pass(r, "ssao");
    EXPECT_EQ(ao.dispatches, 1u);
    EXPECT_EQ(ao.counters.workgroups, groups);
    EXPECT_EQ(ao.counters.invocations, groups * 64);
    EXPECT_EQ(ao.counters.texture_bytes_written, uint64_t(W) * H * 2) << "R16F raw AO, every pixel once";
    const PassRecord& blur = pass(r, "ssao_blur");
    EXPECT_EQ(blur.dispatches, 2u) << "separable: one pass, two dispatches";
    EXPECT_EQ(blur.counters.texture_bytes_written, uint64_t(W) * H * (2 + 1)) << "R16F between the halves, R8 ao";
  }
  {
    const AoRun r = run_ao(scene, in, "deferred", "ssao", {{"ssao.resolution", "half"}, {"ssao.format", "r16f"}});
    const uint32_t w = W / 2, h = H / 2;
    const uint64_t half_groups = uint64_t((w + 7) / 8) * ((h + 7) / 8);
    const PassRecord& ao = pass(r, "ssao");
    EXPECT_EQ(ao.counters.invocations, half_groups * 64);
    EXPECT_EQ(ao.counters.texture_bytes_written, uint64_t(w) * h * 2);
    const PassRecord& blur = pass(r, "ssao_blur");
    EXPECT_EQ(blur.dispatches, 3u) << "blur x, blur y, upsample";
    EXPECT_EQ(blur.counters.texture_bytes_written, uint64_t(w) * h * 2 * 2 + uint64_t(W) * H * 2);
  }
  {
    // Without blur at full resolution the AO pass writes the result itself: the final pass is "ssao".
    const AoRun r = run_ao(scene, in, "deferred", "ssao", {{"ssao.blur_radius", "0"}});
    for (const PassRecord& p : r.passes) EXPECT_NE(p.name, "ssao_blur");
    EXPECT_EQ(pass(r, "ssao").counters.texture_bytes_written, uint64_t(W) * H * 1);
  }
}

TEST(Ao, ReferenceMatchesTheWallClosedForm) {
  // Cosine-weighted rays of length r from a floor point at distance d from an infinite wall hit it with
  // probability (acos a - a sqrt(1 - a^2)) / pi, a = d / r (docs/ground-truth.md). The reference traces
  // from the effect's own surface points (depth through the inverse projection), so its floor pixels
  // must follow this closed form within Monte Carlo error.
  const Scene scene = quads_scene({floor_quad(200.0f), wall_quad(1.0f, 200.0f, 200.0f)});
  const FrameInput in = look_at_frame(scene, 96, 54, {-2, 1.5f, 0}, {1, 0, 0});
  const uint32_t spp = 256;
  const AoRun r = run_ao(scene, in, "deferred", "ssao", {{"ssao.radius", "1"}}, spp);
  ASSERT_EQ(r.reference.size(), size_t(96) * 54);
  ASSERT_TRUE(r.error.contains("ssim"));
  EXPECT_EQ(r.error["reference_spp"], spp);
  double sum_sq = 0.0;
  size_t n = 0;
  for (uint32_t y = 0; y < in.height; ++y)
    for (uint32_t x = 0; x < in.width; ++x) {
      const size_t i = size_t(y) * in.width + x;
      const glm::vec3 p = floor_point(in, x, y);
      if (!r.mask[i] || !(p.x < 0.999f) || p.x < -1.0f) continue;
      const double a = std::min(1.0, double(1.0f - p.x) / 1.0);
      const double hit = a < 1.0 ? (std::acos(a) - a * std::sqrt(1.0 - a * a)) / M_PI : 0.0;
      const double expected = 1.0 - hit;
      const double sigma = std::sqrt(std::max(expected * (1.0 - expected), 1e-4) / spp);
      EXPECT_NEAR(r.reference[i], expected, 4.0 * sigma + 0.01) << "floor point " << p.x << ", " << p.z;
      sum_sq += (r.reference[i] - expected) * (r.reference[i] - expected);
      ++n;
    }
  ASSERT_GT(n, 200u);
  // Over the pixels the RMS error is at most the independent-sample error (the sequence is stratified).
  EXPECT_LT(std::sqrt(sum_sq / double(n)), 0.5 / std::sqrt(double(spp)));
}

TEST(Ao, CommandLineWritesReferenceAndError) {
  const std::string dir = tmp_dir("ao_cli_reference");
  const std::string cmd = std::string(TESSERA_BINARY) + " run --camera 0 --workload deferred --effects ssao --reference" +
                          " --set reference.spp=8 --width 96 --height 54 --out '" + dir + "' > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream f(dir + "/stats.json");
  const nlohmann::json s = nlohmann::json::parse(f);
  bool found = false;
  for (const auto& p : s["passes"])
    if (p.contains("error_vs_reference")) {
      EXPECT_EQ(p["name"], "ssao_blur") << "the effect's final pass";
      const auto& e = p["error_vs_reference"];
      for (const char* k : {"psnr_db", "ssim", "mean_abs", "mean_signed", "reference_spp"}) EXPECT_TRUE(e.contains(k)) << k;
      EXPECT_EQ(e["reference_spp"], 8);
      EXPECT_GT(e["ssim"].get<double>(), 0.0);
      EXPECT_LE(e["ssim"].get<double>(), 1.0);
      found = true;
    }
  EXPECT_TRUE(found);
  EXPECT_TRUE(std::filesystem::exists(dir + "/reference/ssao.exr"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/targets/ssao_blur.ao.exr"));
  // Bad uses: one line, exit code 2, and no output folder (the composition fails after it was made).
  for (const std::string bad : {" --effects ssao --set reference.spp=8", " --reference", " --effects ssao,hbao-x",
                                " --workload deferred --set merge=subpass --effects ssao", " --effects ssao,gtao"}) {
    std::filesystem::remove_all(dir + "_bad");
    const std::string c = std::string(TESSERA_BINARY) + " run --width 16 --height 16" + bad + " --out '" + dir + "_bad/x' 2>/dev/null";
    const int rc = std::system(c.c_str());
    EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 2) << c;
    EXPECT_FALSE(std::filesystem::exists(dir + "_bad")) << c;
  }
}
