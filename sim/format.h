// Texel formats with exact storage semantics: a write quantizes as the real format does.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <glm/glm.hpp>
#if defined(__AVX__) || defined(__F16C__) || defined(__FMA__)
#include <immintrin.h>
#endif
#include <optional>
#include <string_view>

namespace tessera {

enum class Format : uint8_t {
  R8, RG8, RGBA8, RGBA8_SRGB, RGB10A2, R11G11B10F,
  R16F, RG16F, RGBA16F, R32F, RG32F, RGBA32F,
  D32F, D24S8, S8,
  // Added for Vulkan captures (new values go last: traces store the enum's value).
  D16, BGRA8, BGRA8_SRGB,
  Count
};

struct FormatInfo {
  const char* name;     // contract spelling, e.g. "RGBA16F", "D32F", "RGBA8_SRGB"
  uint8_t bytes;        // bytes per texel (per sample)
  uint8_t channels;     // colour channels stored (0 for depth/stencil formats)
  bool has_depth;
  bool has_stencil;
  bool is_float;        // channels are floating point (half, 11/10-bit, float)
  bool is_srgb;
};

const FormatInfo& format_info(Format f);
inline bool is_depth_stencil(Format f) { return format_info(f).has_depth || format_info(f).has_stencil; }
std::optional<Format> parse_format(std::string_view name);

// Colour formats. encode: float RGBA -> stored bits (UNORM: clamp then round to nearest even;
// sRGB: exact IEC 61966-2-1 encode of RGB, alpha linear; half/11/10-bit float: round to nearest even,
// overflow to +Inf, denormals kept, NaN kept; unsigned floats clamp negatives to 0).
// decode: stored bits -> float RGBA; missing channels read as (0,0,0,1).
void encode_color(Format f, const glm::vec4& v, uint8_t* dst);
glm::vec4 decode_color(Format f, const uint8_t* src);

// Depth/stencil formats. D32F stores the float as is; D24S8 is 24-bit UNORM depth (round to nearest)
// in the low 24 bits and stencil in the high 8 bits of a little-endian uint32; S8 is one byte; D16 is
// 16-bit UNORM depth (round to nearest, as Vulkan converts float to normalised fixed point).
// BGRA8 / BGRA8_SRGB are RGBA8 / RGBA8_SRGB with red and blue bytes swapped in memory.
void encode_depth(Format f, float depth, uint8_t* dst);
float decode_depth(Format f, const uint8_t* src);
void encode_stencil(Format f, uint8_t stencil, uint8_t* dst);
uint8_t decode_stencil(Format f, const uint8_t* src);

// Scalar conversions, exposed for tests and for formats built from them.
uint16_t float_to_half(float v);       // round to nearest even, overflow -> Inf
float half_to_float(uint16_t h);
uint32_t float_to_uf11(float v);       // 5-bit exponent, 6-bit mantissa, no sign
float uf11_to_float(uint32_t v);
uint32_t float_to_uf10(float v);       // 5-bit exponent, 5-bit mantissa, no sign
float uf10_to_float(uint32_t v);
float srgb_encode(float linear);        // [0,1] -> [0,1]
float srgb_decode(float encoded);
uint32_t float_to_unorm(float v, int bits);  // clamp to [0,1], round to nearest even
float unorm_to_float(uint32_t v, int bits);

// Fast paths of the common render-target formats, bit-identical to encode_color/decode_color, for hot
// loops that resolve the format once per triangle or texture (raster output, sampler, full-screen reads).
namespace format_fast {

struct SrgbTable {
  float decode[256];         // code -> linear
  float threshold[256];      // threshold[k]: smallest float whose code is > k; [255] = +Inf
  uint8_t bucket[13 * 128];  // code at the start of each bucket: exponent and top 7 mantissa bits of [2^-13, 1)
};
const SrgbTable& srgb_table();  // built once (thread-safe); callers keep the reference

// At most one code boundary lies inside a bucket (checked when the table is built), so the code is the
// bucket's code plus one compare. 2^-13 is below the first boundary: smaller values are code 0.
inline uint32_t srgb_encode8(const SrgbTable& t, float l) {
  if (!(l >= 0x1p-13f)) return 0;  // NaN, negatives, tiny values
  if (l >= 1.0f) return 255;
  uint32_t b;
  std::memcpy(&b, &l, 4);
  const uint32_t c = t.bucket[(b >> 16) - (114u << 7)];
  return c + uint32_t(l >= t.threshold[c]);
}

// UNORM of 4 channels: clamp (NaN -> 0), scale exactly in double, round to nearest even.
inline void unorm4(const glm::vec4& v, const double scale[4], uint32_t out[4]) {
#if defined(__AVX__)
  __m128 x = _mm_loadu_ps(&v.x);
  x = _mm_max_ps(x, _mm_setzero_ps());  // maxps returns its second operand (0) for NaN
  x = _mm_min_ps(x, _mm_set1_ps(1.0f));
  __m256d d = _mm256_mul_pd(_mm256_cvtps_pd(x), _mm256_loadu_pd(scale));
  d = _mm256_round_pd(d, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm256_cvtpd_epi32(d));
#else
  for (int c = 0; c < 4; ++c) {
    const double x = v[c] > 0.0f ? (v[c] < 1.0f ? double(v[c]) : 1.0) : 0.0;
    out[c] = uint32_t((x * scale[c] + 0x1p52) - 0x1p52);
  }
#endif
}

inline void encode_rgba8(const glm::vec4& v, uint8_t* dst) {
  static constexpr double kScale[4] = {255.0, 255.0, 255.0, 255.0};
  uint32_t u[4];
  unorm4(v, kScale, u);
  const uint32_t p = u[0] | (u[1] << 8) | (u[2] << 16) | (u[3] << 24);
  std::memcpy(dst, &p, 4);
}
inline void encode_rgba8_srgb(const SrgbTable& t, const glm::vec4& v, uint8_t* dst) {
  static constexpr double kScale[4] = {255.0, 255.0, 255.0, 255.0};
  uint32_t u[4];
  unorm4(v, kScale, u);  // alpha is linear
  const uint32_t p = srgb_encode8(t, v.x) | (srgb_encode8(t, v.y) << 8) | (srgb_encode8(t, v.z) << 16) | (u[3] << 24);
  std::memcpy(dst, &p, 4);
}
inline void encode_rgb10a2(const glm::vec4& v, uint8_t* dst) {
  static constexpr double kScale[4] = {1023.0, 1023.0, 1023.0, 3.0};
  uint32_t u[4];
  unorm4(v, kScale, u);
  const uint32_t p = u[0] | (u[1] << 10) | (u[2] << 20) | (u[3] << 30);
  std::memcpy(dst, &p, 4);
}
inline void encode_rgba16f(const glm::vec4& v, uint8_t* dst) {
#if defined(__F16C__)
  // Hardware conversion is IEEE round-to-nearest-even with denormals and quiet NaNs, as the scalar code.
  _mm_storel_epi64(reinterpret_cast<__m128i*>(dst), _mm_cvtps_ph(_mm_loadu_ps(&v.x), _MM_FROUND_TO_NEAREST_INT));
#else
  const uint16_t h[4] = {float_to_half(v.x), float_to_half(v.y), float_to_half(v.z), float_to_half(v.w)};
  std::memcpy(dst, h, 8);
#endif
}

#if defined(__FMA__)
// float(code) / max without a divide: q = code * (1 / max) is within an ulp of the quotient, the residual
// code - q * max is exact in an FMA, and one correction step gives the IEEE quotient (checked for every
// 8-, 10- and 2-bit code in test_sampler).
inline __m128 unorm_quotient(__m128 code, __m128 max, __m128 inv_max) {
  const __m128 q = _mm_mul_ps(code, inv_max);
  return _mm_fmadd_ps(_mm_fnmadd_ps(q, max, code), inv_max, q);
}
inline __m256 unorm_quotient(__m256 code, __m256 max, __m256 inv_max) {
  const __m256 q = _mm256_mul_ps(code, inv_max);
  return _mm256_fmadd_ps(_mm256_fnmadd_ps(q, max, code), inv_max, q);
}
#endif
// float(code) / max for codes of at most 10 bits: the product in double rounds to the same float as the
// float division (checked for every code in test_sampler), and avoids the divide.
inline float unorm_code_to_float(uint32_t code, double inv_max) { return float(double(code) * inv_max); }

inline glm::vec4 decode_unorm4(uint32_t p, int bits_rgb) {
#if defined(__AVX2__) && defined(__FMA__)
  const __m128i sh = bits_rgb == 8 ? _mm_setr_epi32(0, 8, 16, 24) : _mm_setr_epi32(0, 10, 20, 30);
  const __m128i mask = bits_rgb == 8 ? _mm_set1_epi32(0xFF) : _mm_setr_epi32(0x3FF, 0x3FF, 0x3FF, 3);
  const __m128 max = bits_rgb == 8 ? _mm_set1_ps(255.0f) : _mm_setr_ps(1023.0f, 1023.0f, 1023.0f, 3.0f);
  const __m128 inv = bits_rgb == 8 ? _mm_set1_ps(1.0f / 255.0f)
                                   : _mm_setr_ps(1.0f / 1023.0f, 1.0f / 1023.0f, 1.0f / 1023.0f, 1.0f / 3.0f);
  const __m128i c = _mm_and_si128(_mm_srlv_epi32(_mm_set1_epi32(int(p)), sh), mask);
  glm::vec4 out;
  _mm_storeu_ps(&out.x, unorm_quotient(_mm_cvtepi32_ps(c), max, inv));
  return out;
#else
  if (bits_rgb == 8)
    return {unorm_code_to_float(p & 0xFFu, 1.0 / 255.0), unorm_code_to_float((p >> 8) & 0xFFu, 1.0 / 255.0),
            unorm_code_to_float((p >> 16) & 0xFFu, 1.0 / 255.0), unorm_code_to_float(p >> 24, 1.0 / 255.0)};
  return {unorm_code_to_float(p & 0x3FFu, 1.0 / 1023.0), unorm_code_to_float((p >> 10) & 0x3FFu, 1.0 / 1023.0),
          unorm_code_to_float((p >> 20) & 0x3FFu, 1.0 / 1023.0), unorm_code_to_float(p >> 30, 1.0 / 3.0)};
#endif
}
inline glm::vec4 decode_rgba8(const uint8_t* src) {
  uint32_t p;
  std::memcpy(&p, src, 4);
  return decode_unorm4(p, 8);
}
inline glm::vec4 decode_rgb10a2(const uint8_t* src) {
  uint32_t p;
  std::memcpy(&p, src, 4);
  return decode_unorm4(p, 10);
}
inline glm::vec4 decode_rgba8_srgb(const SrgbTable& t, const uint8_t* src) {
  return {t.decode[src[0]], t.decode[src[1]], t.decode[src[2]], unorm_code_to_float(src[3], 1.0 / 255.0)};
}
inline glm::vec4 decode_rgba16f(const uint8_t* src) {
#if defined(__F16C__)
  glm::vec4 out;
  _mm_storeu_ps(&out.x, _mm_cvtph_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(src))));
  return out;
#else
  uint16_t h[4];
  std::memcpy(h, src, 8);
  return {half_to_float(h[0]), half_to_float(h[1]), half_to_float(h[2]), half_to_float(h[3])};
#endif
}
inline glm::vec4 decode_d32f(const uint8_t* src) {
  float d;
  std::memcpy(&d, src, 4);
  return {d, 0.0f, 0.0f, 1.0f};
}
// One texel of any format: the inline decoders above for their formats, decode_color for the rest.
inline glm::vec4 decode(Format f, const uint8_t* src) {
  switch (f) {
    case Format::RGBA8: return decode_rgba8(src);
    case Format::RGBA8_SRGB: return decode_rgba8_srgb(srgb_table(), src);
    case Format::RGBA16F: return decode_rgba16f(src);
    case Format::RGB10A2: return decode_rgb10a2(src);
    case Format::D32F: return decode_d32f(src);
    default: return decode_color(f, src);
  }
}

}  // namespace format_fast

}  // namespace tessera
