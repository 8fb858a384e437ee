// Functional counters of a pass (names as in the contract's stats.json). Integers, summed per tile and
// merged, so they are identical for any thread count.
#pragma once
#include <algorithm>
#include <cstdint>

namespace tessera {

struct Counters {
  uint64_t vertices_fetched = 0;      // vertex references in the index stream (per instance)
  uint64_t vertices_shaded = 0;       // misses of a 32-entry FIFO post-transform cache
  uint64_t primitives_in = 0;         // triangles assembled
  uint64_t primitives_culled = 0;     // frustum, back-face and zero-area rejects
  uint64_t primitives_clipped = 0;    // triangles that needed clipping (near/far plane or guard band)
  uint64_t primitives_rasterized = 0; // triangles sent to the rasterizer (primitives_in - culled)
  uint64_t fragments_rasterized = 0;  // pixels with any covered sample, per primitive
  uint64_t fragments_depth_passed = 0;
  uint64_t fragments_shaded = 0;      // fragment shader invocations on covered lanes
  uint64_t helper_invocations = 0;    // lanes of shaded quads with no surviving coverage
  uint64_t quads = 0;                 // 2x2 quads sent to the fragment shader
  uint64_t texel_fetches = 0;
  uint64_t blend_ops = 0;             // blended (sample, colour target) writes
  uint64_t covered_pixels = 0;        // distinct pixels covered by the pass
  uint64_t workgroups = 0;            // compute
  uint64_t invocations = 0;           // compute shader invocations
  // Lighting workloads: light evaluations per shaded fragment and how many added nothing.
  uint64_t lights_evaluated = 0;
  uint64_t lights_zero_contribution = 0;
  uint64_t lights_per_pixel_max = 0;
  uint64_t lit_fragments = 0;         // fragments (or pixels) lit: ran a light loop or a light-volume base draw
  uint64_t light_volume_fragments = 0;  // light-volume fragments: one light each, summed by blending
  // Bytes shaders read from and write to buffers (light lists, light records); the architecture model
  // decides how much of it reaches DRAM.
  uint64_t buffer_bytes_read = 0;
  uint64_t buffer_bytes_written = 0;
  // Bytes compute shaders stored to storage textures (imageStore, ComputeContext::store): texel bytes of
  // each store.
  uint64_t texture_bytes_written = 0;
  // Volumetric effects: medium samples of their marches (primary and toward lights) and marches that
  // stopped early because the transmittance fell below epsilon. Reported only when non-zero.
  uint64_t march_steps = 0;
  uint64_t early_exits = 0;
  uint64_t froxel_grid_bytes = 0;    // bytes of the froxel grid's 3D textures a pass works on
  uint64_t noise_texture_bytes = 0;  // bytes of noise-texture texels read (clouds)
  // Post chain: NaN/Inf texels found and replaced by the sanitising pass, and the texels it examined
  // (stats.json reports nonfinite_pixels only for passes that examined any).
  uint64_t nonfinite_pixels = 0;
  uint64_t nonfinite_checked = 0;
  // Screen-space tracing (SSR, SSGI): rays marched, steps taken (depth samples compared), rays that hit.
  uint64_t rays = 0;
  uint64_t ray_steps = 0;
  uint64_t ray_hits = 0;

  Counters& operator+=(const Counters& o) {
    vertices_fetched += o.vertices_fetched; vertices_shaded += o.vertices_shaded;
    primitives_in += o.primitives_in; primitives_culled += o.primitives_culled;
    primitives_clipped += o.primitives_clipped; primitives_rasterized += o.primitives_rasterized;
    fragments_rasterized += o.fragments_rasterized; fragments_depth_passed += o.fragments_depth_passed;
    fragments_shaded += o.fragments_shaded; helper_invocations += o.helper_invocations;
    quads += o.quads; texel_fetches += o.texel_fetches; blend_ops += o.blend_ops;
    covered_pixels += o.covered_pixels; workgroups += o.workgroups; invocations += o.invocations;
    lights_evaluated += o.lights_evaluated; lights_zero_contribution += o.lights_zero_contribution;
    lights_per_pixel_max = std::max(lights_per_pixel_max, o.lights_per_pixel_max);
    lit_fragments += o.lit_fragments; light_volume_fragments += o.light_volume_fragments;
    buffer_bytes_read += o.buffer_bytes_read; buffer_bytes_written += o.buffer_bytes_written;
    texture_bytes_written += o.texture_bytes_written;
    march_steps += o.march_steps; early_exits += o.early_exits;
    froxel_grid_bytes += o.froxel_grid_bytes; noise_texture_bytes += o.noise_texture_bytes;
    nonfinite_pixels += o.nonfinite_pixels;
    nonfinite_checked += o.nonfinite_checked;
    rays += o.rays; ray_steps += o.ray_steps; ray_hits += o.ray_hits;
    return *this;
  }
};

}  // namespace tessera
