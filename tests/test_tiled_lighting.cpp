// forward-plus and clustered against the brute-force oracle (forward lights=all): bit-identical HDR
// images on the default scene and real scenes, with lights placed to stress the culling (tile borders,
// slice borders, the near plane, tiny and huge radii), exact light counts and list bytes in closed form.
// One visibility difference is not a lighting one and is allowed, exactly where it occurs: forward-plus
// shades after a depth pre-pass with depth EQUAL, so where two opaque fragments have exactly the same
// depth at a sample (coplanar duplicates; or, as in MetalRoughSpheresNoTextures at msaa=4, a front and a
// back triangle of a double-sided sphere meeting at a silhouette vertex that lies exactly on a sample
// position) both pass and the last drawn wins, while the single LESS pass of forward and clustered keeps
// the first drawn. That is what GPUs do with an EQUAL pre-pass (docs/forward-plus-clustered.md, "Depth
// ties"). The test finds those samples with the device (a pre-pass, then the same draws with EQUAL
// counting passing fragments per sample) and requires forward-plus to match the oracle everywhere else.
// Reproduce a case from the command line with e.g.
//   tessera run --workload forward-plus --lights 64 --width 320 --height 180 --set msaa=4 --out out/fp
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <glm/gtc/matrix_transform.hpp>
#include <map>
#include <memory>
#include <mutex>

#include "sim/common.h"
#include "sim/device.h"
#include "sim/scene.h"
#include "test_support.h"
#include "workloads/forward_common.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/frame.h"
#include "workloads/workload.h"

using namespace tessera;

namespace {

struct Frame {
  std::vector<uint8_t> hdr;  // RGBA16F texels
  uint32_t width = 0, height = 0;
  std::vector<PassRecord> passes;
  const PassRecord& pass(const std::string& name) const {
    for (const PassRecord& p : passes)
      if (p.name == name) return p;
    throw std::runtime_error("no pass " + name);
  }
  Counters lit() const {  // lighting counters summed over the passes
    Counters c;
    for (const PassRecord& p : passes) c += p.counters;
    return c;
  }
};

Frame render(const Scene& scene, const FrameInput& in, const std::string& workload,
             const std::map<std::string, std::string>& set = {}) {
  Device dev;
  auto w = make_workload(workload);
  w->configure(resolve_options(*w, set));
  FrameRenderer renderer(*w, make_effects(""));
  renderer.prepare(dev, scene);
  FrameOutput out = renderer.render(dev, in);
  Frame f;
  const Texture& t = dev.texture(out.hdr);
  f.hdr.assign(t.data(0), t.data(0) + t.size_bytes());
  f.width = in.width;
  f.height = in.height;
  f.passes = dev.passes();
  return f;
}

FrameInput frame_input(const Scene& scene, uint32_t w, uint32_t h, int lights) {
  ViewRequest v;
  v.width = w;
  v.height = h;
  v.generated_lights = lights;
  return make_frame_input(scene, scene.evaluate(0.0f), v, 0, 0.0f);
}

// Number of differing pixels and the first one, for the failure message. With `allowed`, pixels it marks
// are not counted.
std::string diff(const Frame& a, const Frame& b, const std::vector<bool>* allowed = nullptr) {
  if (a.hdr.size() != b.hdr.size()) return "sizes differ";
  size_t n = 0, first = SIZE_MAX;
  for (size_t i = 0; i < a.hdr.size(); i += 8)
    if (std::memcmp(&a.hdr[i], &b.hdr[i], 8) != 0 && !(allowed && (*allowed)[i / 8])) {
      ++n;
      if (first == SIZE_MAX) first = i / 8;
    }
  if (!n) return "";
  return std::to_string(n) + " pixels differ, first at (" + std::to_string(first % a.width) + ", " +
         std::to_string(first / a.width) + ")";
}

size_t count_differing(const Frame& a, const Frame& b) {
  size_t n = 0;
  for (size_t i = 0; i < a.hdr.size() && i < b.hdr.size(); i += 8) n += std::memcmp(&a.hdr[i], &b.hdr[i], 8) != 0;
  return n;
}

// Counts the fragments passing depth EQUAL at each sample: one per covered sample (and, for masked
// draws, not discarded by the same alpha test the pre-pass uses), added up by the blender.
class CountFS final : public FragmentShader {
 public:
  explicit CountFS(const FragmentShader* alpha_test) : alpha_test_(alpha_test) {}
  const char* name() const override { return alpha_test_ ? "test.count_masked" : "test.count"; }
  ShaderCost cost() const override { return {1, 0, 0, 0}; }
  bool may_discard() const override { return alpha_test_ != nullptr; }
  void run(FragmentQuad& q) const override {
    if (alpha_test_) alpha_test_->run(q);
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(1.0f, 0.0f, 0.0f, 1.0f);
  }

 private:
  const FragmentShader* alpha_test_;
};

struct DrawCapture final : PipelineObserver {
  std::vector<DrawCommand> cmds;
  void on_draw(const DrawCommand& c) override { cmds.push_back(c); }
};

// Pixels with a depth tie: a sample where two or more opaque or masked fragments pass depth EQUAL
// against forward-plus's pre-pass (the same pre-pass draws, in the same order, as forward-plus submits).
// There forward-plus keeps the last of them and a LESS pass the first. `samples_out`: tied samples.
std::vector<bool> depth_tie_pixels(const Scene& scene, const FrameInput& in, uint32_t samples, size_t* samples_out = nullptr) {
  Device dev;
  const GpuScene gpu = upload_scene(dev, scene);
  const ForwardDraws draws = collect_draws(scene, in);
  TextureDesc dd;
  dd.name = "depth";
  dd.format = Format::D32F;
  dd.width = in.width;
  dd.height = in.height;
  dd.samples = samples;
  const ResourceId depth = dev.create_texture(dd);
  TextureDesc cd = dd;
  cd.name = "count";
  cd.format = Format::R32F;
  const ResourceId count = dev.create_texture(cd);

  RenderPassDesc pre;
  pre.name = "depth_prepass";
  AttachmentDesc da;
  da.name = "depth";
  da.texture = depth;
  da.load = LoadOp::Clear;
  da.clear_depth = 1.0f;
  pre.attachments = {da};
  ForwardDrawer drawer;
  drawer.scene = &scene;
  drawer.gpu = &gpu;
  drawer.view = upload_view_block(dev, make_view_uniforms(in, false));
  DrawCapture cap;
  dev.set_observer(&cap);
  dev.begin_render_pass(pre);
  drawer.draw(dev, draws.opaque, DrawPhase::DepthOnly);
  dev.end_render_pass();
  dev.set_observer(nullptr);

  static const CountFS count_opaque(nullptr), count_masked(alpha_test_fs());
  RenderPassDesc eq;
  eq.name = "count_equal";
  AttachmentDesc ca;
  ca.name = "count";
  ca.texture = count;
  ca.load = LoadOp::Clear;
  ca.clear_color = glm::vec4(0.0f);
  da.load = LoadOp::Load;
  eq.attachments = {ca, da};
  dev.begin_render_pass(eq);
  for (DrawCommand c : cap.cmds) {
    c.pipeline.fs = c.pipeline.fs ? &count_masked : &count_opaque;
    c.pipeline.depth_stencil.depth_compare = CompareOp::Equal;
    c.pipeline.depth_stencil.depth_write = false;
    BlendTarget& bt = c.pipeline.blend[0];
    bt.enable = true;
    bt.src_color = bt.dst_color = bt.src_alpha = bt.dst_alpha = BlendFactor::One;
    dev.draw(c);
  }
  dev.end_render_pass();

  const Texture& t = dev.texture(count);
  std::vector<bool> tie(size_t(in.width) * in.height, false);
  size_t tied_samples = 0;
  for (uint32_t y = 0; y < in.height; ++y)
    for (uint32_t x = 0; x < in.width; ++x)
      for (uint32_t s = 0; s < samples; ++s)
        if (t.load(0, 0, x, y, s).r >= 2.0f) {
          tie[size_t(y) * in.width + x] = true;
          ++tied_samples;
        }
  if (samples_out) *samples_out = tied_samples;
  return tie;
}

// Oracle and the two culled workloads (and forward lights=culled) must agree bit for bit; forward-plus
// may differ from the oracle only in pixels with a depth tie (see the top of the file).
void expect_identical(const Scene& scene, const FrameInput& in, const std::string& msaa, const std::string& what) {
  const Frame oracle = render(scene, in, "forward", {{"lights", "all"}, {"msaa", msaa}});
  size_t tied_samples = 0;
  const std::vector<bool> ties = depth_tie_pixels(scene, in, uint32_t(std::stoul(msaa)), &tied_samples);
  const size_t tied_pixels = size_t(std::count(ties.begin(), ties.end(), true));
  if (tied_pixels)
    std::printf("[ note     ] %s: %zu depth-tied samples in %zu pixels (forward-plus may differ there)\n", what.c_str(),
                tied_samples, tied_pixels);
  for (const auto& [wl, opts] : std::vector<std::pair<std::string, std::map<std::string, std::string>>>{
           {"forward", {{"msaa", msaa}}},
           {"forward-plus", {{"msaa", msaa}}},
           {"forward-plus", {{"msaa", msaa}, {"tile", "8"}}},
           {"forward-plus", {{"msaa", msaa}, {"list_capacity", "1"}}},  // overflows: all lights nearly everywhere
           {"clustered", {{"msaa", msaa}}},
           {"clustered", {{"msaa", msaa}, {"clusters", "7x5x9"}, {"near_slice", "auto"}}}}) {
    const Frame f = render(scene, in, wl, opts);
    const bool equal_pass = wl == "forward-plus";
    const std::string d = diff(oracle, f, equal_pass ? &ties : nullptr);
    std::string o;
    for (const auto& [k, v] : opts) o += " " + k + "=" + v;
    EXPECT_TRUE(d.empty()) << what << ": " << wl << o << " vs forward lights=all: " << d
                           << (equal_pass ? " outside the " + std::to_string(tied_pixels) + " depth-tied pixels" : "");
    if (equal_pass && tied_pixels)
      std::printf("[ note     ]   %s%s: %zu of them differ\n", wl.c_str(), o.c_str(), count_differing(oracle, f));
  }
}

// A scene of one double-sided quad (default material) through the four corners given.
Scene quad_scene(glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d) {
  Scene s;
  s.name = "quad";
  s.source = "test";
  Primitive p;
  p.positions = {a, b, c, d};
  const glm::vec3 n = glm::normalize(glm::cross(b - a, d - a));
  p.normals = {n, n, n, n};
  p.uv0 = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  p.indices = {0, 1, 2, 0, 2, 3};
  p.material = 0;
  p.bounds_min = glm::min(glm::min(a, b), glm::min(c, d));
  p.bounds_max = glm::max(glm::max(a, b), glm::max(c, d));
  Material m;
  m.double_sided = true;
  m.metallic_factor = 0.0f;
  m.roughness_factor = 0.5f;
  s.materials.push_back(m);
  Mesh mesh;
  mesh.name = "quad";
  mesh.primitives.push_back(p);
  s.meshes.push_back(mesh);
  Node node;
  node.name = "quad";
  node.mesh = 0;
  s.nodes.push_back(node);
  s.roots = {0};
  return s;
}

WorldLight point(glm::vec3 pos, float range, float intensity = 1.0f) {
  WorldLight l;
  l.light.type = LightType::Point;
  l.light.range = range;
  l.light.intensity = intensity;
  l.position = pos;
  return l;
}

FrameInput look_at(const Scene& scene, uint32_t w, uint32_t h, glm::vec3 eye, glm::vec3 target, float znear, float zfar) {
  ViewRequest v;
  v.width = w;
  v.height = h;
  v.eye = eye;
  v.target = target;
  v.up = glm::vec3(0, 1, 0);
  v.fovy_deg = 60.0f;
  v.znear = znear;
  v.zfar = zfar;
  return make_frame_input(scene, scene.evaluate(0.0f), v, 0, 0.0f);
}

// World point seen at window position (px, py) (pixels, row 0 on top) on the plane y = 0.
glm::vec3 floor_point(const FrameInput& in, float px, float py) {
  const glm::mat4 inv = glm::inverse(in.proj * in.view);
  const glm::vec2 ndc(2.0f * px / in.width - 1.0f, 1.0f - 2.0f * py / in.height);
  glm::vec4 a = inv * glm::vec4(ndc, 0.0f, 1.0f), b = inv * glm::vec4(ndc, 1.0f, 1.0f);
  glm::vec3 p0 = glm::vec3(a) / a.w, p1 = glm::vec3(b) / b.w;
  const float t = p0.y / (p0.y - p1.y);
  return p0 + (p1 - p0) * t;
}

}  // namespace

TEST(TiledLighting, DefaultSceneMatchesBruteForceBitForBit) {
  const Scene scene = make_default_scene();
  const FrameInput in = frame_input(scene, 320, 180, 64);
  expect_identical(scene, in, "1", "default scene, 64 generated lights");
  expect_identical(scene, in, "4", "default scene, 64 generated lights, msaa=4");
}

TEST(TiledLighting, RealScenesMatchBruteForceBitForBit) {
  for (const char* rel : {"DamagedHelmet/glTF-Binary/DamagedHelmet.glb",
                          "AlphaBlendModeTest/glTF-Binary/AlphaBlendModeTest.glb",
                          "MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb"}) {
    const std::string path = test::scene_path(rel);
    TESSERA_REQUIRE_SCENE(path);
    const Scene scene = load_gltf(path);
    const FrameInput in = frame_input(scene, 320, 180, 256);
    expect_identical(scene, in, "1", std::string(rel) + ", 256 lights");
    expect_identical(scene, in, "4", std::string(rel) + ", 256 lights, msaa=4");
  }
}

// A floor seen at a grazing angle spans every depth slice; lights sit on tile-border rays, at slice
// boundaries, at and inside the near plane, with tiny and huge radii, points and spots.
TEST(TiledLighting, LightsOnTileAndSliceBordersAreNeverMissed) {
  const float R = 200.0f;
  const Scene scene = quad_scene({-R, 0, -R}, {R, 0, -R}, {R, 0, R}, {-R, 0, R});
  const uint32_t W = 320, H = 180;
  FrameInput in = look_at(scene, W, H, {0.0f, 1.0f, 0.0f}, {0.0f, 0.2f, -4.0f}, 0.1f, 150.0f);
  in.lights.clear();
  // Slice boundaries of the default clusters (16x9x24) with the auto near slice, as clustered.cpp sets them.
  const float n = in.camera.znear, f = in.camera.zfar, split = n * std::pow(f / n, 0.25f);
  std::vector<float> slice_depths = {n, split};
  for (int k = 2; k < 24; ++k) slice_depths.push_back(float(split * std::pow(double(f / split), double(k - 1) / 23)));
  const glm::mat4 inv_view = glm::inverse(in.view);
  const glm::vec3 fwd = -glm::vec3(inv_view[2]);
  for (uint32_t ty = 96; ty < H; ty += 16)  // rows that see the floor, on tile borders
    for (uint32_t tx = 0; tx <= W; tx += 32) {
      const glm::vec3 p = floor_point(in, float(tx), float(ty));
      const float dist = glm::length(p - in.camera.eye);
      in.lights.push_back(point(p + glm::vec3(0, 0.002f * dist, 0), 0.0021f * dist, 0.01f * dist * dist));  // tiny
      in.lights.push_back(point(p + glm::vec3(0, 0.05f * dist, 0), 0.3f * dist, 0.1f * dist * dist));       // medium
    }
  // On the floor ray at slice-boundary depths (the view distance of the floor point equals the boundary).
  for (float d : slice_depths) {
    for (float px : {0.0f, 20.0f, 160.0f, 300.0f}) {
      // Walk the floor column at px to the row whose view depth is d.
      for (float py = 91.0f; py < float(H); py += 0.25f) {
        const glm::vec3 p = floor_point(in, px, py);
        if (glm::dot(p - in.camera.eye, fwd) <= d) {
          in.lights.push_back(point(p + glm::vec3(0, 0.01f * d, 0), 0.05f * d, 0.05f * d * d));
          break;
        }
      }
    }
  }
  // At and inside the near plane, reaching the floor; one huge light; a directional light; spots.
  in.lights.push_back(point(in.camera.eye + fwd * n, 1.5f, 2.0f));
  in.lights.push_back(point(in.camera.eye + fwd * (0.5f * n), 1.2f, 2.0f));
  in.lights.push_back(point(in.camera.eye - fwd * 0.5f, 2.0f, 2.0f));  // behind the camera, reaching forward
  in.lights.push_back(point({0, 30, -60}, 500.0f, 50.0f));
  WorldLight sun;
  sun.light.type = LightType::Directional;
  sun.light.intensity = 0.2f;
  sun.direction = glm::normalize(glm::vec3(0.3f, -1.0f, -0.2f));
  in.lights.push_back(sun);
  for (float deg : {5.0f, 30.0f, 50.0f, 80.0f}) {
    WorldLight s;
    s.light.type = LightType::Spot;
    s.light.range = 6.0f;
    s.light.intensity = 5.0f;
    s.light.outer_cone_rad = glm::radians(deg);
    s.light.inner_cone_rad = 0.5f * s.light.outer_cone_rad;
    s.position = floor_point(in, 40.0f + 3.0f * deg, 120.0f) + glm::vec3(0, 1.0f, 0);
    s.direction = glm::normalize(glm::vec3(0.2f, -1.0f, -0.3f));
    in.lights.push_back(s);
  }
  expect_identical(scene, in, "1", "border lights");
  expect_identical(scene, in, "4", "border lights, msaa=4");
}

// One quad filling a 64x32 view at distance 2, tile=16 (4x2 tiles). Lights: A (small, above the middle
// of tile 0), a directional one, a big one reaching every pixel, and one behind the camera.
TEST(TiledLighting, CountsAndListBytesInClosedForm) {
  const uint32_t W = 64, H = 32;
  const Scene scene = quad_scene({-10, -10, 0}, {10, -10, 0}, {10, 10, 0}, {-10, 10, 0});
  FrameInput in = look_at(scene, W, H, {0, 0, 2}, {0, 0, 0}, 0.1f, 100.0f);
  in.lights.clear();
  const float px_world = 2.0f * 2.0f * std::tan(glm::radians(30.0f)) / H;  // one pixel on the quad
  const glm::vec3 a_pos((8.0f - 32.0f) * px_world, (16.0f - 8.0f) * px_world, 0.15f);  // over pixel (8, 8)
  const float a_range = 0.3f;
  in.lights.push_back(point(a_pos, a_range, 0.05f));
  WorldLight sun;
  sun.light.type = LightType::Directional;
  sun.direction = {0, 0, -1};
  in.lights.push_back(sun);
  in.lights.push_back(point({0, 0, 1}, 50.0f, 1.0f));
  in.lights.push_back(point({0, 0, 7}, 1.0f, 1.0f));  // behind the camera (view depth -5), out of reach

  const uint64_t pixels = uint64_t(W) * H, tiles = 8;
  // A adds light where its range reaches the quad: pixel centres within sqrt(r^2 - h^2) of its foot.
  uint64_t a_useful = 0;
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      const glm::vec3 p((x + 0.5f - 32.0f) * px_world, (16.0f - (y + 0.5f)) * px_world, 0.0f);
      if (glm::length(p - a_pos) < a_range) ++a_useful;
    }
  ASSERT_GT(a_useful, 10u);
  ASSERT_LT(a_useful, 200u);

  const Frame all = render(scene, in, "forward", {{"lights", "all"}});
  const Frame fp = render(scene, in, "forward-plus", {{"tile", "16"}});
  EXPECT_EQ(diff(all, fp), "");
  const Counters ca = all.pass("forward").counters, cf = fp.pass("forward_plus").counters;
  ASSERT_EQ(cf.fragments_shaded, pixels);
  ASSERT_EQ(cf.lit_fragments, pixels);
  EXPECT_EQ(ca.lights_evaluated, 4 * pixels);
  // Tile 0 lists A, the sun and the big light; every other tile the sun and the big light.
  EXPECT_EQ(cf.lights_evaluated, 2 * pixels + 16 * 16);
  EXPECT_EQ(cf.lights_per_pixel_max, 3u);
  EXPECT_EQ(cf.lights_zero_contribution, 16 * 16 - a_useful);
  EXPECT_LT(double(cf.lights_evaluated) / cf.lit_fragments, double(ca.lights_evaluated) / ca.lit_fragments);
  const double fp_share = double(cf.lights_zero_contribution) / double(cf.lights_evaluated);
  const double all_share = double(ca.lights_zero_contribution) / double(ca.lights_evaluated);
  EXPECT_NEAR(fp_share, double(256 - a_useful) / double(2 * pixels + 256), 1e-12);
  EXPECT_LT(fp_share, all_share);
  // Light reads of the lit pass: 32-byte tile header per fragment, then per listed light 4 (index) + 16
  // (cull record) bytes, and 64 per light record read for the lights in range.
  const uint64_t in_range = 2 * pixels + a_useful;  // the sun and the big light reach every pixel
  EXPECT_EQ(cf.buffer_bytes_read, 32 * pixels + 20 * cf.lights_evaluated + 64 * in_range);

  // Bytes the list builders wrote: light_bounds 16 per light; light_culling a 32-byte header per tile and
  // 4 per index in the opaque and the blended list (the same lights here: the quad fills every tile).
  EXPECT_EQ(fp.pass("light_bounds").counters.buffer_bytes_written, 4u * 16);
  EXPECT_EQ(fp.pass("light_bounds").counters.buffer_bytes_read, 4u * 64);
  EXPECT_EQ(fp.pass("light_culling").counters.buffer_bytes_written, tiles * 32 + 4 * 2 * (3 + 2 * (tiles - 1)));
  EXPECT_EQ(fp.pass("light_culling").counters.buffer_bytes_read, tiles * 4 * 16);
  EXPECT_EQ(fp.pass("light_culling").counters.texel_fetches, pixels);
  EXPECT_EQ(fp.pass("light_culling").counters.workgroups, tiles);
  const Frame fp4 = render(scene, in, "forward-plus", {{"tile", "16"}, {"msaa", "4"}});
  EXPECT_EQ(fp4.pass("light_culling").counters.texel_fetches, 4 * pixels) << "min/max over every sample";

  // Clustered, one cluster: the cluster holds A, the sun and the big light; 8-byte header + 3 indices.
  const Frame c1 = render(scene, in, "clustered", {{"clusters", "1x1x1"}});
  EXPECT_EQ(diff(all, c1), "");
  EXPECT_EQ(c1.pass("clustered").counters.lights_evaluated, 3 * pixels);
  EXPECT_EQ(c1.pass("light_assignment").counters.buffer_bytes_written, 8u + 3 * 4);
  // Four columns of 16 pixels, one row, one slice reaching from the eye to the far plane. A lies in
  // column 0, but column 1's box (its frustum's bounding box, as wide at the far end as the column's
  // frustum there: view x in [-57.7, 0]) also holds it: the boxes' false positive, in columns 0 and 1.
  const Frame c4 = render(scene, in, "clustered", {{"clusters", "4x1x1"}});
  EXPECT_EQ(diff(all, c4), "");
  EXPECT_EQ(c4.pass("clustered").counters.lights_evaluated, 2 * pixels + 2 * 16 * H);
  EXPECT_EQ(c4.pass("light_assignment").counters.buffer_bytes_written, 4u * 8 + 4 * (3 + 3 + 2 + 2));
  // A capacity of 2 overflows tile 0, which then reads all four lights: still identical.
  const Frame cap = render(scene, in, "forward-plus", {{"tile", "16"}, {"list_capacity", "2"}});
  EXPECT_EQ(diff(all, cap), "");
  EXPECT_EQ(cap.pass("forward_plus").counters.lights_evaluated, 2 * pixels + 2 * 16 * 16);
}

// Two coplanar quads (the same geometry, a red and then a green material) filling the view: every
// sample is a depth tie. The LESS pass of forward and clustered keeps the first drawn (red); forward-plus's
// pre-pass + EQUAL shading lets both pass and the last drawn (green) wins, as on a GPU.
TEST(TiledLighting, CoplanarDuplicatesLastDrawnWinsAfterEqualPrePass) {
  const uint32_t W = 64, H = 32;
  Scene scene = quad_scene({-10, -10, 0}, {10, -10, 0}, {10, 10, 0}, {-10, 10, 0});
  scene.materials[0].base_color_factor = glm::vec4(1, 0, 0, 1);
  Material green = scene.materials[0];
  green.base_color_factor = glm::vec4(0, 1, 0, 1);
  scene.materials.push_back(green);
  Mesh second = scene.meshes[0];
  second.name = "quad2";
  second.primitives[0].material = 1;
  scene.meshes.push_back(second);
  Node node = scene.nodes[0];
  node.name = "quad2";
  node.mesh = 1;
  scene.nodes.push_back(node);
  scene.roots = {0, 1};
  FrameInput in = look_at(scene, W, H, {0, 0, 2}, {0, 0, 0}, 0.1f, 100.0f);
  in.lights.clear();
  in.lights.push_back(point({0, 0, 1}, 50.0f, 1.0f));
  for (const char* msaa : {"1", "4"}) {
    size_t tied_samples = 0;
    const std::vector<bool> ties = depth_tie_pixels(scene, in, uint32_t(std::stoul(msaa)), &tied_samples);
    EXPECT_EQ(size_t(std::count(ties.begin(), ties.end(), true)), size_t(W) * H) << "msaa=" << msaa;
    EXPECT_EQ(tied_samples, size_t(W) * H * std::stoul(msaa)) << "msaa=" << msaa;
    const Frame oracle = render(scene, in, "forward", {{"lights", "all"}, {"msaa", msaa}});
    const Frame fp = render(scene, in, "forward-plus", {{"msaa", msaa}});
    const Frame cl = render(scene, in, "clustered", {{"msaa", msaa}});
    EXPECT_EQ(diff(oracle, cl), "") << "msaa=" << msaa;
    EXPECT_EQ(count_differing(oracle, fp), size_t(W) * H) << "msaa=" << msaa;
    EXPECT_EQ(diff(oracle, fp, &ties), "") << "msaa=" << msaa;
    // Which one won: exactly the red quad alone (first drawn) in the oracle, the green one alone (last
    // drawn) in forward-plus.
    for (int only : {0, 1}) {
      Scene one = scene;
      one.roots = {only};
      const FrameInput in1 = look_at(one, W, H, {0, 0, 2}, {0, 0, 0}, 0.1f, 100.0f);
      FrameInput in_one = in;
      in_one.scene = in1.scene;
      const Frame alone = render(one, in_one, "forward", {{"lights", "all"}, {"msaa", msaa}});
      EXPECT_EQ(diff(only == 0 ? oracle : fp, alone), "") << "msaa=" << msaa << ", quad " << only << " alone";
    }
  }
}

TEST(TiledLighting, OptionsAreValidated) {
  auto fp = make_workload("forward-plus");
  EXPECT_THROW(fp->configure(resolve_options(*fp, {{"tile", "3"}})), InputError);
  EXPECT_THROW(fp->configure(resolve_options(*fp, {{"msaa", "3"}})), InputError);
  auto cl = make_workload("clustered");
  EXPECT_THROW(cl->configure(resolve_options(*cl, {{"clusters", "16x9"}})), InputError);
  EXPECT_THROW(cl->configure(resolve_options(*cl, {{"clusters", "16x9x65"}})), InputError);
  EXPECT_NO_THROW(cl->configure(resolve_options(*cl, {{"clusters", "8x4x16"}, {"near_slice", "2.5"}})));
  auto fw = make_workload("forward");
  EXPECT_THROW(fw->configure(resolve_options(*fw, {{"lights", "some"}})), InputError);
}

namespace {

// Collects, in the light_culling pass, every texel address its sinks receive (sink index -> addresses).
class CullingReads final : public PipelineObserver {
 public:
  struct Sink final : TexelSink {
    std::vector<uint64_t> addresses;
    uint32_t texel_bytes = 0;
    void on_texels(const uint64_t* a, uint32_t n, uint32_t bytes) override {
      addresses.insert(addresses.end(), a, a + n);
      texel_bytes = bytes;
    }
  };
  std::map<uint32_t, std::unique_ptr<Sink>> sinks;
  void begin_pass(const RenderPassDesc& d) override { culling_ = d.name == "light_culling"; }
  TexelSink* texel_sink(uint32_t i) override {
    if (!culling_) return nullptr;
    std::lock_guard<std::mutex> lock(mutex_);
    auto& s = sinks[i];
    if (!s) s = std::make_unique<Sink>();
    return s.get();
  }

 private:
  bool culling_ = false;
  std::mutex mutex_;
};

}  // namespace

TEST(TiledLighting, CullingReportsEveryDepthTexelOnce) {
  // The culling shader reads its tile's depth samples straight from storage; every one is reported with
  // its address (the texture models cost them), exactly once, and the lists do not change.
  const uint32_t W = 72, H = 40;  // partial tiles at the right and bottom edges
  const Scene scene = quad_scene({-10, -10, 0}, {10, -10, 0}, {10, 10, 0}, {-10, 10, 0});
  const FrameInput in = look_at(scene, W, H, {0, 0, 2}, {0, 0, 0}, 0.1f, 100.0f);
  for (const char* msaa : {"1", "4"}) {
    Device dev;
    CullingReads reads;
    dev.set_observer(&reads);
    auto w = make_workload("forward-plus");
    w->configure(resolve_options(*w, {{"msaa", msaa}, {"tile", "16"}}));
    FrameRenderer renderer(*w, make_effects(""));
    renderer.prepare(dev, scene);
    renderer.render(dev, in);
    const uint64_t samples = uint64_t(std::stoi(msaa)), texels = uint64_t(W) * H * samples;
    std::vector<uint64_t> all;
    for (const auto& [i, s] : reads.sinks) {
      all.insert(all.end(), s->addresses.begin(), s->addresses.end());
      if (!s->addresses.empty()) {
        EXPECT_EQ(s->texel_bytes, 4u) << "D32F";
      }
    }
    EXPECT_EQ(reads.sinks.size(), 1u) << "15 workgroups: one chunk";
    ASSERT_EQ(all.size(), texels) << "msaa=" << msaa;
    std::sort(all.begin(), all.end());
    EXPECT_EQ(std::adjacent_find(all.begin(), all.end()), all.end()) << "each texel once";
    EXPECT_EQ(all.back() - all.front(), (texels - 1) * 4) << "one depth surface, every texel of it";
    for (const PassRecord& p : dev.passes())
      if (p.name == "light_culling") {
        EXPECT_EQ(p.counters.texel_fetches, texels);
      }
  }
}
