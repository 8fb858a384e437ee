// Screen-space reflections and GI: the tracers against closed forms (a mirror floor under a box: every
// hit within one pixel of the analytic reflection point, rays that leave the screen miss; Hi-Z and
// linear agree on a height field), the Hi-Z pyramid against a brute-force min/max of the pixels each
// texel covers (odd sizes, both depth conventions), the counters of the passes in closed form, the
// effects on every lighting workload, and the references.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>

#include "ao_test_support.h"
#include "sim/common.h"
#include "test_support.h"
#include "workloads/screen_space/ss_trace.h"

using namespace tessera;
using namespace tessera::test;

namespace {

// --- An analytic depth buffer ------------------------------------------------------------------------

struct Box {
  glm::vec3 lo, hi;
};

// Nearest t > 1e-5 of ray o + t d with the box (slabs); nullopt when it misses.
std::optional<float> hit_box(const Box& b, glm::vec3 o, glm::vec3 d) {
  float t0 = 0.0f, t1 = INFINITY;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0f) {
      if (o[a] < b.lo[a] || o[a] > b.hi[a]) return std::nullopt;
      continue;
    }
    float ta = (b.lo[a] - o[a]) / d[a], tb = (b.hi[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1 || t0 <= 1e-5f) return std::nullopt;
  return t0;
}

// The floor y = 0 (|x|, |z| < 50) under a unit box: nearest t along a world ray.
struct MirrorScene {
  Box box{{-0.5f, 0.0f, -0.5f}, {0.5f, 1.0f, 0.5f}};
  std::optional<float> hit(glm::vec3 o, glm::vec3 d, bool* on_box = nullptr) const {
    std::optional<float> t;
    if (d.y < 0.0f && o.y > 0.0f) {
      const float tf = -o.y / d.y;
      const glm::vec3 p = o + tf * d;
      if (std::abs(p.x) < 50.0f && std::abs(p.z) < 50.0f) t = tf;
    }
    const std::optional<float> tb = hit_box(box, o, d);
    if (on_box) *on_box = tb && (!t || *tb < *t);
    if (tb && (!t || *tb < *t)) t = tb;
    return t;
  }
};

// A depth buffer rendered by intersecting every pixel's camera ray with `hit` (world space).
struct DepthImage {
  uint32_t w = 0, h = 0;
  std::vector<float> d;
  float at(int x, int y) const { return d[size_t(y) * w + size_t(x)]; }
};

glm::vec3 camera_ray(const ViewUniforms& v, float x, float y) {
  const glm::vec3 p = view_position(v, x, y, v.reversed_z ? 0.5f : 0.5f);
  return glm::normalize(glm::mat3(v.inv_view) * glm::normalize(p));
}

DepthImage render_depth(const ViewUniforms& v, uint32_t w, uint32_t h,
                        const std::function<std::optional<float>(glm::vec3, glm::vec3)>& hit) {
  DepthImage img{w, h, std::vector<float>(size_t(w) * h, far_depth(v.reversed_z))};
  const glm::vec3 eye(v.camera_pos);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) {
      const glm::vec3 d = camera_ray(v, float(x) + 0.5f, float(y) + 0.5f);
      const std::optional<float> t = hit(eye, d);
      if (!t) continue;
      const glm::vec3 pv = glm::vec3(v.view * glm::vec4(eye + *t * d, 1.0f));
      img.d[size_t(y) * w + x] = window_of(v, pv).z;
    }
  return img;
}

// Brute force: the nearest depth of every level-0 pixel texel (x, y) of `level` covers (its 2^l block;
// the last column and row reach the image's edge).
float brute_nearest(const ViewUniforms& v, const DepthImage& img, int level, int x, int y, bool farthest = false) {
  const int lw = std::max(1, int(img.w) >> level), lh = std::max(1, int(img.h) >> level);
  const int x0 = x << level, y0 = y << level;
  const int x1 = x == lw - 1 ? int(img.w) : (x + 1) << level, y1 = y == lh - 1 ? int(img.h) : (y + 1) << level;
  float best = img.at(x0, y0);
  for (int j = y0; j < y1; ++j)
    for (int i = x0; i < x1; ++i) {
      const float d = img.at(i, j);
      const bool nearer = v.reversed_z ? d > best : d < best;
      if (farthest ? !nearer && d != best : nearer) best = d;
    }
  return best;
}

ViewUniforms view_of(uint32_t w, uint32_t h, glm::vec3 eye, glm::vec3 target, bool reversed, float fovy = 60.0f) {
  const Scene scene = quads_scene({floor_quad(1.0f)});
  FrameInput in = look_at_frame(scene, w, h, eye, target, 0.05f, 200.0f, fovy);
  if (reversed) in.proj = make_projection(glm::radians(fovy), float(w) / float(h), 0.05f, 200.0f, true);
  return make_view_uniforms(in, reversed);
}

TraceParams params(uint32_t w, uint32_t h, float thickness, uint32_t steps = 4096) {
  TraceParams p;
  p.width = w;
  p.height = h;
  p.levels = full_mip_count(w, h);
  p.max_steps = steps;
  p.thickness_m = thickness;
  return p;
}

glm::vec2 pixel_of(const ViewUniforms& v, glm::vec3 world) {
  const glm::vec3 w = window_of(v, glm::vec3(v.view * glm::vec4(world, 1.0f)));
  return {w.x, w.y};
}

}  // namespace

// A mirror floor under a box, both depth conventions: for each floor pixel the mirror ray's analytic
// first hit. Where that hit is on the box and visible to the camera (the depth buffer holds it), both
// tracers hit within one pixel of it; where the ray meets nothing it leaves the screen (or passes the
// far side of the floor) and both report a miss.
TEST(SsrTrace, MirrorFloorUnderBoxHitsTheAnalyticReflectionPoint) {
  const uint32_t W = 96, H = 64;
  const MirrorScene scene;
  for (bool reversed : {false, true}) {
    const ViewUniforms v = view_of(W, H, {0.4f, 1.3f, 3.0f}, {0.0f, 0.4f, 0.0f}, reversed);
    const DepthImage img = render_depth(v, W, H, [&](glm::vec3 o, glm::vec3 d) { return scene.hit(o, d); });
    const glm::vec3 eye(v.camera_pos);
    size_t checked_hits = 0, checked_misses = 0;
    for (uint32_t y = 0; y < H; ++y)
      for (uint32_t x = 0; x < W; ++x) {
        const glm::vec3 d = camera_ray(v, float(x) + 0.5f, float(y) + 0.5f);
        bool on_box = false;
        const std::optional<float> t = scene.hit(eye, d, &on_box);
        if (!t || on_box) continue;
        const glm::vec3 p = eye + *t * d;           // floor point
        const glm::vec3 r = glm::reflect(d, glm::vec3(0, 1, 0));
        bool q_on_box = false;
        const std::optional<float> tq = scene.hit(p + r * 1e-4f, r, &q_on_box);
        // The effect's ray: view space from the depth-reconstructed point (as ss_surface gives it).
        const glm::vec3 pv = view_position(v, float(x) + 0.5f, float(y) + 0.5f, img.at(int(x), int(y)));
        const glm::vec3 nv = glm::mat3(v.view) * glm::vec3(0, 1, 0);
        const glm::vec3 rv = glm::normalize(glm::mat3(v.view) * r);
        const ScreenRay sr = make_screen_ray(v, pv + nv * (0.002f * -pv.z), rv, 20.0f);
        auto fetch = [&](int xx, int yy) { return img.at(xx, yy); };
        auto nearest = [&](int level, int xx, int yy) { return brute_nearest(v, img, level, xx, yy); };
        const TraceParams tp = params(W, H, 0.02f);
        const TraceHit lin = trace_linear(v, sr, tp, fetch), hiz = trace_hiz(v, sr, tp, nearest);
        if (!tq) {
          // A ray passing within a pixel's footprint of the box (2 tan 30 deg x 3.5 m / 64 px = 0.063 m at
          // the box's far side) may meet a silhouette pixel whose centre sample is on the box: not asserted.
          const Box grown{scene.box.lo - 0.07f, scene.box.hi + 0.07f};
          if (hit_box(grown, p, r)) continue;
          EXPECT_FALSE(lin.hit) << "linear, pixel " << x << "," << y << " reversed " << reversed;
          EXPECT_FALSE(hiz.hit) << "hiz, pixel " << x << "," << y << " reversed " << reversed;
          ++checked_misses;
          continue;
        }
        if (!q_on_box) continue;
        const glm::vec3 q = p + r * (1e-4f + *tq);
        const glm::vec2 qp = pixel_of(v, q);
        if (qp.x < 0 || qp.y < 0 || qp.x >= W || qp.y >= H) continue;
        // Within two pixels of the origin: the tracers' guard against hitting their own surface
        // (ss_trace.h) gives up contact reflections there.
        if (std::max(std::abs(qp.x - float(x) - 0.5f), std::abs(qp.y - float(y) - 0.5f)) < 2.0f) continue;
        // Visible: the camera ray through q's pixel meets q's surface at q's depth.
        const float dq = window_of(v, glm::vec3(v.view * glm::vec4(q, 1.0f))).z;
        const float ds = img.at(int(qp.x), int(qp.y));
        if (std::abs(view_distance(v, dq) - view_distance(v, ds)) > 0.01f) continue;
        for (const TraceHit* h : {&lin, &hiz}) {
          const char* name = h == &lin ? "linear" : "hiz";
          EXPECT_TRUE(h->hit) << name << ", pixel " << x << "," << y << " reversed " << reversed << " qp " << qp.x << "," << qp.y;
          if (!h->hit) continue;
          EXPECT_LE(std::abs(float(h->pixel.x) + 0.5f - qp.x), 1.0f) << name << " pixel " << x << "," << y;
          EXPECT_LE(std::abs(float(h->pixel.y) + 0.5f - qp.y), 1.0f) << name << " pixel " << x << "," << y;
        }
        ++checked_hits;
      }
    EXPECT_GT(checked_hits, 100u) << "the box's reflection covers many floor pixels";
    EXPECT_GT(checked_misses, 500u) << "most floor pixels reflect the sky";
  }
}

// A ray that leaves the screen reports a miss, having stopped at the border (well before its cap).
TEST(SsrTrace, RayLeavingTheScreenMisses) {
  const uint32_t W = 64, H = 48;
  const MirrorScene scene;
  const ViewUniforms v = view_of(W, H, {0.0f, 1.3f, 3.0f}, {0.0f, 0.4f, 0.0f}, false);
  const DepthImage img = render_depth(v, W, H, [&](glm::vec3 o, glm::vec3 d) { return scene.hit(o, d); });
  // From 0.3 m above the floor at the bottom right: sideways (view +x: level in the world), up and
  // right, and right towards the camera (through the near plane's clip): nothing is in the way.
  const int x = W - 6, y = H - 3;
  const glm::vec3 pv = view_position(v, float(x) + 0.5f, float(y) + 0.5f, img.at(x, y)) +
                       glm::mat3(v.view) * glm::vec3(0.0f, 0.3f, 0.0f);
  for (glm::vec3 dir : {glm::vec3(1, 0, 0), glm::normalize(glm::vec3(1, 0.5f, 0)), glm::normalize(glm::vec3(0.7f, 0.2f, 0.7f))}) {
    const ScreenRay sr = make_screen_ray(v, pv, dir, 50.0f);
    ASSERT_TRUE(sr.valid);
    const TraceParams tp = params(W, H, 0.2f, 4096);
    const TraceHit lin = trace_linear(v, sr, tp, [&](int xx, int yy) { return img.at(xx, yy); });
    const TraceHit hiz = trace_hiz(v, sr, tp, [&](int l, int xx, int yy) { return brute_nearest(v, img, l, xx, yy); });
    EXPECT_FALSE(lin.hit);
    EXPECT_FALSE(hiz.hit);
    // Stopped at the border: the linear tracer at most one sample per pixel to the edge.
    EXPECT_LE(lin.steps, uint32_t(W));
    EXPECT_LT(hiz.steps, 64u);
  }
}

// A height field y = 0.15 sin(2x) cos(3z) + 0.1 sin(5x + 1) seen obliquely: cosine-distributed rays
// from its pixels, traced by both tracers with a thickness larger than the scene (no ray passes behind
// a surface): both find a hit or both miss, and their hit pixels are within two pixels of each other
// (the linear tracer samples one pixel per step along the major axis, so it can find a crossing one
// step after the exact cell traversal does, one pixel further along either axis), except for grazing
// rays (bounds below).
TEST(SsrTrace, HizAndLinearAgreeOnAHeightField) {
  const uint32_t W = 80, H = 60;
  auto height = [](float x, float z) { return 0.15f * std::sin(2.0f * x) * std::cos(3.0f * z) + 0.1f * std::sin(5.0f * x + 1.0f); };
  auto hit = [&](glm::vec3 o, glm::vec3 d) -> std::optional<float> {
    // March in 2 mm steps, then bisect the sign change (a test input, not the code under test).
    float prev = 0.0f;
    for (float t = 0.002f; t < 20.0f; t += 0.002f) {
      const glm::vec3 p = o + t * d;
      if (std::abs(p.x) > 3.0f || std::abs(p.z) > 3.0f) {
        prev = t;
        continue;
      }
      if (p.y < height(p.x, p.z)) {
        float a = prev, b = t;
        for (int i = 0; i < 30; ++i) {
          const float m = 0.5f * (a + b);
          const glm::vec3 q = o + m * d;
          (q.y < height(q.x, q.z) ? b : a) = m;
        }
        return b;
      }
      prev = t;
    }
    return std::nullopt;
  };
  const ViewUniforms v = view_of(W, H, {0.0f, 1.6f, 3.2f}, {0.0f, 0.0f, 0.0f}, false);
  const DepthImage img = render_depth(v, W, H, hit);
  size_t rays = 0, both_hit = 0, disagree = 0, far_apart = 0;
  for (uint32_t y = 0; y < H; y += 2)
    for (uint32_t x = 0; x < W; x += 2) {
      const float d = img.at(int(x), int(y));
      if (is_background(v, d)) continue;
      const glm::vec3 pv = view_position(v, float(x) + 0.5f, float(y) + 0.5f, d);
      // The normal from the height field's gradient at the pixel's world point.
      const glm::vec3 pw = glm::vec3(v.inv_view * glm::vec4(pv, 1.0f));
      const float e = 1e-3f;
      const glm::vec3 nw = glm::normalize(glm::vec3(-(height(pw.x + e, pw.z) - height(pw.x - e, pw.z)) / (2 * e), 1.0f,
                                                    -(height(pw.x, pw.z + e) - height(pw.x, pw.z - e)) / (2 * e)));
      const glm::vec3 nv = glm::normalize(glm::mat3(v.view) * nw);
      glm::vec3 t = glm::normalize(glm::cross(nv, glm::vec3(0.3f, 0.7f, 0.2f))), b = glm::cross(nv, t);
      for (int k = 0; k < 6; ++k) {
        const float u1 = float(k) / 6.0f + 0.05f, phi = 2.4f * float(k) + 0.1f * float(x + y);
        const glm::vec3 dir = glm::normalize(std::sqrt(u1) * (std::cos(phi) * t + std::sin(phi) * b) + std::sqrt(1 - u1) * nv);
        const ScreenRay sr = make_screen_ray(v, pv + nv * (0.002f * -pv.z), dir, 5.0f);
        const TraceParams tp = params(W, H, 100.0f);
        const TraceHit lin = trace_linear(v, sr, tp, [&](int xx, int yy) { return img.at(xx, yy); });
        const TraceHit hiz = trace_hiz(v, sr, tp, [&](int l, int xx, int yy) { return brute_nearest(v, img, l, xx, yy); });
        ++rays;
        if (lin.hit != hiz.hit) {
          ++disagree;
          continue;
        }
        if (!lin.hit) continue;
        ++both_hit;
        if (std::abs(lin.pixel.x - hiz.pixel.x) > 2 || std::abs(lin.pixel.y - hiz.pixel.y) > 2) ++far_apart;
      }
    }
  EXPECT_GT(both_hit, 150u) << "the field's bumps catch enough rays to compare";
  // Grazing rays (depth nearly constant along them, within the origin offset of the surface) can be
  // seen behind the surface by one tracer's samples and not the other's: at most 1 in 200 rays, and
  // 1 in 50 of the common hits more than two pixels apart.
  EXPECT_LE(disagree * 200, rays) << disagree << " of " << rays << " rays";
  EXPECT_LE(far_apart * 50, both_hit) << far_apart << " of " << both_hit << " rays that both hit";
}

// --- Through the frame -------------------------------------------------------------------------------

namespace {

struct SsRun {
  std::map<std::string, std::vector<glm::vec4>> textures;  // by texture name, level 0 (hiz: every level)
  std::map<std::string, std::vector<std::vector<glm::vec4>>> levels;
  std::vector<PassRecord> passes;
  std::vector<EffectReference> refs;
  std::vector<std::string> culled;
};

SsRun run_ss(const Scene& scene, const FrameInput& in, const std::string& workload, const std::string& effects,
             const std::map<std::string, std::string>& sets = {}, uint32_t spp = 0) {
  Device dev;
  auto w = make_workload(workload);
  auto fx = make_effects(effects);
  const FrameOptions o = resolve_frame_options(*w, fx, sets);
  w->configure(o.workload);
  for (auto& e : fx) e->configure(o.effects.at(e->name()));
  struct Grab final : PipelineObserver {
    Device* dev = nullptr;
    SsRun* run = nullptr;
    void end_pass(const PassRecord& p) override {
      auto take = [&](ResourceId id) {
        const Texture& t = dev->texture(id);
        std::vector<std::vector<glm::vec4>> lv;
        for (uint32_t l = 0; l < t.levels(); ++l) {
          std::vector<glm::vec4> px(size_t(t.width(l)) * t.height(l));
          for (uint32_t y = 0; y < t.height(l); ++y)
            for (uint32_t x = 0; x < t.width(l); ++x) px[size_t(y) * t.width(l) + x] = t.load(l, 0, x, y);
          lv.push_back(std::move(px));
        }
        run->textures[t.desc().name] = lv[0];
        run->levels[t.desc().name] = std::move(lv);
      };
      for (ResourceId id : p.storage_textures) take(id);
      for (const AttachmentDesc& a : p.attachments)
        if (!format_info(dev->texture(a.texture).format()).has_depth) take(a.texture);
        else {
          const Texture& t = dev->texture(a.texture);
          std::vector<glm::vec4> px(size_t(t.width()) * t.height());
          for (uint32_t y = 0; y < t.height(); ++y)
            for (uint32_t x = 0; x < t.width(); ++x) px[size_t(y) * t.width() + x] = glm::vec4(t.load_depth(x, y, 0));
          run->textures["depth"] = px;
        }
    }
  } grab;
  SsRun run;
  grab.dev = &dev;
  grab.run = &run;
  dev.set_observer(&grab);
  FrameRenderer renderer(*w, std::move(fx));
  renderer.prepare(dev, scene);
  FrameOutput out = renderer.render(dev, in, spp);
  dev.set_observer(nullptr);
  run.passes = dev.passes();
  run.refs = out.references;
  for (const auto& c : out.culled) run.culled.push_back(c.name);
  return run;
}

const PassRecord* find_pass(const SsRun& r, const std::string& name) {
  for (const PassRecord& p : r.passes)
    if (p.name == name) return &p;
  return nullptr;
}

// The floor and a unit box of quads, mirror-smooth (roughness 0).
Scene mirror_box_scene() {
  const float s = 0.5f;
  Scene scene = quads_scene({
      floor_quad(20.0f),
      {{-s, 0, s}, {s, 0, s}, {s, 1, s}, {-s, 1, s}},      // front (+z)
      {{s, 0, -s}, {-s, 0, -s}, {-s, 1, -s}, {s, 1, -s}},  // back
      {{s, 0, s}, {s, 0, -s}, {s, 1, -s}, {s, 1, s}},      // +x
      {{-s, 0, -s}, {-s, 0, s}, {-s, 1, s}, {-s, 1, -s}},  // -x
      {{-s, 1, s}, {s, 1, s}, {s, 1, -s}, {-s, 1, -s}},    // top
  });
  scene.materials[0].roughness_factor = 0.0f;
  return scene;
}

}  // namespace

// The pyramid of an odd-sized depth buffer (61 x 37: odd at several levels) against the brute-force
// nearest and farthest of the pixels each texel covers, for both depth conventions; its pass writes
// 8 bytes per texel of every level and runs one invocation per texel (8 x 8 groups).
TEST(Hiz, PyramidIsTheMinMaxOfTheCoveredPixels) {
  const uint32_t W = 61, H = 37;
  const Scene scene = mirror_box_scene();
  const FrameInput in = look_at_frame(scene, W, H, {0.4f, 1.3f, 3.0f}, {0.0f, 0.4f, 0.0f});
  for (const char* depth : {"standard", "reversed"}) {
    const SsRun r = run_ss(scene, in, "deferred", "hiz,ssr", {{"depth", depth}});
    ASSERT_TRUE(r.levels.count("hiz"));
    const auto& lv = r.levels.at("hiz");
    ASSERT_EQ(lv.size(), full_mip_count(W, H));
    DepthImage img{W, H, {}};
    for (const glm::vec4& p : r.textures.at("depth")) img.d.push_back(p.r);
    ViewUniforms v;
    v.reversed_z = std::string(depth) == "reversed";
    uint64_t texels = 0, groups = 0;
    for (uint32_t l = 0; l < lv.size(); ++l) {
      const int lw = std::max(1, int(W) >> l), lh = std::max(1, int(H) >> l);
      texels += uint64_t(lw) * lh;
      groups += uint64_t((lw + 7) / 8) * ((lh + 7) / 8);
      for (int y = 0; y < lh; ++y)
        for (int x = 0; x < lw; ++x) {
          const glm::vec4 t = lv[l][size_t(y) * lw + x];
          ASSERT_EQ(t.r, brute_nearest(v, img, int(l), x, y)) << depth << " level " << l << " texel " << x << "," << y;
          ASSERT_EQ(t.g, brute_nearest(v, img, int(l), x, y, true)) << depth << " level " << l << " texel " << x << "," << y;
        }
    }
    const PassRecord* p = find_pass(r, "hiz");
    ASSERT_NE(p, nullptr);
    EXPECT_EQ(p->counters.texture_bytes_written, 8 * texels);
    EXPECT_EQ(p->counters.workgroups, groups);
    EXPECT_EQ(p->counters.invocations, 64 * groups);
    EXPECT_EQ(p->dispatches, lv.size());
  }
}

// hiz alone is culled: nothing reads it.
TEST(Hiz, CulledWhenNothingReadsIt) {
  const Scene scene = mirror_box_scene();
  const FrameInput in = look_at_frame(scene, 32, 24, {0.4f, 1.3f, 3.0f}, {0.0f, 0.4f, 0.0f});
  const SsRun r = run_ss(scene, in, "deferred", "hiz");
  EXPECT_EQ(find_pass(r, "hiz"), nullptr);
  EXPECT_NE(std::find(r.culled.begin(), r.culled.end(), "hiz"), r.culled.end());
}

// Looking straight down at an open mirror plane filling the image: every pixel casts one mirror ray,
// every ray goes up towards the camera and leaves through the near plane's clip: rays = W x H exactly,
// ray_hits = 0; the composite leaves hdr as the lighting wrote it (fallback none: the term is black).
// On every lighting workload (deferred with reversed-Z), both tracers.
TEST(Ssr, OpenMirrorPlaneCountsEveryRayAndHitsNothing) {
  const uint32_t W = 40, H = 30;
  Scene scene = quads_scene({floor_quad(50.0f)});
  scene.materials[0].roughness_factor = 0.0f;
  const FrameInput in = look_at_frame(scene, W, H, {0, 4, 0.3f}, {0, 0, 0}, 0.05f, 200.0f, 30.0f);
  for (const char* workload : {"forward", "forward-plus", "clustered", "deferred"})
    for (const char* tracer : {"hiz", "linear"}) {
      const char* depth = std::string(workload) == "deferred" ? "reversed" : "standard";
      const SsRun r = run_ss(scene, in, workload, "ssr", {{"ssr.tracer", tracer}, {"depth", depth}});
      const PassRecord* p = find_pass(r, "ssr");
      ASSERT_NE(p, nullptr) << workload;
      EXPECT_EQ(p->counters.rays, uint64_t(W) * H) << workload << " " << tracer;
      EXPECT_EQ(p->counters.ray_hits, 0u) << workload << " " << tracer;
      EXPECT_GT(p->counters.ray_steps, 0u) << workload << " " << tracer;
      ASSERT_TRUE(r.textures.count("reflection"));
      for (const glm::vec4& t : r.textures.at("reflection")) ASSERT_EQ(t, glm::vec4(0.0f)) << workload;
      EXPECT_NE(find_pass(r, "ssr_composite"), nullptr);
      EXPECT_EQ(find_pass(r, "hiz") != nullptr, std::string(tracer) == "hiz") << workload;
    }
}

// resolution=half traces every other pixel in x and y (ceil(W/2) x ceil(H/2) rays on the open mirror
// plane of odd size), then upsamples to the full-resolution term; ssgi likewise.
TEST(Ssr, HalfResolutionTracesAQuarterOfThePixels) {
  const uint32_t W = 41, H = 31;
  Scene scene = quads_scene({floor_quad(50.0f)});
  scene.materials[0].roughness_factor = 0.0f;
  const FrameInput in = look_at_frame(scene, W, H, {0, 4, 0.3f}, {0, 0, 0}, 0.05f, 200.0f, 30.0f);
  const SsRun r = run_ss(scene, in, "deferred", "ssr,ssgi",
                         {{"ssr.resolution", "half"}, {"ssgi.resolution", "half"}, {"ssgi.rays", "2"}});
  EXPECT_EQ(find_pass(r, "ssr")->counters.rays, 21u * 16u);
  EXPECT_EQ(find_pass(r, "ssgi")->counters.rays, 2u * 21u * 16u);
  ASSERT_NE(find_pass(r, "ssr_upsample"), nullptr);
  ASSERT_NE(find_pass(r, "ssgi_upsample"), nullptr);
  EXPECT_EQ(r.textures.at("reflection_half").size(), size_t(21) * 16);
  EXPECT_EQ(r.textures.at("reflection").size(), size_t(W) * H);
  for (const glm::vec4& t : r.textures.at("reflection")) ASSERT_EQ(t, glm::vec4(0.0f));
}

// The mirror box on every workload: SSR finds the box in the floor; with a scene without lights the
// lit colour is ambient x albedo everywhere (view-independent), so where a ray finds the box on screen
// its radiance equals the reference's shading of the real hit: the error is what the screen misses
// (rays that reach the box's unseen faces or leave the screen), and the reference recovers at least
// what SSR does.
TEST(Ssr, MirrorBoxAgainstTheReference) {
  const uint32_t W = 64, H = 48;
  const Scene scene = mirror_box_scene();
  FrameInput in = look_at_frame(scene, W, H, {0.4f, 1.3f, 3.0f}, {0.0f, 0.4f, 0.0f});
  in.lights.clear();  // not even the default sun: the lit colour is the ambient term alone
  for (const char* workload : {"forward", "deferred"}) {
    const SsRun r = run_ss(scene, in, workload, "ssr", {{"ssr.edge_fade", "0"}}, 16);
    const PassRecord* p = find_pass(r, "ssr");
    ASSERT_NE(p, nullptr);
    EXPECT_GT(p->counters.ray_hits, 200u) << workload;
    ASSERT_EQ(r.refs.size(), 1u);
    const EffectReference& ref = r.refs[0];
    EXPECT_EQ(ref.effect, "ssr");
    EXPECT_EQ(ref.pass, "ssr_composite");
    EXPECT_EQ(ref.channels, 3u);
    const auto& term = r.textures.at("reflection");
    // The lit colour: ambient 0.03 x albedo 1 (RGBA16F rounding: 2^-11 relative). The reference's ray
    // meets the same colour unless it passes the box within a pixel of its silhouette (the depth
    // buffer's silhouette pixel holds the box while the real ray grazes past): at most 1 in 20 hits.
    size_t hits = 0, escaped = 0;
    for (size_t i = 0; i < term.size(); ++i) {
      if (term[i].a != 1.0f) continue;  // a hit (no fade)
      ++hits;
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(term[i][c], 0.03f, 0.03f * 1e-3f) << workload << " pixel " << i;
      const float rr = ref.image[3 * i];
      if (rr == 0.0f) {
        ++escaped;
        continue;
      }
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(ref.image[3 * i + size_t(c)], 0.03f, 1e-6f) << workload << " reference, pixel " << i;
    }
    EXPECT_EQ(hits, p->counters.ray_hits) << "one mirror ray per pixel";
    EXPECT_LE(escaped * 20, hits) << workload << ": " << escaped << " of " << hits;
    const double recovered = ref.error.at("energy_recovered").get<double>();
    EXPECT_GT(recovered, 0.0);
    EXPECT_LE(recovered, 1.0 + 1e-3);
  }
}

// ssgi on every workload: rays = rays per pixel x pixels with geometry; an open plane lit only by the
// ambient has nothing above it to bounce from: no hits, a black term, hdr unchanged.
TEST(Ssgi, OpenPlaneHasNoBounce) {
  const uint32_t W = 40, H = 30;
  const Scene scene = quads_scene({floor_quad(50.0f)});
  const FrameInput in = look_at_frame(scene, W, H, {0, 4, 0.3f}, {0, 0, 0}, 0.05f, 200.0f, 30.0f);
  for (const char* workload : {"forward", "forward-plus", "clustered", "deferred"}) {
    const SsRun r = run_ss(scene, in, workload, "ssgi", {{"ssgi.rays", "3"}});
    const PassRecord* p = find_pass(r, "ssgi");
    ASSERT_NE(p, nullptr) << workload;
    EXPECT_EQ(p->counters.rays, 3u * W * H) << workload;
    EXPECT_EQ(p->counters.ray_hits, 0u) << workload;
    ASSERT_TRUE(r.textures.count("indirect"));
    for (const glm::vec4& t : r.textures.at("indirect")) ASSERT_EQ(glm::vec3(t), glm::vec3(0.0f)) << workload;
    EXPECT_NE(find_pass(r, "ssgi_denoise"), nullptr);
    EXPECT_NE(find_pass(r, "ssgi_composite"), nullptr);
  }
}

// ssr and ssgi together share one pyramid; both references are written, each with its error.
TEST(Ssgi, WithSsrSharesThePyramidAndHasAReference) {
  const Scene scene = mirror_box_scene();
  const FrameInput in = look_at_frame(scene, 48, 36, {0.4f, 1.3f, 3.0f}, {0.0f, 0.4f, 0.0f});
  const SsRun r = run_ss(scene, in, "deferred", "ssr,ssgi", {{"ssgi.rays", "2"}}, 8);
  size_t hiz = 0;
  for (const PassRecord& p : r.passes) hiz += p.name == "hiz";
  EXPECT_EQ(hiz, 1u);
  ASSERT_EQ(r.refs.size(), 2u);
  for (const EffectReference& e : r.refs) {
    EXPECT_TRUE(e.error.contains("psnr_db")) << e.effect;
    EXPECT_TRUE(e.error.contains("relative_mse_hdr")) << e.effect;
    EXPECT_EQ(e.image.size(), size_t(48) * 36 * 3) << e.effect;
  }
  // The box's sides see the lit floor: SSGI finds some of that bounce.
  EXPECT_GT(find_pass(r, "ssgi")->counters.ray_hits, 0u);
}

// Bad options name the key.
TEST(Ssr, BadOptionsAreInputErrors) {
  const Scene scene = mirror_box_scene();
  const FrameInput in = look_at_frame(scene, 16, 12, {0.4f, 1.3f, 3.0f}, {0.0f, 0.4f, 0.0f});
  for (const auto& [k, v] : std::vector<std::pair<std::string, std::string>>{
           {"ssr.tracer", "bvh"}, {"ssr.max_steps", "0"}, {"ssr.rays", "65"}, {"ssr.sky_color", "1,2"},
           {"ssr.roughness_cutoff", "2"}, {"ssr.edge_fade", "0.9"}, {"ssr.thickness_m", "-1"}}) {
    try {
      run_ss(scene, in, "deferred", "ssr", {{k, v}});
      ADD_FAILURE() << k << "=" << v << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(k.substr(0, k.find('.')) ), std::string::npos) << e.what();
    }
  }
}

// The command end to end through the CLI (small and with few reference rays): the composited
// frame, each effect's term, its reference (RGB) and error_vs_reference in each final pass, on forward
// (whose pre-pass publishes the albedo) and deferred; a bad option is exit code 2 with nothing written.
TEST(SsrCli, DoneWhenCommandWritesTermsReferencesAndErrors) {
  for (const char* workload : {"forward", "deferred"}) {
    const std::string out = test::tmp_dir("ssr_cli") + "/" + workload;
    std::filesystem::remove_all(out);
    const std::string cmd = std::string("'") + TESSERA_BINARY + "' run --camera 0 --workload " + workload +
                            " --effects ssr,ssgi --reference --set ssgi.reference_spp=2 --width 64 --height 36 --out '" +
                            out + "' > /dev/null 2>&1";
    const int status = std::system(cmd.c_str());
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd;
    for (const char* f : {"frame.exr", "frame.png", "reference/ssr.exr", "reference/ssgi.exr", "targets/ssr.reflection.exr",
                          "targets/ssr_composite.hdr.exr", "targets/ssgi_denoise.indirect.exr", "targets/ssgi_composite.hdr.exr",
                          "targets/hiz.hiz.exr"})
      EXPECT_TRUE(std::filesystem::exists(out + "/" + f)) << workload << ": " << f;
    std::ifstream sf(out + "/stats.json");
    const nlohmann::json stats = nlohmann::json::parse(sf);
    std::map<std::string, nlohmann::json> passes;
    for (const auto& p : stats.at("passes")) passes[p.at("name").get<std::string>()] = p;
    for (const char* p : {"ssr_composite", "ssgi_composite"}) {
      ASSERT_TRUE(passes.count(p)) << workload << ": " << p;
      const nlohmann::json& e = passes[p].at("error_vs_reference");
      for (const char* k : {"psnr_db", "ssim", "mean_abs", "mean_signed", "reference_spp", "relative_mse_hdr", "energy_recovered"})
        EXPECT_TRUE(e.contains(k)) << workload << ": " << p << "." << k;
    }
    for (const char* p : {"ssr", "ssgi"}) {
      const nlohmann::json& j = passes[p];
      EXPECT_GT(j.at("rays").get<uint64_t>(), 0u) << p;
      EXPECT_LE(j.at("ray_hits").get<uint64_t>(), j.at("rays").get<uint64_t>()) << p;
      EXPECT_NEAR(j.at("ray_steps_per_ray").get<double>(),
                  double(j.at("ray_steps").get<uint64_t>()) / double(j.at("rays").get<uint64_t>()), 1e-12) << p;
    }
  }
  const std::string bad = test::tmp_dir("ssr_cli") + "/bad";
  std::filesystem::remove_all(bad);
  const std::string cmd = std::string("'") + TESSERA_BINARY + "' run --camera 0 --workload deferred --effects ssr --set ssr.tracer=bvh --width 64 --height 36 --out '" +
                          bad + "' > /dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2);
  EXPECT_FALSE(std::filesystem::exists(bad));
}
