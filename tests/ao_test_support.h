// Helpers for the ambient-occlusion tests: scenes built from quads, a look-at frame, and a run of a
// lighting workload with one AO effect that returns the effect's `ao`, the pixels with geometry, and
// (when asked) the ray-traced reference with its error.
#pragma once
#include <gtest/gtest.h>

#include <map>
#include <string>
#include <vector>

#include "sim/device.h"
#include "sim/scene.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"

namespace tessera::test {

// A scene of double-sided, default-material quads (corners counter-clockwise seen from the front).
struct Quad {
  glm::vec3 a, b, c, d;
};
inline Scene quads_scene(const std::vector<Quad>& quads) {
  Scene s;
  s.name = "quads";
  s.source = "test";
  Material m;
  m.double_sided = true;
  m.metallic_factor = 0.0f;
  m.roughness_factor = 0.5f;
  s.materials.push_back(m);
  for (size_t i = 0; i < quads.size(); ++i) {
    const Quad& q = quads[i];
    Primitive p;
    p.positions = {q.a, q.b, q.c, q.d};
    const glm::vec3 n = glm::normalize(glm::cross(q.b - q.a, q.d - q.a));
    p.normals = {n, n, n, n};
    p.uv0 = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    p.indices = {0, 1, 2, 0, 2, 3};
    p.material = 0;
    p.bounds_min = glm::min(glm::min(q.a, q.b), glm::min(q.c, q.d));
    p.bounds_max = glm::max(glm::max(q.a, q.b), glm::max(q.c, q.d));
    Mesh mesh;
    mesh.name = "quad" + std::to_string(i);
    mesh.primitives.push_back(p);
    s.meshes.push_back(mesh);
    Node node;
    node.name = mesh.name;
    node.mesh = int(i);
    s.nodes.push_back(node);
    s.roots.push_back(int(i));
  }
  return s;
}

// The floor y = 0, `half` metres each way around the origin, facing up.
inline Quad floor_quad(float half) {
  return {{-half, 0, half}, {half, 0, half}, {half, 0, -half}, {-half, 0, -half}};
}
// The wall x = x0 from y = 0 to `height`, z in [-half, half], facing -x.
inline Quad wall_quad(float x0, float height, float half) {
  return {{x0, 0, -half}, {x0, 0, half}, {x0, height, half}, {x0, height, -half}};
}

inline FrameInput look_at_frame(const Scene& scene, uint32_t w, uint32_t h, glm::vec3 eye, glm::vec3 target,
                                float znear = 0.05f, float zfar = 200.0f, float fovy_deg = 60.0f) {
  ViewRequest v;
  v.width = w;
  v.height = h;
  v.eye = eye;
  v.target = target;
  v.up = glm::vec3(0, 1, 0);
  v.fovy_deg = fovy_deg;
  v.znear = znear;
  v.zfar = zfar;
  return make_frame_input(scene, scene.evaluate(0.0f), v, 0, 0.0f);
}

struct AoRun {
  uint32_t width = 0, height = 0;
  std::vector<float> ao;         // the effect's published `ao`
  std::vector<uint8_t> mask;     // pixels with geometry
  std::vector<float> reference;  // with spp > 0
  nlohmann::json error;          // error_vs_reference, with spp > 0
  std::vector<PassRecord> passes;
  std::vector<std::string> order;  // frame nodes in order
};

// Renders one frame of `workload` with `effects` ("ssao", ...) and returns the published `ao`. `sets`
// as --set takes them (plain keys for the workload, "EFFECT.KEY" for effects).
inline AoRun run_ao(const Scene& scene, const FrameInput& in, const std::string& workload, const std::string& effects,
                    const std::map<std::string, std::string>& sets = {}, uint32_t spp = 0) {
  Device dev;
  auto w = make_workload(workload);
  auto fx = make_effects(effects);
  const FrameOptions o = resolve_frame_options(*w, fx, sets);
  w->configure(o.workload);
  for (auto& e : fx) e->configure(o.effects.at(e->name()));
  // Captures the published ao at the end of the pass that writes it last (the graph releases it after).
  struct Grab final : PipelineObserver {
    Device* dev = nullptr;
    AoRun* run = nullptr;
    void end_pass(const PassRecord& p) override {
      auto take = [&](ResourceId id) {
        const Texture& t = dev->texture(id);
        if (t.desc().name != "ao") return;
        run->ao.resize(size_t(t.width()) * t.height());
        for (uint32_t y = 0; y < t.height(); ++y)
          for (uint32_t x = 0; x < t.width(); ++x) run->ao[size_t(y) * t.width() + x] = t.load(0, 0, x, y).r;
      };
      for (ResourceId id : p.storage_textures) take(id);
      for (const AttachmentDesc& a : p.attachments) take(a.texture);
      for (const AttachmentDesc& a : p.attachments)
        if (a.name == "depth" && run->mask.empty()) {
          const Texture& t = dev->texture(a.texture);
          run->mask.resize(size_t(t.width()) * t.height());
          for (uint32_t y = 0; y < t.height(); ++y)
            for (uint32_t x = 0; x < t.width(); ++x) {
              const float d = t.load_depth(x, y, 0);
              run->mask[size_t(y) * t.width() + x] = d > 0.0f && d < 1.0f;
            }
        }
    }
  } grab;
  AoRun run;
  run.width = in.width;
  run.height = in.height;
  grab.dev = &dev;
  grab.run = &run;
  dev.set_observer(&grab);
  FrameRenderer renderer(*w, std::move(fx));
  renderer.prepare(dev, scene);
  FrameOutput out = renderer.render(dev, in, spp);
  dev.set_observer(nullptr);
  run.passes = dev.passes();
  run.order = renderer.order();
  for (const EffectReference& r : out.references) {
    run.reference = r.image;
    run.error = r.error;
  }
  return run;
}

// Mean of `v` over the pixels where mask is set (and, when `rows`, only in rows [y0, y1)).
inline double masked_mean(const AoRun& r, const std::vector<float>& v, uint32_t y0 = 0, uint32_t y1 = ~0u) {
  double s = 0.0;
  size_t n = 0;
  for (uint32_t y = y0; y < std::min(y1, r.height); ++y)
    for (uint32_t x = 0; x < r.width; ++x) {
      const size_t i = size_t(y) * r.width + x;
      if (!r.mask[i]) continue;
      s += v[i];
      ++n;
    }
  return n ? s / double(n) : 0.0;
}

}  // namespace tessera::test
