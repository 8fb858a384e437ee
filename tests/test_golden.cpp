// Golden images: small renders of the default scene and real scenes compared with stored PNGs.
// Tolerance and its reason: the pipeline is deterministic on one build, but another compiler, -march
// (FMA contraction), libm or JPEG/PNG decoder may move a shaded value by a few 8-bit steps; structural
// errors (a wrong fill rule, a lost light, a flipped normal map) move whole regions. So each image must
// have PSNR >= 40 dB against its golden, and at most 0.5% of pixels may differ by more than 8/255 in a
// channel. Regenerate after an intended change with TESSERA_UPDATE_GOLDEN=1 (writes tests/golden/).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "analysis/image_io.h"
#include "test_support.h"

namespace {

struct Golden {
  const char* name;
  const char* scene;  // relative to the scenes folder; empty = embedded default scene
  const char* flags;
};

const Golden kGoldens[] = {
    {"default_camera0", "", "--camera 0"},
    {"default_framed", "", ""},
    {"damaged_helmet", "DamagedHelmet/glTF-Binary/DamagedHelmet.glb", ""},
    {"alpha_blend_mode", "AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb", ""},
    {"stained_glass_lamp", "StainedGlassLamp/glTF-JPG-PNG/StainedGlassLamp.gltf", ""},
    {"duck", "Duck/glTF-Binary/Duck.glb", "--lights 16"},
};

class GoldenImage : public ::testing::TestWithParam<Golden> {};

TEST_P(GoldenImage, MatchesWithinTolerance) {
  const Golden& g = GetParam();
  std::string scene_flag;
  if (*g.scene) {
    const std::string path = tessera::test::scene_path(g.scene);
    TESSERA_REQUIRE_SCENE(path);
    scene_flag = " --scene '" + path + "'";
  }
  const std::string dir = tessera::test::tmp_dir(std::string("golden_") + g.name);
  const std::string cmd = std::string(TESSERA_BINARY) + " run" + scene_flag + " --width 192 --height 108 " + g.flags +
                          " --out '" + dir + "' > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  uint32_t w = 0, h = 0;
  std::vector<uint8_t> img = tessera::read_png(dir + "/frame.png", w, h);
  const std::string golden = std::string(TESSERA_SOURCE_DIR) + "/tests/golden/" + g.name + ".png";
  if (std::getenv("TESSERA_UPDATE_GOLDEN")) {
    std::filesystem::create_directories(std::filesystem::path(golden).parent_path());
    tessera::write_png(golden, w, h, img.data());
    GTEST_SKIP() << "golden written: " << golden;
  }
  ASSERT_TRUE(std::filesystem::exists(golden)) << "missing golden " << golden << " (run with TESSERA_UPDATE_GOLDEN=1)";
  uint32_t gw = 0, gh = 0;
  std::vector<uint8_t> ref = tessera::read_png(golden, gw, gh);
  ASSERT_EQ(w, gw);
  ASSERT_EQ(h, gh);
  double se = 0.0;
  size_t off_pixels = 0;
  for (size_t p = 0; p < size_t(w) * h; ++p) {
    bool off = false;
    for (int c = 0; c < 3; ++c) {
      int d = int(img[p * 4 + c]) - int(ref[p * 4 + c]);
      se += double(d) * d;
      off |= std::abs(d) > 8;
    }
    off_pixels += off;
  }
  const double mse = se / (double(w) * h * 3);
  const double psnr = mse > 0 ? 10.0 * std::log10(255.0 * 255.0 / mse) : 99.0;
  EXPECT_GE(psnr, 40.0) << g.name << ": compare " << dir << "/frame.png with " << golden << "\nreproduce: " << cmd;
  EXPECT_LE(double(off_pixels), 0.005 * w * h) << g.name << ": " << off_pixels << " pixels off by more than 8/255";
}

INSTANTIATE_TEST_SUITE_P(Scenes, GoldenImage, ::testing::ValuesIn(kGoldens),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
