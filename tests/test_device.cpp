// The device's commands against closed-form expectations: compute dispatches, subpasses with input
// attachments, load ops, late Z with discard, early Z, helper lanes, colour write masks, blend counts,
// MSAA counts, and bad commands rejected as input errors.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <atomic>
#include <bit>
#include <cstring>
#include <vector>

#include "sim/common.h"
#include "sim/device.h"
#include "sim/raster.h"

using namespace tessera;

namespace {

// ---- shaders ----

// Attribute 0 is the clip position.
class ClipVS final : public VertexShader {
 public:
  const char* name() const override { return "test_device.clip_vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override { out.clip = in.attr[0]; }
};

// Vertex index -> one triangle covering the viewport at depth 0.5.
class FullscreenVS final : public VertexShader {
 public:
  const char* name() const override { return "test_device.fullscreen_vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override {
    float x = float((in.vertex_index << 1) & 2), y = float(in.vertex_index & 2);
    out.clip = glm::vec4(x * 2.0f - 1.0f, 1.0f - y * 2.0f, 0.5f, 1.0f);
  }
};

// Writes the colour in its uniforms and counts the live lanes it was invoked for. With `discard`, it may
// discard (late Z) and discards the lanes at odd x when `discard_odd`.
class CountingFS final : public FragmentShader {
 public:
  CountingFS(const char* n, bool may_discard, bool discard_odd) : name_(n), may_discard_(may_discard), odd_(discard_odd) {}
  const char* name() const override { return name_; }
  ShaderCost cost() const override { return {}; }
  bool may_discard() const override { return may_discard_; }
  void run(FragmentQuad& q) const override {
    invocations += std::popcount(q.live);
    const glm::vec4 c = q.res->uniforms ? q.res->u<glm::vec4>() : glm::vec4(1.0f);
    for (int lane = 0; lane < 4; ++lane) {
      q.color[0][lane] = c;
      if (odd_ && ((q.x + (lane & 1)) & 1)) q.discarded |= 1u << lane;
    }
  }
  mutable std::atomic<uint64_t> invocations{0};

 private:
  const char* name_;
  bool may_discard_, odd_;
};

// Writes (x, y, 0.25, 1) at each pixel: exact in RGBA16F for the small sizes used here.
class PositionFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_device.position_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(float(q.x + (lane & 1)), float(q.y + (lane >> 1)), 0.25f, 1.0f);
  }
};

// Twice input attachment 0.
class DoubleInputFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_device.double_input_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = 2.0f * q.input(0, lane);
  }
};

// Local size 8x8x1; invocation i of group g writes g.x | g.y << 8 | g.z << 16 | i << 24 at its global
// linear index (groups in x-fastest order, 64 entries each).
class GroupIdCS final : public ComputeShader {
 public:
  const char* name() const override { return "test_device.group_id_cs"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {}; }
  void run_group(ComputeContext& ctx) const override {
    const glm::uvec3 g = ctx.group_id, n = ctx.group_count;
    const uint64_t group = (uint64_t(g.z) * n.y + g.y) * n.x + g.x;
    uint8_t* out = ctx.rw_buffers[0]->bytes.data();
    for (uint32_t i = 0; i < 64; ++i) {
      uint32_t v = g.x | g.y << 8 | g.z << 16 | i << 24;
      std::memcpy(out + (group * 64 + i) * 4, &v, 4);
    }
  }
};

const ClipVS kClipVS;
const FullscreenVS kFullscreenVS;
const PositionFS kPositionFS;
const DoubleInputFS kDoubleInputFS;
const GroupIdCS kGroupIdCS;

// ---- helpers ----

TextureDesc tex(const std::string& name, Format f, uint32_t w, uint32_t h, uint32_t samples = 1) {
  TextureDesc d;
  d.name = name;
  d.format = f;
  d.width = w;
  d.height = h;
  d.samples = samples;
  return d;
}

AttachmentDesc attachment(const std::string& name, ResourceId t, LoadOp load = LoadOp::Clear) {
  AttachmentDesc a;
  a.name = name;
  a.texture = t;
  a.load = load;
  return a;
}

void begin(Device& dev, std::vector<AttachmentDesc> atts, std::vector<SubpassDesc> subpasses = {}) {
  RenderPassDesc rp;
  rp.name = "pass";
  rp.attachments = std::move(atts);
  rp.subpasses = std::move(subpasses);
  dev.begin_render_pass(rp);
}

PipelineState pipeline(const FragmentShader* fs, bool depth_test = true) {
  PipelineState ps;
  ps.vs = &kClipVS;
  ps.fs = fs;
  ps.raster.cull = CullMode::None;
  ps.depth_stencil.depth_test = depth_test;
  ps.depth_stencil.depth_write = depth_test;
  return ps;
}

// Non-indexed triangles from clip positions.
void draw(Device& dev, const std::vector<glm::vec4>& pos, const PipelineState& ps, const glm::vec4& color = glm::vec4(1.0f)) {
  ResourceId b = dev.create_buffer("pos", pos.size() * 16);
  dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  DrawCommand cmd;
  cmd.pipeline = ps;
  cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
  cmd.count = uint32_t(pos.size());
  cmd.bindings.set_uniforms(color);
  cmd.label = "test";
  dev.draw(cmd);
}

// The full-screen triangle (vertex-index driven, no buffers).
void draw_fullscreen(Device& dev, const FragmentShader* fs, const glm::vec4& color = glm::vec4(1.0f)) {
  DrawCommand cmd;
  cmd.pipeline.vs = &kFullscreenVS;
  cmd.pipeline.fs = fs;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.pipeline.depth_stencil.depth_test = false;
  cmd.pipeline.depth_stencil.depth_write = false;
  cmd.count = 3;
  cmd.bindings.set_uniforms(color);
  cmd.label = "fullscreen";
  dev.draw(cmd);
}

// Window pixel (row 0 at the top) to clip space at depth z.
glm::vec4 px(float x, float y, float z, uint32_t W, uint32_t H) { return {x / W * 2.0f - 1.0f, 1.0f - y / H * 2.0f, z, 1.0f}; }

// Two triangles covering the rectangle [x0,x1) x [y0,y1) at depth z.
std::vector<glm::vec4> rect(float x0, float y0, float x1, float y1, float z, uint32_t W, uint32_t H) {
  glm::vec4 a = px(x0, y0, z, W, H), b = px(x0, y1, z, W, H), c = px(x1, y1, z, W, H), d = px(x1, y0, z, W, H);
  return {a, b, c, a, c, d};
}

}  // namespace

TEST(Device, ComputeDispatchWritesEveryInvocationOnce) {
  const glm::uvec3 groups(3, 2, 2);
  const uint64_t workgroups = 3 * 2 * 2, invocations = workgroups * 64;
  auto run = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    Device dev;
    ResourceId buf = dev.create_buffer("out", invocations * 4);
    std::vector<uint32_t> init(invocations, 0xFFFFFFFFu);
    dev.upload_buffer(buf, 0, init.data(), init.size() * 4);
    DispatchCommand cmd;
    cmd.cs = &kGroupIdCS;
    cmd.groups = groups;
    cmd.rw_buffers[0] = buf;
    dev.dispatch("fill", cmd);
    EXPECT_EQ(dev.passes().size(), 1u);
    const PassRecord& r = dev.passes().back();
    EXPECT_EQ(r.name, "fill");
    EXPECT_EQ(r.kind, PassKind::Compute);
    EXPECT_EQ(r.dispatches, 1u);
    EXPECT_EQ(r.counters.workgroups, workgroups);
    EXPECT_EQ(r.counters.invocations, invocations);
    std::vector<uint32_t> out(invocations);
    std::memcpy(out.data(), dev.buffer(buf).bytes.data(), out.size() * 4);
    return out;
  };
  const std::vector<uint32_t> one = run(1), two = run(2);
  for (uint32_t z = 0; z < groups.z; ++z)
    for (uint32_t y = 0; y < groups.y; ++y)
      for (uint32_t x = 0; x < groups.x; ++x)
        for (uint32_t i = 0; i < 64; ++i) {
          const size_t at = ((size_t(z) * groups.y + y) * groups.x + x) * 64 + i;
          ASSERT_EQ(one[at], x | y << 8 | z << 16 | i << 24) << "group " << x << "," << y << "," << z << " lane " << i;
        }
  EXPECT_EQ(one, two) << "results must not depend on the thread count";
}

TEST(Device, SubpassReadsTheFirstSubpassAsInputAttachment) {
  const uint32_t W = 13, H = 9;
  Device dev;
  ResourceId a = dev.create_texture(tex("A", Format::RGBA16F, W, H));
  ResourceId b = dev.create_texture(tex("B", Format::RGBA16F, W, H));
  SubpassDesc s0, s1;
  s0.colors = {0};
  s1.colors = {1};
  s1.inputs = {0};
  begin(dev, {attachment("A", a), attachment("B", b)}, {s0, s1});
  draw_fullscreen(dev, &kPositionFS);
  dev.next_subpass();
  draw_fullscreen(dev, &kDoubleInputFS);
  dev.end_render_pass();
  const Texture& tb = dev.texture(b);
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) ASSERT_EQ(tb.load(0, 0, x, y), glm::vec4(2.0f * x, 2.0f * y, 0.5f, 2.0f)) << x << "," << y;
  const PassRecord& r = dev.passes().back();
  ASSERT_EQ(r.attachments.size(), 2u);
  EXPECT_EQ(r.attachments[0].name, "A");
  EXPECT_EQ(r.attachments[1].name, "B");
  EXPECT_EQ(r.attachment_info[0].format, Format::RGBA16F);
  EXPECT_EQ(r.attachment_info[1].format, Format::RGBA16F);
  EXPECT_EQ(r.draws, 2u);
  // Each subpass shades every pixel once.
  EXPECT_EQ(r.counters.fragments_shaded, 2ull * W * H);
}

TEST(Device, LoadOpsKeepOrClear) {
  const uint32_t W = 8, H = 6;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
  ResourceId z = dev.create_texture(tex("depth", Format::D32F, W, H));
  ResourceId ds = dev.create_texture(tex("ds", Format::D24S8, W, H));
  const glm::vec4 first(0.25f, 0.5f, 0.75f, 1.0f), second(1.0f, 0.0f, 0.5f, 0.25f);

  AttachmentDesc ca = attachment("color", c), za = attachment("depth", z);
  ca.clear_color = first;
  za.clear_depth = 0.75f;
  begin(dev, {ca, za});
  dev.end_render_pass();
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      ASSERT_EQ(dev.texture(c).load(0, 0, x, y), first);
      ASSERT_EQ(dev.texture(z).load_depth(x, y), 0.75f);
    }

  // LOAD keeps the contents; a draw into the left half changes only that half (depth 0.5 < 0.75).
  CountingFS fs("test_device.load_fs", false, false);
  begin(dev, {attachment("color", c, LoadOp::Load), attachment("depth", z, LoadOp::Load)});
  draw(dev, rect(0, 0, W / 2, H, 0.5f, W, H), pipeline(&fs), second);
  dev.end_render_pass();
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      ASSERT_EQ(dev.texture(c).load(0, 0, x, y), x < W / 2 ? second : first) << x << "," << y;
      ASSERT_EQ(dev.texture(z).load_depth(x, y), x < W / 2 ? 0.5f : 0.75f) << x << "," << y;
    }

  // CLEAR again replaces everything.
  ca.clear_color = second;
  za.clear_depth = 0.125f;
  begin(dev, {ca, za});
  dev.end_render_pass();
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      ASSERT_EQ(dev.texture(c).load(0, 0, x, y), second);
      ASSERT_EQ(dev.texture(z).load_depth(x, y), 0.125f);
    }

  // D24S8: depth as 24-bit UNORM, stencil exact; LOAD keeps the stored bits.
  AttachmentDesc dsa = attachment("ds", ds);
  dsa.clear_depth = 0.25f;
  dsa.clear_stencil = 7;
  begin(dev, {dsa});
  dev.end_render_pass();
  const Texture& t = dev.texture(ds);
  std::vector<uint8_t> bits(t.data(0), t.data(0) + t.size_bytes());
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      ASSERT_NEAR(t.load_depth(x, y), 0.25, 1.0 / 16777215.0);
      ASSERT_EQ(decode_stencil(Format::D24S8, t.data(t.offset(0, 0, x, y))), 7);
    }
  begin(dev, {attachment("ds", ds, LoadOp::Load)});
  dev.end_render_pass();
  EXPECT_TRUE(std::equal(bits.begin(), bits.end(), t.data(0))) << "LOAD must keep depth and stencil";
}

TEST(Device, DiscardGoesThroughLateZ) {
  // A full-screen rectangle at depth 0.5 whose shader discards the odd columns: every covered pixel is
  // shaded, only the even columns pass and write depth.
  const uint32_t W = 16, H = 8;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
  ResourceId z = dev.create_texture(tex("depth", Format::D32F, W, H));
  CountingFS fs("test_device.discard_odd_fs", true, true);
  begin(dev, {attachment("color", c), attachment("depth", z)});
  draw(dev, rect(0, 0, W, H, 0.5f, W, H), pipeline(&fs), glm::vec4(1.0f));
  dev.end_render_pass();
  const PassRecord& r = dev.passes().back();
  EXPECT_EQ(r.counters.fragments_rasterized, uint64_t(W) * H);
  EXPECT_EQ(r.counters.fragments_shaded, uint64_t(W) * H);
  EXPECT_EQ(r.counters.fragments_depth_passed, uint64_t(W) * H / 2);
  EXPECT_EQ(fs.invocations.load(), uint64_t(W) * H);
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      const bool kept = x % 2 == 0;
      ASSERT_EQ(dev.texture(z).load_depth(x, y), kept ? 0.5f : 1.0f) << x << "," << y;
      ASSERT_EQ(dev.texture(c).load(0, 0, x, y), kept ? glm::vec4(1.0f) : glm::vec4(0.0f)) << x << "," << y;
    }
}

TEST(Device, EarlyZSkipsHiddenFragmentsUnlessTheShaderMayDiscard) {
  const uint32_t W = 20, H = 12;
  for (bool discarding : {false, true}) {
    Device dev;
    ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
    ResourceId z = dev.create_texture(tex("depth", Format::D32F, W, H));
    CountingFS occluder("test_device.occluder_fs", false, false);
    // The hidden draw's shader may discard (but discards nothing).
    CountingFS hidden(discarding ? "test_device.hidden_late_fs" : "test_device.hidden_early_fs", discarding, false);
    begin(dev, {attachment("color", c), attachment("depth", z)});
    draw(dev, rect(0, 0, W, H, 0.25f, W, H), pipeline(&occluder), glm::vec4(0.0f, 1.0f, 0.0f, 1.0f));
    draw(dev, rect(0, 0, W, H, 0.75f, W, H), pipeline(&hidden), glm::vec4(1.0f, 0.0f, 0.0f, 1.0f));
    dev.end_render_pass();
    const PassRecord& r = dev.passes().back();
    const uint64_t n = uint64_t(W) * H;
    EXPECT_EQ(occluder.invocations.load(), n);
    EXPECT_EQ(hidden.invocations.load(), discarding ? n : 0u) << "late Z runs the shader before the test";
    EXPECT_EQ(r.counters.fragments_rasterized, 2 * n);
    EXPECT_EQ(r.counters.fragments_shaded, discarding ? 2 * n : n);
    EXPECT_EQ(r.counters.fragments_depth_passed, n) << "only the occluder passes";
    for (uint32_t y = 0; y < H; ++y)
      for (uint32_t x = 0; x < W; ++x) ASSERT_EQ(dev.texture(c).load(0, 0, x, y), glm::vec4(0.0f, 1.0f, 0.0f, 1.0f));
  }
}

TEST(Device, SinglePixelTriangleHasThreeHelperLanes) {
  const uint32_t W = 16, H = 16;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
  CountingFS fs("test_device.helper_fs", false, false);
  begin(dev, {attachment("color", c)});
  // Contains exactly the centre of pixel (5,5): lane 3 of the quad at (4,4).
  draw(dev, {px(5.3f, 5.3f, 0.5f, W, H), px(5.3f, 5.9f, 0.5f, W, H), px(5.9f, 5.3f, 0.5f, W, H)}, pipeline(&fs, false));
  dev.end_render_pass();
  const PassRecord& r = dev.passes().back();
  EXPECT_EQ(r.counters.fragments_rasterized, 1u);
  EXPECT_EQ(r.counters.quads, 1u);
  EXPECT_EQ(r.counters.fragments_shaded, 1u);
  EXPECT_EQ(r.counters.helper_invocations, 3u);
  EXPECT_EQ(dev.texture(c).load(0, 0, 5, 5), glm::vec4(1.0f));
  EXPECT_EQ(dev.texture(c).load(0, 0, 4, 4), glm::vec4(0.0f)) << "helper lanes write nothing";
}

TEST(Device, ColorWriteMaskKeepsMaskedChannels) {
  const uint32_t W = 8, H = 4;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
  AttachmentDesc ca = attachment("color", c);
  ca.clear_color = glm::vec4(0.25f, 0.5f, 0.75f, 0.125f);
  CountingFS fs("test_device.mask_fs", false, false);
  PipelineState ps = pipeline(&fs, false);
  ps.blend[0].write_mask = 0x3;  // R and G only
  begin(dev, {ca});
  draw(dev, rect(0, 0, W, H, 0.5f, W, H), ps, glm::vec4(1.0f, 1.0f, 1.0f, 1.0f));
  dev.end_render_pass();
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) ASSERT_EQ(dev.texture(c).load(0, 0, x, y), glm::vec4(1.0f, 1.0f, 0.75f, 0.125f)) << x << "," << y;
}

TEST(Device, BlendOpsCountEveryBlendedPixel) {
  // N additive full-screen triangles at W x H: N*W*H blends, and the sum is N times the source.
  const uint32_t W = 37, H = 23, N = 3;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
  CountingFS fs("test_device.blend_fs", false, false);
  PipelineState ps = pipeline(&fs, false);
  ps.blend[0].enable = true;
  ps.blend[0].src_color = ps.blend[0].dst_color = BlendFactor::One;
  ps.blend[0].src_alpha = ps.blend[0].dst_alpha = BlendFactor::One;
  begin(dev, {attachment("color", c)});
  for (uint32_t i = 0; i < N; ++i)
    draw(dev, {glm::vec4(-1, -1, 0.5f, 1), glm::vec4(3, -1, 0.5f, 1), glm::vec4(-1, 3, 0.5f, 1)}, ps, glm::vec4(0.25f));
  dev.end_render_pass();
  const PassRecord& r = dev.passes().back();
  EXPECT_EQ(r.counters.blend_ops, uint64_t(N) * W * H);
  EXPECT_EQ(r.counters.fragments_shaded, uint64_t(N) * W * H);
  EXPECT_EQ(r.counters.covered_pixels, uint64_t(W) * H);
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) ASSERT_EQ(dev.texture(c).load(0, 0, x, y), glm::vec4(0.75f)) << x << "," << y;
}

TEST(Device, MsaaCountsPixelsNotSamples) {
  // 4x MSAA with D32F. One triangle whose only edge in the viewport is the vertical line x = 4.5: columns
  // 0-3 fully covered, column 4 half (standard positions: samples 0 and 2 at x = 0.375 and 0.125).
  const uint32_t W = 8, H = 8;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H, 4));
  ResourceId z = dev.create_texture(tex("depth", Format::D32F, W, H, 4));
  CountingFS fs("test_device.msaa_fs", false, false);
  begin(dev, {attachment("color", c), attachment("depth", z)});
  draw(dev, {px(4.5f, -20, 0.5f, W, H), px(-40, 4, 0.5f, W, H), px(4.5f, 28, 0.5f, W, H)}, pipeline(&fs));
  dev.end_render_pass();
  const PassRecord& r = dev.passes().back();
  EXPECT_EQ(r.counters.fragments_rasterized, uint64_t(5) * H) << "pixels with any covered sample, not 4*4+2 samples per row";
  EXPECT_EQ(r.counters.fragments_depth_passed, uint64_t(5) * H);
  EXPECT_EQ(r.counters.fragments_shaded, uint64_t(5) * H) << "one invocation per pixel";
  EXPECT_EQ(r.counters.covered_pixels, uint64_t(5) * H);
  const Texture& d = dev.texture(z);
  for (uint32_t y = 0; y < H; ++y) {
    for (uint32_t s = 0; s < 4; ++s) {
      EXPECT_EQ(d.load_depth(3, y, s), 0.5f);
      EXPECT_EQ(d.load_depth(4, y, s), (s == 0 || s == 2) ? 0.5f : 1.0f) << "sample " << s;
      EXPECT_EQ(d.load_depth(5, y, s), 1.0f);
    }
  }
}

TEST(Device, BadCommandsAreInputErrors) {
  const uint32_t W = 8, H = 8;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
  CountingFS fs("test_device.bad_fs", false, false);
  ResourceId three = dev.create_buffer("three_vertices", 3 * 16);  // three vec4 positions
  std::vector<glm::vec4> pos = {px(0, 0, 0.5f, W, H), px(0, 8, 0.5f, W, H), px(8, 8, 0.5f, W, H)};
  dev.upload_buffer(three, 0, pos.data(), 48);
  auto base = [&] {
    DrawCommand cmd;
    cmd.pipeline = pipeline(&fs, false);
    cmd.attributes[0] = {three, 0, 16, AttribFormat::Float4, false};
    cmd.count = 3;
    cmd.label = "bad";
    return cmd;
  };

  EXPECT_THROW(dev.draw(base()), InputError) << "draw outside a render pass";

  begin(dev, {attachment("color", c)});
  {
    DrawCommand cmd = base();
    ResourceId ib = dev.create_buffer("two_indices", 2 * 4);
    cmd.index_buffer = ib;  // 3 indices from a buffer of 2
    EXPECT_THROW(dev.draw(cmd), InputError) << "index buffer too short";
  }
  {
    DrawCommand cmd = base();
    ResourceId ib = dev.create_buffer("three_indices", 3 * 4);
    cmd.index_buffer = ib;
    cmd.first_index = 1;  // indices 1..3 of 0..2
    EXPECT_THROW(dev.draw(cmd), InputError) << "index range past the end";
  }
  {
    DrawCommand cmd = base();
    cmd.count = 6;  // six vertices from a buffer of three
    EXPECT_THROW(dev.draw(cmd), InputError) << "vertex attribute past its buffer";
  }
  {
    DrawCommand cmd = base();
    std::vector<uint32_t> idx = {0, 1, 5};  // index 5 of three vertices
    ResourceId ib = dev.create_buffer("far_index", 12);
    dev.upload_buffer(ib, 0, idx.data(), 12);
    cmd.index_buffer = ib;
    EXPECT_THROW(dev.draw(cmd), InputError) << "an index past the vertex buffer";
  }
  {
    DrawCommand cmd = base();
    cmd.attributes[0].offset_bytes = 16;  // vertices 1..3 of 0..2
    EXPECT_THROW(dev.draw(cmd), InputError) << "attribute offset pushes the last vertex past the buffer";
  }
  {
    DrawCommand cmd = base();
    cmd.attributes[1] = {three, 0, 16, AttribFormat::Float4, true};
    cmd.instance_count = 4;  // per-instance data for 4 instances from 3 entries
    EXPECT_THROW(dev.draw(cmd), InputError) << "per-instance attribute past its buffer";
  }
  // The pass still works after rejected draws.
  dev.draw(base());
  dev.end_render_pass();
  EXPECT_EQ(dev.passes().back().counters.primitives_in, 1u);
  EXPECT_GT(dev.passes().back().counters.fragments_shaded, 0u);
}

TEST(Device, NoDepthWritesWithTheTestOff) {
  // Vulkan, GL and D3D write depth only when the depth test is enabled: with the test off and depth
  // writes on, the buffer keeps its clear value, whether the shader may discard (late Z) or not.
  const uint32_t W = 8, H = 4;
  for (int k = 0; k < 2; ++k) {
    Device dev;
    ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
    ResourceId z = dev.create_texture(tex("depth", Format::D32F, W, H));
    CountingFS fs(k ? "test_device.nowrite_late_fs" : "test_device.nowrite_early_fs", k == 1, false);
    PipelineState ps = pipeline(&fs, false);
    ps.depth_stencil.depth_write = true;
    begin(dev, {attachment("color", c), attachment("depth", z)});
    draw(dev, rect(0, 0, W, H, 0.5f, W, H), ps);
    dev.end_render_pass();
    EXPECT_EQ(dev.texture(z).load_depth(3, 2), 1.0f) << (k ? "late" : "early") << " path";
    EXPECT_EQ(dev.passes().back().counters.fragments_shaded, uint64_t(W) * H);
  }
}

TEST(Device, MismatchedSampleCountsAreInputErrors) {
  // A single-sampled colour target with a 4x depth target: the rasterizer would write four samples per
  // pixel into the colour target. The pass (or its first draw) must be rejected.
  const uint32_t W = 8, H = 8;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H, 1));
  ResourceId z = dev.create_texture(tex("depth", Format::D32F, W, H, 4));
  CountingFS fs("test_device.mismatch_fs", false, false);
  bool rejected = false;
  try {
    begin(dev, {attachment("color", c), attachment("depth", z)});
    draw(dev, rect(0, 0, W, H, 0.5f, W, H), pipeline(&fs));
  } catch (const InputError&) {
    rejected = true;
  }
  EXPECT_TRUE(rejected) << "a subpass mixing sample counts must be rejected before anything is drawn";
}

TEST(Device, CopiesCheckShapesAndBounds) {
  Device dev;
  TextureDesc a;
  a.name = "a";
  a.format = Format::RGBA8;
  a.width = a.height = 4;
  TextureDesc b = a;
  b.name = "b";
  b.width = 8;
  ResourceId ta = dev.create_texture(a), tb = dev.create_texture(b), tc = dev.create_texture(a);
  EXPECT_THROW(dev.copy_texture(ta, tb), InputError) << "different sizes";
  dev.texture(ta).clear_color(glm::vec4(1, 0, 0, 1));
  dev.copy_texture(ta, tc);
  EXPECT_EQ(dev.texture(tc).load(0, 0, 3, 3), glm::vec4(1, 0, 0, 1));
  ResourceId x = dev.create_buffer("x", 8), y = dev.create_buffer("y", 8);
  EXPECT_THROW(dev.copy_buffer(x, y, 4, 0, 5), InputError);
  EXPECT_THROW(dev.copy_buffer(x, y, 0, 4, 5), InputError);
  dev.copy_buffer(x, y, 0, 0, 8);
  EXPECT_THROW(dev.barrier(1u << 7), InputError) << "unknown flag bits";
  dev.barrier(kBarrierColor | kBarrierTransfer);
}

// A scissor with odd edges: the quad over the whole target shades exactly the scissor's pixels, quads
// cut by its edges run their outside lanes as helpers, and a draw without one is not cut.
TEST(Device, ScissorKeepsFragmentsInsideItsRectangle) {
  const uint32_t W = 32, H = 24;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
  CountingFS fs("test_device.scissor_fs", false, false);
  begin(dev, {attachment("color", c)});
  // One triangle over the whole target (so no quad is shaded twice along a shared diagonal).
  ResourceId b = dev.create_buffer("pos", 3 * 16);
  const std::vector<glm::vec4> pos = {{-1, 1, 0.5f, 1}, {-1, -3, 0.5f, 1}, {3, 1, 0.5f, 1}};
  dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  DrawCommand cmd;
  cmd.pipeline = pipeline(&fs, false);
  cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
  cmd.count = 3;
  cmd.label = "scissored";
  cmd.scissor = {5, 3, 26, 20};  // 21 x 17 pixels; columns 5..25 touch quads 4..25, rows 3..19 quads 2..19
  dev.draw(cmd);
  dev.end_render_pass();
  const PassRecord& r = dev.passes().back();
  EXPECT_EQ(r.counters.fragments_rasterized, 21u * 17u);
  EXPECT_EQ(r.counters.fragments_shaded, 21u * 17u);
  EXPECT_EQ(fs.invocations.load(), 21u * 17u);
  // Quads: x 4..24 step 2 (11 columns), y 2..18 step 2 (9 rows); their 4 x 99 lanes less the covered ones.
  EXPECT_EQ(r.counters.quads, 11u * 9u);
  EXPECT_EQ(r.counters.helper_invocations, 4u * 11u * 9u - 21u * 17u);
  const Texture& t = dev.texture(c);
  EXPECT_EQ(t.load(0, 0, 5, 3), glm::vec4(1.0f));
  EXPECT_EQ(t.load(0, 0, 25, 19), glm::vec4(1.0f));
  EXPECT_EQ(t.load(0, 0, 4, 3), glm::vec4(0.0f));
  EXPECT_EQ(t.load(0, 0, 5, 2), glm::vec4(0.0f));
  EXPECT_EQ(t.load(0, 0, 26, 19), glm::vec4(0.0f));
  EXPECT_EQ(t.load(0, 0, 25, 20), glm::vec4(0.0f));
  // An empty scissor rasterizes nothing; one past the target is the target.
  begin(dev, {attachment("color", c)});
  cmd.scissor = {7, 7, 7, 20};
  dev.draw(cmd);
  cmd.scissor = {0, 0, 1000, 1000};
  dev.draw(cmd);
  dev.end_render_pass();
  EXPECT_EQ(dev.passes().back().counters.fragments_rasterized, W * H);
}

// D16 stores round(z x 65535): two depths inside one code compare equal, so LESS fails for the second.
TEST(Device, D16QuantisesTheDepthTest) {
  const uint32_t W = 8, H = 8;
  Device dev;
  ResourceId c = dev.create_texture(tex("color", Format::RGBA32F, W, H));
  ResourceId d = dev.create_texture(tex("depth", Format::D16, W, H));
  EXPECT_EQ(dev.texture(d).texel_bytes(), 2u);
  CountingFS fs("test_device.d16_fs", false, false);
  begin(dev, {attachment("color", c), attachment("depth", d)});
  draw(dev, rect(0, 0, 8, 8, 30000.3f / 65535.0f, W, H), pipeline(&fs), glm::vec4(1, 0, 0, 1));
  draw(dev, rect(0, 0, 8, 4, 30000.1f / 65535.0f, W, H), pipeline(&fs), glm::vec4(0, 1, 0, 1));  // same code: fails
  draw(dev, rect(0, 4, 8, 8, 29999.4f / 65535.0f, W, H), pipeline(&fs), glm::vec4(0, 0, 1, 1));  // code 29999: passes
  dev.end_render_pass();
  const Texture& t = dev.texture(c);
  EXPECT_EQ(t.load(0, 0, 3, 1), glm::vec4(1, 0, 0, 1));
  EXPECT_EQ(t.load(0, 0, 3, 6), glm::vec4(0, 0, 1, 1));
  uint16_t code;
  std::memcpy(&code, dev.texture(d).data(dev.texture(d).offset(0, 0, 3, 6)), 2);
  EXPECT_EQ(code, 29999u);
  std::memcpy(&code, dev.texture(d).data(dev.texture(d).offset(0, 0, 3, 1)), 2);
  EXPECT_EQ(code, 30000u);
}

// on_primitives names each binned primitive's index within its draw: instance x (count / 3) + triangle.
// Draw 0: two triangles, the second wholly right of the screen (x = 2 .. 3 in clip space: culled), two
// instances: triangles 0 of instance 0 and 1 are binned, indices 0 and 1 x 2 + 0 = 2. Draw 1: one
// triangle with a vertex behind the near plane (z < 0): clipping cuts it into a quad, set up as two
// triangles of a fan, both primitive 0 of draw 1.
TEST(Device, PrimitivesCarryTheirIndexWithinTheirDraw) {
  struct Primitives final : PipelineObserver {
    std::vector<uint32_t> draw, primitive;
    void on_primitives(const uint32_t* d, const uint32_t* p, const int16_t*, size_t n) override {
      draw.insert(draw.end(), d, d + n);
      primitive.insert(primitive.end(), p, p + n);
    }
  } seen;
  const uint32_t W = 64, H = 64;
  Device dev;
  dev.set_observer(&seen);
  begin(dev, {attachment("color", dev.create_texture(tex("color", Format::RGBA8, W, H)))});
  const std::vector<glm::vec4> pos = {px(4, 4, 0.5f, W, H), px(4, 20, 0.5f, W, H), px(20, 20, 0.5f, W, H),
                                      {2.0f, 0.0f, 0.5f, 1.0f}, {3.0f, 0.0f, 0.5f, 1.0f}, {2.5f, 0.5f, 0.5f, 1.0f}};
  const ResourceId b = dev.create_buffer("pos", pos.size() * 16);
  dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  DrawCommand cmd;
  cmd.pipeline = pipeline(&kPositionFS, false);
  cmd.attributes[0] = {b, 0, 16, AttribFormat::Float4, false};
  cmd.count = 6;
  cmd.instance_count = 2;
  cmd.label = "instanced";
  dev.draw(cmd);
  draw(dev, {{-0.5f, -0.5f, 0.5f, 1.0f}, {0.5f, -0.5f, 0.5f, 1.0f}, {0.0f, 0.5f, -0.5f, 1.0f}}, pipeline(&kPositionFS, false));
  dev.end_render_pass();
  dev.set_observer(nullptr);
  EXPECT_EQ(seen.draw, (std::vector<uint32_t>{0, 0, 1, 1}));
  EXPECT_EQ(seen.primitive, (std::vector<uint32_t>{0, 2, 0, 0}));
}
