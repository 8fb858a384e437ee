// Shading shared by the workloads: tone mapping against published check values and the light window
// that makes range culling exact.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "sim/pipeline.h"
#include "sim/texture.h"

#include "workloads/lighting.h"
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

// The tone map's fragment shader runs four pixels at once with SSE/FMA where built with them; each lane
// must equal the scalar definition bit for bit: exposure, NaN -> 0, +-Inf -> 1e4, max(0), then
// tonemap_aces_hill. Inputs: random magnitudes over the whole float range of both signs, denormals,
// zeros, NaN and both infinities, at three exposures.
TEST(Tonemap, FourWideShaderMatchesTheScalarDefinitionIncludingNanAndInf) {
#if !(defined(__FMA__) && defined(__AVX__))
  GTEST_SKIP() << "built without FMA+AVX: the shader has no four-wide path, it is the scalar code";
#endif
#if defined(TESSERA_SANITIZED)
  GTEST_SKIP() << "sanitizer build (-O1): GCC does not contract the scalar code into the FMAs the vector path uses";
#endif
  TextureDesc d;
  d.name = "hdr";
  d.format = Format::RGBA32F;
  d.width = 2;
  d.height = 2;
  Texture t(d);
  const float specials[] = {std::numeric_limits<float>::quiet_NaN(), INFINITY, -INFINITY, 0.0f, -0.0f,
                            std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::max(), -1.0f, 0.18f};
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> exponent(-45.0f, 38.0f);
  auto value = [&] {
    if (rng() % 4 == 0) return specials[rng() % std::size(specials)];
    const float v = std::exp2(exponent(rng)) * (0.5f + float(rng() % 1000) / 1000.0f);
    return rng() % 8 == 0 ? -v : v;
  };
  const FragmentShader* fs = tonemap_aces_hill_fs();
  int checked = 0;
  for (float exposure : {1.0f, 0.37f, 1e30f}) {
    TonemapUniforms u;
    u.exposure = exposure;
    ShaderResources res;
    res.uniforms = reinterpret_cast<const uint8_t*>(&u);
    res.uniform_bytes = sizeof u;
    res.textures[0] = &t;
    for (int iter = 0; iter < 20000; ++iter) {
      glm::vec4 in[4];
      for (int lane = 0; lane < 4; ++lane) {
        in[lane] = glm::vec4(value(), value(), value(), 1.0f);
        t.store(0, 0, uint32_t(lane & 1), uint32_t(lane >> 1), 0, in[lane]);
      }
      SampleContext sampling;
      FragmentQuad q;
      q.live = 0xF;
      q.res = &res;
      q.sampling = &sampling;
      fs->run(q);
      for (int lane = 0; lane < 4; ++lane) {
        glm::vec3 rgb = glm::vec3(in[lane]) * exposure;
        for (int i = 0; i < 3; ++i) {
          if (!std::isfinite(rgb[i])) rgb[i] = std::isnan(rgb[i]) ? 0.0f : 1e4f;
          rgb[i] = std::min(rgb[i], 1e4f);  // the curve is saturated there; beyond ~1e19 it would give NaN
        }
        const glm::vec3 want = tonemap_aces_hill(glm::max(rgb, 0.0f));
        const glm::vec3 got(q.color[0][lane]);
        ASSERT_EQ(std::memcmp(&got, &want, sizeof want), 0)
            << "input " << in[lane].x << "," << in[lane].y << "," << in[lane].z << " exposure " << exposure << ": got "
            << got.x << "," << got.y << "," << got.z << " want " << want.x << "," << want.y << "," << want.z;
        for (int i = 0; i < 3; ++i) ASSERT_TRUE(got[i] >= 0.0f && got[i] <= 1.0f) << "display stays in [0, 1]";
        ++checked;
      }
      EXPECT_EQ(sampling.texel_fetches, 4u);
    }
  }
  EXPECT_EQ(checked, 3 * 20000 * 4);
  // The limit changes nothing below overflow: from 1e4 on, the curve gives exactly 1 in every channel.
  for (float big : {1e4f, 3e4f, 65504.0f, 1e8f, 1e15f})
    for (const glm::vec3 c : {glm::vec3(1.0f), glm::vec3(1.0f, 0.0f, 0.0f), glm::vec3(0.0f, 0.0f, 1.0f), glm::vec3(0.5f, 1.0f, 0.0f)})
      EXPECT_EQ(tonemap_aces_hill(big * c / std::max(c.x, std::max(c.y, c.z))), glm::vec3(1.0f)) << big;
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

TEST(Lighting, GgxMatchesTheClosedFormWhenLightAndViewFollowTheNormal) {
  // L = V = N: H = N, so D = 1 / (pi a^2), the visibility term is 0.5 / (1 + 1), Fresnel is f0 and the
  // window is 1 - (d / range)^4, squared.
  const float range = 10.0f, d = 3.0f;
  const std::vector<GpuLight> lights = pack_lights({make_light(LightType::Point, glm::vec3(0.0f, d, 0.0f), range)});
  SurfacePoint s;
  s.position = glm::vec3(0.0f);
  s.normal = s.view = {0.0f, 1.0f, 0.0f};
  s.albedo = {0.8f, 0.4f, 0.2f};
  s.metallic = 0.25f;
  s.roughness = 0.6f;
  glm::vec3 r;
  ASSERT_TRUE(shade_light(lights[0], s, r));
  const double pi = 3.14159265358979, a = 0.6 * 0.6, a2 = a * a;
  const double D = 1.0 / (pi * a2), vis = 0.25;
  const double w = 1.0 - std::pow(d / range, 4.0);
  const double atten = w * w / (d * d);
  const double color[3] = {7.0, 7.0 * 0.8, 7.0 * 0.6};
  for (int c = 0; c < 3; ++c) {
    const double f0 = 0.04 * (1.0 - s.metallic) + s.albedo[c] * s.metallic;
    const double diffuse = (1.0 - f0) * (1.0 - s.metallic) * s.albedo[c] / pi;
    const double expected = (diffuse + f0 * D * vis) * color[c] * atten;
    EXPECT_NEAR(r[c], expected, 1e-6 * expected) << "channel " << c;
  }
}

TEST(Lighting, TheEightWideLightLoopSumsExactlyWhatSingleLightsGive) {
  // 37 lights (groups of eight with a partial last group): points, spots and a directional light, some in
  // range, some behind the surface, some out of range, one with infinite range. shade_lights must add,
  // in ascending order, exactly the radiance shade_light gives for each light on its own.
  std::vector<WorldLight> world;
  for (int i = 0; i < 37; ++i) {
    const float a = float(i) * 0.7f;
    const LightType type = i == 5 ? LightType::Directional : (i % 3 == 0 ? LightType::Spot : LightType::Point);
    const float range = i == 11 ? 0.0f : 1.0f + float(i % 7);
    WorldLight w = make_light(type, glm::vec3(3.0f * std::cos(a), float(i % 5) - 2.0f, 3.0f * std::sin(a)), range);
    w.direction = glm::normalize(glm::vec3(std::sin(a), -1.0f, std::cos(a)));
    world.push_back(w);
  }
  const std::vector<GpuLight> lights = pack_lights(world);
  const uint32_t n = uint32_t(lights.size());
  const uint32_t padded = (n + kLightCullPad - 1) / kLightCullPad * kLightCullPad;
  std::vector<float> soa(4 * size_t(padded), 0.0f);
  for (uint32_t i = 0; i < padded; ++i) soa[3 * padded + i] = -1.0f;
  for (uint32_t i = 0; i < n; ++i) {
    const float range = lights[i].position_range.w;
    soa[i] = lights[i].position_range.x;
    soa[padded + i] = lights[i].position_range.y;
    soa[2 * padded + i] = lights[i].position_range.z;
    soa[3 * padded + i] = range > 0.0f ? range * range * 1.001f : INFINITY;
  }
  LightSet ls;
  ls.lights = lights.data();
  ls.x = soa.data();
  ls.y = soa.data() + padded;
  ls.z = soa.data() + 2 * padded;
  ls.range2 = soa.data() + 3 * padded;
  ls.count = n;
  std::vector<uint32_t> odd;
  for (uint32_t i = 1; i < n; i += 2) odd.push_back(i);

  for (int p = 0; p < 6; ++p) {
    SurfacePoint s;
    s.position = glm::vec3(0.5f * float(p) - 1.0f, 0.2f * float(p), -0.3f * float(p));
    s.normal = glm::normalize(glm::vec3(0.1f * float(p), 1.0f, -0.2f));
    s.view = glm::normalize(glm::vec3(0.3f, 1.0f, 0.5f * float(p)));
    s.albedo = {0.9f, 0.5f, 0.1f};
    s.metallic = 0.2f * float(p % 5);
    s.roughness = 0.15f + 0.15f * float(p);
    for (const bool listed : {false, true}) {
      glm::vec3 expected(0.0f);
      uint32_t useful = 0;
      const uint32_t count = listed ? uint32_t(odd.size()) : n;
      for (uint32_t k = 0; k < count; ++k) {
        glm::vec3 r;
        if (shade_light(lights[listed ? odd[k] : k], s, r)) {
          expected += r;
          ++useful;
        }
      }
      Counters c;
      const glm::vec3 got = shade_lights(ls, listed ? odd.data() : nullptr, count, s, c);
      EXPECT_EQ(got, expected) << "point " << p << (listed ? " (list)" : "");
      EXPECT_EQ(c.lights_evaluated, count);
      EXPECT_EQ(c.lights_zero_contribution, count - useful);
      EXPECT_GT(useful, 0u) << "the case must exercise contributing lights";
      EXPECT_LT(useful, count) << "and rejected ones";
      // The same loop with a buffer read sink: the same radiance and counts, and every counted byte
      // reported once at an address inside its buffer (list at 0x30000, cull arrays at 0x20000, records
      // at 0x10000; a record's address is its light's: 64 B x index).
      struct Reads final : TexelSink {
        uint64_t bytes = 0, bad = 0, list = 0, cull = 0, records = 0;
        std::vector<uint64_t> record_index;
        uint64_t cull_end = 0, list_end = 0, records_end = 0;
        Reads() { wants_buffer_reads = true; }
        void on_texels(const uint64_t*, uint32_t, uint32_t) override {}
        void on_buffer_reads(const uint64_t* a, uint32_t count, uint32_t b) override {
          for (uint32_t i = 0; i < count; ++i) {
            bytes += b;
            if (a[i] >= 0x30000 && a[i] + b <= list_end) list += b;
            else if (a[i] >= 0x20000 && a[i] + b <= cull_end) cull += b;
            else if (a[i] >= 0x10000 && a[i] + b <= records_end && b == sizeof(GpuLight)) records += b, record_index.push_back((a[i] - 0x10000) / b);
            else ++bad;
          }
        }
      } reads;
      LightSet lsa = ls;
      lsa.lights_address = 0x10000, lsa.cull_address = 0x20000, lsa.padded = padded;
      reads.records_end = 0x10000 + uint64_t(n) * sizeof(GpuLight);
      reads.cull_end = 0x20000 + 16ull * padded;
      reads.list_end = 0x30000 + 4ull * odd.size();
      Counters ca;
      const glm::vec3 with_sink = shade_lights(lsa, listed ? odd.data() : nullptr, count, s, ca, false, &reads, 0x30000);
      EXPECT_EQ(with_sink, got);
      EXPECT_EQ(ca.buffer_bytes_read, c.buffer_bytes_read);
      EXPECT_EQ(reads.bytes, c.buffer_bytes_read);
      EXPECT_EQ(reads.bad, 0u);
      EXPECT_EQ(reads.list, listed ? 4ull * count : 0ull);
      EXPECT_EQ(reads.cull, 16ull * count);
      EXPECT_EQ(reads.records, c.buffer_bytes_read - reads.list - reads.cull);
      for (uint64_t i : reads.record_index)
        if (listed) EXPECT_EQ(i % 2, 1u) << "a listed loop reads only its lights' records";
    }
  }
}

// The light loop's range pre-test, SSE2 on every x86-64 machine and AVX-512 where the CPU has it, against
// the scalar test light by light: the same masks for random lights and points, lights on the range
// sphere's edge, behind the surface, directional (infinite range), NaN positions, and every count 1..64
// (partial vector groups).
TEST(Lighting, RangePreTestPathsMatchTheScalarTest) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> coord(-20.0f, 20.0f), radius(0.0f, 15.0f);
  const uint32_t n = 64 + 2 * kLightCullPad;
  std::vector<float> x(n), y(n), z(n), r2(n);
  LightSet ls;
  ls.x = x.data();
  ls.y = y.data();
  ls.z = z.data();
  ls.range2 = r2.data();
  ls.count = n;
  bool ran[3] = {false, false, false};
  for (int iter = 0; iter < 4000; ++iter) {
    const glm::vec3 p(coord(rng), coord(rng), coord(rng));
    const glm::vec3 nrm = glm::normalize(glm::vec3(coord(rng), coord(rng), coord(rng)) + glm::vec3(1e-3f));
    for (uint32_t i = 0; i < n; ++i) {
      x[i] = coord(rng);
      y[i] = coord(rng);
      z[i] = coord(rng);
      r2[i] = radius(rng) * radius(rng);
      switch (rng() % 8) {
        case 0: r2[i] = INFINITY; break;  // directional
        case 1: {  // exactly on the sphere's edge (d2 == r2 is outside: strict <)
          const float dx = x[i] - p.x, dy = y[i] - p.y, dz = z[i] - p.z;
          r2[i] = dx * dx + dy * dy + dz * dz;
          break;
        }
        case 2: x[i] = std::numeric_limits<float>::quiet_NaN(); break;
        case 3: {  // in the surface's plane: dot(n, l - p) == 0 within rounding
          x[i] = p.x;
          y[i] = p.y;
          z[i] = p.z;
          break;
        }
        default: break;
      }
    }
    const uint32_t m = 1 + uint32_t(iter % 64), base = uint32_t(rng() % kLightCullPad);
    uint64_t want_range = 0, want_front = 0;
    ASSERT_TRUE(light_pre_test(PreTestPath::Scalar, ls, base, m, p, nrm, want_range, want_front));
    for (PreTestPath path : {PreTestPath::Sse2, PreTestPath::Avx512}) {
      uint64_t range = 0, front = 0;
      if (!light_pre_test(path, ls, base, m, p, nrm, range, front)) continue;
      ran[int(path)] = true;
      ASSERT_EQ(range, want_range) << "path " << int(path) << " m " << m;
      ASSERT_EQ(front, want_front) << "path " << int(path) << " m " << m;
    }
  }
#if defined(__SSE2__)
  EXPECT_TRUE(ran[1]) << "built with SSE2: the SSE2 path must exist";
#endif
  if (!ran[2]) GTEST_SKIP() << "this CPU (or build) has no AVX-512: only the SSE2 path was compared";
}
