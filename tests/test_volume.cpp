// Volumetrics (workloads/volume/): the media file, the march's closed forms (Beer-Lambert, L + T = 1,
// single scattering against an independent integral), the counters, stress cases, OpenVDB grids, and
// the command line (skips, default media, bad input).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "sim/common.h"
#include "test_support.h"
#include "workloads/volume/raymarch.h"

#ifdef TESSERA_HAVE_OPENVDB
#include <openvdb/openvdb.h>
#endif

using namespace tessera;
using tessera::test::tmp_dir;

namespace {

constexpr double kPi = 3.14159265358979323846;

Media parse(const std::string& text) { return parse_media_text(text, "m.toml", "."); }

std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// A ray along +x from the origin.
VolRay ray_x(float t_end) {
  VolRay r;
  r.o = glm::vec3(0.0f);
  r.d = glm::vec3(1.0f, 0.0f, 0.0f);
  r.t_end = t_end;
  return r;
}

// One homogeneous box medium from x = a to x = b around the ray.
GpuMedia box_medium(float a, float b, float sigma_a, float sigma_s, float g = 0.0f) {
  Media m;
  DensityVolume v;
  v.min = {a, -10.0f, -10.0f};
  v.max = {b, 10.0f, 10.0f};
  v.sigma_a = sigma_a;
  v.sigma_s = sigma_s;
  v.g = g;
  m.volumes.push_back(v);
  return pack_media(m);
}

struct MarchResult {
  glm::vec3 L{0.0f};
  float T = 1.0f;
  Counters c;
};
MarchResult march(const GpuMedia& m, const VolRay& r, uint32_t steps, float ambient = 0.0f,
                  const std::vector<GpuLight>& lights = {}, uint32_t shadow_steps = 0, float jitter = 0.5f) {
  MarchResult out;
  march_media(m, r, steps, shadow_steps, jitter, ambient, 1e-4f, 1000.0f, lights.empty() ? nullptr : lights.data(),
              uint32_t(lights.size()), GridSampler{}, out.c, out.L, out.T);
  return out;
}

}  // namespace

// ---- Media file ----

TEST(Media, ParsesTheContractExample) {
  const Media m = parse(R"(
[[fog]]
sigma_a = 0.01
sigma_s = 0.02
g = 0.3
emission = [0.0, 0.0, 0.0]
height_falloff = 0.0
base_height_m = 0.0
[[volume]]
shape = "box"
min = [-1.0, 0.0, -1.0]
max = [1.0, 3.0, 1.0]
density = 1.0
sigma_a = 0.5
sigma_s = 2.0
g = 0.0
emission = [0.0, 0.0, 0.0]
noise = { frequency = 1.5, octaves = 4, seed = 1 }
[[volume]]
shape = "sphere"
center = [0.0, 1.0, 0.0]
radius = 2.0
density = 3.0
[clouds]
bottom_m = 1500.0
top_m = 4000.0
coverage = 0.5
type = 0.5
sigma_s = 0.05
sigma_a = 0.0
wind = [10.0, 0.0, 0.0]
)");
  ASSERT_EQ(m.fog.size(), 1u);
  EXPECT_FLOAT_EQ(m.fog[0].sigma_s, 0.02f);
  EXPECT_FLOAT_EQ(m.fog[0].g, 0.3f);
  ASSERT_EQ(m.volumes.size(), 2u);
  EXPECT_EQ(m.volumes[0].shape, VolumeShape::Box);
  EXPECT_TRUE(m.volumes[0].noise);
  EXPECT_EQ(m.volumes[0].noise_octaves, 4u);
  EXPECT_FLOAT_EQ(m.volumes[0].max.y, 3.0f);
  EXPECT_EQ(m.volumes[1].shape, VolumeShape::Sphere);
  EXPECT_FLOAT_EQ(m.volumes[1].radius, 2.0f);
  ASSERT_TRUE(m.clouds.has_value());
  EXPECT_FLOAT_EQ(m.clouds->top_m, 4000.0f);
  EXPECT_FLOAT_EQ(m.clouds->wind.x, 10.0f);
  EXPECT_TRUE(parse("").empty());
}

TEST(Media, BadInputNamesFileLineAndKey) {
  struct Case {
    const char* text;
    const char* expect;
  };
  const Case cases[] = {
      {"[[fog]]\nsigma_a = 0.1\ncolour = 1\n", "m.toml:3: fog: unknown key 'colour'"},
      {"[[fog]]\nsigma_s = -0.1\n", "m.toml:2: fog.sigma_s = -0.1: a coefficient must be non-negative"},
      {"[[volume]]\ndensity = -1\n", "m.toml:2: volume.density = -1: density must be non-negative"},
      {"[[volume]]\nsigma_a = -2\n", "m.toml:2: volume.sigma_a"},
      {"[[fog]]\ng = 1.5\n", "m.toml:2: fog.g = 1.5"},
      {"[[volume]]\nmin = [0, 0, 0]\nmax = [1, 0, 1]\n", "m.toml:1: volume: min must be below max"},
      {"[[volume]]\nshape = \"box\"\nradius = 1\n", "m.toml:3: volume.radius: only for shape = \"sphere\""},
      {"[[volume]]\nshape = \"cone\"\n", "m.toml:2: volume.shape = 'cone'"},
      {"[clouds]\nbottom_m = 3000\ntop_m = 2000\n", "m.toml:1: clouds: top_m must be above bottom_m"},
      {"[haze]\nx = 1\n", "m.toml:1: unknown table 'haze'"},
      {"[[fog]]\nsigma_a = \"a lot\"\n", "m.toml:2: fog.sigma_a: expected a number"},
      {"[[volume]]\nemission = [1, 2]\n", "m.toml:2: volume.emission: expected an array of three numbers"},
      {"[[volume]]\nnoise = { frequency = 0 }\n", "volume.noise.frequency"},
      {"[[volume]]\ngrid = \"density\"\n", "m.toml:2: volume.grid: needs volume.vdb"},
      {"[[fog]\n", "m.toml:1:"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.text);
    EXPECT_NE(e.find(c.expect), std::string::npos) << "got: '" << e << "' for:\n" << c.text;
    EXPECT_EQ(e.find('\n'), std::string::npos) << "one line: " << e;
  }
  // A missing grid file names the media file's line and the missing path.
  const std::string e = error_of("[[volume]]\nvdb = \"nope.vdb\"\n");
  EXPECT_NE(e.find("m.toml:2: volume.vdb:"), std::string::npos) << e;
}

// ---- Phase function ----

TEST(Volume, HenyeyGreensteinIntegratesToOneAndStaysFiniteAtTheTraps) {
  for (float g : {-0.9f, -0.5f, 0.0f, 0.3f, 0.8f, 0.9f}) {
    // Over the sphere: 2 pi integral over cos of p(cos), Simpson with 20000 intervals.
    const int n = 20000;
    double sum = 0.0;
    for (int i = 0; i <= n; ++i) {
      const double c = -1.0 + 2.0 * i / n;
      const double w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
      sum += w * hg_phase(float(c), g);
    }
    EXPECT_NEAR(2.0 * kPi * sum * (2.0 / n) / 3.0, 1.0, 2e-4) << "g = " << g;
  }
  EXPECT_NEAR(hg_phase(0.3f, 0.0f), 1.0 / (4.0 * kPi), 1e-7);
  // The peak (1 + g) / (4 pi (1 - g)^2) at g = 0.99 is 1584 (techniques.md).
  EXPECT_NEAR(hg_phase(1.0f, 0.99f), 1.99 / (4.0 * kPi * 1e-4), 0.5);
  for (float g : {0.999f, -0.999f, 1.0f, -1.0f})
    for (float c : {-1.0f, -0.5f, 0.0f, 0.999f, 1.0f}) {
      const float p = hg_phase(c, g);
      EXPECT_TRUE(std::isfinite(p) && p >= 0.0f) << "g " << g << " cos " << c << " -> " << p;
    }
  // g = +-1 is clamped to +-0.999: the forward peak is 1.6e5, finite (and beyond fp16).
  EXPECT_NEAR(hg_phase(1.0f, 1.0f), 1.999 / (4.0 * kPi * 1e-6), 200.0);
}

// ---- The march's closed forms ----

TEST(Volume, HomogeneousTransmittanceIsBeerLambert) {
  // Box from x = 1 to x = 4 (3 m), sigma_t = 0.8: T = exp(-2.4) for any step count.
  const GpuMedia m = box_medium(1.0f, 4.0f, 0.3f, 0.5f);
  for (uint32_t steps : {1u, 3u, 16u, 257u}) {
    const MarchResult r = march(m, ray_x(10.0f), steps);
    EXPECT_NEAR(r.T, std::exp(-2.4), 2e-6 * steps) << steps << " steps";
  }
  // A ray ending inside the box: 1.5 m of medium.
  EXPECT_NEAR(march(m, ray_x(2.5f), 8).T, std::exp(-0.8 * 1.5), 1e-6);
  // Ray missing the medium: T = 1, L = 0, no steps.
  VolRay miss = ray_x(10.0f);
  miss.o = {0.0f, 50.0f, 0.0f};
  const MarchResult r = march(m, miss, 16);
  EXPECT_EQ(r.T, 1.0f);
  EXPECT_EQ(r.c.march_steps, 0u);
  // Fog with a height falloff: the closed-form optical depth against a fine Riemann sum.
  FogLayer f;
  f.sigma_a = 0.1f;
  f.sigma_s = 0.2f;
  f.height_falloff = 0.5f;
  f.base_height_m = 1.0f;
  const glm::vec3 p(0.0f, 0.5f, 0.0f), d = glm::normalize(glm::vec3(1.0f, 2.0f, 0.5f));
  double tau = 0.0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double s = (i + 0.5) * 10.0 / n;
    tau += 0.3 * std::exp(-0.5 * (0.5 + d.y * s - 1.0)) * (10.0 / n);
  }
  EXPECT_NEAR(fog_optical_depth(f, p, d, 10.0), tau, 1e-6 * tau);
  // Horizontal ray: exactly sigma_t exp(-k (y - b)) len.
  EXPECT_NEAR(fog_optical_depth(f, p, {1.0f, 0.0f, 0.0f}, 3.0), 0.3 * std::exp(0.25) * 3.0, 1e-6);
}

TEST(Volume, AlbedoOneUnitAmbientConservesEnergyForAnyStepCount) {
  // With sigma_a = 0 and a unit ambient the exact answer is L = 1 - T; the naive S dt step gives
  // L + T = 1.37 at tau = 1 (techniques.md).
  for (float tau : {0.01f, 0.5f, 1.0f, 5.0f, 40.0f})
    for (uint32_t steps : {1u, 2u, 5u, 64u, 1000u}) {
      const GpuMedia m = box_medium(1.0f, 3.0f, 0.0f, tau / 2.0f);
      const MarchResult r = march(m, ray_x(5.0f), steps, 1.0f);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(r.L[c] + r.T, 1.0f, 1e-4f) << "tau " << tau << " steps " << steps;
    }
  // The naive form for comparison (what integrate_step replaces): L += T S dt overshoots.
  float L = 0.0f, T = 1.0f;
  T *= std::exp(-1.0f);
  L += 1.0f * 1.0f * 1.0f;
  EXPECT_NEAR(L + T, 1.37f, 0.01f);
}

namespace {
// Single scattering along the ray x in [0, D] from an isotropic point light of intensity I at q in a
// homogeneous medium (sigma_s, sigma_t, HG g), by composite Simpson in double: the reference.
double single_scatter_reference(double D, const glm::dvec3& q, double I, double sigma_s, double sigma_t, double g, int n) {
  auto f = [&](double t) {
    const glm::dvec3 x(t, 0.0, 0.0);
    const glm::dvec3 to_l = q - x;
    const double dl = glm::length(to_l);
    const double c = to_l.x / dl;  // dot(direction to the light, ray direction)
    const double g2 = g * g;
    const double ph = (1 - g2) / (4 * kPi * std::pow(1 + g2 - 2 * g * c, 1.5));
    return std::exp(-sigma_t * t) * sigma_s * ph * I / (dl * dl) * std::exp(-sigma_t * dl);
  };
  double s = f(0) + f(D);
  for (int i = 1; i < n; ++i) s += (i % 2 ? 4 : 2) * f(D * i / n);
  return s * (D / n) / 3.0;
}
}  // namespace

TEST(Volume, SingleScatteringFromAPointLightMatchesTheConvergedIntegral) {
  // Homogeneous fog (falloff 0: the shadow ray's optical depth in closed form), a point light of
  // infinite range off the ray, the ray ending at x = 10.
  Media media;
  FogLayer f;
  f.sigma_a = 0.05f;
  f.sigma_s = 0.15f;
  f.g = 0.5f;
  f.height_falloff = 0.0f;
  media.fog.push_back(f);
  const GpuMedia m = pack_media(media);
  WorldLight wl;
  wl.light.type = LightType::Point;
  wl.light.intensity = 20.0f;
  wl.light.range = 0.0f;
  wl.position = {4.0f, 1.5f, 0.5f};
  const std::vector<GpuLight> lights = pack_lights({wl});
  const double ref = single_scatter_reference(10.0, glm::dvec3(4.0, 1.5, 0.5), 20.0, 0.15, 0.2, 0.5, 200000);
  double prev_err = 1e9;
  for (uint32_t steps : {8u, 32u, 128u, 1024u}) {
    const MarchResult r = march(m, ray_x(10.0f), steps, 0.0f, lights);
    const double err = std::abs(double(r.L.x) - ref) / ref;
    RecordProperty("rel_error_steps_" + std::to_string(steps), std::to_string(err));
    std::printf("single scattering: %4u steps, relative error %.3g\n", steps, err);
    EXPECT_LT(err, prev_err * 1.01) << "error shrinks with steps";
    prev_err = err;
  }
  EXPECT_LT(prev_err, 2e-3) << "1024 steps converge";
}

TEST(Volume, HeterogeneousMarchConvergesToTheFineMarch) {
  Media media;
  DensityVolume v;
  v.min = {1.0f, -2.0f, -2.0f};
  v.max = {6.0f, 2.0f, 2.0f};
  v.sigma_a = 0.0f;  // albedo 1, so L + T = 1 checks the heterogeneous march too
  v.sigma_s = 1.6f;
  v.noise = true;
  v.noise_frequency = 1.3f;
  media.volumes.push_back(v);
  const GpuMedia m = pack_media(media);
  VolRay r = ray_x(8.0f);
  r.o = {0.0f, 0.3f, 0.2f};
  const MarchResult ref = march(m, r, 16384, 1.0f);
  double prev = 1e9;
  for (uint32_t steps : {4u, 16u, 64u, 256u}) {
    const MarchResult a = march(m, r, steps, 1.0f);
    const double err = std::abs(double(a.T) - double(ref.T)) + std::abs(double(a.L.x) - double(ref.L.x));
    std::printf("heterogeneous: %4u steps, |dT| + |dL| = %.3g\n", steps, err);
    EXPECT_LT(err, prev);
    prev = err;
    EXPECT_NEAR(a.L.x + a.T, 1.0f, 1e-4f) << "albedo 1 holds in heterogeneous media too";
  }
  EXPECT_LT(prev, 1e-3);
}

// ---- Counters ----

TEST(Volume, MarchStepsAndEarlyExitsAreExact) {
  // Two disjoint boxes on the ray: steps per segment, none outside.
  Media media;
  for (float a : {1.0f, 5.0f}) {
    DensityVolume v;
    v.min = {a, -1.0f, -1.0f};
    v.max = {a + 1.0f, 1.0f, 1.0f};
    v.sigma_a = 0.1f;
    v.sigma_s = 0.0f;
    media.volumes.push_back(v);
  }
  const GpuMedia m = pack_media(media);
  EXPECT_EQ(march(m, ray_x(10.0f), 12).c.march_steps, 24u);
  EXPECT_EQ(march(m, ray_x(3.0f), 12).c.march_steps, 12u) << "the ray ends before the second box";
  EXPECT_EQ(march(m, ray_x(0.5f), 12).c.march_steps, 0u);
  // A directional light: every primary sample in a scattering box marches shadow_steps through it.
  const GpuMedia s = box_medium(1.0f, 2.0f, 0.0f, 0.5f);
  WorldLight sun;
  sun.light.type = LightType::Directional;
  sun.direction = {0.0f, -1.0f, 0.0f};
  const std::vector<GpuLight> lights = pack_lights({sun});
  const MarchResult r = march(s, ray_x(10.0f), 10, 0.0f, lights, 7);
  EXPECT_EQ(r.c.march_steps, 10u + 10u * 7u);
  EXPECT_EQ(r.c.early_exits, 0u);
  // density 1e6: the first step exits.
  const GpuMedia dense = box_medium(1.0f, 2.0f, 1e6f, 1e6f);
  const MarchResult d = march(dense, ray_x(10.0f), 32, 1.0f);
  EXPECT_EQ(d.c.early_exits, 1u);
  EXPECT_EQ(d.c.march_steps, 1u);
  EXPECT_TRUE(std::isfinite(d.L.x));
  EXPECT_NEAR(d.L.x, 0.5f, 1e-4f) << "albedo 1/2: L = 1/2 (1 - T)";
}

// ---- Stress ----

TEST(Volume, StressCasesStayFinite) {
  // sigma_t -> 0: the limit S dt, no 0/0.
  for (float st : {0.0f, 1e-30f, 1e-12f, 1e-7f}) {
    glm::vec3 L(0.0f);
    float T = 1.0f;
    integrate_step(L, T, glm::vec3(2.0f), st, 0.5f);
    EXPECT_TRUE(std::isfinite(L.x) && std::isfinite(T));
    EXPECT_NEAR(L.x, 1.0f, 1e-6f);
  }
  // Emission only (no extinction): L = emission x length.
  Media em;
  DensityVolume v;
  v.min = {1.0f, -1.0f, -1.0f};
  v.max = {3.0f, 1.0f, 1.0f};
  v.sigma_a = v.sigma_s = 0.0f;
  v.emission = {0.5f, 0.25f, 0.0f};
  em.volumes.push_back(v);
  const MarchResult e = march(pack_media(em), ray_x(10.0f), 7);
  EXPECT_NEAR(e.L.x, 1.0f, 1e-6f);
  EXPECT_NEAR(e.L.y, 0.5f, 1e-6f);
  EXPECT_EQ(e.T, 1.0f);
  // Step size -> 0 (many steps over a tiny segment), g = +-1 with a light.
  WorldLight pl;
  pl.light.type = LightType::Point;
  pl.light.intensity = 5.0f;
  pl.position = {1.5f, 0.0f, 0.0f};  // on the ray: the capped 1/d^2 keeps the sample finite
  const std::vector<GpuLight> lights = pack_lights({pl});
  for (float g : {-1.0f, -0.999f, 0.999f, 1.0f}) {
    const MarchResult r = march(box_medium(1.0f, 1.0f + 1e-5f, 0.1f, 0.9f, g), ray_x(10.0f), 1024, 0.0f, lights);
    EXPECT_TRUE(std::isfinite(r.L.x) && std::isfinite(r.T)) << g;
  }
  // Camera inside a medium (and the medium crossing the near plane): the segment starts at the camera.
  VolRay inside = ray_x(2.0f);
  inside.o = {2.0f, 0.0f, 0.0f};
  const MarchResult in = march(box_medium(1.0f, 3.0f, 0.5f, 0.0f), inside, 8);
  EXPECT_NEAR(in.T, std::exp(-0.5 * 1.0), 1e-6) << "1 m of medium from the camera to the box's face";
  // Inside a sphere.
  Media sph;
  DensityVolume s;
  s.shape = VolumeShape::Sphere;
  s.center = {0.0f, 0.0f, 0.0f};
  s.radius = 2.0f;
  s.sigma_a = 0.25f;
  s.sigma_s = 0.0f;
  sph.volumes.push_back(s);
  EXPECT_NEAR(march(pack_media(sph), ray_x(10.0f), 4).T, std::exp(-0.5), 1e-6);
}

// ---- OpenVDB ----

TEST(Volume, OpenVdbGridIsReadAndMarched) {
#ifndef TESSERA_HAVE_OPENVDB
  GTEST_SKIP() << "built without OpenVDB (libopenvdb-dev): .vdb media cannot be tested";
#else
  openvdb::initialize();
  const std::string dir = tmp_dir("volume_vdb");
  // A 10 x 4 x 4 block of density 0.5 with 0.25 m voxels, from world (1, -0.5, -0.5).
  openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(0.0f);
  g->setName("density");
  g->setTransform(openvdb::math::Transform::createLinearTransform(0.25));
  auto acc = g->getAccessor();
  for (int z = -2; z < 2; ++z)
    for (int y = -2; y < 2; ++y)
      for (int x = 4; x < 14; ++x) acc.setValue(openvdb::Coord(x, y, z), 0.5f);
  // Index i's voxel spans world [0.25 (i - 0.5), 0.25 (i + 0.5)].
  {
    openvdb::GridPtrVec grids_out{g};
    openvdb::io::File(dir + "/smoke.vdb").write(grids_out);
  }
  std::ofstream(dir + "/media.toml") << "[[volume]]\nvdb = \"smoke.vdb\"\ngrid = \"density\"\nsigma_a = 0.4\nsigma_s = 0.0\n";
  const Media m = load_media_file(dir + "/media.toml");
  ASSERT_EQ(m.volumes.size(), 1u);
  ASSERT_TRUE(m.volumes[0].grid);
  const DenseGrid& dg = *m.volumes[0].grid;
  EXPECT_EQ(dg.dims, glm::uvec3(10, 4, 4));
  EXPECT_NEAR(dg.world_min.x, 0.875f, 1e-6f);
  EXPECT_NEAR(dg.world_max.x, 3.375f, 1e-6f);
  EXPECT_NEAR(dg.world_min.y, -0.625f, 1e-6f);
  // Marched through the host sampler: density 0.5 x sigma_a 0.4 over 2.5 m.
  const GpuMedia gm = pack_media(m);
  std::vector<const DenseGrid*> grids{&dg};
  MarchResult r;
  march_media(gm, ray_x(10.0f), 16, 0, 0.5f, 0.0f, 1e-4f, 1000.0f, nullptr, 0, GridSampler{nullptr, &grids}, r.c, r.L, r.T);
  EXPECT_NEAR(r.T, std::exp(-0.5 * 0.4 * 2.5), 1e-5);
  // Missing grid, wrong type: bad input naming the file.
  std::ofstream(dir + "/bad.toml") << "[[volume]]\nvdb = \"smoke.vdb\"\ngrid = \"temperature\"\n";
  try {
    load_media_file(dir + "/bad.toml");
    ADD_FAILURE() << "missing grid accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no grid 'temperature' (grids: density)"), std::string::npos) << e.what();
  }
  openvdb::Vec3SGrid::Ptr vg = openvdb::Vec3SGrid::create();
  vg->setName("vel");
  {
    openvdb::GridPtrVec grids_out{vg};
    openvdb::io::File(dir + "/vel.vdb").write(grids_out);
  }
  std::ofstream(dir + "/vel.toml") << "[[volume]]\nvdb = \"vel.vdb\"\ngrid = \"vel\"\n";
  try {
    load_media_file(dir + "/vel.toml");
    ADD_FAILURE() << "vector grid accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not a float grid"), std::string::npos) << e.what();
  }
  // The same medium through the command line: the grid as a 3D texture in the raymarch.
  const std::string out = dir + "/run";
  const std::string cmd = std::string(TESSERA_BINARY) + " run --width 32 --height 18 --eye 2,0,6 --target 2,0,0 --effects raymarch" +
                          " --set raymarch.resolution=full --media '" + dir + "/media.toml' --out '" + out + "' > /dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  std::ifstream sf(out + "/stats.json");
  const nlohmann::json s = nlohmann::json::parse(sf);
  bool found = false;
  for (const auto& p : s["passes"])
    if (p["name"] == "raymarch") {
      found = true;
      EXPECT_GT(p["march_steps"].get<uint64_t>(), 0u);
    }
  EXPECT_TRUE(found);
#endif
}

// libopenvdb was three quarters of every process's dynamic-linking start-up: the executable must not
// load it (the .vdb reader is a module opened on the first grid; the test above goes through it).
TEST(Volume, ExecutableDoesNotLoadOpenVdbAtStartUp) {
  // glibc's loader lists what it would load and exits (what ldd does).
  const std::string cmd = "LD_TRACE_LOADED_OBJECTS=1 " + std::string(TESSERA_BINARY) + " 2>&1";
  FILE* f = popen(cmd.c_str(), "r");
  ASSERT_NE(f, nullptr) << cmd;
  std::string libs;
  char buf[4096];
  for (size_t n; (n = fread(buf, 1, sizeof buf, f)) > 0;) libs.append(buf, n);
  ASSERT_EQ(pclose(f), 0) << cmd;
  ASSERT_NE(libs.find("libc.so"), std::string::npos) << libs;  // the listing worked
  EXPECT_EQ(libs.find("libopenvdb"), std::string::npos) << libs;
}

// ---- Command line ----

namespace {
nlohmann::json run_stats(const std::string& name, const std::string& args) {
  const std::string dir = tmp_dir(name);
  std::filesystem::remove_all(dir);
  const std::string cmd = std::string(TESSERA_BINARY) + " run --width 48 --height 27 --camera 0 --workload clustered" + args +
                          " --out '" + dir + "' > /dev/null 2>&1";
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << cmd;
  std::ifstream f(dir + "/stats.json");
  if (!f) return {};
  return nlohmann::json::parse(f);
}
const nlohmann::json* find_pass(const nlohmann::json& s, const std::string& name) {
  for (const auto& p : s["passes"])
    if (p["name"] == name) return &p;
  return nullptr;
}
}  // namespace

TEST(Volume, CommandLineSkipsWithoutMediaAndRendersTheDefaultMedia) {
  // --media none: no volumetric pass runs; culled_passes says why.
  const nlohmann::json none = run_stats("volume_cli_none", " --effects raymarch,froxels,clouds --media none");
  for (const char* p : {"raymarch", "froxels_inject", "clouds"}) EXPECT_EQ(find_pass(none, p), nullptr) << p;
  int skipped = 0;
  for (const auto& c : none["culled_passes"])
    if (c["reason"].get<std::string>().find("no participating media") != std::string::npos ||
        c["reason"].get<std::string>().find("no cloud layer") != std::string::npos)
      ++skipped;
  EXPECT_EQ(skipped, 3) << none["culled_passes"].dump();
  // The default scene's own media: fog and smoke marched, clouds drawn.
  const nlohmann::json def =
      run_stats("volume_cli_default", " --effects froxels,clouds --frames 2 --set clouds.steps=16 --set froxels.grid=40x24x16");
  for (const char* p : {"froxels_inject", "froxels_integrate", "froxels_apply", "clouds", "clouds_composite"})
    EXPECT_NE(find_pass(def, p), nullptr) << p;
  if (const nlohmann::json* inj = find_pass(def, "froxels_inject")) {
    EXPECT_EQ((*inj)["froxel_grid_bytes"].get<uint64_t>(), 2ull * 40 * 24 * 16 * 8) << "grid and history, RGBA16F";
    EXPECT_GE((*inj)["march_steps"].get<uint64_t>(), 40ull * 24 * 16) << "fog fills every froxel";
  }
  if (const nlohmann::json* c = find_pass(def, "clouds")) {
    EXPECT_GT((*c)["noise_texture_bytes"].get<uint64_t>(), 0u);
  }
  EXPECT_EQ(find_pass(def, "clouds_noise"), nullptr) << "the noise is made once per run, in the first frame";
  // Listed as froxels,clouds, the clouds (stage sky) still composite before the fog in front of them.
  std::vector<std::string> order;
  for (const auto& p : def["passes"]) order.push_back(p["name"]);
  const auto at = [&](const char* n) { return std::find(order.begin(), order.end(), n) - order.begin(); };
  EXPECT_LT(at("clouds_composite"), at("froxels_inject"));
  // Bad media: one line naming the file and line, exit 2, no output.
  const std::string dir = tmp_dir("volume_cli_bad");
  std::ofstream(dir + "/bad.toml") << "[[fog]]\nsigma_s = -1\n";
  std::filesystem::remove_all(dir + "/out");
  const std::string cmd = std::string(TESSERA_BINARY) + " run --width 16 --height 16 --effects raymarch --media '" + dir +
                          "/bad.toml' --out '" + dir + "/out' 2>'" + dir + "/err.txt'";
  const int rc = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 2) << cmd;
  EXPECT_FALSE(std::filesystem::exists(dir + "/out"));
  std::ifstream ef(dir + "/err.txt");
  std::string line, all;
  int lines = 0;
  while (std::getline(ef, line)) all += line, ++lines;
  EXPECT_EQ(lines, 1) << all;
  EXPECT_NE(all.find("bad.toml:2: fog.sigma_s = -1"), std::string::npos) << all;
}

TEST(Volume, CommandLineCountsAreExactForFogAndSkipEmptyFroxels) {
  const std::string dir = tmp_dir("volume_cli_counts");
  // Fog only: every pixel's ray is one segment of `steps` steps, every froxel one evaluation; the fog's
  // shadow optical depth is closed form, so no shadow steps.
  std::ofstream(dir + "/fog.toml") << "[[fog]]\nsigma_s = 0.02\nsigma_a = 0.01\nheight_falloff = 0.2\n";
  const nlohmann::json s = run_stats("volume_cli_counts_fog", " --effects raymarch,froxels --media '" + dir +
                                                                  "/fog.toml' --set raymarch.resolution=full --set raymarch.steps=4 --set froxels.grid=8x6x4");
  const nlohmann::json* rm = find_pass(s, "raymarch");
  const nlohmann::json* fi = find_pass(s, "froxels_inject");
  ASSERT_TRUE(rm && fi);
  EXPECT_EQ((*rm)["march_steps"].get<uint64_t>(), 48ull * 27 * 4);
  EXPECT_EQ((*rm)["early_exits"].get<uint64_t>(), 0u);
  EXPECT_EQ((*fi)["march_steps"].get<uint64_t>(), 8ull * 6 * 4);
  // One small sphere far from most froxels: the others are written empty without an evaluation.
  std::ofstream(dir + "/ball.toml") << "[[volume]]\nshape = \"sphere\"\ncenter = [0.0, 1.5, 6.0]\nradius = 0.5\n";
  const nlohmann::json b = run_stats("volume_cli_counts_ball", " --effects froxels --media '" + dir +
                                                                   "/ball.toml' --set froxels.grid=16x9x8 --set froxels.shadow_steps=0");
  const nlohmann::json* bi = find_pass(b, "froxels_inject");
  ASSERT_TRUE(bi);
  const uint64_t n = bi->value("march_steps", uint64_t(0));
  EXPECT_GT(n, 0u);
  EXPECT_LT(n, 16ull * 9 * 8 / 4) << "most froxels are outside the sphere";
}

TEST(Volume, ImagesAndCountersDoNotDependOnThreads) {
  std::string exr[2];
  nlohmann::json stats[2];
  for (int t = 0; t < 2; ++t) {
    const std::string name = "volume_cli_threads" + std::to_string(t + 1);
    stats[t] = run_stats(name, " --effects raymarch,froxels,clouds --frames 2 --set froxels.grid=16x9x8 --set clouds.steps=8"
                               " --threads " + std::to_string(t + 1));
    std::ifstream f(tmp_dir(name) + "/frame.exr", std::ios::binary);
    exr[t].assign(std::istreambuf_iterator<char>(f), {});
  }
  EXPECT_FALSE(exr[0].empty());
  EXPECT_EQ(exr[0], exr[1]);
  for (const char* p : {"raymarch", "froxels_inject", "clouds"}) {
    const nlohmann::json *a = find_pass(stats[0], p), *b = find_pass(stats[1], p);
    ASSERT_TRUE(a && b) << p;
    EXPECT_EQ((*a)["march_steps"], (*b)["march_steps"]) << p;
    EXPECT_EQ((*a)["texel_fetches"], (*b)["texel_fetches"]) << p;
  }
}
