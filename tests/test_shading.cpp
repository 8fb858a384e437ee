// Shading shared by the workloads: tone mapping against published check values and the light window
// that makes range culling exact.
#include <gtest/gtest.h>

#include <cmath>

#include "workloads/post.h"
#include "workloads/shading.h"

using namespace tessera;

TEST(Tonemap, AcesHillMatchesCheckValues) {
  // ../shared/reference/techniques.md, column "Hill(x/0.6)" (three.js scales its input by 1/0.6).
  const std::pair<float, float> grey[] = {{0.18f, 0.21311f}, {1.0f, 0.76340f}, {4.0f, 0.95224f}};
  for (auto [x, expected] : grey) {
    glm::vec3 y = tonemap_aces_hill(glm::vec3(x));
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(y[c], expected, 2e-4f) << "x = " << x << " channel " << c;
  }
  EXPECT_EQ(tonemap_aces_hill(glm::vec3(0.0f)), glm::vec3(0.0f));
  EXPECT_EQ(tonemap_aces_hill(glm::vec3(1e6f)), glm::vec3(1.0f)) << "saturates";
}

namespace {

WorldLight make_light(LightType type, glm::vec3 pos, float range) {
  WorldLight w;
  w.light.type = type;
  w.light.color = {1.0f, 0.8f, 0.6f};
  w.light.intensity = 7.0f;
  w.light.range = range;
  w.light.inner_cone_rad = 0.3f;
  w.light.outer_cone_rad = 0.6f;
  w.position = pos;
  w.direction = glm::normalize(glm::vec3(0.2f, -1.0f, 0.1f));
  return w;
}

}  // namespace

TEST(Lighting, WindowReachesZeroAtTheRange) {
  const std::vector<GpuLight> lights = pack_lights({make_light(LightType::Point, glm::vec3(0.0f), 2.0f)});
  SurfacePoint s;
  s.normal = {0.0f, 1.0f, 0.0f};
  s.view = {0.0f, 1.0f, 0.0f};
  s.albedo = glm::vec3(1.0f);
  s.metallic = 0.0f;
  s.roughness = 0.5f;
  glm::vec3 r;
  s.position = {0.0f, -1.999f, 0.0f};
  ASSERT_TRUE(shade_light(lights[0], s, r));
  EXPECT_LT(r.x, 1e-4f) << "continuous at the range";
  s.position = {0.0f, -2.0f, 0.0f};
  EXPECT_FALSE(shade_light(lights[0], s, r)) << "nothing at or past the range, so range culling is exact";
  // lights_touching keeps exactly the lights whose sphere reaches the box.
  EXPECT_EQ(lights_touching(lights, glm::vec3(1.9f, -1, -1), glm::vec3(3, 1, 1)).size(), 1u);
  EXPECT_EQ(lights_touching(lights, glm::vec3(2.1f, -1, -1), glm::vec3(3, 1, 1)).size(), 0u);
}
