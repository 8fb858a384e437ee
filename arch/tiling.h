// Tile (bin) sizes of tile-based GPUs from their drivers' rules, as functions of a render pass's
// attachments: Panfrost (Mali), Asahi (Apple AGX) and turnip (Adreno), plus turnip's two GMEM layouts, its
// pipe layout and its sysmem-versus-GMEM choice. Sources, Mesa 25.0 unless noted (facts, no code):
// src/panfrost/lib/pan_props.c, pan_desc.c, pan_format.c; src/asahi/lib/agx_tilebuffer.c, agx_formats.c,
// agx_internal_formats.h; src/freedreno/vulkan/tu_device.cc, tu_pass.cc, tu_util.cc, tu_clear_blit.cc,
// tu_autotune.cc; src/freedreno/common/freedreno_devices.py / a7xx_gpu.py. docs/arch-models.md ("Tile sizes
// against the drivers") has the table of checked cases.
#pragma once
#include <cstdint>
#include <vector>

#include "sim/format.h"

namespace tessera {

struct TileAttachment {
  Format format = Format::RGBA8;
  uint32_t samples = 1;
  // What the render pass does with it (turnip's autotune and layout choice).
  bool load = false, store = true, clear = false, resolve = false;
};

struct TileSize {
  uint32_t width_px = 0, height_px = 0;
  uint32_t bytes_per_pixel = 0;  // the rule's own measure of what one pixel needs on chip
  uint32_t spilled = 0;          // attachments that did not fit on chip (Asahi spills them to memory)
};

// Panfrost. The budget per tile is half the tile buffer so that tiles pipeline
// (pan_props.c panfrost_query_optimal_tib_size: tilebuffer_size / 2; 32 KiB on G610-class Valhall gives
// 16 KiB). Colour bytes per pixel = sum over colour attachments of tile-buffer bytes x samples (pan_desc.c
// pan_bytes_per_pixel_tib: the blendable 8-bit UNORM/sRGB and RGB10A2 formats take 4 bytes, the others
// their size rounded up to a power of two; pan_format.c lists the blendable ones). Depth has its own
// buffer and does not enter the rule. Tile pixels = budget >> ceil(log2(bytes)) (no colour: the budget),
// at most max_tile_px (rounded down to a power of two; v10: 32x32 = 1024, pan_props.h
// panfrost_max_effective_tile_size). Under 16 px the budget is doubled (pipelining given up; later Mesa
// does this, 25.0 asserts instead). Shape: square, or twice as wide as high.
TileSize panfrost_tile_size(const std::vector<TileAttachment>& colours, uint32_t tile_buffer_bytes, uint32_t max_tile_px);

// Asahi (agx_tilebuffer.c agx_build_tilebuffer_layout): colour attachments are packed per sample in their
// tile-buffer (internal) format with its natural alignment (agx_formats.c: 8-bit UNORM as R8 units, sRGB8,
// RGB10A2 and RG11B10F as 4-byte words, half formats as R16 units, 32-bit formats as R32 units); one that
// would pass 64 bytes per sample, or make a 16x16 tile of the pass's sample count exceed the budget, is
// spilled (Tessera counts the 8-byte round-up in that check; the driver does not and would reach its
// unreachable() for 25..31 B per sample at 4x). The sample size is rounded up to 8 bytes; the tile is the first of 32x32, 32x16, 16x16 with
// bytes x samples x pixels <= max_bytes_per_tile (32767 on G13) that also fits max_w_px x max_h_px.
TileSize asahi_tile_size(const std::vector<TileAttachment>& colours, uint32_t max_bytes_per_tile, uint32_t max_w_px = 32,
                         uint32_t max_h_px = 32);

struct GmemConfig {
  uint32_t gmem_bytes = 0;
  uint32_t ccu_count = 6;               // A740: num_ccu = 6
  double ccu_reserved_fraction = 0.125; // a7xx: gmem_ccu_color_cache_fraction = EIGHTH of 64 KiB per CCU
  uint32_t vpc_attr_buf_bytes = 0;      // per CCU, a7xx gen3 only (gmem_vpc_attr_buf_size)
  uint32_t align_w_px = 96, align_h_px = 32;
  uint32_t max_w_px = 1728, max_h_px = 1728;
  uint32_t vsc_pipes = 32;
};

// turnip's two GMEM layouts (tu_pass.cc tu_render_pass_gmem_config): FULL may use all usable GMEM;
// AVOID_CCU stops below the CCU colour cache, for passes whose resolve or store cannot use the blit event.
enum class TurnipLayout : uint8_t { Full, AvoidCcu };
const char* to_string(TurnipLayout l);

struct TurnipBins {
  TurnipLayout layout = TurnipLayout::Full;
  uint64_t gmem_pixels = 0;      // pixels of every attachment that fit in GMEM at once (0: none fit)
  uint32_t tile_w_px = 0, tile_h_px = 0;
  uint32_t tiles_x = 0, tiles_y = 0;
  uint32_t pipe_w = 1, pipe_h = 1;   // tiles per visibility-stream pipe
  uint32_t pipes_x = 0, pipes_y = 0;
  bool binning = false;              // a binning pass runs (more than 2 tiles)
  bool hw_binning = false;           // and hardware binning is possible (at most 32 tiles per pipe)
  uint32_t tiles() const { return tiles_x * tiles_y; }
};

// GMEM a layout may use (tu_device.cc): FULL = usable_gmem_size_gmem = gmem - ccu_count x VPC attribute
// buffer (= gmem on A740); AVOID_CCU = ccu_offset_gmem = that - ccu_count x 64 KiB x reserved fraction.
uint64_t turnip_gmem_bytes(const GmemConfig& g, TurnipLayout layout);
// tu_clear_blit.cc blit_can_resolve: the resolve blit event averages only narrow UNORM channels: not sRGB,
// SNORM, channels wider than 10 bits (every float format), RG8 or D24S8.
bool turnip_blit_can_resolve(Format f);
// tu_clear_blit.cc tu_choose_gmem_layout: AVOID_CCU when an attachment is resolved and the blit event cannot
// resolve its format (Tessera's render area is always the whole, aligned framebuffer, so the unaligned-store
// case never arises); FULL otherwise.
TurnipLayout turnip_choose_layout(const std::vector<TileAttachment>& attachments);
// Step 1 (pixels that fit the layout's GMEM), 2 (tile shape: fewest tiles, then the smallest |w - h|),
// 3 (pipes, binning).
TurnipBins turnip_bins(const std::vector<TileAttachment>& attachments, uint32_t width_px, uint32_t height_px,
                       uint32_t layers, const GmemConfig& g, TurnipLayout layout);

// turnip's autotune inequality: sysmem cost = sysmem_bpp x px + draw_bw; GMEM cost = 1.1 gmem_bpp x px +
// 0.1 draw_bw (bpp as in tu_autotune.cc). Without history: GMEM if MSAA or more than 5 draws. Returns true
// for sysmem (direct) rendering.
bool turnip_prefers_sysmem(const std::vector<TileAttachment>& attachments, uint64_t pixels, double draw_bytes,
                           bool has_history, uint32_t draw_count);

}  // namespace tessera
