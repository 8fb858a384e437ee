// Screen-space ray tracing shared by ssr and ssgi (and their tests): a view-space ray projected to a
// straight line in screen space, then marched against the depth buffer by one of two tracers.
//
// A ray is a line in (x_px, y_px, key) where key is the window depth, negated under reversed-Z so it
// grows with distance in both conventions. A perspective projection maps lines to lines and window
// depth (z/w) is affine in screen space, so interpolating it linearly along the screen-space line is
// the perspective-correct interpolation McGuire and Mara get from interpolating Q/w and 1/w.
//
//  - linear: McGuire and Mara, "Efficient GPU Screen-Space Ray Tracing", JCGT 3(4) 2014: the ray is
//    clipped to the near plane, then stepped one pixel (`stride`) along its major axis; a step hits when
//    the ray's depth range over the step reaches behind the depth buffer's surface and its front is
//    within `thickness` of it (otherwise the ray passes behind the surface and goes on).
//  Both accept a hit only once the ray has been seen in front of the depth buffer (a sample, or a whole
//  cell, in front of the ray's depth): a ray that starts behind the depth buffer's samples of its own
//  surface (a surface sloping in depth faster than the origin's offset, sampled at pixel centres) goes
//  on until it emerges instead of hitting itself. The price: a hit in the very first pixels of a crease.
//  - hiz: hierarchical traversal of the min/max depth pyramid (Uludag, GPU Pro 5; the FidelityFX SSSR
//    form): in a cell of level L the ray either reaches the cell's nearest depth before leaving it
//    (descend; at level 0 that is a hit) or leaves it (step a little past the boundary, ascend). A
//    level-0 hit more than `thickness` behind the surface is not a hit: the ray goes on pixel by pixel
//    while behind it, as the linear tracer does, so the two find the same hits.
// Steps are depth samples compared (one per pixel for linear, one per pyramid texel for hiz).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <glm/glm.hpp>
#include <limits>

#include "workloads/frame/view.h"

namespace tessera {

struct ScreenRay {
  glm::vec3 o{0.0f};  // x_px, y_px, key at t = 0
  glm::vec3 d{0.0f};  // per unit of t; the major axis moves 1 px per unit
  float t_end = 0.0f; // t of the ray's end (its length, clipped to just before the near plane)
  bool valid = false; // false when the ray moves less than a thousandth of a pixel across the screen
};

inline float depth_key(const ViewUniforms& v, float depth) { return v.reversed_z ? -depth : depth; }
inline float key_depth(const ViewUniforms& v, float key) { return v.reversed_z ? -key : key; }

// Window position (x_px, y_px, depth) of a view-space point in front of the camera.
inline glm::vec3 window_of(const ViewUniforms& v, glm::vec3 p) {
  const glm::vec4 c = v.proj * glm::vec4(p, 1.0f);
  const glm::vec3 ndc = glm::vec3(c) / c.w;
  return {(ndc.x * 0.5f + 0.5f) * v.viewport.x, (0.5f - ndc.y * 0.5f) * v.viewport.y, ndc.z};
}

// The screen-space line of the view-space ray p + s dir, s in [0, max_distance_m], clipped to just
// before the near plane (McGuire and Mara's clip: a ray towards the camera would otherwise project
// through infinity).
inline ScreenRay make_screen_ray(const ViewUniforms& v, glm::vec3 p, glm::vec3 dir, float max_distance_m) {
  ScreenRay r;
  float len = max_distance_m;
  const float near_z = -v.znear * 1.001f;
  if (p.z + dir.z * len > near_z) len = dir.z > 0.0f ? (near_z - p.z) / dir.z : len;
  if (!(len > 0.0f)) return r;
  const glm::vec3 a = window_of(v, p), b = window_of(v, p + dir * len);
  const glm::vec3 ka(a.x, a.y, depth_key(v, a.z)), kb(b.x, b.y, depth_key(v, b.z));
  const glm::vec3 delta = kb - ka;
  const float major = std::max(std::abs(delta.x), std::abs(delta.y));
  if (!(major > 1e-3f)) return r;
  r.o = ka;
  r.d = delta / major;
  r.t_end = major;
  r.valid = true;
  return r;
}

struct TraceParams {
  uint32_t width = 0, height = 0;  // level 0 (the depth buffer)
  uint32_t levels = 1;             // pyramid levels (hiz)
  uint32_t max_steps = 256;
  float thickness_m = 0.2f;
  uint32_t stride = 1;             // linear: pixels per step along the major axis
};

struct TraceHit {
  bool hit = false;
  glm::ivec2 pixel{0};   // the depth-buffer pixel hit (level 0)
  float t = 0.0f;        // along the screen ray
  uint32_t steps = 0;    // depth samples compared
};

// Whether the ray at key `k_ray` (its front over the sample) is within thickness of the surface at
// window depth `depth_scene`: both converted to view distance.
inline bool within_thickness(const ViewUniforms& v, float k_ray, float depth_scene, float thickness_m) {
  return view_distance(v, key_depth(v, k_ray)) - view_distance(v, depth_scene) <= thickness_m;
}

// Linear tracer. depth(x, y) returns the window depth at level-0 pixel (x, y).
template <class DepthFetch>
TraceHit trace_linear(const ViewUniforms& v, const ScreenRay& r, const TraceParams& p, DepthFetch&& depth) {
  TraceHit h;
  if (!r.valid) return h;
  const float stride = float(std::max(1u, p.stride));
  float k_prev = r.o.z + r.d.z * 0.5f * stride;  // the ray's key where the previous step ended
  bool emerged = false;  // the ray has been seen in front of the depth buffer
  for (float t = stride; h.steps < p.max_steps; t += stride) {
    if (t - 0.5f * stride > r.t_end) break;
    const glm::vec3 q = r.o + r.d * t;
    if (q.x < 0.0f || q.y < 0.0f || q.x >= float(p.width) || q.y >= float(p.height)) break;
    const float k_next = r.o.z + r.d.z * std::min(t + 0.5f * stride, r.t_end);
    const float k_lo = std::min(k_prev, k_next), k_hi = std::max(k_prev, k_next);
    k_prev = k_next;
    const int x = int(q.x), y = int(q.y);
    const float ds = depth(x, y);
    ++h.steps;
    if (is_background(v, ds)) {
      emerged = true;
      continue;
    }
    const float ks = depth_key(v, ds);
    if (k_hi < ks) emerged = true;
    // The step's depth range reaches behind the surface and its front is within thickness of it.
    if (emerged && k_hi >= ks && within_thickness(v, k_lo, ds, p.thickness_m)) {
      h.hit = true;
      h.pixel = {x, y};
      h.t = t;
      return h;
    }
  }
  return h;
}

// Hi-Z tracer. nearest(level, x, y) returns the nearest window depth of pyramid texel (x, y) of `level`
// (min for standard depth, max for reversed-Z). Level l is max(1, W >> l) x max(1, H >> l); its last
// column and row cover the rest of the image (the pyramid carries odd sizes' extra row and column).
template <class HizFetch>
TraceHit trace_hiz(const ViewUniforms& v, const ScreenRay& r, const TraceParams& p, HizFetch&& nearest) {
  TraceHit h;
  if (!r.valid) return h;
  constexpr float kPast = 1.0f / 256.0f;  // past a cell boundary, in pixels along the major axis
  const int top = int(std::max(1u, p.levels)) - 1;
  auto exit_t = [&](float t, int level, glm::ivec2& cell) {
    const glm::vec3 q = r.o + r.d * t;
    const int lw = std::max(1, int(p.width) >> level), lh = std::max(1, int(p.height) >> level);
    const int s = 1 << level;
    cell = glm::clamp(glm::ivec2(int(std::floor(q.x)) >> level, int(std::floor(q.y)) >> level), glm::ivec2(0),
                      glm::ivec2(lw - 1, lh - 1));
    const float x0 = float(cell.x * s), x1 = cell.x == lw - 1 ? float(p.width) : float((cell.x + 1) * s);
    const float y0 = float(cell.y * s), y1 = cell.y == lh - 1 ? float(p.height) : float((cell.y + 1) * s);
    const float inf = std::numeric_limits<float>::infinity();
    const float tx = r.d.x > 0.0f ? (x1 - r.o.x) / r.d.x : r.d.x < 0.0f ? (x0 - r.o.x) / r.d.x : inf;
    const float ty = r.d.y > 0.0f ? (y1 - r.o.y) / r.d.y : r.d.y < 0.0f ? (y0 - r.o.y) / r.d.y : inf;
    return std::min(tx, ty);
  };
  glm::ivec2 cell;
  // Leave the origin's own pixel first.
  float t = exit_t(0.0f, 0, cell) + kPast;
  int level = 0;
  bool emerged = false;  // the ray has left a cell in front of everything in it
  while (h.steps < p.max_steps) {
    if (t > r.t_end) break;
    const glm::vec3 q = r.o + r.d * t;
    if (q.x < 0.0f || q.y < 0.0f || q.x >= float(p.width) || q.y >= float(p.height)) break;
    const float t_exit = exit_t(t, level, cell);
    const float dn = nearest(level, cell.x, cell.y);
    ++h.steps;
    const float kn = depth_key(v, dn);
    const float k_now = r.o.z + r.d.z * t;
    float t_surface = t;
    bool reaches = k_now >= kn;
    if (!reaches && r.d.z > 0.0f) {
      const float tz = (kn - r.o.z) / r.d.z;
      if (tz < t_exit) reaches = true, t_surface = std::max(t, tz);
    }
    if (reaches && !is_background(v, dn)) {
      if (level > 0) {
        t = t_surface;
        --level;
        continue;
      }
      if (emerged && within_thickness(v, r.o.z + r.d.z * t_surface, dn, p.thickness_m)) {
        h.hit = true;
        h.pixel = cell;
        h.t = t_surface;
        return h;
      }
      // Behind a surface thinner than the ray's depth (or not yet out of the origin's own surface):
      // go on pixel by pixel while behind it.
      t = t_exit + kPast;
      continue;
    }
    emerged = true;
    t = t_exit + kPast;
    level = std::min(level + 1, top);
  }
  return h;
}

}  // namespace tessera
