// Issue 14, item 4: index and vertex fetch access by access through L2 in the detailed fidelity (the
// draw's index stream and attribute layout at the buffers' virtual addresses), against closed forms
// worked out by hand. Buffers start on 4096-byte boundaries (sim/device.cpp), so a stream of B bytes
// from a buffer's start covers ceil(B / 64) lines of 64 B. Every case fits L2 (a few KiB beside a
// 64x64 target in 2-3 MiB), so the detailed DRAM bytes are the distinct lines, read once.
#include <gtest/gtest.h>

#include <numeric>

#include "arch/model.h"
#include "arch/model_parts.h"
#include "sim/common.h"
#include "sim/device.h"
#include "arch_test_support.h"

using namespace tessera;

namespace {

using test::kPositionVS;
using test::kWhiteFS;
constexpr uint32_t kW = 64, kH = 64;

// `triangles` small triangles in a row of 4x4-pixel cells, one vertex per corner (no shared vertices).
std::vector<glm::vec4> triangles(uint32_t n) {
  std::vector<glm::vec4> v;
  auto px = [](float x, float y) { return glm::vec4(x / kW * 2.0f - 1.0f, 1.0f - y / kH * 2.0f, 0.5f, 1.0f); };
  for (uint32_t k = 0; k < n; ++k) {
    const float x = float(4 * (k % 16)), y = float(4 * ((k / 16) % 16));
    v.push_back(px(x, y)), v.push_back(px(x, y + 4)), v.push_back(px(x + 4, y + 4));
  }
  return v;
}

struct Result {
  uint64_t index = 0, vertex = 0;
};

// One render pass (CLEAR, DONT_CARE: no other DRAM client) with one draw of `positions` (Float4,
// stride 16), indexed by `indices` when given, `instances` times.
Result run(const std::string& base, const std::string& fidelity, const std::vector<glm::vec4>& positions,
           const std::vector<uint32_t>* indices, uint32_t instances = 1) {
  const ArchConfig cfg = load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n[model]\nfidelity = \"" +
                                            fidelity + "\"\n[compression]\ncolour = \"none\"\n",
                                        "test.toml");
  EXPECT_EQ(cfg.i("cache.l2_line_bytes"), 64);
  EXPECT_EQ(cfg.i("geometry.vertex_cache_entries"), 32);
  test::ObservedModel om(cfg);
  Device& dev = om.dev;
  ArchModel* const model = om.model.get();
  dev.begin_render_pass(test::colour_pass(dev, kW, kH, StoreOp::DontCare));
  const ResourceId vb = dev.create_buffer("pos", positions.size() * 16);
  dev.upload_buffer(vb, 0, positions.data(), positions.size() * 16);
  DrawCommand cmd = test::position_draw(vb, uint32_t(positions.size()), false, "test");
  if (indices) {
    const ResourceId ib = dev.create_buffer("idx", indices->size() * 4);
    dev.upload_buffer(ib, 0, indices->data(), indices->size() * 4);
    cmd.index_buffer = ib;
    cmd.count = uint32_t(indices->size());
  }
  cmd.instance_count = instances;
  dev.draw(cmd);
  dev.end_render_pass();
  dev.set_observer(nullptr);
  const PassCost& p = model->last_pass();
  return {p.dram_bytes[int(Traffic::Index)], p.dram_bytes[int(Traffic::Vertex)]};
}

}  // namespace

// 100 triangles, 300 vertices of 16 B, no vertex shared. Non-indexed: no index buffer is read and every
// vertex is fetched: 4800 B = 75 lines. Indexed 0..299: 1200 B of indices = 18.75 lines, so 19 lines
// (1216 B); the vertices as before. Two instances: the second instance's fetch is in L2 (the 6 KB
// footprint fits the index and vertex shares). Both fidelities read the same stream (the detailed one
// through an LRU, the fast one by the footprint rule), so they agree here; an IMR and a binning tiler
// (which fetches once, in its binning phase) give the same bytes.
TEST(ArchFetch, NoReuseGivesTheStreamsLinesExactly) {
  const std::vector<glm::vec4> pos = triangles(100);
  std::vector<uint32_t> idx(300);
  std::iota(idx.begin(), idx.end(), 0u);
  for (const std::string base : {"desktop-imr", "mali-g710-like"}) {
    const Result flat_d = run(base, "detailed", pos, nullptr), flat_f = run(base, "fast", pos, nullptr);
    EXPECT_EQ(flat_d.index, 0u) << base;
    EXPECT_EQ(flat_d.vertex, 4800u) << base;
    EXPECT_EQ(flat_f.index, 0u) << base;
    EXPECT_EQ(flat_f.vertex, 4800u) << base;
    const Result ind_d = run(base, "detailed", pos, &idx), ind_f = run(base, "fast", pos, &idx);
    EXPECT_EQ(ind_d.index, 1216u) << base;
    EXPECT_EQ(ind_d.vertex, 4800u) << base;
    EXPECT_EQ(ind_f.index, 1216u) << base;
    EXPECT_EQ(ind_f.vertex, 4800u) << base;
    const Result two_d = run(base, "detailed", pos, &idx, 2), two_f = run(base, "fast", pos, &idx, 2);
    EXPECT_EQ(two_d.index, 1216u) << base;
    EXPECT_EQ(two_d.vertex, 4800u) << base;
    EXPECT_EQ(two_f.index, 1216u) << base;
    EXPECT_EQ(two_f.vertex, 4800u) << base;
  }
}

// 48 vertices (768 B = 12 lines) swept 4 times by the index stream (0..47 four times: 192 indices,
// 64 triangles, 768 B = 12 lines). A sweep of 48 is longer than the 32-entry FIFO post-transform cache,
// so every index misses it: 192 vertices shaded (192 x 16 = 3072 B of attribute fetches). The lines of the
// second to fourth sweeps are still in L2: both fidelities read 768 B (the fast one counts the draw's
// own re-fetches as hits).
TEST(ArchFetch, VertexCacheMissesThatHitL2AreNotDramReads) {
  const std::vector<glm::vec4> pos = triangles(16);
  std::vector<uint32_t> idx;
  for (int sweep = 0; sweep < 4; ++sweep)
    for (uint32_t v = 0; v < 48; ++v) idx.push_back(v);
  for (const std::string base : {"desktop-imr", "mali-g710-like"}) {
    const Result d = run(base, "detailed", pos, &idx), f = run(base, "fast", pos, &idx);
    EXPECT_EQ(d.index, 768u) << base;
    EXPECT_EQ(d.vertex, 768u) << base;
    EXPECT_EQ(f.index, 768u) << base;
    EXPECT_EQ(f.vertex, 768u) << base;
  }
}

// tile.order's walks on small grids, by hand. Raster: row-major. Morton (x in the even bits, y in the
// odd): 2x2 blocks in Z order, themselves in Z order. Hilbert on 2x2: (0,0) (0,1) (1,1) (1,0), tile
// index y x 2 + x; on 4x4 the curve's 16 cells (Hilbert's first-order pattern rotated in each
// quadrant); a 3x2 grid takes the 4x4 curve's order, skipping the cells outside.
TEST(ArchFetch, TileWalks) {
  using V = std::vector<uint32_t>;
  EXPECT_EQ(arch::tile_walk(3, 2, "raster"), (V{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(arch::tile_walk(4, 4, "morton"), (V{0, 1, 4, 5, 2, 3, 6, 7, 8, 9, 12, 13, 10, 11, 14, 15}));
  EXPECT_EQ(arch::tile_walk(2, 2, "hilbert"), (V{0, 2, 3, 1}));
  // (x, y) along the 4x4 curve: (0,0) (1,0) (1,1) (0,1) (0,2) (0,3) (1,3) (1,2) (2,2) (2,3) (3,3) (3,2)
  // (3,1) (2,1) (2,0) (3,0).
  EXPECT_EQ(arch::tile_walk(4, 4, "hilbert"), (V{0, 1, 5, 4, 8, 12, 13, 9, 10, 14, 15, 11, 7, 6, 2, 3}));
  EXPECT_EQ(arch::tile_walk(3, 2, "hilbert"), (V{0, 1, 4, 3, 5, 2}));
}

// Issue 15 (fid3): two consecutive draws of one index buffer, 0..2999 and 3000..5999 (first_index 3000),
// under an L2 of 16 KiB that holds neither stream (indices 24,000 B = 375 lines, vertices 96,000 B =
// 1500 lines, none shared by the draws). The index byte 12,000 where the second draw starts lies inside
// line 187, which both draws fetch, the second right after the first: the LRU still holds it. So both
// fidelities read each distinct line once: 24,000 B of indices and 96,000 B of vertices (sequential
// indices: every vertex misses the post-transform cache once, no line twice). The old fast rule charged
// the shared line again with the probability that the index footprint overflows its share.
TEST(ArchFetch, ConsecutiveDrawsSharingALineHitIt) {
  const std::vector<glm::vec4> pos = triangles(2000);
  std::vector<uint32_t> idx(6000);
  std::iota(idx.begin(), idx.end(), 0u);
  for (const std::string base : {"desktop-imr", "mali-g710-like"})
    for (const std::string fidelity : {"detailed", "fast"}) {
      const ArchConfig cfg = load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n[model]\nfidelity = \"" +
                                                fidelity + "\"\n[compression]\ncolour = \"none\"\n[cache]\nl2_bytes = 16384\n",
                                            "test.toml");
      test::ObservedModel om(cfg);
      Device& dev = om.dev;
      ArchModel* const model = om.model.get();
      dev.begin_render_pass(test::colour_pass(dev, kW, kH, StoreOp::DontCare));
      const ResourceId vb = dev.create_buffer("pos", pos.size() * 16);
      dev.upload_buffer(vb, 0, pos.data(), pos.size() * 16);
      const ResourceId ib = dev.create_buffer("idx", idx.size() * 4);
      dev.upload_buffer(ib, 0, idx.data(), idx.size() * 4);
      for (uint32_t first : {0u, 3000u}) {
        DrawCommand cmd = test::position_draw(vb, 3000, false, "half");
        cmd.index_buffer = ib;
        cmd.first_index = first;
        dev.draw(cmd);
      }
      dev.end_render_pass();
      dev.set_observer(nullptr);
      const PassCost& p = model->last_pass();
      EXPECT_EQ(p.dram_bytes[int(Traffic::Index)], 24000u) << base << " " << fidelity;
      EXPECT_EQ(p.dram_bytes[int(Traffic::Vertex)], 96000u) << base << " " << fidelity;
    }
}
