// Internals of the functional pipeline's geometry and raster stages, shared by the device and tests.
#pragma once
#include <cstdint>
#include <deque>
#include <vector>

#include "counters.h"
#include "device.h"
#include "big_alloc.h"
#include "pipeline.h"

namespace tessera {

inline constexpr int kSubpixelBits = 8;              // fixed-point setup: 1/256 pixel
inline constexpr int32_t kSubpixelOne = 1 << kSubpixelBits;
inline constexpr float kGuardBandPx = 8192.0f;       // beyond the viewport on each side before clipping
inline constexpr uint32_t kVertexCacheEntries = 32;  // post-transform FIFO used to count vertices_shaded

struct FetchSource {
  const uint8_t* data = nullptr;
  uint32_t stride = 0;
  int components = 0;
  bool per_instance = false;
  size_t limit_bytes = 0;
};

// A draw as the raster stage sees it: state, resolved resources and the subpass's targets.
struct DrawState {
  PipelineState pipeline;
  Bindings bindings;
  ShaderResources res;
  Texture* colors[kMaxColorTargets] = {};
  uint32_t color_level[kMaxColorTargets] = {}, color_layer[kMaxColorTargets] = {};  // the views rendered to
  uint32_t color_count = 0;
  Texture* depth = nullptr;
  const Texture* inputs[kMaxInputAttachments] = {};
  uint32_t samples = 1;
  uint32_t width = 0, height = 0;
  // The scissor: pixels [x0, x1) x [y0, y1) rasterized (the device bounds it by width x height).
  int32_t scissor_x0 = 0, scissor_y0 = 0, scissor_x1 = INT32_MAX, scissor_y1 = INT32_MAX;
};

// A vertex in window space, computed once per vertex: fixed-point position, depth, 1/w and outcodes
// against the frustum (bits 0-3 x/y, 4 near, 5 far) and against the guard band.
struct WindowVertex {
  int32_t x = 0, y = 0;
  float z = 0.0f, inv_w = 0.0f;
  uint8_t frustum_out = 0, guard_out = 0;
};

using VertexArray = std::vector<VertexOutput, BigAllocator<VertexOutput>>;
using WindowArray = std::vector<WindowVertex, BigAllocator<WindowVertex>>;

// A triangle after clipping, culling and fixed-point setup, oriented so its doubled area is positive.
struct SetupTriangle {
  int32_t x[3], y[3];          // window coordinates in 1/256 pixel (row 0 at the top)
  float z[3];                  // window depth
  float inv_w[3];              // 1/w for perspective-correct interpolation
  const VertexOutput* v[3];
  int64_t area2;               // doubled area in (1/256 px)^2, > 0
  int16_t bx0, by0, bx1, by1;  // inclusive pixel bounds, inside the viewport
  uint32_t draw;
  uint32_t primitive;          // triangle index within the instance (gl_PrimitiveID)
  uint32_t draw_primitive;     // index within the draw across its instances: instance x triangles + primitive
  bool front_facing;
};

// Set-up triangles of a subpass, in submission order, held in chunks that keep their memory across
// subpasses and frames (a 1M-triangle frame would otherwise fault in and copy 100 MB every time).
using TriangleChunk = std::vector<SetupTriangle, BigAllocator<SetupTriangle>>;

struct TriangleStore {
  std::deque<TriangleChunk> chunks;  // a deque: chunk addresses stay put as it grows
  size_t used = 0;
  TriangleChunk& next() {
    if (used == chunks.size()) chunks.emplace_back();
    TriangleChunk& c = chunks[used++];
    c.clear();
    return c;
  }
  void reset() { used = 0; }
  size_t size() const {
    size_t n = 0;
    for (size_t i = 0; i < used; ++i) n += chunks[i].size();
    return n;
  }
  template <class F> void for_each(F&& f) const {
    for (size_t i = 0; i < used; ++i)
      for (const SetupTriangle& t : chunks[i]) f(t);
  }
};

// Per-pixel counts of the raster tile being rasterized, rows of Device::kTilePx from the tile's corner.
// The device adds them to the pass's planes when the tile is done: the increments stay in cache and a
// plane is written once, without being read first.
struct TileCounts {
  static constexpr uint32_t kStride = Device::kTilePx;
  uint32_t rasterized[kStride * kStride];
  uint32_t depth_passed[kStride * kStride];
  uint32_t shaded[kStride * kStride];
};

struct TileContext {
  ScreenTile tile;
  Counters* counters = nullptr;
  TileCounts* pixels = nullptr;  // zeroed before the tile's first triangle
  SampleContext sampling;
};

// Standard sample positions (Vulkan/D3D), in 1/16 pixel, for 1, 2, 4 and 8 samples.
const uint8_t (*sample_positions(uint32_t samples))[2];

uint64_t count_vertex_cache_misses(const uint32_t* indices, uint32_t count, uint32_t vertex_count,
                                   uint32_t entries = kVertexCacheEntries);
// Returns the buffer bytes the vertex shaders read and wrote (vertex_stage.h), summed over chunks; with
// `log`, their addresses are appended to it in vertex order (struct VertexBufferLog, vertex_stage.h).
struct VertexBufferLog;
Counters shade_vertices(const DrawState& d, const FetchSource* fetch, uint32_t instance, VertexArray& out,
                        WindowArray& window, VertexBufferLog* log = nullptr);
// `instance`: the instance these triangles belong to (SetupTriangle::draw_primitive).
void setup_primitives(const DrawState& d, uint32_t draw_index, uint32_t instance, const uint32_t* indices, uint32_t triangles,
                      const VertexArray& vertices, const WindowArray& window,
                      std::deque<std::deque<VertexOutput>>& clip_store,
                      TriangleStore& out, Counters& c);
// Rasterizes a tile's triangles in order, tris[0, count), each with draws[t.draw]; the per-draw state is
// made once for each run of triangles of one draw and facing.
void rasterize_tile(const SetupTriangle* const* tris, size_t count, const std::deque<DrawState>& draws, TileContext& tc);
// For tests: single-sample triangles take a SIMD path (on by default, where built with AVX2 and FMA) or
// the general one, which must give identical results.
void set_single_sample_fast_path(bool enabled);
void resolve_msaa(const Texture& src, Texture& dst, uint32_t width, uint32_t height);

// Exposed for tests: compare and blend as the pipeline does them.
bool compare(CompareOp op, float a, float b);
glm::vec4 blend(const BlendTarget& b, const glm::vec4& src, const glm::vec4& dst, const glm::vec4& constant);

}  // namespace tessera
