// The architecture model's per-raster-tile quad streams (arch/fragments.h): texture lines stored 32 bits
// wide while they fit, 64 bits from the first line that does not, with repeats of one line collapsed.
#include <gtest/gtest.h>

#include "arch/config.h"
#include "arch/fragments.h"
#include "arch_test_support.h"

using namespace tessera;
using namespace tessera::arch;

namespace {

QuadEvent quad_at(uint32_t x, uint32_t y) {
  QuadEvent e;
  e.x_px = x, e.y_px = y;
  e.covered = e.live = 0xF;
  e.flags = QuadEvent::kOpaque;
  return e;
}

CostGrid grid_64() {
  CostGrid g;
  g.width = g.height = 64;
  g.tile_w = g.tile_h = 16;
  g.block_px = 16;
  g.finish();
  return g;
}

}  // namespace

TEST(ArchStreams, QuadLinesAre32BitAndRepeatsCollapse) {
  const CostGrid g = grid_64();
  QuadStreamSink s;
  s.begin(g, 0, 0, 6, 0);  // 64-byte lines
  Counters c;
  s.on_quad(quad_at(0, 0), c);
  // Addresses from 2^32 (where the device's first resource starts): lines 2^26, 2^26, 2^26 + 1, again
  // 2^26 + 1, then 2^26: three stored, the two repeats collapsed.
  const uint64_t base = 1ull << 32;
  const uint64_t a[] = {base, base + 8, base + 64, base + 127, base};
  s.on_texels(a, 5, 4);
  s.end_subpass(c);
  EXPECT_FALSE(s.wide);
  ASSERT_EQ(s.line_count(), 3u);
  EXPECT_EQ(s.line(0), 1ull << 26);
  EXPECT_EQ(s.line(1), (1ull << 26) + 1);
  EXPECT_EQ(s.line(2), 1ull << 26);
  ASSERT_EQ(s.quads.size(), 1u);
  EXPECT_EQ(s.quads[0].line_begin, 0u);
  EXPECT_EQ(s.quads[0].line_end, 3u);
  EXPECT_EQ(s.quads[0].texels, 5u);
  EXPECT_EQ(s.quads[0].texel_bytes, 20u);
}

TEST(ArchStreams, LinesBeyond32BitsSwitchTheSinkToWideLines) {
  const CostGrid g = grid_64();
  QuadStreamSink s;
  s.begin(g, 0, 0, 6, 0);
  Counters c;
  s.on_quad(quad_at(0, 0), c);
  const uint64_t lo = 1ull << 32, hi = 1ull << 40;  // lines 2^26 and 2^34 (past 32 bits)
  const uint64_t a[] = {lo, lo + 64, hi, hi, hi + 64, lo};
  s.on_texels(a, 6, 4);
  s.on_quad(quad_at(2, 0), c);
  const uint64_t b[] = {lo + 128, hi + 128};
  s.on_texels(b, 2, 4);
  s.end_subpass(c);
  EXPECT_TRUE(s.wide);
  const uint64_t want[] = {1ull << 26, (1ull << 26) + 1, 1ull << 34, (1ull << 34) + 1, 1ull << 26,
                           (1ull << 26) + 2, (1ull << 34) + 2};
  ASSERT_EQ(s.line_count(), 7u);
  for (size_t i = 0; i < 7; ++i) EXPECT_EQ(s.line(i), want[i]) << i;
  ASSERT_EQ(s.quads.size(), 2u);
  EXPECT_EQ(s.quads[0].line_end, 5u);
  EXPECT_EQ(s.quads[1].line_begin, 5u);
  EXPECT_EQ(s.quads[1].line_end, 7u);
  // The next pass starts narrow again, its lines from the start of the (kept) buffer.
  s.begin(g, 0, 0, 6, 0);
  s.on_quad(quad_at(0, 0), c);
  const uint64_t d[] = {lo + 192};
  s.on_texels(d, 1, 4);
  EXPECT_FALSE(s.wide);
  ASSERT_EQ(s.line_count(), 1u);
  EXPECT_EQ(s.line(0), (1ull << 26) + 3);
}

// The end-of-pass texture L2 work runs in hash parts, one per worker: sampled fidelity (the fast estimate
// per cost tile, then the detailed L2 on the sampled tiles) gives the same JSON on 1 and 2 threads.
// (Fast and detailed fidelity: ArchModels.DeterministicAcrossThreadCounts.)
TEST(ArchStreams, SampledFidelityIsTheSameOnAnyThreadCount) {
  for (const char* preset : {"desktop-imr", "adreno-740-like"}) {
    const ArchConfig cfg = load_arch_text(std::string("[preset]\ninherits = \"") + preset +
                                              "\"\ndescription = \"test\"\n[model]\nfidelity = \"sampled\"\n",
                                          "test.toml");
    const nlohmann::json one = test::forward_default_scene_costs(cfg, 1, 320, 180);
    const nlohmann::json two = test::forward_default_scene_costs(cfg, 2, 320, 180);
    EXPECT_EQ(one.dump(), two.dump()) << preset;
    EXPECT_GT(one["frame"]["dram_read_bytes"].get<uint64_t>(), 0u) << preset;
  }
}
