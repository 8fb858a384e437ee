#include "lighting.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define TESSERA_AVX512_RANGE 1
#endif

namespace tessera {

namespace {
// The range pre-test only skips lights whose exact test in shade_light would reject them too: it keeps a
// relative margin, so rounding differences between the two computations can only let a light through.
constexpr float kRangeMargin = 1.0f + 1.0f / 4096.0f;

// The pre-test's two answers for up to 64 lights: bit k of `range` when light k may reach the point, and
// of `front` when it may also light it, i.e. it lies in front of the surface (dot(n, light - p) > 0, the
// same expression brdf8 rejects with) or has infinite range (directional lights carry no position).
struct PreTest {
  uint64_t range = 0, front = 0;
};

#if defined(TESSERA_AVX512_RANGE)
// The same tests sixteen lights at a time where the CPU has AVX-512 (chosen at run time): the same IEEE
// operations in the same order (this file is compiled without FMA contraction), so the same masks.
__attribute__((target("avx512f"))) PreTest pre_test_avx512(const LightSet& ls, uint32_t base, uint32_t m,
                                                           const glm::vec3& p, const glm::vec3& n) {
  PreTest t;
  const __m512 px = _mm512_set1_ps(p.x), py = _mm512_set1_ps(p.y), pz = _mm512_set1_ps(p.z);
  const __m512 nx = _mm512_set1_ps(n.x), ny = _mm512_set1_ps(n.y), nz = _mm512_set1_ps(n.z);
  const __m512 inf = _mm512_set1_ps(std::numeric_limits<float>::infinity()), zero = _mm512_setzero_ps();
  for (uint32_t k = 0; k < m; k += 16) {
    const __m512 dx = _mm512_sub_ps(_mm512_loadu_ps(ls.x + base + k), px);
    const __m512 dy = _mm512_sub_ps(_mm512_loadu_ps(ls.y + base + k), py);
    const __m512 dz = _mm512_sub_ps(_mm512_loadu_ps(ls.z + base + k), pz);
    const __m512 r2 = _mm512_loadu_ps(ls.range2 + base + k);
    const __m512 d2 = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)), _mm512_mul_ps(dz, dz));
    const __m512 dn = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, nx), _mm512_mul_ps(dy, ny)), _mm512_mul_ps(dz, nz));
    const uint64_t hit = _mm512_cmp_ps_mask(d2, r2, _CMP_LT_OQ);
    const uint64_t front = _mm512_cmp_ps_mask(dn, zero, _CMP_GT_OQ) | _mm512_cmp_ps_mask(r2, inf, _CMP_EQ_OQ);
    t.range |= hit << k;
    t.front |= (hit & front) << k;
  }
  return t;
}
const bool kHaveAvx512 = (__builtin_cpu_init(), __builtin_cpu_supports("avx512f") != 0);
#endif

// Lights base .. base + m - 1 (m <= 64). Reads whole groups of four (sixteen with AVX-512); the arrays
// are padded to kLightCullPad.
#if defined(__SSE2__)
PreTest pre_test_sse2(const LightSet& ls, uint32_t base, uint32_t m, const glm::vec3& p, const glm::vec3& n) {
  PreTest t;
  {
    const __m128 px = _mm_set1_ps(p.x), py = _mm_set1_ps(p.y), pz = _mm_set1_ps(p.z);
    const __m128 nx = _mm_set1_ps(n.x), ny = _mm_set1_ps(n.y), nz = _mm_set1_ps(n.z);
    const __m128 inf = _mm_set1_ps(std::numeric_limits<float>::infinity()), zero = _mm_setzero_ps();
    for (uint32_t k = 0; k < m; k += 4) {
      const __m128 dx = _mm_sub_ps(_mm_loadu_ps(ls.x + base + k), px);
      const __m128 dy = _mm_sub_ps(_mm_loadu_ps(ls.y + base + k), py);
      const __m128 dz = _mm_sub_ps(_mm_loadu_ps(ls.z + base + k), pz);
      const __m128 r2 = _mm_loadu_ps(ls.range2 + base + k);
      const __m128 d2 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz));
      const __m128 dn = _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, nx), _mm_mul_ps(dy, ny)), _mm_mul_ps(dz, nz));
      const __m128 hit = _mm_cmplt_ps(d2, r2);
      const __m128 front = _mm_and_ps(hit, _mm_or_ps(_mm_cmpgt_ps(dn, zero), _mm_cmpeq_ps(r2, inf)));
      t.range |= uint64_t(_mm_movemask_ps(hit)) << k;
      t.front |= uint64_t(_mm_movemask_ps(front)) << k;
    }
  }
  return t;
}
#endif

PreTest pre_test(const LightSet& ls, uint32_t base, uint32_t m, const glm::vec3& p, const glm::vec3& n) {
  PreTest t;
#if defined(TESSERA_AVX512_RANGE)
  if (kHaveAvx512) t = pre_test_avx512(ls, base, m, p, n);
  else
#endif
  {
#if defined(__SSE2__)
    t = pre_test_sse2(ls, base, m, p, n);
#else
    for (uint32_t k = 0; k < m; ++k) {
      const float dx = ls.x[base + k] - p.x, dy = ls.y[base + k] - p.y, dz = ls.z[base + k] - p.z;
      const float r2 = ls.range2[base + k];
      if (!(dx * dx + dy * dy + dz * dz < r2)) continue;
      t.range |= uint64_t(1) << k;
      if (dx * n.x + dy * n.y + dz * n.z > 0.0f || r2 == std::numeric_limits<float>::infinity())
        t.front |= uint64_t(1) << k;
    }
#endif
  }
  if (m < 64) {
    t.range &= (uint64_t(1) << m) - 1;
    t.front &= (uint64_t(1) << m) - 1;
  }
  return t;
}

PreTest pre_test_listed(const LightSet& ls, const uint32_t* list, uint32_t m, const glm::vec3& p, const glm::vec3& n) {
  PreTest t;
  for (uint32_t k = 0; k < m; ++k) {
    const uint32_t i = list[k];
    const float dx = ls.x[i] - p.x, dy = ls.y[i] - p.y, dz = ls.z[i] - p.z;
    const float r2 = ls.range2[i];
    if (!(dx * dx + dy * dy + dz * dz < r2)) continue;
    t.range |= uint64_t(1) << k;
    if (dx * n.x + dy * n.y + dz * n.z > 0.0f || r2 == std::numeric_limits<float>::infinity())
      t.front |= uint64_t(1) << k;
  }
  return t;
}

}  // namespace

bool light_pre_test(PreTestPath path, const LightSet& ls, uint32_t base, uint32_t m, const glm::vec3& p,
                    const glm::vec3& n, uint64_t& range, uint64_t& front) {
  PreTest t;
  switch (path) {
    case PreTestPath::Scalar: {
      std::vector<uint32_t> list(m);
      for (uint32_t k = 0; k < m; ++k) list[k] = base + k;
      t = pre_test_listed(ls, list.data(), m, p, n);
      break;
    }
    case PreTestPath::Sse2:
#if defined(__SSE2__)
      t = pre_test_sse2(ls, base, m, p, n);
      if (m < 64) {
        t.range &= (uint64_t(1) << m) - 1;
        t.front &= (uint64_t(1) << m) - 1;
      }
      break;
#else
      return false;
#endif
    case PreTestPath::Avx512:
#if defined(TESSERA_AVX512_RANGE)
      if (!kHaveAvx512) return false;
      t = pre_test_avx512(ls, base, m, p, n);
      if (m < 64) {
        t.range &= (uint64_t(1) << m) - 1;
        t.front &= (uint64_t(1) << m) - 1;
      }
      break;
#else
      return false;
#endif
  }
  range = t.range;
  front = t.front;
  return true;
}

namespace {

// ---- the BRDF, eight lights at a time ----
// GCC's generic vectors: the same IEEE operations in the same order whatever the target (AVX, SSE or
// scalar code; this file has no FMA contraction), so every build gives the same radiance.
typedef float F8 __attribute__((vector_size(32)));
typedef int32_t I8 __attribute__((vector_size(32)));

constexpr float kPi = 3.14159265358979f;

inline F8 splat(float v) { return F8{v, v, v, v, v, v, v, v}; }
inline F8 vsqrt(F8 x) {
#if defined(__AVX__)
  return F8(_mm256_sqrt_ps(__m256(x)));
#else
  for (int i = 0; i < 8; ++i) x[i] = std::sqrt(x[i]);
  return x;
#endif
}
// std::max(x, lo) and std::clamp(x, lo, hi), NaN passing through as there.
inline F8 vmax(F8 x, F8 lo) { return x < lo ? lo : x; }
inline F8 vclamp(F8 x, F8 lo, F8 hi) { return x < lo ? lo : (hi < x ? hi : x); }

// The fields of eight GpuLight records, one vector per field.
struct Lights8 {
  F8 x, y, z, range, r, g, b, type, dx, dy, dz, cone_scale, cone_offset;
};

// Lights idx[0..m) (m <= 8); the remaining lanes repeat idx[0] and are ignored by the caller.
inline void load_lights8(const GpuLight* lights, const uint32_t* idx, uint32_t m, Lights8& o) {
  const GpuLight* l[8];
  for (uint32_t k = 0; k < 8; ++k) l[k] = &lights[idx[k < m ? k : 0]];
#if defined(__AVX__)
  // Each record is two rows of eight floats (position_range|color_type, direction|cone): an 8x8
  // transpose of each half gives one vector per field.
  auto transpose = [](const __m256 (&r)[8], __m256 (&c)[8]) {
    __m256 t[8], u[8];
    for (int i = 0; i < 4; ++i) {
      t[2 * i] = _mm256_unpacklo_ps(r[2 * i], r[2 * i + 1]);
      t[2 * i + 1] = _mm256_unpackhi_ps(r[2 * i], r[2 * i + 1]);
    }
    for (int i = 0; i < 2; ++i) {
      u[4 * i] = _mm256_shuffle_ps(t[4 * i], t[4 * i + 2], _MM_SHUFFLE(1, 0, 1, 0));
      u[4 * i + 1] = _mm256_shuffle_ps(t[4 * i], t[4 * i + 2], _MM_SHUFFLE(3, 2, 3, 2));
      u[4 * i + 2] = _mm256_shuffle_ps(t[4 * i + 1], t[4 * i + 3], _MM_SHUFFLE(1, 0, 1, 0));
      u[4 * i + 3] = _mm256_shuffle_ps(t[4 * i + 1], t[4 * i + 3], _MM_SHUFFLE(3, 2, 3, 2));
    }
    for (int i = 0; i < 4; ++i) {
      c[i] = _mm256_permute2f128_ps(u[i], u[i + 4], 0x20);
      c[i + 4] = _mm256_permute2f128_ps(u[i], u[i + 4], 0x31);
    }
  };
  __m256 a[8], b[8], ca[8], cb[8];
  for (int k = 0; k < 8; ++k) {
    a[k] = _mm256_loadu_ps(&l[k]->position_range.x);
    b[k] = _mm256_loadu_ps(&l[k]->direction.x);
  }
  transpose(a, ca);
  transpose(b, cb);
  o.x = F8(ca[0]); o.y = F8(ca[1]); o.z = F8(ca[2]); o.range = F8(ca[3]);
  o.r = F8(ca[4]); o.g = F8(ca[5]); o.b = F8(ca[6]); o.type = F8(ca[7]);
  o.dx = F8(cb[0]); o.dy = F8(cb[1]); o.dz = F8(cb[2]);
  o.cone_scale = F8(cb[4]); o.cone_offset = F8(cb[5]);
#else
  for (int k = 0; k < 8; ++k) {
    const GpuLight& g = *l[k];
    o.x[k] = g.position_range.x; o.y[k] = g.position_range.y; o.z[k] = g.position_range.z;
    o.range[k] = g.position_range.w;
    o.r[k] = g.color_type.r; o.g[k] = g.color_type.g; o.b[k] = g.color_type.b; o.type[k] = g.color_type.a;
    o.dx[k] = g.direction.x; o.dy[k] = g.direction.y; o.dz[k] = g.direction.z;
    o.cone_scale[k] = g.cone.x; o.cone_offset[k] = g.cone.y;
  }
#endif
}

// The terms of the BRDF that depend on the surface point only, computed once per point.
struct BrdfPoint {
  F8 px, py, pz, nx, ny, nz, vx, vy, vz;
  F8 ndv, a2, a2_minus_1, one_minus_a2, a2_over_pi, vis_v;  // vis_v: the view half of the visibility term
  F8 f0[3], one_minus_f0[3], kd[3];                          // kd: diffuse albedo / pi
};

BrdfPoint brdf_point(const SurfacePoint& s) {
  BrdfPoint b;
  b.px = splat(s.position.x); b.py = splat(s.position.y); b.pz = splat(s.position.z);
  b.nx = splat(s.normal.x); b.ny = splat(s.normal.y); b.nz = splat(s.normal.z);
  b.vx = splat(s.view.x); b.vy = splat(s.view.y); b.vz = splat(s.view.z);
  const float ndv = std::max((s.normal.x * s.view.x + s.normal.y * s.view.y) + s.normal.z * s.view.z, 1e-4f);
  const float a = std::max(s.roughness * s.roughness, 1e-3f);
  const float a2 = a * a;
  b.ndv = splat(ndv);
  b.a2 = splat(a2);
  b.a2_minus_1 = splat(a2 - 1.0f);
  b.one_minus_a2 = splat(1.0f - a2);
  b.a2_over_pi = splat(a2 / kPi);
  b.vis_v = splat(std::sqrt(ndv * ndv * (1.0f - a2) + a2));
  const float m = s.metallic;
  for (int c = 0; c < 3; ++c) {
    const float f0 = 0.04f * (1.0f - m) + s.albedo[c] * m;  // mix(0.04, albedo, metallic)
    b.f0[c] = splat(f0);
    b.one_minus_f0[c] = splat(1.0f - f0);
    b.kd[c] = splat(s.albedo[c] * (1.0f - m) * (1.0f / kPi));
  }
  return b;
}

// Radiance of eight lights at one point: Lambert + GGX (Trowbridge-Reitz D, height-correlated Smith
// visibility, Schlick Fresnel), KHR_lights_punctual's windowed inverse-square falloff and spot cone.
// Lanes whose light adds nothing (out of range, outside the cone, behind the surface) are 0 in the mask.
I8 brdf8(const Lights8& l, const BrdfPoint& s, F8 rad[3]) {
  const F8 zero = splat(0.0f), one = splat(1.0f);
  const I8 directional = l.type == splat(float(int(LightType::Directional)));
  const I8 spot = l.type == splat(float(int(LightType::Spot)));
  const F8 lvx = l.x - s.px, lvy = l.y - s.py, lvz = l.z - s.pz;
  const F8 d2 = (lvx * lvx + lvy * lvy) + lvz * lvz;
  const F8 d = vsqrt(d2);
  const F8 inv_d = one / d;
  const I8 finite = l.range > zero;
  F8 atten = one / vmax(d2, splat(1e-8f));
  // The window reaches exactly 0 at the range, so culling lights by range never changes the image.
  const F8 r = d / l.range, r2 = r * r;
  const F8 w = vclamp(one - r2 * r2, zero, one);
  atten = finite ? atten * (w * w) : atten;
  F8 Lx = lvx * inv_d, Ly = lvy * inv_d, Lz = lvz * inv_d;
  const F8 cd = -((l.dx * Lx + l.dy * Ly) + l.dz * Lz);
  const F8 cone = vclamp(cd * l.cone_scale + l.cone_offset, zero, one);
  atten = spot ? atten * (cone * cone) : atten;
  // Behind the surface's plane: the same expression as the pre-test's, so the pre-test skips exactly
  // lights this rejects.
  const I8 front = ((lvx * s.nx + lvy * s.ny) + lvz * s.nz) > zero;
  I8 ok = ~(finite & (d2 >= l.range * l.range)) & (d > zero) & front;
  Lx = directional ? -l.dx : Lx;
  Ly = directional ? -l.dy : Ly;
  Lz = directional ? -l.dz : Lz;
  atten = directional ? one : atten;
  ok = directional | ok;
  const F8 ndl = (s.nx * Lx + s.ny * Ly) + s.nz * Lz;
  ok &= ~(ndl <= zero) & ~(atten <= zero);
  const F8 hx = Lx + s.vx, hy = Ly + s.vy, hz = Lz + s.vz;
  const F8 inv_h = one / vsqrt((hx * hx + hy * hy) + hz * hz);
  const F8 Hx = hx * inv_h, Hy = hy * inv_h, Hz = hz * inv_h;
  const F8 ndh = vmax((s.nx * Hx + s.ny * Hy) + s.nz * Hz, zero);
  const F8 vdh = vmax((s.vx * Hx + s.vy * Hy) + s.vz * Hz, zero);
  const F8 dd = (ndh * ndh) * s.a2_minus_1 + one;
  const F8 D = s.a2_over_pi / (dd * dd);
  const F8 vis = splat(0.5f) / (ndl * s.vis_v + s.ndv * vsqrt((ndl * ndl) * s.one_minus_a2 + s.a2));
  const F8 f1 = one - vdh, f2 = f1 * f1;
  const F8 fw = (f2 * f2) * f1;
  const F8 spec = D * vis, k = atten * ndl;
  const F8 color[3] = {l.r, l.g, l.b};
  for (int c = 0; c < 3; ++c) {
    const F8 F = s.f0[c] + s.one_minus_f0[c] * fw;
    rad[c] = ((one - F) * s.kd[c] + F * spec) * color[c] * k;
  }
  return ok;
}
}  // namespace

LightSet light_set(const ShaderResources& res) {
  LightSet ls;
  const Buffer* lb = res.buffers[kBufLights];
  const Buffer* cb = res.buffers[kBufLightCull];
  if (!lb || !cb) return ls;
  ls.lights = reinterpret_cast<const GpuLight*>(lb->bytes.data());
  ls.lights_address = lb->base_address, ls.cull_address = cb->base_address;
  if (cb->bytes.size() < 4) return ls;
  const uint32_t padded = uint32_t((cb->bytes.size() - 4) / (4 * sizeof(float)));
  ls.padded = padded;
  const float* f = reinterpret_cast<const float*>(cb->bytes.data());
  ls.x = f;
  ls.y = f + padded;
  ls.z = f + 2 * padded;
  ls.range2 = f + 3 * padded;
  std::memcpy(&ls.count, cb->bytes.data() + cb->bytes.size() - 4, 4);
  ls.count = std::min<uint32_t>({ls.count, padded, uint32_t(lb->bytes.size() / sizeof(GpuLight))});
  return ls;
}

bool shade_light(const GpuLight& l, const SurfacePoint& s, glm::vec3& radiance) {
  const uint32_t idx = 0;
  Lights8 l8;
  load_lights8(&l, &idx, 1, l8);
  F8 rad[3];
  const I8 ok = brdf8(l8, brdf_point(s), rad);
  radiance = glm::vec3(rad[0][0], rad[1][0], rad[2][0]);
  return ok[0] != 0;
}

namespace {
// The addresses of one block's reads (as counted below): the list's indices, the cull records (four SoA
// floats per light: one vector load per array of an unlisted block, a gather per light of a listed one)
// and the GpuLight record of each light in range.
void report_light_reads(const LightSet& ls, const uint32_t* list, uint64_t list_address, uint32_t base, uint32_t m,
                        uint64_t range, TexelSink& sink) {
  uint64_t a[4 * 64];
  if (list) {
    if (list_address) {
      const uint64_t at = list_address + 4ull * base;
      sink.on_buffer_reads(&at, 1, 4 * m);
    }
    for (uint32_t k = 0; k < m; ++k)
      for (uint32_t r = 0; r < 4; ++r) a[4 * k + r] = ls.cull_address + 4ull * (uint64_t(r) * ls.padded + list[base + k]);
    sink.on_buffer_reads(a, 4 * m, 4);
  } else {
    for (uint32_t r = 0; r < 4; ++r) a[r] = ls.cull_address + 4ull * (uint64_t(r) * ls.padded + base);
    sink.on_buffer_reads(a, 4, 4 * m);
  }
  uint32_t k = 0;
  for (uint64_t mask = range; mask; mask &= mask - 1) {
    const uint32_t j = uint32_t(std::countr_zero(mask));
    a[k++] = ls.lights_address + uint64_t(sizeof(GpuLight)) * (list ? list[base + j] : base + j);
  }
  if (k) sink.on_buffer_reads(a, k, uint32_t(sizeof(GpuLight)));
}
}  // namespace

glm::vec3 shade_lights(const LightSet& ls, const uint32_t* list, uint32_t n, const SurfacePoint& s, Counters& c,
                       bool volume, TexelSink* sink, uint64_t list_address) {
  glm::vec3 sum(0.0f);
  uint32_t useful = 0, in_range = 0;
  const BrdfPoint bp = brdf_point(s);
  // Lights that pass the pre-test, ascending, evaluated eight at a time and summed in that order; a
  // partial group waits for the next block of 64.
  uint32_t pending[64 + 8];
  uint32_t count = 0;
  auto evaluate = [&](const uint32_t* idx, uint32_t lanes) {
    Lights8 l8;
    load_lights8(ls.lights, idx, lanes, l8);
    F8 rad[3];
    const I8 ok = brdf8(l8, bp, rad);
    for (uint32_t k = 0; k < lanes; ++k) {
      if (!ok[k]) continue;
      sum.x += rad[0][k];
      sum.y += rad[1][k];
      sum.z += rad[2][k];
      ++useful;
    }
  };
  for (uint32_t base = 0; base < n; base += 64) {
    const uint32_t m = std::min<uint32_t>(64, n - base);
    const PreTest t = list ? pre_test_listed(ls, list + base, m, s.position, s.normal)
                           : pre_test(ls, base, m, s.position, s.normal);
    in_range += uint32_t(std::popcount(t.range));
    if (sink) report_light_reads(ls, list, list_address, base, m, t.range, *sink);
    for (uint64_t mask = t.front; mask; mask &= mask - 1) {
      const uint32_t k = uint32_t(std::countr_zero(mask));
      pending[count++] = list ? list[base + k] : base + k;
    }
    uint32_t done = 0;
    for (; count - done >= 8; done += 8) evaluate(pending + done, 8);
    std::memmove(pending, pending + done, (count - done) * sizeof(uint32_t));
    count -= done;
  }
  if (count) evaluate(pending, count);
  c.lights_evaluated += n;
  c.lights_zero_contribution += n - useful;
  if (volume) {
    c.light_volume_fragments += 1;
  } else {
    c.lights_per_pixel_max = std::max<uint64_t>(c.lights_per_pixel_max, n);
    c.lit_fragments += 1;
  }
  c.buffer_bytes_read += (list ? 4ull * n : 0ull) + 16ull * n + uint64_t(sizeof(GpuLight)) * in_range;
  return sum;
}

void upload_lights(Device& dev, const std::vector<GpuLight>& lights, LightBuffers& b) {
  if (b.lights != kNoResource) dev.destroy(b.lights);
  if (b.cull != kNoResource) dev.destroy(b.cull);
  std::vector<GpuLight> l = lights;
  b.count = uint32_t(l.size());
  if (l.empty()) l.push_back(GpuLight{});
  const uint32_t padded = (uint32_t(l.size()) + kLightCullPad - 1) / kLightCullPad * kLightCullPad;
  std::vector<float> soa(4 * size_t(padded), 0.0f);
  for (uint32_t i = 0; i < padded; ++i) soa[3 * size_t(padded) + i] = -1.0f;  // padding: never in range
  for (uint32_t i = 0; i < b.count; ++i) {
    const GpuLight& g = l[i];
    const float range = g.position_range.w;
    const bool infinite = range <= 0.0f || int(g.color_type.a) == int(LightType::Directional);
    soa[i] = g.position_range.x;
    soa[padded + i] = g.position_range.y;
    soa[2 * size_t(padded) + i] = g.position_range.z;
    soa[3 * size_t(padded) + i] = infinite ? std::numeric_limits<float>::infinity() : range * range * kRangeMargin;
  }
  b.lights = dev.create_buffer("lights", l.size() * sizeof(GpuLight));
  dev.upload_buffer(b.lights, 0, l.data(), l.size() * sizeof(GpuLight));
  std::vector<uint8_t> bytes(soa.size() * sizeof(float) + 4);
  std::memcpy(bytes.data(), soa.data(), soa.size() * sizeof(float));
  std::memcpy(bytes.data() + soa.size() * sizeof(float), &b.count, 4);
  b.cull = dev.create_buffer("light_cull", bytes.size());
  dev.upload_buffer(b.cull, 0, bytes.data(), bytes.size());
}

}  // namespace tessera
