// Frames composed from features: node ordering by reads and writes (creators, then re-publishers by
// stage, then readers), the errors a user can make (two producers of one name, a missing input with the
// workload's reason, cycles, options of effects not in the frame), the passes each lighting workload
// contributes with and without effects, the per-view block across frames, history textures, the `ao`
// input of the lighting, and reversed-Z.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "ao_test_support.h"
#include "sim/common.h"
#include "workloads/frame/frame_renderer.h"

using namespace tessera;
using tessera::test::floor_quad;
using tessera::test::look_at_frame;
using tessera::test::quads_scene;
using tessera::test::wall_quad;

namespace {

FrameNode node(const std::string& name, Stage stage, std::vector<std::string> reads, std::vector<std::string> writes,
               std::vector<std::string> optional = {}) {
  FrameNode n;
  n.name = name;
  n.stage = stage;
  n.reads = std::move(reads);
  n.writes = std::move(writes);
  n.optional_reads = std::move(optional);
  return n;
}

std::vector<std::string> names(const std::vector<const FrameNode*>& order) {
  std::vector<std::string> n;
  for (const FrameNode* f : order) n.push_back(f->name);
  return n;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::vector<std::string> pass_names(const std::vector<PassRecord>& passes) {
  std::vector<std::string> n;
  for (const PassRecord& p : passes) n.push_back(p.name);
  return n;
}

// Renders `frames` frames and returns the last frame's pass records and hdr (RGBA16F texels as floats).
struct Rendered {
  std::vector<PassRecord> passes;
  std::vector<glm::vec4> hdr;
  std::vector<std::string> order;
};
Rendered render(const Scene& scene, const FrameInput& in, const std::string& workload, const std::string& effects,
                const std::map<std::string, std::string>& sets = {}) {
  Device dev;
  auto w = make_workload(workload);
  auto fx = make_effects(effects);
  const FrameOptions o = resolve_frame_options(*w, fx, sets);
  w->configure(o.workload);
  for (auto& e : fx) e->configure(o.effects.at(e->name()));
  FrameRenderer r(*w, std::move(fx));
  r.prepare(dev, scene);
  FrameOutput out = r.render(dev, in);
  Rendered res;
  res.passes = dev.passes();
  res.order = r.order();
  const Texture& t = dev.texture(out.hdr);
  for (uint32_t y = 0; y < in.height; ++y)
    for (uint32_t x = 0; x < in.width; ++x) res.hdr.push_back(t.load(0, 0, x, y));
  return res;
}

}  // namespace

TEST(FrameOrder, CreatorsThenModifiersByStageThenReaders) {
  // Declared in a scrambled order: the frame orders them as the seed's HDR pipeline does.
  const std::vector<FrameNode> nodes = {
      node("tonemap", Stage::ToneMap, {"hdr"}, {"display"}),
      node("bloom", Stage::Bloom, {"hdr"}, {"hdr"}),
      node("lighting", Stage::Lighting, {"depth"}, {"hdr"}, {"ao"}),
      node("ssr", Stage::ScreenSpaceLighting, {"hdr", "depth"}, {"hdr"}),
      node("gtao", Stage::AmbientOcclusion, {"depth", "normals"}, {"ao"}),
      node("gbuffer", Stage::Geometry, {}, {"depth", "normals"}),
  };
  EXPECT_EQ(names(order_nodes(nodes, {})),
            (std::vector<std::string>{"gbuffer", "gtao", "lighting", "ssr", "bloom", "tonemap"}));
  // Without an AO node, the lighting's optional read is simply absent.
  std::vector<FrameNode> no_ao = nodes;
  no_ao.erase(no_ao.begin() + 4);
  EXPECT_EQ(names(order_nodes(no_ao, {})), (std::vector<std::string>{"gbuffer", "lighting", "ssr", "bloom", "tonemap"}));
}

TEST(FrameOrder, BadCompositionsAreInputErrorsNamingTheParts) {
  const std::vector<FrameNode> two_ao = {node("gbuffer", Stage::Geometry, {}, {"depth", "normals"}),
                                         node("ssao", Stage::AmbientOcclusion, {"depth", "normals"}, {"ao"}),
                                         node("hbao", Stage::AmbientOcclusion, {"depth", "normals"}, {"ao"})};
  const std::string e1 = error_of([&] { order_nodes(two_ao, {}); });
  EXPECT_NE(e1.find("ssao"), std::string::npos) << e1;
  EXPECT_NE(e1.find("hbao"), std::string::npos) << e1;
  EXPECT_NE(e1.find("'ao'"), std::string::npos) << e1;

  const std::vector<FrameNode> missing = {node("deferred", Stage::Lighting, {}, {"hdr"}),
                                          node("ssao", Stage::AmbientOcclusion, {"depth", "normals"}, {"ao"})};
  const std::string e2 = error_of([&] { order_nodes(missing, [](const std::string& n) { return "because " + n; }); });
  EXPECT_NE(e2.find("'ssao' reads 'depth'"), std::string::npos) << e2;
  EXPECT_NE(e2.find("because depth"), std::string::npos) << e2;

  const std::vector<FrameNode> cycle = {node("a", Stage::Lighting, {"y"}, {"x"}), node("b", Stage::Lighting, {"x"}, {"y"})};
  const std::string e3 = error_of([&] { order_nodes(cycle, {}); });
  EXPECT_NE(e3.find("cannot be ordered"), std::string::npos) << e3;
  EXPECT_NE(e3.find("a, b"), std::string::npos) << e3;
}

TEST(FrameOptions, EffectsAndNamespacedOptions) {
  auto w = make_workload("deferred");
  EXPECT_NE(error_of([] { make_effects("ssao,ssao"); }).find("twice"), std::string::npos);
  const std::string unknown = error_of([] { make_effects("sao"); });
  EXPECT_NE(unknown.find("unknown effect 'sao'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("ssao"), std::string::npos) << "lists the known ones: " << unknown;
  // The tone map is always in the frame, and listing it only places its options.
  auto fx = make_effects("ssao");
  ASSERT_EQ(fx.size(), 2u);
  EXPECT_EQ(fx[1]->name(), "tonemap");
  EXPECT_EQ(make_effects("tonemap,ssao").size(), 2u);
  const FrameOptions o = resolve_frame_options(*w, fx, {{"ssao.samples", "64"}, {"exposure", "2"}});
  EXPECT_EQ(o.effects.at("ssao").at("samples"), "64");
  EXPECT_EQ(o.effects.at("ssao").at("radius"), "0.5") << "defaults filled in";
  EXPECT_EQ(o.workload.at("exposure"), "2");
  const std::string bad = error_of([&] { resolve_frame_options(*w, fx, {{"ssao.samples", "7"}}); });
  EXPECT_NE(bad.find("ssao.samples"), std::string::npos) << bad;
  EXPECT_NE(bad.find("16, 32, 64"), std::string::npos) << bad;
  const std::string absent = error_of([&] { resolve_frame_options(*w, fx, {{"gtao.slices", "2"}}); });
  EXPECT_FALSE(absent.empty());
  EXPECT_NE(absent.find("gtao"), std::string::npos) << absent;
  const std::string key = error_of([&] { resolve_frame_options(*w, fx, {{"ssao.sample", "16"}}); });
  EXPECT_NE(key.find("ssao.samples"), std::string::npos) << "lists the valid keys: " << key;
}

TEST(FrameComposition, EachWorkloadsPassesWithAndWithoutAnEffect) {
  const Scene scene = quads_scene({floor_quad(5.0f), wall_quad(1.0f, 2.0f, 5.0f)});
  const FrameInput in = look_at_frame(scene, 64, 36, {-2, 2, 3}, {0.5f, 0.5f, 0});
  using V = std::vector<std::string>;
  EXPECT_EQ(pass_names(render(scene, in, "forward", "").passes), (V{"forward", "tonemap"}));
  EXPECT_EQ(pass_names(render(scene, in, "forward", "ssao").passes),
            (V{"depth_prepass", "ssao", "ssao_blur", "forward", "tonemap"}));
  EXPECT_EQ(pass_names(render(scene, in, "clustered", "ssao").passes),
            (V{"depth_prepass", "ssao", "ssao_blur", "light_bounds", "light_assignment", "clustered", "tonemap"}));
  EXPECT_EQ(pass_names(render(scene, in, "forward-plus", "").passes),
            (V{"depth_prepass", "light_bounds", "light_culling", "forward_plus", "tonemap"}));
  EXPECT_EQ(pass_names(render(scene, in, "forward-plus", "ssao").passes),
            (V{"depth_prepass", "ssao", "ssao_blur", "light_bounds", "light_culling", "forward_plus", "tonemap"}));
  EXPECT_EQ(pass_names(render(scene, in, "deferred", "ssao").passes), (V{"gbuffer", "ssao", "ssao_blur", "lighting", "tonemap"}));
  const Rendered d = render(scene, in, "deferred", "ssao");
  EXPECT_EQ(d.order, (V{"gbuffer", "ssao", "lighting", "tonemap"}));
  // The pre-pass writes normals only when an effect asks for them: forward-plus's own pre-pass is depth only.
  for (const PassRecord& p : render(scene, in, "forward-plus", "").passes)
    if (p.name == "depth_prepass") {
      EXPECT_EQ(p.attachments.size(), 1u);
      EXPECT_EQ(p.counters.fragments_shaded, 0u) << "depth only: no fragment shader";
    }
  for (const PassRecord& p : render(scene, in, "forward-plus", "ssao").passes)
    if (p.name == "depth_prepass") {
      ASSERT_EQ(p.attachments.size(), 2u);
      EXPECT_EQ(p.attachments[0].name, "normals");
    }
}

TEST(FrameComposition, SubpassMergedDeferredRefusesScreenSpaceEffects) {
  const Scene scene = quads_scene({floor_quad(5.0f)});
  const FrameInput in = look_at_frame(scene, 32, 18, {0, 2, 3}, {0, 0, 0});
  const std::string e = error_of([&] { render(scene, in, "deferred", "ssao", {{"merge", "subpass"}}); });
  EXPECT_NE(e.find("merge=subpass"), std::string::npos) << e;
  EXPECT_NE(e.find("merge=none"), std::string::npos) << "says what to do: " << e;
}

TEST(FrameComposition, AoDarkensOnlyTheAmbientTerm) {
  // Floor and wall, no lights: the default directional light plus ambient. With ssao, pixels it left at
  // 1 keep their colour bit for bit; occluded pixels lose part of their ambient term only, so they get
  // darker by at most the ambient term (ambient x albedo, albedo 1 for the default material).
  const Scene scene = quads_scene({floor_quad(5.0f), wall_quad(1.0f, 2.0f, 5.0f)});
  const FrameInput in = look_at_frame(scene, 96, 54, {-2, 1.5f, 3}, {0.5f, 0.3f, 0});
  for (const char* workload : {"deferred", "forward", "forward-plus", "clustered"}) {
    const std::map<std::string, std::string> sets = {{"ambient", "0.5"}};
    const Rendered plain = render(scene, in, workload, "ssao", {{"ambient", "0.5"}, {"ssao.radius", "0.0001"}});
    const Rendered ao = render(scene, in, workload, "ssao", sets);
    const tessera::test::AoRun run = tessera::test::run_ao(scene, in, workload, "ssao", sets);
    size_t darker = 0, same = 0;
    for (size_t i = 0; i < ao.hdr.size(); ++i) {
      const float a = run.ao[i];
      if (!run.mask[i]) continue;
      for (int c = 0; c < 3; ++c) {
        const float drop = plain.hdr[i][c] - ao.hdr[i][c];
        // The ambient it removes is 0.5 x (1 - ao), to RGBA16F precision (half of 2^-10 relative).
        EXPECT_NEAR(drop, 0.5f * (1.0f - a), 2e-3f * std::max(1.0f, plain.hdr[i][c]) + 4e-3f) << workload << " pixel " << i;
      }
      if (a < 0.999f) ++darker;
      else ++same;
    }
    EXPECT_GT(darker, 50u) << workload << ": the crease is occluded";
    EXPECT_GT(same, 500u) << workload << ": open floor is not";
  }
}

TEST(FrameComposition, ReversedZRendersTheSameImage) {
  // Reversed-Z changes where depth precision goes, not what is visible: on a scene without coplanar
  // surfaces every lighting workload gives the same image to RGBA16F rounding, with and without AO.
  const Scene scene = quads_scene({floor_quad(5.0f), wall_quad(1.0f, 2.0f, 5.0f), wall_quad(-1.5f, 1.0f, 0.5f)});
  const FrameInput in = look_at_frame(scene, 96, 54, {-2, 1.5f, 3}, {0.5f, 0.3f, 0});
  for (const char* workload : {"forward", "forward-plus", "clustered", "deferred"})
    for (const char* effects : {"", "ssao"}) {
      const Rendered a = render(scene, in, workload, effects, {});
      const Rendered b = render(scene, in, workload, effects, {{"depth", "reversed"}});
      ASSERT_EQ(a.hdr.size(), b.hdr.size());
      double worst = 0.0;
      for (size_t i = 0; i < a.hdr.size(); ++i)
        for (int c = 0; c < 3; ++c) worst = std::max(worst, double(std::abs(a.hdr[i][c] - b.hdr[i][c])));
      // A reconstructed position moves by a few ulps of depth: AO and lighting change in the last bits.
      EXPECT_LT(worst, 0.02) << workload << " effects=" << effects;
    }
}

namespace {
// A test effect that records what the frame gives it: the view block and a history texture.
struct Probe final : Effect {
  static inline std::vector<ViewUniforms> views;
  static inline std::vector<bool> history_valid;
  std::string name() const override { return "test-probe"; }
  std::string description() const override { return "test"; }
  Stage stage() const override { return Stage::Grade; }
  std::vector<std::string> reads() const override { return {"display"}; }
  std::vector<std::string> writes() const override { return {}; }
  void build(FrameBuild& f) override {
    views.push_back(f.view);
    TextureDesc d = f.texture("probe_history", Format::R32F);
    d.width = d.height = 4;
    const FrameBuild::History h = f.history("probe", d);
    history_valid.push_back(h.valid);
    struct Data {
      RenderGraph::Handle prev = -1, cur = -1;
      uint32_t frame = 0;
    };
    // Writes frame + previous value into the current history texture: after k frames it holds 0+1+...+k.
    f.graph.add_pass<Data>(
        "probe", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& data) {
          data.prev = h.previous;
          data.cur = h.current;
          data.frame = f.view.frame_index;
          b.read(h.previous);
          b.write(h.current);
        },
        [](const Data& data, Device& dev, const RenderGraph::Context& ctx) {
          const Texture& p = dev.texture(ctx(data.prev));
          Texture& c = dev.texture(ctx(data.cur));
          for (uint32_t y = 0; y < 4; ++y)
            for (uint32_t x = 0; x < 4; ++x) c.store(0, 0, x, y, 0, p.load(0, 0, x, y) + glm::vec4(float(data.frame)));
        });
  }
};
const bool probe_registered = (register_effect("test-probe", [] { return std::make_unique<Probe>(); }), true);
}  // namespace

TEST(FrameComposition, ViewBlockAndHistoryAcrossFrames) {
  const Scene scene = quads_scene({floor_quad(5.0f)});
  Device dev;
  auto w = make_workload("forward");
  w->configure(resolve_options(*w, {}));
  FrameRenderer r(*w, make_effects("test-probe"));
  r.prepare(dev, scene);
  Probe::views.clear();
  Probe::history_valid.clear();
  std::vector<glm::mat4> view_proj;
  for (int f = 0; f < 3; ++f) {
    FrameInput in = look_at_frame(scene, 16, 8, {float(f), 2, 3}, {0, 0, 0});
    in.frame = f;
    view_proj.push_back(in.proj * in.view);
    FrameOutput out = r.render(dev, in);
    dev.destroy(out.hdr);
    dev.destroy(out.display);
  }
  ASSERT_EQ(Probe::views.size(), 3u);
  EXPECT_EQ(Probe::views[0].prev_view_proj, view_proj[0]) << "the first frame has no previous: its own";
  EXPECT_EQ(Probe::views[1].prev_view_proj, view_proj[0]);
  EXPECT_EQ(Probe::views[2].prev_view_proj, view_proj[1]);
  EXPECT_EQ(Probe::views[2].view_proj, view_proj[2]);
  EXPECT_EQ(Probe::history_valid, (std::vector<bool>{false, true, true}));
  // The pass ran every frame on the previous frame's result: 0 + 1 + 2.
  bool found = false;
  for (ResourceId id = 0; id < dev.resource_count(); ++id)
    if (dev.is_texture(id) && dev.texture(id).desc().name == "probe.previous") {
      EXPECT_EQ(dev.texture(id).load(0, 0, 3, 3).r, 3.0f);
      found = true;
    }
  EXPECT_TRUE(found);
}

TEST(ViewBlock, ProjectionsAndReconstructionForBothConventions) {
  // A point at view distance z maps to depth (standard) f(z-n)/(z(f-n)) and (reversed) n(f-z)/(z(f-n)), and
  // view_distance inverts both.
  const float n = 0.1f, f = 100.0f;
  for (bool reversed : {false, true}) {
    const glm::mat4 P = make_projection(1.0f, 1.5f, n, f, reversed);
    for (float z : {0.1f, 0.5f, 3.0f, 42.0f, 100.0f}) {
      const glm::vec4 c = P * glm::vec4(0.0f, 0.0f, -z, 1.0f);
      const double expected = reversed ? double(n) * (f - z) / (double(z) * (f - n)) : double(f) * (z - n) / (double(z) * (f - n));
      EXPECT_NEAR(c.z / c.w, expected, 1e-6) << "z=" << z << " reversed=" << reversed;
      ViewUniforms v;
      v.proj = P;
      // The stored depth is a float: z moves by |dz/d depth| = z^2 (f - n) / (f n) per unit of depth, times
      // the depth's rounding (half an ulp) plus the inversion's own rounding.
      const double d = double(float(expected));
      const double ulp = std::nextafter(float(d), 2.0f) - float(d);
      const double slope = double(z) * z * (f - n) / (double(f) * n);
      EXPECT_NEAR(view_distance(v, float(expected)), z, slope * ulp + 1e-6 * z) << "z=" << z << " reversed=" << reversed;
    }
    EXPECT_EQ(far_depth(reversed), reversed ? 0.0f : 1.0f);
  }
}
