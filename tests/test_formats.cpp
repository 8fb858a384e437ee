// Texel formats: every format's encode/decode against slow references written here from the definitions
// (long double / double arithmetic and explicit bit assembly), not from the code under test.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "sim/format.h"
#include "sim/common.h"
#include "sim/sampler.h"
#include "sim/texture.h"

using namespace tessera;

namespace {

uint32_t bits(float f) { return std::bit_cast<uint32_t>(f); }
float from_bits(uint32_t b) { return std::bit_cast<float>(b); }
const float kNaN = std::numeric_limits<float>::quiet_NaN();
const float kInf = std::numeric_limits<float>::infinity();

// Reference: a non-negative finite value to an unsigned float with 5 exponent bits (bias 15) and M
// mantissa bits, round to nearest even, overflow to Inf. Uses double scaling by powers of two (exact)
// and rint (round to nearest even in the default mode).
uint32_t ref_small_float(double a, int m_bits) {
  const uint32_t inf = 0x1Fu << m_bits;
  if (std::isinf(a)) return inf;
  const double smallest_normal = std::ldexp(1.0, -14);
  if (a < smallest_normal) return uint32_t(std::rint(std::ldexp(a, 14 + m_bits)));  // 1 << M = smallest normal
  int e = std::ilogb(a);
  double n = std::rint(std::ldexp(a, m_bits - e));  // in [2^M, 2^(M+1)]
  if (n == std::ldexp(1.0, m_bits + 1)) {
    n /= 2;
    ++e;
  }
  if (e > 15) return inf;
  return (uint32_t(e + 15) << m_bits) | (uint32_t(n) - (1u << m_bits));
}
uint16_t ref_half(float v) {
  const uint32_t sign = std::signbit(v) ? 0x8000u : 0u;
  return uint16_t(sign | ref_small_float(std::fabs(double(v)), 10));
}
// Reference decode from the definition: (-1)^s 2^(e-15) (1 + m/2^M), subnormal 2^-14 m/2^M.
double ref_small_to_double(uint32_t v, int m_bits) {
  const uint32_t e = (v >> m_bits) & 0x1F, m = v & ((1u << m_bits) - 1);
  if (e == 31) return m ? std::numeric_limits<double>::quiet_NaN() : HUGE_VAL;
  if (e == 0) return std::ldexp(double(m), -14 - m_bits);
  return std::ldexp(1.0 + std::ldexp(double(m), -m_bits), int(e) - 15);
}

// UNORM reference in long double (64-bit mantissa: the product is exact).
uint32_t ref_unorm(float v, int b) {
  long double x = std::isnan(v) ? 0.0L : std::fmin(std::fmax(double(v), 0.0), 1.0);
  return uint32_t(std::nearbyintl(x * ((1ul << b) - 1)));
}

long double ref_srgb_encode(long double l) {
  return l <= 0.0031308L ? 12.92L * l : 1.055L * std::pow(l, 1.0L / 2.4L) - 0.055L;
}
long double ref_srgb_decode(long double e) {
  return e <= 0.04045L ? e / 12.92L : std::pow((e + 0.055L) / 1.055L, 2.4L);
}
uint8_t ref_srgb_code(float l) {
  long double x = std::isnan(l) ? 0.0L : std::fmin(std::fmax(double(l), 0.0), 1.0);
  return uint8_t(std::floor(ref_srgb_encode(x) * 255.0L + 0.5L));
}

// Floats worth testing: specials, powers of two, halfway points, and a seeded random spread of bits.
std::vector<float> probe_floats() {
  std::vector<float> v = {0.0f, -0.0f, 1.0f, -1.0f, 0.5f, 65504.0f, 65520.0f, 65519.996f, 1e-7f, 1e-8f,
                          5.9604645e-8f, 2.9802322e-8f, 2.9802326e-8f, 6.1035156e-5f, 6.1e-5f, 1e30f, -1e30f,
                          std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::max(), kInf,
                          -kInf, 65024.0f, 65280.0f, 64512.0f, 3.0e-5f};
  for (int e = -30; e <= 17; ++e) {
    const float p = std::ldexp(1.0f, e);
    v.push_back(p);
    v.push_back(std::nextafter(p, 0.0f));
    v.push_back(std::nextafter(p, kInf));
    v.push_back(p * 1.5f);
  }
  std::mt19937 rng(1234);
  for (int i = 0; i < 200000; ++i) {
    float f = from_bits(uint32_t(rng()));
    if (!std::isnan(f)) v.push_back(f);
    // Values in the half range and their halfway neighbours exercise rounding.
    const float g = std::ldexp(float(rng() & 0xFFFFFF) / float(1 << 24), int(rng() % 48) - 30);
    v.push_back(g);
  }
  // Exact midpoints between consecutive half values (ties) and one float ulp either side.
  for (uint32_t h = 0; h < 0x7BFF; h += 7) {
    const float mid = float((ref_small_to_double(h, 10) + ref_small_to_double(h + 1, 10)) / 2);
    v.push_back(mid);
    v.push_back(std::nextafter(mid, 0.0f));
    v.push_back(std::nextafter(mid, kInf));
  }
  return v;
}

}  // namespace

// ---- format table -------------------------------------------------------------------------------

TEST(Formats, TableNamesAndSizes) {
  struct Row {
    Format f;
    const char* name;
    int bytes, channels;
    bool depth, stencil;
  };
  const Row rows[] = {
      {Format::R8, "R8", 1, 1, false, false},           {Format::RG8, "RG8", 2, 2, false, false},
      {Format::RGBA8, "RGBA8", 4, 4, false, false},     {Format::RGBA8_SRGB, "RGBA8_SRGB", 4, 4, false, false},
      {Format::RGB10A2, "RGB10A2", 4, 4, false, false}, {Format::R11G11B10F, "R11G11B10F", 4, 3, false, false},
      {Format::R16F, "R16F", 2, 1, false, false},       {Format::RG16F, "RG16F", 4, 2, false, false},
      {Format::RGBA16F, "RGBA16F", 8, 4, false, false}, {Format::R32F, "R32F", 4, 1, false, false},
      {Format::RG32F, "RG32F", 8, 2, false, false},     {Format::RGBA32F, "RGBA32F", 16, 4, false, false},
      {Format::D32F, "D32F", 4, 0, true, false},        {Format::D24S8, "D24S8", 4, 0, true, true},
      {Format::S8, "S8", 1, 0, false, true},            {Format::D16, "D16", 2, 0, true, false},
      {Format::BGRA8, "BGRA8", 4, 4, false, false},     {Format::BGRA8_SRGB, "BGRA8_SRGB", 4, 4, false, false},
  };
  ASSERT_EQ(std::size(rows), size_t(Format::Count));
  for (const Row& r : rows) {
    const FormatInfo& i = format_info(r.f);
    EXPECT_STREQ(i.name, r.name);
    EXPECT_EQ(i.bytes, r.bytes) << r.name;
    EXPECT_EQ(i.channels, r.channels) << r.name;
    EXPECT_EQ(i.has_depth, r.depth) << r.name;
    EXPECT_EQ(i.has_stencil, r.stencil) << r.name;
    EXPECT_EQ(is_depth_stencil(r.f), r.depth || r.stencil) << r.name;
    ASSERT_TRUE(parse_format(r.name).has_value()) << r.name;
    EXPECT_EQ(*parse_format(r.name), r.f);
  }
  EXPECT_TRUE(format_info(Format::RGBA8_SRGB).is_srgb);
  EXPECT_FALSE(format_info(Format::RGBA8).is_srgb);
  EXPECT_TRUE(format_info(Format::RGBA16F).is_float);
  EXPECT_TRUE(format_info(Format::R11G11B10F).is_float);
  EXPECT_FALSE(format_info(Format::RGBA8).is_float);
  EXPECT_FALSE(parse_format("rgba8").has_value());  // contract spelling only
  EXPECT_FALSE(parse_format("").has_value());
  EXPECT_FALSE(parse_format("RGBA8 ").has_value());
}

// ---- half ---------------------------------------------------------------------------------------

TEST(Formats, HalfEdgeValues) {
  EXPECT_EQ(float_to_half(0.0f), 0x0000);
  EXPECT_EQ(float_to_half(-0.0f), 0x8000);
  EXPECT_EQ(float_to_half(1.0f), 0x3C00);
  EXPECT_EQ(float_to_half(-2.0f), 0xC000);
  EXPECT_EQ(float_to_half(65504.0f), 0x7BFF);
  EXPECT_EQ(float_to_half(65519.996f), 0x7BFF);  // just below the halfway point to 65536
  EXPECT_EQ(float_to_half(65520.0f), 0x7C00);    // tie rounds to even: overflows to Inf
  EXPECT_EQ(float_to_half(-65520.0f), 0xFC00);
  EXPECT_EQ(float_to_half(1e30f), 0x7C00);
  EXPECT_EQ(float_to_half(kInf), 0x7C00);
  EXPECT_EQ(float_to_half(-kInf), 0xFC00);
  EXPECT_EQ(float_to_half(std::ldexp(1.0f, -24)), 0x0001);  // smallest subnormal
  EXPECT_EQ(float_to_half(std::ldexp(1.0f, -25)), 0x0000);  // tie to even: 0
  EXPECT_EQ(float_to_half(std::ldexp(1.5f, -25)), 0x0001);
  EXPECT_EQ(float_to_half(std::ldexp(3.0f, -25)), 0x0002);  // 1.5 ulp: tie to even 2
  EXPECT_EQ(float_to_half(1e-7f), 0x0002);                  // 1e-7 / 2^-24 = 1.68 -> 2
  EXPECT_EQ(float_to_half(std::ldexp(1.0f, -14)), 0x0400);  // smallest normal
  EXPECT_EQ(float_to_half(std::nextafter(std::ldexp(1.0f, -14), 0.0f)), 0x0400);  // rounds up into normal
  EXPECT_EQ(float_to_half(1.0f + std::ldexp(1.0f, -11)), 0x3C00);                 // tie, even mantissa stays
  EXPECT_EQ(float_to_half(1.0f + 3 * std::ldexp(1.0f, -11)), 0x3C02);             // tie, odd rounds up
  EXPECT_FLOAT_EQ(half_to_float(0x0001), std::ldexp(1.0f, -24));
  EXPECT_EQ(half_to_float(0x7BFF), 65504.0f);
  EXPECT_TRUE(std::isinf(half_to_float(0x7C00)));
  EXPECT_TRUE(std::signbit(half_to_float(0x8000)));
  // NaN stays a quiet NaN both ways.
  const uint16_t hn = float_to_half(kNaN);
  EXPECT_EQ(hn & 0x7C00, 0x7C00);
  EXPECT_NE(hn & 0x03FF, 0);
  EXPECT_NE(hn & 0x0200, 0);
  EXPECT_TRUE(std::isnan(half_to_float(hn)));
  EXPECT_NE(float_to_half(from_bits(0x7F800001u)) & 0x03FF, 0);  // signalling NaN does not become Inf
  EXPECT_TRUE(std::isnan(half_to_float(0x7C01)));
}

TEST(Formats, HalfDecodeEveryValueAndRoundTrip) {
  for (uint32_t h = 0; h < 0x10000; ++h) {
    const float f = half_to_float(uint16_t(h));
    const double ref = ref_small_to_double(h & 0x7FFF, 10) * ((h & 0x8000) ? -1 : 1);
    if (std::isnan(ref)) {
      EXPECT_TRUE(std::isnan(f)) << h;
      continue;
    }
    ASSERT_EQ(double(f), ref) << std::hex << h;
    ASSERT_EQ(float_to_half(f), h) << std::hex << h;
  }
}

TEST(Formats, HalfEncodeMatchesReference) {
  for (float v : probe_floats()) ASSERT_EQ(float_to_half(v), ref_half(v)) << v << " bits " << std::hex << bits(v);
}

TEST(Formats, HalfFormatsThroughEncodeColor) {
  // The RGBA16F fast path and the R16F/RG16F scalar paths agree with the reference per channel.
  const std::vector<float> probe = probe_floats();
  for (size_t i = 0; i + 3 < probe.size(); i += 4) {
    const glm::vec4 v(probe[i], probe[i + 1], probe[i + 2], probe[i + 3]);
    uint16_t h[4];
    encode_color(Format::RGBA16F, v, reinterpret_cast<uint8_t*>(h));
    for (int c = 0; c < 4; ++c) ASSERT_EQ(h[c], ref_half(v[c])) << v[c];
    const glm::vec4 d = decode_color(Format::RGBA16F, reinterpret_cast<uint8_t*>(h));
    for (int c = 0; c < 4; ++c) ASSERT_EQ(bits(d[c]), bits(half_to_float(h[c])));
    uint16_t r[2];
    encode_color(Format::RG16F, v, reinterpret_cast<uint8_t*>(r));
    ASSERT_EQ(r[0], ref_half(v.x));
    ASSERT_EQ(r[1], ref_half(v.y));
    encode_color(Format::R16F, v, reinterpret_cast<uint8_t*>(r));
    ASSERT_EQ(r[0], ref_half(v.x));
  }
  // Missing channels read as (0, 0, 0, 1); NaN survives.
  uint8_t buf[8] = {};
  encode_color(Format::R16F, {0.25f, 9, 9, 9}, buf);
  EXPECT_EQ(decode_color(Format::R16F, buf), glm::vec4(0.25f, 0, 0, 1));
  encode_color(Format::RG16F, {0.25f, -3.0f, 9, 9}, buf);
  EXPECT_EQ(decode_color(Format::RG16F, buf), glm::vec4(0.25f, -3.0f, 0, 1));
  encode_color(Format::RGBA16F, {kNaN, 1e-7f, -0.0f, 70000.0f}, buf);
  const glm::vec4 d = decode_color(Format::RGBA16F, buf);
  EXPECT_TRUE(std::isnan(d.x));
  EXPECT_EQ(d.y, std::ldexp(2.0f, -24));
  EXPECT_TRUE(d.z == 0.0f && std::signbit(d.z));
  EXPECT_TRUE(std::isinf(d.w));
}

// ---- uf11 / uf10 --------------------------------------------------------------------------------

TEST(Formats, SmallUnsignedFloats) {
  EXPECT_EQ(float_to_uf11(65024.0f), 0x7BFu);  // largest uf11
  EXPECT_EQ(float_to_uf10(64512.0f), 0x3DFu);  // largest uf10
  EXPECT_EQ(float_to_uf11(65280.0f), 0x7C0u);  // halfway past the largest: ties to even -> Inf
  EXPECT_EQ(float_to_uf10(65024.0f), 0x3E0u);  // fits uf11 exactly, overflows uf10
  EXPECT_EQ(float_to_uf11(kInf), 0x7C0u);
  EXPECT_EQ(float_to_uf11(-1.0f), 0u);
  EXPECT_EQ(float_to_uf10(-kInf), 0u);
  EXPECT_EQ(float_to_uf11(-0.0f), 0u);
  EXPECT_EQ(float_to_uf11(1.0f), 15u << 6);
  EXPECT_EQ(float_to_uf10(1.0f), 15u << 5);
  EXPECT_EQ(float_to_uf11(std::ldexp(1.0f, -20)), 1u);  // smallest uf11 subnormal 2^-20
  EXPECT_EQ(float_to_uf10(std::ldexp(1.0f, -19)), 1u);  // smallest uf10 subnormal 2^-19
  EXPECT_EQ(uf11_to_float(0x7BF), 65024.0f);
  EXPECT_EQ(uf10_to_float(0x3DF), 64512.0f);
  // NaN (of either sign) stays NaN.
  EXPECT_TRUE(std::isnan(uf11_to_float(float_to_uf11(kNaN))));
  EXPECT_TRUE(std::isnan(uf10_to_float(float_to_uf10(-kNaN))));
  for (float v : probe_floats()) {
    const double a = std::signbit(v) ? 0.0 : double(v);
    ASSERT_EQ(float_to_uf11(v), ref_small_float(a, 6)) << v;
    ASSERT_EQ(float_to_uf10(v), ref_small_float(a, 5)) << v;
  }
  for (uint32_t c = 0; c < 0x7C0; ++c) {
    ASSERT_EQ(double(uf11_to_float(c)), ref_small_to_double(c, 6)) << c;
    ASSERT_EQ(float_to_uf11(uf11_to_float(c)), c);
  }
  for (uint32_t c = 0; c < 0x3E0; ++c) {
    ASSERT_EQ(double(uf10_to_float(c)), ref_small_to_double(c, 5)) << c;
    ASSERT_EQ(float_to_uf10(uf10_to_float(c)), c);
  }
}

TEST(Formats, R11G11B10FLayout) {
  uint8_t buf[4];
  encode_color(Format::R11G11B10F, {1.0f, 2.0f, 0.5f, 0.25f}, buf);
  uint32_t p;
  std::memcpy(&p, buf, 4);
  EXPECT_EQ(p & 0x7FF, ref_small_float(1.0, 6));                 // R: bits 0..10
  EXPECT_EQ((p >> 11) & 0x7FF, ref_small_float(2.0, 6));         // G: bits 11..21
  EXPECT_EQ(p >> 22, ref_small_float(0.5, 5));                   // B: bits 22..31
  EXPECT_EQ(decode_color(Format::R11G11B10F, buf), glm::vec4(1.0f, 2.0f, 0.5f, 1.0f));  // alpha reads 1
  encode_color(Format::R11G11B10F, {-5.0f, 1e9f, kNaN, 0}, buf);
  const glm::vec4 d = decode_color(Format::R11G11B10F, buf);
  EXPECT_EQ(d.x, 0.0f);
  EXPECT_TRUE(std::isinf(d.y));
  EXPECT_TRUE(std::isnan(d.z));
}

// ---- UNORM --------------------------------------------------------------------------------------

TEST(Formats, UnormEdgeValues) {
  EXPECT_EQ(float_to_unorm(0.0f, 8), 0u);
  EXPECT_EQ(float_to_unorm(1.0f, 8), 255u);
  EXPECT_EQ(float_to_unorm(0.5f, 8), 128u);  // 127.5 -> 128 (even)
  EXPECT_EQ(float_to_unorm(0.5f, 10), 512u);  // 511.5 -> 512 (even)
  EXPECT_EQ(float_to_unorm(0.5f, 2), 2u);    // 1.5 -> 2 (even)
  EXPECT_EQ(float_to_unorm(-0.5f, 8), 0u);
  EXPECT_EQ(float_to_unorm(7.0f, 8), 255u);
  EXPECT_EQ(float_to_unorm(kNaN, 8), 0u);
  EXPECT_EQ(float_to_unorm(-kInf, 8), 0u);
  EXPECT_EQ(float_to_unorm(kInf, 8), 255u);
  EXPECT_EQ(float_to_unorm(1.0f, 24), 0xFFFFFFu);
  EXPECT_EQ(unorm_to_float(255, 8), 1.0f);
  EXPECT_EQ(unorm_to_float(0, 8), 0.0f);
  for (int b : {2, 8, 10, 24}) {
    const uint32_t max = (1u << b) - 1;
    for (uint32_t c = 0; c <= max; c += (b == 24 ? 4099 : 1)) {
      ASSERT_EQ(unorm_to_float(c, b), float(c) / float(max));  // Vulkan: exact division, correctly rounded
      ASSERT_EQ(float_to_unorm(unorm_to_float(c, b), b), c);
      // Halfway points and their neighbours.
      const float mid = float((double(c) + 0.5) / max);
      for (float v : {mid, std::nextafter(mid, 0.0f), std::nextafter(mid, 2.0f)})
        ASSERT_EQ(float_to_unorm(v, b), ref_unorm(v, b)) << v << " bits " << b;
    }
  }
  for (float v : probe_floats()) {
    ASSERT_EQ(float_to_unorm(v, 8), ref_unorm(v, 8)) << v;
    ASSERT_EQ(float_to_unorm(v, 24), ref_unorm(v, 24)) << v;
  }
}

TEST(Formats, Unorm8Formats) {
  uint8_t b[4];
  encode_color(Format::RGBA8, {0.0f, 1.0f, 0.5f, kNaN}, b);
  EXPECT_EQ(b[0], 0);
  EXPECT_EQ(b[1], 255);
  EXPECT_EQ(b[2], 128);
  EXPECT_EQ(b[3], 0);
  encode_color(Format::RGBA8, {-1.0f, 2.0f, 0.2f, 0.8f}, b);
  EXPECT_EQ(b[0], 0);
  EXPECT_EQ(b[1], 255);
  EXPECT_EQ(b[2], ref_unorm(0.2f, 8));
  EXPECT_EQ(b[3], ref_unorm(0.8f, 8));
  for (int c = 0; c < 256; ++c) {
    const uint8_t t[4] = {uint8_t(c), uint8_t(255 - c), uint8_t(c / 2), uint8_t(c ^ 0x5A)};
    const glm::vec4 v = decode_color(Format::RGBA8, t);
    for (int k = 0; k < 4; ++k) ASSERT_EQ(v[k], float(t[k]) / 255.0f);
    uint8_t back[4];
    encode_color(Format::RGBA8, v, back);
    ASSERT_EQ(std::memcmp(back, t, 4), 0);
    // R8 and RG8 store the leading channels; missing ones read (0, 0, 1).
    encode_color(Format::R8, v, back);
    ASSERT_EQ(back[0], t[0]);
    ASSERT_EQ(decode_color(Format::R8, back), glm::vec4(v.x, 0, 0, 1));
    encode_color(Format::RG8, v, back);
    ASSERT_EQ(back[0], t[0]);
    ASSERT_EQ(back[1], t[1]);
    ASSERT_EQ(decode_color(Format::RG8, back), glm::vec4(v.x, v.y, 0, 1));
  }
}

TEST(Formats, RGB10A2Layout) {
  auto packed = [](glm::vec4 v) {
    uint8_t b[4];
    encode_color(Format::RGB10A2, v, b);
    uint32_t p;
    std::memcpy(&p, b, 4);
    return p;
  };
  EXPECT_EQ(packed({1, 0, 0, 0}), 0x3FFu);
  EXPECT_EQ(packed({0, 1, 0, 0}), 0x3FFu << 10);
  EXPECT_EQ(packed({0, 0, 1, 0}), 0x3FFu << 20);
  EXPECT_EQ(packed({0, 0, 0, 1}), 0xC0000000u);
  EXPECT_EQ(packed({0.5f, 0, 0, 0.5f}), 512u | (2u << 30));  // both halfway: to even
  EXPECT_EQ(packed({0, 0, 0, 1.0f / 3.0f}), 1u << 30);
  EXPECT_EQ(packed({-1, 2, kNaN, 5}), (0x3FFu << 10) | (3u << 30));
  const uint32_t p = 123u | (456u << 10) | (789u << 20) | (2u << 30);
  uint8_t b[4];
  std::memcpy(b, &p, 4);
  const glm::vec4 v = decode_color(Format::RGB10A2, b);
  EXPECT_EQ(v, glm::vec4(123.0f / 1023, 456.0f / 1023, 789.0f / 1023, 2.0f / 3));
  EXPECT_EQ(packed(v), p);
  for (uint32_t c = 0; c < 1024; ++c) ASSERT_EQ(packed({c / 1023.0f, 0, 0, 0}), c);
}

// ---- sRGB ---------------------------------------------------------------------------------------

TEST(Formats, SrgbKnownValuesAndTables) {
  uint8_t b[4];
  encode_color(Format::RGBA8_SRGB, {0.5f, 0.0f, 1.0f, 0.5f}, b);
  EXPECT_EQ(b[0], 188);  // encode(0.5) = 0.7354 -> 187.5.. -> 188
  EXPECT_EQ(b[1], 0);
  EXPECT_EQ(b[2], 255);
  EXPECT_EQ(b[3], 128);  // alpha is linear UNORM
  encode_color(Format::RGBA8_SRGB, {0.0031308f, 0.214f, -1.0f, kNaN}, b);
  EXPECT_EQ(b[0], ref_srgb_code(0.0031308f));
  EXPECT_EQ(b[1], ref_srgb_code(0.214f));
  EXPECT_EQ(b[2], 0);
  EXPECT_EQ(b[3], 0);
  EXPECT_NEAR(srgb_encode(0.5f), 0.735357f, 1e-6);
  EXPECT_NEAR(srgb_decode(0.735357f), 0.5f, 1e-6);
  EXPECT_EQ(srgb_encode(2.0f), 1.0f);
  EXPECT_EQ(srgb_encode(-1.0f), 0.0f);

  float previous = -1.0f;
  for (int i = 0; i < 256; ++i) {
    const uint8_t t[4] = {uint8_t(i), 0, 0, uint8_t(i)};
    const glm::vec4 v = decode_color(Format::RGBA8_SRGB, t);
    EXPECT_GT(v.x, previous) << i;  // strictly increasing
    previous = v.x;
    EXPECT_NEAR(v.x, double(ref_srgb_decode(i / 255.0L)), 1e-7 + 1e-7 * v.x) << i;
    EXPECT_EQ(v.w, i / 255.0f);
    uint8_t back[4];
    encode_color(Format::RGBA8_SRGB, v, back);
    ASSERT_EQ(back[0], i);  // encode(decode(i)) == i
    ASSERT_EQ(back[3], i);
  }
  const uint8_t white[4] = {255, 255, 255, 255};
  EXPECT_EQ(decode_color(Format::RGBA8_SRGB, white), glm::vec4(1.0f));
}

TEST(Formats, SrgbEncodeMatchesExactFormula) {
  std::mt19937 rng(99);
  std::vector<float> v = probe_floats();
  for (int i = 0; i < 300000; ++i) v.push_back(float(rng() & 0xFFFFFF) / float(1 << 24));
  // Every crossing point of the 8-bit code and the floats around it.
  for (int k = 0; k < 255; ++k) {
    float f = float(ref_srgb_decode((k + 0.5L) / 255.0L));
    for (int d = 0; d < 4; ++d) f = std::nextafter(f, 0.0f);
    for (int d = 0; d < 8; ++d, f = std::nextafter(f, 1.0f)) v.push_back(f);
  }
  for (float f : v) {
    uint8_t b[4];
    encode_color(Format::RGBA8_SRGB, {f, f, f, 0}, b);
    ASSERT_EQ(b[0], ref_srgb_code(f)) << f << " bits " << std::hex << bits(f);
  }
}

// ---- 32-bit float -------------------------------------------------------------------------------

TEST(Formats, Float32FormatsStoreBitsExactly) {
  const glm::vec4 v(1.0f / 3.0f, -1e-40f, from_bits(0x7FC12345u), -kInf);
  uint8_t b[16];
  encode_color(Format::RGBA32F, v, b);
  const glm::vec4 d = decode_color(Format::RGBA32F, b);
  for (int c = 0; c < 4; ++c) EXPECT_EQ(bits(d[c]), bits(v[c]));  // NaN payload and denormal kept
  encode_color(Format::RG32F, v, b);
  EXPECT_EQ(bits(decode_color(Format::RG32F, b).y), bits(v.y));
  EXPECT_EQ(decode_color(Format::RG32F, b).z, 0.0f);
  EXPECT_EQ(decode_color(Format::RG32F, b).w, 1.0f);
  encode_color(Format::R32F, v, b);
  EXPECT_EQ(bits(decode_color(Format::R32F, b).x), bits(v.x));
  EXPECT_EQ(decode_color(Format::R32F, b).w, 1.0f);
}

// ---- depth / stencil ----------------------------------------------------------------------------

TEST(Formats, DepthStencil) {
  uint8_t b[4] = {};
  for (float d : {0.0f, 1.0f, 0.1f, 0.999999f, -0.0f, 2.5f}) {
    encode_depth(Format::D32F, d, b);
    EXPECT_EQ(bits(decode_depth(Format::D32F, b)), bits(d));  // stored as is
    EXPECT_EQ(bits(decode_color(Format::D32F, b).x), bits(d));
  }

  auto word = [&] {
    uint32_t p;
    std::memcpy(&p, b, 4);
    return p;
  };
  std::memset(b, 0, 4);
  encode_depth(Format::D24S8, 1.0f, b);
  EXPECT_EQ(word(), 0x00FFFFFFu);
  encode_stencil(Format::D24S8, 0xAB, b);
  EXPECT_EQ(word(), 0xABFFFFFFu);  // stencil in the high byte, depth kept
  encode_depth(Format::D24S8, 0.0f, b);
  EXPECT_EQ(word(), 0xAB000000u);  // depth write keeps the stencil
  EXPECT_EQ(decode_stencil(Format::D24S8, b), 0xAB);
  encode_depth(Format::D24S8, 0.5f, b);
  EXPECT_EQ(word() & 0xFFFFFF, 0x800000u);  // 8388607.5 -> even
  encode_depth(Format::D24S8, 3.0f, b);
  EXPECT_EQ(word() & 0xFFFFFF, 0xFFFFFFu);  // clamped
  encode_depth(Format::D24S8, -1.0f, b);
  EXPECT_EQ(word() & 0xFFFFFF, 0u);
  for (float d : {0.25f, 0.1f, 0.7f, 0.999f}) {
    encode_depth(Format::D24S8, d, b);
    EXPECT_EQ(word() & 0xFFFFFF, ref_unorm(d, 24)) << d;
    EXPECT_EQ(decode_depth(Format::D24S8, b), float(ref_unorm(d, 24)) / 16777215.0f);
    EXPECT_EQ(decode_color(Format::D24S8, b), glm::vec4(decode_depth(Format::D24S8, b), 0, 0, 1));
    EXPECT_EQ(decode_stencil(Format::D24S8, b), 0xAB);
  }

  // D16: 16-bit UNORM, round to nearest even, clamped.
  uint16_t h = 0;
  auto d16 = [&](float d) {
    encode_depth(Format::D16, d, reinterpret_cast<uint8_t*>(&h));
    return uint32_t(h);
  };
  EXPECT_EQ(d16(1.0f), 65535u);
  EXPECT_EQ(d16(0.0f), 0u);
  EXPECT_EQ(d16(2.0f), 65535u);
  EXPECT_EQ(d16(-1.0f), 0u);
  EXPECT_EQ(d16(0.5f), 32768u);  // 32767.5 -> even
  EXPECT_EQ(d16(30000.4f / 65535.0f), 30000u);
  EXPECT_EQ(d16(30000.6f / 65535.0f), 30001u);
  for (float d : {0.25f, 0.1f, 0.7f, 0.999f}) {
    EXPECT_EQ(d16(d), ref_unorm(d, 16)) << d;
    EXPECT_EQ(decode_depth(Format::D16, reinterpret_cast<uint8_t*>(&h)), float(ref_unorm(d, 16)) / 65535.0f);
    EXPECT_EQ(decode_color(Format::D16, reinterpret_cast<uint8_t*>(&h)).x, float(ref_unorm(d, 16)) / 65535.0f);
  }

  uint8_t s = 0;
  encode_stencil(Format::S8, 200, &s);
  EXPECT_EQ(s, 200);
  EXPECT_EQ(decode_stencil(Format::S8, &s), 200);
  EXPECT_EQ(decode_color(Format::S8, &s).x, 200.0f);
}

// ---- 3D textures ----
TEST(Texture3D, LayoutMipsAndTrilinearSampling) {
  TextureDesc d;
  d.name = "volume";
  d.format = Format::R32F;
  d.width = 4;
  d.height = 2;
  d.depth = 4;
  d.mip_levels = 0;  // full chain: 4x2x4, 2x1x2, 1x1x1
  Texture t(d);
  EXPECT_EQ(t.levels(), 3u);
  EXPECT_EQ(t.slices(0), 4u);
  EXPECT_EQ(t.slices(1), 2u);
  EXPECT_EQ(t.level_size_bytes(0), 4u * 2 * 4 * 4);
  EXPECT_EQ(t.level_size_bytes(1), 2u * 1 * 2 * 4);
  // Texel (x, y, z) holds x + 10 y + 100 z.
  for (uint32_t z = 0; z < 4; ++z) {
    float slice[8];
    for (uint32_t y = 0; y < 2; ++y)
      for (uint32_t x = 0; x < 4; ++x) slice[y * 4 + x] = float(x + 10 * y + 100 * z);
    t.upload(0, z, slice, sizeof slice);
  }
  t.generate_mips();
  // Level 1 texel (0,0,0) is the mean of the 2x2x2 block at the origin: 0.5 + 5 + 50.
  EXPECT_FLOAT_EQ(t.load(1, 0, 0, 0).r, 55.5f);
  EXPECT_FLOAT_EQ(t.load(1, 1, 1, 0).r, 2.5f + 5.0f + 250.0f);
  EXPECT_FLOAT_EQ(t.load(2, 0, 0, 0).r, 1.5f + 5.0f + 150.0f) << "the mean of everything";
  // Trilinear at level 0 is linear in each coordinate, so it reproduces the linear field inside the volume.
  SamplerDesc s;
  s.wrap_u = s.wrap_v = s.wrap_w = Wrap::ClampToEdge;
  s.mip = MipFilter::None;
  SampleContext ctx;
  const glm::vec3 uvw(0.4f, 0.5f, 0.6f);  // texel space (1.6, 1.0, 2.4) -> centres at -0.5: (1.1, 0.5, 1.9)
  EXPECT_NEAR(sample_3d(t, s, uvw, 0.0f, ctx).r, 1.1f + 10.0f * 0.5f + 100.0f * 1.9f, 1e-4f);
  EXPECT_EQ(ctx.texel_fetches, 8u) << "2x2x2 texels";
  s.mag = s.min = Filter::Nearest;
  EXPECT_EQ(sample_3d(t, s, uvw, 0.0f, ctx).r, 1.0f + 10.0f + 200.0f);
  EXPECT_EQ(fetch_texel(t, glm::ivec2(3, 1), 0, 3, 0, ctx).r, 3.0f + 10.0f + 300.0f) << "layer = slice";
  // A 3D texture has one layer and one sample.
  TextureDesc bad = d;
  bad.layers = 2;
  EXPECT_THROW(Texture{bad}, InputError);
  bad = d;
  bad.samples = 4;
  bad.mip_levels = 1;
  EXPECT_THROW(Texture{bad}, InputError);
}

namespace {

// A new texture reads as zeros even when its storage is a reused block that held other texels: texture
// storage is allocated uninitialised and zeroed in parallel chunks, and big blocks are recycled.
TEST(Formats, NewTextureStorageIsZeroEvenOnAReusedBlock) {
  TextureDesc d;
  d.name = "t";
  d.format = Format::RGBA8;
  d.width = 1024;
  d.height = 768;  // 3 MiB, several zeroing chunks, one 4 MiB recycled block
  d.mip_levels = 1;
  {
    Texture old(d);
    old.clear_color(glm::vec4(1.0f));
    ASSERT_EQ(old.data(0)[0], 255);
  }
  Texture t(d);
  const uint8_t* p = t.data(0);
  size_t nonzero = 0;
  for (size_t i = 0; i < t.size_bytes(); ++i) nonzero += p[i] != 0;
  EXPECT_EQ(nonzero, 0u);
  EXPECT_EQ(t.size_bytes(), size_t(1024) * 768 * 4);
}

}  // namespace

// BGRA8 / BGRA8_SRGB: RGBA8 / RGBA8_SRGB with red and blue swapped in memory.
TEST(Formats, Bgra8SwapsRedAndBlue) {
  const glm::vec4 v(1.0f, 0.5f, 0.0f, 0.2f);
  uint8_t rgba[4], bgra[4];
  encode_color(Format::RGBA8, v, rgba);
  encode_color(Format::BGRA8, v, bgra);
  EXPECT_EQ(bgra[0], 0);
  EXPECT_EQ(bgra[1], 128);  // 127.5 -> even
  EXPECT_EQ(bgra[2], 255);
  EXPECT_EQ(bgra[3], 51);
  EXPECT_EQ(bgra[0], rgba[2]);
  EXPECT_EQ(bgra[2], rgba[0]);
  EXPECT_EQ(decode_color(Format::BGRA8, bgra), decode_color(Format::RGBA8, rgba));
  encode_color(Format::RGBA8_SRGB, v, rgba);
  encode_color(Format::BGRA8_SRGB, v, bgra);
  EXPECT_EQ(bgra[0], rgba[2]);
  EXPECT_EQ(bgra[1], rgba[1]);
  EXPECT_EQ(bgra[2], rgba[0]);
  EXPECT_EQ(bgra[3], rgba[3]);
  EXPECT_EQ(decode_color(Format::BGRA8_SRGB, bgra), decode_color(Format::RGBA8_SRGB, rgba));
  EXPECT_EQ(format_fast::decode(Format::BGRA8, bgra), decode_color(Format::BGRA8, bgra));
  EXPECT_TRUE(format_info(Format::BGRA8_SRGB).is_srgb);
}

// The RGBA8 / RGBA8_SRGB mip path (byte tables, row pointers) against the definition: each texel of level
// l is encode((((a + c) + d) + g) / 4) of the decoded 2x2 block of level l - 1 (the last row/column
// repeated at odd sizes), on random bytes, odd sizes and two layers; plus a closed-form texel.
TEST(Formats, Rgba8MipsAreTheBoxFilterOfTheDecodedLevelAbove) {
  uint32_t seed = 7;
  for (Format f : {Format::RGBA8, Format::RGBA8_SRGB}) {
    TextureDesc d;
    d.format = f;
    d.width = 13, d.height = 6, d.layers = 2, d.mip_levels = 0;
    Texture t(d);
    std::vector<uint8_t> px(size_t(13) * 6 * 4);
    for (uint32_t layer = 0; layer < 2; ++layer) {
      for (uint8_t& b : px) b = uint8_t((seed = seed * 1664525u + 1013904223u) >> 24);
      t.upload(0, layer, px.data(), px.size());
    }
    t.generate_mips();
    ASSERT_EQ(t.levels(), 4u);
    for (uint32_t level = 1; level < t.levels(); ++level)
      for (uint32_t layer = 0; layer < 2; ++layer)
        for (uint32_t y = 0; y < t.height(level); ++y)
          for (uint32_t x = 0; x < t.width(level); ++x) {
            const uint32_t x1 = std::min(2 * x + 1, t.width(level - 1) - 1), y1 = std::min(2 * y + 1, t.height(level - 1) - 1);
            const glm::vec4 v = (((t.load(level - 1, layer, 2 * x, 2 * y) + t.load(level - 1, layer, x1, 2 * y)) +
                                  t.load(level - 1, layer, 2 * x, y1)) + t.load(level - 1, layer, x1, y1)) * 0.25f;
            uint8_t want[4];
            encode_color(f, v, want);
            EXPECT_EQ(std::memcmp(want, t.data(t.offset(level, layer, x, y)), 4), 0)
                << format_info(f).name << " level " << level << " layer " << layer << " at " << x << "," << y;
          }
  }
  // 2x1 RGBA8 of bytes (0, 255, 10, 255) and (255, 255, 12, 0): the mean of each channel (0.5 is exact,
  // so 127.5 rounds to the even 128), 255, 11, 128.
  TextureDesc d;
  d.width = 2, d.height = 1, d.mip_levels = 0;
  Texture t(d);
  const uint8_t two[8] = {0, 255, 10, 255, 255, 255, 12, 0};
  t.upload(0, 0, two, sizeof two);
  t.generate_mips();
  const uint8_t* m = t.data(t.offset(1, 0, 0, 0));
  EXPECT_EQ(int(m[0]), 128);
  EXPECT_EQ(int(m[1]), 255);
  EXPECT_EQ(int(m[2]), 11);
  EXPECT_EQ(int(m[3]), 128);
}
