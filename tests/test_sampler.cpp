// Textures and sampling: filtering values, wrap modes, LOD selection, mip generation, texel counting and
// address reporting, cube faces. Expected values are worked out by hand from the Vulkan rules.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <set>
#include <vector>

#include "sim/common.h"
#include "sim/sampler.h"

using namespace tessera;

namespace {

Texture make_texture(uint32_t w, uint32_t h, uint32_t levels = 1, Format f = Format::RGBA32F, uint32_t layers = 1,
                     bool cube = false) {
  TextureDesc d;
  d.name = "test";
  d.format = f;
  d.width = w;
  d.height = h;
  d.mip_levels = levels;
  d.layers = layers;
  d.cube = cube;
  return Texture(d);
}

template <class F>
void fill(Texture& t, uint32_t level, uint32_t layer, F value) {
  for (uint32_t y = 0; y < t.height(level); ++y)
    for (uint32_t x = 0; x < t.width(level); ++x) t.store(level, layer, x, y, 0, value(x, y));
}

SamplerDesc sampler(Filter f, MipFilter m = MipFilter::None, Wrap w = Wrap::Repeat) {
  SamplerDesc s;
  s.mag = s.min = f;
  s.mip = m;
  s.wrap_u = s.wrap_v = s.wrap_w = w;
  return s;
}

struct RecordingSink : TexelSink {
  std::vector<uint64_t> addresses;
  int calls = 0;
  uint32_t texel_bytes = 0;
  void on_texels(const uint64_t* a, uint32_t n, uint32_t bytes) override {
    addresses.insert(addresses.end(), a, a + n);
    ++calls;
    texel_bytes = bytes;
  }
};

// A quad whose uv advances by (dx per pixel in x) and (dy per pixel in y) from uv0.
void quad(glm::vec2 uv0, glm::vec2 dx, glm::vec2 dy, glm::vec2 out[4]) {
  out[0] = uv0;
  out[1] = uv0 + dx;
  out[2] = uv0 + dy;
  out[3] = uv0 + dx + dy;
}

// A 256x256 chain whose every level holds its own index, so the sampled value is the level chosen.
Texture level_index_chain() {
  Texture t = make_texture(256, 256, 0);
  for (uint32_t l = 0; l < t.levels(); ++l) fill(t, l, 0, [&](uint32_t, uint32_t) { return glm::vec4(float(l)); });
  return t;
}

}  // namespace

// ---- textures -----------------------------------------------------------------------------------

TEST(Texture, ValidatesDescriptions) {
  EXPECT_EQ(full_mip_count(256, 256), 9u);
  EXPECT_EQ(full_mip_count(1, 1), 1u);
  EXPECT_EQ(full_mip_count(5, 3), 3u);
  EXPECT_EQ(full_mip_count(1024, 1), 11u);
  EXPECT_EQ(make_texture(256, 64, 0).levels(), 9u);  // 0 = full chain

  auto rejects = [](TextureDesc d, const std::string& needle) {
    d.name = "albedo";
    try {
      Texture t(d);
      ADD_FAILURE() << "accepted " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("albedo"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  TextureDesc d;
  d.width = 0;
  rejects(d, "width 0");
  d.width = 16385;
  rejects(d, "16385");
  d = {};
  d.height = 0;
  rejects(d, "height 0");
  d = {};
  d.samples = 3;
  rejects(d, "samples 3");
  d = {};
  d.width = d.height = 8;
  d.mip_levels = 5;
  rejects(d, "mip_levels 5");
  d = {};
  d.width = d.height = 8;
  d.samples = 4;
  d.mip_levels = 2;
  rejects(d, "1 mip level");
  d = {};
  d.cube = true;
  d.width = 8;
  d.height = 4;
  d.layers = 6;
  rejects(d, "square");
  d.height = 8;
  d.layers = 5;
  rejects(d, "layers 5");
  d = {};
  d.layers = 0;
  rejects(d, "layers 0");

  d = {};
  d.width = 16384;
  d.height = 1;
  d.samples = 8;
  EXPECT_NO_THROW(Texture{d});
}

TEST(Texture, LayoutClearsAndUpload) {
  TextureDesc d;
  d.name = "rt";
  d.format = Format::RGBA16F;
  d.width = 5;
  d.height = 3;
  d.layers = 2;
  d.mip_levels = 0;
  Texture t(d);
  EXPECT_EQ(t.levels(), 3u);
  EXPECT_EQ(t.level_size_bytes(0), 2u * 5 * 3 * 8);
  EXPECT_EQ(t.level_size_bytes(1), 2u * 2 * 1 * 8);
  EXPECT_EQ(t.level_size_bytes(2), 2u * 1 * 1 * 8);
  EXPECT_EQ(t.size_bytes(), t.level_size_bytes(0) + t.level_size_bytes(1) + t.level_size_bytes(2));
  EXPECT_EQ(t.offset(1, 0, 0, 0), t.level_size_bytes(0));
  t.clear_color({0.5f, -1.0f, 2.0f, 1.0f}, 1);
  for (uint32_t layer = 0; layer < 2; ++layer)
    for (uint32_t x = 0; x < 2; ++x) EXPECT_EQ(t.load(1, layer, x, 0), glm::vec4(0.5f, -1.0f, 2.0f, 1.0f));
  EXPECT_EQ(t.load(0, 0, 0, 0), glm::vec4(0.0f));  // other levels untouched

  std::vector<uint8_t> texels(5 * 3 * 8, 0);
  encode_color(Format::RGBA16F, {0.25f, 0, 0, 1}, &texels[(2 * 5 + 4) * 8]);
  t.upload(0, 1, texels.data(), texels.size());
  EXPECT_EQ(t.load(0, 1, 4, 2), glm::vec4(0.25f, 0, 0, 1));
  EXPECT_THROW(t.upload(0, 1, texels.data(), texels.size() - 1), InputError);
  EXPECT_THROW(t.upload(0, 2, texels.data(), texels.size()), InputError);
  EXPECT_THROW(t.upload(3, 0, texels.data(), texels.size()), InputError);
}

TEST(Texture, DepthStencilClearHonoursAspects) {
  TextureDesc d;
  d.name = "depth";
  d.format = Format::D24S8;
  d.width = 300;
  d.height = 200;  // large enough for the parallel path
  d.samples = 4;
  Texture t(d);
  auto word = [&](uint32_t x, uint32_t y, uint32_t s) {
    uint32_t w;
    std::memcpy(&w, t.data(t.offset(0, 0, x, y, s)), 4);
    return w;
  };
  t.clear_depth_stencil(1.0f, 0x5A);
  EXPECT_EQ(word(0, 0, 0), 0x5AFFFFFFu);
  EXPECT_EQ(word(299, 199, 3), 0x5AFFFFFFu);
  t.clear_depth_stencil(0.0f, 0x00, true, false);  // depth only
  EXPECT_EQ(word(17, 33, 2), 0x5A000000u);
  t.clear_depth_stencil(1.0f, 0x11, false, true);  // stencil only
  EXPECT_EQ(word(299, 0, 1), 0x11000000u);
  EXPECT_EQ(t.load_depth(5, 5, 1), 0.0f);

  d.format = Format::D32F;
  Texture z(d);
  z.clear_depth_stencil(0.75f, 0);
  EXPECT_EQ(z.load_depth(299, 199, 3), 0.75f);
  z.clear_depth_stencil(0.25f, 0, false, true);  // no stencil aspect: nothing to do
  EXPECT_EQ(z.load_depth(0, 0, 0), 0.75f);
}

TEST(Texture, MipsAverageInLinearSpace) {
  // A 4x4 checker of 0 and 1: every 2x2 block averages to 0.5.
  auto checker = [](uint32_t x, uint32_t y) { return glm::vec4(float((x + y) & 1)); };
  Texture f = make_texture(4, 4, 0);
  fill(f, 0, 0, checker);
  f.generate_mips();
  for (uint32_t l = 1; l < 3; ++l)
    for (uint32_t y = 0; y < f.height(l); ++y)
      for (uint32_t x = 0; x < f.width(l); ++x) EXPECT_EQ(f.load(l, 0, x, y), glm::vec4(0.5f));

  Texture u = make_texture(4, 4, 0, Format::RGBA8);
  fill(u, 0, 0, checker);
  u.generate_mips();
  EXPECT_EQ(u.data(u.offset(1, 0, 1, 1))[0], 128);  // 0.5 * 255 = 127.5 -> 128

  // sRGB: 0 and 255 average to linear 0.5, which encodes to 188, not 128.
  Texture s = make_texture(4, 4, 0, Format::RGBA8_SRGB);
  fill(s, 0, 0, checker);
  s.generate_mips();
  const uint8_t* p = s.data(s.offset(1, 0, 0, 1));
  EXPECT_EQ(p[0], 188);
  EXPECT_EQ(p[3], 128);  // alpha linear
}

TEST(Texture, MipsOddSizesAndLayers) {
  // 3x3 -> 1x1 averages the top-left 2x2 (the odd column/row is dropped).
  Texture t = make_texture(3, 3, 0);
  fill(t, 0, 0, [](uint32_t x, uint32_t y) { return glm::vec4(float(x + 3 * y)); });
  t.generate_mips();
  EXPECT_EQ(t.levels(), 2u);
  EXPECT_EQ(t.load(1, 0, 0, 0).x, (0.0f + 1 + 3 + 4) / 4);

  // 1x4 -> 1x2 -> 1x1: the single column is clamped (used twice).
  Texture c = make_texture(1, 4, 0);
  fill(c, 0, 0, [](uint32_t, uint32_t y) { return glm::vec4(float(y)); });
  c.generate_mips();
  EXPECT_EQ(c.load(1, 0, 0, 0).x, 0.5f);
  EXPECT_EQ(c.load(1, 0, 0, 1).x, 2.5f);
  EXPECT_EQ(c.load(2, 0, 0, 0).x, 1.5f);

  // Layers are filtered independently.
  Texture a = make_texture(8, 8, 0, Format::RGBA32F, 3);
  for (uint32_t layer = 0; layer < 3; ++layer)
    fill(a, 0, layer, [&](uint32_t, uint32_t) { return glm::vec4(float(layer + 1)); });
  a.generate_mips();
  for (uint32_t layer = 0; layer < 3; ++layer) EXPECT_EQ(a.load(3, layer, 0, 0), glm::vec4(float(layer + 1)));
}

TEST(Texture, MipsIdenticalForAnyThreadCount) {
  auto build = [] {
    Texture t = make_texture(512, 384, 0, Format::RGBA8_SRGB, 2);
    std::mt19937 rng(7);
    for (size_t i = 0; i < t.level_size_bytes(0); ++i) t.data(0)[i] = uint8_t(rng());
    t.generate_mips();
    t.clear_color({0.3f, 0.6f, 0.9f, 1.0f}, 1);  // parallel clear of a large level too
    return std::vector<uint8_t>(t.data(0), t.data(0) + t.size_bytes());
  };
  const std::vector<uint8_t> parallel = build();
  std::vector<uint8_t> serial;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    serial = build();
  }
  EXPECT_TRUE(parallel == serial);
}

// ---- filtering ----------------------------------------------------------------------------------

TEST(Sampler, NearestAndBilinearOn2x2) {
  Texture t = make_texture(2, 2);
  fill(t, 0, 0, [](uint32_t x, uint32_t y) { return glm::vec4(float(1 + x + 2 * y), 0, 0, 1); });
  SampleContext ctx;
  const SamplerDesc nearest = sampler(Filter::Nearest);
  EXPECT_EQ(sample_lod(t, nearest, {0.25f, 0.25f}, 0, 0, ctx).x, 1.0f);
  EXPECT_EQ(sample_lod(t, nearest, {0.75f, 0.25f}, 0, 0, ctx).x, 2.0f);
  EXPECT_EQ(sample_lod(t, nearest, {0.25f, 0.75f}, 0, 0, ctx).x, 3.0f);
  EXPECT_EQ(sample_lod(t, nearest, {0.99f, 0.51f}, 0, 0, ctx).x, 4.0f);
  EXPECT_EQ(ctx.texel_fetches, 4u);

  const SamplerDesc linear = sampler(Filter::Linear, MipFilter::None, Wrap::ClampToEdge);
  ctx = {};
  EXPECT_EQ(sample_lod(t, linear, {0.5f, 0.5f}, 0, 0, ctx).x, 2.5f);     // centre: all four equally
  EXPECT_EQ(sample_lod(t, linear, {0.25f, 0.25f}, 0, 0, ctx).x, 1.0f);   // a texel centre is exact
  EXPECT_EQ(sample_lod(t, linear, {0.375f, 0.25f}, 0, 0, ctx).x, 1.25f); // 3/4 of 1 + 1/4 of 2
  EXPECT_EQ(sample_lod(t, linear, {0.5f, 0.375f}, 0, 0, ctx).x, 0.75f * 1.5f + 0.25f * 3.5f);
  EXPECT_EQ(ctx.texel_fetches, 16u);
}

TEST(Sampler, BilinearOn4x4IsExactOnALinearFunction) {
  // Bilinear filtering reproduces a function linear in x and y anywhere inside the texel centres.
  Texture t = make_texture(4, 4);
  fill(t, 0, 0, [](uint32_t x, uint32_t y) { return glm::vec4(float(x) + 4.0f * float(y), float(x), float(y), 1); });
  const SamplerDesc linear = sampler(Filter::Linear);
  SampleContext ctx;
  EXPECT_NEAR(sample_lod(t, linear, {0.3f, 0.6f}, 0, 0, ctx).x, 0.7f + 4.0f * 1.9f, 1e-5);
  EXPECT_EQ(sample_lod(t, linear, {0.5f, 0.5f}, 0, 0, ctx).x, 7.5f);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> inside(0.125f, 0.875f);
  for (int i = 0; i < 200; ++i) {
    const glm::vec2 uv(inside(rng), inside(rng));
    const glm::vec4 v = sample_lod(t, linear, uv, 0, 0, ctx);
    const float x = uv.x * 4 - 0.5f, y = uv.y * 4 - 0.5f;
    EXPECT_NEAR(v.x, x + 4 * y, 1e-4);
    EXPECT_NEAR(v.y, x, 1e-5);
    EXPECT_NEAR(v.z, y, 1e-5);
  }
}

TEST(Sampler, WrapModes) {
  Texture t = make_texture(4, 4);
  fill(t, 0, 0, [](uint32_t x, uint32_t y) { return glm::vec4(float(x), float(y), 0, 1); });
  SampleContext ctx;
  struct Case {
    Wrap w;
    float at_minus_quarter, at_one_and_quarter;  // texel picked at u = -0.25 (texel -1) and 1.25 (texel 5)
  };
  // Repeat: -1 -> 3, 5 -> 1. Clamp: 0, 3. Mirrored (0 1 2 3 3 2 1 0 ...): -1 -> 0, 5 -> 2.
  for (const Case& c : {Case{Wrap::Repeat, 3, 1}, Case{Wrap::ClampToEdge, 0, 3}, Case{Wrap::MirroredRepeat, 0, 2}}) {
    const SamplerDesc s = sampler(Filter::Nearest, MipFilter::None, c.w);
    EXPECT_EQ(sample_lod(t, s, {-0.25f, 0.1f}, 0, 0, ctx).x, c.at_minus_quarter) << int(c.w);
    EXPECT_EQ(sample_lod(t, s, {1.25f, 0.1f}, 0, 0, ctx).x, c.at_one_and_quarter) << int(c.w);
    EXPECT_EQ(sample_lod(t, s, {0.1f, -0.25f}, 0, 0, ctx).y, c.at_minus_quarter) << int(c.w);
    EXPECT_EQ(sample_lod(t, s, {0.1f, 1.25f}, 0, 0, ctx).y, c.at_one_and_quarter) << int(c.w);
  }
  // Mirrored repeat further out: texel 9 -> 9 mod 8 = 1 -> 1; texel -6 -> 5 (in 0..7) -> 2.
  const SamplerDesc m = sampler(Filter::Nearest, MipFilter::None, Wrap::MirroredRepeat);
  EXPECT_EQ(sample_lod(t, m, {9.5f / 4, 0.1f}, 0, 0, ctx).x, 1.0f);
  EXPECT_EQ(sample_lod(t, m, {-5.5f / 4, 0.1f}, 0, 0, ctx).x, 2.0f);
  EXPECT_EQ(sample_lod(t, sampler(Filter::Nearest), {-5.5f / 4, 0.1f}, 0, 0, ctx).x, 2.0f);  // repeat: -6 -> 2

  // Bilinear at the edge u = 0 (x = -0.5) mixes texels -1 and 0 half and half.
  EXPECT_EQ(sample_lod(t, sampler(Filter::Linear, MipFilter::None, Wrap::Repeat), {0.0f, 0.125f}, 0, 0, ctx).x, 1.5f);
  EXPECT_EQ(sample_lod(t, sampler(Filter::Linear, MipFilter::None, Wrap::ClampToEdge), {0.0f, 0.125f}, 0, 0, ctx).x,
            0.0f);
  EXPECT_EQ(
      sample_lod(t, sampler(Filter::Linear, MipFilter::None, Wrap::MirroredRepeat), {1.0f, 0.125f}, 0, 0, ctx).x,
      3.0f);
}

// ---- LOD ----------------------------------------------------------------------------------------

TEST(Sampler, LodFromQuadDerivatives) {
  Texture t = level_index_chain();
  EXPECT_EQ(t.levels(), 9u);
  // uv step 1/64 per pixel on a 256 texture = 4 texels per pixel -> lod 2.
  EXPECT_EQ(compute_lod(t, {1.0f / 64, 0}, {0, 1.0f / 64}), 2.0f);
  EXPECT_EQ(compute_lod(t, {1.0f / 64, 0}, {0, 1.0f / 256}), 2.0f);  // the larger axis wins
  EXPECT_EQ(compute_lod(t, {0, 0}, {0, 1.0f / 16}), 4.0f);
  EXPECT_FLOAT_EQ(compute_lod(t, {1.0f / 64, 1.0f / 64}, {0, 0}), 2.5f);  // |(4, 4)| = 4 sqrt 2

  SamplerDesc s = sampler(Filter::Linear, MipFilter::Nearest);
  glm::vec2 uv[4];
  glm::vec4 out[4];
  SampleContext ctx;
  quad({0.3f, 0.3f}, {1.0f / 64, 0}, {0, 1.0f / 64}, uv);
  sample_quad(t, s, uv, out, 0, ctx);
  for (const glm::vec4& v : out) EXPECT_EQ(v.x, 2.0f);
  EXPECT_EQ(ctx.texel_fetches, 16u);  // four bilinear lanes

  s.lod_bias = 1.0f;
  sample_quad(t, s, uv, out, 0, ctx);
  EXPECT_EQ(out[0].x, 3.0f);
  s.lod_bias = 0.0f;
  s.max_lod = 1.0f;
  sample_quad(t, s, uv, out, 0, ctx);
  EXPECT_EQ(out[3].x, 1.0f);
  s.max_lod = 1000.0f;
  s.min_lod = 5.0f;
  sample_quad(t, s, uv, out, 0, ctx);
  EXPECT_EQ(out[1].x, 5.0f);
  s.min_lod = 0.0f;
  quad({0.3f, 0.3f}, {4.0f, 0}, {0, 4.0f}, uv);  // lod 10: clamped to the last level
  sample_quad(t, s, uv, out, 0, ctx);
  EXPECT_EQ(out[2].x, 8.0f);

  // Linear mip filter with a bias of 0.5 lands half way between levels 2 and 3.
  s.mip = MipFilter::Linear;
  s.lod_bias = 0.5f;
  quad({0.3f, 0.3f}, {1.0f / 64, 0}, {0, 1.0f / 64}, uv);
  ctx = {};
  sample_quad(t, s, uv, out, 0, ctx);
  EXPECT_EQ(out[0].x, 2.5f);
  EXPECT_EQ(ctx.texel_fetches, 32u);
}

TEST(Sampler, TrilinearBlendAndMipSelection) {
  Texture t = level_index_chain();
  const SamplerDesc tri = sampler(Filter::Linear, MipFilter::Linear);
  SampleContext ctx;
  EXPECT_EQ(sample_lod(t, tri, {0.4f, 0.7f}, 0.25f, 0, ctx).x, 0.25f);
  EXPECT_EQ(ctx.texel_fetches, 8u);
  EXPECT_EQ(sample_lod(t, tri, {0.4f, 0.7f}, 1.5f, 0, ctx).x, 1.5f);
  EXPECT_EQ(ctx.texel_fetches, 16u);
  // An integer LOD gives the coarser level weight 0: it is not read.
  EXPECT_EQ(sample_lod(t, tri, {0.4f, 0.7f}, 2.0f, 0, ctx).x, 2.0f);
  EXPECT_EQ(ctx.texel_fetches, 20u);
  EXPECT_EQ(sample_lod(t, tri, {0.4f, 0.7f}, 50.0f, 0, ctx).x, 8.0f);  // clamped to the chain
  EXPECT_EQ(sample_lod(t, tri, {0.4f, 0.7f}, -3.0f, 0, ctx).x, 0.0f);  // magnification: level 0

  const SamplerDesc nearest_mip = sampler(Filter::Linear, MipFilter::Nearest);
  EXPECT_EQ(sample_lod(t, nearest_mip, {0.4f, 0.7f}, 1.5f, 0, ctx).x, 1.0f);  // .5 picks the finer level
  EXPECT_EQ(sample_lod(t, nearest_mip, {0.4f, 0.7f}, 1.51f, 0, ctx).x, 2.0f);
  EXPECT_EQ(sample_lod(t, sampler(Filter::Linear, MipFilter::None), {0.4f, 0.7f}, 3.0f, 0, ctx).x, 0.0f);

  // Magnification uses the mag filter, minification the min filter.
  SamplerDesc mixed = sampler(Filter::Linear, MipFilter::Nearest);
  mixed.mag = Filter::Nearest;
  ctx = {};
  sample_lod(t, mixed, {0.4f, 0.7f}, -1.0f, 0, ctx);
  EXPECT_EQ(ctx.texel_fetches, 1u);
  sample_lod(t, mixed, {0.4f, 0.7f}, 1.0f, 0, ctx);
  EXPECT_EQ(ctx.texel_fetches, 5u);
}

TEST(Sampler, Anisotropic) {
  Texture t = level_index_chain();
  SamplerDesc s = sampler(Filter::Linear, MipFilter::Linear);
  s.max_anisotropy = 4.0f;
  glm::vec2 uv[4];
  glm::vec4 out[4];
  // Footprint 8 x 1 texels: ceil(8 / 1) = 8 taps, limited to 4; lod = log2(8 / 4) = 1.
  quad({0.5f, 0.5f}, {8.0f / 256, 0}, {0, 1.0f / 256}, uv);
  SampleContext ctx;
  sample_quad(t, s, uv, out, 0, ctx);
  for (const glm::vec4& v : out) EXPECT_EQ(v.x, 1.0f);
  EXPECT_EQ(ctx.texel_fetches, 4u * 4 * 4);  // lanes x taps x bilinear

  // Footprint 6 x 4: ceil(1.5) = 2 taps, lod = log2(6 / 2) = 1.585: trilinear taps.
  quad({0.5f, 0.5f}, {6.0f / 256, 0}, {0, 4.0f / 256}, uv);
  ctx = {};
  sample_quad(t, s, uv, out, 0, ctx);
  EXPECT_NEAR(out[0].x, std::log2(3.0f), 1e-5);
  EXPECT_EQ(ctx.texel_fetches, 4u * 2 * 8);

  // Isotropic when max_anisotropy is 1: lod = log2(8) = 3.
  s.max_anisotropy = 1.0f;
  quad({0.5f, 0.5f}, {8.0f / 256, 0}, {0, 1.0f / 256}, uv);
  ctx = {};
  sample_quad(t, s, uv, out, 0, ctx);
  EXPECT_EQ(out[0].x, 3.0f);
  EXPECT_EQ(ctx.texel_fetches, 16u);

  // The taps spread along the major axis: on a texture that varies along u, the average of the taps.
  Texture ramp = make_texture(64, 64, 1);
  fill(ramp, 0, 0, [](uint32_t x, uint32_t) { return glm::vec4(float(x)); });
  SamplerDesc a = sampler(Filter::Nearest, MipFilter::None);
  a.max_anisotropy = 16.0f;
  quad({0.5f, 0.5f}, {4.0f / 64, 0}, {0, 1.0f / 64}, uv);  // 4 taps at u offsets -1.5, -0.5, 0.5, 1.5 texels
  ctx = {};
  sample_quad(ramp, a, uv, out, 0, ctx);
  EXPECT_EQ(out[0].x, (30.0f + 31.0f + 32.0f + 33.0f) / 4);
  EXPECT_EQ(ctx.texel_fetches, 4u * 4);
}

// ---- counting and addresses ---------------------------------------------------------------------

TEST(Sampler, SinkReceivesTexelAddresses) {
  Texture t = make_texture(4, 4, 0, Format::RGBA8);
  t.set_base_address(0x100000);
  RecordingSink sink;
  SampleContext ctx;
  ctx.sink = &sink;

  sample_lod(t, sampler(Filter::Nearest), {0.6f, 0.3f}, 0, 0, ctx);  // texel (2, 1)
  ASSERT_EQ(sink.addresses.size(), 1u);
  EXPECT_EQ(sink.addresses[0], 0x100000 + t.offset(0, 0, 2, 1));
  EXPECT_EQ(sink.addresses[0], 0x100000u + (1 * 4 + 2) * 4);
  EXPECT_EQ(sink.texel_bytes, 4u);

  sink = {};
  sample_lod(t, sampler(Filter::Linear), {0.5f, 0.5f}, 0, 0, ctx);  // texels (1..2, 1..2)
  EXPECT_EQ(sink.calls, 1);  // one batch per sample call
  const std::set<uint64_t> got(sink.addresses.begin(), sink.addresses.end());
  const std::set<uint64_t> want = {0x100000 + t.offset(0, 0, 1, 1), 0x100000 + t.offset(0, 0, 2, 1),
                                   0x100000 + t.offset(0, 0, 1, 2), 0x100000 + t.offset(0, 0, 2, 2)};
  EXPECT_EQ(got, want);

  sink = {};
  sample_lod(t, sampler(Filter::Linear, MipFilter::Linear), {0.5f, 0.5f}, 0.5f, 0, ctx);
  ASSERT_EQ(sink.addresses.size(), 8u);
  // Level 1 is 2x2: at uv 0.5 all four of its texels.
  std::set<uint64_t> level1;
  for (uint64_t a : sink.addresses)
    if (a >= 0x100000 + t.offset(1, 0, 0, 0)) level1.insert(a);
  EXPECT_EQ(level1.size(), 4u);

  // Many taps in one call: batches flush, nothing lost, counts agree.
  sink = {};
  ctx.texel_fetches = 0;
  SamplerDesc aniso = sampler(Filter::Linear, MipFilter::Linear);
  aniso.max_anisotropy = 16.0f;
  glm::vec2 uv[4];
  glm::vec4 out[4];
  quad({0.5f, 0.5f}, {1.0f, 0}, {0, 1.0f / 64}, uv);
  sample_quad(t, aniso, uv, out, 0, ctx);
  EXPECT_GT(ctx.texel_fetches, 64u);
  EXPECT_EQ(sink.addresses.size(), ctx.texel_fetches);
  for (uint64_t a : sink.addresses) {
    EXPECT_GE(a, 0x100000u);
    EXPECT_LT(a, 0x100000u + t.size_bytes());
  }
}

TEST(Sampler, FetchTexel) {
  TextureDesc d;
  d.name = "ms";
  d.format = Format::RGBA32F;
  d.width = 4;
  d.height = 2;
  d.samples = 4;
  Texture t(d);
  t.store(0, 0, 3, 1, 2, {7, 8, 9, 10});
  RecordingSink sink;
  SampleContext ctx;
  ctx.sink = &sink;
  EXPECT_EQ(fetch_texel(t, {3, 1}, 0, 0, 2, ctx), glm::vec4(7, 8, 9, 10));
  EXPECT_EQ(ctx.texel_fetches, 1u);
  ASSERT_EQ(sink.addresses.size(), 1u);
  EXPECT_EQ(sink.addresses[0], t.offset(0, 0, 3, 1, 2));
  // Out of range: zero, and nothing read.
  EXPECT_EQ(fetch_texel(t, {4, 0}, 0, 0, 0, ctx), glm::vec4(0));
  EXPECT_EQ(fetch_texel(t, {-1, 0}, 0, 0, 0, ctx), glm::vec4(0));
  EXPECT_EQ(fetch_texel(t, {0, 0}, 0, 0, 4, ctx), glm::vec4(0));
  EXPECT_EQ(fetch_texel(t, {0, 0}, 1, 0, 0, ctx), glm::vec4(0));
  EXPECT_EQ(ctx.texel_fetches, 1u);
}

// ---- cube maps ----------------------------------------------------------------------------------

TEST(Sampler, CubeFaceSelection) {
  Texture t = make_texture(4, 4, 1, Format::RGBA32F, 6, true);
  for (uint32_t face = 0; face < 6; ++face)
    fill(t, 0, face, [&](uint32_t x, uint32_t y) { return glm::vec4(float(face), float(x), float(y), 1); });
  const SamplerDesc s = sampler(Filter::Nearest, MipFilter::None, Wrap::Repeat);
  SampleContext ctx;
  const glm::vec3 axes[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  for (int face = 0; face < 6; ++face) EXPECT_EQ(sample_cube(t, s, axes[face], 0, ctx).x, float(face)) << face;
  EXPECT_EQ(sample_cube(t, s, {0.2f, -5.0f, 0.3f}, 0, ctx).x, 3.0f);

  // Orientation per the Vulkan table (s = (sc/|ma| + 1)/2, t = (tc/|ma| + 1)/2), on a 4x4 face:
  // +X: sc=-z tc=-y; -X: sc=+z tc=-y; +Y: sc=+x tc=+z; -Y: sc=+x tc=-z; +Z: sc=+x tc=-y; -Z: sc=-x tc=-y.
  struct Case {
    glm::vec3 dir;
    int face, x, y;
  };
  const Case cases[] = {
      {{1, 0.5f, -0.5f}, 0, 3, 1},  {{-1, 0.5f, -0.5f}, 1, 1, 1}, {{0.5f, 1, -0.5f}, 2, 3, 1},
      {{0.5f, -1, -0.5f}, 3, 3, 3}, {{0.5f, 0.5f, 1}, 4, 3, 1},   {{0.5f, 0.5f, -1}, 5, 1, 1},
  };
  for (const Case& c : cases) {
    const glm::vec4 v = sample_cube(t, s, c.dir, 0, ctx);
    EXPECT_EQ(v, glm::vec4(float(c.face), float(c.x), float(c.y), 1)) << c.face;
  }
  // Cube faces clamp at their edges whatever the sampler's wrap mode says.
  const glm::vec4 edge = sample_cube(t, sampler(Filter::Linear, MipFilter::None, Wrap::Repeat), {1, -1 + 1e-6f, 0}, 0, ctx);
  EXPECT_EQ(edge.x, 0.0f);
  EXPECT_NEAR(edge.z, 3.0f, 1e-4);
}

// ---- the vectorised quad path against the per-lane reference -------------------------------------

TEST(Sampler, UnormDecodeIsTheExactQuotient) {
  // The decoders avoid the divide; every code must still give float(code) / max.
  for (uint32_t c = 0; c < 256; ++c) {
    const float want = unorm_to_float(c, 8);
    const uint8_t texel[4] = {uint8_t(c), uint8_t(255 - c), uint8_t(c ^ 0x5A), uint8_t(c)};
    const glm::vec4 v = format_fast::decode_rgba8(texel);
    EXPECT_EQ(v.x, want);
    EXPECT_EQ(v.y, unorm_to_float(255 - c, 8));
    EXPECT_EQ(v.z, unorm_to_float(c ^ 0x5A, 8));
    EXPECT_EQ(v.w, want);
    EXPECT_EQ(format_fast::decode_rgba8_srgb(format_fast::srgb_table(), texel).w, want);
    EXPECT_EQ(format_fast::unorm_code_to_float(c, 1.0 / 255.0), want);
  }
  for (uint32_t c = 0; c < 1024; ++c) {
    const uint32_t p = c | ((1023 - c) << 10) | ((c ^ 0x2A5) << 20) | ((c & 3) << 30);
    uint8_t texel[4];
    std::memcpy(texel, &p, 4);
    const glm::vec4 v = format_fast::decode_rgb10a2(texel);
    EXPECT_EQ(v.x, unorm_to_float(c, 10));
    EXPECT_EQ(v.y, unorm_to_float(1023 - c, 10));
    EXPECT_EQ(v.z, unorm_to_float(c ^ 0x2A5, 10));
    EXPECT_EQ(v.w, unorm_to_float(c & 3, 2));
  }
}

namespace {

// A w x h mip chain (and `layers` layers) of random texels, valid codes of the format (finite values).
Texture random_chain(Format f, uint32_t w, uint32_t h, uint32_t layers, std::mt19937& rng) {
  Texture t = make_texture(w, h, 0, f, layers);
  std::uniform_int_distribution<uint32_t> bits;
  std::uniform_real_distribution<float> value(-4.0f, 4.0f);
  for (uint32_t l = 0; l < t.levels(); ++l)
    for (uint32_t layer = 0; layer < layers; ++layer) {
      std::vector<uint8_t> texels(size_t(t.width(l)) * t.height(l) * t.texel_bytes());
      for (size_t i = 0; i < texels.size(); i += 4) {
        uint32_t word = bits(rng);
        if (f == Format::RGBA16F)
          word = float_to_half(value(rng)) | (uint32_t(float_to_half(value(rng))) << 16);
        else if (f == Format::RGBA32F || f == Format::D32F) {
          const float v = value(rng);
          std::memcpy(&word, &v, 4);
        }
        std::memcpy(&texels[i], &word, 4);
      }
      t.upload(l, layer, texels.data(), texels.size());
    }
  t.set_base_address(0x40000000);
  return t;
}

struct QuadCase {
  glm::vec2 uv[4];
  SamplerDesc s;
  uint32_t layer;
};

// Quads inside, on the edges of and outside [0,1], NaN and Inf lanes, exact integer LODs,
// magnification, with random filters, mip modes, wrap modes and LOD clamps.
QuadCase random_quad(const Texture& t, std::mt19937& rng) {
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  std::uniform_int_distribution<int> pick(0, 7);
  QuadCase c;
  const Filter filters[2] = {Filter::Nearest, Filter::Linear};
  const MipFilter mips[3] = {MipFilter::None, MipFilter::Nearest, MipFilter::Linear};
  const Wrap wraps[3] = {Wrap::Repeat, Wrap::ClampToEdge, Wrap::MirroredRepeat};
  // Mostly the case the scenes use (linear, trilinear), the rest spread over the others.
  c.s.mag = pick(rng) == 0 ? Filter::Nearest : Filter::Linear;
  c.s.min = pick(rng) == 0 ? Filter::Nearest : filters[pick(rng) & 1];
  c.s.mip = pick(rng) < 2 ? mips[pick(rng) % 3] : MipFilter::Linear;
  c.s.wrap_u = wraps[pick(rng) % 3];
  c.s.wrap_v = wraps[pick(rng) % 3];
  if (pick(rng) == 0) c.s.lod_bias = unit(rng) * 4.0f - 2.0f;
  if (pick(rng) == 0) c.s.min_lod = unit(rng) * 3.0f;
  if (pick(rng) == 0) c.s.max_lod = unit(rng) * 5.0f;
  c.layer = uint32_t(pick(rng) & 1);

  const glm::vec2 size(float(t.width()), float(t.height()));
  glm::vec2 uv0(unit(rng), unit(rng)), dx, dy;
  switch (pick(rng)) {
    case 0: uv0 = uv0 * 6.0f - 3.0f; break;                        // wraps
    case 1: uv0 = glm::vec2(float(pick(rng) & 1), unit(rng)); break;  // on an edge
    case 2: uv0 = glm::vec2(unit(rng), 1.0f - unit(rng) * 0.02f); break;
    default: break;
  }
  const int shape = pick(rng);
  if (shape == 0) {
    // Exact integer LOD: a power-of-two footprint from a uv on a 1/1024 grid, so the differences are exact.
    uv0 = glm::floor(uv0 * 1024.0f) / 1024.0f;
    const float texels = std::ldexp(1.0f, pick(rng) - 1);
    dx = glm::vec2(texels / size.x, 0.0f);
    dy = glm::vec2(0.0f, texels / size.y);
  } else {
    // Footprints from 1/64 texel (magnification) to 256 texels, in any direction.
    const float texels = std::exp2(unit(rng) * 14.0f - 6.0f);
    const float angle = unit(rng) * 6.2831853f;
    dx = texels * glm::vec2(std::cos(angle), std::sin(angle)) / size;
    dy = texels * (0.5f + unit(rng)) * glm::vec2(-std::sin(angle), std::cos(angle)) / size;
  }
  quad(uv0, dx, dy, c.uv);
  if (pick(rng) == 0) {
    const float specials[3] = {std::nanf(""), INFINITY, -INFINITY};
    c.uv[pick(rng) & 3][pick(rng) & 1] = specials[pick(rng) % 3];
  }
  return c;
}

}  // namespace

TEST(Sampler, QuadPathMatchesPerLaneReference) {
#if !(defined(__AVX2__) && defined(__FMA__) && defined(__F16C__))
  GTEST_SKIP() << "built without AVX2+FMA+F16C: sample_quad has no vector path (TESSERA_QUAD_VECTOR), it is the per-lane code";
#endif
#if defined(TESSERA_SANITIZED)
  GTEST_SKIP() << "sanitizer build (-O1): GCC does not contract the scalar code into the FMAs the vector path uses, so the two paths round differently there; bit-identity is a property of the optimised build";
#endif
  std::mt19937 rng(11);
  const Format formats[] = {Format::RGBA8, Format::RGBA8_SRGB, Format::RGBA16F, Format::RGB10A2, Format::D32F,
                            Format::RGBA32F};
  for (Format f : formats) {
    for (const glm::uvec2 size : {glm::uvec2(64, 32), glm::uvec2(16, 64), glm::uvec2(1, 8)}) {
      const Texture t = random_chain(f, size.x, size.y, 2, rng);
      for (int i = 0; i < 3000; ++i) {
        const QuadCase c = random_quad(t, rng);
        RecordingSink sink, ref_sink;
        SampleContext ctx, ref_ctx;
        if (i & 1) {
          ctx.sink = &sink;
          ref_ctx.sink = &ref_sink;
        }
        glm::vec4 out[4], ref[4];
        sample_quad(t, c.s, c.uv, out, c.layer, ctx);
        sample_quad_reference(t, c.s, c.uv, ref, c.layer, ref_ctx);
        ASSERT_EQ(std::memcmp(out, ref, sizeof(out)), 0)
            << format_info(f).name << " case " << i << " uv " << c.uv[0].x << "," << c.uv[0].y;
        ASSERT_EQ(ctx.texel_fetches, ref_ctx.texel_fetches) << format_info(f).name << " case " << i;
        ASSERT_EQ(sink.addresses, ref_sink.addresses) << format_info(f).name << " case " << i;
        ASSERT_EQ(sink.calls, ref_sink.calls) << format_info(f).name << " case " << i;
      }
    }
  }
}

TEST(Sampler, TrilinearQuadsInsideCountAndReportAsPerLane) {
#if defined(TESSERA_SANITIZED)
  GTEST_SKIP() << "sanitizer build (-O1): GCC does not contract the scalar code into the FMAs the vector path uses, so the two paths round differently there; bit-identity is a property of the optimised build";
#endif
  // The scenes' case, quad after quad into one context and sink: 8 texels per lane, same addresses.
  std::mt19937 rng(5);
  const Texture t = random_chain(Format::RGBA8, 64, 64, 1, rng);
  SamplerDesc s = sampler(Filter::Linear, MipFilter::Linear);
  RecordingSink sink, ref_sink;
  SampleContext ctx, ref_ctx;
  ctx.sink = &sink;
  ref_ctx.sink = &ref_sink;
  std::uniform_real_distribution<float> inside(0.1f, 0.9f);
  for (int i = 0; i < 100; ++i) {
    glm::vec2 uv[4];
    glm::vec4 out[4], ref[4];
    quad({inside(rng), inside(rng)}, {1.5f / 64, 0.0f}, {0.0f, 1.5f / 64}, uv);
    sample_quad(t, s, uv, out, 0, ctx);
    sample_quad_reference(t, s, uv, ref, 0, ref_ctx);
    ASSERT_EQ(std::memcmp(out, ref, sizeof(out)), 0);
  }
  EXPECT_EQ(ctx.texel_fetches, 100u * 32);
  EXPECT_EQ(ctx.texel_fetches, ref_ctx.texel_fetches);
  EXPECT_EQ(sink.addresses, ref_sink.addresses);
  EXPECT_EQ(sink.calls, ref_sink.calls);
}
