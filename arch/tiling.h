// Tile (bin) sizes of tile-based GPUs from their drivers' rules, as functions of a render pass's
// attachments: Panfrost (Mali), Asahi (Apple AGX) and turnip (Adreno), plus turnip's pipe layout and its
// sysmem-versus-GMEM choice. Sources: ../shared/reference/architectures.md (Mesa pan_desc.c,
// agx_tilebuffer.c, tu_pass.cc / tu_util.cc / tu_autotune.cc).
#pragma once
#include <cstdint>
#include <vector>

#include "sim/format.h"

namespace tessera {

struct TileAttachment {
  Format format = Format::RGBA8;
  uint32_t samples = 1;
  // For turnip's autotune: what the render pass does with the attachment.
  bool load = false, store = true, clear = false, resolve = false;
};

struct TileSize {
  uint32_t width_px = 0, height_px = 0;
  uint32_t bytes_per_pixel = 0;  // the rule's own measure of what one pixel needs on chip
  uint32_t spilled = 0;          // attachments that did not fit on chip (Asahi spills them to memory)
};

// Panfrost: colour bytes per pixel = sum over colour attachments of tile-buffer bytes x samples (blendable
// 8-bit UNORM and RGB10A2 formats take 4 bytes, others their size rounded up to a power of two; no colour
// attachment counts as RGBA8); tile pixels = tib_bytes >> ceil(log2(bytes)), also limited by the depth
// buffer budget (4 bytes x samples against zs_budget_bytes) when there is depth, doubled once if under
// 16 px (no pipelining), at most max_tile_px. Shape: square, or twice as wide as high.
TileSize panfrost_tile_size(const std::vector<TileAttachment>& colours, bool has_depth, uint32_t depth_samples,
                            uint32_t tib_bytes, uint32_t zs_budget_bytes, uint32_t max_tile_px);

// Asahi: colour attachments are packed per sample with natural alignment into at most 64 bytes; one that
// would exceed 64 bytes, or make a 16x16 tile exceed the budget, is spilled. The sample size is rounded up
// to 8 bytes; the tile is the largest of 32x32, 32x16, 16x16 with bytes x samples x pixels <= budget.
TileSize asahi_tile_size(const std::vector<TileAttachment>& colours, uint32_t max_bytes_per_tile);

struct GmemConfig {
  uint32_t gmem_bytes = 0;
  uint32_t ccu_count = 2;
  double ccu_reserved_fraction = 0.125;
  uint32_t align_w_px = 96, align_h_px = 32;
  uint32_t max_w_px = 1024, max_h_px = 1008;
  uint32_t vsc_pipes = 32;
};

struct TurnipBins {
  uint64_t gmem_pixels = 0;      // pixels of every attachment that fit in GMEM at once (0: none fit)
  uint32_t tile_w_px = 0, tile_h_px = 0;
  uint32_t tiles_x = 0, tiles_y = 0;
  uint32_t pipe_w = 1, pipe_h = 1;   // tiles per visibility-stream pipe
  uint32_t pipes_x = 0, pipes_y = 0;
  bool binning = false;              // a binning pass runs (more than 2 tiles)
  bool hw_binning = false;           // and hardware binning is possible (at most 32 tiles per pipe)
  uint32_t tiles() const { return tiles_x * tiles_y; }
};

// Usable GMEM: gmem - ccu_count x 64 KiB x reserved fraction.
uint64_t turnip_usable_gmem(const GmemConfig& g);
// Step 1 (pixels that fit), 2 (tile shape: fewest tiles, then most square), 3 (pipes, binning).
TurnipBins turnip_bins(const std::vector<TileAttachment>& attachments, uint32_t width_px, uint32_t height_px,
                       uint32_t layers, const GmemConfig& g);

// turnip's autotune inequality: sysmem cost = sysmem_bpp x px + draw_bw; GMEM cost = 1.1 gmem_bpp x px +
// 0.1 draw_bw (bpp as in tu_autotune.cc). Without history: GMEM if MSAA or more than 5 draws. Returns true
// for sysmem (direct) rendering.
bool turnip_prefers_sysmem(const std::vector<TileAttachment>& attachments, uint64_t pixels, double draw_bytes,
                           bool has_history, uint32_t draw_count);

}  // namespace tessera
