// What the ambient-occlusion effects (ssao, gtao, hbao) share: the surface a pixel holds as the effects
// reconstruct it (view-space position from depth through the view block's inverse projection, normal
// from the published normals in their encoding), the output targets, the depth-aware bilateral blur and
// half-to-full-resolution upsample, and the ray-traced ground truth at exactly the same surface points.
//
// Every AO effect publishes `ao` (full resolution, 1 = unoccluded) and reads `depth` and `normals`;
// multisampled inputs are read at sample 0. The three are alternatives: the frame refuses two at once.
#pragma once
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "sim/pipeline.h"
#include "workloads/frame/feature.h"

namespace tessera {

// Texture bindings of the AO shaders; storage texture kAoOut.
enum AoBinding : int { kAoDepth = 0, kAoNormals = 1, kAoInput = 2 };
enum AoStorage : int { kAoOut = 0 };

// What every AO shader's uniforms start with.
struct AoFrame {
  uint32_t width = 0, height = 0;   // full resolution (depth, normals, `ao`)
  uint32_t out_width = 0, out_height = 0;  // the resolution the shader writes
  uint32_t scale = 1;               // full-resolution pixels per output pixel along each axis (1 or 2)
  uint32_t normal_encoding = 0;     // NormalEncoding of the `normals` input
  uint32_t pad[2] = {0, 0};
};

// The surface at full-resolution pixel (x, y): view-space position and unit normal. False for pixels
// without geometry (the depth clear value) and pixels outside the image.
bool ao_surface(const ComputeContext& ctx, const ViewUniforms& v, const AoFrame& f, int x, int y, glm::vec3& pos,
                glm::vec3& normal);
// View-space z (negative in front of the camera) of full-resolution pixel (x, y); NaN for background.
float ao_view_z(const ComputeContext& ctx, const ViewUniforms& v, int x, int y);

// Options every AO effect has.
OptionSpec ao_resolution_option();  // resolution = full | half
OptionSpec ao_format_option();      // format = r8 | r16f
OptionSpec ao_blur_option(const std::string& default_radius);  // blur_radius in px (0: none)
OptionSpec ao_sharpness_option();   // blur_sharpness
struct AoCommon {
  uint32_t scale = 1;
  Format format = Format::R8;
  uint32_t blur_radius = 4;
  float sharpness = 16.0f;
};
// Error messages name the keys as typed (`effect`.blur_radius).
AoCommon parse_ao_common(const std::map<std::string, std::string>& v, const std::string& effect);

// The effect's targets for a frame: `raw` (what the AO pass writes, R16F at the effect's resolution) and
// `ao` (the published result, full resolution in the chosen format).
struct AoTargets {
  RenderGraph::Handle depth = -1, normals = -1, raw = -1, ao = -1;
  AoFrame frame;
};
AoTargets make_ao_targets(FrameBuild& f, const std::string& effect, const AoCommon& c);

// The final pass `name` of an AO effect: a depth-aware separable bilateral blur of `raw` (weights
// exp2(-r^2 / (2 sigma^2) - (dz / z sharpness)^2), sigma = (radius + 1) / 2, as HBAO+'s blur with a
// relative depth difference), then for half resolution a depth-aware upsample to full resolution, into
// `ao`. One compute pass, a dispatch per step. With blur_radius 0 at full resolution it copies.
void add_ao_blur_pass(FrameBuild& f, const std::string& name, const AoTargets& t, const AoCommon& c);

// Dispatch shape: 8x8 invocations per workgroup over an image.
inline glm::uvec3 ao_groups(uint32_t w, uint32_t h) { return {(w + 7) / 8, (h + 7) / 8, 1}; }
// Calls body(x, y) for the pixels of a workgroup of an 8x8-tiled dispatch over w x h.
template <class Body>
void for_group_pixels(const ComputeContext& ctx, uint32_t w, uint32_t h, Body&& body) {
  const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
  for (uint32_t y = y0; y < std::min(y0 + 8, h); ++y)
    for (uint32_t x = x0; x < std::min(x0 + 8, w); ++x) body(x, y);
}

// Ground truth of an AO effect: ray-traced AO (cosine-weighted, `radius_m` rays, `spp` per pixel) at
// every pixel's depth-reconstructed world position and published normal, and the error of the effect's
// `ao` against it over the pixels with geometry. `pass` is the effect's final pass.
std::optional<EffectReference> ao_reference(const ReferenceContext& ctx, const std::string& effect, const std::string& pass,
                                            RenderGraph::Handle ao, float radius_m, uint32_t spp);

// Deterministic hash of an integer to [0, 1) (kernels and noise: no RNG state, same on every platform).
float ao_hash01(uint32_t i);

// Base of the AO effects: what they read and publish, the AO pass (one dispatch of the effect's shader
// over its resolution, depth and normals bound at kAoDepth/kAoNormals, writing the raw target), the
// blur and the reference. An effect supplies its shader, its uniforms and its reference radius.
class AoEffect : public Effect {
 public:
  Stage stage() const override { return Stage::AmbientOcclusion; }
  std::vector<std::string> reads() const override { return {"depth", "normals"}; }
  std::vector<std::string> writes() const override { return {"ao"}; }
  bool has_reference() const override { return true; }
  void build(FrameBuild& f) final;
  std::optional<EffectReference> reference(const ReferenceContext& ctx, uint32_t spp) final {
    return ao_reference(ctx, name(), final_pass_, targets_.ao, reference_radius_m(), spp);
  }

 protected:
  virtual const ComputeShader* shader() const = 0;
  // The AO pass's uniforms for this frame; they start with `frame` (AoFrame).
  virtual std::vector<uint8_t> uniforms(const FrameBuild& f, const AoFrame& frame) const = 0;
  // Further textures the AO pass samples when they are published: (binding, blackboard name).
  virtual std::vector<std::pair<int, std::string>> optional_inputs() const { return {}; }
  // The world radius the reference traces: the effect's search radius after any multiplier.
  virtual float reference_radius_m() const = 0;
  // The name of the final pass (blur or denoise).
  virtual std::string blur_pass() const { return name() + "_blur"; }
  template <class U> static std::vector<uint8_t> bytes_of(const U& u) {
    std::vector<uint8_t> b(sizeof(U));
    std::memcpy(b.data(), &u, sizeof(U));
    return b;
  }
  AoCommon common_;

 private:
  AoTargets targets_;
  std::string final_pass_;
};

}  // namespace tessera
