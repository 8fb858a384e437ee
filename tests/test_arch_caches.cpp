// The architecture models' cache components against hand-computed hit counts (arch/model_parts.h):
// the write-back LRU cache of the detailed fidelity and both texture-cache models on a streaming pattern.
#include <gtest/gtest.h>

#include "arch/model_parts.h"

using namespace tessera;

// A write-back cache with every line in one set (ways = lines): a cyclic sweep of K lines R times hits
// (R - 1) K times when K fits, never when K exceeds it (LRU evicts each line just before its reuse).
TEST(ArchFidelity, WriteBackCacheSweepsAreClosedForm) {
  const uint32_t line_bytes = 64, lines = 32, R = 5;
  for (uint32_t K : {lines, lines + 1}) {
    arch::WriteBackCache c(uint64_t(lines) * line_bytes, line_bytes, lines);
    uint64_t hits = 0, dirty_evictions = 0;
    for (uint32_t r = 0; r < R; ++r)
      for (uint64_t l = 0; l < K; ++l) {
        const auto a = c.access(l, true);
        hits += a.hit;
        dirty_evictions += a.evicted_dirty;
      }
    const uint64_t held = c.take_dirty().size();
    if (K <= lines) {
      EXPECT_EQ(hits, uint64_t(R - 1) * K);
      EXPECT_EQ(dirty_evictions, 0u);
    } else {
      EXPECT_EQ(hits, 0u);
      EXPECT_EQ(dirty_evictions, uint64_t(R) * K - lines);
    }
    // Every access that missed is eventually written back exactly once.
    EXPECT_EQ(dirty_evictions + held, uint64_t(R) * K - hits);
    EXPECT_EQ(c.take_dirty().size(), 0u) << "take_dirty cleans";
  }
}

// Bilinear samples streaming over rows of a linear 256 x 256 RGBA8 texture (16 texels per 64 B line):
// sample (x, y) reads texels (x, y), (x+1, y), (x, y+1), (x+1, y+1). Rows 0..R are each fetched once, so
// both the detailed LRU cache and the fast footprint filter miss exactly 16 (R + 1) times.
TEST(ArchFidelity, StreamingTexelsHitCountsAreClosedForm) {
  const uint32_t R = 40, N = 255;
  arch::TileTextureCache detailed(32768, 64, 4);
  arch::TileTextureFootprint fast(32768, 64);
  for (uint32_t y = 0; y < R; ++y)
    for (uint32_t x = 0; x < N; ++x) {
      const uint64_t a[4] = {(uint64_t(y) * 256 + x) * 4, (uint64_t(y) * 256 + x + 1) * 4, (uint64_t(y + 1) * 256 + x) * 4,
                             (uint64_t(y + 1) * 256 + x + 1) * 4};
      detailed.on_texels(a, 4, 4);
      fast.on_texels(a, 4, 4);
    }
  const uint64_t accesses = 4ull * N * R, misses = 16ull * (R + 1);
  for (const arch::TileTexture* t : {static_cast<const arch::TileTexture*>(&detailed), static_cast<const arch::TileTexture*>(&fast)}) {
    EXPECT_EQ(t->stats.accesses, accesses);
    EXPECT_EQ(t->stats.hits, accesses - misses);
    EXPECT_EQ(t->miss_addresses.size(), misses);
    EXPECT_EQ(t->bytes_read, accesses * 4);
  }
}


// Transaction elimination's signature is CRC-32C: the check value of "123456789" is 0xE3069283, a CRC
// continued over a split buffer equals the CRC of the whole (TE chains rows of a block), and the CPU's
// instruction (where built with SSE4.2) equals the portable table code on every length and alignment.
TEST(ArchFidelity, Crc32cMatchesTheStandardCheckValue) {
  const char* s = "123456789abcdefghijklmnopq";
  const auto* b = reinterpret_cast<const uint8_t*>(s);
  EXPECT_EQ(arch::crc32c(b, 9), 0xE3069283u);
  EXPECT_EQ(arch::crc32c_table(b, 9), 0xE3069283u);
  for (size_t split = 0; split <= 26; ++split)
    EXPECT_EQ(arch::crc32c(b + split, 26 - split, arch::crc32c(b, split)), arch::crc32c(b, 26));
}

// Where built with SSE4.2 crc32c uses the CPU's instruction; it must equal the portable table code.
TEST(ArchFidelity, Crc32cInstructionMatchesTheTableCode) {
#if !defined(__SSE4_2__)
  GTEST_SKIP() << "built without SSE4.2: crc32c is the table code itself, nothing to compare";
#endif
  std::vector<uint8_t> data(1000);
  for (size_t i = 0; i < data.size(); ++i) data[i] = uint8_t((i * 2654435761u) >> 13);
  for (size_t at = 0; at < 9; ++at)
    for (size_t n = 0; n + at <= data.size(); n += 37)
      EXPECT_EQ(arch::crc32c(data.data() + at, n, 0x1234u), arch::crc32c_table(data.data() + at, n, 0x1234u)) << at << " " << n;
}
