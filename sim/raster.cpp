// Vertex stage, clipping, culling, fixed-point triangle setup and the per-tile rasterizer with early and
// late depth/stencil, quad shading with helper lanes, blending and MSAA.
#include "raster.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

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

uint64_t count_vertex_cache_misses(const uint32_t* indices, uint32_t count, uint32_t vertex_count) {
  // FIFO semantics: a vertex is cached iff it was inserted among the last N insertions.
  std::vector<uint64_t> inserted_at(vertex_count, 0);  // 1-based insertion number, 0 = never
  uint64_t insertions = 0, misses = 0;
  for (uint32_t i = 0; i < count; ++i) {
    uint64_t& at = inserted_at[indices[i]];
    if (at == 0 || insertions - at >= kVertexCacheEntries) {
      ++misses;
      at = ++insertions;
    }
  }
  return misses;
}

void shade_vertices(const DrawState& d, const FetchSource* fetch, uint32_t instance, VertexArray& out,
                    WindowArray& window) {
  const VertexShader* vs = d.pipeline.vs;
  window.resize(out.size());
  const Viewport vp = make_viewport(d);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, out.size(), 2048), [&](const tbb::blocked_range<size_t>& r) {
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
  });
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
  uint32_t draw_index;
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
    int32_t minx = std::min({t.x[0], t.x[1], t.x[2]}) >> kSubpixelBits;
    int32_t maxx = std::max({t.x[0], t.x[1], t.x[2]}) >> kSubpixelBits;
    int32_t miny = std::min({t.y[0], t.y[1], t.y[2]}) >> kSubpixelBits;
    int32_t maxy = std::max({t.y[0], t.y[1], t.y[2]}) >> kSubpixelBits;
    minx = std::max(minx, 0); miny = std::max(miny, 0);
    maxx = std::min(maxx, int32_t(d.width) - 1); maxy = std::min(maxy, int32_t(d.height) - 1);
    if (minx > maxx || miny > maxy) return true;  // rasterized, but it covers no pixel of the viewport
    t.bx0 = int16_t(minx); t.by0 = int16_t(miny); t.bx1 = int16_t(maxx); t.by1 = int16_t(maxy);
    out.push_back(t);
    return true;
  }
};

}  // namespace

void setup_primitives(const DrawState& d, uint32_t draw_index, const uint32_t* indices, uint32_t triangles,
                      const VertexArray& vertices, const WindowArray& window,
                      std::deque<std::deque<VertexOutput>>& clip_store, TriangleStore& out, Counters& counters) {
  constexpr uint32_t kChunk = 8192;  // small enough that a draw of ten thousand triangles still runs in parallel
  const uint32_t chunks = (triangles + kChunk - 1) / kChunk;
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
      o.reserve(std::min(kChunk, triangles - ch * kChunk));
      SetupEmitter em{d, draw_index, o, g};
      const uint32_t t_end = std::min(triangles, (ch + 1) * kChunk);
      for (uint32_t t = ch * kChunk; t < t_end; ++t) {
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

struct DepthAccess {
  Texture* tex = nullptr;
  Format format = Format::D32F;
  bool has_depth = false, has_stencil = false;
};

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

}  // namespace

void rasterize_in_tile(const SetupTriangle& t, const DrawState& d, TileContext& tc) {
  const ScreenTile& tile = tc.tile;
  int32_t x0 = std::max<int32_t>(t.bx0, int32_t(tile.x0)) & ~1;
  int32_t y0 = std::max<int32_t>(t.by0, int32_t(tile.y0)) & ~1;
  int32_t x1 = std::min<int32_t>(t.bx1, int32_t(tile.x1) - 1);
  int32_t y1 = std::min<int32_t>(t.by1, int32_t(tile.y1) - 1);
  if (x0 > x1 || y0 > y1) return;

  const Edges e = make_edges(t);
  const PipelineState& ps = d.pipeline;
  const FragmentShader* fs = ps.fs;
  const DepthStencilState& dss = ps.depth_stencil;
  DepthAccess da;
  if (d.depth) {
    da.tex = d.depth;
    da.format = d.depth->format();
    da.has_depth = format_info(da.format).has_depth;
    da.has_stencil = format_info(da.format).has_stencil;
  }
  // The two common depth formats are tested inline with addressing resolved here; others (S8) go
  // through the generic encoders.
  enum class DsKind : uint8_t { Generic, D32F, D24S8 };
  DsKind ds_kind = DsKind::Generic;
  uint8_t* ds_data = nullptr;
  size_t ds_row = 0, ds_stride = 0, ds_bytes = 0;
  if (d.depth) {
    ds_kind = da.format == Format::D32F ? DsKind::D32F : da.format == Format::D24S8 ? DsKind::D24S8 : DsKind::Generic;
    ds_data = d.depth->data(0);
    ds_bytes = d.depth->texel_bytes();
    ds_stride = size_t(d.depth->samples()) * ds_bytes;
    ds_row = size_t(d.depth->width()) * ds_stride;
  }
  const bool depth_test = da.has_depth && dss.depth_test;
  // As in Vulkan, GL and D3D, depth is written only when the depth test is enabled.
  const bool depth_write = depth_test && dss.depth_write;
  const bool stencil = da.has_stencil && dss.stencil_test;
  const bool late = fs && (fs->may_discard() || fs->writes_depth());
  const StencilFace& sf = t.front_facing ? dss.front : dss.back;
  const uint32_t S = d.samples;
  const uint8_t (*spos)[2] = sample_positions(S);
  const float inv_area = float(1.0 / double(t.area2));
  const float z0 = t.z[0], dz1 = t.z[1] - t.z[0], dz2 = t.z[2] - t.z[0];
  const int varyings = ps.vs->varying_count();
  const uint32_t W = d.width;
  PixelCounts& pc = *tc.pixels;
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

  // Colour targets resolved once per triangle: format fast path, addressing, write mode.
  struct ColorOut {
    uint8_t* data;
    size_t row_bytes, texel_stride;
    uint32_t tb;
    Format format;
    OutKind kind;
    bool clamp_src, plain;
  };
  ColorOut outs[kMaxColorTargets];
  uint32_t out_count = 0;
  const format_fast::SrgbTable* srgb = nullptr;
  if (fs) {
    for (uint32_t rt = 0; rt < d.color_count; ++rt) {
      Texture* ct = d.colors[rt];
      const BlendTarget& bt = ps.blend[rt];
      ColorOut& o = outs[rt];
      o.format = ct->format();
      o.kind = out_kind(o.format);
      o.tb = ct->texel_bytes();
      o.texel_stride = size_t(ct->samples()) * o.tb;
      o.row_bytes = size_t(ct->width()) * o.texel_stride;
      o.data = ct->data(0);
      o.clamp_src = !format_info(o.format).is_float;
      o.plain = !bt.enable && bt.write_mask == 0xF;
      if (o.kind == OutKind::RGBA8_SRGB && !srgb) srgb = &format_fast::srgb_table();
      out_count = rt + 1;
    }
  }

  FragmentQuad q;
  q.front_facing = t.front_facing;
  q.primitive_id = t.primitive;
  q.res = &d.res;
  q.sampling = &tc.sampling;
  q.counters = &cnt;
  q.input_attachments = d.inputs;

  for (int32_t qy = y0; qy <= y1; qy += 2) {
    const int64_t py = int64_t(qy) * step + step / 2;
    int64_t row[3];
    for (int k = 0; k < 3; ++k) row[k] = e.A[k] * (int64_t(x0) * step + step / 2) + e.B[k] * py + e.C[k];
    // Lanes of this quad row inside the tile (only the last row of an odd-sized viewport loses some).
    const uint32_t row_inside = uint32_t(qy + 1) >= tile.y1 ? 0x3u : 0xFu;
    for (int32_t qx = x0; qx <= x1; qx += 2) {
      int64_t lane_e[4][3];
      for (int k = 0; k < 3; ++k) {
        lane_e[0][k] = row[k];
        lane_e[1][k] = row[k] + step_x[k];
        lane_e[2][k] = row[k] + step_y[k];
        lane_e[3][k] = row[k] + step_x[k] + step_y[k];
        row[k] += quad_x[k];
      }
      const uint32_t inside = uint32_t(qx + 1) >= tile.x1 ? (row_inside & 0x5u) : row_inside;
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

      // Depth/stencil test of one sample; applies stencil ops and the depth write when `commit`.
      // Inlined into both callers: as a call it was 3% of a deferred frame.
      auto ds_test = [&](int lane, uint32_t s, float z, bool commit) __attribute__((always_inline)) -> bool {
        const uint32_t x = uint32_t(qx + (lane & 1)), y = uint32_t(qy + (lane >> 1));
        uint8_t* p = ds_data + size_t(y) * ds_row + size_t(x) * ds_stride + size_t(s) * ds_bytes;
        if (ds_kind == DsKind::D32F) {  // no stencil aspect
          float stored;
          std::memcpy(&stored, p, 4);
          const bool zpass = !depth_test || compare_inline(dss.depth_compare, z, stored);
          if (commit && zpass && depth_write) std::memcpy(p, &z, 4);
          return zpass;
        }
        if (ds_kind == DsKind::D24S8) {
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
            zpass = compare_inline(dss.depth_compare, d24_value(code), d24_value(word & 0xFFFFFFu));
          }
          if (commit) {
            uint32_t nw = word;
            if (stencil) {
              const StencilOp op = !pass ? sf.fail : (!zpass ? sf.depth_fail : sf.pass);
              uint8_t ns = stencil_op(op, st, sf.reference);
              ns = uint8_t((st & ~sf.write_mask) | (ns & sf.write_mask));
              nw = (nw & 0xFFFFFFu) | (uint32_t(ns) << 24);
            }
            if (pass && zpass && depth_write) nw = (nw & 0xFF000000u) | code;
            if (nw != word) std::memcpy(p, &nw, 4);
          }
          return pass && zpass;
        }
        bool pass = true;
        uint8_t st = 0;
        if (stencil) {
          st = decode_stencil(da.format, p);
          pass = compare_u8(sf.compare, uint32_t(sf.reference & sf.compare_mask), uint32_t(st & sf.compare_mask));
        }
        float zq = 0.0f;
        bool zpass = true;
        if (pass && depth_test) {
          zq = quantize_depth(da.format, z);
          zpass = compare(dss.depth_compare, zq, decode_depth(da.format, p));
        }
        if (commit) {
          if (stencil) {
            StencilOp op = !pass ? sf.fail : (!zpass ? sf.depth_fail : sf.pass);
            uint8_t ns = stencil_op(op, st, sf.reference);
            ns = uint8_t((st & ~sf.write_mask) | (ns & sf.write_mask));
            if (ns != st) encode_stencil(da.format, ns, p);
          }
          if (pass && zpass && depth_write) encode_depth(da.format, z, p);
        }
        return pass && zpass;
      };

      const uint32_t px_base = uint32_t(qy) * W + uint32_t(qx);
      cnt.fragments_rasterized += std::popcount(any);
      for (int lane = 0; lane < 4; ++lane)
        if (any & (1u << lane)) ++pc.rasterized[px_base + (lane >> 1) * W + (lane & 1)];

      uint32_t pass_mask[4] = {cov[0], cov[1], cov[2], cov[3]};
      uint32_t live = any;
      if (!late && (depth_test || stencil)) {
        live = 0;
        for (int lane = 0; lane < 4; ++lane) {
          uint32_t m = 0;
          for (uint32_t s = 0; s < S; ++s)
            if ((cov[lane] >> s) & 1)
              if (ds_test(lane, s, sample_depth(lane, s), true)) m |= 1u << s;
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
          if (depth_test || stencil) {
            m = 0;
            for (uint32_t s = 0; s < S; ++s) {
              if (!((cov[lane] >> s) & 1)) continue;
              float z = fs->writes_depth() ? std::clamp(q.depth_out[lane], 0.0f, 1.0f) : sample_depth(lane, s);
              if (ds_test(lane, s, z, true)) m |= 1u << s;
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

      // Colour writes and blending, per surviving sample.
      for (uint32_t rt = 0; rt < out_count; ++rt) {
        const BlendTarget& bt = ps.blend[rt];
        if (bt.write_mask == 0) continue;
        const ColorOut& o = outs[rt];
        const Format cf = o.format;
        const uint32_t tb = o.tb;
        for (int lane = 0; lane < 4; ++lane) {
          if (!(live & (1u << lane))) continue;
          const uint32_t x = uint32_t(qx + (lane & 1)), y = uint32_t(qy + (lane >> 1));
          glm::vec4 src = q.color[rt][lane];
          if (o.clamp_src) src = glm::clamp(src, 0.0f, 1.0f);
          uint8_t* base = o.data + size_t(y) * o.row_bytes + size_t(x) * o.texel_stride;
          if (o.plain) {
            if (S == 1) {
              encode_out(o.kind, cf, srgb, src, base);  // a single sample passed: write it in place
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
