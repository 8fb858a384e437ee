// Issue 14: Adreno's visibility stream and LRZ buffer at the detailed fidelity (written in binning, read
// per bin in bin order, line by line through an LRU of their L2 shares), against closed forms worked out
// by hand on a pass small enough to lay out on paper.
//
// The pass: 64x64, one RGBA8 colour and one D32F depth attachment (CLEAR, DONT_CARE: no tile I/O),
// adreno-740-like with fixed 32x32 bins (2x2 bins) and gmem.vsc_pipes = 1, so turnip's pipe rule grows
// pipe 0 to 2x2 bins: one pipe of 4 bins. Draws, in order:
//   A: 2 triangles inside bin (0,0);  B: 1 triangle across bins (0,0) and (1,0) (rows y < 32 only).
// Visibility stream (bins = 4; a number n takes 2 x bit_length(n) - 1 bits):
//   draw stream starts at dword_align(1 + 4 + 17 + 1 = 23) = 32 bits;
//   A: one run of 2 primitives = 4 + 1 + 3 + 1 = 9 bits -> 32 bits = 4 B; its draw packet 4 + 1 + 1 + 1 + 1 = 8;
//   B: one run of 1 = 4 + 1 + 1 + 1 = 7 bits -> 4 B; draw packet 8 bits.
//   Draw stream 32 + 8 + 8 = 48 bits = 6 B. Written: 6 + 4 + 4 = 14 B.
//   Footprint reads (stats): per bin the draw stream (4 x 6 B) + A once (4 B) + B twice (8 B) = 36 B.
//   Layout: draw stream [0, 6), A [6, 10), B [10, 14): all in 64-B line 0.
// LRZ: 8x8-px blocks, 2 B each, row-major: 8 x 8 blocks = 128 B (lines 0 and 1; a block row is 16 B, so
//   rows 0-3 are line 0 and rows 4-7 line 1). Binning writes the blocks under A and B: rows 0-2, line 0.
//   Each bin reads its 4 block rows of 4 blocks (8 B each): bins (0,0), (1,0) line 0, bins (0,1), (1,1) line 1.
// An L2 that holds them (the preset's 1 MiB: every footprint fits): the stream was written whole in binning
//   (write-allocate), so its reads all hit: 0 B; the LRZ reads miss line 1 once (never written): 64 B.
// An L2 that does not hold them (share rounded to 0 B: every read touch is a miss): stream bins
//   (0,0) 3 touches (draw stream, A, B), (1,0) 2 (draw stream, B), (0,1) 1, (1,1) 1 = 7 lines = 448 B;
//   LRZ 4 bins x 4 rows, each row one line = 16 lines = 1024 B.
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

glm::vec4 px(float x, float y) { return glm::vec4(x / kW * 2.0f - 1.0f, 1.0f - y / kH * 2.0f, 0.5f, 1.0f); }

struct Result {
  uint64_t parameter_buffer = 0, depth_metadata = 0, vs_written = 0, vs_read = 0, pairs = 0;
  std::string mode;
};

// The pass above on adreno-740-like (detailed) with `extra` TOML lines; `filler_vertices` > 0 adds, first,
// a draw of that many vertices at one point (zero-area triangles, none rasterized or binned) whose fetch
// brings a vertex footprint of 16 B each into the pass's L2.
Result run(const std::string& extra, uint32_t filler_vertices = 0) {
  const ArchConfig cfg = load_arch_text(
      "[preset]\ninherits = \"adreno-740-like\"\ndescription = \"test\"\n[model]\nfidelity = \"detailed\"\n"
      "[compression]\ncolour = \"none\"\ndepth = \"none\"\n[tile]\nsizing = \"fixed\"\nwidth_px = 32\nheight_px = 32\n"
      "[gmem]\nvsc_pipes = 1\n" + extra,
      "test.toml");
  EXPECT_EQ(cfg.i("cache.l2_line_bytes"), 64);
  EXPECT_EQ(cfg.i("hsr.lrz_block_px"), 8);
  test::ObservedModel om(cfg);
  Device& dev = om.dev;
  ArchModel* const model = om.model.get();
  RenderPassDesc rp = test::colour_pass(dev, kW, kH, StoreOp::DontCare);
  test::add_depth(dev, rp, kW, kH);
  dev.begin_render_pass(rp);
  auto draw = [&](const std::vector<glm::vec4>& v, const char* label) {
    const ResourceId vb = dev.create_buffer(label, v.size() * 16);
    dev.upload_buffer(vb, 0, v.data(), v.size() * 16);
    dev.draw(test::position_draw(vb, uint32_t(v.size()), true, label));
  };
  if (filler_vertices) draw(std::vector<glm::vec4>(filler_vertices, px(40, 40)), "filler");
  draw({px(2, 2), px(2, 12), px(12, 12), px(14, 2), px(14, 12), px(24, 12)}, "A");
  draw({px(8, 4), px(8, 20), px(56, 20)}, "B");
  dev.end_render_pass();
  dev.set_observer(nullptr);
  const PassCost& p = model->last_pass();
  return {p.dram_bytes[int(Traffic::ParameterBuffer)], p.dram_bytes[int(Traffic::DepthMetadata)],
          p.binning.visibility_stream_write_bytes, p.binning.visibility_stream_read_bytes,
          p.binning.primitive_tile_pairs, p.mode};
}

}  // namespace

// The preset's L2 holds the pass's few hundred bytes of binned data: writes 14 B of stream and 128 B of
// LRZ; reads 0 B of stream and 64 B of LRZ (line 1, which binning never wrote).
TEST(ArchAdreno, VisibilityStreamAndLrzReplayWhenL2HoldsThem) {
  const Result r = run("");
  EXPECT_EQ(r.mode, "tbr");
  EXPECT_EQ(r.pairs, 4u);  // A: 2 x 1 bin, B: 1 x 2 bins
  EXPECT_EQ(r.vs_written, 14u);
  EXPECT_EQ(r.vs_read, 36u);
  EXPECT_EQ(r.parameter_buffer, 14u + 0u);
  EXPECT_EQ(r.depth_metadata, 128u + 64u);
}

// An L2 whose shares of the stream and LRZ round to 0 B: a filler draw of 2^20 - 1 vertices (16 MiB of
// distinct vertex lines, read once) in a 16 KiB L2. By Che's rule (arch/model_parts.h SharedL2) a client
// holds F_i (1 - exp(-n_i T / A)) <= A_i T / A, and the filler alone holds F (1 - exp(-T / A)) <= C, so
// T / A <= -ln(1 - 16384 / 2^24) = 0.000977: the stream (A_i = 14 + 36 B) holds <= 0.05 B, the LRZ
// buffer (A_i = 2 x 128 B) <= 0.25 B; both round to 0 and every read touch misses:
// 448 B of stream reads and 1024 B of LRZ reads, beside the same writes.
TEST(ArchAdreno, VisibilityStreamAndLrzReplayWhenL2DoesNotHoldThem) {
  const Result r = run("[cache]\nl2_bytes = 16384\n", (1u << 20) - 1);
  EXPECT_EQ(r.mode, "tbr");
  EXPECT_EQ(r.pairs, 4u);
  EXPECT_EQ(r.vs_written, 14u);
  EXPECT_EQ(r.vs_read, 36u);
  EXPECT_EQ(r.parameter_buffer, 14u + 448u);
  EXPECT_EQ(r.depth_metadata, 128u + 1024u);
}

// ---- the fragment phase's re-fetch of binned primitives, per access (detailed fidelity) ----
//
// The 64x64 pass above (fixed 32x32 bins, one VSC pipe of 2x2 bins walked (0,0), (1,0), (0,1), (1,1);
// gmem.sysmem_autotune off) with one indexed draw of 2K + 1 triangles, K = 1376, indices 0, 1, 2, ...
// (no vertex shared, so the 32-entry FIFO post-transform cache never hits), one Float4 position per
// vertex (stride 16: 48 B per triangle), in this order: group A, K triangles inside bin (0,0); group B,
// K triangles inside bin (1,0); S, one triangle over bins (0,0) and (1,0). Buffers start at 4096-B
// aligned addresses, so line n of a buffer is its bytes [64 n, 64 n + 64).
//   Indices: 12 B per triangle, 3 x 2753 x 4 = 33036 B. A [0, 16512) = lines 0..257, B [16512, 33024) =
//   lines 258..515, S [33024, 33036) = line 516. Vertices: A [0, 66048) = lines 0..1031, B [66048,
//   132096) = lines 1032..2063, S [132096, 132144) = line 2064.
// Binning fetch (both fidelities): every line once, all cold: 517 index lines = 33088 B, 2065 vertex
//   lines = 132160 B.
// Adreno's bins re-fetch their visible primitives' indices and vertices: bin (0,0) A then S (258 + 1
//   index lines, 1032 + 1 vertex lines), bin (1,0) B then S (the same counts); bins (0,1), (1,1) nothing.
//   That is 518 index lines and 2066 vertex lines, S's lines twice.
// DVS re-fetches each binned vertex once, on its first use in the tile walk (raster order), attributes
//   only: tile (0,0) A and S (1033 lines), tile (1,0) B (1032; S's already shaded) = 2065 vertex lines.
// L2 that holds the draw (1 MiB; everything fits, so each client may use 1 MiB minus the others'
//   footprints: more than 512 sets x 16 ways, where 2065 consecutive lines put at most 5 in a set): every
//   re-fetch hits, S's both times.
// L2 that does not (16 KiB: a client's share is at most 16 KiB = 16 sets x 16 ways, or fewer sets): an
//   LRU line misses once 16 other lines of its set came since its last use. Lines this close to 2^26 hash
//   to set (line mod sets), so any run of 256 consecutive lines puts 16 in every set. Each re-fetch comes
//   after at least one such run of its kind (A after B's binning fetch: 258 index and 1032 vertex lines;
//   S in bin (0,0) after A's re-fetch; B after A's re-fetch; S in bin (1,0) after B's): every re-fetched
//   line misses. Adreno: index 33088 + 518 x 64 = 66240 B, vertex 132160 + 2066 x 64 = 264384 B. DVS:
//   index 33088 B, vertex 132160 + 2065 x 64 = 264320 B.
// The fast fidelity keeps its closed forms. Adreno's re-fetch hits while the footprint fits (33088 B and
// 132160 B at 1 MiB). DVS (session 10): the binning fetch's D = 2065 distinct vertex lines walked again
// after it, each line's first re-fetch at stack distance D - 1 = 2064 (no line is fetched twice in
// binning: one draw, one instance, so no further re-fetch), of the surviving primitives' share (2753 of
// 2753 rasterized: all). It misses when 2064 reaches the lines the vertex share's LRU holds: at 1 MiB the
// footprints of the pass (33088 B of indices, 132160 B of vertices, 8259 x 16 = 132144 B of positions,
// 8 B x 2754 pairs + 4 headers of lists, 128 B of LRZ, the uniform lines) are about 0.3 MiB, so the
// share is over 0.5 MiB: 512 sets x 16 ways = 8192 lines held, and nothing misses (132160 B, as
// detailed); at 16 KiB the share holds at most 256 lines, so all 2065 miss: 132160 + 2065 x 64 = 264320
// B, as detailed. (Until session 10 it charged the survivors' inputs raw, 2753 x 3 x 16 = 132144 B, at
// both sizes: 264304 B.)
namespace {

constexpr uint32_t kGroup = 1376;

struct Fetched {
  uint64_t index = 0, vertex = 0;
  std::string mode;
};

// adreno-740-like with 32x32 fixed bins in one pipe, no compression, the given fidelity and geometry.mode,
// and `extra` TOML appended (the refetch tests' L2 size).
ArchConfig two_bin_config(const std::string& fidelity, const std::string& geometry_mode, const std::string& extra = "") {
  return load_arch_text(
      "[preset]\ninherits = \"adreno-740-like\"\ndescription = \"test\"\n[model]\nfidelity = \"" + fidelity +
          "\"\n[compression]\ncolour = \"none\"\ndepth = \"none\"\n[tile]\nsizing = \"fixed\"\nwidth_px = 32\nheight_px = 32\n"
          "[gmem]\nvsc_pipes = 1\nsysmem_autotune = false\n[geometry]\nmode = \"" + geometry_mode + "\"\n" + extra,
      "test.toml");
}

Fetched refetch_run(const std::string& fidelity, const std::string& geometry_mode, uint32_t l2_bytes) {
  const ArchConfig cfg = two_bin_config(fidelity, geometry_mode, "[cache]\nl2_bytes = " + std::to_string(l2_bytes) + "\n");
  EXPECT_EQ(cfg.i("cache.l2_line_bytes"), 64);
  EXPECT_EQ(cfg.i("cache.l2_ways"), 16);
  EXPECT_EQ(cfg.i("geometry.vertex_cache_entries"), 32);
  test::ObservedModel om(cfg);
  Device& dev = om.dev;
  RenderPassDesc rp = test::colour_pass(dev, kW, kH, StoreOp::DontCare);
  test::add_depth(dev, rp, kW, kH);
  dev.begin_render_pass(rp);
  std::vector<glm::vec4> v;
  auto tri = [&](float x0, float y0, float x1, float y1) { v.push_back(px(x0, y0)), v.push_back(px(x0, y1)), v.push_back(px(x1, y1)); };
  for (uint32_t k = 0; k < kGroup; ++k) tri(2, 2, 12, 12);    // A: bin (0,0)
  for (uint32_t k = 0; k < kGroup; ++k) tri(40, 2, 50, 12);   // B: bin (1,0)
  tri(8, 4, 56, 20);                                           // S: bins (0,0) and (1,0)
  std::vector<uint32_t> idx(v.size());
  std::iota(idx.begin(), idx.end(), 0u);
  const ResourceId vb = dev.create_buffer("pos", v.size() * 16), ib = dev.create_buffer("idx", idx.size() * 4);
  dev.upload_buffer(vb, 0, v.data(), v.size() * 16);
  dev.upload_buffer(ib, 0, idx.data(), idx.size() * 4);
  DrawCommand cmd = test::position_draw(vb, uint32_t(v.size()), false, "groups");
  cmd.index_buffer = ib;
  dev.draw(cmd);
  dev.end_render_pass();
  dev.set_observer(nullptr);
  const PassCost& p = om.model->last_pass();
  EXPECT_EQ(p.binning.primitive_tile_pairs, 2u * kGroup + 2u);
  return {p.dram_bytes[int(Traffic::Index)], p.dram_bytes[int(Traffic::Vertex)], p.mode};
}

}  // namespace

TEST(ArchAdreno, PerBinRefetchHitsL2WhileTheDrawFits) {
  for (const char* fidelity : {"detailed", "fast"}) {
    const Fetched r = refetch_run(fidelity, "visibility_stream", 1u << 20);
    EXPECT_EQ(r.mode, "tbr") << fidelity;
    EXPECT_EQ(r.index, 33088u) << fidelity;
    EXPECT_EQ(r.vertex, 132160u) << fidelity;
  }
}

TEST(ArchAdreno, PerBinRefetchMissesEveryLineOnceTheBinsOutgrowL2) {
  const Fetched r = refetch_run("detailed", "visibility_stream", 16384);
  EXPECT_EQ(r.mode, "tbr");
  EXPECT_EQ(r.index, 33088u + 518u * 64u);
  EXPECT_EQ(r.vertex, 132160u + 2066u * 64u);
}

TEST(ArchAdreno, DeferredVertexShadingRefetchesEachBinnedVertexOnce) {
  const Fetched fits = refetch_run("detailed", "dvs", 1u << 20), small = refetch_run("detailed", "dvs", 16384);
  EXPECT_EQ(fits.index, 33088u);
  EXPECT_EQ(fits.vertex, 132160u);
  EXPECT_EQ(small.index, 33088u);
  EXPECT_EQ(small.vertex, 132160u + 2065u * 64u);
  const Fetched fast_fits = refetch_run("fast", "dvs", 1u << 20), fast_small = refetch_run("fast", "dvs", 16384);
  EXPECT_EQ(fast_fits.index, 33088u);
  EXPECT_EQ(fast_fits.vertex, 132160u);
  EXPECT_EQ(fast_small.index, 33088u);
  EXPECT_EQ(fast_small.vertex, 132160u + 2065u * 64u);
}

// DVS re-fetch by lines, not triangles: 1024 groups of 16 vec4 positions (16 B: 4 vertices a 64 B line,
// 4 lines a group), each group 4 indexed triangles in submission order: (1,2,3) at one point (zero
// area: culled), (0,4,5) and (8,9,10) in bin (0,0), (12,13,14) at one point (culled). Half the triangles
// survive, but their vertices lie in lines 0, 1 and 2 of the group's 4: 3/4 of the lines.
// Binning fetch: each line once (the culled (1,2,3) opens line 0, which (0,4,5) continues): 4096 lines
// = 262144 B. With a 16 KiB L2 the re-fetch misses every line it fetches again: the detailed walk sends
// lines 0, 1, 2 of each group once = 3072 x 64 = 196608 B; the fast rule, the lines' share 3072 / 4096
// of the 4096 lines = 196608 B (the triangles' share, 1/2, would give 131072 B).
namespace {

uint64_t line_share_run(const std::string& fidelity) {
  const ArchConfig cfg = two_bin_config(fidelity, "dvs", "[cache]\nl2_bytes = 16384\n");
  EXPECT_EQ(cfg.i("cache.l2_line_bytes"), 64);
  test::ObservedModel om(cfg);
  Device& dev = om.dev;
  RenderPassDesc rp = test::colour_pass(dev, kW, kH, StoreOp::DontCare);
  test::add_depth(dev, rp, kW, kH);
  dev.begin_render_pass(rp);
  constexpr uint32_t kGroups = 1024;
  std::vector<glm::vec4> v;
  std::vector<uint32_t> idx;
  for (uint32_t g = 0; g < kGroups; ++g) {
    const uint32_t b = 16 * g;
    for (uint32_t k = 0; k < 16; ++k) v.push_back(px(40, 40));
    v[b + 0] = v[b + 8] = px(2, 2), v[b + 4] = v[b + 9] = px(2, 12), v[b + 5] = v[b + 10] = px(12, 12);
    idx.insert(idx.end(), {b + 1, b + 2, b + 3, b + 0, b + 4, b + 5, b + 8, b + 9, b + 10, b + 12, b + 13, b + 14});
  }
  const ResourceId vb = dev.create_buffer("pos", v.size() * 16), ib = dev.create_buffer("idx", idx.size() * 4);
  dev.upload_buffer(vb, 0, v.data(), v.size() * 16);
  dev.upload_buffer(ib, 0, idx.data(), idx.size() * 4);
  DrawCommand cmd = test::position_draw(vb, uint32_t(idx.size()), false, "groups");
  cmd.index_buffer = ib;
  dev.draw(cmd);
  dev.end_render_pass();
  dev.set_observer(nullptr);
  const PassCost& p = om.model->last_pass();
  EXPECT_EQ(p.binning.primitive_tile_pairs, 2u * kGroups) << fidelity;
  return p.dram_bytes[int(Traffic::Vertex)];
}

}  // namespace

TEST(ArchAdreno, DeferredVertexShadingRefetchesTheSurvivingLinesShare) {
  EXPECT_EQ(line_share_run("detailed"), 262144u + 196608u);
  EXPECT_EQ(line_share_run("fast"), 262144u + 196608u);
}

// DVS re-fetch where the walk's order is not binning's, so part of the lines are still in L2: two
// non-indexed draws of 16 B positions, A = 4096 triangles in bin (1,0) (12288 vertices, 196608 B = 3072
// lines of 64 B), then B = 64 triangles in bin (0,0) (192 vertices, 3072 B = 48 lines), 64 KiB L2 (1024
// lines, of which the vertex share holds H). Binning fetches A's lines then B's: D = 3120 lines, all
// cold = 199680 B; after it B's lines are the most recent (rank p = 3072 + q of line q of B).
// The walk (raster order) starts in bin (0,0): line q of B has 47 - q lines above it from binning and
// the q walked before it of lower rank: distance 47 < H (H >= 64 lines: the vertex share is at least
// 4 KiB of the 64 KiB), a hit. Then A's line p: the 3119 - p fetched after it in binning (B's 48 among
// them) and A's p walked before it: distance 3119 >= 1024 >= H, a miss: 3072 x 64 = 196608 B.
// Vertex DRAM: 199680 + 196608 = 396288 B in both fidelities (dvs11's rule, every first re-fetch at
// D - 1 = 3119, charged B's 48 lines too: 399360 B).
namespace {

uint64_t walk_order_run(const std::string& fidelity) {
  const ArchConfig cfg = two_bin_config(fidelity, "dvs", "[cache]\nl2_bytes = 65536\n");
  EXPECT_EQ(cfg.i("cache.l2_line_bytes"), 64);
  EXPECT_EQ(cfg.s("tile.order"), "raster");
  test::ObservedModel om(cfg);
  Device& dev = om.dev;
  RenderPassDesc rp = test::colour_pass(dev, kW, kH, StoreOp::DontCare);
  test::add_depth(dev, rp, kW, kH);
  dev.begin_render_pass(rp);
  auto draw = [&](uint32_t triangles, float x0, const char* label) {
    std::vector<glm::vec4> v;
    for (uint32_t k = 0; k < triangles; ++k) v.push_back(px(x0, 2)), v.push_back(px(x0, 12)), v.push_back(px(x0 + 10, 12));
    const ResourceId vb = dev.create_buffer(label, v.size() * 16);
    dev.upload_buffer(vb, 0, v.data(), v.size() * 16);
    dev.draw(test::position_draw(vb, uint32_t(v.size()), false, label));
  };
  draw(4096, 40, "A");
  draw(64, 2, "B");
  dev.end_render_pass();
  dev.set_observer(nullptr);
  const PassCost& p = om.model->last_pass();
  EXPECT_EQ(p.binning.primitive_tile_pairs, 4096u + 64u) << fidelity;
  return p.dram_bytes[int(Traffic::Vertex)];
}

}  // namespace

TEST(ArchAdreno, DeferredVertexShadingRefetchHitsTheLinesTheWalkReachesFirst) {
  EXPECT_EQ(walk_order_run("detailed"), 199680u + 196608u);
  EXPECT_EQ(walk_order_run("fast"), 199680u + 196608u);
}

// ---- binning.vertices_reshaded: the detailed walk's count against the fast closed form ----
//
// The 64x64 pass above (2x2 bins of 32 px, one VSC pipe) with one indexed draw whose vertex shader costs
// 1536 ALU ops a vertex (adreno-740-like: 6 cores x 256 FMA a clock, so one vertex is one cycle of the
// GPU): a strip of 6 triangles inside bin (0,0), triangle t = vertices (t, t+1, t+2) of 8 (x = 2, 2, 6,
// 6, 10, 10, 14, 14 px; y = 2, 12 alternately), then S = vertices 8, 9, 10 over bins (0,0) and (1,0),
// then (`degenerate`) Z = vertices 11, 12, 13 all at one point (zero area: not rasterized, not binned).
// Binning's 32-entry FIFO shades 8 strip vertices (3, then 1 per triangle) and 3 for S (and 3 for Z).
// Adreno, no Z: V = 11, 7 primitives in, 8 (primitive, bin) pairs (6 strip + S twice).
//   Closed form (fast): pairs x V / primitives = 8 x 11 / 7 = 88/7 = 12.571 vertices.
//   Walk (detailed): bin (0,0) the strip's 8 and S's 3 (one draw, one FIFO), bin (1,0) S's 3 again
//   (a fresh FIFO per bin): 14 vertices.
// DVS, with Z: V = 14, 8 primitives in, 7 rasterized.
//   Closed form: V x rasterized / in = 14 x 7/8 = 12.25 vertices.
//   Walk: each vertex of a binned primitive once: the strip's 8 and S's 3 = 11 (Z is not binned).
// The re-shading adds vertices x 1536 / 1536 cycles of shader work, so the detailed fidelity's shader
// busy cycles exceed the fast one's by 14 - 88/7 = 10/7 (Adreno) and by 11 - 12.25 = -1.25 (DVS); the
// rest of the shader work (the binning pass's vertices, the zero-cost fragments) is the same in both.
namespace {

class CostlyPositionVS final : public VertexShader {
 public:
  const char* name() const override { return "test.costly_position_vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override {
    ShaderCost c;
    c.alu_ops = 1536;
    return c;
  }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override { out.clip = in.attr[0]; }
};
const CostlyPositionVS kCostlyVS;

struct Reshaded {
  double vertices = 0, shader_cycles = 0;
};

Reshaded strip_run(const std::string& fidelity, const std::string& geometry_mode, bool degenerate) {
  const ArchConfig cfg = two_bin_config(fidelity, geometry_mode);
  EXPECT_EQ(cfg.i("core.shader_cores") * cfg.i("core.fp32_fma_per_clk"), 1536);
  EXPECT_EQ(cfg.i("geometry.vertex_cache_entries"), 32);
  test::ObservedModel om(cfg);
  Device& dev = om.dev;
  RenderPassDesc rp = test::colour_pass(dev, kW, kH, StoreOp::DontCare);
  test::add_depth(dev, rp, kW, kH);
  dev.begin_render_pass(rp);
  std::vector<glm::vec4> v;
  for (uint32_t i = 0; i < 8; ++i) v.push_back(px(2.0f + 4.0f * float(i / 2), i % 2 ? 12.0f : 2.0f));
  v.push_back(px(8, 4)), v.push_back(px(8, 20)), v.push_back(px(56, 20));
  std::vector<uint32_t> idx;
  for (uint32_t t = 0; t < 6; ++t) idx.insert(idx.end(), {t, t + 1, t + 2});
  idx.insert(idx.end(), {8, 9, 10});
  if (degenerate) {
    for (int k = 0; k < 3; ++k) v.push_back(px(40, 40));
    idx.insert(idx.end(), {11, 12, 13});
  }
  const ResourceId vb = dev.create_buffer("pos", v.size() * 16), ib = dev.create_buffer("idx", idx.size() * 4);
  dev.upload_buffer(vb, 0, v.data(), v.size() * 16);
  dev.upload_buffer(ib, 0, idx.data(), idx.size() * 4);
  DrawCommand cmd = test::position_draw(vb, uint32_t(idx.size()), false, "strip");
  cmd.pipeline.vs = &kCostlyVS;
  cmd.index_buffer = ib;
  dev.draw(cmd);
  dev.end_render_pass();
  dev.set_observer(nullptr);
  const PassCost& p = om.model->last_pass();
  EXPECT_EQ(p.mode, "tbr");
  EXPECT_EQ(p.binning.primitive_tile_pairs, 8u);
  return {p.binning.vertices_reshaded, p.units.at("shader").busy_cycles};
}

}  // namespace

TEST(ArchAdreno, VerticesReshadedAreTheDetailedWalksFifoMissesPerBin) {
  const Reshaded fast = strip_run("fast", "visibility_stream", false), detailed = strip_run("detailed", "visibility_stream", false);
  EXPECT_DOUBLE_EQ(fast.vertices, 88.0 / 7.0);
  EXPECT_DOUBLE_EQ(detailed.vertices, 14.0);
  EXPECT_NEAR(detailed.shader_cycles - fast.shader_cycles, 10.0 / 7.0, 1e-9);
}

TEST(ArchAdreno, DeferredVertexShadingReshadesEachBinnedVertexOnce) {
  const Reshaded fast = strip_run("fast", "dvs", true), detailed = strip_run("detailed", "dvs", true);
  EXPECT_DOUBLE_EQ(fast.vertices, 12.25);
  EXPECT_DOUBLE_EQ(detailed.vertices, 11.0);
  EXPECT_NEAR(detailed.shader_cycles - fast.shader_cycles, -1.25, 1e-9);
}
