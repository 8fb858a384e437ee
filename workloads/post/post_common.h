// What the post-processing effects (bloom, auto-exposure, tonemap, grade, dof, motion-blur) share: the
// tone-map operators as plain functions (the shaders and the tests call the same code), the sanitising
// pass that starts the chain, compute-dispatch helpers and the `exposure` buffer's layout.
#pragma once
#include <cstdint>
#include <cstring>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "sim/format.h"
#include "sim/pipeline.h"
#include "workloads/frame/feature.h"

namespace tessera {

// ---- Tone-map operators (techniques.md, "Tone mapping"): linear HDR in, display-referred linear out.
enum class ToneOperator : uint32_t { AcesHill = 0, Reinhard, ReinhardExtended, AcesNarkowicz, Uncharted2, Agx, PbrNeutral };
// Names as typed in --set tonemap.operator=...
const std::vector<std::string>& tone_operator_names();
ToneOperator parse_tone_operator(const std::string& name);  // InputError for an unknown name
// Negative, NaN and Inf input is guarded (NaN -> 0, +Inf -> the largest finite float, negative -> 0), so
// every operator returns finite values in [0, 1]. `white` is reinhard-extended's white point (> 0).
glm::vec3 tone_map(ToneOperator op, glm::vec3 x, float white = 4.0f);
float tone_reinhard(float x);
float tone_reinhard_extended(float x, float white);
float tone_aces_narkowicz(float x);
float tone_uncharted2(float x);
glm::vec3 tone_agx(glm::vec3 x);
glm::vec3 tone_pbr_neutral(glm::vec3 x);

// Rec. 709 luminance of linear colour.
inline float luminance(glm::vec3 c) { return 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b; }
// sRGB transfer functions: srgb_encode / srgb_decode of sim/format.h.

// The largest finite value a colour format stores (RGBA16F: 65504).
float largest_finite(Format f);
// NaN -> 0, +Inf -> `largest`, -Inf -> 0; finite values unchanged. Returns whether anything changed.
bool sanitise(glm::vec4& c, float largest);

// Thin-lens circle of confusion on the sensor in mm (Potmesil & Chakravarty 1981): A f (z - S1) /
// (z (S1 - f)) with A = f / N; signed, negative in front of the focus distance S1. All lengths in mm.
float thin_lens_coc_mm(float focal_mm, float fstop, float focus_mm, float z_mm);

// ---- The `exposure` buffer that auto-exposure writes and the tone map reads (never the host).
struct ExposureRecord {
  float exposure = 1.0f;        // multiplier applied before the tone map
  float average_luminance = 0;  // this frame's scene luminance (log-average or histogram band mean)
  float adapted_luminance = 0;  // after temporal adaptation
  float pad = 0;
};
inline constexpr size_t kExposureBytes = sizeof(ExposureRecord);

// ---- The chain's first pass: NaN -> 0, +Inf -> the format's largest finite value and -Inf -> 0, in place on the
// frame's `hdr`, counted in nonfinite_pixels (pass `post_sanitise`). Every post effect calls it before
// reading `hdr`; it adds the pass once per `hdr` (later effects see "hdr.sanitised" on the blackboard).
void sanitise_hdr(FrameBuild& f);
// After an effect replaces `hdr` with a texture made from sanitised input (its colour stays finite).
void publish_sanitised_hdr(FrameBuild& f, RenderGraph::Handle hdr);

// ---- grade.merge=subpass: the tone map renders one render pass of two subpasses, the tone map into a
// transient RGBA16F attachment and the grade reading it as an input attachment into `display`, so the
// intermediate never leaves tile memory on a tiler. The grade registers what its subpass needs for the
// device it prepared on; the tone map finds it there.
struct MergedGrade {
  std::vector<uint8_t> uniforms;  // the grade shader's uniforms
  ResourceId lut = kNoResource;   // its 3D LUT texture (none: kNoResource)
};
void register_merged_grade(const Device* dev, const MergedGrade* g);  // g = nullptr: unregister
const MergedGrade* find_merged_grade(const Device* dev);
// The grade's fragment shader reading the tone-mapped colour from input attachment 0 (grade.cpp).
const FragmentShader* grade_subpass_fs();

// ---- Compute helpers: 8x8 workgroups over an image.
inline glm::uvec3 post_groups(uint32_t w, uint32_t h) { return {(w + 7) / 8, (h + 7) / 8, 1}; }
template <class Body>
void for_post_pixels(const ComputeContext& ctx, uint32_t w, uint32_t h, Body&& body) {
  const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
  for (uint32_t y = y0; y < std::min(y0 + 8, h); ++y)
    for (uint32_t x = x0; x < std::min(x0 + 8, w); ++x) body(x, y);
}
template <class U> std::vector<uint8_t> post_bytes(const U& u) {
  std::vector<uint8_t> b(sizeof(U));
  std::memcpy(b.data(), &u, sizeof(U));
  return b;
}
// Width or height of mip `level` of a size (at least 1).
inline uint32_t mip_size(uint32_t s, uint32_t level) { return std::max(1u, s >> level); }

}  // namespace tessera
