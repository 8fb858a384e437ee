// The architecture models' cache components against hand-computed hit counts (arch/model_parts.h):
// the write-back LRU cache of the detailed fidelity and both texture-cache models on a streaming pattern.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <unordered_map>

#include "arch/fast_inputs_codec.h"
#include "arch/model_parts.h"
#include "sim/common.h"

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

// Issue 15 (fid3): the fast fidelity's texture filter is the texture cache's own sets and ways with
// LRU order. One set of 4 ways (256 B of 64 B lines): lines 0 1 2 3 0 4 1 miss at 0 1 2 3 (cold), hit
// at 0, miss at 4 (evicting 1, the least recent) and at 1 (evicting 2): 6 misses, as the detailed LRU.
TEST(ArchFidelity, FastTextureFilterIsTheCachesOwnLru) {
  arch::TileTextureFootprint fast(256, 64, 4);
  arch::TileTextureCache detailed(256, 64, 4);
  const uint64_t lines[] = {0, 1, 2, 3, 0, 4, 1};
  for (uint64_t l : lines) {
    const uint64_t a = l * 64 + 8;
    fast.on_texels(&a, 1, 4);
    detailed.on_texels(&a, 1, 4);
  }
  const std::vector<uint64_t> misses{0, 64, 128, 192, 256, 64};
  EXPECT_EQ(fast.miss_addresses, misses);
  EXPECT_EQ(detailed.miss_addresses, misses);
  EXPECT_EQ(fast.stats.hits, 1u);
  // Direct-mapped (1 way, 4 sets; the set hash is the line's low bits here): 4 lands on 0's slot, so
  // the second 0 hits but 4 then evicts 0 and 1 still hits: misses 0 1 2 3 4.
  arch::TileTextureFootprint direct(256, 64, 1);
  for (uint64_t l : lines) {
    const uint64_t a = l * 64;
    direct.on_texels(&a, 1, 4);
  }
  EXPECT_EQ(direct.miss_addresses, (std::vector<uint64_t>{0, 64, 128, 192, 256}));
}

// The fast L2's table by hand. Textures 5 at [1000, 2000) and 7 at [3000, 4000); two units miss at
// 1000, 1064, 1000, 5000 and 3000, 1064, given the distances cold, cold, 1, cold, cold, 3 (64 B lines
// 15 16 15 78 46 16: line 16's second access has 15, 78, 46 in between). Rows: no texture (5000) one
// cold; texture 5 two cold, one at 1, one at 3; texture 7 one cold. In an L2 of one set of 2 ways a
// distance misses from 2 on (1: hit, 3: miss): 1 + 2 + 1 + 1 = 5 misses. Texture 5 stored at 0.5 B of
// payload and 0.25 B of metadata per byte, 7 raw: payload 64 + 3 x 32 + 64 = 224 B, metadata 3 x 16 = 48 B.
// Coded: 3 textures; none (0): 1 row (code 0, 1); 5 (6): 3 rows (0, 2), (+2 = distance 1, 1), (+2 =
// distance 3, 1); 7 (8): 1 row (0, 1).
TEST(ArchFidelity, L2TableByHand) {
  const uint32_t C = arch::kColdDistance;
  arch::TextureMisses a, b;
  a.miss_addresses = {1000, 1064, 1000, 5000};
  b.miss_addresses = {3000, 1064};
  const std::vector<const arch::TextureMisses*> units = {&a, nullptr, &b};
  const std::vector<arch::TextureRange> textures = {{1000, 2000, 5}, {3000, 4000, 7}};
  const std::vector<arch::L2Row> rows = arch::make_l2_table(units, {C, C, 1, C, C, 3}, textures);
  auto same = [](const std::vector<arch::L2Row>& x, const std::vector<arch::L2Row>& y) {
    if (x.size() != y.size()) return false;
    for (size_t i = 0; i < x.size(); ++i)
      if (x[i].texture != y[i].texture || x[i].distance != y[i].distance || x[i].count != y[i].count) return false;
    return true;
  };
  const std::vector<arch::L2Row> want = {{kNoResource, C, 1}, {5, C, 2}, {5, 1, 1}, {5, 3, 1}, {7, C, 1}};
  EXPECT_TRUE(same(rows, want));
  const std::pair<double, double> five{0.5, 0.25};
  const arch::L2TableMisses m = arch::l2_table_misses(rows, 1, 2, 64.0, [&](ResourceId id) { return id == 5 ? &five : nullptr; });
  EXPECT_EQ(m.misses, 5.0);
  EXPECT_EQ(m.payload_bytes, 224.0);
  EXPECT_EQ(m.metadata_bytes, 48.0);
  const std::vector<uint8_t> blob = arch::encode_l2_table(rows);
  EXPECT_EQ(blob, (std::vector<uint8_t>{3, 0, 1, 0, 1, 6, 3, 0, 2, 2, 1, 2, 1, 8, 1, 0, 1}));
  EXPECT_TRUE(same(arch::decode_l2_table(blob, 6, "t"), rows));
  EXPECT_THROW(arch::decode_l2_table(blob, 7, "t"), InputError);  // another number of accesses
  std::vector<uint8_t> longer = blob;
  longer.push_back(0);
  EXPECT_THROW(arch::decode_l2_table(longer, 6, "t"), InputError);  // bytes after it
  std::vector<uint8_t> far = blob;
  far[9] = 7;  // texture 5's second row at code 7 = distance 6: no 6 lines between 6 accesses
  EXPECT_THROW(arch::decode_l2_table(far, 6, "t"), InputError);
  // The sorting path (distances too spread for the dense array) gives the same rows.
  arch::TextureMisses wide;
  wide.miss_addresses = {1000, 3000, 1000};
  EXPECT_TRUE(same(arch::make_l2_table({&wide}, {C, C, 4000000}, textures), (std::vector<arch::L2Row>{{5, C, 1}, {5, 4000000, 1}, {7, C, 1}})));
}

// Two sweeps over the same N distinct lines: the first N accesses are cold, each of the second N has
// the other N - 1 lines between it and its previous access, so distance N - 1. N = 300 keeps every
// hash part's table at its small starting size; N = 40,000 puts about 625 lines in each of the 64
// parts, so their tables start at 1,024 slots and grow.
TEST(ArchFidelity, StackDistancesOfTwoSweepsByHand) {
  const uint32_t C = arch::kColdDistance;
  for (const uint32_t n : {1u, 300u, 40000u}) {
    std::vector<uint64_t> stream;
    for (int sweep = 0; sweep < 2; ++sweep)
      for (uint64_t l = 0; l < n; ++l) stream.push_back(7 * l + 3);
    std::vector<uint32_t> want(n, C);
    want.resize(2 * size_t(n), n - 1);
    EXPECT_EQ(arch::stack_distances(stream), want) << n << " lines";
  }
}

// LRU stack distances by hand: A B A C B A -> cold, cold, 1 (B), cold, 2 (A, C), 2 (C, B); a line
// used again at once has distance 0.
TEST(ArchFidelity, StackDistancesByHand) {
  const uint32_t C = arch::kColdDistance;
  EXPECT_EQ(arch::stack_distances({10, 11, 10, 12, 11, 10}), (std::vector<uint32_t>{C, C, 1, C, 2, 2}));
  EXPECT_EQ(arch::stack_distances({5, 5, 6, 5}), (std::vector<uint32_t>{C, 0, C, 1}));
  EXPECT_TRUE(arch::stack_distances({}).empty());
  // Against the definition on a longer stream (more lines than the table's first size, so it grows):
  // the distinct lines strictly between an access and its line's previous one.
  std::vector<uint64_t> stream(20000);
  uint64_t x = 0x2545F4914F6CDD1Dull;
  for (uint64_t& l : stream) x ^= x << 13, x ^= x >> 7, x ^= x << 17, l = (x >> 11) % 5000 + (uint64_t(1) << 40);
  const std::vector<uint32_t> d = arch::stack_distances(stream);
  for (size_t i = 0; i < stream.size(); i += 97) {
    size_t j = i;
    while (j > 0 && stream[j - 1] != stream[i]) --j;
    if (j == 0) {
      EXPECT_EQ(d[i], C) << i;
      continue;
    }
    std::vector<uint64_t> between(stream.begin() + long(j), stream.begin() + long(i));
    std::sort(between.begin(), between.end());
    EXPECT_EQ(d[i], uint32_t(std::unique(between.begin(), between.end()) - between.begin())) << i;
  }
}

// The stack distances of a stream by the classic one-tree sweep (Bennett and Kruskal, 1975): a Fenwick
// tree marks each line's latest access; the marks after the line's previous access are the distinct
// lines since. Serial, over all positions: the reference for the blocked parallel count.
static std::vector<uint32_t> stack_distances_by_one_sweep(const std::vector<uint64_t>& s) {
  std::vector<uint32_t> tree(s.size() + 1, 0), out(s.size());
  auto add = [&](size_t i, int v) {
    for (++i; i < tree.size(); i += i & (~i + 1)) tree[i] += uint32_t(v);
  };
  auto marks_before = [&](size_t i) {
    uint32_t n = 0;
    for (; i > 0; i -= i & (~i + 1)) n += tree[i];
    return n;
  };
  std::unordered_map<uint64_t, size_t> last;
  for (size_t i = 0; i < s.size(); ++i) {
    auto it = last.find(s[i]);
    if (it == last.end()) {
      out[i] = arch::kColdDistance;
    } else {
      out[i] = marks_before(i) - marks_before(it->second + 1);
      add(it->second, -1);
    }
    add(i, 1);
    last[s[i]] = i;
  }
  return out;
}

// A stream with reuse at every range: a hot set of 48 lines, a warm set of 3000, and lines from 2^20
// (mostly cold, some reused across the whole stream).
static std::vector<uint64_t> mixed_line_stream(size_t n, uint64_t seed) {
  std::vector<uint64_t> s(n);
  uint64_t x = seed;
  for (uint64_t& l : s) {
    x ^= x << 13, x ^= x >> 7, x ^= x << 17;
    const uint64_t r = x >> 8;
    l = (r & 3) < 2 ? r % 48 : (r & 3) == 2 ? 1000 + (r >> 2) % 3000 : 100000 + (r >> 2) % (uint64_t(1) << 20);
  }
  return s;
}

// The blocked count equals the one-tree sweep for any block size (one access per block up to one block
// for the whole stream: every cross-block case) and for one and two threads.
TEST(ArchFidelity, StackDistancesSameForAnyBlockAndThreadCount) {
  const std::vector<uint64_t> short_stream = mixed_line_stream(1000, 0x2545F4914F6CDD1Dull);
  const std::vector<uint32_t> short_ref = stack_distances_by_one_sweep(short_stream);
  for (size_t block : {size_t(1), size_t(2), size_t(3), size_t(17), size_t(64), size_t(999), size_t(1000), size_t(5000)})
    EXPECT_EQ(arch::stack_distances(short_stream, block), short_ref) << "block " << block;
  // Long enough for several of the default blocks (65536 accesses).
  const std::vector<uint64_t> stream = mixed_line_stream(300000, 0x9E3779B97F4A7C15ull);
  const std::vector<uint32_t> ref = stack_distances_by_one_sweep(stream);
  size_t reused_far = 0;  // re-references whose previous access is two default blocks back or more
  std::unordered_map<uint64_t, size_t> last;
  for (size_t i = 0; i < stream.size(); ++i) {
    auto [it, fresh] = last.try_emplace(stream[i], i);
    if (!fresh) reused_far += i - it->second > 2 * 65536, it->second = i;
  }
  EXPECT_GT(reused_far, 500u);
  for (int threads : {1, 2}) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(threads));
    EXPECT_EQ(arch::stack_distances(stream), ref) << threads << " threads";
    EXPECT_EQ(arch::stack_distances(stream, 4096), ref) << threads << " threads, blocks of 4096";
  }
}

// P(at least `ways` of the d lines in between share the line's set), Binomial(d, 1/sets), by hand:
// fewer than `ways` lines in between never evict; one set is the fully associative LRU (d >= ways);
// 2 sets x 1 way: d = 1 -> 1/2, d = 3 -> 1 - (1/2)^3 = 7/8; 4 sets x 2 ways: d = 2 -> (1/4)^2 = 1/16,
// d = 3 -> 3 (1/4)^2 (3/4) + (1/4)^3 = 10/64.
TEST(ArchFidelity, SetConflictMissProbabilityByHand) {
  EXPECT_EQ(arch::set_conflict_miss_probability(3, 1, 4), 0.0);
  EXPECT_EQ(arch::set_conflict_miss_probability(4, 1, 4), 1.0);
  EXPECT_EQ(arch::set_conflict_miss_probability(3, 64, 4), 0.0);
  EXPECT_NEAR(arch::set_conflict_miss_probability(1, 2, 1), 0.5, 1e-12);
  EXPECT_NEAR(arch::set_conflict_miss_probability(3, 2, 1), 7.0 / 8.0, 1e-12);
  EXPECT_NEAR(arch::set_conflict_miss_probability(2, 4, 2), 1.0 / 16.0, 1e-12);
  EXPECT_NEAR(arch::set_conflict_miss_probability(3, 4, 2), 10.0 / 64.0, 1e-12);
}

// The expected misses of the conflict term against an LRU cache whose sets the lines fall in at
// random: 64 sets x 4 ways (256 lines), cyclic sweeps over 200 lines chosen at random. Fully
// associative LRU would hit every re-reference (199 < 256 lines in between); the set-associative cache
// misses where at least 4 of the 199 others share the line's set: P(Binomial(199, 1/64) >= 4) = 0.3774
// per re-reference (1 - sum_{k<4} C(199,k) (1/64)^k (63/64)^(199-k), by a separate calculation).
// Over 256 random line sets the simulated misses are within 6% of it: a set of k lines misses k per
// sweep when k > 4, whose spread over 256 x 64 sets is 1.8% (Poisson(200/64) loads), so 6% is 3.3 sd.
TEST(ArchFidelity, SetConflictTermMatchesARandomlyHashedLru) {
  EXPECT_NEAR(arch::set_conflict_miss_probability(199, 64, 4), 0.3774, 0.0001);
  double expected = 0, simulated = 0;
  uint64_t x = 0x9E3779B97F4A7C15ull;
  for (int seed = 0; seed < 256; ++seed) {
    std::vector<uint64_t> lines(200);
    for (uint64_t& l : lines) x ^= x << 13, x ^= x >> 7, x ^= x << 17, l = x >> 20;
    arch::SetAssocCache cache(256 * 64, 64, 4);
    std::vector<uint64_t> stream;
    for (int s = 0; s < 2; ++s) stream.insert(stream.end(), lines.begin(), lines.end());
    const std::vector<uint32_t> d = arch::stack_distances(stream);
    for (size_t i = 0; i < stream.size(); ++i) {
      const bool hit = cache.access_line(stream[i]);
      if (i < 200) continue;  // cold
      simulated += hit ? 0.0 : 1.0;
      ASSERT_EQ(d[i], 199u);
      expected += arch::set_conflict_miss_probability(d[i], 64, 4);
    }
  }
  EXPECT_NEAR(simulated / expected, 1.0, 0.06);
}

// Runs of consecutive lines (set_conflict_miss_probability's run_lines), by hand. r = 1 is the binomial
// (4 sets x 2 ways, d = 3: 10/64). 4 sets x 2 ways, runs of 2 lines (each in a given set with p = 2/4):
// d = 6 is 3 runs, P(Binomial(3, 1/2) >= 2) = 4/8; d = 5 is 2 runs and 1 line (p = 1/4), P(B(2, 1/2) = 2)
// + 1/4 P(B(2, 1/2) = 1) = 1/4 + 1/8 = 3/8; d = 2 is one run, which fills one way: 0. Runs of a whole
// sweep of the 4 sets (r = 4, or more, clamped): each puts exactly one line in every set, so d = 7 (1
// run and 3 lines) misses only when the 3 lines hit the set, 3/4, d = 8 (2 runs) always, d = 3 never.
// line_runs: lines 1 2 3, 7, 9 10 are runs of 3, 1 and 2: (9 + 1 + 4) / 6 lines = 14/6.
TEST(ArchFidelity, SetConflictMissProbabilityForRunsByHand) {
  EXPECT_NEAR(arch::set_conflict_miss_probability(3, 4, 2, 1.0), 10.0 / 64.0, 1e-12);
  EXPECT_NEAR(arch::set_conflict_miss_probability(6, 4, 2, 2.0), 0.5, 1e-12);
  EXPECT_NEAR(arch::set_conflict_miss_probability(5, 4, 2, 2.0), 3.0 / 8.0, 1e-12);
  EXPECT_EQ(arch::set_conflict_miss_probability(2, 4, 2, 2.0), 0.0);
  EXPECT_NEAR(arch::set_conflict_miss_probability(7, 4, 2, 4.0), 0.75, 1e-12);
  EXPECT_NEAR(arch::set_conflict_miss_probability(7, 4, 2, 100.0), 0.75, 1e-12);
  EXPECT_EQ(arch::set_conflict_miss_probability(8, 4, 2, 4.0), 1.0);
  EXPECT_EQ(arch::set_conflict_miss_probability(3, 4, 2, 4.0), 0.0);
  const std::vector<uint64_t> lines{1, 2, 3, 7, 9, 10};
  const arch::LineRuns r = arch::line_runs(lines);
  EXPECT_EQ(r.lines, 6u);
  EXPECT_EQ(r.squares, 14u);
  EXPECT_DOUBLE_EQ(r.mean(), 14.0 / 6.0);
  EXPECT_EQ(arch::line_runs({}).mean(), 1.0);
}

// The fast rule's miss probability of a render-target re-touch at LRU stack distance d (lines), by hand.
// (a) A 512 B ROP of 8 ways (one set: a fully associative LRU of 8 lines) before a 2048 B L2 share of
// 16 ways (2 sets), 64 B lines, lines landing in sets one by one: d = 7 hits the ROP (0); d = 15 misses
// it but no set of the L2 can have 16 of 15 lines (0); d = 16 misses only if all 16 lines fall in the
// line's L2 set, (1/2)^16; d = 31: P(Binomial(31, 1/2) >= 16) = 1/2 (symmetric about 15.5).
// (b) Capacity rounded as SetAssocCache rounds it: 384 B of 2 ways is 3 sets, held as 2; no L2 share (a
// cache of nothing misses): d = 3 misses with P(Binomial(3, 1/2) >= 2) = 4/8 (3 sets would give 7/27).
// (c) L2 lines of 128 B hold two 64 B ROP lines; no ROP cache (a sysmem pass): an L2 of 512 B, 4 ways,
// is one set of 4 lines: d = 7 ROP lines are 3 L2 lines (hit), d = 8 are 4 (miss).
// (d) Runs of 2 lines in an L2 of 4 sets x 2 ways (no ROP cache): d = 5 is 2 runs and a line, 3/8 (as
// SetConflictMissProbabilityForRunsByHand).
TEST(ArchFidelity, ImrPairMissProbabilityByHand) {
  EXPECT_EQ(arch::pair_miss_probability(7, 512, 64, 8, 2048, 64, 16), 0.0);
  EXPECT_EQ(arch::pair_miss_probability(15, 512, 64, 8, 2048, 64, 16), 0.0);
  EXPECT_NEAR(arch::pair_miss_probability(16, 512, 64, 8, 2048, 64, 16), std::ldexp(1.0, -16), 1e-15);
  EXPECT_NEAR(arch::pair_miss_probability(31, 512, 64, 8, 2048, 64, 16), 0.5, 1e-12);
  EXPECT_NEAR(arch::pair_miss_probability(3, 384, 64, 2, 0, 64, 16), 0.5, 1e-12);
  EXPECT_EQ(arch::pair_miss_probability(7, 0, 64, 8, 512, 128, 4), 0.0);
  EXPECT_EQ(arch::pair_miss_probability(8, 0, 64, 8, 512, 128, 4), 1.0);
  EXPECT_NEAR(arch::pair_miss_probability(5, 0, 64, 8, 512, 64, 2, 2.0), 3.0 / 8.0, 1e-12);
}

// A pass that reads a contiguous 960-line range twice (a blur's second read of a target) through 64 sets
// x 16 ways (1024 lines) of the hashed texture L2. The hash puts 14 to 16 of lines 0..959 in each set
// (counted separately, in Python, from the top 6 bits of line x 0x9E3779B97F4A7C15), so the second sweep
// hits: 960 misses, the cold ones, in the detailed LRU. The fast table: 960 cold accesses and 960 at
// distance 959. The binomial misses each re-read with P(Binomial(959, 1/64) >= 16) = 0.4303 (a separate
// calculation): 960 x 1.4303 = 1373 misses; with the footprint's one run of 960 lines (line_runs) the
// 959 lines in between are 14 whole sweeps of the sets and 63 lines, at most 15 in a set: 960.
TEST(ArchFidelity, TextureL2SweepOfARunFitsAtBothFidelities) {
  arch::SetAssocCache cache(1024 * 64, 64, 16, arch::SetAssocCache::SetIndex::Fibonacci);
  uint64_t detailed = 0;
  std::vector<uint64_t> lines;
  for (int sweep = 0; sweep < 2; ++sweep)
    for (uint64_t l = 0; l < 960; ++l) detailed += !cache.access_line(l), lines.push_back(l);
  EXPECT_EQ(detailed, 960u);
  const std::vector<uint32_t> d = arch::stack_distances(lines);
  ASSERT_EQ(d[960], 959u);
  const std::vector<arch::L2Row> rows{{kNoResource, arch::kColdDistance, 960}, {kNoResource, 959, 960}};
  auto none = [](ResourceId) -> const std::pair<double, double>* { return nullptr; };
  std::vector<uint64_t> distinct(lines.begin(), lines.begin() + 960);
  const double run = arch::line_runs(distinct).mean();
  EXPECT_EQ(run, 960.0);
  EXPECT_NEAR(arch::l2_table_misses(rows, 64, 16, 64.0, none).misses, 960 * 1.4303, 0.1);
  EXPECT_DOUBLE_EQ(arch::l2_table_misses(rows, 64, 16, 64.0, none, run).misses, 960.0);
}

// The texture L2's set index (SetAssocCache::SetIndex::Fibonacci): the top log2(sets) bits of line x
// 0x9E3779B97F4A7C15. Line 1 in 1024 sets: the constant's top 10 bits, 10 0111 1000 = 632; in 2 sets
// its top bit, 1; line 2 in 1024 sets: 2 x the constant mod 2^64 = 0x3C6EF372FE94F82A, top 10 bits
// 00 1111 0001 = 241. A column of a linear 2048-texel RGBA8 texture: 512 rows 128 lines apart, swept
// twice through 1 MiB of 64-B lines in 16 ways (1024 sets). Low17 maps line 128 i to set 128 i mod 1024:
// 8 sets of 64 lines each, which LRU on a cyclic sweep never keeps: all 1024 accesses miss. Hashed, the
// 512 lines fall at most 2 to a set (worked out separately from the formula, in Python), so only the
// first sweep misses: 512.
TEST(ArchFidelity, TextureL2HashSpreadsPowerOfTwoRowStrides) {
  using Index = arch::SetAssocCache::SetIndex;
  EXPECT_EQ(arch::SetAssocCache(1u << 20, 64, 16, Index::Fibonacci).set_of(1), 632u);
  EXPECT_EQ(arch::SetAssocCache(1u << 20, 64, 16, Index::Fibonacci).set_of(2), 241u);
  EXPECT_EQ(arch::SetAssocCache(2 * 64 * 16, 64, 16, Index::Fibonacci).set_of(1), 1u);
  for (const Index index : {Index::Low17, Index::Fibonacci}) {
    arch::SetAssocCache cache(1u << 20, 64, 16, index);
    uint64_t misses = 0;
    for (int sweep = 0; sweep < 2; ++sweep)
      for (uint64_t i = 0; i < 512; ++i) misses += !cache.access_line(128 * i);
    EXPECT_EQ(misses, index == Index::Low17 ? 1024u : 512u);
  }
}

// The fast rule for index and vertex lines other draws fetched before (reuse_misses): 10 distinct
// lines (640 B) re-referenced at distances 0, 2, 3, 4 and 7 lines. In one set of 4 ways (256 B, fully
// associative) the two at 4 and 7 miss: 640 + 128 B. In 640 B of 4 ways the sets round down to 2
// (512 B held, lru_held_bytes): distances below 4 never miss, 4 misses with P(Binomial(4, 1/2) >= 4) =
// 1/16 and 7 with P(Binomial(7, 1/2) >= 4) = 64/128: 640 + 64 (1/16 + 1/2) = 676 B. No capacity: every
// re-reference misses. A 30 KiB share of 16 ways holds 16 sets (16 KiB), as SetAssocCache builds it.
TEST(ArchFidelity, ReuseMissesByHand) {
  const std::vector<uint32_t> reuse{0, 2, 3, 4, 7};
  EXPECT_DOUBLE_EQ(arch::reuse_misses(640, reuse, 256, 64, 4), 768.0);
  EXPECT_DOUBLE_EQ(arch::lru_held_bytes(640, 64, 4), 512.0);
  EXPECT_DOUBLE_EQ(arch::reuse_misses(640, reuse, 640, 64, 4), 676.0);
  EXPECT_DOUBLE_EQ(arch::reuse_misses(640, reuse, 0, 64, 4), 640.0 + 5 * 64);
  EXPECT_DOUBLE_EQ(arch::lru_held_bytes(30 * 1024, 64, 16), 16384.0);
  EXPECT_DOUBLE_EQ(arch::lru_held_bytes(0, 64, 16), 0.0);
}
