// Texel formats: the table of format properties and exact encode/decode of every format.
// encode_color/decode_color run once per fragment or texel read, so they avoid allocation and do the
// work with integer bit manipulation (plus F16C for half when the build targets it).
#include "format.h"

#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "common.h"


namespace tessera {

namespace {

constexpr std::array<FormatInfo, size_t(Format::Count)> kFormats = {{
    // name          bytes ch depth  stencil float  srgb
    {"R8",           1,    1, false, false, false, false},
    {"RG8",          2,    2, false, false, false, false},
    {"RGBA8",        4,    4, false, false, false, false},
    {"RGBA8_SRGB",   4,    4, false, false, false, true},
    {"RGB10A2",      4,    4, false, false, false, false},
    {"R11G11B10F",   4,    3, false, false, true,  false},
    {"R16F",         2,    1, false, false, true,  false},
    {"RG16F",        4,    2, false, false, true,  false},
    {"RGBA16F",      8,    4, false, false, true,  false},
    {"R32F",         4,    1, false, false, true,  false},
    {"RG32F",        8,    2, false, false, true,  false},
    {"RGBA32F",      16,   4, false, false, true,  false},
    {"D32F",         4,    0, true,  false, true,  false},
    {"D24S8",        4,    0, true,  true,  false, false},
    {"S8",           1,    0, false, true,  false, false},
    {"D16",          2,    0, true,  false, false, false},
    {"BGRA8",        4,    4, false, false, false, false},
    {"BGRA8_SRGB",   4,    4, false, false, false, true},
}};

[[noreturn]] void bad_format(const char* what, Format f) {
  throw InternalError(std::string("invariant broken: ") + what + " called with format " +
                      std::to_string(int(f)));
}

// ---- small floats -------------------------------------------------------------------------------
// Half, uf11 and uf10 share the layout "5-bit exponent (bias 15), M-bit mantissa", so one routine
// converts a non-negative float (sign bit already removed) to any of them.
template <int M>
inline uint32_t to_small_float(uint32_t abs_bits) {
  constexpr uint32_t kInf = 0x1Fu << M;
  constexpr int kShift = 23 - M;  // mantissa bits dropped
  if (abs_bits > 0x7F800000u) {
    // NaN: keep the top payload bits and force the quiet bit so the result stays a NaN.
    return kInf | (1u << (M - 1)) | ((abs_bits >> kShift) & ((1u << M) - 1));
  }
  if (abs_bits >= 0x38800000u) {  // >= 2^-14: normal in the target (or overflow / Inf)
    uint32_t r = abs_bits - 0x38000000u;  // rebias exponent 127 -> 15
    // Round to nearest even on the dropped bits; a carry correctly bumps the exponent.
    r += (1u << (kShift - 1)) - 1 + ((r >> kShift) & 1u);
    r >>= kShift;
    return r < kInf ? r : kInf;  // everything past the largest finite value becomes +Inf
  }
  // Subnormal target: value / 2^-(14+M) rounded to nearest even.
  const int exponent = int(abs_bits >> 23);
  const int shift = 136 - M - exponent;  // 136 = 127 + 23 - 14
  if (shift > 24) return 0;             // below half the smallest subnormal (incl. float subnormals)
  const uint32_t mant = (abs_bits & 0x7FFFFFu) | 0x800000u;
  uint32_t q = mant >> shift;
  const uint32_t rem = mant & ((1u << shift) - 1);
  const uint32_t half = 1u << (shift - 1);
  q += uint32_t(rem > half) | (uint32_t(rem == half) & (q & 1u));
  return q;  // a round-up to 1 << M is exactly the smallest normal
}

template <int M>
inline uint32_t from_small_float_bits(uint32_t v) {
  const uint32_t e = (v >> M) & 0x1Fu;
  const uint32_t m = v & ((1u << M) - 1);
  if (e == 0) {
    // Subnormal: m * 2^-(14+M), exact in float.
    return std::bit_cast<uint32_t>(float(m) * (1.0f / float(1u << (14 + M))));
  }
  if (e == 31) return 0x7F800000u | (m << (23 - M));  // Inf / NaN with its payload
  return ((e + 112u) << 23) | (m << (23 - M));
}

// ---- UNORM --------------------------------------------------------------------------------------
// Round to nearest even of a non-negative double below 2^51: adding and removing 2^52 leaves the
// rounded integer because doubles at that magnitude have no fraction bits (default rounding mode).
inline double round_even(double x) { return (x + 0x1p52) - 0x1p52; }

inline uint32_t unorm(float v, double max_code) {
  // The comparisons send NaN to 0; the product is exact in double for up to 29 bits.
  const double x = v > 0.0f ? (v < 1.0f ? double(v) : 1.0) : 0.0;
  return uint32_t(round_even(x * max_code));
}
inline uint8_t unorm8(float v) { return uint8_t(unorm(v, 255.0)); }

constexpr std::array<float, 256> kUnorm8 = [] {
  std::array<float, 256> t{};
  for (int i = 0; i < 256; ++i) t[i] = float(i) / 255.0f;
  return t;
}();

// ---- sRGB ---------------------------------------------------------------------------------------
double srgb_encode_exact(double l) {
  return l <= 0.0031308 ? l * 12.92 : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055;
}
double srgb_decode_exact(double e) {
  return e <= 0.04045 ? e / 12.92 : std::pow((e + 0.055) / 1.055, 2.4);
}
// The 8-bit code of the exact encode: round to nearest of encode(l) * 255 (l clamped, NaN -> 0).
int srgb_code_exact(float l) {
  const double x = l > 0.0f ? (l < 1.0f ? double(l) : 1.0) : 0.0;
  return int(std::floor(srgb_encode_exact(x) * 255.0 + 0.5));
}

}  // namespace

namespace format_fast {
namespace {
SrgbTable build_srgb_table() {
  SrgbTable t{};
  for (int i = 0; i < 256; ++i) t.decode[i] = float(srgb_decode_exact(i / 255.0));
  for (int k = 0; k < 255; ++k) {
    // Start at the crossing point and step to the exact float boundary of the exact formula, so the
    // lookup gives bit-identical codes to srgb_code_exact for every float.
    float f = float(srgb_decode_exact((k + 0.5) / 255.0));
    while (srgb_code_exact(f) > k) f = std::nextafter(f, -1.0f);
    while (srgb_code_exact(f) <= k) f = std::nextafter(f, 2.0f);
    t.threshold[k] = f;
  }
  t.threshold[255] = std::numeric_limits<float>::infinity();
  TESSERA_CHECK(t.threshold[0] > 0x1p-13f, "sRGB code 0 covers [0, 2^-13)");
  for (uint32_t i = 0; i < 13 * 128; ++i) {
    const float lo = std::bit_cast<float>((i + (114u << 7)) << 16);      // bucket start
    const float hi = std::bit_cast<float>(((i + (114u << 7) + 1) << 16) - 1);  // last float in it
    uint32_t code = 0;
    while (code < 255 && t.threshold[code] <= lo) ++code;
    t.bucket[i] = uint8_t(code);
    uint32_t last = code;
    while (last < 255 && t.threshold[last] <= hi) ++last;
    TESSERA_CHECK(last - code <= 1, "at most one sRGB code boundary per bucket");
  }
  return t;
}
}  // namespace

const SrgbTable& srgb_table() {
  static const SrgbTable table = build_srgb_table();  // thread-safe static init
  return table;
}
}  // namespace format_fast

namespace {

// ---- raw loads and stores (texel pointers carry no alignment) ----------------------------------
inline void store_u32(uint8_t* dst, uint32_t v) { std::memcpy(dst, &v, 4); }
inline uint32_t load_u32(const uint8_t* src) {
  uint32_t v;
  std::memcpy(&v, src, 4);
  return v;
}
inline void store_u16(uint8_t* dst, uint16_t v) { std::memcpy(dst, &v, 2); }
inline uint16_t load_u16(const uint8_t* src) {
  uint16_t v;
  std::memcpy(&v, src, 2);
  return v;
}
inline void store_f32(uint8_t* dst, float v) { std::memcpy(dst, &v, 4); }
inline float load_f32(const uint8_t* src) {
  float v;
  std::memcpy(&v, src, 4);
  return v;
}

// Stencil from a colour value: round to nearest even of the value clamped to [0, 255].
inline uint8_t stencil_from_float(float v) {
  const double x = v > 0.0f ? (v < 255.0f ? double(v) : 255.0) : 0.0;
  return uint8_t(round_even(x));
}

}  // namespace

const FormatInfo& format_info(Format f) {
  if (size_t(f) >= kFormats.size()) bad_format("format_info", f);
  return kFormats[size_t(f)];
}

std::optional<Format> parse_format(std::string_view name) {
  for (size_t i = 0; i < kFormats.size(); ++i)
    if (name == kFormats[i].name) return Format(i);
  return std::nullopt;
}

// ---- scalar conversions -------------------------------------------------------------------------

uint16_t float_to_half(float v) {
  const uint32_t x = std::bit_cast<uint32_t>(v);
  return uint16_t(((x >> 16) & 0x8000u) | to_small_float<10>(x & 0x7FFFFFFFu));
}

float half_to_float(uint16_t h) {
  const uint32_t sign = uint32_t(h & 0x8000u) << 16;
  return std::bit_cast<float>(sign | from_small_float_bits<10>(h & 0x7FFFu));
}

uint32_t float_to_uf11(float v) {
  const uint32_t x = std::bit_cast<uint32_t>(v);
  if ((x & 0x7FFFFFFFu) > 0x7F800000u) return to_small_float<6>(x & 0x7FFFFFFFu);  // NaN of any sign
  if (x >> 31) return 0;                                                              // negatives, -0, -Inf
  return to_small_float<6>(x);
}
float uf11_to_float(uint32_t v) { return std::bit_cast<float>(from_small_float_bits<6>(v & 0x7FFu)); }

uint32_t float_to_uf10(float v) {
  const uint32_t x = std::bit_cast<uint32_t>(v);
  if ((x & 0x7FFFFFFFu) > 0x7F800000u) return to_small_float<5>(x & 0x7FFFFFFFu);
  if (x >> 31) return 0;
  return to_small_float<5>(x);
}
float uf10_to_float(uint32_t v) { return std::bit_cast<float>(from_small_float_bits<5>(v & 0x3FFu)); }

float srgb_encode(float linear) {
  const double x = linear > 0.0f ? (linear < 1.0f ? double(linear) : 1.0) : 0.0;
  return float(srgb_encode_exact(x));
}
float srgb_decode(float encoded) {
  const double x = encoded > 0.0f ? (encoded < 1.0f ? double(encoded) : 1.0) : 0.0;
  return float(srgb_decode_exact(x));
}

uint32_t float_to_unorm(float v, int bits) { return unorm(v, double((1u << bits) - 1)); }
float unorm_to_float(uint32_t v, int bits) { return float(v) / float((1u << bits) - 1); }

// ---- colour -------------------------------------------------------------------------------------

void encode_color(Format f, const glm::vec4& v, uint8_t* dst) {
  // The common render-target formats first, ahead of the general switch.
  if (f == Format::RGBA16F) return format_fast::encode_rgba16f(v, dst);
  if (f == Format::RGBA8) return format_fast::encode_rgba8(v, dst);
  switch (f) {
    case Format::R8: dst[0] = unorm8(v.x); return;
    case Format::RG8: dst[0] = unorm8(v.x); dst[1] = unorm8(v.y); return;
    case Format::RGBA8_SRGB: return format_fast::encode_rgba8_srgb(format_fast::srgb_table(), v, dst);
    case Format::RGB10A2: return format_fast::encode_rgb10a2(v, dst);
    case Format::R11G11B10F:
      store_u32(dst, float_to_uf11(v.x) | (float_to_uf11(v.y) << 11) | (float_to_uf10(v.z) << 22));
      return;
    case Format::R16F: store_u16(dst, float_to_half(v.x)); return;
    case Format::RG16F: store_u32(dst, uint32_t(float_to_half(v.x)) | (uint32_t(float_to_half(v.y)) << 16)); return;
    case Format::R32F: store_f32(dst, v.x); return;
    case Format::RG32F: std::memcpy(dst, &v.x, 8); return;
    case Format::RGBA32F: std::memcpy(dst, &v.x, 16); return;
    // Depth/stencil through the colour interface (mip generation, generic copies): depth from x,
    // stencil from x for S8; D24S8 keeps its stencil bits.
    case Format::D32F: store_f32(dst, v.x); return;
    case Format::D24S8: encode_depth(f, v.x, dst); return;
    case Format::S8: dst[0] = stencil_from_float(v.x); return;
    case Format::D16: encode_depth(f, v.x, dst); return;
    case Format::BGRA8: return format_fast::encode_rgba8(glm::vec4(v.z, v.y, v.x, v.w), dst);
    case Format::BGRA8_SRGB:
      return format_fast::encode_rgba8_srgb(format_fast::srgb_table(), glm::vec4(v.z, v.y, v.x, v.w), dst);
    default: break;
  }
  bad_format("encode_color", f);
}

glm::vec4 decode_color(Format f, const uint8_t* src) {
  if (f == Format::RGBA16F) return format_fast::decode_rgba16f(src);
  if (f == Format::RGBA8) return format_fast::decode_rgba8(src);
  if (f == Format::D32F) return {load_f32(src), 0.0f, 0.0f, 1.0f};
  switch (f) {
    case Format::R8: return {kUnorm8[src[0]], 0.0f, 0.0f, 1.0f};
    case Format::RG8: return {kUnorm8[src[0]], kUnorm8[src[1]], 0.0f, 1.0f};
    case Format::RGBA8_SRGB: return format_fast::decode_rgba8_srgb(format_fast::srgb_table(), src);
    case Format::RGB10A2: return format_fast::decode_rgb10a2(src);
    case Format::R11G11B10F: {
      const uint32_t p = load_u32(src);
      return {uf11_to_float(p & 0x7FFu), uf11_to_float((p >> 11) & 0x7FFu), uf10_to_float(p >> 22), 1.0f};
    }
    case Format::R16F: return {half_to_float(load_u16(src)), 0.0f, 0.0f, 1.0f};
    case Format::RG16F: {
      const uint32_t p = load_u32(src);
      return {half_to_float(uint16_t(p)), half_to_float(uint16_t(p >> 16)), 0.0f, 1.0f};
    }
    case Format::R32F: return {load_f32(src), 0.0f, 0.0f, 1.0f};
    case Format::RG32F: return {load_f32(src), load_f32(src + 4), 0.0f, 1.0f};
    case Format::RGBA32F: return {load_f32(src), load_f32(src + 4), load_f32(src + 8), load_f32(src + 12)};
    // Sampling a depth/stencil texture reads the depth (or stencil value) in x, as (D, 0, 0, 1).
    case Format::D24S8: return {decode_depth(f, src), 0.0f, 0.0f, 1.0f};
    case Format::S8: return {float(src[0]), 0.0f, 0.0f, 1.0f};
    case Format::D16: return {decode_depth(f, src), 0.0f, 0.0f, 1.0f};
    case Format::BGRA8: {
      const glm::vec4 c = format_fast::decode_rgba8(src);
      return {c.z, c.y, c.x, c.w};
    }
    case Format::BGRA8_SRGB: {
      const glm::vec4 c = format_fast::decode_rgba8_srgb(format_fast::srgb_table(), src);
      return {c.z, c.y, c.x, c.w};
    }
    default: break;
  }
  bad_format("decode_color", f);
}

// ---- depth / stencil ----------------------------------------------------------------------------

void encode_depth(Format f, float depth, uint8_t* dst) {
  if (f == Format::D32F) return store_f32(dst, depth);
  if (f == Format::D24S8) {
    const uint32_t stencil_bits = load_u32(dst) & 0xFF000000u;
    store_u32(dst, stencil_bits | unorm(depth, 16777215.0));
    return;
  }
  if (f == Format::D16) return store_u16(dst, uint16_t(unorm(depth, 65535.0)));
  bad_format("encode_depth", f);
}

float decode_depth(Format f, const uint8_t* src) {
  if (f == Format::D32F) return load_f32(src);
  if (f == Format::D24S8) return float(load_u32(src) & 0xFFFFFFu) / 16777215.0f;
  if (f == Format::D16) return float(load_u16(src)) / 65535.0f;
  bad_format("decode_depth", f);
}

void encode_stencil(Format f, uint8_t stencil, uint8_t* dst) {
  if (f == Format::D24S8) {
    dst[3] = stencil;  // high byte of the little-endian word
    return;
  }
  if (f == Format::S8) {
    dst[0] = stencil;
    return;
  }
  bad_format("encode_stencil", f);
}

uint8_t decode_stencil(Format f, const uint8_t* src) {
  if (f == Format::D24S8) return src[3];
  if (f == Format::S8) return src[0];
  bad_format("decode_stencil", f);
}

}  // namespace tessera
