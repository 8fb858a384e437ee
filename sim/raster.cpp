// Vertex stage, clipping, culling, fixed-point triangle setup and the per-tile rasterizer with early and
// late depth/stencil, quad shading with helper lanes, blending and MSAA.
#include "raster.h"
#include "vertex_stage.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <mutex>
#include <optional>

#if defined(__SSE4_1__)
#include <immintrin.h>
#endif

#include "common.h"

namespace tessera {

// ---- sample positions ----

namespace {
const uint8_t kPos1[1][2] = {{8, 8}};
const uint8_t kPos2[2][2] = {{12, 12}, {4, 4}};
const uint8_t kPos4[4][2] = {{6, 2}, {14, 6}, {2, 10}, {10, 14}};
const uint8_t kPos8[8][2] = {{9, 5}, {7, 11}, {13, 9}, {5, 3}, {3, 13}, {1, 7}, {11, 15}, {15, 1}};
}  // namespace

const uint8_t (*sample_positions(uint32_t samples))[2] {
  switch (samples) {
    case 2: return kPos2;
    case 4: return kPos4;
    case 8: return kPos8;
    default: return kPos1;
  }
}

// ---- window transform ----

namespace {

struct Viewport {
  float half_w, half_h;
  float gx, gy;  // guard band as a multiple of w
};

Viewport make_viewport(const DrawState& d) {
  Viewport v;
  v.half_w = d.width * 0.5f;
  v.half_h = d.height * 0.5f;
  v.gx = (v.half_w + kGuardBandPx) / v.half_w;
  v.gy = (v.half_h + kGuardBandPx) / v.half_h;
  return v;
}

// Outcode bits: 0..3 x/y against +-k*w, 4 near (z < 0), 5 far (z > w).
inline uint8_t outcode(const glm::vec4& c, float kx, float ky) {
  uint8_t o = 0;
  if (c.x < -kx * c.w) o |= 1;
  if (c.x > kx * c.w) o |= 2;
  if (c.y < -ky * c.w) o |= 4;
  if (c.y > ky * c.w) o |= 8;
  if (c.z < 0.0f) o |= 16;
  if (c.z > c.w) o |= 32;
  return o;
}

// Single-precision divide and viewport transform, then rounding to the subpixel grid, as GPUs do (and as
// llvmpipe does, which the tests compare against). Valid for vertices inside the guard band.
// `clipped`: the vertex came out of clipping and lies on a guard or depth plane up to rounding, so only
// w > 0 is required of it.
inline WindowVertex to_window(const glm::vec4& p, const Viewport& vp, bool clipped = false) {
  WindowVertex w;
  w.frustum_out = outcode(p, 1.0f, 1.0f);
  w.guard_out = clipped ? 0 : outcode(p, vp.gx, vp.gy);
  if (w.guard_out || !(p.w > 0.0f)) {
    w.guard_out |= 64;  // needs clipping (or is degenerate); window values unused
    return w;
  }
  const float iw = 1.0f / p.w;
  const float xw = (p.x * iw) * vp.half_w + vp.half_w;
  const float yw = (p.y * iw) * -vp.half_h + vp.half_h;
  w.x = int32_t(std::lrintf(xw * float(kSubpixelOne)));
  w.y = int32_t(std::lrintf(yw * float(kSubpixelOne)));
  w.z = std::clamp(p.z * iw, 0.0f, 1.0f);
  w.inv_w = iw;
  return w;
}

}  // namespace

// ---- vertex stage ----

uint64_t count_vertex_cache_misses(const uint32_t* indices, uint32_t count, uint32_t vertex_count, uint32_t entries) {
  // FIFO semantics: a vertex is cached iff it was inserted among the last N insertions.
  std::vector<uint64_t> inserted_at(vertex_count, 0);  // 1-based insertion number, 0 = never
  uint64_t insertions = 0, misses = 0;
  for (uint32_t i = 0; i < count; ++i) {
    uint64_t& at = inserted_at[indices[i]];
    if (at == 0 || insertions - at >= entries) {
      ++misses;
      at = ++insertions;
    }
  }
  return misses;
}

Counters*& vertex_stage_counters() {
  thread_local Counters* c = nullptr;
  return c;
}

TexelSink*& vertex_stage_sink() {
  thread_local TexelSink* s = nullptr;
  return s;
}

Counters shade_vertices(const DrawState& d, const FetchSource* fetch, uint32_t instance, VertexArray& out,
                        WindowArray& window, VertexBufferLog* log) {
  const VertexShader* vs = d.pipeline.vs;
  window.resize(out.size());
  const Viewport vp = make_viewport(d);
  // Integer sums: the same totals whatever chunks ran on which thread in which order.
  std::atomic<uint64_t> read_bytes{0}, written_bytes{0};
  // Each chunk's addresses, by its first vertex: concatenated in vertex order after the loop (the chunks
  // a partitioner makes differ with the thread count; the concatenation does not).
  std::mutex logs_mutex;
  std::vector<std::pair<size_t, VertexBufferLog>> logs;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, out.size(), 2048), [&](const tbb::blocked_range<size_t>& r) {
    Counters chunk;
    VertexBufferLog chunk_log;
    // Cleared however the chunk ends (a shader error throws).
    struct Point {
      Point(Counters* c, TexelSink* s) { vertex_stage_counters() = c, vertex_stage_sink() = s; }
      ~Point() { vertex_stage_counters() = nullptr, vertex_stage_sink() = nullptr; }
    } point(&chunk, log ? &chunk_log : nullptr);
    VertexInput in;
    in.instance_index = instance;
    for (size_t v = r.begin(); v != r.end(); ++v) {
      in.vertex_index = uint32_t(v);
      for (int a = 0; a < kMaxVertexAttributes; ++a) {
        const FetchSource& f = fetch[a];
        glm::vec4 value(0.0f, 0.0f, 0.0f, 1.0f);
        if (f.data) {
          const uint8_t* p = f.data + size_t(f.per_instance ? instance : v) * f.stride;
          std::memcpy(&value, p, size_t(f.components) * 4);
        }
        in.attr[a] = value;
      }
      vs->run(d.res, in, out[v]);
      window[v] = to_window(out[v].clip, vp);
    }
    read_bytes += chunk.buffer_bytes_read;
    written_bytes += chunk.buffer_bytes_written;
    if (!chunk_log.empty()) {
      std::lock_guard<std::mutex> lock(logs_mutex);
      logs.emplace_back(r.begin(), std::move(chunk_log));
    }
  });
  if (log) {
    std::sort(logs.begin(), logs.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [first, l] : logs) log->append(l);
  }
  Counters c;
  c.buffer_bytes_read = read_bytes.load();
  c.buffer_bytes_written = written_bytes.load();
  return c;
}

// ---- clipping and setup ----

namespace {

inline float plane_distance(int plane, const glm::vec4& c, const Viewport& g) {
  switch (plane) {
    case 0: return c.x + g.gx * c.w;
    case 1: return g.gx * c.w - c.x;
    case 2: return c.y + g.gy * c.w;
    case 3: return g.gy * c.w - c.y;
    case 4: return c.z;
    default: return c.w - c.z;
  }
}

void lerp_vertex(const VertexOutput& a, const VertexOutput& b, float t, int varyings, VertexOutput& o) {
  o.clip = a.clip + (b.clip - a.clip) * t;
  for (int i = 0; i < varyings; ++i) o.varyings[i] = a.varyings[i] + (b.varyings[i] - a.varyings[i]) * t;
}

struct SetupEmitter {
  const DrawState& d;
  uint32_t draw_index, primitive_base;  // the instance's first primitive within the draw
  TriangleChunk& out;
  Viewport vp;

  // Returns false when the triangle is culled (degenerate or facing away).
  bool emit(const VertexOutput* a, const VertexOutput* b, const VertexOutput* c, const WindowVertex& wa,
            const WindowVertex& wb, const WindowVertex& wc, uint32_t prim) {
    const VertexOutput* v[3] = {a, b, c};
    const WindowVertex* w[3] = {&wa, &wb, &wc};
    SetupTriangle t;
    for (int k = 0; k < 3; ++k) {
      if (w[k]->guard_out) return false;  // only reachable through degenerate clipping results
      t.x[k] = w[k]->x;
      t.y[k] = w[k]->y;
      t.z[k] = w[k]->z;
      t.inv_w[k] = w[k]->inv_w;
      t.v[k] = v[k];
    }
    int64_t area2 = int64_t(t.x[1] - t.x[0]) * (t.y[2] - t.y[0]) - int64_t(t.y[1] - t.y[0]) * (t.x[2] - t.x[0]);
    if (area2 == 0) return false;
    // Window y points down, so a counter-clockwise triangle (in NDC, +Y up) has negative window area.
    bool ccw = area2 < 0;
    bool front = (d.pipeline.raster.front_face == FrontFace::CounterClockwise) == ccw;
    if (d.pipeline.raster.cull == CullMode::Back && !front) return false;
    if (d.pipeline.raster.cull == CullMode::Front && front) return false;
    if (area2 < 0) {
      std::swap(t.x[1], t.x[2]); std::swap(t.y[1], t.y[2]); std::swap(t.z[1], t.z[2]);
      std::swap(t.inv_w[1], t.inv_w[2]); std::swap(t.v[1], t.v[2]);
      area2 = -area2;
    }
    t.area2 = area2;
    t.front_facing = front;
    t.draw = draw_index;
    t.primitive = prim;
    t.draw_primitive = primitive_base + prim;
    int32_t minx = std::min({t.x[0], t.x[1], t.x[2]}) >> kSubpixelBits;
    int32_t maxx = std::max({t.x[0], t.x[1], t.x[2]}) >> kSubpixelBits;
    int32_t miny = std::min({t.y[0], t.y[1], t.y[2]}) >> kSubpixelBits;
    int32_t maxy = std::max({t.y[0], t.y[1], t.y[2]}) >> kSubpixelBits;
    minx = std::max(minx, d.scissor_x0); miny = std::max(miny, d.scissor_y0);
    maxx = std::min({maxx, int32_t(d.width) - 1, d.scissor_x1 - 1});
    maxy = std::min({maxy, int32_t(d.height) - 1, d.scissor_y1 - 1});
    if (minx > maxx || miny > maxy) return true;  // rasterized, but it covers no pixel of the viewport (or scissor)
    t.bx0 = int16_t(minx); t.by0 = int16_t(miny); t.bx1 = int16_t(maxx); t.by1 = int16_t(maxy);
    out.push_back(t);
    return true;
  }
};

}  // namespace

void setup_primitives(const DrawState& d, uint32_t draw_index, uint32_t instance, const uint32_t* indices, uint32_t triangles,
                      const VertexArray& vertices, const WindowArray& window,
                      std::deque<std::deque<VertexOutput>>& clip_store, TriangleStore& out, Counters& counters) {
  // Chunks of at most kChunk triangles, of equal size: a draw of 8.5 k triangles as 8192 + 266 kept one
  // thread busy while the other waited (MetalRoughSpheres' 123 draws are all of that size).
  constexpr uint32_t kChunk = 2048;
  const uint32_t chunks = (triangles + kChunk - 1) / kChunk;
  const uint32_t per_chunk = chunks ? (triangles + chunks - 1) / chunks : 0;
  std::vector<TriangleChunk*> chunk_out(chunks);
  for (uint32_t i = 0; i < chunks; ++i) chunk_out[i] = &out.next();
  std::vector<Counters> chunk_counters(chunks);
  std::vector<std::deque<VertexOutput>*> chunk_clip(chunks);
  for (uint32_t i = 0; i < chunks; ++i) chunk_clip[i] = &clip_store.emplace_back();
  const int varyings = d.pipeline.vs->varying_count();
  const Viewport g = make_viewport(d);

  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, chunks, 1), [&](const tbb::blocked_range<uint32_t>& r) {
    for (uint32_t ch = r.begin(); ch != r.end(); ++ch) {
      Counters& c = chunk_counters[ch];
      TriangleChunk& o = *chunk_out[ch];
      const uint32_t t_begin = std::min(triangles, ch * per_chunk), t_end = std::min(triangles, t_begin + per_chunk);
      o.reserve(t_end - t_begin);
      SetupEmitter em{d, draw_index, instance * triangles, o, g};
      for (uint32_t t = t_begin; t < t_end; ++t) {
        ++c.primitives_in;
        uint32_t i0 = indices ? indices[3 * t] : 3 * t;
        uint32_t i1 = indices ? indices[3 * t + 1] : 3 * t + 1;
        uint32_t i2 = indices ? indices[3 * t + 2] : 3 * t + 2;
        const VertexOutput* v0 = &vertices[i0];
        const VertexOutput* v1 = &vertices[i1];
        const VertexOutput* v2 = &vertices[i2];
        const WindowVertex &w0 = window[i0], &w1 = window[i1], &w2 = window[i2];
        if (w0.frustum_out & w1.frustum_out & w2.frustum_out) {  // entirely outside one frustum plane
          ++c.primitives_culled;
          continue;
        }
        const uint32_t need = (w0.guard_out | w1.guard_out | w2.guard_out) & 63;
        if (!(w0.guard_out | w1.guard_out | w2.guard_out)) {
          if (em.emit(v0, v1, v2, w0, w1, w2, t)) ++c.primitives_rasterized;
          else ++c.primitives_culled;
          continue;
        }
        // Sutherland-Hodgman against the planes the triangle crosses: near and far exactly, the sides at
        // the guard band. Interpolation in clip space is linear, so varyings stay perspective-correct.
        ++c.primitives_clipped;
        VertexOutput poly_a[12], poly_b[12];
        VertexOutput* in = poly_a;
        VertexOutput* outp = poly_b;
        int n = 3;
        in[0] = *v0; in[1] = *v1; in[2] = *v2;
        for (int plane = 0; plane < 6 && n > 0; ++plane) {
          if (!(need & (1u << plane))) continue;
          int m = 0;
          for (int i = 0; i < n; ++i) {
            const VertexOutput& a = in[i];
            const VertexOutput& b = in[(i + 1) % n];
            float da = plane_distance(plane, a.clip, g), db = plane_distance(plane, b.clip, g);
            if (da >= 0.0f) outp[m++] = a;
            if ((da >= 0.0f) != (db >= 0.0f)) {
              // Always interpolate from the inside vertex so shared edges clip identically.
              if (da >= 0.0f) lerp_vertex(a, b, da / (da - db), varyings, outp[m++]);
              else lerp_vertex(b, a, db / (db - da), varyings, outp[m++]);
            }
          }
          n = m;
          std::swap(in, outp);
        }
        bool any = false;
        if (n >= 3) {
          std::deque<VertexOutput>& store = *chunk_clip[ch];
          size_t base = store.size();
          for (int i = 0; i < n; ++i) store.push_back(in[i]);
          WindowVertex wv[12];
          for (int i = 0; i < n; ++i) wv[i] = to_window(in[i].clip, g, true);
          for (int i = 1; i + 1 < n; ++i)
            any |= em.emit(&store[base], &store[base + i], &store[base + i + 1], wv[0], wv[i], wv[i + 1], t);
        }
        if (any) ++c.primitives_rasterized;
        else ++c.primitives_culled;
      }
    }
  });
  for (uint32_t ch = 0; ch < chunks; ++ch) counters += chunk_counters[ch];
}

// ---- depth, stencil and blending ----

namespace {
inline bool compare_inline(CompareOp op, float a, float b) {
  switch (op) {
    case CompareOp::Never: return false;
    case CompareOp::Less: return a < b;
    case CompareOp::Equal: return a == b;
    case CompareOp::LessOrEqual: return a <= b;
    case CompareOp::Greater: return a > b;
    case CompareOp::NotEqual: return a != b;
    case CompareOp::GreaterOrEqual: return a >= b;
    case CompareOp::Always: return true;
  }
  return false;
}
}  // namespace

bool compare(CompareOp op, float a, float b) { return compare_inline(op, a, b); }

namespace {

inline bool compare_u8(CompareOp op, uint32_t a, uint32_t b) { return compare_inline(op, float(a), float(b)); }

// D24S8 depth code of a window depth, as encode_depth stores it (clamp, NaN -> 0, round to nearest even).
inline uint32_t d24_code(float z) {
  const double x = z > 0.0f ? (z < 1.0f ? double(z) : 1.0) : 0.0;
  return uint32_t((x * 16777215.0 + 0x1p52) - 0x1p52);
}
inline float d24_value(uint32_t code) { return float(code) / 16777215.0f; }  // as decode_depth

inline uint8_t stencil_op(StencilOp op, uint8_t s, uint8_t ref) {
  switch (op) {
    case StencilOp::Keep: return s;
    case StencilOp::Zero: return 0;
    case StencilOp::Replace: return ref;
    case StencilOp::IncrementClamp: return s == 255 ? 255 : uint8_t(s + 1);
    case StencilOp::DecrementClamp: return s == 0 ? 0 : uint8_t(s - 1);
    case StencilOp::Invert: return uint8_t(~s);
    case StencilOp::IncrementWrap: return uint8_t(s + 1);
    case StencilOp::DecrementWrap: return uint8_t(s - 1);
  }
  return s;
}

inline glm::vec4 factor(BlendFactor f, const glm::vec4& s, const glm::vec4& d, const glm::vec4& k, bool alpha) {
  switch (f) {
    case BlendFactor::Zero: return glm::vec4(0.0f);
    case BlendFactor::One: return glm::vec4(1.0f);
    case BlendFactor::SrcColor: return s;
    case BlendFactor::OneMinusSrcColor: return glm::vec4(1.0f) - s;
    case BlendFactor::DstColor: return d;
    case BlendFactor::OneMinusDstColor: return glm::vec4(1.0f) - d;
    case BlendFactor::SrcAlpha: return glm::vec4(s.a);
    case BlendFactor::OneMinusSrcAlpha: return glm::vec4(1.0f - s.a);
    case BlendFactor::DstAlpha: return glm::vec4(d.a);
    case BlendFactor::OneMinusDstAlpha: return glm::vec4(1.0f - d.a);
    case BlendFactor::ConstantColor: return k;
    case BlendFactor::OneMinusConstantColor: return glm::vec4(1.0f) - k;
    case BlendFactor::ConstantAlpha: return glm::vec4(k.a);
    case BlendFactor::OneMinusConstantAlpha: return glm::vec4(1.0f - k.a);
    case BlendFactor::SrcAlphaSaturate: return alpha ? glm::vec4(1.0f) : glm::vec4(std::min(s.a, 1.0f - d.a));
  }
  return glm::vec4(0.0f);
}

inline glm::vec4 blend_op(BlendOp op, const glm::vec4& s, const glm::vec4& fs, const glm::vec4& d, const glm::vec4& fd) {
  switch (op) {
    case BlendOp::Add: return s * fs + d * fd;
    case BlendOp::Subtract: return s * fs - d * fd;
    case BlendOp::ReverseSubtract: return d * fd - s * fs;
    case BlendOp::Min: return glm::min(s, d);  // factors do not apply to min/max
    case BlendOp::Max: return glm::max(s, d);
  }
  return s;
}

}  // namespace

glm::vec4 blend(const BlendTarget& b, const glm::vec4& src, const glm::vec4& dst, const glm::vec4& k) {
  glm::vec4 rgb = blend_op(b.color_op, src, factor(b.src_color, src, dst, k, false), dst, factor(b.dst_color, src, dst, k, false));
  glm::vec4 a = blend_op(b.alpha_op, src, factor(b.src_alpha, src, dst, k, true), dst, factor(b.dst_alpha, src, dst, k, true));
  return glm::vec4(rgb.r, rgb.g, rgb.b, a.a);
}

// ---- the tile rasterizer ----

namespace {

std::atomic<bool> g_single_sample_fast_path{true};

struct Edges {
  int64_t A[3], B[3], C[3];  // E = A px + B py + C, C biased by the fill rule
  int64_t bias[3];
};

inline Edges make_edges(const SetupTriangle& t) {
  Edges e;
  for (int k = 0; k < 3; ++k) {
    int a = (k + 1) % 3, b = (k + 2) % 3;  // edge opposite vertex k
    int64_t dx = int64_t(t.x[b]) - t.x[a], dy = int64_t(t.y[b]) - t.y[a];
    e.A[k] = -dy;
    e.B[k] = dx;
    e.C[k] = dy * t.x[a] - dx * t.y[a];
    // Top-left rule (window y down, positive area): a top edge is horizontal with the interior below,
    // a left edge runs upwards. Samples exactly on other edges are outside.
    bool top_left = (dy == 0 && dx > 0) || dy < 0;
    e.bias[k] = top_left ? 0 : 1;
    e.C[k] -= e.bias[k];
  }
  return e;
}

// Colour-target formats with an inlined encoder; the rest go through encode_color.
enum class OutKind : uint8_t { Generic, RGBA8, RGBA8_SRGB, RGB10A2, RGBA16F };
inline OutKind out_kind(Format f) {
  switch (f) {
    case Format::RGBA8: return OutKind::RGBA8;
    case Format::RGBA8_SRGB: return OutKind::RGBA8_SRGB;
    case Format::RGB10A2: return OutKind::RGB10A2;
    case Format::RGBA16F: return OutKind::RGBA16F;
    default: return OutKind::Generic;
  }
}
inline void encode_out(OutKind k, Format f, const format_fast::SrgbTable* srgb, const glm::vec4& v, uint8_t* p) {
  switch (k) {
    case OutKind::RGBA8: return format_fast::encode_rgba8(v, p);
    case OutKind::RGBA8_SRGB: return format_fast::encode_rgba8_srgb(*srgb, v, p);
    case OutKind::RGB10A2: return format_fast::encode_rgb10a2(v, p);
    case OutKind::RGBA16F: return format_fast::encode_rgba16f(v, p);
    case OutKind::Generic: break;
  }
  encode_color(f, v, p);
}

// Depth value as the format stores it, so comparisons see the format's precision.
inline float quantize_depth(Format f, float z) {
  if (f == Format::D32F) return z;
  uint8_t tmp[4];
  encode_depth(f, z, tmp);
  return decode_depth(f, tmp);
}

// The depth/stencil target as one triangle uses it, with format and addressing resolved once. The two
// common depth formats are tested inline; others (S8) go through the generic encoders.
enum class DsKind : uint8_t { Generic, D32F, D24S8 };
struct DepthStencilUnit {
  DsKind kind = DsKind::Generic;
  Format format = Format::D32F;
  uint8_t* data = nullptr;
  size_t row_bytes = 0, texel_stride = 0, sample_bytes = 0;
  bool depth_test = false, depth_write = false, stencil = false;
  CompareOp depth_compare;
  StencilFace sf;

  DepthStencilUnit(const DrawState& d, bool front_facing) {
    const DepthStencilState& dss = d.pipeline.depth_stencil;
    depth_compare = dss.depth_compare;
    sf = front_facing ? dss.front : dss.back;
    if (!d.depth) return;
    format = d.depth->format();
    kind = format == Format::D32F ? DsKind::D32F : format == Format::D24S8 ? DsKind::D24S8 : DsKind::Generic;
    data = d.depth->data(0);
    sample_bytes = d.depth->texel_bytes();
    texel_stride = size_t(d.depth->samples()) * sample_bytes;
    row_bytes = size_t(d.depth->width()) * texel_stride;
    depth_test = format_info(format).has_depth && dss.depth_test;
    // As in Vulkan, GL and D3D, depth is written only when the depth test is enabled.
    depth_write = depth_test && dss.depth_write;
    stencil = format_info(format).has_stencil && dss.stencil_test;
  }
  bool active() const { return depth_test || stencil; }

  // Depth/stencil test of one sample; applies the stencil ops and the depth write. Inlined into every
  // caller: as a call it was 3% of a deferred frame.
  [[gnu::always_inline]] inline bool test(uint32_t x, uint32_t y, uint32_t s, float z) const {
    uint8_t* p = data + size_t(y) * row_bytes + size_t(x) * texel_stride + size_t(s) * sample_bytes;
    if (kind == DsKind::D32F) {  // no stencil aspect
      float stored;
      std::memcpy(&stored, p, 4);
      const bool zpass = !depth_test || compare_inline(depth_compare, z, stored);
      if (zpass && depth_write) std::memcpy(p, &z, 4);
      return zpass;
    }
    if (kind == DsKind::D24S8) {
      uint32_t word;
      std::memcpy(&word, p, 4);
      const uint8_t st = uint8_t(word >> 24);
      bool pass = true;
      if (stencil)
        pass = compare_u8(sf.compare, uint32_t(sf.reference & sf.compare_mask), uint32_t(st & sf.compare_mask));
      bool zpass = true;
      uint32_t code = 0;
      if (pass && depth_test) {
        code = d24_code(z);
        zpass = compare_inline(depth_compare, d24_value(code), d24_value(word & 0xFFFFFFu));
      }
      uint32_t nw = word;
      if (stencil) {
        const StencilOp op = !pass ? sf.fail : (!zpass ? sf.depth_fail : sf.pass);
        uint8_t ns = stencil_op(op, st, sf.reference);
        ns = uint8_t((st & ~sf.write_mask) | (ns & sf.write_mask));
        nw = (nw & 0xFFFFFFu) | (uint32_t(ns) << 24);
      }
      if (pass && zpass && depth_write) nw = (nw & 0xFF000000u) | code;
      if (nw != word) std::memcpy(p, &nw, 4);
      return pass && zpass;
    }
    bool pass = true;
    uint8_t st = 0;
    if (stencil) {
      st = decode_stencil(format, p);
      pass = compare_u8(sf.compare, uint32_t(sf.reference & sf.compare_mask), uint32_t(st & sf.compare_mask));
    }
    float zq = 0.0f;
    bool zpass = true;
    if (pass && depth_test) {
      zq = quantize_depth(format, z);
      zpass = compare(depth_compare, zq, decode_depth(format, p));
    }
    if (stencil) {
      StencilOp op = !pass ? sf.fail : (!zpass ? sf.depth_fail : sf.pass);
      uint8_t ns = stencil_op(op, st, sf.reference);
      ns = uint8_t((st & ~sf.write_mask) | (ns & sf.write_mask));
      if (ns != st) encode_stencil(format, ns, p);
    }
    if (pass && zpass && depth_write) encode_depth(format, z, p);
    return pass && zpass;
  }
};

// glm::clamp(v, 0, 1): max(v, 0) is (v < 0 ? 0 : v) and min(v, 1) is (1 < v ? 1 : v), NaN kept.
inline glm::vec4 clamp01(const glm::vec4& v) {
#if defined(__SSE4_1__)
  glm::vec4 r;
  _mm_storeu_ps(&r.x, _mm_min_ps(_mm_set1_ps(1.0f), _mm_max_ps(_mm_setzero_ps(), _mm_loadu_ps(&v.x))));
  return r;
#else
  return glm::clamp(v, 0.0f, 1.0f);
#endif
}

inline bool same_bits(const glm::vec4& a, const glm::vec4& b) {
#if defined(__SSE4_1__)
  const __m128i x = _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(&a.x)),
                                  _mm_loadu_si128(reinterpret_cast<const __m128i*>(&b.x)));
  return _mm_testz_si128(x, x);
#else
  return std::memcmp(&a, &b, sizeof(a)) == 0;
#endif
}

// A texel of `bytes` bytes, with the common 4-byte size as a plain move rather than a library call.
inline void copy_texel(uint8_t* dst, const uint8_t* src, uint32_t bytes) {
  if (bytes == 4) std::memcpy(dst, src, 4);
  else std::memcpy(dst, src, bytes);
}

// The colour targets as one triangle writes them: format fast path, addressing, write mode.
struct ColorTargets {
  struct Out {
    uint8_t* data;
    size_t row_bytes, texel_stride;
    uint32_t tb;
    Format format;
    OutKind kind;
    bool clamp_src, plain;
    // The last value a plain single-sample write encoded and its encoding: neighbouring pixels often
    // get the same colour (backgrounds, constant shaders), and the encoders are pure.
    bool has_last = false;
    glm::vec4 last_src;
    uint8_t last_enc[16];
  };
  Out outs[kMaxColorTargets];
  uint32_t count = 0;
  const format_fast::SrgbTable* srgb = nullptr;

  explicit ColorTargets(const DrawState& d) {
    if (!d.pipeline.fs) return;
    for (uint32_t rt = 0; rt < d.color_count; ++rt) {
      Texture* ct = d.colors[rt];
      const BlendTarget& bt = d.pipeline.blend[rt];
      Out& o = outs[rt];
      o.format = ct->format();
      o.kind = out_kind(o.format);
      o.tb = ct->texel_bytes();
      o.texel_stride = size_t(ct->samples()) * o.tb;
      o.row_bytes = size_t(ct->width(d.color_level[rt])) * o.texel_stride;
      o.data = ct->data(ct->offset(d.color_level[rt], d.color_layer[rt], 0, 0));
      o.clamp_src = !format_info(o.format).is_float;
      o.plain = !bt.enable && bt.write_mask == 0xF;
      if (o.kind == OutKind::RGBA8_SRGB && !srgb) srgb = &format_fast::srgb_table();
      count = rt + 1;
    }
  }

  // Whether every target is written plainly (no blending, all channels).
  bool all_plain() const {
    for (uint32_t rt = 0; rt < count; ++rt)
      if (!outs[rt].plain) return false;
    return true;
  }

  // The single-sample writes of a shaded quad's live lanes when all_plain(): write() for S == 1 with
  // the quad's addressing done once.
  [[gnu::always_inline]] inline void write_plain_single(const FragmentQuad& q, uint32_t live) {
    for (uint32_t rt = 0; rt < count; ++rt) {
      Out& o = outs[rt];
      uint8_t* quad = o.data + size_t(q.y) * o.row_bytes + size_t(q.x) * o.texel_stride;
      for (int lane = 0; lane < 4; ++lane) {
        if (!((live >> lane) & 1)) continue;
        uint8_t* p = quad + size_t(lane >> 1) * o.row_bytes + size_t(lane & 1) * o.texel_stride;
        const glm::vec4 src = o.clamp_src ? clamp01(q.color[rt][lane]) : q.color[rt][lane];
        if (o.has_last && same_bits(src, o.last_src)) {
          copy_texel(p, o.last_enc, o.tb);
          continue;
        }
        encode_out(o.kind, o.format, srgb, src, p);
        copy_texel(o.last_enc, p, o.tb);
        o.last_src = src;
        o.has_last = true;
      }
    }
  }

  // Colour writes and blending of a shaded quad, per surviving sample (lanes in `live`, their samples in
  // `pass_mask`).
  [[gnu::always_inline]] inline void write(const PipelineState& ps, const FragmentQuad& q, uint32_t live,
                                           const uint32_t pass_mask[4], uint32_t S, Counters& cnt) {
    for (uint32_t rt = 0; rt < count; ++rt) {
      const BlendTarget& bt = ps.blend[rt];
      if (bt.write_mask == 0) continue;
      Out& o = outs[rt];
      const Format cf = o.format;
      const uint32_t tb = o.tb;
      for (int lane = 0; lane < 4; ++lane) {
        if (!(live & (1u << lane))) continue;
        const uint32_t x = uint32_t(q.x + (lane & 1)), y = uint32_t(q.y + (lane >> 1));
        glm::vec4 src = q.color[rt][lane];
        if (o.clamp_src) src = clamp01(src);
        uint8_t* base = o.data + size_t(y) * o.row_bytes + size_t(x) * o.texel_stride;
        if (o.plain) {
          if (S == 1) {  // a single sample passed: write it in place
            if (o.has_last && same_bits(src, o.last_src)) {
              copy_texel(base, o.last_enc, tb);
              continue;
            }
            encode_out(o.kind, cf, srgb, src, base);
            copy_texel(o.last_enc, base, tb);
            o.last_src = src;
            o.has_last = true;
            continue;
          }
          uint8_t enc[16];
          encode_out(o.kind, cf, srgb, src, enc);
          for (uint32_t s = 0; s < S; ++s)
            if ((pass_mask[lane] >> s) & 1) std::memcpy(base + s * tb, enc, tb);
          continue;
        }
        const glm::vec4 k = o.clamp_src ? glm::clamp(ps.blend_constant, 0.0f, 1.0f) : ps.blend_constant;
        for (uint32_t s = 0; s < S; ++s) {
          if (!((pass_mask[lane] >> s) & 1)) continue;
          uint8_t* p = base + s * tb;
          glm::vec4 dst = decode_color(cf, p);
          glm::vec4 v = src;
          if (bt.enable) {
            v = blend(bt, src, dst, k);
            ++cnt.blend_ops;
          }
          for (int c = 0; c < 4; ++c)
            if (!((bt.write_mask >> c) & 1)) v[c] = dst[c];
          encode_out(o.kind, cf, srgb, v, p);
        }
      }
    }
  }
};

// What the quad events of a triangle say about its draw (QuadEvent::flags): opaque when nothing but the
// colour of the nearest surface survives a later quad over it, depth-ordered when the depth test orders
// surfaces and writes the nearest (what FPK, HSR and LRZ rely on).
uint32_t quad_flags(const DrawState& d, const DepthStencilUnit& ds, bool late) {
  uint32_t flags = 0;
  bool blends = false;
  for (uint32_t rt = 0; rt < d.color_count; ++rt) blends = blends || (d.pipeline.blend[rt].enable && d.pipeline.blend[rt].write_mask);
  if (!late && !blends) flags |= QuadEvent::kOpaque;
  const CompareOp op = ds.depth_compare;
  if (ds.depth_test && ds.depth_write && (op == CompareOp::Less || op == CompareOp::LessOrEqual || op == CompareOp::Greater ||
                                          op == CompareOp::GreaterOrEqual))
    flags |= QuadEvent::kDepthOrdered;
  return flags;
}

// Tells the tile's sink (the architecture models) which quad the next reads serve.
inline void report_quad(TileContext& tc, uint32_t flags, CompareOp op, int32_t qx, int32_t qy, uint32_t covered, uint32_t live,
                        const float* z) {
  QuadEvent e;
  e.x_px = uint32_t(qx), e.y_px = uint32_t(qy), e.covered = covered, e.live = live, e.flags = flags;
  if (flags & QuadEvent::kDepthOrdered) {
    const bool reversed = op == CompareOp::Greater || op == CompareOp::GreaterOrEqual;
    float lo = 2.0f, hi = -1.0f;
    for (int lane = 0; lane < 4; ++lane)
      if (covered & (1u << lane)) {
        const float v = reversed ? 1.0f - z[lane] : z[lane];
        lo = std::min(lo, v), hi = std::max(hi, v);
      }
    e.nearest = lo, e.farthest = hi;
  }
  tc.sampling.sink->on_quad(e, *tc.counters);
}

// The quads of a triangle's bounds inside a tile: [x0, x1] x [y0, y1], x0 and y0 even.
struct QuadBounds {
  int32_t x0, y0, x1, y1;      // the quads' corners: x0, y0 even
  int32_t px0, py0, px1, py1;  // pixels rasterized: the tile within the scissor, [px0, px1) x [py0, py1)
};

// Lanes of a quad inside the rasterized pixels (bit = lane; lane 1 is x + 1, lane 2 is y + 1). A quad's
// own corner (qx, qy) is never right of or below them; a scissor with an odd left or top edge drops
// its quads' first column or row.
inline uint32_t quad_cols_inside(int32_t qx, const QuadBounds& b) {
  return (qx >= b.px0 ? 0x5u : 0u) | (qx + 1 >= b.px0 && qx + 1 < b.px1 ? 0xAu : 0u);
}
inline uint32_t quad_rows_inside(int32_t qy, const QuadBounds& b) {
  return (qy >= b.py0 ? 0x3u : 0u) | (qy + 1 >= b.py0 && qy + 1 < b.py1 ? 0xCu : 0u);
}

FragmentQuad make_quad(const SetupTriangle& t, const DrawState& d, TileContext& tc) {
  FragmentQuad q;
  q.front_facing = t.front_facing;
  q.primitive_id = t.primitive;
  q.res = &d.res;
  q.sampling = &tc.sampling;
  q.counters = tc.counters;
  q.input_attachments = d.inputs;
  return q;
}

// Any sample count, one lane at a time.
void rasterize_general(const SetupTriangle& t, const DrawState& d, TileContext& tc, const QuadBounds& qb) {
  const ScreenTile& tile = tc.tile;
  const Edges e = make_edges(t);
  const PipelineState& ps = d.pipeline;
  const FragmentShader* fs = ps.fs;
  const DepthStencilUnit ds(d, t.front_facing);
  ColorTargets colors(d);
  const bool late = fs && (fs->may_discard() || fs->writes_depth());
  const uint32_t qflags = quad_flags(d, ds, late);
  const uint32_t S = d.samples;
  const uint8_t (*spos)[2] = sample_positions(S);
  const float inv_area = float(1.0 / double(t.area2));
  const float z0 = t.z[0], dz1 = t.z[1] - t.z[0], dz2 = t.z[2] - t.z[0];
  const int varyings = ps.vs->varying_count();
  constexpr uint32_t W = TileCounts::kStride;
  TileCounts& pc = *tc.pixels;
  Counters& cnt = *tc.counters;

  // Sample offsets from the pixel centre in 1/256 px.
  int64_t soff_x[8], soff_y[8];
  for (uint32_t s = 0; s < S; ++s) {
    soff_x[s] = int64_t(spos[s][0]) * 16 - 128;
    soff_y[s] = int64_t(spos[s][1]) * 16 - 128;
  }
  const int64_t step = kSubpixelOne;
  // Edge increments for one pixel right / down and one quad right, hoisted out of the loops.
  int64_t step_x[3], step_y[3], quad_x[3];
  for (int k = 0; k < 3; ++k) {
    step_x[k] = e.A[k] * step;
    step_y[k] = e.B[k] * step;
    quad_x[k] = e.A[k] * 2 * step;
  }

  FragmentQuad q = make_quad(t, d, tc);
  for (int32_t qy = qb.y0; qy <= qb.y1; qy += 2) {
    const int64_t py = int64_t(qy) * step + step / 2;
    int64_t row[3];
    for (int k = 0; k < 3; ++k) row[k] = e.A[k] * (int64_t(qb.x0) * step + step / 2) + e.B[k] * py + e.C[k];
    // Lanes of this quad row inside the tile and the scissor.
    const uint32_t row_inside = quad_rows_inside(qy, qb);
    for (int32_t qx = qb.x0; qx <= qb.x1; qx += 2) {
      int64_t lane_e[4][3];
      for (int k = 0; k < 3; ++k) {
        lane_e[0][k] = row[k];
        lane_e[1][k] = row[k] + step_x[k];
        lane_e[2][k] = row[k] + step_y[k];
        lane_e[3][k] = row[k] + step_x[k] + step_y[k];
        row[k] += quad_x[k];
      }
      const uint32_t inside = quad_cols_inside(qx, qb) & row_inside;
      // Coverage of the four lanes, per sample.
      uint32_t cov[4] = {0, 0, 0, 0};
      uint32_t any = 0;
      if (S == 1) {
        for (int lane = 0; lane < 4; ++lane) {
          const uint32_t m = uint32_t((lane_e[lane][0] | lane_e[lane][1] | lane_e[lane][2]) >= 0) & (inside >> lane);
          cov[lane] = m;
          any |= m << lane;
        }
      } else {
        for (int lane = 0; lane < 4; ++lane) {
          if (!((inside >> lane) & 1)) continue;
          uint32_t m = 0;
          for (uint32_t s = 0; s < S; ++s) {
            int64_t a = lane_e[lane][0] + e.A[0] * soff_x[s] + e.B[0] * soff_y[s];
            int64_t b = lane_e[lane][1] + e.A[1] * soff_x[s] + e.B[1] * soff_y[s];
            int64_t c = lane_e[lane][2] + e.A[2] * soff_x[s] + e.B[2] * soff_y[s];
            if ((a | b | c) >= 0) m |= 1u << s;
          }
          cov[lane] = m;
          if (m) any |= 1u << lane;
        }
      }
      if (!any) continue;

      // Barycentrics at the pixel centres (unbiased edge values), depth per sample.
      float b1[4], b2[4];
      for (int lane = 0; lane < 4; ++lane) {
        b1[lane] = float(lane_e[lane][1] + e.bias[1]) * inv_area;
        b2[lane] = float(lane_e[lane][2] + e.bias[2]) * inv_area;
      }
      auto sample_depth = [&](int lane, uint32_t s) -> float {
        if (S == 1) return std::clamp(z0 + b1[lane] * dz1 + b2[lane] * dz2, 0.0f, 1.0f);
        float s1 = float(lane_e[lane][1] + e.bias[1] + e.A[1] * soff_x[s] + e.B[1] * soff_y[s]) * inv_area;
        float s2 = float(lane_e[lane][2] + e.bias[2] + e.A[2] * soff_x[s] + e.B[2] * soff_y[s]) * inv_area;
        return std::clamp(z0 + s1 * dz1 + s2 * dz2, 0.0f, 1.0f);
      };
      auto ds_test = [&](int lane, uint32_t s, float z) {
        return ds.test(uint32_t(qx + (lane & 1)), uint32_t(qy + (lane >> 1)), s, z);
      };

      const uint32_t px_base = uint32_t(qy - int32_t(tile.y0)) * W + uint32_t(qx - int32_t(tile.x0));
      cnt.fragments_rasterized += std::popcount(any);
      for (int lane = 0; lane < 4; ++lane)
        if (any & (1u << lane)) ++pc.rasterized[px_base + (lane >> 1) * W + (lane & 1)];

      uint32_t pass_mask[4] = {cov[0], cov[1], cov[2], cov[3]};
      uint32_t live = any;
      if (!late && ds.active()) {
        live = 0;
        for (int lane = 0; lane < 4; ++lane) {
          uint32_t m = 0;
          for (uint32_t s = 0; s < S; ++s)
            if ((cov[lane] >> s) & 1)
              if (ds_test(lane, s, sample_depth(lane, s))) m |= 1u << s;
          pass_mask[lane] = m;
          if (m) live |= 1u << lane;
        }
        if (!live) continue;
      }

      if (fs) {
        // Perspective-correct interpolation at the pixel centres of all four lanes (helpers too).
        q.x = qx;
        q.y = qy;
        q.live = live;
        q.discarded = 0;
        float w0[4], w1[4], w2[4];
        for (int lane = 0; lane < 4; ++lane) {
          float b0 = 1.0f - b1[lane] - b2[lane];
          float p0 = b0 * t.inv_w[0], p1 = b1[lane] * t.inv_w[1], p2 = b2[lane] * t.inv_w[2];
          float sum = p0 + p1 + p2;
          float inv = sum != 0.0f ? 1.0f / sum : 0.0f;
          w0[lane] = p0 * inv; w1[lane] = p1 * inv; w2[lane] = p2 * inv;
          q.frag_z[lane] = std::clamp(z0 + b1[lane] * dz1 + b2[lane] * dz2, 0.0f, 1.0f);
          q.depth_out[lane] = q.frag_z[lane];
        }
        const float* va = t.v[0]->varyings;
        const float* vb = t.v[1]->varyings;
        const float* vc = t.v[2]->varyings;
        for (int i = 0; i < varyings; ++i)
          for (int lane = 0; lane < 4; ++lane)
            q.varyings[i][lane] = w0[lane] * va[i] + w1[lane] * vb[i] + w2[lane] * vc[i];
        if (tc.sampling.sink) report_quad(tc, qflags, ds.depth_compare, qx, qy, any, live, q.frag_z);
        fs->run(q);
        ++cnt.quads;
        cnt.fragments_shaded += std::popcount(live);
        cnt.helper_invocations += 4 - std::popcount(live);
        for (int lane = 0; lane < 4; ++lane)
          if (live & (1u << lane)) ++pc.shaded[px_base + (lane >> 1) * W + (lane & 1)];
      }

      if (late) {
        live &= ~q.discarded;
        uint32_t passed = 0;
        for (int lane = 0; lane < 4; ++lane) {
          if (!(live & (1u << lane))) { pass_mask[lane] = 0; continue; }
          uint32_t m = cov[lane];
          if (ds.active()) {
            m = 0;
            for (uint32_t s = 0; s < S; ++s) {
              if (!((cov[lane] >> s) & 1)) continue;
              float z = fs->writes_depth() ? std::clamp(q.depth_out[lane], 0.0f, 1.0f) : sample_depth(lane, s);
              if (ds_test(lane, s, z)) m |= 1u << s;
            }
          }
          pass_mask[lane] = m;
          if (m) passed |= 1u << lane;
        }
        live = passed;
      }
      if (!live) continue;
      cnt.fragments_depth_passed += std::popcount(live);
      for (int lane = 0; lane < 4; ++lane)
        if (live & (1u << lane)) ++pc.depth_passed[px_base + (lane >> 1) * W + (lane & 1)];
      if (!fs) continue;
      colors.write(ps, q, live, pass_mask, S, cnt);
    }
  }
}

#if defined(__AVX2__) && defined(__FMA__)

// One bit of `mask` per lane, in that lane's sign bit (for blendv).
inline __m128 lane_select(uint32_t mask) {
  return _mm_castsi128_ps(_mm_sllv_epi32(_mm_set1_epi32(int(mask)), _mm_setr_epi32(31, 30, 29, 28)));
}

inline __m128 compare_ps(CompareOp op, __m128 a, __m128 b) {
  switch (op) {
    case CompareOp::Never: return _mm_setzero_ps();
    case CompareOp::Less: return _mm_cmp_ps(a, b, _CMP_LT_OQ);
    case CompareOp::Equal: return _mm_cmp_ps(a, b, _CMP_EQ_OQ);
    case CompareOp::LessOrEqual: return _mm_cmp_ps(a, b, _CMP_LE_OQ);
    case CompareOp::Greater: return _mm_cmp_ps(a, b, _CMP_GT_OQ);
    case CompareOp::NotEqual: return _mm_cmp_ps(a, b, _CMP_NEQ_UQ);  // true for NaN, as a != b
    case CompareOp::GreaterOrEqual: return _mm_cmp_ps(a, b, _CMP_GE_OQ);
    case CompareOp::Always: break;
  }
  return _mm_castsi128_ps(_mm_set1_epi32(-1));
}

// std::clamp(v, 0, 1) per lane, NaN kept: min returns its second operand when either is NaN.
inline __m128 clamp01_ps(__m128 v) { return _mm_max_ps(_mm_setzero_ps(), _mm_min_ps(_mm_set1_ps(1.0f), v)); }

// Adds each lane's bit of `mask` to its pixel's count in a tile plane, both rows' pairs at once (a quad
// of the tile lies inside the tile's planes even where it leaves the viewport).
inline void add_lanes(uint32_t* plane, uint32_t base, uint32_t mask) {
  constexpr uint32_t W = TileCounts::kStride;
  const __m128i inc = _mm_and_si128(_mm_srlv_epi32(_mm_set1_epi32(int(mask)), _mm_setr_epi32(0, 1, 2, 3)), _mm_set1_epi32(1));
  __m128i* top = reinterpret_cast<__m128i*>(plane + base);
  __m128i* bottom = reinterpret_cast<__m128i*>(plane + base + W);
  _mm_storel_epi64(top, _mm_add_epi32(_mm_loadl_epi64(top), inc));
  _mm_storel_epi64(bottom, _mm_add_epi32(_mm_loadl_epi64(bottom), _mm_unpackhi_epi64(inc, inc)));
}

// Single-sample triangles with the four lanes of a quad in SIMD registers: edge values as exact doubles
// (window coordinates lie inside the guard band and viewports below 2^15 px, so every edge value is below
// 2^50 and sums of them are exact), barycentrics, depth, 1/w and varyings four lanes at a time, and the
// D32F test of a whole quad. Every value is computed with the operations (and FMA contractions) of
// rasterize_general, lane for lane.
// What a single-sample triangle's rasterization needs of its draw and facing, made once for a tile's run
// of triangles that share them (a 1M-triangle frame averages under one quad a triangle, so this set-up
// was most of the work per triangle).
struct SingleSampleDraw {
  const PipelineState& ps;
  const FragmentShader* fs;
  const DepthStencilUnit ds;
  ColorTargets colors;  // its last-encoded colours carry across triangles: the encoders are pure
  bool late, late_depth, early, early_d32f, plain;
  uint32_t qflags;
  int varyings;
  FragmentQuad q;

  SingleSampleDraw(const DrawState& d, bool front_facing, TileContext& tc)
      : ps(d.pipeline), fs(ps.fs), ds(d, front_facing), colors(d) {
    late = fs && (fs->may_discard() || fs->writes_depth());
    late_depth = late && fs->writes_depth();
    qflags = quad_flags(d, ds, late);
    early = !late && ds.active();
    early_d32f = early && ds.kind == DsKind::D32F;
    plain = colors.all_plain();
    varyings = ps.vs->varying_count();
    q.res = &d.res;
    q.sampling = &tc.sampling;
    q.counters = tc.counters;
    q.input_attachments = d.inputs;
  }
};

void rasterize_single_sample(const SetupTriangle& t, SingleSampleDraw& sd, TileContext& tc, const QuadBounds& qb) {
  const ScreenTile& tile = tc.tile;
  const Edges e = make_edges(t);
  const PipelineState& ps = sd.ps;
  const FragmentShader* fs = sd.fs;
  const DepthStencilUnit& ds = sd.ds;
  ColorTargets& colors = sd.colors;
  const bool late = sd.late, late_depth = sd.late_depth;
  const uint32_t qflags = sd.qflags;
  const bool early = sd.early, early_d32f = sd.early_d32f, plain = sd.plain;
  const int varyings = sd.varyings;
  TileCounts& pc = *tc.pixels;
  Counters& cnt = *tc.counters;

  const __m128 inv_area = _mm_set1_ps(float(1.0 / double(t.area2)));
  const __m128 z0 = _mm_set1_ps(t.z[0]), dz1 = _mm_set1_ps(t.z[1] - t.z[0]), dz2 = _mm_set1_ps(t.z[2] - t.z[0]);
  const __m128 iw0 = _mm_set1_ps(t.inv_w[0]), iw1 = _mm_set1_ps(t.inv_w[1]), iw2 = _mm_set1_ps(t.inv_w[2]);
  const __m128 one = _mm_set1_ps(1.0f);
  const __m256d bias1 = _mm256_set1_pd(double(e.bias[1])), bias2 = _mm256_set1_pd(double(e.bias[2]));
  const int64_t step = kSubpixelOne;
  __m256d quad_x[3];
  for (int k = 0; k < 3; ++k) quad_x[k] = _mm256_set1_pd(double(e.A[k] * 2 * step));
  const float* va = t.v[0]->varyings;
  const float* vb = t.v[1]->varyings;
  const float* vc = t.v[2]->varyings;

  FragmentQuad& q = sd.q;
  q.front_facing = t.front_facing;
  q.primitive_id = t.primitive;
  for (int32_t qy = qb.y0; qy <= qb.y1; qy += 2) {
    const int64_t py = int64_t(qy) * step + step / 2;
    // Edge values of the row's first quad, lanes as in FragmentQuad.
    __m256d edge[3];
    for (int k = 0; k < 3; ++k) {
      const int64_t r = e.A[k] * (int64_t(qb.x0) * step + step / 2) + e.B[k] * py + e.C[k];
      const int64_t sx = e.A[k] * step, sy = e.B[k] * step;
      edge[k] = _mm256_setr_pd(double(r), double(r + sx), double(r + sy), double(r + sx + sy));
    }
    // Lanes of this quad row inside the tile and the scissor.
    const uint32_t row_inside = quad_rows_inside(qy, qb);
    for (int32_t qx = qb.x0; qx <= qb.x1; qx += 2) {
      const __m256d e0 = edge[0], e1 = edge[1], e2 = edge[2];
      for (int k = 0; k < 3; ++k) edge[k] = _mm256_add_pd(edge[k], quad_x[k]);
      const uint32_t inside = quad_cols_inside(qx, qb) & row_inside;
      // A lane is covered when no edge value is negative (no sign bit set in their OR).
      const uint32_t any = ~uint32_t(_mm256_movemask_pd(_mm256_or_pd(_mm256_or_pd(e0, e1), e2))) & inside;
      if (!any) continue;
      const bool whole = inside == 0xFu;

      // Barycentrics at the pixel centres (unbiased edge values; one rounding to float, as from int64).
      const __m128 b1 = _mm_mul_ps(_mm256_cvtpd_ps(_mm256_add_pd(e1, bias1)), inv_area);
      const __m128 b2 = _mm_mul_ps(_mm256_cvtpd_ps(_mm256_add_pd(e2, bias2)), inv_area);
      const __m128 z = clamp01_ps(_mm_fmadd_ps(b2, dz2, _mm_fmadd_ps(b1, dz1, z0)));
      alignas(16) float zl[4];
      _mm_store_ps(zl, z);

      const uint32_t px_base = uint32_t(qy - int32_t(tile.y0)) * TileCounts::kStride + uint32_t(qx - int32_t(tile.x0));
      cnt.fragments_rasterized += std::popcount(any);
      add_lanes(pc.rasterized, px_base, any);

      uint32_t live = any;
      if (early) {
        if (early_d32f && whole) {
          float* top = reinterpret_cast<float*>(ds.data + size_t(qy) * ds.row_bytes + size_t(qx) * 4);
          float* bottom = reinterpret_cast<float*>(reinterpret_cast<uint8_t*>(top) + ds.row_bytes);
          const __m128 stored = _mm_loadh_pi(_mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(top)),
                                             reinterpret_cast<const __m64*>(bottom));
          live = uint32_t(_mm_movemask_ps(compare_ps(ds.depth_compare, z, stored))) & any;
          if (live && ds.depth_write) {
            const __m128 merged = _mm_blendv_ps(stored, z, lane_select(live));
            _mm_storel_pi(reinterpret_cast<__m64*>(top), merged);
            _mm_storeh_pi(reinterpret_cast<__m64*>(bottom), merged);
          }
        } else {
          live = 0;
          for (int lane = 0; lane < 4; ++lane)
            if ((any >> lane) & 1)
              if (ds.test(uint32_t(qx + (lane & 1)), uint32_t(qy + (lane >> 1)), 0, zl[lane])) live |= 1u << lane;
        }
        if (!live) {
          if (fs && tc.sampling.sink) report_quad(tc, qflags, ds.depth_compare, qx, qy, any, 0, zl);
          continue;
        }
      }

      if (fs) {
        // Perspective-correct interpolation at the pixel centres of all four lanes (helpers too).
        q.x = qx;
        q.y = qy;
        q.live = live;
        q.discarded = 0;
        const __m128 p0 = _mm_mul_ps(_mm_sub_ps(_mm_sub_ps(one, b1), b2), iw0);
        const __m128 p1 = _mm_mul_ps(b1, iw1), p2 = _mm_mul_ps(b2, iw2);
        const __m128 sum = _mm_add_ps(_mm_add_ps(p0, p1), p2);
        // sum != 0 ? 1 / sum : 0 (NaN != 0, as the unordered compare says)
        const __m128 inv = _mm_and_ps(_mm_cmp_ps(sum, _mm_setzero_ps(), _CMP_NEQ_UQ), _mm_div_ps(one, sum));
        const __m128 w0 = _mm_mul_ps(p0, inv), w1 = _mm_mul_ps(p1, inv), w2 = _mm_mul_ps(p2, inv);
        _mm_storeu_ps(q.frag_z, z);
        _mm_storeu_ps(q.depth_out, z);
        for (int i = 0; i < varyings; ++i) {
          const __m128 v = _mm_fmadd_ps(w2, _mm_set1_ps(vc[i]),
                                        _mm_fmadd_ps(w0, _mm_set1_ps(va[i]), _mm_mul_ps(w1, _mm_set1_ps(vb[i]))));
          _mm_storeu_ps(q.varyings[i], v);
        }
        if (tc.sampling.sink) report_quad(tc, qflags, ds.depth_compare, qx, qy, any, live, zl);
        fs->run(q);
        ++cnt.quads;
        cnt.fragments_shaded += std::popcount(live);
        cnt.helper_invocations += 4 - std::popcount(live);
        add_lanes(pc.shaded, px_base, live);
      }

      if (late) {
        live &= ~q.discarded;
        if (ds.active()) {
          uint32_t passed = 0;
          for (int lane = 0; lane < 4; ++lane) {
            if (!((live >> lane) & 1)) continue;
            const float zs = late_depth ? std::clamp(q.depth_out[lane], 0.0f, 1.0f) : zl[lane];
            if (ds.test(uint32_t(qx + (lane & 1)), uint32_t(qy + (lane >> 1)), 0, zs)) passed |= 1u << lane;
          }
          live = passed;
        }
      }
      if (!live) continue;
      cnt.fragments_depth_passed += std::popcount(live);
      add_lanes(pc.depth_passed, px_base, live);
      if (!fs) continue;
      if (plain) {
        colors.write_plain_single(q, live);
        continue;
      }
      const uint32_t pass_mask[4] = {live & 1u, (live >> 1) & 1u, (live >> 2) & 1u, live >> 3};
      colors.write(ps, q, live, pass_mask, 1, cnt);
    }
  }
}

#endif

}  // namespace

void set_single_sample_fast_path(bool enabled) { g_single_sample_fast_path.store(enabled, std::memory_order_relaxed); }

namespace {

QuadBounds quad_bounds(const SetupTriangle& t, const DrawState& d, const ScreenTile& tile) {
  QuadBounds qb;
  qb.x0 = std::max<int32_t>(t.bx0, int32_t(tile.x0)) & ~1;
  qb.y0 = std::max<int32_t>(t.by0, int32_t(tile.y0)) & ~1;
  qb.x1 = std::min<int32_t>(t.bx1, int32_t(tile.x1) - 1);
  qb.y1 = std::min<int32_t>(t.by1, int32_t(tile.y1) - 1);
  qb.px0 = std::max<int32_t>(int32_t(tile.x0), d.scissor_x0);
  qb.py0 = std::max<int32_t>(int32_t(tile.y0), d.scissor_y0);
  qb.px1 = std::min<int32_t>(int32_t(tile.x1), d.scissor_x1);
  qb.py1 = std::min<int32_t>(int32_t(tile.y1), d.scissor_y1);
  return qb;
}

}  // namespace

void rasterize_tile(const SetupTriangle* const* tris, size_t count, const std::deque<DrawState>& draws, TileContext& tc) {
#if defined(__AVX2__) && defined(__FMA__)
  const bool fast = g_single_sample_fast_path.load(std::memory_order_relaxed);
  // The state of the run of triangles being rasterized: same draw, same facing.
  std::optional<SingleSampleDraw> sd;
  uint32_t sd_draw = 0;
  bool sd_front = false;
#endif
  for (size_t k = 0; k < count; ++k) {
    // Most triangles cover under one quad, so their own loads (the triangle, then its vertices' varyings)
    // missed the cache on every one: ask for them a few triangles ahead.
    if (k + 16 < count) {
      const char* ahead = reinterpret_cast<const char*>(tris[k + 16]);
      __builtin_prefetch(ahead);
      __builtin_prefetch(ahead + sizeof(SetupTriangle) - 1);
    }
    if (k + 8 < count)
      for (const VertexOutput* v : tris[k + 8]->v) __builtin_prefetch(v->varyings);
    const SetupTriangle& t = *tris[k];
    const DrawState& d = draws[t.draw];
    const QuadBounds qb = quad_bounds(t, d, tc.tile);
    if (qb.x0 > qb.x1 || qb.y0 > qb.y1) continue;
#if defined(__AVX2__) && defined(__FMA__)
    if (d.samples == 1 && fast) {
      if (!sd || sd_draw != t.draw || sd_front != t.front_facing) {
        sd.reset();
        sd.emplace(d, t.front_facing, tc);
        sd_draw = t.draw;
        sd_front = t.front_facing;
      }
      rasterize_single_sample(t, *sd, tc, qb);
      continue;
    }
#endif
    rasterize_general(t, d, tc, qb);
  }
}

void resolve_msaa(const Texture& src, Texture& dst, uint32_t width, uint32_t height) {
  const uint32_t S = src.samples();
  if (dst.samples() != 1) throw InputError("resolve target '" + dst.desc().name + "' must be single-sampled");
  if (is_depth_stencil(src.format())) {
    // Depth resolves take sample 0 (VK_RESOLVE_MODE_SAMPLE_ZERO_BIT).
    tbb::parallel_for(uint32_t(0), height, [&](uint32_t y) {
      for (uint32_t x = 0; x < width; ++x)
        std::memcpy(dst.data(dst.offset(0, 0, x, y)), src.data(src.offset(0, 0, x, y, 0)), src.texel_bytes());
    });
    return;
  }
  tbb::parallel_for(uint32_t(0), height, [&](uint32_t y) {
    for (uint32_t x = 0; x < width; ++x) {
      glm::vec4 sum(0.0f);
      for (uint32_t s = 0; s < S; ++s) sum += src.load(0, 0, x, y, s);
      dst.store(0, 0, x, y, 0, sum / float(S));
    }
  });
}

}  // namespace tessera
