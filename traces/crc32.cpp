// CRC-32 by folding with PCLMULQDQ: the method and constants of Gopal et al., "Fast CRC Computation for
// Generic Polynomials Using PCLMULQDQ Instruction" (Intel, 2009), for the bit-reflected polynomial
// 0x104C11DB7 (the same constants are in the Linux kernel's crc32-pclmul). The data is folded 64 bytes
// at a time into four 128-bit remainders, those into one, then reduced to 64 and 32 bits and by
// Barrett reduction to the CRC. The tail below 16 bytes, and CPUs without PCLMULQDQ, go to zlib.
#include "traces/crc32.h"

#include <zlib.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace tessera::trace {

namespace {

uint32_t zlib_crc(uint32_t crc, const uint8_t* p, size_t n) {
  while (n > 0) {
    const size_t piece = n > (size_t(1) << 30) ? size_t(1) << 30 : n;
    crc = uint32_t(crc32(crc, p, uInt(piece)));
    p += piece, n -= piece;
  }
  return crc;
}

#if defined(__x86_64__)
// x^(32*k) mod P, bit-reflected, as the paper names them: fold 4x128 (k1, k2), fold 128 (k3, k4),
// 64 -> 32 bits (k5); P' (the polynomial) and mu (floor(x^64 / P)) for the Barrett step.
constexpr uint64_t kK1 = 0x154442bd4, kK2 = 0x1c6e41596, kK3 = 0x1751997d0, kK4 = 0x0ccaa009e, kK5 = 0x163cd6124;
constexpr uint64_t kPoly = 0x1db710641, kMu = 0x1f7011641;

// One fold: the 128-bit remainder r moved 128*k bits on (k = {lo: x^(..+64), hi: x^(..)}) plus `next`.
__attribute__((target("pclmul,sse4.1"))) inline __m128i fold(__m128i r, __m128i k, __m128i next) {
  const __m128i lo = _mm_clmulepi64_si128(r, k, 0x00);  // r.lo * k.lo
  const __m128i hi = _mm_clmulepi64_si128(r, k, 0x11);  // r.hi * k.hi
  return _mm_xor_si128(_mm_xor_si128(lo, hi), next);
}

// The running (inverted) CRC state over n bytes, n >= 64 and a multiple of 16.
__attribute__((target("pclmul,sse4.1"))) uint32_t fold_crc(uint32_t state, const uint8_t* p, size_t n) {
  __m128i r[4];
  for (int i = 0; i < 4; ++i) r[i] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16 * i));
  r[0] = _mm_xor_si128(r[0], _mm_cvtsi32_si128(int(state)));
  p += 64, n -= 64;
  const __m128i k12 = _mm_set_epi64x(int64_t(kK2), int64_t(kK1));
  for (; n >= 64; p += 64, n -= 64)
    for (int i = 0; i < 4; ++i) r[i] = fold(r[i], k12, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16 * i)));
  const __m128i k34 = _mm_set_epi64x(int64_t(kK4), int64_t(kK3));
  __m128i x = r[0];
  for (int i = 1; i < 4; ++i) x = fold(x, k34, r[i]);
  for (; n >= 16; p += 16, n -= 16) x = fold(x, k34, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  // 128 -> 64 bits: the low half times k4 onto the high half.
  const __m128i low32 = _mm_set_epi32(0, -1, 0, -1);
  x = _mm_xor_si128(_mm_srli_si128(x, 8), _mm_clmulepi64_si128(x, k34, 0x10));
  // 64 -> 32 bits: the low 32 bits times k5 onto the rest.
  const __m128i k5 = _mm_set_epi64x(0, int64_t(kK5));
  x = _mm_xor_si128(_mm_srli_si128(x, 4), _mm_clmulepi64_si128(_mm_and_si128(x, low32), k5, 0x00));
  // Barrett: q = (x.lo32 * mu).lo32, x ^= q * P; the CRC is bits 32..63.
  const __m128i pm = _mm_set_epi64x(int64_t(kMu), int64_t(kPoly));
  __m128i q = _mm_clmulepi64_si128(_mm_and_si128(x, low32), pm, 0x10);
  q = _mm_clmulepi64_si128(_mm_and_si128(q, low32), pm, 0x00);
  return uint32_t(_mm_extract_epi32(_mm_xor_si128(x, q), 1));
}

bool have_clmul() {
  static const bool yes = __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse4.1");
  return yes;
}
#endif

}  // namespace

uint32_t crc32_of(const uint8_t* data, size_t bytes) {
  uint32_t crc = 0;
#if defined(__x86_64__)
  if (bytes >= 64 && have_clmul()) {
    const size_t folded = bytes & ~size_t(15);
    crc = ~fold_crc(~crc, data, folded);
    data += folded, bytes -= folded;
  }
#endif
  return zlib_crc(crc, data, bytes);
}

}  // namespace tessera::trace
