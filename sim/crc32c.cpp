#include "sim/crc32c.h"

#include <array>
#include <cstring>
#if defined(__SSE4_2__)
#include <nmmintrin.h>
#endif

namespace tessera {

uint32_t crc32c_table(const uint8_t* data, size_t bytes, uint32_t crc) {
  // Slicing by 8: eight table lookups per 8 bytes.
  static const auto tables = [] {
    std::array<uint32_t, 8 * 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0x82F63B78u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    for (uint32_t i = 0; i < 256; ++i)
      for (int s = 1; s < 8; ++s) t[s * 256 + i] = (t[(s - 1) * 256 + i] >> 8) ^ t[t[(s - 1) * 256 + i] & 0xFF];
    return t;
  }();
  const uint32_t* T = tables.data();
  crc = ~crc;
  size_t i = 0;
  for (; i + 8 <= bytes; i += 8) {
    uint32_t lo, hi;
    std::memcpy(&lo, data + i, 4);
    std::memcpy(&hi, data + i + 4, 4);
    lo ^= crc;  // little-endian host (x86-64, AArch64)
    crc = T[7 * 256 + (lo & 0xFF)] ^ T[6 * 256 + ((lo >> 8) & 0xFF)] ^ T[5 * 256 + ((lo >> 16) & 0xFF)] ^ T[4 * 256 + (lo >> 24)] ^
          T[3 * 256 + (hi & 0xFF)] ^ T[2 * 256 + ((hi >> 8) & 0xFF)] ^ T[1 * 256 + ((hi >> 16) & 0xFF)] ^ T[hi >> 24];
  }
  for (; i < bytes; ++i) crc = T[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

#if defined(__SSE4_2__)
namespace {

// Bytes per stream in the three-stream loop.
constexpr size_t kStreamBytes = 4096;

inline uint64_t load8(const uint8_t* p) {
  uint64_t v;
  std::memcpy(&v, p, 8);
  return v;
}

// The CRC register after kStreamBytes zero bytes, as a function of the register before: linear over
// GF(2), so four 256-entry tables by byte of the register.
struct ZeroShift {
  std::array<uint32_t, 4 * 256> t{};
  ZeroShift() {
    uint32_t bit[32];
    for (int b = 0; b < 32; ++b) {
      uint64_t c = uint32_t(1) << b;
      for (size_t k = 0; k < kStreamBytes; k += 8) c = _mm_crc32_u64(c, 0);
      bit[b] = uint32_t(c);
    }
    for (int j = 0; j < 4; ++j)
      for (uint32_t v = 0; v < 256; ++v) {
        uint32_t x = 0;
        for (int b = 0; b < 8; ++b)
          if (v >> b & 1) x ^= bit[8 * j + b];
        t[size_t(j) * 256 + v] = x;
      }
  }
  uint32_t operator()(uint32_t c) const {
    return t[c & 0xFF] ^ t[256 + (c >> 8 & 0xFF)] ^ t[512 + (c >> 16 & 0xFF)] ^ t[768 + (c >> 24)];
  }
};

}  // namespace
#endif

uint32_t crc32c(const uint8_t* data, size_t bytes, uint32_t crc) {
#if defined(__SSE4_2__)
  // The CPU's CRC-32C instruction, 8 bytes at a time. It takes 3 cycles but can start every cycle, so
  // long buffers run three streams over consecutive blocks at once and join them: the register after
  // A B C is shift(shift(crc(A)) ^ crc0(B)) ^ crc0(C), crc0 starting from 0 and shift being kStreamBytes
  // zero bytes (the update is affine in the register). 26.5 GB/s against one stream's 9.4 in cache
  // (256 KiB), 15.5 against 9.1 from memory (19 MiB); zlib's crc32_z 5.4-5.8 (best of 15, load 10).
  uint64_t c = uint32_t(~crc);
  size_t i = 0;
  if (bytes >= 3 * kStreamBytes) {
    static const ZeroShift shift;
    for (; i + 3 * kStreamBytes <= bytes; i += 3 * kStreamBytes) {
      const uint8_t* a = data + i;
      uint64_t c1 = 0, c2 = 0;
      for (size_t k = 0; k < kStreamBytes; k += 8) {
        c = _mm_crc32_u64(c, load8(a + k));
        c1 = _mm_crc32_u64(c1, load8(a + kStreamBytes + k));
        c2 = _mm_crc32_u64(c2, load8(a + 2 * kStreamBytes + k));
      }
      c = shift(shift(uint32_t(c)) ^ uint32_t(c1)) ^ uint32_t(c2);
    }
  }
  for (; i + 8 <= bytes; i += 8) c = _mm_crc32_u64(c, load8(data + i));
  uint32_t c32 = uint32_t(c);
  for (; i < bytes; ++i) c32 = _mm_crc32_u8(c32, data[i]);
  return ~c32;
#else
  return crc32c_table(data, bytes, crc);
#endif
}

}  // namespace tessera
