// What the screen-space lighting effects (ssr, ssgi) share: the Hi-Z pyramid (published as `hiz` by the
// hiz effect, or built by the first effect that needs it when --effects does not list hiz), the surface
// a pixel holds (position from depth, normal and roughness from the published normals' RT1, albedo and
// metallic from gbuffer.albedo_metallic), the tracing of one view-space ray with either tracer, the
// pass that composites a term into `hdr`, and the parts of their ray-traced references (hit points
// shaded with the project's material model and direct lights, compared after the frame's tone map).
#pragma once
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "analysis/ground_truth/surface_hits.h"
#include "sim/pipeline.h"
#include "ss_trace.h"
#include "workloads/frame/feature.h"
#include "workloads/shading.h"

namespace tessera {

// Texture bindings of the screen-space lighting shaders; storage texture kSsOut (and kSsHizOut).
enum SsBinding : int { kSsDepth = 0, kSsNormals = 1, kSsAlbedo = 2, kSsHdr = 3, kSsHiz = 4, kSsTerm = 5 };
enum SsStorage : int { kSsOut = 0 };

enum class Tracer : uint32_t { Linear = 0, Hiz = 1 };

// What every screen-space lighting shader's uniforms start with.
struct SsFrame {
  uint32_t width = 0, height = 0;
  uint32_t normal_encoding = 0;  // NormalEncoding of `normals`
  uint32_t hiz_levels = 0;       // 0: no pyramid bound
  TraceParams trace;
  uint32_t tracer = 1;           // Tracer
  float max_distance_m = 10.0f;
  uint32_t scale = 1;            // full-resolution pixels per traced pixel along each axis (1 or 2)
  uint32_t out_width = 0, out_height = 0;  // the traced resolution
  uint32_t pad = 0;
};

// The frame's Hi-Z pyramid: the board's `hiz` or, when no node published one, the "hiz" pass added here
// (and published, so a later effect shares it). RG32F, full mip chain: r = nearest window depth of the
// texel's pixels (min; max under reversed-Z), g = farthest.
RenderGraph::Handle ensure_hiz(FrameBuild& f);
// Adds the "hiz" pass building the pyramid from `depth` into a new texture, publishes it and returns it.
RenderGraph::Handle add_hiz_pass(FrameBuild& f);
// The pyramid's levels for a w x h depth buffer (a full chain down to 1x1).
uint32_t hiz_levels(uint32_t w, uint32_t h);

// A pixel's surface in view space.
struct SsSurface {
  glm::vec3 pos{0.0f}, n{0.0f, 0.0f, 1.0f};  // view space; n unit
  float roughness = 1.0f;
  glm::vec3 albedo{0.0f};
  float metallic = 0.0f;
};
// False for background pixels and pixels outside the image. Multisampled inputs at sample 0.
bool ss_surface(const ComputeContext& ctx, const ViewUniforms& v, const SsFrame& f, int x, int y, SsSurface& s);

// Traces a view-space ray (origin p, unit direction dir) with the frame's tracer, counting a ray, its
// steps and (when it hits) a hit. Back-face hits (the hit pixel's normal faces along the ray) are misses.
TraceHit ss_trace(const ComputeContext& ctx, const ViewUniforms& v, const SsFrame& f, glm::vec3 p, glm::vec3 dir);

// Options of both effects: tracer, max_steps, thickness_m, max_distance_m (defaults given), resolution.
std::vector<OptionSpec> ss_trace_options(const std::string& tracer, const std::string& steps, const std::string& thickness,
                                         const std::string& distance);
void parse_ss_trace(const std::map<std::string, std::string>& v, const std::string& effect, SsFrame& f);

// Fills the frame part of the uniforms (sizes, encoding, pyramid levels when `hiz` >= 0).
SsFrame ss_frame(const FrameBuild& f, const SsFrame& options, RenderGraph::Handle hiz);

// The split-sum specular weight of a surface's reflection: F0 A + B in Karis' analytic fit of the
// environment BRDF ("Physically Based Shading on Mobile", 2014), F0 = mix(0.04, albedo, metallic); the
// weight the lighting's ambient specular uses.
glm::vec3 ss_specular_weight(const SsSurface& s, glm::vec3 to_eye);  // to_eye: unit, same space as s.n
// The weight a diffuse indirect term gets: albedo x (1 - metallic) (a metal has no diffuse lobe).
inline glm::vec3 ss_diffuse_weight(const SsSurface& s) { return s.albedo * (1.0f - s.metallic); }

// The tracing compute pass of both effects (`name`, 8x8 groups over frame.out_width x out_height):
// reads depth, normals, gbuffer.albedo_metallic and hdr (and every level of `pyramid` when >= 0), writes
// the term at the traced resolution: `full`, or a new `half_name` texture when frame.scale > 1. Returns
// the texture it wrote. `uniforms` are the effect's uniform block (its shader reads them).
RenderGraph::Handle add_trace_pass(FrameBuild& f, const std::string& name, const std::string& half_name, const ComputeShader* cs,
                                   const SsFrame& frame, std::vector<uint8_t> uniforms, RenderGraph::Handle full,
                                   RenderGraph::Handle pyramid);
template <class U>
std::vector<uint8_t> uniform_bytes(const U& u) {
  std::vector<uint8_t> b(sizeof(U));
  std::memcpy(b.data(), &u, sizeof(U));
  return b;
}

enum class CompositeWeight : uint32_t { Specular = 0, Diffuse = 1 };
// The compute pass `name` adding weight x term.rgb to `hdr` at every pixel with geometry (in place: it
// reads hdr version n and writes n + 1). Publishes the new `hdr`.
void add_composite_pass(FrameBuild& f, const std::string& name, RenderGraph::Handle term, CompositeWeight w,
                        const SsFrame& frame);

// A depth-aware separable bilateral blur of an RGB term (weights exp2(-r^2 / (2 sigma^2) - (dz / z
// sharpness)^2), sigma = (radius + 1) / 2, as the AO blur) from `in` into `out` via a temporary: one
// compute pass `name`, two dispatches.
void add_rgb_blur_pass(FrameBuild& f, const std::string& name, RenderGraph::Handle in, RenderGraph::Handle out,
                       uint32_t radius, float sharpness, const SsFrame& frame);

// Half to full resolution (`frame.scale` 2): each full-resolution pixel from the four nearest traced
// texels (whose surfaces are their top-left pixels'), bilinear weights times depth similarity
// exp2(-(dz / z sharpness)^2), as the AO upsample; the nearest-weighted texel when all weights vanish.
// One compute pass `name`, one dispatch, `in` (traced resolution) -> `out` (full).
void add_rgb_upsample_pass(FrameBuild& f, const std::string& name, RenderGraph::Handle in, RenderGraph::Handle out,
                           float sharpness, const SsFrame& frame);

// Deterministic hash of (pixel, sample, dimension) to [0, 1).
float ss_hash01(uint32_t pixel, uint32_t sample, uint32_t dim);

// --- References -------------------------------------------------------------------------------------
// The surfaces a reference starts from: every pixel's world position (depth through the inverse
// projection), world normal, roughness, albedo and metallic as the effect read them; mask = geometry.
struct ReferenceSurfaces {
  uint32_t width = 0, height = 0;
  std::vector<glm::vec3> pos_world, n_world;
  std::vector<SsSurface> view_space;  // the same surfaces as the effect's shaders see them
  std::vector<uint8_t> mask;
  std::vector<float> min_offset_m;    // the depth's rounding at the pixel (ray-origin guard)
};
ReferenceSurfaces reference_surfaces(const ReferenceContext& ctx);

// Display-referred comparison of two RGB images (interleaved) over `mask`: both x exposure through the
// frame's tone map (ACES fit, peak 1), then luma (Rec. 709 weights): psnr_db, ssim, mean_abs,
// mean_signed, pixels; plus relative_mse_hdr = sum |test - ref|^2 / sum |ref|^2 in linear HDR (RGB).
nlohmann::json compare_rgb_display(const std::vector<float>& test, const std::vector<float>& ref, uint32_t w,
                                   uint32_t h, const std::vector<uint8_t>& mask, float exposure);

// Radiance leaving a reference hit point towards `to_origin` (unit): every light that reaches it
// (shade_light: range, cone, facing; unshadowed, as the rasterized frame) + emissive + ambient x albedo x
// the material's occlusion, the terms the lit `hdr` holds.
// Lights by the cells of a uniform grid over the scene's bounds that their range reaches (lights of
// infinite range and directional lights in every cell; points outside the grid get the lights
// `outside` lists: those that reach beyond the bounds), so a hit point evaluates only those.
class HitLights {
 public:
  HitLights(const std::vector<WorldLight>& lights, const SceneInstant& scene);
  // Indices into lights() that can reach p (ascending).
  const std::vector<uint32_t>& near(glm::vec3 p) const;
  const std::vector<GpuLight>& lights() const { return lights_; }

 private:
  std::vector<GpuLight> lights_;
  glm::vec3 lo_{0.0f}, cell_{1.0f};
  int n_ = 1;
  std::vector<std::vector<uint32_t>> cells_;
  std::vector<uint32_t> outside_;
};
glm::vec3 shade_hit(const HitSurface& h, glm::vec3 to_origin, const HitLights& lights, float ambient);
// Runs body(y) for every row 0..h-1 on all cores (rows are independent: results do not depend on threads).
void tbb_for_rows(uint32_t h, const std::function<void(uint32_t)>& body);

// Reads an RGBA texture's rgb (level 0, sample 0) into an interleaved RGB image.
std::vector<float> read_rgb(const Texture& t);

}  // namespace tessera
