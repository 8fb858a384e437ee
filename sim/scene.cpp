// Scene evaluation: node transforms, animation sampling, world-space draws, lights and cameras.
#include "sim/scene.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>
#include <limits>

#include "sim/common.h"

namespace tessera {

glm::mat4 Node::local() const {
  if (has_matrix) return matrix;
  // glTF: local = T * R * S.
  return glm::translate(glm::mat4(1.0f), translation) * glm::mat4_cast(rotation) *
         glm::scale(glm::mat4(1.0f), scale);
}

float Animation::duration_s() const {
  float d = 0.0f;
  for (const AnimChannel& c : channels)
    if (!c.times.empty()) d = std::max(d, c.times.back());
  return d;
}

namespace {

glm::quat to_quat(const glm::vec4& xyzw) { return glm::quat(xyzw.w, xyzw.x, xyzw.y, xyzw.z); }

// Keyframe value k; CUBICSPLINE stores (in-tangent, value, out-tangent) per keyframe.
glm::vec4 key_value(const AnimChannel& c, size_t k) {
  return c.interp == AnimInterp::CubicSpline ? c.values[3 * k + 1] : c.values[k];
}

// Samples one channel at local time t_s (already wrapped into the animation's period). Rotations are
// returned as normalised xyzw quaternions.
glm::vec4 sample_channel(const AnimChannel& c, float t_s) {
  const size_t n = c.times.size();
  glm::vec4 v;
  if (n == 1 || t_s <= c.times.front()) {
    v = key_value(c, 0);
  } else if (t_s >= c.times.back()) {
    v = key_value(c, n - 1);
  } else {
    // First keyframe strictly after t; the segment is [k, k + 1].
    const size_t k1 = size_t(std::upper_bound(c.times.begin(), c.times.end(), t_s) - c.times.begin());
    const size_t k = k1 - 1;
    const float t0 = c.times[k], t1 = c.times[k1];
    const float dt = t1 - t0;
    const float u = dt > 0.0f ? (t_s - t0) / dt : 0.0f;
    switch (c.interp) {
      case AnimInterp::Step:
        v = c.values[k];
        break;
      case AnimInterp::Linear:
        if (c.path == AnimPath::Rotation) {
          // glm::slerp takes the shorter arc, as glTF requires.
          const glm::quat q = glm::slerp(to_quat(c.values[k]), to_quat(c.values[k1]), u);
          v = glm::vec4(q.x, q.y, q.z, q.w);
        } else {
          v = glm::mix(c.values[k], c.values[k1], u);
        }
        break;
      case AnimInterp::CubicSpline: {
        // Hermite spline with tangents scaled by the segment length (glTF 2.0 Appendix C).
        const glm::vec4 p0 = c.values[3 * k + 1], b0 = c.values[3 * k + 2];
        const glm::vec4 a1 = c.values[3 * k1], p1 = c.values[3 * k1 + 1];
        const float u2 = u * u, u3 = u2 * u;
        v = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * dt * b0 + (-2 * u3 + 3 * u2) * p1 +
            (u3 - u2) * dt * a1;
        break;
      }
    }
  }
  if (c.path == AnimPath::Rotation) {
    const float len = glm::length(v);
    v = len > 0.0f ? v / len : glm::vec4(0, 0, 0, 1);
  }
  return v;
}

// Wraps t into [0, period) so each animation loops on its own duration.
float wrap_time(float t_s, float period_s) {
  if (!(period_s > 0.0f)) return 0.0f;
  float r = std::fmod(t_s, period_s);
  if (r < 0.0f) r += period_s;
  return r;
}

void transform_bounds(const glm::mat4& m, const glm::vec3& lo, const glm::vec3& hi, glm::vec3& out_lo,
                      glm::vec3& out_hi) {
  out_lo = glm::vec3(std::numeric_limits<float>::max());
  out_hi = glm::vec3(std::numeric_limits<float>::lowest());
  for (int i = 0; i < 8; ++i) {
    const glm::vec3 corner((i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z);
    const glm::vec3 w = glm::vec3(m * glm::vec4(corner, 1.0f));
    out_lo = glm::min(out_lo, w);
    out_hi = glm::max(out_hi, w);
  }
}

}  // namespace

SceneInstant Scene::evaluate(float time_s) const {
  // Local matrices at this instant: static ones from the nodes, animated ones from sampled TRS.
  std::vector<glm::mat4> local(nodes.size());
  for (size_t i = 0; i < nodes.size(); ++i) local[i] = nodes[i].local();

  struct Trs {
    glm::vec3 t, s;
    glm::quat r;
  };
  std::vector<int> trs_slot(nodes.size(), -1);
  std::vector<Trs> trs;
  std::vector<int> animated;
  for (const Animation& a : animations) {
    const float t_local = wrap_time(time_s, a.duration_s());
    for (const AnimChannel& c : a.channels) {
      if (c.node < 0 || size_t(c.node) >= nodes.size() || c.times.empty()) continue;
      const size_t need = c.interp == AnimInterp::CubicSpline ? 3 * c.times.size() : c.times.size();
      TESSERA_CHECK(c.values.size() == need, "animation channel values match its keyframes");
      int& slot = trs_slot[size_t(c.node)];
      if (slot < 0) {
        const Node& n = nodes[size_t(c.node)];
        slot = int(trs.size());
        trs.push_back({n.translation, n.scale, n.rotation});
        animated.push_back(c.node);
      }
      const glm::vec4 v = sample_channel(c, t_local);
      Trs& x = trs[size_t(slot)];
      switch (c.path) {
        case AnimPath::Translation: x.t = glm::vec3(v); break;
        case AnimPath::Rotation: x.r = to_quat(v); break;
        case AnimPath::Scale: x.s = glm::vec3(v); break;
      }
    }
  }
  // Animated nodes are TRS nodes by glTF rule (the loader rejects animated matrices).
  for (int n : animated) {
    const Trs& x = trs[size_t(trs_slot[size_t(n)])];
    local[size_t(n)] = glm::translate(glm::mat4(1.0f), x.t) * glm::mat4_cast(x.r) *
                       glm::scale(glm::mat4(1.0f), x.s);
  }

  SceneInstant out;
  out.bounds_min = glm::vec3(std::numeric_limits<float>::max());
  out.bounds_max = glm::vec3(std::numeric_limits<float>::lowest());
  std::vector<uint8_t> seen(nodes.size(), 0);

  auto emit_draw = [&](int mesh_index, int prim_index, int node_index, const glm::mat4& world) {
    const Primitive& p = meshes[size_t(mesh_index)].primitives[size_t(prim_index)];
    DrawItem d;
    d.mesh = mesh_index;
    d.primitive = prim_index;
    d.node = node_index;
    d.world = world;
    transform_bounds(world, p.bounds_min, p.bounds_max, d.world_min, d.world_max);
    out.bounds_min = glm::min(out.bounds_min, d.world_min);
    out.bounds_max = glm::max(out.bounds_max, d.world_max);
    out.draws.push_back(d);
  };

  // Depth first, pre-order: a node's own content, then its children in glTF order.
  auto visit = [&](auto&& self, int ni, const glm::mat4& parent_world) -> void {
    TESSERA_CHECK(ni >= 0 && size_t(ni) < nodes.size(), "node index in range");
    TESSERA_CHECK(!seen[size_t(ni)], "node graph is a forest");
    seen[size_t(ni)] = 1;
    const Node& n = nodes[size_t(ni)];
    const glm::mat4 world = parent_world * local[size_t(ni)];
    if (n.mesh >= 0) {
      TESSERA_CHECK(size_t(n.mesh) < meshes.size(), "mesh index in range");
      const int prims = int(meshes[size_t(n.mesh)].primitives.size());
      // Primitive-major, instance-minor: what one instanced draw per primitive produces on a GPU.
      for (int p = 0; p < prims; ++p) {
        if (n.instances.empty()) {
          emit_draw(n.mesh, p, ni, world);
        } else {
          for (const glm::mat4& inst : n.instances) emit_draw(n.mesh, p, ni, world * inst);
        }
      }
    }
    if (n.light >= 0) {
      TESSERA_CHECK(size_t(n.light) < lights.size(), "light index in range");
      WorldLight wl;
      wl.light = lights[size_t(n.light)];
      wl.position = glm::vec3(world[3]);
      const glm::vec3 dir = glm::mat3(world) * glm::vec3(0.0f, 0.0f, -1.0f);
      const float len = glm::length(dir);
      wl.direction = len > 0.0f ? dir / len : glm::vec3(0.0f, 0.0f, -1.0f);
      out.lights.push_back(wl);
    }
    if (n.camera >= 0) {
      TESSERA_CHECK(size_t(n.camera) < cameras.size(), "camera index in range");
      out.cameras.push_back({cameras[size_t(n.camera)], world});
    }
    for (int c : n.children) self(self, c, world);
  };
  for (int r : roots) visit(visit, r, glm::mat4(1.0f));

  if (out.draws.empty()) out.bounds_min = out.bounds_max = glm::vec3(0.0f);
  return out;
}

size_t Scene::triangle_count() const {
  // Animations move nodes but never change what is drawn, so this needs no transforms.
  size_t total = 0;
  std::vector<int> stack(roots.rbegin(), roots.rend());
  size_t visited = 0;
  while (!stack.empty()) {
    const int ni = stack.back();
    stack.pop_back();
    TESSERA_CHECK(ni >= 0 && size_t(ni) < nodes.size() && ++visited <= nodes.size(), "node graph is a forest");
    const Node& n = nodes[size_t(ni)];
    if (n.mesh >= 0) {
      TESSERA_CHECK(size_t(n.mesh) < meshes.size(), "mesh index in range");
      size_t tris = 0;
      for (const Primitive& p : meshes[size_t(n.mesh)].primitives) tris += p.index_count() / 3;
      total += tris * std::max<size_t>(1, n.instances.size());
    }
    for (int c : n.children) stack.push_back(c);
  }
  return total;
}

}  // namespace tessera
