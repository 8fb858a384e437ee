// Texture sampling as the Vulkan spec describes it (chapter "Texel Filtering" and "Wrapping Operation"),
// with every texel read counted and optionally reported to a cache model. Everything here runs per
// fragment, so it works on the stack only: no allocation, addresses batched in a fixed array.
#include "sampler.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "common.h"

namespace tessera {

namespace {

constexpr uint32_t kAddressBatch = 64;  // addresses buffered before a sink call
constexpr float kMaxAnisotropy = 16.0f;  // Vulkan's usual maxSamplerAnisotropy
// Texel coordinates are kept within +/-2^30 so the integer wrap arithmetic cannot overflow.
constexpr float kCoordLimit = 1073741824.0f;

// Clamps to [lo, hi]; NaN becomes lo (the comparisons are false for NaN).
inline float clamp_nan_low(float v, float lo, float hi) {
  v = v > lo ? v : lo;
  return v < hi ? v : hi;
}

// floor() of a value within +/-2^30, as an int. std::floor is a library call unless fast-math is on;
// truncation plus a correction is exact here and inlines.
inline int floor_int(float x) {
  const int i = int(x);
  return i - int(float(i) > x);
}

// Wrap of an integer texel coordinate, per the Vulkan spec's wrapping operation.
inline int wrap(int i, int size, Wrap mode) {
  if (unsigned(i) < unsigned(size)) return i;  // inside: every mode is the identity (skips the divide)
  switch (mode) {
    case Wrap::Repeat: {
      const int m = i % size;
      return m < 0 ? m + size : m;
    }
    case Wrap::ClampToEdge: return std::clamp(i, 0, size - 1);
    case Wrap::MirroredRepeat: {
      // (size - 1) - mirror((i mod 2*size) - size), mirror(a) = a >= 0 ? a : -(1 + a)
      const int two = 2 * size;
      int m = i % two;
      if (m < 0) m += two;
      const int a = m - size;
      return size - 1 - (a >= 0 ? a : -(1 + a));
    }
  }
  return 0;
}

enum class Kind : uint8_t { Generic, RGBA8, RGBA8_SRGB, RGBA16F, RGB10A2, D32F };
inline Kind kind_of(Format f) {
  switch (f) {
    case Format::RGBA8: return Kind::RGBA8;
    case Format::RGBA8_SRGB: return Kind::RGBA8_SRGB;
    case Format::RGBA16F: return Kind::RGBA16F;
    case Format::RGB10A2: return Kind::RGB10A2;
    case Format::D32F: return Kind::D32F;
    default: return Kind::Generic;
  }
}

// Reads texels of one texture, counting them and batching their addresses for the sink. The format's
// decoder is a template parameter: the sample entry points dispatch on the format once per call, so
// the per-texel path has no format switch.
template <Kind K>
class Fetcher {
 public:
  Fetcher(const Texture& t, SampleContext& ctx)
      : t_(t), ctx_(ctx), sink_(ctx.sink), data_(t.data(0)), base_address_(t.base_address()), format_(t.format()) {
    if (K == Kind::RGBA8_SRGB) srgb_ = &format_fast::srgb_table();
  }

  glm::vec4 read(size_t offset) {
    ++fetches_;
    return read_uncounted(offset);
  }
  // A read whose count the caller adds with count(): a bilinear tap counts its four reads at once, so
  // the counter (in memory: the fetcher is passed by reference) is not a per-texel dependency chain.
  void count(uint64_t n) { fetches_ += n; }
  // Reports a read to the sink (if any) without decoding: for paths that read the texels themselves.
  void note(size_t offset) {
    if (sink_) {
      if (n_ == kAddressBatch) flush();
      addresses_[n_++] = base_address_ + offset;
    }
  }
  bool reports() const { return sink_ != nullptr; }
  const uint8_t* data() const { return data_; }
  glm::vec4 read_uncounted(size_t offset) {
    note(offset);
    const uint8_t* p = data_ + offset;
    switch (K) {
      case Kind::RGBA8: return format_fast::decode_rgba8(p);
      case Kind::RGBA8_SRGB: return format_fast::decode_rgba8_srgb(*srgb_, p);
      case Kind::RGBA16F: return format_fast::decode_rgba16f(p);
      case Kind::RGB10A2: return format_fast::decode_rgb10a2(p);
      case Kind::D32F: return format_fast::decode_d32f(p);
      case Kind::Generic: break;
    }
    return decode_color(format_, p);
  }
  // Called once at the end of every sample call (not from a destructor: a sink may throw). The fetch
  // count is kept in a local (the context is behind a pointer the compiler cannot keep in a register).
  void flush() {
    ctx_.texel_fetches += fetches_;
    fetches_ = 0;
    if (n_ != 0) {
      ctx_.flush();  // earlier batched single-texel reads come first in the stream
      sink_->on_texels(addresses_, n_, t_.texel_bytes());
    }
    n_ = 0;
  }
  const Texture& texture() const { return t_; }

 private:
  const Texture& t_;
  SampleContext& ctx_;
  TexelSink* sink_;
  const uint8_t* data_;
  uint64_t base_address_;
  Format format_;
  const format_fast::SrgbTable* srgb_ = nullptr;
  uint64_t fetches_ = 0;
  uint32_t n_ = 0;
  uint64_t addresses_[kAddressBatch];
};

// Addressing of one (level, layer, sample) image: offset = base + y * row + x * texel, as Texture::offset.
struct LevelView {
  int width, height;
  size_t base, row_bytes, texel_stride;
  LevelView(const Texture& t, uint32_t level, uint32_t layer, uint32_t sample = 0)
      : width(int(t.width(level))),
        height(int(t.height(level))),
        base(t.offset(level, layer, 0, 0, sample)),
        row_bytes(size_t(width) * t.samples() * t.texel_bytes()),  // offset(.., 0, 1, ..) - base
        texel_stride(size_t(t.samples()) * t.texel_bytes()) {}
  size_t at(int x, int y) const { return base + size_t(y) * row_bytes + size_t(x) * texel_stride; }
};

// One filtered tap in one mip level; uv normalised.
template <Kind K>
glm::vec4 tap(Fetcher<K>& f, const SamplerDesc& s, Filter filter, uint32_t level, uint32_t layer, glm::vec2 uv) {
  const LevelView v(f.texture(), level, layer);
  if (filter == Filter::Nearest) {
    const float x = clamp_nan_low(uv.x * float(v.width), -kCoordLimit, kCoordLimit);
    const float y = clamp_nan_low(uv.y * float(v.height), -kCoordLimit, kCoordLimit);
    const int i = wrap(floor_int(x), v.width, s.wrap_u);
    const int j = wrap(floor_int(y), v.height, s.wrap_v);
    return f.read(v.at(i, j));
  }
  // Texel centres at integer + 0.5: the 2x2 footprint starts at floor(u * size - 0.5).
  const float x = clamp_nan_low(uv.x * float(v.width) - 0.5f, -kCoordLimit, kCoordLimit);
  const float y = clamp_nan_low(uv.y * float(v.height) - 0.5f, -kCoordLimit, kCoordLimit);
  const int i0 = floor_int(x), j0 = floor_int(y);
  const float a = x - float(i0), b = y - float(j0);  // weights of the second column / row
  glm::vec4 t00, t10, t01, t11;
  if (unsigned(i0) < unsigned(v.width - 1) && unsigned(j0) < unsigned(v.height - 1)) {
    // The footprint is inside the level: no wrap, one address stepped by texel and row (same reads and
    // order as below).
    const size_t o = v.at(i0, j0);
    t00 = f.read_uncounted(o);
    t10 = f.read_uncounted(o + v.texel_stride);
    t01 = f.read_uncounted(o + v.row_bytes);
    t11 = f.read_uncounted(o + v.row_bytes + v.texel_stride);
  } else {
    const int ia = wrap(i0, v.width, s.wrap_u), ib = wrap(i0 + 1, v.width, s.wrap_u);
    const int ja = wrap(j0, v.height, s.wrap_v), jb = wrap(j0 + 1, v.height, s.wrap_v);
    t00 = f.read_uncounted(v.at(ia, ja));
    t10 = f.read_uncounted(v.at(ib, ja));
    t01 = f.read_uncounted(v.at(ia, jb));
    t11 = f.read_uncounted(v.at(ib, jb));
  }
  f.count(4);
  // Nested lerps (equal to the spec's weighted sum in exact arithmetic) reproduce a constant exactly.
  const glm::vec4 top = t00 + a * (t10 - t00), bottom = t01 + a * (t11 - t01);
  return top + b * (bottom - top);
}

// Level selection and mip filter for a final LOD (bias and sampler clamps already applied): the filter
// of the finer level `level`, and the weight of level + 1 (0: that level is not read).
struct LevelChoice {
  Filter filter;
  uint32_t level;
  float delta;
};
inline LevelChoice choose_levels(const Texture& t, const SamplerDesc& s, float lambda) {
  const bool magnify = !(lambda > 0.0f);  // NaN counts as magnification
  const Filter filter = magnify ? s.mag : s.min;
  if (s.mip == MipFilter::None) return {filter, 0, 0.0f};
  const float q = float(t.levels() - 1);
  const float d = clamp_nan_low(lambda, 0.0f, q);
  if (s.mip == MipFilter::Nearest) {
    // Vulkan's nearest level: ceil(d + 0.5) - 1, so an exact .5 picks the more detailed level.
    // ceil(d + 0.5) - 1 == -floor(-(d + 0.5)) - 1
    return {filter, uint32_t(-floor_int(-(d + 0.5f)) - 1), 0.0f};
  }
  const int lo = floor_int(d);
  return {filter, uint32_t(lo), d - float(lo)};
}

// A sample at a final LOD.
template <Kind K>
glm::vec4 sample_lambda(Fetcher<K>& f, const SamplerDesc& s, glm::vec2 uv, float lambda, uint32_t layer) {
  const LevelChoice c = choose_levels(f.texture(), s, lambda);
  const glm::vec4 hi_detail = tap(f, s, c.filter, c.level, layer, uv);
  // The coarser level has weight delta; at an integer LOD it contributes nothing and is not read.
  if (!(c.delta > 0.0f)) return hi_detail;
  const glm::vec4 lo_detail = tap(f, s, c.filter, c.level + 1, layer, uv);
  return hi_detail + c.delta * (lo_detail - hi_detail);
}

#if defined(__AVX2__) && defined(__FMA__) && defined(__F16C__)
// The isotropic quad with bilinear filtering, four lanes at a time. All lanes share one LOD, so one or
// two levels for the whole quad; each lane's 2x2 footprint is read as two rows, decoded eight channels
// at a time and blended with the same operations in the same order as tap() and sample_lambda() (whose
// a * b + c GCC contracts into FMAs, written out here), so the results are bit-identical.
#define TESSERA_QUAD_VECTOR 1

template <Kind K>
constexpr bool kVectorDecode = K == Kind::RGBA8 || K == Kind::RGBA8_SRGB || K == Kind::RGBA16F || K == Kind::RGB10A2;

// One level's footprints for the four lanes: the top-left texel's offset and the weights of the second
// column and row, as tap() computes them.
struct QuadFootprints {
  size_t offset[4];
  alignas(16) float a[4];
  alignas(16) float b[4];
};

// False when any lane's footprint is not a 2x2 block of the level after wrapping (it straddles an edge,
// or leaves the level in a mode other than Repeat): the per-lane code handles those. The lanes of a quad
// lie close together, so one shift by whole Repeat periods, lane 0's, brings every lane's footprint into
// the level if any does; within the level, each wrapped index is the index plus that shift.
inline bool quad_footprints(const LevelView& v, const SamplerDesc& s, __m128 u, __m128 w, QuadFootprints& q) {
  const __m128 lo = _mm_set1_ps(-kCoordLimit), hi = _mm_set1_ps(kCoordLimit), half = _mm_set1_ps(0.5f);
  // max/min return their second operand when the first is NaN, as clamp_nan_low.
  const __m128 x = _mm_min_ps(_mm_max_ps(_mm_fmsub_ps(u, _mm_set1_ps(float(v.width)), half), lo), hi);
  const __m128 y = _mm_min_ps(_mm_max_ps(_mm_fmsub_ps(w, _mm_set1_ps(float(v.height)), half), lo), hi);
  const __m128 fx = _mm_floor_ps(x), fy = _mm_floor_ps(y);  // == float(floor_int()) within the limit
  __m128i i0 = _mm_cvttps_epi32(fx), j0 = _mm_cvttps_epi32(fy);
  const int i_lane0 = _mm_cvtsi128_si32(i0), j_lane0 = _mm_cvtsi128_si32(j0);
  if (s.wrap_u == Wrap::Repeat) i0 = _mm_add_epi32(i0, _mm_set1_epi32(wrap(i_lane0, v.width, Wrap::Repeat) - i_lane0));
  if (s.wrap_v == Wrap::Repeat) j0 = _mm_add_epi32(j0, _mm_set1_epi32(wrap(j_lane0, v.height, Wrap::Repeat) - j_lane0));
  // unsigned(i0) < unsigned(width - 1) as a signed compare of values offset by 2^31 (a lane far from
  // lane 0 may wrap around 2^32 here, but never into that range).
  const __m128i bias = _mm_set1_epi32(INT32_MIN);
  const __m128i in_x = _mm_cmpgt_epi32(_mm_set1_epi32((v.width - 1) ^ INT32_MIN), _mm_xor_si128(i0, bias));
  const __m128i in_y = _mm_cmpgt_epi32(_mm_set1_epi32((v.height - 1) ^ INT32_MIN), _mm_xor_si128(j0, bias));
  if (_mm_movemask_ps(_mm_castsi128_ps(_mm_and_si128(in_x, in_y))) != 0xF) return false;
  _mm_store_ps(q.a, _mm_sub_ps(x, fx));
  _mm_store_ps(q.b, _mm_sub_ps(y, fy));
  alignas(16) int32_t i[4], j[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(i), i0);
  _mm_store_si128(reinterpret_cast<__m128i*>(j), j0);
  for (int lane = 0; lane < 4; ++lane) q.offset[lane] = v.at(i[lane], j[lane]);
  return true;
}

// The 2x2 texels at p (rows row_bytes apart) decoded as c0 = [t00 | t01] and c1 = [t10 | t11].
template <Kind K>
inline void decode_footprint(const uint8_t* p, size_t row_bytes, const format_fast::SrgbTable* srgb, __m256& c0,
                             __m256& c1) {
  if constexpr (K == Kind::RGBA16F) {
    const __m256 r0 = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));  // t00 | t10
    const __m256 r1 = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + row_bytes)));
    c0 = _mm256_permute2f128_ps(r0, r1, 0x20);
    c1 = _mm256_permute2f128_ps(r0, r1, 0x31);
  } else {
    const __m128i r0 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p));  // t00, t10
    const __m128i r1 = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p + row_bytes));
    const __m128i texels = _mm_unpacklo_epi32(r0, r1);  // t00, t01, t10, t11
    __m256i k0, k1;  // channel codes
    __m256 max, inv;
    if constexpr (K == Kind::RGB10A2) {
      const __m256i t = _mm256_castsi128_si256(texels);
      const __m256i shift = _mm256_setr_epi32(0, 10, 20, 30, 0, 10, 20, 30);
      const __m256i mask = _mm256_setr_epi32(0x3FF, 0x3FF, 0x3FF, 3, 0x3FF, 0x3FF, 0x3FF, 3);
      k0 = _mm256_and_si256(_mm256_srlv_epi32(_mm256_permutevar8x32_epi32(t, _mm256_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1)), shift), mask);
      k1 = _mm256_and_si256(_mm256_srlv_epi32(_mm256_permutevar8x32_epi32(t, _mm256_setr_epi32(2, 2, 2, 2, 3, 3, 3, 3)), shift), mask);
      constexpr float r = 1.0f / 1023.0f, a = 1.0f / 3.0f;
      max = _mm256_setr_ps(1023.0f, 1023.0f, 1023.0f, 3.0f, 1023.0f, 1023.0f, 1023.0f, 3.0f);
      inv = _mm256_setr_ps(r, r, r, a, r, r, r, a);
    } else {
      k0 = _mm256_cvtepu8_epi32(texels);
      k1 = _mm256_cvtepu8_epi32(_mm_srli_si128(texels, 8));
      max = _mm256_set1_ps(255.0f);
      inv = _mm256_set1_ps(1.0f / 255.0f);
    }
    c0 = format_fast::unorm_quotient(_mm256_cvtepi32_ps(k0), max, inv);
    c1 = format_fast::unorm_quotient(_mm256_cvtepi32_ps(k1), max, inv);
    if constexpr (K == Kind::RGBA8_SRGB) {
      // Colour through the table, alpha linear. Scalar lookups: a gather is slower here.
      const float* d = srgb->decode;
      const uint8_t* q = p + row_bytes;
      c0 = _mm256_blend_ps(_mm256_setr_ps(d[p[0]], d[p[1]], d[p[2]], 0.0f, d[q[0]], d[q[1]], d[q[2]], 0.0f), c0, 0x88);
      c1 = _mm256_blend_ps(_mm256_setr_ps(d[p[4]], d[p[5]], d[p[6]], 0.0f, d[q[4]], d[q[5]], d[q[6]], 0.0f), c1, 0x88);
    }
  }
}

// tap()'s nested lerps: top and bottom rows together, then between them.
template <Kind K>
inline __m128 bilinear(const uint8_t* p, size_t row_bytes, const format_fast::SrgbTable* srgb, float a, float b) {
  __m256 c0, c1;
  decode_footprint<K>(p, row_bytes, srgb, c0, c1);
  const __m256 rows = _mm256_fmadd_ps(_mm256_set1_ps(a), _mm256_sub_ps(c1, c0), c0);  // top | bottom
  const __m128 top = _mm256_castps256_ps128(rows), bottom = _mm256_extractf128_ps(rows, 1);
  return _mm_fmadd_ps(_mm_set1_ps(b), _mm_sub_ps(bottom, top), top);
}

// sample_lambda() for the four lanes of a quad; false (nothing read or counted) outside the fast case.
template <Kind K>
bool sample_quad_vector(Fetcher<K>& f, const SamplerDesc& s, const glm::vec2 uv[4], float lambda, uint32_t layer,
                        glm::vec4 out[4]) {
  if constexpr (!kVectorDecode<K>) {
    return false;
  } else {
    const Texture& t = f.texture();
    const LevelChoice c = choose_levels(t, s, lambda);
    if (c.filter != Filter::Linear || t.samples() != 1) return false;
    const __m128 u = _mm_setr_ps(uv[0].x, uv[1].x, uv[2].x, uv[3].x);
    const __m128 w = _mm_setr_ps(uv[0].y, uv[1].y, uv[2].y, uv[3].y);
    const LevelView fine(t, c.level, layer);
    QuadFootprints fp[2];
    if (!quad_footprints(fine, s, u, w, fp[0])) return false;
    const bool blend = c.delta > 0.0f;  // else the coarser level is not read (weight 0)
    const LevelView coarse(t, blend ? c.level + 1 : c.level, layer);
    if (blend && !quad_footprints(coarse, s, u, w, fp[1])) return false;

    const format_fast::SrgbTable* srgb = K == Kind::RGBA8_SRGB ? &format_fast::srgb_table() : nullptr;
    const uint8_t* data = f.data();
    const __m128 delta = _mm_set1_ps(c.delta);
    for (int lane = 0; lane < 4; ++lane) {
      __m128 r = bilinear<K>(data + fp[0].offset[lane], fine.row_bytes, srgb, fp[0].a[lane], fp[0].b[lane]);
      if (blend) {
        const __m128 lo = bilinear<K>(data + fp[1].offset[lane], coarse.row_bytes, srgb, fp[1].a[lane], fp[1].b[lane]);
        r = _mm_fmadd_ps(delta, _mm_sub_ps(lo, r), r);
      }
      _mm_storeu_ps(&out[lane].x, r);
    }
    if (f.reports()) {
      // The reads in tap()'s order: per lane, the finer level's 2x2 then the coarser's, row by row.
      for (int lane = 0; lane < 4; ++lane)
        for (int l = 0; l < (blend ? 2 : 1); ++l) {
          const LevelView& v = l == 0 ? fine : coarse;
          const size_t o = fp[l].offset[lane];
          f.note(o);
          f.note(o + v.texel_stride);
          f.note(o + v.row_bytes);
          f.note(o + v.row_bytes + v.texel_stride);
        }
    }
    f.count(blend ? 32 : 16);
    return true;
  }
}
#endif

inline float final_lambda(const SamplerDesc& s, float lod) {
  return clamp_nan_low(lod + s.lod_bias, s.min_lod, s.max_lod);
}

inline uint32_t clamp_layer(const Texture& t, uint32_t layer) { return std::min(layer, t.layers() - 1); }

// One 3D level: nearest or trilinear within the level (2x2x2 texels, read slice by slice, row by row).
template <Kind K>
glm::vec4 tap_3d(Fetcher<K>& f, const SamplerDesc& s, Filter filter, uint32_t level, glm::vec3 uvw) {
  const Texture& t = f.texture();
  const int w = int(t.width(level)), h = int(t.height(level)), d = int(t.depth(level));
  const glm::vec3 p = glm::clamp(uvw * glm::vec3(float(w), float(h), float(d)), -kCoordLimit, kCoordLimit);
  auto at = [&](int x, int y, int z) {
    return f.read(t.offset(level, uint32_t(wrap(z, d, s.wrap_w)), uint32_t(wrap(x, w, s.wrap_u)), uint32_t(wrap(y, h, s.wrap_v))));
  };
  if (filter == Filter::Nearest) return at(floor_int(p.x), floor_int(p.y), floor_int(p.z));
  const glm::vec3 q = p - 0.5f;
  const int x0 = floor_int(q.x), y0 = floor_int(q.y), z0 = floor_int(q.z);
  const float a = q.x - float(x0), b = q.y - float(y0), c = q.z - float(z0);
  glm::vec4 slice[2];
  for (int k = 0; k < 2; ++k) {
    const glm::vec4 t00 = at(x0, y0, z0 + k), t10 = at(x0 + 1, y0, z0 + k);
    const glm::vec4 t01 = at(x0, y0 + 1, z0 + k), t11 = at(x0 + 1, y0 + 1, z0 + k);
    slice[k] = glm::mix(glm::mix(t00, t10, a), glm::mix(t01, t11, a), b);
  }
  return glm::mix(slice[0], slice[1], c);
}

}  // namespace

float compute_lod(const Texture& t, glm::vec2 duv_dx, glm::vec2 duv_dy) {
  const glm::vec2 size(float(t.width()), float(t.height()));
  const float rho_x = glm::length(duv_dx * size), rho_y = glm::length(duv_dy * size);
  return std::log2(std::max(rho_x, rho_y));  // 0 derivatives -> -Inf -> magnification
}

namespace {
// Calls body.template operator()<K>() with the texture format's decoder kind.
template <class Body>
auto dispatch(Format f, const Body& body) {
  switch (kind_of(f)) {
    case Kind::RGBA8: return body.template operator()<Kind::RGBA8>();
    case Kind::RGBA8_SRGB: return body.template operator()<Kind::RGBA8_SRGB>();
    case Kind::RGBA16F: return body.template operator()<Kind::RGBA16F>();
    case Kind::RGB10A2: return body.template operator()<Kind::RGB10A2>();
    case Kind::D32F: return body.template operator()<Kind::D32F>();
    case Kind::Generic: break;
  }
  return body.template operator()<Kind::Generic>();
}

template <Kind K>
glm::vec4 sample_lod_k(const Texture& t, const SamplerDesc& s, glm::vec2 uv, float lod, uint32_t layer,
                     SampleContext& ctx) {
  Fetcher<K> f(t, ctx);
  const glm::vec4 out = sample_lambda(f, s, uv, final_lambda(s, lod), clamp_layer(t, layer));
  f.flush();
  return out;
}

// `vector`: false runs every lane through the per-lane code (the reference of the vector path).
template <Kind K>
void sample_quad_k(const Texture& t, const SamplerDesc& s, const glm::vec2 uv[4], glm::vec4 out[4],
                 uint32_t layer, SampleContext& ctx, bool vector) {
  Fetcher<K> f(t, ctx);
  layer = clamp_layer(t, layer);
  // Coarse derivatives: one pair for the whole quad, from lanes 0 -> 1 (x) and 0 -> 2 (y).
  const glm::vec2 duv_dx = uv[1] - uv[0], duv_dy = uv[2] - uv[0];
  if (s.max_anisotropy > 1.0f) {
    const glm::vec2 size(float(t.width()), float(t.height()));
    const float px = glm::length(duv_dx * size), py = glm::length(duv_dy * size);  // footprint axes, texels
    const float major = std::max(px, py), minor = std::min(px, py);
    uint32_t taps = 1;
    if (major > 0.0f) {
      // ceil(major / minor) taps (Inf when minor is 0), at most the sampler's (and the hardware's) limit.
      const float limit = std::floor(std::min(s.max_anisotropy, kMaxAnisotropy));
      taps = uint32_t(std::max(1.0f, std::min(std::ceil(major / minor), limit)));
    }
    const float lambda = final_lambda(s, std::log2(major / float(taps)));
    const glm::vec2 axis = px >= py ? duv_dx : duv_dy;  // major axis, uv units
    const float weight = 1.0f / float(taps);
    for (int lane = 0; lane < 4; ++lane) {
      glm::vec4 sum(0.0f);
      // Taps evenly spaced along the major axis, centred on the lane's uv.
      for (uint32_t k = 0; k < taps; ++k) {
        const float offset = (float(k) + 0.5f) * weight - 0.5f;
        sum += sample_lambda(f, s, uv[lane] + offset * axis, lambda, layer);
      }
      out[lane] = sum / float(taps);
    }
  } else {
    const float lambda = final_lambda(s, compute_lod(t, duv_dx, duv_dy));
#if defined(TESSERA_QUAD_VECTOR)
    if (vector && sample_quad_vector(f, s, uv, lambda, layer, out)) {
      f.flush();
      return;
    }
#else
    (void)vector;
#endif
    for (int lane = 0; lane < 4; ++lane) out[lane] = sample_lambda(f, s, uv[lane], lambda, layer);
  }
  f.flush();
}

template <Kind K>
glm::vec4 sample_cube_k(const Texture& t, const SamplerDesc& s, glm::vec3 dir, float lod, SampleContext& ctx) {
  TESSERA_CHECK(t.desc().cube, "sample_cube on a cube texture (" + t.desc().name + ")");
  // Vulkan's cube face selection: the major axis picks the face; ties prefer Z, then Y, then X.
  const float ax = std::fabs(dir.x), ay = std::fabs(dir.y), az = std::fabs(dir.z);
  uint32_t face;
  float sc, tc, ma;
  if (az >= ax && az >= ay) {
    face = dir.z >= 0.0f ? 4 : 5;
    sc = dir.z >= 0.0f ? dir.x : -dir.x;
    tc = -dir.y;
    ma = az;
  } else if (ay >= ax) {
    face = dir.y >= 0.0f ? 2 : 3;
    sc = dir.x;
    tc = dir.y >= 0.0f ? dir.z : -dir.z;
    ma = ay;
  } else {
    face = dir.x >= 0.0f ? 0 : 1;
    sc = dir.x >= 0.0f ? -dir.z : dir.z;
    tc = -dir.y;
    ma = ax;
  }
  const glm::vec2 uv(0.5f * (sc / ma + 1.0f), 0.5f * (tc / ma + 1.0f));
  // Cube maps ignore the sampler's wrap modes and clamp to the face edge (no seamless filtering).
  SamplerDesc face_sampler = s;
  face_sampler.wrap_u = face_sampler.wrap_v = face_sampler.wrap_w = Wrap::ClampToEdge;
  Fetcher<K> f(t, ctx);
  const glm::vec4 out = sample_lambda(f, face_sampler, uv, final_lambda(s, lod), face);
  f.flush();
  return out;
}

}  // namespace

glm::vec4 sample_lod(const Texture& t, const SamplerDesc& s, glm::vec2 uv, float lod, uint32_t layer,
                     SampleContext& ctx) {
  return dispatch(t.format(), [&]<Kind K>() { return sample_lod_k<K>(t, s, uv, lod, layer, ctx); });
}

void sample_quad(const Texture& t, const SamplerDesc& s, const glm::vec2 uv[4], glm::vec4 out[4],
                 uint32_t layer, SampleContext& ctx) {
  dispatch(t.format(), [&]<Kind K>() { sample_quad_k<K>(t, s, uv, out, layer, ctx, true); });
}

void sample_quad_reference(const Texture& t, const SamplerDesc& s, const glm::vec2 uv[4], glm::vec4 out[4],
                           uint32_t layer, SampleContext& ctx) {
  dispatch(t.format(), [&]<Kind K>() { sample_quad_k<K>(t, s, uv, out, layer, ctx, false); });
}

glm::vec4 sample_cube(const Texture& t, const SamplerDesc& s, glm::vec3 dir, float lod, SampleContext& ctx) {
  return dispatch(t.format(), [&]<Kind K>() { return sample_cube_k<K>(t, s, dir, lod, ctx); });
}

glm::vec4 sample_3d(const Texture& t, const SamplerDesc& s, glm::vec3 uvw, float lod, SampleContext& ctx) {
  return dispatch(t.format(), [&]<Kind K>() {
    Fetcher<K> f(t, ctx);
    const float lambda = final_lambda(s, lod);
    const bool mag = !(lambda > 0.0f);
    const Filter filter = mag ? s.mag : s.min;
    glm::vec4 out;
    if (mag || s.mip == MipFilter::None || t.levels() == 1) {
      out = tap_3d(f, s, filter, 0, uvw);
    } else {
      const float top = float(t.levels() - 1);
      const float l = std::min(lambda, top);
      if (s.mip == MipFilter::Nearest) {
        out = tap_3d(f, s, filter, uint32_t(std::min(std::ceil(l + 0.5f) - 1.0f, top)), uvw);
      } else {
        const uint32_t l0 = uint32_t(l), l1 = std::min(l0 + 1, t.levels() - 1);
        out = glm::mix(tap_3d(f, s, filter, l0, uvw), tap_3d(f, s, filter, l1, uvw), l - float(l0));
      }
    }
    f.flush();
    return out;
  });
}

glm::vec4 fetch_texel(const Texture& t, glm::ivec2 p, uint32_t level, uint32_t layer, uint32_t sample,
                      SampleContext& ctx) {
  // Out-of-range reads return zero without touching memory, as with Vulkan's robust image access.
  if (level >= t.levels() || layer >= t.slices(level) || sample >= t.samples() || p.x < 0 || p.y < 0 ||
      uint32_t(p.x) >= t.width(level) || uint32_t(p.y) >= t.height(level))
    return glm::vec4(0.0f);
  const size_t off = t.offset(level, layer, uint32_t(p.x), uint32_t(p.y), sample);
  // One texel: counted and reported as a batch of one, as a Fetcher would, without building one (full-
  // screen passes read a texel per pixel through here).
  ctx.texel_fetches += 1;
  if (ctx.sink) ctx.report(t.base_address() + off, t.texel_bytes());
  return format_fast::decode(t.format(), t.data(off));
}

void report_texel_run(const Texture& t, size_t offset, uint32_t count, SampleContext& ctx) {
  ctx.texel_fetches += count;
  if (!ctx.sink) return;
  ctx.flush();  // earlier batched single-texel reads come first in the stream
  constexpr uint32_t kBatch = 64;
  uint64_t addresses[kBatch];
  const uint64_t first = t.base_address() + offset, bytes = t.texel_bytes();
  for (uint32_t done = 0; done < count;) {
    const uint32_t n = std::min(kBatch, count - done);
    for (uint32_t i = 0; i < n; ++i) addresses[i] = first + (done + i) * bytes;
    ctx.sink->on_texels(addresses, n, t.texel_bytes());
    done += n;
  }
}

}  // namespace tessera
