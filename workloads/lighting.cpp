#include "lighting.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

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

#if defined(TESSERA_AVX512_RANGE)
// The same test sixteen lights at a time where the CPU has AVX-512 (chosen at run time): the same IEEE
// operations in the same order (this file is compiled without FMA contraction), so the same mask.
__attribute__((target("avx512f"))) uint64_t range_mask_avx512(const LightSet& ls, uint32_t base, uint32_t m,
                                                              const glm::vec3& p) {
  uint64_t mask = 0;
  const __m512 px = _mm512_set1_ps(p.x), py = _mm512_set1_ps(p.y), pz = _mm512_set1_ps(p.z);
  for (uint32_t k = 0; k < m; k += 16) {
    const __m512 dx = _mm512_sub_ps(_mm512_loadu_ps(ls.x + base + k), px);
    const __m512 dy = _mm512_sub_ps(_mm512_loadu_ps(ls.y + base + k), py);
    const __m512 dz = _mm512_sub_ps(_mm512_loadu_ps(ls.z + base + k), pz);
    const __m512 d2 = _mm512_add_ps(_mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy)), _mm512_mul_ps(dz, dz));
    mask |= uint64_t(_mm512_cmp_ps_mask(d2, _mm512_loadu_ps(ls.range2 + base + k), _CMP_LT_OQ)) << k;
  }
  return m == 64 ? mask : mask & ((uint64_t(1) << m) - 1);
}
const bool kHaveAvx512 = (__builtin_cpu_init(), __builtin_cpu_supports("avx512f") != 0);
#endif

// Bit k set: light base + k may reach p (k < m <= 64). Reads whole groups of four (sixteen with
// AVX-512); the arrays are padded to kLightCullPad.
uint64_t range_mask(const LightSet& ls, uint32_t base, uint32_t m, const glm::vec3& p) {
#if defined(TESSERA_AVX512_RANGE)
  if (kHaveAvx512) return range_mask_avx512(ls, base, m, p);
#endif
  uint64_t mask = 0;
#if defined(__SSE2__)
  const __m128 px = _mm_set1_ps(p.x), py = _mm_set1_ps(p.y), pz = _mm_set1_ps(p.z);
  for (uint32_t k = 0; k < m; k += 4) {
    const __m128 dx = _mm_sub_ps(_mm_loadu_ps(ls.x + base + k), px);
    const __m128 dy = _mm_sub_ps(_mm_loadu_ps(ls.y + base + k), py);
    const __m128 dz = _mm_sub_ps(_mm_loadu_ps(ls.z + base + k), pz);
    const __m128 d2 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz));
    const __m128 hit = _mm_cmplt_ps(d2, _mm_loadu_ps(ls.range2 + base + k));
    mask |= uint64_t(_mm_movemask_ps(hit)) << k;
  }
#else
  for (uint32_t k = 0; k < m; ++k) {
    const float dx = ls.x[base + k] - p.x, dy = ls.y[base + k] - p.y, dz = ls.z[base + k] - p.z;
    if (dx * dx + dy * dy + dz * dz < ls.range2[base + k]) mask |= uint64_t(1) << k;
  }
#endif
  return m == 64 ? mask : mask & ((uint64_t(1) << m) - 1);
}

uint64_t range_mask_listed(const LightSet& ls, const uint32_t* list, uint32_t m, const glm::vec3& p) {
  uint64_t mask = 0;
  for (uint32_t k = 0; k < m; ++k) {
    const uint32_t i = list[k];
    const float dx = ls.x[i] - p.x, dy = ls.y[i] - p.y, dz = ls.z[i] - p.z;
    if (dx * dx + dy * dy + dz * dz < ls.range2[i]) mask |= uint64_t(1) << k;
  }
  return mask;
}
}  // namespace

LightSet light_set(const ShaderResources& res) {
  LightSet ls;
  const Buffer* lb = res.buffers[kBufLights];
  const Buffer* cb = res.buffers[kBufLightCull];
  if (!lb || !cb) return ls;
  ls.lights = reinterpret_cast<const GpuLight*>(lb->bytes.data());
  if (cb->bytes.size() < 4) return ls;
  const uint32_t padded = uint32_t((cb->bytes.size() - 4) / (4 * sizeof(float)));
  const float* f = reinterpret_cast<const float*>(cb->bytes.data());
  ls.x = f;
  ls.y = f + padded;
  ls.z = f + 2 * padded;
  ls.range2 = f + 3 * padded;
  std::memcpy(&ls.count, cb->bytes.data() + cb->bytes.size() - 4, 4);
  ls.count = std::min<uint32_t>({ls.count, padded, uint32_t(lb->bytes.size() / sizeof(GpuLight))});
  return ls;
}

glm::vec3 shade_lights(const LightSet& ls, const uint32_t* list, uint32_t n, const SurfacePoint& s, Counters& c,
                       bool volume) {
  glm::vec3 sum(0.0f);
  uint32_t useful = 0, in_range = 0;
  for (uint32_t base = 0; base < n; base += 64) {
    const uint32_t m = std::min<uint32_t>(64, n - base);
    uint64_t mask = list ? range_mask_listed(ls, list + base, m, s.position) : range_mask(ls, base, m, s.position);
    while (mask) {
      const uint32_t k = uint32_t(std::countr_zero(mask));
      mask &= mask - 1;
      const uint32_t i = list ? list[base + k] : base + k;
      glm::vec3 r;
      ++in_range;
      if (shade_light(ls.lights[i], s, r)) {
        sum += r;
        ++useful;
      }
    }
  }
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
