// The Vulkan capture layer end to end: vkcube under Xvfb on lavapipe, frame 3 captured, the trace's
// summary, and its replay on the four presets compared with the image lavapipe presented.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <cstring>
#include <iterator>
#include <string>

#include "analysis/image_io.h"

namespace {

namespace fs = std::filesystem;
const char* kLvp = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json";

int run(const std::string& cmd, std::string* out = nullptr) {
  std::string text;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  while (size_t n = std::fread(buf, 1, sizeof buf, p)) text.append(buf, n);
  const int st = pclose(p);
  if (out) *out = text;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

std::string vkcube_cmd(const std::string& env) {
  return "cd " TESSERA_TEST_TMP " && timeout 120 xvfb-run -a -s '-screen 0 640x480x24' env VK_ICD_FILENAMES=" + std::string(kLvp) +
         " " + env + " vkcube --c 5 --width 160 --height 120";
}

class VulkanCapture : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!*TESSERA_CAPTURE_LAYER_DIR) GTEST_SKIP() << "capture layer not built (no Vulkan headers)";
    if (!fs::exists("/usr/bin/vkcube") || !fs::exists("/usr/bin/xvfb-run") || !fs::exists(kLvp))
      GTEST_SKIP() << "needs vkcube, xvfb-run and lavapipe (bash scripts/setup.sh --test)";
    fs::create_directories(TESSERA_TEST_TMP);
    std::string log;
    if (run(vkcube_cmd(""), &log) != 0) GTEST_SKIP() << "vkcube cannot start on lavapipe under Xvfb here: " << log;
  }
};

TEST_F(VulkanCapture, VkcubeFrameThreeReplaysOnEveryPreset) {
  const std::string trace = std::string(TESSERA_TEST_TMP) + "/vkcube.tstrace";
  fs::remove(trace);
  std::string log;
  ASSERT_EQ(run(vkcube_cmd("VK_LAYER_PATH=" TESSERA_CAPTURE_LAYER_DIR " VK_INSTANCE_LAYERS=VK_LAYER_TESSERA_capture "
                           "TESSERA_CAPTURE_FRAMES=3 TESSERA_CAPTURE_OUT=" + trace),
                &log),
            0)
      << log;
  ASSERT_TRUE(fs::exists(trace)) << log;

  std::string info;
  ASSERT_EQ(run(std::string(TESSERA_BINARY) + " trace info " + trace, &info), 0) << info;
  // vkcube's frame: one render pass (colour cleared, depth cleared) with one draw of the cube.
  EXPECT_NE(info.find("frames:     1\n"), std::string::npos) << info;
  EXPECT_NE(info.find("passes:     1\n"), std::string::npos) << info;
  EXPECT_NE(info.find("draws:      1\n"), std::string::npos) << info;
  EXPECT_NE(info.find("(vertex, entry main"), std::string::npos) << info;
  EXPECT_NE(info.find("(fragment, entry main"), std::string::npos) << info;
  EXPECT_NE(info.find("color0(CLEAR/STORE)"), std::string::npos) << info;

  const std::string out = std::string(TESSERA_TEST_TMP) + "/vkcube_replay";
  fs::remove_all(out);
  std::string rlog;
  ASSERT_EQ(run(std::string(TESSERA_BINARY) + " replay " + trace +
                    " --arch desktop-imr,mali-g710-like,adreno-740-like,apple-like --out " + out, &rlog),
            0)
      << rlog;
  for (const char* a : {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"})
    EXPECT_TRUE(fs::exists(out + "/" + a + "/stats.json")) << a;
  ASSERT_TRUE(fs::exists(out + "/reference/presented.png"));
  std::ifstream f(out + "/reference/presented.json");
  const nlohmann::json j = nlohmann::json::parse(f);
  // Bound and its reason in docs/vulkan-capture.md: the cube's edges may differ by llvmpipe's fill rule and
  // nearest-filtered texel choice: a uv that lands on a texel boundary can pick the neighbouring texel
// when Tessera's perspective-correct interpolation rounds differently from llvmpipe's (a few dozen
// pixels of the cube's logo at 500x500; none on the silhouette).
  const double pixels = 160.0 * 120.0;
  EXPECT_LE(j.at("pixels_differing").get<double>(), 0.005 * pixels) << j.dump();
  EXPECT_TRUE(j.at("psnr_infinite").get<bool>() || j.at("psnr_db").get<double>() >= 40.0) << j.dump();

  std::ifstream sf(out + "/desktop-imr/stats.json");
  const nlohmann::json st = nlohmann::json::parse(sf);
  // vkCmdDraw(36 vertices, no index buffer): 12 triangles, 36 vertex references. The cube is convex and
  // back faces are culled, so every covered pixel is shaded once. vkcube's sampler is nearest without
  // mipmaps: one texel per lane of every quad (helper lanes sample too).
  const nlohmann::json& p = st.at("passes").at(0);
  EXPECT_EQ(p.at("name").get<std::string>(), "vk_pass0");
  EXPECT_EQ(p.at("primitives_in").get<uint64_t>(), 12u);
  EXPECT_EQ(p.at("vertices_fetched").get<uint64_t>(), 36u);
  EXPECT_EQ(p.at("fragments_shaded").get<uint64_t>(), p.at("covered_pixels").get<uint64_t>());
  EXPECT_EQ(p.at("texel_fetches").get<uint64_t>(), 4 * p.at("quads").get<uint64_t>());
}

// The GFXReconstruct path: vkcube captured by GFXReconstruct's layer, that capture replayed by
// gfxrecon-replay with Tessera's layer inside; Tessera's image against gfxrecon-replay's screenshot.
TEST_F(VulkanCapture, GfxreconstructCaptureConvertsAndMatchesItsScreenshot) {
  if (!fs::exists("/usr/bin/gfxrecon-replay")) GTEST_SKIP() << "needs gfxreconstruct (bash scripts/setup.sh --test)";
  const std::string dir = std::string(TESSERA_TEST_TMP) + "/gfxr";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string log;
  ASSERT_EQ(run(vkcube_cmd("VK_INSTANCE_LAYERS=VK_LAYER_LUNARG_gfxreconstruct GFXRECON_CAPTURE_FILE=" + dir +
                           "/cube.gfxr GFXRECON_CAPTURE_FILE_TIMESTAMP=false"),
                &log),
            0)
      << log;
  ASSERT_TRUE(fs::exists(dir + "/cube.gfxr")) << log;
  const std::string trace = dir + "/cube.tstrace";
  ASSERT_EQ(run("cd " + dir + " && timeout 120 xvfb-run -a -s '-screen 0 640x480x24' env VK_ICD_FILENAMES=" + std::string(kLvp) +
                    " VK_LAYER_PATH=" TESSERA_CAPTURE_LAYER_DIR " VK_INSTANCE_LAYERS=VK_LAYER_TESSERA_capture TESSERA_CAPTURE_FRAMES=3"
                    " TESSERA_CAPTURE_OUT=" + trace + " gfxrecon-replay --screenshots 3 --screenshot-dir " + dir + " cube.gfxr",
                &log),
            0)
      << log;
  ASSERT_TRUE(fs::exists(trace)) << log;
  const std::string out = dir + "/replay";
  ASSERT_EQ(run(std::string(TESSERA_BINARY) + " replay " + trace + " --arch desktop-imr,mali-g710-like,adreno-740-like,apple-like --out " + out, &log), 0) << log;
  // gfxrecon-replay's screenshot: a 32-bit BMP (BGRA rows, bottom-up unless the height is negative).
  std::ifstream bf(dir + "/screenshot_frame_3.bmp", std::ios::binary);
  ASSERT_TRUE(bf) << "no screenshot_frame_3.bmp";
  const std::string bmp((std::istreambuf_iterator<char>(bf)), {});
  auto u32 = [&](size_t at) { uint32_t v; std::memcpy(&v, bmp.data() + at, 4); return v; };
  const uint32_t off = u32(10), w = u32(18);
  const int32_t hs = int32_t(u32(22));
  const uint32_t h = uint32_t(std::abs(hs));
  ASSERT_EQ(w, 160u);
  ASSERT_EQ(h, 120u);
  uint32_t pw = 0, ph = 0;
  const std::vector<uint8_t> ours = tessera::read_png(out + "/frame.png", pw, ph);
  ASSERT_EQ(pw, w);
  ASSERT_EQ(ph, h);
  uint64_t differing = 0;
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) {
      const uint32_t row = hs > 0 ? h - 1 - y : y;
      const uint8_t* b = reinterpret_cast<const uint8_t*>(bmp.data()) + off + (size_t(row) * w + x) * 4;
      const uint8_t* t = ours.data() + (size_t(y) * w + x) * 4;
      differing += b[2] != t[0] || b[1] != t[1] || b[0] != t[2];
    }
  // The same bound and reason as the direct capture's.
  EXPECT_LE(double(differing), 0.005 * w * h) << differing << " pixels differ";
}

#ifdef TESSERA_VK_OFFSCREEN
// The offscreen application (tests/vulkan_apps/offscreen.cpp): no window, so its frame is its one
// submission, and the image compared is its render pass's colour target (or the resolve).
struct Offscreen {
  std::string trace, out, app_image;
  nlohmann::json reference, stats;
};
Offscreen capture_offscreen(const std::string& mode, const std::string& app = TESSERA_VK_OFFSCREEN) {
  Offscreen o;
  const std::string dir = std::string(TESSERA_TEST_TMP) + "/offscreen_" + mode;
  fs::remove_all(dir);
  fs::create_directories(dir);
  o.trace = dir + "/app.tstrace";
  o.out = dir + "/replay";
  o.app_image = dir + "/app.rgba";
  std::string log;
  EXPECT_EQ(run("VK_ICD_FILENAMES=" + std::string(kLvp) + " VK_LAYER_PATH=" TESSERA_CAPTURE_LAYER_DIR
                " VK_INSTANCE_LAYERS=VK_LAYER_TESSERA_capture TESSERA_CAPTURE_FRAMES=1 TESSERA_CAPTURE_OUT=" + o.trace + " " +
                app + " " + mode + " " TESSERA_SPIRV_TEST_DIR " " + o.app_image, &log), 0) << log;
  EXPECT_EQ(run(std::string(TESSERA_BINARY) + " replay " + o.trace + " --arch desktop-imr,mali-g710-like --out " + o.out, &log), 0) << log;
  std::ifstream rf(o.out + "/reference/presented.json");
  if (rf) o.reference = nlohmann::json::parse(rf);
  std::ifstream sf(o.out + "/mali-g710-like/stats.json");
  if (sf) o.stats = nlohmann::json::parse(sf);
  return o;
}

TEST_F(VulkanCapture, OffscreenQuadIsExactAndItsCountsAreClosedForm) {
  const Offscreen o = capture_offscreen("quad");
  ASSERT_FALSE(o.reference.is_null());
  // No triangle edge but the shared diagonal passes through a row of pixel centres, and both triangles
  // have one colour (0.2, 0.4, 0.6: exact in 8 bits): the image is lavapipe's, byte for byte.
  EXPECT_EQ(o.reference.at("pixels_differing").get<uint64_t>(), 0u) << o.reference.dump();
  // ... and what lavapipe presented is what the application read back itself.
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> ours = tessera::read_png(o.out + "/frame.png", w, h);
  std::ifstream af(o.app_image, std::ios::binary);
  const std::string app((std::istreambuf_iterator<char>(af)), {});
  ASSERT_EQ(app.size(), size_t(64 * 48 * 4));
  ASSERT_EQ(ours.size(), app.size());
  EXPECT_EQ(0, std::memcmp(ours.data(), app.data(), app.size()));
  // Pixel centres (x + 0.5, y + 0.5) inside [8.1, 40.1) x [4.3, 20.3): x = 8..39, y = 4..19.
  const nlohmann::json& p = o.stats.at("passes").at(0);
  EXPECT_EQ(p.at("covered_pixels").get<uint64_t>(), 32u * 16u);
  EXPECT_EQ(p.at("fragments_shaded").get<uint64_t>(), 32u * 16u);
  EXPECT_EQ(p.at("primitives_in").get<uint64_t>(), 2u);
  EXPECT_EQ(p.at("vertices_fetched").get<uint64_t>(), 6u);
}

TEST_F(VulkanCapture, OffscreenTexturedMeshWithMsaaResolve) {
  const Offscreen o = capture_offscreen("mesh-msaa");
  ASSERT_FALSE(o.reference.is_null());
  // Coverage at 4x (standard sample positions) is the same; the values are not bit-exact: llvmpipe
  // filters bilinearly in 8-bit fixed point and Tessera in float, and the resolve averages the samples,
  // so a pixel may differ by one code, never more (docs/vulkan-capture.md).
  EXPECT_LE(o.reference.at("max_abs_difference").get<int>(), 1) << o.reference.dump();
  EXPECT_TRUE(o.reference.at("psnr_infinite").get<bool>() || o.reference.at("psnr_db").get<double>() >= 50.0) << o.reference.dump();
  const nlohmann::json& p = o.stats.at("passes").at(0);
  EXPECT_EQ(p.at("primitives_in").get<uint64_t>(), 2u);
}

#ifdef TESSERA_VK_PASSES
// tests/vulkan_apps/passes.cpp `compute`: a dispatch writes 4 quads' vertices into a storage buffer,
// a draw pulls them from it. Its colours depend on shared memory, barriers and atomics being right.
TEST_F(VulkanCapture, ComputeWritesAStorageBufferThatADrawReads) {
  const Offscreen o = capture_offscreen("compute", TESSERA_VK_PASSES);
  ASSERT_FALSE(o.reference.is_null());
  std::string info;
  ASSERT_EQ(run(std::string(TESSERA_BINARY) + " trace info " + o.trace, &info), 0) << info;
  EXPECT_NE(info.find("dispatches: 1\n"), std::string::npos) << info;
  EXPECT_NE(info.find("vk_pass0: compute, 1 dispatch(es)"), std::string::npos) << info;
  EXPECT_NE(info.find("(compute, entry main"), std::string::npos) << info;
  // Flat colours of exact 8-bit codes (red 51, green 30 + 60 g, blue 200) and no edge through a pixel
  // centre but the quads' diagonals (which cover each pixel once either way): byte-identical to lavapipe.
  EXPECT_EQ(o.reference.at("pixels_differing").get<uint64_t>(), 0u) << o.reference.dump();
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> ours = tessera::read_png(o.out + "/frame.png", w, h);
  ASSERT_EQ(w * h, 64u * 48u);
  for (uint32_t g = 0; g < 4; ++g) {  // the centre pixel of quad g
    const uint32_t x = 4 + 30 * (g % 2) + 12, y = 4 + 20 * (g / 2) + 8;
    const uint8_t* p = ours.data() + (size_t(y) * w + x) * 4;
    EXPECT_EQ(int(p[0]), 51) << g;
    EXPECT_EQ(int(p[1]), int(30 + 60 * g)) << g;
    EXPECT_EQ(int(p[2]), 200) << g;
  }
  // The compute pass: 4 workgroups of 64 invocations. The draw: 24 pulled vertices, 8 triangles, and
  // 4 x 24 x 16 pixel centres inside the quads.
  const nlohmann::json& c = o.stats.at("passes").at(0);
  EXPECT_EQ(c.at("workgroups").get<uint64_t>(), 4u);
  EXPECT_EQ(c.at("invocations").get<uint64_t>(), 256u);
  const nlohmann::json& p = o.stats.at("passes").at(1);
  EXPECT_EQ(p.at("primitives_in").get<uint64_t>(), 8u);
  EXPECT_EQ(p.at("vertices_fetched").get<uint64_t>(), 24u);
  EXPECT_EQ(p.at("covered_pixels").get<uint64_t>(), 4u * 24u * 16u);
  EXPECT_EQ(p.at("fragments_shaded").get<uint64_t>(), 4u * 24u * 16u);
}

// tests/vulkan_apps/passes.cpp `deferred`: a G-buffer subpass, then a lighting subpass reading it through
// input attachments, in one render pass.
TEST_F(VulkanCapture, DeferredSubpassesWithInputAttachments) {
  const Offscreen o = capture_offscreen("deferred", TESSERA_VK_PASSES);
  ASSERT_FALSE(o.reference.is_null());
  std::string info;
  ASSERT_EQ(run(std::string(TESSERA_BINARY) + " trace info " + o.trace, &info), 0) << info;
  EXPECT_NE(info.find("2 subpass(es), 2 draw(s)"), std::string::npos) << info;
  EXPECT_NE(info.find("color2(CLEAR/STORE)"), std::string::npos) << info;
  // Bound and reason in docs/vulkan-capture.md: the albedo is whole 8-bit codes, so the G-buffer's
  // albedo is the same; the lit value is a float product (smooth normals through RGBA16F, a normalize,
  // a dot product) that llvmpipe evaluates in another order (fused multiply-adds, vectorised
  // interpolation), so where it sits within a rounding error of a half code the stored byte is one off.
  // Never more than one code (measured: 266 of 3072 pixels).
  EXPECT_LE(o.reference.at("max_abs_difference").get<int>(), 1) << o.reference.dump();
  EXPECT_TRUE(o.reference.at("psnr_infinite").get<bool>() || o.reference.at("psnr_db").get<double>() >= 55.0) << o.reference.dump();
  // Subpass 0: the 24 x 24 grid, 2 triangles per cell; subpass 1: one triangle over the whole target,
  // every pixel shaded once. The grid covers NDC [-0.9, 0.9]^2 and no grid line crosses a pixel centre
  // at this size (its lines sit at x = 3.2 + 2.4 i, y = 2.4 + 1.8 j px), so its shaded pixels are the
  // centres inside: x in [3.2, 60.8) -> 3..60 (58 columns), y in [2.4, 45.6) -> 2..45 (44 rows).
  const nlohmann::json& p = o.stats.at("passes").at(0);
  EXPECT_EQ(p.at("primitives_in").get<uint64_t>(), 24u * 24u * 2u + 1u);
  EXPECT_EQ(p.at("vertices_fetched").get<uint64_t>(), 3u * (24u * 24u * 2u + 1u));
  EXPECT_EQ(p.at("fragments_shaded").get<uint64_t>(), 58u * 44u + 64u * 48u);
  EXPECT_EQ(p.at("covered_pixels").get<uint64_t>(), 64u * 48u);  // pixels covered in the pass: all of them
}

// tests/vulkan_apps/passes.cpp `formats`: vertex formats other than 32-bit floats, a strip, a fan, a
// primitive restart and a first instance, each drawing a flat 16 x 16 quad of exact 8-bit codes.
TEST_F(VulkanCapture, VertexFormatsStripsFansRestartAndFirstInstance) {
  const Offscreen o = capture_offscreen("formats", TESSERA_VK_PASSES);
  ASSERT_FALSE(o.reference.is_null());
  EXPECT_EQ(o.reference.at("pixels_differing").get<uint64_t>(), 0u) << o.reference.dump();
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> ours = tessera::read_png(o.out + "/frame.png", w, h);
  ASSERT_EQ(w * h, 64u * 48u);
  // The centre of each quad: strip (UNORM8 colour), fan (UINT code 40 | 220 << 8, SINT16 pair -90, 30),
  // restart strip's two quads, the list moved 40 px by instance 1's offset (instance 0's place is the strip's).
  const struct { uint32_t x, y; int r, g, b; } want[5] = {
      {12, 12, 200, 100, 50}, {32, 12, 40, 220, 120}, {12, 36, 10, 20, 30}, {32, 36, 250, 5, 200}, {52, 12, 200, 100, 50}};
  for (const auto& q : want) {
    const uint8_t* p = ours.data() + (size_t(q.y) * w + q.x) * 4;
    EXPECT_EQ(int(p[0]), q.r) << q.x << "," << q.y;
    EXPECT_EQ(int(p[1]), q.g) << q.x << "," << q.y;
    EXPECT_EQ(int(p[2]), q.b) << q.x << "," << q.y;
  }
  // 5 quads of 16 x 16 pixel centres, 2 triangles each (a strip or fan of 4 vertices is 2 triangles, the
  // restart cuts 9 indices into two such strips), each triangle 3 vertex references.
  const nlohmann::json& p = o.stats.at("passes").at(0);
  EXPECT_EQ(p.at("primitives_in").get<uint64_t>(), 10u);
  EXPECT_EQ(p.at("vertices_fetched").get<uint64_t>(), 30u);
  EXPECT_EQ(p.at("covered_pixels").get<uint64_t>(), 5u * 16u * 16u);
}

// tests/vulkan_apps/passes.cpp `state`: scissors, D16 depth, a BGRA8 target, gl_InstanceIndex with a first
// instance, scaled and packed vertex formats, buffer transfers replayed in order, and storage-buffer
// writes from vertex and fragment shaders, all of whole 8-bit codes with no edge on a pixel centre.
TEST_F(VulkanCapture, ScissorD16Bgra8InstanceIndexTransfersAndFragmentStores) {
  const Offscreen o = capture_offscreen("state", TESSERA_VK_PASSES);
  ASSERT_FALSE(o.reference.is_null());
  std::string info;
  ASSERT_EQ(run(std::string(TESSERA_BINARY) + " trace info " + o.trace, &info), 0) << info;
  EXPECT_NE(info.find("vk_pass0: color0(CLEAR/STORE) depth1(CLEAR/DONT_CARE), 1 subpass(es), 7 draw(s)"), std::string::npos) << info;
  EXPECT_EQ(o.reference.at("pixels_differing").get<uint64_t>(), 0u) << o.reference.dump();
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> ours = tessera::read_png(o.out + "/frame.png", w, h);
  ASSERT_EQ(w * h, 64u * 48u);
  auto px = [&](uint32_t x, uint32_t y) {
    const uint8_t* p = ours.data() + (size_t(y) * w + x) * 4;
    return std::array<int, 3>{p[0], p[1], p[2]};
  };
  using C = std::array<int, 3>;
  const C bg{0, 0, 0}, cut{85, 170, 255}, red{255, 0, 0}, green{0, 255, 0}, blue{0, 0, 255}, inst{170, 85, 85};
  // The dynamic scissor [5, 26) x [3, 20): its corners inside, their neighbours outside.
  EXPECT_EQ(px(5, 3), cut);
  EXPECT_EQ(px(25, 19), cut);
  EXPECT_EQ(px(4, 3), bg);
  EXPECT_EQ(px(5, 2), bg);
  EXPECT_EQ(px(26, 19), bg);
  EXPECT_EQ(px(25, 20), bg);
  // The pipeline's static scissor [27, 34) x [3, 12).
  EXPECT_EQ(px(27, 3), cut);
  EXPECT_EQ(px(33, 11), cut);
  EXPECT_EQ(px(26, 5), bg);
  EXPECT_EQ(px(34, 5), bg);
  EXPECT_EQ(px(30, 12), bg);
  // D16: green's depth is below red's by less than one 16-bit code, so where they overlap the LESS
  // test fails and red stays (a 32-bit float depth would show green); blue is 10 codes in front.
  EXPECT_EQ(px(46, 8), red);
  EXPECT_EQ(px(56, 10), green);
  EXPECT_EQ(px(45, 16), blue);
  EXPECT_EQ(px(38, 4), red);
  // gl_InstanceIndex counts from the first instance (2): 20 and 30 px right, instance 3 also 8 px down
  // by its per-instance offset (written by the transfers); instance 0's and 1's places stay empty.
  EXPECT_EQ(px(25, 28), inst);
  EXPECT_EQ(px(35, 36), inst);
  EXPECT_EQ(px(5, 28), bg);
  EXPECT_EQ(px(15, 28), bg);
  // The second pass shows what the shaders wrote: 220 fragments counted by atomicAdd (the centres of
  // the triangle (40, 26), (62, 26), (40, 46): row k holds floor(20.95 - 1.1 k) + 1 of them, k = 0..19),
  // the stores at the covered pixel (40, 26) but not at the helper lane (61, 26), and the atomic maximum
  // of vertex index + 16 x instance index: vertex 29 of instance 3 = 77.
  uint32_t centres = 0;
  for (int k = 0; k < 20; ++k) centres += uint32_t(std::floor(20.95 - 1.1 * k)) + 1;
  ASSERT_EQ(centres, 220u);
  EXPECT_EQ(px(8, 40), (C{int(centres), 100, 77}));
  // Counters: 5 quads of 2 triangles, the instanced quad twice, the counted triangle.
  const nlohmann::json& p = o.stats.at("passes").at(0);
  EXPECT_EQ(p.at("primitives_in").get<uint64_t>(), 2u * 5u + 2u * 2u + 1u);
  // The counted fragments' buffer traffic: each stores one word and runs one atomicAdd (4 bytes read,
  // 4 written); no helper lane adds any. Since session 11 (vtx11) the vertex stage's atomicMax counts too,
  // 4 B read and 4 B written per vertex invocation: Tessera shades vertices 0 .. first + count - 1 of each
  // draw once per instance (passes.cpp's draws: first 0, 0, 6, 12, 18, 24 x 2 instances, 30; count 6 but
  // 3 for the last): 6 + 6 + 12 + 18 + 24 + 2 x 30 + 33 = 159 invocations, 636 B of each.
  const uint64_t vertex_invocations = 6 + 6 + 12 + 18 + 24 + 2 * 30 + 33;
  EXPECT_EQ(p.at("buffer_bytes_written").get<uint64_t>(), uint64_t(centres) * (4u + 4u) + vertex_invocations * 4u);
  EXPECT_EQ(p.at("buffer_bytes_read").get<uint64_t>(), uint64_t(centres) * 4u + vertex_invocations * 4u);
  // Buffer DRAM (mali-g710-like, 64-B lines), by hand: since session 12 the vertex stage reports its
  // atomics' addresses too, so every buffer byte of the pass has one and the pass is costed by lines
  // (vtx11, without them: 4808 B by the footprint and per-byte rules). The stats buffer's words 0 (vmax)
  // and 1 (frags) are in its line 0: read from DRAM once (64 B; the vertex stage's read misses, the
  // fragments' hit L2 after it) and dirtied by both stages' atomics. The stores: pixel (x, y) writes byte
  // 8 + 4 (64 y + x), row y's line 4y + 2 for x = 40..45 and 4y + 3 for x = 46..61; row k = y - 26 of the
  // triangle holds x = 40 .. 40 + floor(20.95 - 1.1 k), which reaches 46 for k <= 13: 14 x 2 + 6 x 1 = 34
  // lines, so 35 dirty lines written back once: 2240 B. The 7 draws' uniform blocks, 2 fresh lines each:
  // 7 x 128 = 896 B. 64 + 2240 + 896 = 3200 B.
  EXPECT_EQ(p.at("uniform_reads").at("dram_bytes").get<uint64_t>(), 7u * 128u);
  EXPECT_EQ(p.at("dram_bytes").at("buffer").get<uint64_t>(), 64u + 35u * 64u + 7u * 128u);
  // Depth: D16 is 2 bytes per pixel in the attachment list.
  EXPECT_EQ(p.at("attachments").at(1).at("format").get<std::string>(), "D16");
  EXPECT_EQ(p.at("attachments").at(0).at("format").get<std::string>(), "BGRA8");
}

// The same frame through dynamic rendering (vkCmdBeginRendering): the same image, exactly.
TEST_F(VulkanCapture, DynamicRenderingFrameEqualsLavapipe) {
  const Offscreen o = capture_offscreen("dynamic", TESSERA_VK_PASSES);
  ASSERT_FALSE(o.reference.is_null());
  std::string info;
  ASSERT_EQ(run(std::string(TESSERA_BINARY) + " trace info " + o.trace, &info), 0) << info;
  EXPECT_NE(info.find("vk_pass0: color0(CLEAR/STORE), 1 subpass(es), 4 draw(s)"), std::string::npos) << info;
  EXPECT_EQ(o.reference.at("pixels_differing").get<uint64_t>(), 0u) << o.reference.dump();
  EXPECT_EQ(o.stats.at("passes").at(0).at("covered_pixels").get<uint64_t>(), 5u * 16u * 16u);
}
#endif
#endif

}  // namespace
