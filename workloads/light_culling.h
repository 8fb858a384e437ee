// Light lists of the tiled (forward-plus) and clustered workloads: the compute shaders that build them
// and the lookup a fragment shader does to find its list. Layouts and the conservativeness argument are
// in docs/forward-plus-clustered.md.
//
// Bindings (besides kBufLights / kBufLightCull of lighting.h):
//   kBufLightIndices (1): uint32 light indices, fixed capacity per tile or cluster, ascending.
//   kBufLightGrid (3): per tile a TileHeader, per cluster a ClusterHeader.
//   kBufLightSpheres (4): per light a view-space bounding sphere (x, y, z, radius), written by light_bounds.
// Depth (forward-plus culling) is texture binding 0.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>

#include "lighting.h"
#include "sim/pipeline.h"

namespace tessera {

enum LightListBinding : int { kBufLightGrid = 3, kBufLightSpheres = 4 };
inline constexpr uint32_t kListAllLights = 0xFFFFFFFFu;  // header offset of an overflowed list: all lights
inline constexpr uint32_t kMaxClusterSlices = 64;

// Per tile (32 bytes). Opaque list: lights that can reach view depths [opaque_lo, opaque_hi] inside the
// tile's side planes; blended list: depths [0, blended_hi]. Bounds are view distances (positive in front).
struct TileHeader {
  uint32_t opaque_offset, opaque_count;
  uint32_t blended_offset, blended_count;
  float opaque_lo, opaque_hi, blended_hi;
  uint32_t pad;
};
struct ClusterHeader {
  uint32_t offset, count;
};

// Everything the culling shaders and the shading lookups agree on (uniforms of both).
struct LightGridParams {
  glm::mat4 view{1.0f}, proj{1.0f};
  uint32_t width = 0, height = 0;
  uint32_t tile_px = 16, tiles_x = 0, tiles_y = 0;  // forward-plus
  uint32_t clusters_x = 0, clusters_y = 0, clusters_z = 0;  // clustered
  uint32_t capacity = 0;       // list entries per tile list / cluster
  uint32_t light_count = 0;    // real lights
  uint32_t blended = 0;        // shading lookups: 1 for blended draws (forward-plus)
  uint32_t reversed_z = 0;     // 1: the depth buffer is reversed-Z (background 0, nearer is greater)
  float znear = 0.1f, zfar = 1000.0f;
  float slice_bound[kMaxClusterSlices + 1] = {};  // view distance of slice boundaries; [0] = 0
};

// Slice boundaries: slice 0 is the special near slice [0, split]; slices 1..Z-1 are exponential over
// [split, far]. Returns the boundaries in p.slice_bound[0..Z].
void set_cluster_slices(LightGridParams& p, float near_split);
// Slice of a view distance (clamped to [0, Z-1]).
uint32_t cluster_slice(const LightGridParams& p, float d);
// Range of slice k as the assignment pass tested it (boundaries widened by a relative margin).
void cluster_slice_range(const LightGridParams& p, uint32_t k, float& lo, float& hi);
// Pixel range [x0, x1) of cluster column i of n over a width of w pixels (pixel x lies in column x*n/w).
inline uint32_t cluster_first_px(uint32_t i, uint32_t n, uint32_t w) { return uint32_t((uint64_t(i) * w + n - 1) / n); }

// Compute shaders (registered at start-up).
const ComputeShader* light_bounds_cs();   // one invocation per light: view-space bounding sphere
const ComputeShader* tile_culling_cs();   // one workgroup per screen tile
const ComputeShader* cluster_assignment_cs();  // one workgroup per cluster

// A fragment's list: list == nullptr means lights 0..n-1.
struct LightListRef {
  const uint32_t* list = nullptr;
  uint32_t n = 0;
  uint64_t address = 0;  // of list[0] in the index buffer (for buffer read sinks)
};
// The list of the fragment at pixel (x, y) with world position `pos`. Falls back to all lights when the
// fragment lies outside the range its tile's list was built for (only possible for MSAA edge pixels,
// whose shading position is extrapolated to the pixel centre). Counts the header read.
// `sink`, when given, receives the header read's address.
LightListRef tile_light_list(const ShaderResources& res, const LightGridParams& p, int x, int y, const glm::vec3& pos,
                             Counters& c, TexelSink* sink = nullptr);
LightListRef cluster_light_list(const ShaderResources& res, const LightGridParams& p, int x, int y,
                                const glm::vec3& pos, Counters& c, TexelSink* sink = nullptr);

}  // namespace tessera
