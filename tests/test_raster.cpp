// Rasterization and counters against closed-form cases: exact coverage of shared edges, the top-left
// rule, sub-pixel and degenerate triangles, near-plane clipping, perspective interpolation, depth
// precision with and without reversed-Z, depth-order counts, MSAA and thread-count independence.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <glm/gtc/matrix_transform.hpp>
#include <random>

#include "sim/device.h"
#include "sim/raster.h"

using namespace tessera;

namespace {

// Vertex shader: attribute 0 is the clip position, attribute 1 four varyings.
class ClipVS final : public VertexShader {
 public:
  const char* name() const override { return "test.clip_vs"; }
  int varying_count() const override { return 4; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override {
    out.clip = in.attr[0];
    for (int i = 0; i < 4; ++i) out.varyings[i] = in.attr[1][i];
  }
};

// Fragment shader: writes the varyings as colour.
class VaryFS final : public FragmentShader {
 public:
  const char* name() const override { return "test.vary_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = q.vary4(0, lane);
  }
};

const ClipVS kVS;
const VaryFS kFS;

struct Vtx {
  glm::vec4 clip;
  glm::vec4 vary{0.0f};
};

// A render target pair and helpers to draw clip-space triangles.
struct Fixture {
  Device dev;
  ResourceId color, depth;
  uint32_t W, H;
  Fixture(uint32_t w, uint32_t h, Format depth_format = Format::D32F, uint32_t samples = 1,
          Format color_format = Format::RGBA32F)
      : W(w), H(h) {
    TextureDesc c;
    c.name = "color";
    c.format = color_format;
    c.width = w;
    c.height = h;
    c.samples = samples;
    color = dev.create_texture(c);
    TextureDesc d = c;
    d.name = "depth";
    d.format = depth_format;
    depth = dev.create_texture(d);
  }
  void begin(float clear_depth = 1.0f) {
    RenderPassDesc rp;
    rp.name = "pass";
    AttachmentDesc a;
    a.name = "color";
    a.texture = color;
    a.load = LoadOp::Clear;
    AttachmentDesc z;
    z.name = "depth";
    z.texture = depth;
    z.load = LoadOp::Clear;
    z.clear_depth = clear_depth;
    rp.attachments = {a, z};
    dev.begin_render_pass(rp);
  }
  // `depth_only`: no fragment shader (else the state's, or VaryFS when it has none).
  void draw(const std::vector<Vtx>& v, const std::vector<uint32_t>& idx, PipelineState ps = {}, bool depth_only = false) {
    std::vector<glm::vec4> pos, var;
    for (const Vtx& x : v) {
      pos.push_back(x.clip);
      var.push_back(x.vary);
    }
    ResourceId pb = dev.create_buffer("pos", pos.size() * 16), vb = dev.create_buffer("var", var.size() * 16);
    dev.upload_buffer(pb, 0, pos.data(), pos.size() * 16);
    dev.upload_buffer(vb, 0, var.data(), var.size() * 16);
    DrawCommand cmd;
    cmd.pipeline = ps;
    cmd.pipeline.vs = &kVS;
    if (!cmd.pipeline.fs && !depth_only) cmd.pipeline.fs = &kFS;
    cmd.attributes[0] = {pb, 0, 16, AttribFormat::Float4, false};
    cmd.attributes[1] = {vb, 0, 16, AttribFormat::Float4, false};
    if (!idx.empty()) {
      ResourceId ib = dev.create_buffer("idx", idx.size() * 4);
      dev.upload_buffer(ib, 0, idx.data(), idx.size() * 4);
      cmd.index_buffer = ib;
      cmd.count = uint32_t(idx.size());
    } else {
      cmd.count = uint32_t(v.size());
    }
    cmd.label = "test";
    dev.draw(cmd);
  }
  const PassRecord& end() {
    dev.end_render_pass();
    return dev.passes().back();
  }
  // Window pixel coordinates (row 0 at the top) to clip space at depth z, w = 1.
  glm::vec4 px(float x, float y, float z = 0.5f) const { return {x / W * 2.0f - 1.0f, 1.0f - y / H * 2.0f, z, 1.0f}; }
};

PipelineState no_cull() {
  PipelineState ps;
  ps.raster.cull = CullMode::None;
  return ps;
}

void quad(Fixture& f, float x0, float y0, float x1, float y1, float z, glm::vec4 col, std::vector<Vtx>& v, std::vector<uint32_t>& idx) {
  uint32_t b = uint32_t(v.size());
  v.push_back({f.px(x0, y0, z), col});
  v.push_back({f.px(x0, y1, z), col});
  v.push_back({f.px(x1, y1, z), col});
  v.push_back({f.px(x1, y0, z), col});
  idx.insert(idx.end(), {b, b + 1, b + 2, b, b + 2, b + 3});  // counter-clockwise on screen (y up in NDC)
}

}  // namespace

TEST(Raster, FullScreenQuadCoversEveryPixelOnce) {
  for (auto [w, h] : {std::pair{64u, 64u}, {37u, 23u}, {320u, 180u}, {1u, 1u}}) {
    Fixture f(w, h);
    f.begin();
    std::vector<Vtx> v;
    std::vector<uint32_t> idx;
    quad(f, 0, 0, float(w), float(h), 0.5f, glm::vec4(1), v, idx);
    f.draw(v, idx);
    const PassRecord& r = f.end();
    EXPECT_EQ(r.counters.fragments_rasterized, uint64_t(w) * h) << w << "x" << h;
    EXPECT_EQ(r.counters.covered_pixels, uint64_t(w) * h);
    EXPECT_EQ(r.counters.fragments_shaded, uint64_t(w) * h);
    EXPECT_EQ(r.counters.primitives_in, 2u);
    EXPECT_EQ(r.counters.primitives_rasterized, 2u);
    for (uint32_t c : r.pixels->rasterized) ASSERT_EQ(c, 1u);
  }
}

TEST(Raster, StackedQuadsGiveDepthComplexityN) {
  const uint32_t W = 48, H = 32, N = 5;
  Fixture f(W, H);
  f.begin();
  std::vector<Vtx> v;
  std::vector<uint32_t> idx;
  for (uint32_t i = 0; i < N; ++i) quad(f, 0, 0, W, H, 0.1f + 0.1f * i, glm::vec4(1), v, idx);
  f.draw(v, idx);
  const PassRecord& r = f.end();
  EXPECT_EQ(r.counters.fragments_rasterized, uint64_t(N) * W * H);
  EXPECT_EQ(r.counters.covered_pixels, uint64_t(W) * H);
  EXPECT_DOUBLE_EQ(double(r.counters.fragments_rasterized) / r.counters.covered_pixels, double(N));
}

TEST(Raster, DepthOrderCounts) {
  const uint32_t W = 40, H = 30, N = 4;
  for (bool front_to_back : {true, false}) {
    Fixture f(W, H);
    f.begin();
    std::vector<Vtx> v;
    std::vector<uint32_t> idx;
    for (uint32_t i = 0; i < N; ++i) {
      float z = front_to_back ? 0.1f + 0.2f * i : 0.9f - 0.2f * i;
      quad(f, 0, 0, W, H, z, glm::vec4(float(i)), v, idx);
    }
    f.draw(v, idx);
    const PassRecord& r = f.end();
    // Front to back: only the first layer passes LESS; back to front: every layer does.
    uint64_t expected = front_to_back ? uint64_t(W) * H : uint64_t(N) * W * H;
    EXPECT_EQ(r.counters.fragments_depth_passed, expected) << front_to_back;
    EXPECT_EQ(r.counters.fragments_shaded, expected) << "early Z shades only survivors";
    EXPECT_EQ(r.counters.fragments_rasterized, uint64_t(N) * W * H);
  }
}

TEST(Raster, FansAndJitteredGridsHaveNoCracksOrOverlaps) {
  const uint32_t W = 97, H = 61;
  Fixture f(W, H);
  f.begin();
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> jit(-0.2f, 0.2f);  // small enough that no cell folds over
  const int gx = 13, gy = 9;
  std::vector<Vtx> v;
  std::vector<uint32_t> idx;
  for (int j = 0; j <= gy; ++j)
    for (int i = 0; i <= gx; ++i) {
      float x = float(i) * W / gx, y = float(j) * H / gy;
      if (i > 0 && i < gx) x += jit(rng) * W / gx;
      if (j > 0 && j < gy) y += jit(rng) * H / gy;
      v.push_back({f.px(x, y), glm::vec4(1)});
    }
  for (int j = 0; j < gy; ++j)
    for (int i = 0; i < gx; ++i) {
      uint32_t a = j * (gx + 1) + i, b = a + 1, c = a + gx + 1, d = c + 1;
      idx.insert(idx.end(), {a, c, d, a, d, b});
    }
  f.draw(v, idx, no_cull());
  const PassRecord& r = f.end();
  for (size_t i = 0; i < r.pixels->rasterized.size(); ++i) ASSERT_EQ(r.pixels->rasterized[i], 1u) << "pixel " << i;

  // A fan of 40 thin triangles around a centre at a fractional position.
  Fixture g(W, H);
  g.begin();
  std::vector<Vtx> fv{{g.px(48.3f, 30.7f), glm::vec4(1)}};
  std::vector<uint32_t> fi;
  const int n = 40;
  for (int k = 0; k <= n; ++k) {
    float a = 2.0f * 3.14159265f * k / n;
    fv.push_back({g.px(48.3f + 20000.0f * std::cos(a), 30.7f + 20000.0f * std::sin(a)), glm::vec4(1)});
  }
  for (int k = 0; k < n; ++k) fi.insert(fi.end(), {0u, uint32_t(k + 1), uint32_t(k + 2)});
  g.draw(fv, fi, no_cull());
  const PassRecord& rg = g.end();
  for (size_t i = 0; i < rg.pixels->rasterized.size(); ++i) ASSERT_EQ(rg.pixels->rasterized[i], 1u) << "fan pixel " << i;
  EXPECT_GT(rg.counters.primitives_clipped, 0u) << "fan spokes reach past the guard band";
}

TEST(Raster, TopLeftRule) {
  // A rectangle whose edges run exactly through pixel centres: left and top edges include the centres on
  // them, right and bottom exclude them. Centres at 0.5, 1.5, 2.5 -> columns 0 and 1, rows 0 and 1.
  Fixture f(8, 8);
  f.begin();
  std::vector<Vtx> v;
  std::vector<uint32_t> idx;
  quad(f, 0.5f, 0.5f, 2.5f, 2.5f, 0.5f, glm::vec4(1), v, idx);
  f.draw(v, idx);
  const PassRecord& r = f.end();
  EXPECT_EQ(r.counters.fragments_rasterized, 4u);
  for (uint32_t y = 0; y < 8; ++y)
    for (uint32_t x = 0; x < 8; ++x) EXPECT_EQ(r.pixels->rasterized[y * 8 + x], (x < 2 && y < 2) ? 1u : 0u) << x << "," << y;
}

TEST(Raster, SubPixelAndDegenerateTriangles) {
  Fixture f(16, 16);
  f.begin();
  // Misses every pixel centre: inside pixel (3,3) but away from its centre.
  f.draw({{f.px(3.05f, 3.05f), {}}, {f.px(3.05f, 3.3f), {}}, {f.px(3.3f, 3.05f), {}}}, {}, no_cull());
  // Contains exactly the centre of pixel (5,5).
  f.draw({{f.px(5.3f, 5.3f), {}}, {f.px(5.3f, 5.9f), {}}, {f.px(5.9f, 5.3f), {}}}, {}, no_cull());
  // Zero area (collinear) and zero-size.
  f.draw({{f.px(1, 1), {}}, {f.px(5, 5), {}}, {f.px(9, 9), {}}}, {}, no_cull());
  f.draw({{f.px(7, 7), {}}, {f.px(7, 7), {}}, {f.px(7, 7), {}}}, {}, no_cull());
  const PassRecord& r = f.end();
  EXPECT_EQ(r.counters.fragments_rasterized, 1u);
  EXPECT_EQ(r.pixels->rasterized[5 * 16 + 5], 1u);
  EXPECT_EQ(r.counters.primitives_in, 4u);
  EXPECT_EQ(r.counters.primitives_culled, 2u);
  EXPECT_EQ(r.counters.primitives_rasterized, 2u);
}

TEST(Raster, BackFaceCulling) {
  Fixture f(16, 16);
  f.begin();
  PipelineState ps;  // cull back faces, CCW front
  f.draw({{f.px(0, 0), {}}, {f.px(0, 16), {}}, {f.px(16, 16), {}}}, {}, ps);  // CCW on screen: front
  f.draw({{f.px(0, 0), {}}, {f.px(16, 16), {}}, {f.px(0, 16), {}}}, {}, ps);  // CW: back
  const PassRecord& r = f.end();
  EXPECT_EQ(r.counters.primitives_culled, 1u);
  EXPECT_EQ(r.counters.primitives_rasterized, 1u);
}

TEST(Raster, NearPlaneClippingOfAGroundPlane) {
  // Camera at the origin looking down -Z with a 90 degree fov; the plane y = -1 runs from behind the camera
  // to beyond the far plane. Its image is exactly the lower half of the screen.
  const uint32_t W = 64, H = 48;
  Fixture f(W, H);
  glm::mat4 proj = glm::perspectiveRH_ZO(glm::radians(90.0f), float(W) / H, 0.1f, 1e4f);
  auto clip = [&](float x, float y, float z) { return proj * glm::vec4(x, y, z, 1.0f); };
  f.begin();
  f.draw({{clip(-1e5f, -1, 10), {}}, {clip(1e5f, -1, 10), {}}, {clip(1e5f, -1, -1e5f), {}},
          {clip(-1e5f, -1, 10), {}}, {clip(1e5f, -1, -1e5f), {}}, {clip(-1e5f, -1, -1e5f), {}}},
         {}, no_cull());
  const PassRecord& r = f.end();
  EXPECT_EQ(r.counters.primitives_clipped, 2u);
  EXPECT_EQ(r.counters.fragments_rasterized, uint64_t(W) * H / 2);
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) ASSERT_EQ(r.pixels->rasterized[y * W + x], y >= H / 2 ? 1u : 0u) << x << "," << y;
}

TEST(Raster, PerspectiveCorrectInterpolation) {
  // A plane receding in depth with u = world x and v = world z; at each pixel the interpolated values must
  // equal the ray-plane intersection.
  const uint32_t W = 64, H = 64;
  Fixture f(W, H);
  glm::mat4 proj = glm::perspectiveRH_ZO(glm::radians(60.0f), 1.0f, 0.1f, 100.0f);
  auto vtx = [&](float x, float z) { return Vtx{proj * glm::vec4(x, -1.0f, z, 1.0f), glm::vec4(x, z, 0, 1)}; };
  f.begin();
  f.draw({vtx(-4, -1.5f), vtx(4, -1.5f), vtx(4, -40), vtx(-4, -1.5f), vtx(4, -40), vtx(-4, -40)}, {}, no_cull());
  const PassRecord& r = f.end();
  ASSERT_GT(r.counters.fragments_shaded, 0u);
  const Texture& t = f.dev.texture(f.color);
  glm::mat4 inv = glm::inverse(proj);
  auto hit_at = [&](float sx, float sy) {
    glm::vec4 p = inv * glm::vec4(sx / W * 2 - 1, 1 - sy / H * 2, 0.5f, 1);
    glm::vec3 dir = glm::normalize(glm::vec3(p) / p.w);
    return dir * (-1.0f / dir.y);
  };
  double max_err = 0.0;
  int checked = 0;
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      if (!r.pixels->shaded[y * W + x]) continue;
      glm::vec3 hit = hit_at(x + 0.5f, y + 0.5f);
      // Vertices snap to 1/256 pixel: allow 1/50 of the world-space footprint of the pixel there.
      double footprint = glm::length(hit_at(x + 1.5f, y + 0.5f) - hit) + glm::length(hit_at(x + 0.5f, y + 1.5f) - hit);
      glm::vec4 c = t.load(0, 0, x, y);
      max_err = std::max({max_err, double(std::abs(c.x - hit.x)) / footprint, double(std::abs(c.y - hit.z)) / footprint});
      ++checked;
    }
  EXPECT_LT(max_err, 0.02) << "interpolation must be perspective-correct (error in pixel footprints)";
  EXPECT_GT(checked, 500);
}

TEST(Raster, ReversedZResolvesFarSurfaces) {
  // Two overlapping planes 0.05 apart at a distance of 1000 with near = 0.1: standard fp32 depth cannot
  // separate them (resolvable step about 0.43, Reed 2015), reversed-Z can (about 5e-5).
  const uint32_t W = 32, H = 32;
  const float n = 0.1f;
  for (bool reversed : {false, true}) {
    Fixture f(W, H);
    // Infinite-far projections: standard z = n/(-z_view)... mapped to [0,1]; reversed swaps near and far.
    glm::mat4 proj = reversed ? glm::mat4(glm::vec4(1, 0, 0, 0), glm::vec4(0, 1, 0, 0), glm::vec4(0, 0, 0, -1), glm::vec4(0, 0, n, 0))
                              : glm::mat4(glm::vec4(1, 0, 0, 0), glm::vec4(0, 1, 0, 0), glm::vec4(0, 0, -1, -1), glm::vec4(0, 0, -n, 0));
    PipelineState ps = no_cull();
    ps.depth_stencil.depth_compare = reversed ? CompareOp::Greater : CompareOp::Less;
    f.begin(reversed ? 0.0f : 1.0f);
    auto plane = [&](float z, glm::vec4 col) {
      std::vector<Vtx> v;
      float s = -z;  // covers the whole view at 90 degrees
      v.push_back({proj * glm::vec4(-s, -s, z, 1), col});
      v.push_back({proj * glm::vec4(s, -s, z, 1), col});
      v.push_back({proj * glm::vec4(s, s, z, 1), col});
      v.push_back({proj * glm::vec4(-s, -s, z, 1), col});
      v.push_back({proj * glm::vec4(s, s, z, 1), col});
      v.push_back({proj * glm::vec4(-s, s, z, 1), col});
      f.draw(v, {}, ps);
    };
    plane(-1000.05f, glm::vec4(1, 0, 0, 1));  // far plane first
    plane(-1000.0f, glm::vec4(0, 1, 0, 1));   // nearer plane must win everywhere
    const PassRecord& r = f.end();
    const Texture& t = f.dev.texture(f.color);
    int green = 0;
    for (uint32_t y = 0; y < H; ++y)
      for (uint32_t x = 0; x < W; ++x) green += t.load(0, 0, x, y).y > 0.5f;
    if (reversed) EXPECT_EQ(green, int(W * H)) << "reversed-Z separates the planes";
    else EXPECT_LT(green, int(W * H)) << "standard fp32 depth aliases at 1000 with near 0.1";
    EXPECT_EQ(r.counters.fragments_rasterized, uint64_t(2) * W * H);
  }
}

TEST(Raster, MsaaEdgeResolvesToCoverage) {
  // A vertical edge through the middle of column 4 covers half the samples of its pixels at 4x.
  const uint32_t W = 8, H = 8;
  Fixture f(W, H, Format::D32F, 4);
  TextureDesc rd;
  rd.name = "resolved";
  rd.format = Format::RGBA32F;
  rd.width = W;
  rd.height = H;
  ResourceId resolved = f.dev.create_texture(rd);
  RenderPassDesc rp;
  rp.name = "msaa";
  AttachmentDesc a;
  a.name = "color";
  a.texture = f.color;
  a.resolve_to = resolved;
  AttachmentDesc z;
  z.name = "depth";
  z.texture = f.depth;
  rp.attachments = {a, z};
  f.dev.begin_render_pass(rp);
  // One triangle whose only edge inside the viewport is the vertical line x = 4.5.
  f.draw({{f.px(4.5f, -20), glm::vec4(1)}, {f.px(-40, 4), glm::vec4(1)}, {f.px(4.5f, 28), glm::vec4(1)}}, {}, no_cull());
  f.dev.end_render_pass();
  const Texture& t = f.dev.texture(resolved);
  for (uint32_t y = 0; y < H; ++y) {
    EXPECT_FLOAT_EQ(t.load(0, 0, 3, y).x, 1.0f);
    EXPECT_FLOAT_EQ(t.load(0, 0, 4, y).x, 0.5f) << "standard 4x positions: two samples left of x = 4.5";
    EXPECT_FLOAT_EQ(t.load(0, 0, 5, y).x, 0.0f);
  }
  EXPECT_EQ(f.dev.passes().back().counters.fragments_rasterized, uint64_t(5) * H);
}

TEST(Raster, StencilAndBlendOps) {
  EXPECT_TRUE(compare(CompareOp::Less, 0.25f, 0.5f));
  EXPECT_FALSE(compare(CompareOp::Less, 0.5f, 0.5f));
  EXPECT_TRUE(compare(CompareOp::GreaterOrEqual, 0.5f, 0.5f));
  EXPECT_TRUE(compare(CompareOp::NotEqual, 0.5f, 0.25f));
  BlendTarget b;
  b.enable = true;
  b.src_color = BlendFactor::SrcAlpha;
  b.dst_color = BlendFactor::OneMinusSrcAlpha;
  b.src_alpha = BlendFactor::One;
  b.dst_alpha = BlendFactor::OneMinusSrcAlpha;
  glm::vec4 r = blend(b, glm::vec4(1, 0, 0, 0.25f), glm::vec4(0, 0, 1, 1), glm::vec4(0));
  EXPECT_FLOAT_EQ(r.x, 0.25f);
  EXPECT_FLOAT_EQ(r.z, 0.75f);
  EXPECT_FLOAT_EQ(r.w, 0.25f + 0.75f);
  b.color_op = BlendOp::ReverseSubtract;
  b.src_color = b.dst_color = BlendFactor::One;
  r = blend(b, glm::vec4(0.25f), glm::vec4(1.0f), glm::vec4(0));
  EXPECT_FLOAT_EQ(r.x, 0.75f);
  b.color_op = BlendOp::Max;
  r = blend(b, glm::vec4(0.25f, 2, 0, 0), glm::vec4(1.0f, 1, 1, 1), glm::vec4(0));
  EXPECT_FLOAT_EQ(r.x, 1.0f);
  EXPECT_FLOAT_EQ(r.y, 2.0f);

  // Stencil through the pipeline: the first quad writes ref 3 with REPLACE; the second only draws where
  // stencil == 3 (its left half overlaps).
  const uint32_t W = 16, H = 8;
  Fixture f(W, H, Format::D24S8);
  f.begin();
  PipelineState mark = no_cull();
  mark.depth_stencil.depth_test = false;
  mark.depth_stencil.stencil_test = true;
  mark.depth_stencil.front.pass = mark.depth_stencil.back.pass = StencilOp::Replace;
  mark.depth_stencil.front.reference = mark.depth_stencil.back.reference = 3;
  std::vector<Vtx> v;
  std::vector<uint32_t> idx;
  quad(f, 0, 0, 8, 8, 0.5f, glm::vec4(1, 0, 0, 1), v, idx);
  f.draw(v, idx, mark);
  PipelineState test = mark;
  test.depth_stencil.front.pass = test.depth_stencil.back.pass = StencilOp::IncrementClamp;
  test.depth_stencil.front.compare = test.depth_stencil.back.compare = CompareOp::Equal;
  v.clear();
  idx.clear();
  quad(f, 4, 0, 16, 8, 0.5f, glm::vec4(0, 1, 0, 1), v, idx);
  f.draw(v, idx, test);
  const PassRecord& rec = f.end();
  const Texture& st = f.dev.texture(f.depth);
  EXPECT_EQ(decode_stencil(Format::D24S8, st.data(st.offset(0, 0, 2, 2))), 3);
  EXPECT_EQ(decode_stencil(Format::D24S8, st.data(st.offset(0, 0, 5, 2))), 4);
  EXPECT_EQ(decode_stencil(Format::D24S8, st.data(st.offset(0, 0, 12, 2))), 0);
  EXPECT_EQ(rec.counters.fragments_depth_passed, uint64_t(8 * 8 + 4 * 8));
}

TEST(Raster, ImagesAndCountersDoNotDependOnThreadCount) {
  auto render = [](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    Fixture f(300, 200);
    f.begin();
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(-40.0f, 340.0f), z(0.0f, 1.0f), c(0.0f, 1.0f);
    std::vector<Vtx> v;
    for (int i = 0; i < 3000; ++i) v.push_back({f.px(u(rng), u(rng) * 0.66f, z(rng)), glm::vec4(c(rng), c(rng), c(rng), 1)});
    PipelineState ps = no_cull();
    ps.blend[0].enable = true;
    ps.blend[0].src_color = BlendFactor::One;
    ps.blend[0].dst_color = BlendFactor::One;
    ps.depth_stencil.depth_compare = CompareOp::LessOrEqual;
    f.draw(v, {}, ps);
    const PassRecord& r = f.end();
    const Texture& t = f.dev.texture(f.color);
    std::vector<uint8_t> img(t.data(0), t.data(0) + t.size_bytes());
    return std::make_pair(img, r.counters.fragments_depth_passed * 1000003ull + r.counters.blend_ops);
  };
  auto one = render(1), two = render(2), four = render(4);
  EXPECT_EQ(one.first, two.first);
  EXPECT_EQ(one.first, four.first);
  EXPECT_EQ(one.second, two.second);
  EXPECT_EQ(one.second, four.second);
}

TEST(Raster, VertexCacheCountsFifoMisses) {
  // A strip-ordered list reuses two of three vertices per triangle: 2 + n misses for n triangles.
  std::vector<uint32_t> idx;
  for (uint32_t t = 0; t < 10; ++t) idx.insert(idx.end(), {t, t + 1, t + 2});
  EXPECT_EQ(count_vertex_cache_misses(idx.data(), uint32_t(idx.size()), 12), 12u);
  // Revisiting vertex 0 after 40 other vertices were inserted misses again (32-entry FIFO).
  std::vector<uint32_t> far;
  for (uint32_t i = 0; i < 41; ++i) far.push_back(i);
  far.push_back(0);
  EXPECT_EQ(count_vertex_cache_misses(far.data(), uint32_t(far.size()), 41), 42u);
  std::vector<uint32_t> near{0, 1, 2, 3, 0};
  EXPECT_EQ(count_vertex_cache_misses(near.data(), 5, 4), 4u);
}

namespace {

// Writes the varyings as colour and discards lanes whose first varying is above 0.7 (late depth test).
class DiscardFS final : public FragmentShader {
 public:
  const char* name() const override { return "test.discard_fs"; }
  ShaderCost cost() const override { return {}; }
  bool may_discard() const override { return true; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) {
      q.color[0][lane] = q.vary4(0, lane);
      if (q.varyings[0][lane] > 0.7f) q.discarded |= 1u << lane;
    }
  }
};

// Writes depth from the second varying (late depth test with the shader's depth).
class DepthOutFS final : public FragmentShader {
 public:
  const char* name() const override { return "test.depth_out_fs"; }
  ShaderCost cost() const override { return {}; }
  bool writes_depth() const override { return true; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) {
      q.color[0][lane] = q.vary4(0, lane);
      q.depth_out[lane] = q.varyings[1][lane] * 1.5f - 0.25f;
    }
  }
};

const DiscardFS kDiscardFS;
const DepthOutFS kDepthOutFS;

struct Outcome {
  std::vector<uint8_t> color, depth;
  std::vector<uint32_t> rasterized, depth_passed, shaded;
  std::vector<uint64_t> counters;
};

// Random triangles of every kind: tiny, huge (past the guard band), slivers, vertices on pixel centres
// and corners (edges through pixel centres exercise the top-left rule), random 1/w.
std::vector<Vtx> random_triangles(const Fixture& f, uint32_t seed, int count) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Vtx> v;
  for (int i = 0; i < count; ++i) {
    const int kind = i % 5;
    const float cx = u(rng) * f.W, cy = u(rng) * f.H;
    glm::vec2 p[3];
    for (glm::vec2& q : p) {
      switch (kind) {
        case 0: q = {cx + u(rng) * 3 - 1.5f, cy + u(rng) * 3 - 1.5f}; break;                          // tiny
        case 1: q = {(u(rng) * 6 - 2.5f) * f.W, (u(rng) * 6 - 2.5f) * f.H}; break;                  // huge
        case 2: q = {std::floor(u(rng) * f.W) + 0.5f, std::floor(u(rng) * f.H) + 0.5f}; break;      // centres
        case 3: q = {std::floor(u(rng) * (f.W + 1)), std::floor(u(rng) * (f.H + 1))}; break;        // corners
        default: q = {u(rng) * f.W, u(rng) * f.H}; break;
      }
    }
    if (kind == 4 && i % 2) p[2] = p[0] + (p[1] - p[0]) * u(rng) + glm::vec2(u(rng) - 0.5f);  // sliver
    for (const glm::vec2& q : p) {
      const float w = 0.5f + 2.5f * u(rng);
      glm::vec4 c = f.px(q.x, q.y, u(rng));
      v.push_back({glm::vec4(c.x * w, c.y * w, c.z * w, w), glm::vec4(u(rng), u(rng), u(rng), u(rng))});
    }
  }
  return v;
}

Outcome render_with(bool fast, uint32_t w, uint32_t h, Format color_format, Format depth_format,
                    const std::vector<Vtx>& v, const PipelineState& ps, float clear_depth, bool depth_only = false) {
  set_single_sample_fast_path(fast);
  Fixture f(w, h, depth_format, 1, color_format);
  f.begin(clear_depth);
  f.draw(v, {}, ps, depth_only);
  const PassRecord& r = f.end();
  set_single_sample_fast_path(true);
  Outcome o;
  const Texture& c = f.dev.texture(f.color);
  const Texture& d = f.dev.texture(f.depth);
  o.color.assign(c.data(0), c.data(0) + c.size_bytes());
  o.depth.assign(d.data(0), d.data(0) + d.size_bytes());
  o.rasterized.assign(r.pixels->rasterized.begin(), r.pixels->rasterized.end());
  o.depth_passed.assign(r.pixels->depth_passed.begin(), r.pixels->depth_passed.end());
  o.shaded.assign(r.pixels->shaded.begin(), r.pixels->shaded.end());
  const Counters& k = r.counters;
  o.counters = {k.fragments_rasterized, k.fragments_depth_passed, k.fragments_shaded, k.helper_invocations,
                k.quads, k.blend_ops, k.covered_pixels, k.primitives_rasterized};
  return o;
}

void expect_same(const Outcome& a, const Outcome& b, const std::string& what) {
  EXPECT_EQ(a.color, b.color) << what;
  EXPECT_EQ(a.depth, b.depth) << what;
  EXPECT_EQ(a.rasterized, b.rasterized) << what;
  EXPECT_EQ(a.depth_passed, b.depth_passed) << what;
  EXPECT_EQ(a.shaded, b.shaded) << what;
  EXPECT_EQ(a.counters, b.counters) << what;
}

}  // namespace

// The single-sample SIMD path against the general one: bit-identical colour, depth, per-pixel counts
// and counters for every depth compare op, with and without depth writes, early and late tests, depth
// formats with an inline and a generic test, blended and plain, float and UNORM targets, at viewport
// sizes whose last quad row and column fall partly outside.
TEST(Raster, SingleSampleFastPathMatchesGeneralPath) {
#if !(defined(__AVX2__) && defined(__FMA__))
  GTEST_SKIP() << "built without AVX2+FMA (TESSERA_MARCH): the SIMD path is not compiled, both runs would take the general path";
#endif
#if defined(TESSERA_SANITIZED)
  GTEST_SKIP() << "sanitizer build (-O1): GCC does not contract the scalar code into the FMAs the vector path uses, so the two paths round differently there; bit-identity is a property of the optimised build";
#endif
  const CompareOp ops[] = {CompareOp::Never, CompareOp::Less, CompareOp::Equal, CompareOp::LessOrEqual,
                           CompareOp::Greater, CompareOp::NotEqual, CompareOp::GreaterOrEqual, CompareOp::Always};
  uint32_t seed = 1;
  for (auto [w, h] : {std::pair{64u, 64u}, {67u, 45u}, {131u, 97u}}) {
    for (Format df : {Format::D32F, Format::D24S8}) {
      for (int op = 0; op < 8; ++op) {
        for (int write = 0; write < 2; ++write) {
          for (int shader = 0; shader < 4; ++shader) {  // plain, discard, depth out, depth only
            PipelineState ps = no_cull();
            ps.depth_stencil.depth_compare = ops[op];
            ps.depth_stencil.depth_write = write == 1;
            ps.fs = shader == 1 ? static_cast<const FragmentShader*>(&kDiscardFS)
                  : shader == 2 ? static_cast<const FragmentShader*>(&kDepthOutFS) : nullptr;
            const bool depth_only = shader == 3;
            Fixture probe(w, h);
            const std::vector<Vtx> v = random_triangles(probe, seed++, 60);
            const float clear = op % 2 ? 0.6f : 1.0f;
            for (Format cf : {Format::RGBA32F, Format::RGBA8}) {
              const std::string what = std::to_string(w) + "x" + std::to_string(h) + " " + format_info(df).name +
                                       " op " + std::to_string(op) + " write " + std::to_string(write) +
                                       " shader " + std::to_string(shader) + " " + format_info(cf).name;
              expect_same(render_with(true, w, h, cf, df, v, ps, clear, depth_only),
                          render_with(false, w, h, cf, df, v, ps, clear, depth_only), what);
            }
          }
        }
      }
    }
  }
  // Blending, full-coverage quads (a triangle far larger than the viewport) and no depth test.
  for (auto [w, h] : {std::pair{64u, 64u}, {67u, 45u}}) {
    PipelineState ps = no_cull();
    ps.depth_stencil.depth_test = false;
    ps.blend[0].enable = true;
    ps.blend[0].src_color = BlendFactor::SrcAlpha;
    ps.blend[0].dst_color = BlendFactor::OneMinusSrcAlpha;
    Fixture probe(w, h);
    std::vector<Vtx> v = random_triangles(probe, seed++, 40);
    v.push_back({probe.px(-3.0f * w, -3.0f * h), glm::vec4(0.2f, 0.4f, 0.6f, 0.5f)});
    v.push_back({probe.px(5.0f * w, -3.0f * h), glm::vec4(0.2f, 0.4f, 0.6f, 0.5f)});
    v.push_back({probe.px(-3.0f * w, 5.0f * h), glm::vec4(0.2f, 0.4f, 0.6f, 0.5f)});
    for (Format cf : {Format::RGBA32F, Format::RGBA8, Format::RGBA8_SRGB, Format::RGBA16F}) {
      expect_same(render_with(true, w, h, cf, Format::D32F, v, ps, 1.0f), render_with(false, w, h, cf, Format::D32F, v, ps, 1.0f),
                  std::string("blend ") + format_info(cf).name);
      PipelineState plain = ps;
      plain.blend[0].enable = false;
      expect_same(render_with(true, w, h, cf, Format::D32F, v, plain, 1.0f),
                  render_with(false, w, h, cf, Format::D32F, v, plain, 1.0f), std::string("plain ") + format_info(cf).name);
    }
  }
}

// The rasterizer makes a draw's state once per run of a tile's triangles of one draw and facing: a
// change of draw or of facing inside a tile must take the new state. One 16x8 tile, D24S8, no depth test,
// RGBA32F colour; the same results on the SIMD and the general path.
//  draw 1: left half (x 0-8) front-facing, right half (x 8-16) back-facing, their triangles interleaved
//          (front, back, front, back); stencil Replace with reference 3 front, 5 back; colour plain,
//          red on the left, green on the right.
//  draw 2: the whole tile, stencil Equal 3 (Keep), additive blend One + One of (0, 0.25, 0, 0).
//  draw 3: x 4-6, draw 1's pipeline with front reference 7, blue.
// By hand: (2,2) red + (0, 0.25, 0, 0) = (1, 0.25, 0, 1), stencil 3; (5,2) blue, stencil 7; (12,2) green,
// stencil 5 (draw 2 fails there). Depth-passed fragments 16x8 + 8x8 + 2x8 = 208; blend ops 8x8 = 64.
TEST(Raster, DrawAndFacingChangesInsideATileTakeTheirOwnState) {
  for (bool fast : {true, false}) {
    set_single_sample_fast_path(fast);
    const uint32_t W = 16, H = 8;
    Fixture f(W, H, Format::D24S8);
    f.begin();
    PipelineState mark = no_cull();
    mark.depth_stencil.depth_test = false;
    mark.depth_stencil.stencil_test = true;
    mark.depth_stencil.front.pass = mark.depth_stencil.back.pass = StencilOp::Replace;
    mark.depth_stencil.front.reference = 3;
    mark.depth_stencil.back.reference = 5;
    std::vector<Vtx> v;
    std::vector<uint32_t> left, right, idx;
    quad(f, 0, 0, 8, 8, 0.5f, glm::vec4(1, 0, 0, 1), v, left);
    quad(f, 8, 0, 16, 8, 0.5f, glm::vec4(0, 1, 0, 1), v, right);
    for (int t = 0; t < 2; ++t) {
      idx.insert(idx.end(), left.begin() + 3 * t, left.begin() + 3 * t + 3);
      idx.insert(idx.end(), {right[3 * t + 2], right[3 * t + 1], right[3 * t]});  // reversed: back-facing
    }
    f.draw(v, idx, mark);
    PipelineState add = no_cull();
    add.depth_stencil.depth_test = false;
    add.depth_stencil.stencil_test = true;
    add.depth_stencil.front.compare = add.depth_stencil.back.compare = CompareOp::Equal;
    add.depth_stencil.front.reference = add.depth_stencil.back.reference = 3;
    add.blend[0].enable = true;
    add.blend[0].src_color = add.blend[0].dst_color = BlendFactor::One;
    add.blend[0].src_alpha = add.blend[0].dst_alpha = BlendFactor::One;
    v.clear();
    idx.clear();
    quad(f, 0, 0, 16, 8, 0.5f, glm::vec4(0, 0.25f, 0, 0), v, idx);
    f.draw(v, idx, add);
    PipelineState mark7 = mark;
    mark7.depth_stencil.front.reference = 7;
    v.clear();
    idx.clear();
    quad(f, 4, 0, 6, 8, 0.5f, glm::vec4(0, 0, 1, 1), v, idx);
    f.draw(v, idx, mark7);
    const PassRecord& rec = f.end();
    set_single_sample_fast_path(true);
    const Texture& c = f.dev.texture(f.color);
    const Texture& st = f.dev.texture(f.depth);
    auto color = [&](uint32_t x, uint32_t y) { return c.load(0, 0, x, y, 0); };
    auto stencil = [&](uint32_t x, uint32_t y) { return decode_stencil(Format::D24S8, st.data(st.offset(0, 0, x, y))); };
    const std::string path = fast ? "SIMD path" : "general path";
    EXPECT_EQ(color(2, 2), glm::vec4(1, 0.25f, 0, 1)) << path;
    EXPECT_EQ(stencil(2, 2), 3) << path;
    EXPECT_EQ(color(5, 2), glm::vec4(0, 0, 1, 1)) << path;
    EXPECT_EQ(stencil(5, 2), 7) << path;
    EXPECT_EQ(color(12, 2), glm::vec4(0, 1, 0, 1)) << path;
    EXPECT_EQ(stencil(12, 2), 5) << path;
    EXPECT_EQ(rec.counters.fragments_depth_passed, uint64_t(16 * 8 + 8 * 8 + 2 * 8)) << path;
    EXPECT_EQ(rec.counters.blend_ops, uint64_t(8 * 8)) << path;
  }
}

// Set-up runs a draw in chunks of equal size (5000 triangles: 3 chunks of 1667, 1667 and 1666) and keeps
// submission order across them. Every triangle covers pixel (0,0) alone (corners (0,0), (0,1.5), (1.5,0):
// the centre (0.5,0.5) is inside, (1.5,0.5) and (0.5,1.5) are not), depth test Always with writes, and
// triangle i at depth (i + 1) / 8192, which interpolation keeps exactly (equal depths at the corners): the
// last one's depth, 5000 / 8192 = 0.6103515625, is left, at 1, 2 and 4 threads.
TEST(Raster, SetupChunksKeepSubmissionOrder) {
  for (int threads : {1, 2, 4}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    Fixture f(8, 8);
    f.begin();
    PipelineState ps = no_cull();
    ps.depth_stencil.depth_compare = CompareOp::Always;
    std::vector<Vtx> v;
    for (int i = 0; i < 5000; ++i) {
      const float z = float(i + 1) / 8192.0f;
      for (glm::vec2 p : {glm::vec2(0, 0), glm::vec2(0, 1.5f), glm::vec2(1.5f, 0)}) v.push_back({f.px(p.x, p.y, z), glm::vec4(1)});
    }
    f.draw(v, {}, ps);
    const PassRecord& r = f.end();
    const Texture& d = f.dev.texture(f.depth);
    float z;
    std::memcpy(&z, d.data(d.offset(0, 0, 0, 0)), 4);
    EXPECT_EQ(z, 0.6103515625f) << threads << " threads";
    EXPECT_EQ(r.counters.primitives_rasterized, 5000u) << threads << " threads";
    EXPECT_EQ(r.counters.fragments_rasterized, 5000u) << threads << " threads";
    EXPECT_EQ(r.pixels->rasterized[0], 5000u) << threads << " threads";
    EXPECT_EQ(r.pixels->rasterized[1], 0u) << threads << " threads";
  }
}

// Binning runs over groups of the store's chunks (at most 64 groups; each draw's set-up adds a chunk):
// 70 draws of one triangle each, corners (-100,-100), (-100,400), (400,-100) on a 100x100 viewport (the
// inside is x + y < 300, so every pixel of all four 64-px tiles), draw d at depth (d + 1) / 128 with the
// test Always: every pixel is rasterized 70 times, 70 x 10000 fragments, and the last draw's depth,
// 70 / 128 = 0.546875, is left in every tile's corner pixels, at 1, 2 and 4 threads.
TEST(Raster, BinningOverChunkGroupsKeepsSubmissionOrder) {
  for (int threads : {1, 2, 4}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    Fixture f(100, 100);
    f.begin();
    PipelineState ps = no_cull();
    ps.depth_stencil.depth_compare = CompareOp::Always;
    for (int d = 0; d < 70; ++d) {
      const float z = float(d + 1) / 128.0f;
      f.draw({{f.px(-100, -100, z), glm::vec4(1)}, {f.px(-100, 400, z), glm::vec4(1)}, {f.px(400, -100, z), glm::vec4(1)}}, {}, ps);
    }
    const PassRecord& r = f.end();
    const Texture& depth = f.dev.texture(f.depth);
    for (auto [x, y] : {std::pair{0u, 0u}, {63u, 0u}, {64u, 0u}, {99u, 63u}, {0u, 64u}, {99u, 99u}}) {
      float z;
      std::memcpy(&z, depth.data(depth.offset(0, 0, x, y)), 4);
      EXPECT_EQ(z, 0.546875f) << threads << " threads, pixel " << x << "," << y;
      EXPECT_EQ(r.pixels->rasterized[y * 100 + x], 70u) << threads << " threads, pixel " << x << "," << y;
    }
    EXPECT_EQ(r.counters.fragments_rasterized, 700000u) << threads << " threads";
  }
}

// An indexed draw's vertex-cache misses are counted once and added for every instance: indices 0..39
// then 0..7 miss 40 + 8 = 48 times in the 32-entry FIFO (after 40 insertions it holds 8..39), so three
// instances shade 3 x 48 = 144 vertices and fetch 3 x 48 = 144.
TEST(Raster, InstancedDrawsCountVertexCacheMissesPerInstance) {
  Fixture f(16, 16);
  f.begin();
  std::vector<glm::vec4> pos(40, f.px(1, 1)), var(40, glm::vec4(1));
  std::vector<uint32_t> idx;
  for (uint32_t i = 0; i < 40; ++i) idx.push_back(i);
  for (uint32_t i = 0; i < 8; ++i) idx.push_back(i);
  ResourceId pb = f.dev.create_buffer("pos", pos.size() * 16), vb = f.dev.create_buffer("var", var.size() * 16);
  ResourceId ib = f.dev.create_buffer("idx", idx.size() * 4);
  f.dev.upload_buffer(pb, 0, pos.data(), pos.size() * 16);
  f.dev.upload_buffer(vb, 0, var.data(), var.size() * 16);
  f.dev.upload_buffer(ib, 0, idx.data(), idx.size() * 4);
  DrawCommand cmd;
  cmd.pipeline = no_cull();
  cmd.pipeline.vs = &kVS;
  cmd.pipeline.fs = &kFS;
  cmd.attributes[0] = {pb, 0, 16, AttribFormat::Float4, false};
  cmd.attributes[1] = {vb, 0, 16, AttribFormat::Float4, false};
  cmd.index_buffer = ib;
  cmd.count = uint32_t(idx.size());
  cmd.instance_count = 3;
  cmd.label = "instanced";
  f.dev.draw(cmd);
  const PassRecord& r = f.end();
  EXPECT_EQ(r.counters.vertices_shaded, 144u);
  EXPECT_EQ(r.counters.vertices_fetched, 144u);
}
