// The render graph: culling of passes nobody consumes (with reasons), store ops and transience chosen by
// compile(), execution order, lazy texture creation, what the device records, and imported textures that
// outlive a graph (history buffers).
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "sim/common.h"
#include "sim/device.h"
#include "sim/graph.h"

using namespace tessera;

namespace {

// Vertex index -> one triangle covering the viewport.
class FullscreenVS final : public VertexShader {
 public:
  const char* name() const override { return "test_graph.fullscreen_vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override {
    float x = float((in.vertex_index << 1) & 2), y = float(in.vertex_index & 2);
    out.clip = glm::vec4(x * 2.0f - 1.0f, 1.0f - y * 2.0f, 0.5f, 1.0f);
  }
};

// Writes the colour in its uniforms.
class ConstFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_graph.const_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    const glm::vec4 c = q.res->u<glm::vec4>();
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = c;
  }
};

// Copies texture binding 0 at the same pixel.
class CopyFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_graph.copy_fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    const Texture& t = *q.res->textures[0];
    for (int lane = 0; lane < 4; ++lane) {
      uint32_t x = std::min(uint32_t(q.x + (lane & 1)), t.width() - 1), y = std::min(uint32_t(q.y + (lane >> 1)), t.height() - 1);
      q.color[0][lane] = t.load(0, 0, x, y);
    }
  }
};

const FullscreenVS kVS;
const ConstFS kConstFS;
const CopyFS kCopyFS;

void draw_const(Device& dev, const glm::vec4& c) {
  DrawCommand cmd;
  cmd.pipeline.vs = &kVS;
  cmd.pipeline.fs = &kConstFS;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.count = 3;
  cmd.bindings.set_uniforms(c);
  cmd.label = "const";
  dev.draw(cmd);
}

void draw_copy(Device& dev, ResourceId src) {
  DrawCommand cmd;
  cmd.pipeline.vs = &kVS;
  cmd.pipeline.fs = &kCopyFS;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.pipeline.depth_stencil.depth_test = false;
  cmd.pipeline.depth_stencil.depth_write = false;
  cmd.count = 3;
  cmd.bindings.textures[0] = src;
  cmd.label = "copy";
  dev.draw(cmd);
}

constexpr uint32_t kW = 12, kH = 10;

TextureDesc tex(const std::string& name, Format f = Format::RGBA32F, uint32_t samples = 1) {
  TextureDesc d;
  d.name = name;
  d.format = f;
  d.width = kW;
  d.height = kH;
  d.samples = samples;
  return d;
}

RenderGraph::Attachment att(RenderGraph::Handle h, LoadOp load = LoadOp::Clear) {
  RenderGraph::Attachment a;
  a.texture = h;
  a.load = load;
  return a;
}

// A setup that renders to the given attachments (and reads `reads`).
RenderGraph::Setup renders(std::vector<RenderGraph::Attachment> atts, std::vector<RenderGraph::Handle> reads = {}) {
  return [atts, reads](RenderGraph::Builder& b) {
    for (auto h : reads) b.read(h);
    for (const auto& a : atts) b.attach(a);
  };
}

const RenderGraph::Execute kNothing = [](Device&, const RenderGraph::Context&) {};

bool is_culled(const RenderGraph& g, const std::string& pass) {
  for (const auto& c : g.culled())
    if (c.name == pass) return true;
  return false;
}

}  // namespace

TEST(Graph, UnreadPassIsCulledWithAReasonNamingTheResource) {
  Device dev;
  RenderGraph g(dev);
  auto out = g.create_texture(tex("final_image"));
  auto unused = g.create_texture(tex("nobody_reads_me"));
  g.mark_output(out);
  g.add_pass("orphan", PassKind::Geometry, renders({att(unused)}), kNothing);
  g.add_pass("final", PassKind::Geometry, renders({att(out)}), kNothing);
  g.compile();
  ASSERT_EQ(g.culled().size(), 1u);
  EXPECT_EQ(g.culled()[0].name, "orphan");
  EXPECT_NE(g.culled()[0].reason.find("nobody_reads_me"), std::string::npos) << g.culled()[0].reason;
  EXPECT_FALSE(is_culled(g, "final")) << "a pass writing an output is kept";
}

TEST(Graph, ChainToAnOutputKeepsEveryPass) {
  Device dev;
  RenderGraph g(dev);
  auto a = g.create_texture(tex("a"));
  auto out = g.create_texture(tex("out"));
  g.mark_output(out);
  g.add_pass("A", PassKind::Geometry, renders({att(a)}), kNothing);
  g.add_pass("B", PassKind::Fullscreen, renders({att(out)}, {a}), kNothing);
  g.compile();
  EXPECT_TRUE(g.culled().empty());
}

TEST(Graph, ChainNobodyUsesIsCulledWhole) {
  Device dev;
  RenderGraph g(dev);
  auto a = g.create_texture(tex("chain_a"));
  auto b = g.create_texture(tex("chain_b"));
  auto out = g.create_texture(tex("out"));
  g.mark_output(out);
  g.add_pass("A", PassKind::Geometry, renders({att(a)}), kNothing);
  g.add_pass("B", PassKind::Fullscreen, renders({att(b)}, {a}), kNothing);  // reads A's result, nobody reads B's
  g.add_pass("C", PassKind::Geometry, renders({att(out)}), kNothing);
  g.compile();
  ASSERT_EQ(g.culled().size(), 2u);
  // Listed in declaration order.
  EXPECT_EQ(g.culled()[0].name, "A");
  EXPECT_EQ(g.culled()[1].name, "B");
  EXPECT_NE(g.culled()[0].reason.find("chain_a"), std::string::npos) << g.culled()[0].reason;
  EXPECT_NE(g.culled()[1].reason.find("chain_b"), std::string::npos) << g.culled()[1].reason;
  EXPECT_FALSE(is_culled(g, "C"));
}

TEST(Graph, SideEffectPassIsKept) {
  Device dev;
  RenderGraph g(dev);
  auto readback = g.create_texture(tex("readback"));
  g.add_pass(
      "host_readback", PassKind::Geometry,
      [&](RenderGraph::Builder& b) {
        b.attach(att(readback));
        b.side_effect();
      },
      kNothing);
  g.compile();
  EXPECT_TRUE(g.culled().empty());
}

TEST(Graph, StoreOpsAndTransience) {
  Device dev;
  ResourceId hist_id = dev.create_texture(tex("history"));
  RenderGraph g(dev);
  auto color = g.create_texture(tex("color", Format::RGBA16F));
  auto depth = g.create_texture(tex("depth", Format::D32F));
  auto accum = g.create_texture(tex("accum", Format::RGBA16F));
  auto msaa = g.create_texture(tex("msaa_color", Format::RGBA16F, 4));
  auto msaa_depth = g.create_texture(tex("msaa_depth", Format::D32F, 4));
  auto resolved = g.create_texture(tex("resolved", Format::RGBA16F));
  auto out = g.create_texture(tex("out"));
  auto hist = g.import_texture("history", hist_id);
  g.mark_output(out);

  // main: colour read later, depth used only here.
  g.add_pass("main", PassKind::Geometry, renders({att(color), att(depth)}), kNothing);
  // accum is cleared by one pass, loaded by the next (overlay), then read by post.
  g.add_pass("base", PassKind::Geometry, renders({att(accum)}), kNothing);
  g.add_pass("overlay", PassKind::Geometry, renders({att(accum, LoadOp::Load)}), kNothing);
  // An MSAA pass whose multisampled attachments are resolved and not read: only the resolve target lives on.
  RenderGraph::Attachment m = att(msaa);
  m.resolve_to = resolved;
  g.add_pass("msaa", PassKind::Geometry, renders({m, att(msaa_depth)}), kNothing);
  g.add_pass("post", PassKind::Fullscreen, renders({att(out, LoadOp::DontCare)}, {color, accum, resolved}), kNothing);
  // The only user of an imported texture: kept (it lives outside the graph) and stored.
  g.add_pass("history", PassKind::Geometry, renders({att(hist)}), kNothing);
  g.compile();

  EXPECT_TRUE(g.culled().empty());
  EXPECT_EQ(g.store_op("main", 0), StoreOp::Store) << "read by a later pass";
  EXPECT_FALSE(g.transient("main", 0));
  EXPECT_EQ(g.store_op("main", 1), StoreOp::DontCare) << "depth used only inside its pass";
  EXPECT_TRUE(g.transient("main", 1));
  EXPECT_EQ(g.store_op("base", 0), StoreOp::Store) << "loaded by a later pass";
  EXPECT_FALSE(g.transient("base", 0));
  EXPECT_EQ(g.store_op("overlay", 0), StoreOp::Store) << "read by post";
  EXPECT_FALSE(g.transient("overlay", 0)) << "it loads earlier contents";
  EXPECT_EQ(g.store_op("msaa", 0), StoreOp::DontCare) << "only its resolve is read";
  EXPECT_TRUE(g.transient("msaa", 0));
  EXPECT_EQ(g.store_op("msaa", 1), StoreOp::DontCare);
  EXPECT_TRUE(g.transient("msaa", 1));
  EXPECT_EQ(g.store_op("post", 0), StoreOp::Store) << "an output is stored";
  EXPECT_FALSE(g.transient("post", 0));
  EXPECT_EQ(g.store_op("history", 0), StoreOp::Store);
  EXPECT_FALSE(g.transient("history", 0)) << "an imported texture is never transient";

  // The device records the MSAA pass with its resolve target.
  g.execute();
  const PassRecord* rec = nullptr;
  for (const auto& p : dev.passes())
    if (p.name == "msaa") rec = &p;
  ASSERT_NE(rec, nullptr);
  ASSERT_EQ(rec->attachment_info.size(), 2u);
  EXPECT_EQ(rec->attachment_info[0].samples, 4u);
  EXPECT_EQ(rec->attachment_info[0].resolve_name, "resolved");
  EXPECT_EQ(rec->attachments[0].store, StoreOp::DontCare);
  EXPECT_TRUE(rec->attachments[0].transient);
  EXPECT_EQ(dev.passes().size(), 6u);
}

TEST(Graph, StoreIsDontCareWhenTheContentsAreOverwrittenBeforeAnyRead) {
  // A renders x (and an output y, so it is kept); C clears x and renders it anew; D reads C's x. Nobody
  // ever reads A's x, so A need not store it (on a tiler that store is wasted DRAM traffic).
  Device dev;
  RenderGraph g(dev);
  auto x = g.create_texture(tex("x"));
  auto y = g.create_texture(tex("y"));
  auto out = g.create_texture(tex("out"));
  g.mark_output(y);
  g.mark_output(out);
  g.add_pass("A", PassKind::Geometry, renders({att(x), att(y)}), kNothing);
  g.add_pass("C", PassKind::Geometry, renders({att(x, LoadOp::Clear)}), kNothing);
  g.add_pass("D", PassKind::Fullscreen, renders({att(out)}, {x}), kNothing);
  g.compile();
  EXPECT_TRUE(g.culled().empty());
  EXPECT_EQ(g.store_op("C", 0), StoreOp::Store) << "D reads C's x";
  EXPECT_EQ(g.store_op("A", 0), StoreOp::DontCare) << "C overwrites x before anyone reads A's";
  EXPECT_FALSE(g.transient("A", 0)) << "x is used by other passes, so it is no memoryless attachment";
}

TEST(Graph, ExecutesSurvivorsInOrderAndMakesOnlyTheirTextures) {
  Device dev;
  const glm::vec4 kColor(0.25f, 0.5f, 0.75f, 1.0f);
  std::vector<std::string> ran;
  ResourceId color_id = kNoResource, depth_id = kNoResource, out_id = kNoResource;
  {
    RenderGraph g(dev);
    auto shadow = g.create_texture(tex("shadow_map", Format::D32F));
    auto color = g.create_texture(tex("color", Format::RGBA16F));
    auto depth = g.create_texture(tex("depth", Format::D32F));
    auto debug = g.create_texture(tex("debug_view"));
    auto histogram = g.create_texture(tex("histogram", Format::R32F));
    auto out = g.create_texture(tex("out"));
    g.mark_output(out);
    auto log = [&ran](const std::string& n) { return [&ran, n](Device&, const RenderGraph::Context&) { ran.push_back(n); }; };

    g.add_pass("shadow", PassKind::Geometry, renders({att(shadow)}), log("shadow"));  // nobody samples it
    g.add_pass("main", PassKind::Geometry, renders({att(color), att(depth)}), [&](Device& d, const RenderGraph::Context&) {
      ran.push_back("main");
      draw_const(d, kColor);
    });
    g.add_pass("debug", PassKind::Fullscreen, renders({att(debug)}, {color}), log("debug"));  // nobody looks at it
    g.add_pass(
        "stats", PassKind::Compute,
        [&](RenderGraph::Builder& b) {
          b.read(color);
          b.write(histogram);
          b.side_effect();
        },
        log("stats"));
    g.add_pass("post", PassKind::Fullscreen, renders({att(out, LoadOp::DontCare)}, {color}),
               [&, color](Device& d, const RenderGraph::Context& ctx) {
                 ran.push_back("post");
                 draw_copy(d, ctx(color));
               });
    g.compile();
    g.execute();

    EXPECT_EQ(ran, (std::vector<std::string>{"main", "stats", "post"})) << "culled passes never run; survivors in order";
    ASSERT_EQ(g.culled().size(), 2u);
    EXPECT_EQ(g.culled()[0].name, "shadow");
    EXPECT_EQ(g.culled()[1].name, "debug");
    // Textures exist only for passes that ran.
    EXPECT_THROW(g.physical(shadow), InternalError);
    EXPECT_THROW(g.physical(debug), InternalError);
    color_id = g.physical(color);
    depth_id = g.physical(depth);
    out_id = g.physical(out);
    EXPECT_TRUE(dev.is_texture(g.physical(histogram)));

    // The device saw the two render passes with the compiled ops, and the compute pass between them
    // (a pass of its own even though it dispatched nothing).
    const auto& recs_all = dev.passes();
    ASSERT_EQ(recs_all.size(), 3u);
    EXPECT_EQ(recs_all[1].name, "stats");
    EXPECT_EQ(recs_all[1].kind, PassKind::Compute);
    EXPECT_EQ(recs_all[1].dispatches, 0u);
    const std::vector<PassRecord> recs = {recs_all[0], recs_all[2]};
    EXPECT_EQ(recs[0].name, "main");
    EXPECT_EQ(recs[0].kind, PassKind::Geometry);
    ASSERT_EQ(recs[0].attachments.size(), 2u);
    EXPECT_EQ(recs[0].attachments[0].name, "color");
    EXPECT_EQ(recs[0].attachments[0].load, LoadOp::Clear);
    EXPECT_EQ(recs[0].attachments[0].store, StoreOp::Store);
    EXPECT_FALSE(recs[0].attachments[0].transient);
    EXPECT_EQ(recs[0].attachments[1].name, "depth");
    EXPECT_EQ(recs[0].attachments[1].load, LoadOp::Clear);
    EXPECT_EQ(recs[0].attachments[1].store, StoreOp::DontCare);
    EXPECT_TRUE(recs[0].attachments[1].transient);
    EXPECT_EQ(recs[0].attachment_info[0].format, Format::RGBA16F);
    EXPECT_EQ(recs[0].attachment_info[1].format, Format::D32F);
    EXPECT_EQ(recs[0].counters.fragments_shaded, uint64_t(kW) * kH);
    EXPECT_EQ(recs[1].name, "post");
    EXPECT_EQ(recs[1].kind, PassKind::Fullscreen);
    ASSERT_EQ(recs[1].attachments.size(), 1u);
    EXPECT_EQ(recs[1].attachments[0].load, LoadOp::DontCare);
    EXPECT_EQ(recs[1].attachments[0].store, StoreOp::Store);
    EXPECT_FALSE(recs[1].attachments[0].transient);

    // post copied what main drew (the values are exact in RGBA16F).
    const Texture& o = dev.texture(out_id);
    for (uint32_t y = 0; y < kH; ++y)
      for (uint32_t x = 0; x < kW; ++x) {
        glm::vec4 v = o.load(0, 0, x, y);
        ASSERT_EQ(v, kColor) << x << "," << y;
      }
  }
  // The graph released what it made, except its output.
  EXPECT_FALSE(dev.is_texture(color_id));
  EXPECT_FALSE(dev.is_texture(depth_id));
  EXPECT_TRUE(dev.is_texture(out_id));
}

TEST(Graph, ImportedHistoryKeepsItsContentsAcrossGraphs) {
  Device dev;
  ResourceId hist_id = dev.create_texture(tex("history", Format::RGBA16F));
  const glm::vec4 kFrame1(0.5f, 0.25f, 0.125f, 1.0f);
  {
    // Frame 1 writes the history buffer and nothing reads it in this frame.
    RenderGraph g(dev);
    auto hist = g.import_texture("history", hist_id);
    g.add_pass("write_history", PassKind::Fullscreen, renders({att(hist)}),
               [&](Device& d, const RenderGraph::Context&) { draw_const(d, kFrame1); });
    g.compile();
    EXPECT_TRUE(g.culled().empty()) << "a writer of an imported texture is kept";
    EXPECT_EQ(g.store_op("write_history", 0), StoreOp::Store);
    g.execute();
    EXPECT_EQ(g.physical(hist), hist_id);
  }
  ASSERT_TRUE(dev.is_texture(hist_id)) << "the graph must not release an imported texture";
  ResourceId out_id = kNoResource;
  {
    // Frame 2 reads it.
    RenderGraph g(dev);
    auto hist = g.import_texture("history", hist_id);
    auto out = g.create_texture(tex("out"));
    g.mark_output(out);
    g.add_pass("use_history", PassKind::Fullscreen, renders({att(out, LoadOp::DontCare)}, {hist}),
               [&, hist](Device& d, const RenderGraph::Context& ctx) { draw_copy(d, ctx(hist)); });
    g.compile();
    g.execute();
    out_id = g.physical(out);
  }
  ASSERT_TRUE(dev.is_texture(hist_id));
  const Texture& o = dev.texture(out_id);
  const Texture& h = dev.texture(hist_id);
  for (uint32_t y = 0; y < kH; ++y)
    for (uint32_t x = 0; x < kW; ++x) {
      ASSERT_EQ(o.load(0, 0, x, y), kFrame1) << x << "," << y;
      ASSERT_EQ(h.load(0, 0, x, y), kFrame1) << x << "," << y;
    }
}

// ---- buffers, versions, views, pass data ----

namespace {
class NopCS final : public ComputeShader {
 public:
  const char* name() const override { return "test_graph.nop"; }
  glm::uvec3 local_size() const override { return {1, 1, 1}; }
  ShaderCost cost() const override { return {}; }
  void run_group(ComputeContext&) const override {}
};
const NopCS kNop;
const bool kNopRegistered = (register_shader(&kNop), true);

RenderGraph::Setup compute(std::vector<RenderGraph::Handle> reads, std::vector<RenderGraph::Handle> writes) {
  return [reads, writes](RenderGraph::Builder& b) {
    for (auto h : reads) b.read(h);
    for (auto h : writes) b.write(h);
  };
}
}  // namespace

TEST(Graph, BuffersAreResourcesSoComputeNeedsNoSideEffect) {
  Device dev;
  RenderGraph g(dev);
  auto list = g.create_buffer("light_list", 64);
  auto unused = g.create_buffer("debug_counters", 16);
  auto out = g.create_texture(tex("out"));
  g.mark_output(out);
  g.add_pass("build_list", PassKind::Compute, compute({}, {list}), kNothing);
  g.add_pass("count", PassKind::Compute, compute({}, {unused}), kNothing);
  g.add_pass("shade", PassKind::Fullscreen, renders({att(out, LoadOp::DontCare)}, {list}), kNothing);
  g.compile();
  EXPECT_FALSE(is_culled(g, "build_list")) << "its buffer is read by a pass that survives";
  ASSERT_TRUE(is_culled(g, "count"));
  EXPECT_NE(g.culled()[0].reason.find("debug_counters"), std::string::npos) << g.culled()[0].reason;
  g.execute();
  EXPECT_FALSE(dev.is_texture(g.physical(list)));
  EXPECT_EQ(dev.buffer(g.physical(list)).bytes.size(), 64u);
  EXPECT_THROW(g.physical(unused), InternalError) << "a culled pass's buffer is never made";
}

TEST(Graph, VersionsOfAResourceThatIsReadAndWritten) {
  // hdr: cleared and drawn (v1), composited by a pass that reads and loads it (v1 in, v2 out), read by
  // the tone map (v2). The compositor survives because a later pass reads what it wrote.
  Device dev;
  RenderGraph g(dev);
  auto hdr = g.create_texture(tex("hdr", Format::RGBA16F));
  auto display = g.create_texture(tex("display"));
  g.mark_output(display);
  g.add_pass("lighting", PassKind::Geometry, renders({att(hdr)}), kNothing);
  g.add_pass("composite", PassKind::Fullscreen, renders({att(hdr, LoadOp::Load)}), kNothing);
  g.add_pass("tonemap", PassKind::Fullscreen, renders({att(display, LoadOp::DontCare)}, {hdr}), kNothing);
  g.compile();
  EXPECT_TRUE(g.culled().empty());
  const auto& u = g.uses();
  ASSERT_EQ(u.size(), 3u);
  ASSERT_EQ(u[0].writes.size(), 1u);
  EXPECT_EQ(u[0].writes[0].version, 1u);
  ASSERT_EQ(u[1].reads.size(), 1u);
  EXPECT_EQ(u[1].reads[0].version, 1u);
  EXPECT_EQ(u[1].writes[0].version, 2u);
  EXPECT_EQ(u[2].reads[0].resource, "hdr");
  EXPECT_EQ(u[2].reads[0].version, 2u);
  EXPECT_EQ(g.lifetime(hdr), (std::pair<int, int>{0, 2}));
  EXPECT_EQ(g.store_op("lighting", 0), StoreOp::Store) << "composite loads it";
}

TEST(Graph, WritesToOneLevelKeepEarlierWritersOfTheOthers) {
  // A pyramid: level 0 rendered, levels 1.. written by a compute pass that reads level 0. A write of one
  // level replaces nothing whole, so a consumer of the pyramid keeps both writers.
  Device dev;
  RenderGraph g(dev);
  TextureDesc d = tex("pyramid", Format::R32F);
  d.mip_levels = 0;
  auto pyr = g.create_texture(d);
  auto out = g.create_texture(tex("out"));
  g.mark_output(out);
  g.add_pass("level0", PassKind::Fullscreen, renders({att(pyr)}), kNothing);
  g.add_pass(
      "mips", PassKind::Compute,
      [&](RenderGraph::Builder& b) {
        b.read(pyr, {0, 0});
        b.write(pyr, {1, 0});
        b.write(pyr, {2, 0});
      },
      kNothing);
  g.add_pass("use", PassKind::Fullscreen, renders({att(out, LoadOp::DontCare)}, {pyr}), kNothing);
  g.compile();
  EXPECT_TRUE(g.culled().empty());
  const auto& u = g.uses();
  ASSERT_EQ(u[1].writes.size(), 2u);
  EXPECT_EQ(u[1].writes[1].view.level, 2u);
}

TEST(Graph, PassDataBelongsToTheGraph) {
  Device dev;
  std::vector<int> seen;
  RenderGraph g(dev);
  auto out = g.create_texture(tex("out"));
  g.mark_output(out);
  struct Data {
    std::vector<int> values;
    RenderGraph::Handle out = -1;
  };
  {
    // The builder's locals end here; the pass runs later with what it stored in its data.
    std::vector<int> local = {3, 1, 4};
    g.add_pass<Data>(
        "p", PassKind::Fullscreen,
        [&](RenderGraph::Builder& b, Data& d) {
          d.values = local;
          d.out = out;
          b.attach(att(out, LoadOp::DontCare));
        },
        [&seen](const Data& d, Device&, const RenderGraph::Context& ctx) {
          seen = d.values;
          EXPECT_NE(ctx(d.out), kNoResource);
        });
    local.assign(3, 0);
  }
  g.execute();
  EXPECT_EQ(seen, (std::vector<int>{3, 1, 4}));
}

TEST(Graph, RenderingIntoAMipLevel) {
  // Attachment views: a pass renders level 1 (6x5 of a 12x10 texture); level 0 keeps what it held.
  Device dev;
  TextureDesc d = tex("chain", Format::RGBA32F);
  d.mip_levels = 2;
  const ResourceId chain = dev.create_texture(d);
  dev.clear_texture(chain, glm::vec4(0.5f));
  {
    RenderGraph g(dev);
    auto h = g.import_texture("chain", chain);
    RenderGraph::Attachment a = att(h, LoadOp::DontCare);
    a.level = 1;
    g.add_pass("to_level1", PassKind::Fullscreen, renders({a}), [](Device& dv, const RenderGraph::Context&) {
      draw_const(dv, glm::vec4(1.0f, 2.0f, 3.0f, 4.0f));
    });
    g.execute();
  }
  const Texture& t = dev.texture(chain);
  for (uint32_t y = 0; y < 5; ++y)
    for (uint32_t x = 0; x < 6; ++x) ASSERT_EQ(t.load(1, 0, x, y), glm::vec4(1.0f, 2.0f, 3.0f, 4.0f)) << x << "," << y;
  for (uint32_t y = 0; y < kH; ++y)
    for (uint32_t x = 0; x < kW; ++x) ASSERT_EQ(t.load(0, 0, x, y), glm::vec4(0.5f)) << x << "," << y;
  ASSERT_EQ(dev.passes().size(), 1u);
  EXPECT_EQ(dev.passes()[0].counters.covered_pixels, 30u) << "the render area is the level's";
  EXPECT_EQ(dev.passes()[0].attachments[0].level, 1u);
  // Views the texture does not have, or on depth and MSAA attachments, are bad input.
  RenderPassDesc bad;
  bad.name = "bad";
  AttachmentDesc ad;
  ad.name = "chain";
  ad.texture = chain;
  ad.level = 2;
  bad.attachments = {ad};
  EXPECT_THROW(dev.begin_render_pass(bad), InputError);
}

TEST(Graph, ComputePassOfSeveralDispatchesIsOnePass) {
  Device dev;
  RenderGraph g(dev);
  auto buf = g.create_buffer("b", 16);
  g.mark_output(buf);
  g.add_pass("chain", PassKind::Compute, compute({}, {buf}), [&](Device& d, const RenderGraph::Context& ctx) {
    for (int i = 0; i < 3; ++i) {
      DispatchCommand cmd;
      cmd.cs = &kNop;
      cmd.groups = glm::uvec3(2, 1, 1);
      cmd.rw_buffers[0] = ctx(buf);
      d.dispatch(cmd);
    }
  });
  g.execute();
  ASSERT_EQ(dev.passes().size(), 1u);
  EXPECT_EQ(dev.passes()[0].dispatches, 3u);
  EXPECT_EQ(dev.passes()[0].counters.workgroups, 6u);
}

namespace {
std::string compile_error(RenderGraph& g) {
  try {
    g.compile();
  } catch (const InternalError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

// Misuse is an error naming the pass and the texture: reading a texture nothing wrote; sampling a colour
// attachment of the same pass (a feedback loop). Legal: reading it as a subpass input attachment, sampling
// the depth attachment (read-only depth), sampling another level of the texture rendered to, reading
// a zero-filled buffer before any write.
TEST(Graph, MisuseIsAClearError) {
  Device dev;
  {
    RenderGraph g(dev);
    auto never = g.create_texture(tex("never_written"));
    auto out = g.create_texture(tex("out"));
    g.mark_output(out);
    g.add_pass("reader", PassKind::Fullscreen, renders({att(out)}, {never}), kNothing);
    const std::string e = compile_error(g);
    EXPECT_NE(e.find("pass 'reader' reads 'never_written', which no earlier pass writes"), std::string::npos) << e;
  }
  {
    RenderGraph g(dev);
    auto c = g.create_texture(tex("loop"));
    g.mark_output(c);
    g.add_pass("first", PassKind::Fullscreen, renders({att(c)}), kNothing);
    g.add_pass("feedback", PassKind::Fullscreen, renders({att(c, LoadOp::Load)}, {c}), kNothing);
    const std::string e = compile_error(g);
    EXPECT_NE(e.find("pass 'feedback' samples 'loop' while rendering to it as a colour attachment"), std::string::npos) << e;
  }
  {
    // Legal: input attachment, read-only depth sampled, another mip level, a buffer read first.
    RenderGraph g(dev);
    auto colour = g.create_texture(tex("colour"));
    auto depth = g.create_texture(tex("depth", Format::D32F));
    TextureDesc md = tex("chain");
    md.mip_levels = 2;
    auto chain = g.create_texture(md);
    auto buf = g.create_buffer("zeros", 64);
    auto out = g.create_texture(tex("out"));
    g.mark_output(out);
    g.add_pass("write", PassKind::Fullscreen, renders({att(colour), att(depth), att(chain)}), kNothing);
    g.add_pass(
        "merged", PassKind::Fullscreen,
        [&](RenderGraph::Builder& b) {
          b.read(colour);
          b.attach(att(colour, LoadOp::Load));
          b.attach(att(out));
          b.subpasses({SubpassDesc{{1}, -1, {0}}});
        },
        kNothing);
    g.add_pass("depth_sampled", PassKind::Fullscreen, renders({att(out, LoadOp::Load), att(depth, LoadOp::Load)}, {depth}),
               kNothing);
    RenderGraph::Attachment level1 = att(chain, LoadOp::DontCare);
    level1.level = 1;
    g.add_pass(
        "downsample", PassKind::Fullscreen,
        [&](RenderGraph::Builder& b) {
          b.read(chain, {0, 0});
          b.read(buf);
          b.attach(level1);
        },
        kNothing);
    // A compute pass that writes a texture in one dispatch and reads it in the next.
    auto scratch = g.create_texture(tex("scratch"));
    g.add_pass(
        "two_dispatches", PassKind::Compute,
        [&](RenderGraph::Builder& b) {
          b.write(scratch);
          b.read(scratch);
          b.write(out);
        },
        kNothing);
    EXPECT_EQ(compile_error(g), "");
  }
}

// The memory check's estimate in closed form: the textures and buffers the surviving passes create
// (every level and sample; imported ones are already allocated and not counted), plus the three 32-bit
// counter planes each surviving render pass keeps per pixel of its render area (a pass into level 1 counts
// a quarter); culled passes and compute passes add no counters.
TEST(Graph, EstimatedBytesInClosedForm) {
  Device dev;
  RenderGraph g(dev);
  TextureDesc mipped = tex("mipped", Format::RGBA8);
  mipped.mip_levels = 2;
  auto color = g.create_texture(tex("color", Format::RGBA16F, 4));  // 8 B x 4 samples
  auto mip = g.create_texture(mipped);                                 // 4 B at 12x10 and 6x5
  auto out = g.create_texture(tex("out", Format::RGBA8));
  auto list = g.create_buffer("list", 1000);
  auto never = g.create_texture(tex("never", Format::RGBA32F));
  const ResourceId old_id = dev.create_texture(tex("old", Format::RGBA8));
  auto old = g.import_texture("old", old_id);
  g.mark_output(out);
  g.add_pass("build", PassKind::Compute, compute({}, {list}), kNothing);
  g.add_pass("main", PassKind::Geometry, renders({att(color)}), kNothing);
  RenderGraph::Attachment level1 = att(mip);
  level1.level = 1;
  g.add_pass("small", PassKind::Fullscreen, renders({level1}), kNothing);
  g.add_pass("debug", PassKind::Fullscreen, renders({att(never)}), kNothing);  // nobody reads it: culled
  g.add_pass("post", PassKind::Fullscreen, renders({att(out, LoadOp::DontCare)}, {color, mip, list, old}), kNothing);
  g.compile();
  ASSERT_TRUE(is_culled(g, "debug"));
  const uint64_t px = uint64_t(kW) * kH, quarter = uint64_t(kW / 2) * (kH / 2);
  const uint64_t targets = px * 8 * 4 + (px + quarter) * 4 + px * 4 + 1000;
  const uint64_t counters = (px /* main */ + quarter /* small */ + px /* post */) * 12;
  EXPECT_EQ(g.estimated_bytes(), targets + counters);
  EXPECT_EQ(g.resident_estimated_bytes(), 0u);
}

// A history's ping-pong pair is imported (it outlives the frame) but made for this run's frames, so it
// counts: both textures, whether or not a pass reads them, and they are the resident part of the estimate.
TEST(Graph, CountedImportedTexturesAreInTheEstimate) {
  Device dev;
  RenderGraph g(dev);
  const ResourceId prev_id = dev.create_texture(tex("h.previous", Format::RGBA16F));
  const ResourceId cur_id = dev.create_texture(tex("h", Format::RGBA16F));
  const ResourceId other_id = dev.create_texture(tex("input", Format::RGBA8));
  auto prev = g.import_texture("h.previous", prev_id);
  auto cur = g.import_texture("h", cur_id);
  auto other = g.import_texture("input", other_id);  // not counted: someone else's storage
  g.count_in_estimate(prev);
  g.count_in_estimate(cur);
  g.mark_output(cur);
  g.add_pass("blend", PassKind::Fullscreen, renders({att(cur, LoadOp::DontCare)}, {prev, other}), kNothing);
  g.compile();
  const uint64_t px = uint64_t(kW) * kH;
  EXPECT_EQ(g.resident_estimated_bytes(), 2 * px * 8);
  EXPECT_EQ(g.estimated_bytes(), 2 * px * 8 + px * 12 /* the blend pass's counter planes */);
  EXPECT_EQ(texture_bytes(tex("h", Format::RGBA16F)), px * 8);
  EXPECT_THROW(g.count_in_estimate(g.create_texture(tex("own", Format::RGBA8))), InternalError);
}
