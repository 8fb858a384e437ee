// Texel formats with exact storage semantics: a write quantizes as the real format does.
#pragma once
#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <optional>
#include <string_view>

namespace tessera {

enum class Format : uint8_t {
  R8, RG8, RGBA8, RGBA8_SRGB, RGB10A2, R11G11B10F,
  R16F, RG16F, RGBA16F, R32F, RG32F, RGBA32F,
  D32F, D24S8, S8,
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
// in the low 24 bits and stencil in the high 8 bits of a little-endian uint32; S8 is one byte.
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

}  // namespace tessera
