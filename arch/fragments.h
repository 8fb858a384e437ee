// Fragment work placed on the architecture's own screen grid (internal to arch/). The functional
// pipeline rasterizes in 64x64 raster tiles of its own; the models must not depend on that size, so every
// shaded quad is reported with its pixel (QuadEvent) and the model regroups quads, texel reads, light
// evaluations and blends by the tiles the GPU renders (tilers) or the screen blocks it hands to a core
// (IMR). Hidden-surface removal is derived here from the submission order of those quads.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "buffer_lines.h"
#include "model.h"
#include "sim/big_alloc.h"

namespace tessera::arch {

// What a texture cache sent on to L2, for one cache domain (or one compute chunk).
struct TextureMisses {
  CacheStats stats;
  uint64_t bytes_read = 0;              // texel bytes delivered to shaders (on-chip energy)
  std::vector<uint64_t> miss_addresses; // byte address of each line that missed, in access order
};

// The screen grid a render pass is costed on. Cost tiles are the architecture's tiles (bins) on a
// tiler and work blocks on an IMR; a cache domain is a cost tile cut by the work-block grid
// (core.work_block_px, a power of two that divides the raster tile, so a domain never spans two raster
// tiles and the raster tile size cannot change a result).
struct CostGrid {
  uint32_t width = 0, height = 0;
  uint32_t tile_w = 16, tile_h = 16;
  uint32_t tiles_x = 0, tiles_y = 0;
  uint32_t block_px = 16;
  // One tile memory for the whole GPU (Adreno GMEM): tiles run one after another, each spread over all
  // cores. Otherwise every core renders whole tiles of its own (Mali, PowerVR/Apple; IMR work blocks).
  bool tiles_in_sequence = false;
  void finish() {
    tiles_x = (width + tile_w - 1) / tile_w;
    tiles_y = (height + tile_h - 1) / tile_h;
  }
  uint32_t tiles() const { return tiles_x * tiles_y; }
  uint32_t tile_of(uint32_t x, uint32_t y) const { return (y / tile_h) * tiles_x + x / tile_w; }
  uint64_t domain_key(uint32_t x, uint32_t y) const {
    return uint64_t(tile_of(x, y)) << 32 | uint64_t(y / block_px) << 16 | uint64_t(x / block_px);
  }
};

// One shaded quad as the model saw it.
struct QuadRec {
  uint32_t domain = 0;            // index into its sink's domains
  uint32_t seq = 0;               // position in its domain's quad stream
  uint32_t epoch = 0;             // subpass
  uint32_t line_begin = 0, line_end = 0;  // its texture-line reads in the sink's `lines`
  uint32_t texels = 0;            // texel reads (before merging repeats of one line)
  uint32_t texel_bytes = 0;
  uint32_t lights = 0, blend_ops = 0, buffer_bytes = 0;  // what its shading added to the counters
  uint16_t x = 0, y = 0;
  uint8_t covered = 0;            // lanes the primitive covered
  uint8_t live = 0;               // lanes that reached shading (0: early Z rejected the quad whole)
  uint8_t killed = 0;             // lanes a later quad hid while this one waited (FPK) or before shading (HSR)
  uint8_t flags = 0;              // QuadEvent flags
  bool lrz_killed = false;        // rejected whole by LRZ
  float nearest = 0.0f, farthest = 0.0f;
  // Some lane ran its shader: not rejected by early Z or LRZ, and not every live lane killed (FPK/HSR).
  bool shaded() const { return live != 0 && !lrz_killed && (killed & live) != live; }
};

// The sink of one raster tile of a render pass: records quads and their reads, and marks the lanes a
// later opaque quad over the same pixel kills within `kill_window` quads of the same domain (FPK's
// queue; unbounded for order-independent HSR; 0 for none).
class QuadStreamSink final : public TexelSink {
 public:
  QuadStreamSink() { wants_buffer_writes = true; }
  QuadStreamSink(const QuadStreamSink&) = delete;  // buffers_ may point at its own list
  QuadStreamSink& operator=(const QuadStreamSink&) = delete;
  void begin(const CostGrid& grid, uint32_t x0, uint32_t y0, int line_shift, uint32_t kill_window);
  void on_quad(const QuadEvent& e, const Counters& tile_so_far) override;
  void on_texels(const uint64_t* addresses, uint32_t count, uint32_t texel_bytes) override;
  // The tile's subpass ended (its final counters): quads of the next subpass never hide these.
  void end_subpass(const Counters& c);
  // Shader buffer reads (fast and detailed fidelities): each quad's distinct buffer lines (texture line
  // size) beside its texture lines, so the kills that remove a quad remove its reads. In the sink's own
  // list, or in one a BufferLineShare hands to every model's sink of this raster tile.
  void on_buffer_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes) override;
  // After begin: this pass's buffer lines are `shared` (null: the sink's own). With `collect` (or without
  // a shared list) this sink fills them and asks for buffer reads; else another sink of the same quads
  // fills them and this one only reads them at the pass end.
  void use_buffer_lines(QuadBufferLines* shared, bool collect);
  const QuadBufferLines& buffer_lines() const { return *buffers_; }
  // Shader buffer writes (both fidelities): the tile's written lines, every model's sink its own.
  void on_buffer_writes(const uint64_t* addresses, uint32_t count, uint32_t bytes) override { buffer_writes.add(addresses, count, bytes); }
  BufferWriteLines buffer_writes;

  struct Domain {
    uint64_t key = 0;
    uint32_t quads = 0;
  };
  std::vector<Domain> domains;
  std::vector<QuadRec> quads;
  // Texture line numbers: the first `narrow_count` of `lines`, 32 bits each while every line fits
  // (addresses below 2^32 lines: 256 GiB at 64-byte lines), else all of this pass's lines in
  // `wide_lines`. Half the bytes of 64-bit lines, and `lines` keeps its size (not only its capacity)
  // across passes, so a pass appends without a capacity check per line.
  std::vector<uint32_t, BigAllocatorNoInit<uint32_t>> lines;  // grown without zeroing: written before read
  size_t narrow_count = 0;
  std::vector<uint64_t> wide_lines;
  bool wide = false;
  uint64_t line(size_t i) const { return wide ? wide_lines[i] : lines[i]; }
  size_t line_count() const { return wide ? wide_lines.size() : narrow_count; }
  std::vector<int32_t> last_quad; // per pixel of the raster tile: the latest quad that shaded it
  uint32_t x0 = 0, y0 = 0;
  static constexpr uint32_t kSide = 64;  // Device::kTilePx (checked in fragments.cpp)

 private:
  void close_quad(const Counters& c);
  const CostGrid* grid_ = nullptr;
  int shift_ = 6;
  uint32_t window_ = 0;
  uint32_t epoch_ = 0;
  int32_t cur_ = -1;
  uint64_t last_line_ = ~0ull;
  uint64_t snap_lights_ = 0, snap_blend_ = 0, snap_buffer_ = 0;
  uint64_t last_key_ = ~0ull;
  uint32_t last_domain_ = 0;
  uint32_t col_tile_[kSide / 2] = {}, col_block_[kSide / 2] = {};  // per quad column of the raster tile
  uint32_t row_tile_[kSide / 2] = {}, row_block_[kSide / 2] = {};  // per quad row (row_tile_: times tiles_x)
  QuadBufferLines own_buffers_;
  QuadBufferLines* buffers_ = &own_buffers_;
};

// Hidden-surface removal, one rule per hsr.mode (zs.hiz for "none"): which quads a later one kills and
// whether block depth bounds (LRZ) or Hi-Z reject fragments.
struct HsrRule {
  std::string mode = "none";
  uint32_t kill_window = 0;       // quads; ~0u = any distance within the subpass
  bool lrz = false;
  uint32_t lrz_block_px = 8;
  bool hiz = false;
  uint32_t hiz_block_px = 8;
  bool early_z = true;            // zs.early_z: false shades every rasterized fragment before the test
};
HsrRule make_hsr_rule(const ArchConfig& cfg);

// Per cost tile: functional counts from the per-pixel planes and the quads, with the model's kills.
struct FragTile {
  uint64_t rasterized = 0, depth_passed = 0, shaded = 0, covered = 0;
  uint64_t modelled_shaded = 0;   // shaded minus the lanes HSR/FPK/LRZ killed (plus late-Z-only shading)
  uint64_t quads = 0;             // quads that still ran (not killed whole)
  uint64_t helpers = 0;           // their lanes without coverage
  uint64_t texels = 0, lights = 0, blend_ops = 0, buffer_bytes = 0;  // of the quads that ran
  uint64_t late_shaded = 0;       // zs.early_z off: depth-failed fragments shaded anyway
  uint64_t functional_buffer_bytes = 0;  // buffer reads of all its quads, killed ones included
  // Shader buffer reads by line (texture-line size), when every buffer byte of the pass's quads came with
  // an address (else all 0; fast fidelity only): the addressed bytes (= functional_buffer_bytes then), the
  // per-quad distinct lines of the quads that ran (first-level accesses), the tile's distinct lines, the
  // fast rule's first-level misses, and how many of its distinct lines no earlier cost tile read (their
  // sum over tiles: the pass's distinct lines).
  uint64_t buffer_addressed_bytes = 0, buffer_lines = 0, buffer_distinct_lines = 0, buffer_l1_misses = 0,
           buffer_new_lines = 0;
  Kills kills;
  // Render-target lines the tile's fragments touch (docs/arch-models.md, "Render targets"): per block
  // shape k (2^k pixels, 2^ceil(k/2) wide and 2^floor(k/2) high: what one ROP line holds at 2^k pixels
  // per line), how many blocks of the screen's grid of that shape have a pixel a fragment touched, each
  // block counted in the cost tile of its first pixel. [0] colour: a shaded fragment; [1] depth: a
  // rasterized fragment, or, inside a fully covered Hi-Z block (Hi-Z on), one that passed the depth test.
  static constexpr int kBlockShapes = 11;  // up to 1024 pixels: a 1024-byte line of 1-byte pixels
  uint64_t touched_blocks[2][kBlockShapes] = {};
};

struct FragmentResult {
  std::vector<FragTile> tiles;           // grid.tiles(), row-major
  std::vector<TextureMisses> domains;    // in (tile, block row, block column) order
  std::vector<uint32_t> domain_tiles;    // the cost tile of each domain
  // With TextureCacheShape::detailed_tiles: each domain of a sampled tile through the detailed cache as
  // well (empty for the other domains).
  std::vector<TextureMisses> detailed_domains;
  // Fast fidelity, addressed buffer reads: LRU stack distances (lines) of the re-references in the stream
  // of each cost tile's distinct lines, tiles in order; sorted ascending (add_buffer_lines).
  std::vector<uint32_t> buffer_reuse_lines;
  // And the first level's conflict misses (beyond each tile's distinct lines): per stack distance in
  // its tile's stream (ascending), their expected count in units of 1 / kMissUnit.
  static constexpr double kMissUnit = 65536.0;
  std::vector<std::pair<uint32_t, uint64_t>> buffer_conflict_misses;
};

struct TextureCacheShape {
  bool detailed = false;
  uint64_t bytes = 32768;
  uint32_t line_bytes = 64, ways = 4;
  // Sampled fidelity: per cost tile, 1 = its domains also run through the detailed cache.
  const std::vector<uint8_t>* detailed_tiles = nullptr;
};

// Fast fidelity, a compute pass whose every buffer byte came with an address: each workgroup chunk's
// lines (read order, a line equal to the previous one left out) through the rule a cost tile's lines
// follow (a cold first level: the chunk's distinct lines while no set holds more than its ways, else by
// the set-conflict term of each access's stack distance). What the buffers' L2 share then sees: the
// first-level misses, the distinct lines no earlier chunk read, the stack distances (lines) of the
// re-references in the stream of each chunk's distinct lines (chunks in order; ascending), and the
// conflict misses by distance in units of 1 / FragmentResult::kMissUnit.
struct ComputeBufferLines {
  uint64_t l1_misses = 0, new_lines = 0;
  std::vector<uint32_t> reuse_lines;
  std::vector<std::pair<uint32_t, uint64_t>> conflict_misses;
};
ComputeBufferLines compute_buffer_lines(const std::vector<const std::vector<uint64_t>*>& units, const TextureCacheShape& tex);

// Kills, counts per cost tile and each domain's texture-cache misses (reads of killed quads removed).
FragmentResult resolve_fragments(const CostGrid& grid, const PixelCounts* px, const std::vector<QuadStreamSink*>& sinks,
                                 const HsrRule& rule, const TextureCacheShape& tex);

// A pass with several subpasses: the counts of the quads of some subpasses only (`epochs[e]` != 0 for the
// sinks' epochs wanted), so that an attachment is touched only by the fragments of the subpasses that
// write it. The per-pixel planes come from those quads (a covered lane is a rasterized fragment, a live
// lane one that passed early depth and was shaded), the per-tile counts from the planes as in
// resolve_fragments. Call after resolve_fragments (which marks the LRZ kills on the quads).
struct SubsetFragments {
  PixelCounts pixels;
  std::vector<FragTile> tiles;
};
SubsetFragments resolve_epoch_fragments(const CostGrid& grid, const std::vector<QuadStreamSink*>& sinks, const HsrRule& rule,
                                       const std::vector<uint8_t>& epochs);

}  // namespace tessera::arch
