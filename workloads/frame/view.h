// The per-view uniform block: the camera of a view as every draw and dispatch of the frame reads it
// (bound as Bindings::view), so no pass copies view data into its own uniforms. Depth conventions:
// standard (depth 0 at the near plane, 1 at the far plane, LESS, cleared to 1) or reversed-Z (1 at the
// near plane, 0 at the far plane, GREATER, cleared to 0; Reed 2015).
#pragma once
#include <cstdint>
#include <glm/glm.hpp>

#include "sim/pipeline.h"

namespace tessera {

struct ViewUniforms {
  glm::mat4 view{1.0f}, proj{1.0f}, view_proj{1.0f};
  glm::mat4 inv_view{1.0f}, inv_proj{1.0f}, inv_view_proj{1.0f};
  glm::mat4 prev_view_proj{1.0f};  // the previous frame's (this frame's on the first frame)
  glm::vec4 camera_pos{0.0f};      // world, w = 1
  glm::vec4 viewport{0.0f};        // width_px, height_px, 1 / width_px, 1 / height_px
  glm::vec2 jitter_px{0.0f};       // sub-pixel offset of this frame's projection (0: none)
  float znear = 0.1f, zfar = 1000.0f;
  uint32_t reversed_z = 0;         // 1: reversed-Z convention
  uint32_t frame_index = 0;
  float time_s = 0.0f;
  float tan_half_fovy = 1.0f;      // projection scale: a view-space length L at distance z spans L / (z tan) * H/2 px
};
static_assert(sizeof(ViewUniforms) <= kViewBlockBytes, "the view block fits its buffer");

// The standard projection (glm::perspectiveRH_ZO) or its reversed-Z form: depth = 1 at near, 0 at far.
// Reversed entries are computed directly (n / (f - n), f n / (f - n)), not as 1 - depth, so fp32 depth
// keeps its precision far away.
glm::mat4 make_projection(float fovy_rad, float aspect, float znear, float zfar, bool reversed_z);

struct FrameInput;
class Device;
// The view block of a frame's camera (in.proj already in the frame's convention); prev_view_proj = this
// frame's view_proj (the frame renderer sets the previous one).
ViewUniforms make_view_uniforms(const FrameInput& in, bool reversed_z);
// Writes a view block into `buffer` (kViewBlockBytes; made when kNoResource) and returns it.
ResourceId upload_view_block(Device& dev, const ViewUniforms& v, ResourceId buffer = kNoResource);

inline const ViewUniforms& view_uniforms(const ShaderResources& res) { return res.view_block<ViewUniforms>(); }

// Depth clear value and the compare that keeps nearer surfaces under a convention.
inline float far_depth(bool reversed_z) { return reversed_z ? 0.0f : 1.0f; }
inline CompareOp nearer(bool reversed_z) { return reversed_z ? CompareOp::Greater : CompareOp::Less; }
inline CompareOp farther(bool reversed_z) { return reversed_z ? CompareOp::Less : CompareOp::Greater; }
// A depth-buffer value that holds no geometry (the clear value).
inline bool is_background(const ViewUniforms& v, float depth) { return v.reversed_z ? !(depth > 0.0f) : !(depth < 1.0f); }

// View-space position of the point at window position (x_px, y_px) (pixel centres at +0.5) and window
// depth `depth`, through the inverse projection.
inline glm::vec3 view_position(const ViewUniforms& v, float x_px, float y_px, float depth) {
  const glm::vec4 ndc(x_px * v.viewport.z * 2.0f - 1.0f, 1.0f - y_px * v.viewport.w * 2.0f, depth, 1.0f);
  const glm::vec4 p = v.inv_proj * ndc;
  return glm::vec3(p) / p.w;
}
// Distance along the view axis (positive in front of the camera) of a window depth, in closed form from
// the projection's depth terms (exact for both conventions).
inline float view_distance(const ViewUniforms& v, float depth) {
  // depth = (A z + B) / -z with z = view-space z: z = -B / (depth + A).
  const float A = v.proj[2][2], B = v.proj[3][2];
  return B / (depth + A);
}

}  // namespace tessera
