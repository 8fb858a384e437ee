// The march every volumetric effect shares (raymarch per pixel; tests call it on closed-form media) and
// the helpers of their compute passes: frame sizes, the camera ray of a pixel, the depth-aware composite
// of a reduced-resolution (L, T) image into `hdr`.
#pragma once
#include <cstdint>

#include "sim/counters.h"
#include "volume_common.h"

namespace tessera {

enum VolStorage : int { kVolOut = 0, kVolOut2 = 1 };

struct VolFrame {
  uint32_t width = 0, height = 0;          // full resolution
  uint32_t out_width = 0, out_height = 0;  // what the pass writes
  uint32_t scale = 1;                      // full-resolution pixels per output pixel along each axis
  uint32_t frame_index = 0;
  uint32_t pad[2] = {0, 0};
};
VolFrame vol_frame(const FrameBuild& f, uint32_t scale);

inline glm::uvec3 vol_groups(uint32_t w, uint32_t h) { return {(w + 7) / 8, (h + 7) / 8, 1}; }
template <class Body>
void for_vol_pixels(const ComputeContext& ctx, uint32_t w, uint32_t h, Body&& body) {
  const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
  for (uint32_t y = y0; y < std::min(y0 + 8, h); ++y)
    for (uint32_t x = x0; x < std::min(x0 + 8, w); ++x) body(x, y);
}

// The camera ray of window position (x_px, y_px): origin the camera, unit direction, and the distance
// to the surface at `depth` (far_m for background pixels).
struct VolRay {
  glm::vec3 o{0.0f}, d{0.0f, 0.0f, -1.0f};
  float t_end = 0.0f;
  bool background = false;
};
VolRay vol_ray(const ViewUniforms& v, float x_px, float y_px, float depth, float far_m);

// Marches ray r from the camera to r.t_end through the media: `steps` steps per segment inside some
// medium (media_segments), samples at (i + jitter) of each step (jitter in [0, 1)), energy-conserving
// integration of S = emission + sigma_s (ambient + sum over lights of phase x incident x shadow
// transmittance), early exit when T < epsilon. L and T start as given (L = 0, T = 1 from the camera).
// Counts march_steps (primary and shadow) and early_exits into c.
void march_media(const GpuMedia& m, const VolRay& r, uint32_t steps, uint32_t shadow_steps, float jitter, float ambient,
                 float epsilon, float far_m, const GpuLight* lights, uint32_t light_count, const GridSampler& grids,
                 Counters& c, glm::vec3& L, float& T);

// In-scattered radiance per metre at p for the view direction d: sigma_s (ambient + sum of lights'
// phase x incident x shadow) + emission. Lights are those of `list` (n entries), or all when list is null.
glm::vec3 inscatter(const GpuMedia& m, const MediumSample& s, const glm::vec3& p, const glm::vec3& d, float ambient,
                    uint32_t shadow_steps, float far_m, const GpuLight* lights, const uint32_t* list, uint32_t n,
                    const GridSampler& grids, uint64_t& shadow_steps_taken);

// A full-resolution compute pass `name` that reads `hdr`, `depth` and `scatter` (RGB L, A T at the
// frame's out resolution; depth-aware upsample when scale > 1) and publishes hdr' = hdr T + L.
void add_scatter_composite(FrameBuild& f, const std::string& name, RenderGraph::Handle scatter, const VolFrame& frame);
// A new single-sample texture like the frame's current `hdr` (what a composite writes).
RenderGraph::Handle create_hdr_output(FrameBuild& f);
// The composites of the volumetric effects: compute pass `name` of `cs` (8x8 groups over width x
// height) reading the current `hdr` and `depth` at nearest texels and `extra` with `extra_sampler`,
// writing `out`, which it publishes as `hdr`. `uniforms`: the shader's uniform block.
void add_hdr_apply_pass(FrameBuild& f, const std::string& name, const ComputeShader* cs, std::vector<uint8_t> uniforms,
                        uint32_t width, uint32_t height, RenderGraph::Handle extra, const SamplerDesc& extra_sampler,
                        RenderGraph::Handle out);

}  // namespace tessera
