// Tessera against an independent rasterizer: Mesa llvmpipe through ../shared/tools/glref. The geometry
// pass's fragments_rasterized and covered_pixels are compared with glref's rasterized_fragments and
// covered_pixels on several real scenes and cameras. Most cases match exactly. Two causes of difference
// are known and bounded here to 0.05% of the count:
//  1. Vertex positions reach the rasterizer through different float operation orders (glref transforms
//     to world space on the CPU, llvmpipe's JIT then multiplies with its own FMA order; Tessera runs
//     model then view-projection in its vertex shader), so a vertex occasionally lands one 1/256-pixel
//     step away, which flips a sample lying within a step of an edge.
//  2. llvmpipe under GL_UPPER_LEFT applies its fill rule to bottom horizontal edges where Vulkan and
//     D3D (and Tessera) use top edges: a non-shared horizontal edge exactly on pixel centres covers a
//     different row. FillConventionOnHorizontalEdges below shows this on a constructed case.
// Depth-passed counts are compared on opaque scenes only (glref applies neither alpha test nor
// blending); they may differ where two surfaces tie in depth and float interpolation breaks the tie.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_support.h"

namespace {

std::string run_capture(const std::string& cmd, int& status) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) {
    status = -1;
    return out;
  }
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  status = pclose(p);
  return out;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

std::string vec(const nlohmann::json& v) {
  char b[128];
  std::snprintf(b, sizeof b, "%.9g,%.9g,%.9g", v[0].get<double>(), v[1].get<double>(), v[2].get<double>());
  return b;
}

struct Case {
  const char* scene;
  bool opaque;  // all materials OPAQUE: depth-passed counts comparable
};

const Case kCases[] = {
    {"DamagedHelmet/glTF-Binary/DamagedHelmet.glb", true},
    {"AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb", false},
    {"StainedGlassLamp/glTF-JPG-PNG/StainedGlassLamp.gltf", false},
    {"LightsPunctualLamp/glTF/LightsPunctualLamp.gltf", false},
    {"Duck/glTF-Binary/Duck.glb", true},
    {"BoxTextured/glTF-Binary/BoxTextured.glb", true},
    {"MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb", true},
};

class GlrefCompare : public ::testing::TestWithParam<Case> {};

// Runs both on one camera and compares; returns false (with failures recorded) on mismatch.
void compare_once(const std::string& scene, const std::string& camera_flags, bool opaque, const std::string& tag) {
  const std::string dir = tessera::test::tmp_dir("glref_" + tag);
  const std::string size = " --width 640 --height 360 ";
  int status = 0;
  std::string cmd = std::string(TESSERA_BINARY) + " run --scene '" + scene + "'" + size + camera_flags + " --out '" + dir + "/t'";
  run_capture(cmd + " 2>&1", status);
  ASSERT_EQ(status, 0) << cmd;
  auto stats = read_json(dir + "/t/stats.json");
  const auto& pass = stats["passes"][0];
  ASSERT_EQ(pass["kind"], "geometry");
  std::string gcmd = std::string(TESSERA_GLREF_BINARY) + " '" + scene + "' --mode overdraw" + size + camera_flags +
                     " --out '" + dir + "/g' 2>/dev/null";
  std::string gout = run_capture(gcmd, status);
  ASSERT_EQ(status, 0) << gcmd;
  auto g = nlohmann::json::parse(gout);
  auto near_equal = [](double a, double b) { return std::abs(a - b) <= 5e-4 * b; };
  const double tr = pass["fragments_rasterized"].get<double>(), gr = g["rasterized_fragments"].get<double>();
  const double tc = pass["covered_pixels"].get<double>(), gc = g["covered_pixels"].get<double>();
  EXPECT_TRUE(near_equal(tr, gr)) << "fragments_rasterized " << tr << " vs llvmpipe " << gr << "\nreproduce: " << cmd << "\n and " << gcmd;
  EXPECT_TRUE(near_equal(tc, gc)) << "covered_pixels " << tc << " vs llvmpipe " << gc << "\nreproduce: " << cmd;
  std::printf("%s: fragments_rasterized %.0f / llvmpipe %.0f, covered_pixels %.0f / %.0f%s\n", tag.c_str(), tr, gr, tc, gc,
              tr == gr && tc == gc ? " (exact)" : "");
  if (opaque) {
    double a = pass["fragments_depth_passed"].get<double>(), b = g["depth_passed_fragments"].get<double>();
    EXPECT_LE(std::abs(a - b), std::max(2.0, 1e-4 * b)) << "depth ties only: " << cmd;
  }
}

TEST_P(GlrefCompare, RasterizedFragmentsAndCoverageMatchLlvmpipe) {
  if (std::string(TESSERA_GLREF_BINARY).empty()) GTEST_SKIP() << "glref not built (no OpenGL/EGL): comparison skipped";
  const std::string scene = tessera::test::scene_path(GetParam().scene);
  TESSERA_REQUIRE_SCENE(scene);
  std::string tag = GetParam().scene;
  tag = tag.substr(0, tag.find('/'));

  // Camera 1: Tessera's default framing, which is glref's.
  compare_once(scene, "", GetParam().opaque, tag + "_default");
  // Cameras 2 and 3: orbit the framed camera around the target and move in, at non-round positions.
  auto cfg = read_json(tessera::test::tmp_dir("glref_" + tag + "_default") + "/t/config.json")["camera"];
  const double ex = cfg["eye"][0], ey = cfg["eye"][1], ez = cfg["eye"][2];
  const double tx = cfg["target"][0], ty = cfg["target"][1], tz = cfg["target"][2];
  const double near = cfg["near"], far = cfg["far"];
  int k = 0;
  for (auto [yaw_deg, pitch, dist] : {std::array<double, 3>{37.3, 0.31, 0.83}, {-121.7, -0.17, 0.61}}) {
    const double yaw = yaw_deg * 3.14159265358979 / 180.0;
    const double dx = ex - tx, dz = ez - tz, r = std::sqrt(dx * dx + (ey - ty) * (ey - ty) + dz * dz);
    const double nx = std::cos(yaw) * dx + std::sin(yaw) * dz, nz = -std::sin(yaw) * dx + std::cos(yaw) * dz;
    nlohmann::json eye = {tx + nx * dist, ty + pitch * r * dist, tz + nz * dist};
    nlohmann::json target = {tx, ty, tz};
    char flags[512];
    std::snprintf(flags, sizeof flags, "--eye %s --target %s --up 0,1,0 --fovy 52.5 --near %.9g --far %.9g", vec(eye).c_str(),
                  vec(target).c_str(), near, far);
    compare_once(scene, flags, GetParam().opaque, tag + "_orbit" + std::to_string(k++));
  }
}

TEST(GlrefCompare, FillConventionOnHorizontalEdges) {
  if (std::string(TESSERA_GLREF_BINARY).empty()) GTEST_SKIP() << "glref not built (no OpenGL/EGL): comparison skipped";
  // A square whose four edges run through pixel centres of an 8x8 image: columns 1..5, rows 2..6.
  // Top-left (Tessera, Vulkan, D3D): columns 1-4, rows 2-5. llvmpipe: the same columns, rows 3-6.
  const std::string dir = tessera::test::tmp_dir("glref_fill");
  const std::string gltf = dir + "/square.gltf";
  {
    // Positions (-0.625,-0.625,0) (0.375,-0.625,0) (0.375,0.375,0) (-0.625,0.375,0), indices 0 1 2 0 2 3.
    const float pos[12] = {-0.625f, -0.625f, 0, 0.375f, -0.625f, 0, 0.375f, 0.375f, 0, -0.625f, 0.375f, 0};
    const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
    std::ofstream(dir + "/square.bin", std::ios::binary).write(reinterpret_cast<const char*>(pos), 48).write(reinterpret_cast<const char*>(idx), 12);
    std::ofstream(gltf) << R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
      "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
      "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-0.625,-0.625,0],"max":[0.375,0.375,0]},
                   {"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"}],
      "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":12}],
      "buffers":[{"byteLength":60,"uri":"square.bin"}]})";
  }
  const std::string cam = " --width 8 --height 8 --eye 0,0,1 --target 0,0,0 --up 0,1,0 --fovy 90 --near 0.1 --far 10 ";
  int status = 0;
  run_capture(std::string(TESSERA_BINARY) + " run --scene '" + gltf + "'" + cam + "--out '" + dir + "/t' 2>&1", status);
  ASSERT_EQ(status, 0);
  auto g = nlohmann::json::parse(run_capture(std::string(TESSERA_GLREF_BINARY) + " '" + gltf + "' --mode overdraw" + cam +
                                             "--out '" + dir + "/g' 2>/dev/null", status));
  ASSERT_EQ(status, 0);
  EXPECT_EQ(read_json(dir + "/t/stats.json")["passes"][0]["fragments_rasterized"], 16);
  EXPECT_EQ(g["rasterized_fragments"], 16);
  // glref's per-pixel map (PFM rows bottom to top): row 2 from the top empty, row 6 covered.
  std::ifstream pfm(dir + "/g.raster.pfm", std::ios::binary);
  std::string magic;
  int w = 0, h = 0;
  float scale = 0;
  pfm >> magic >> w >> h >> scale;
  pfm.get();
  std::vector<float> px(size_t(w) * h);
  pfm.read(reinterpret_cast<char*>(px.data()), px.size() * 4);
  auto at = [&](int x, int y_top) { return px[size_t(h - 1 - y_top) * w + x]; };
  EXPECT_EQ(at(2, 2), 0.0f) << "llvmpipe leaves the top row out";
  EXPECT_EQ(at(2, 6), 1.0f) << "llvmpipe takes the bottom row";
  EXPECT_EQ(at(1, 4), 1.0f);
  EXPECT_EQ(at(5, 4), 0.0f) << "both take left edges and leave right ones";
}

INSTANTIATE_TEST_SUITE_P(Scenes, GlrefCompare, ::testing::ValuesIn(kCases), [](const auto& info) {
  std::string s = info.param.scene;
  return s.substr(0, s.find('/'));
});

}  // namespace
