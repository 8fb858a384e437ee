#include "tiling.h"

#include <algorithm>
#include <bit>
#include <cmath>

#include "sim/common.h"

namespace tessera {

namespace {

uint32_t ceil_log2(uint32_t v) { return v <= 1 ? 0 : uint32_t(std::bit_width(v - 1)); }
uint32_t align_up(uint32_t v, uint32_t a) { return (v + a - 1) / a * a; }
uint32_t div_up(uint32_t a, uint32_t b) { return (a + b - 1) / b; }

// Bytes a format takes in Mali's tile buffer: blendable formats are stored in 32 bits, raw ones at their
// size rounded up to a power of two.
uint32_t panfrost_tib_bytes(Format f) {
  switch (f) {
    case Format::R8: case Format::RG8: case Format::RGBA8: case Format::RGBA8_SRGB: case Format::RGB10A2:
      return 4;
    default:
      return std::bit_ceil(uint32_t(format_info(f).bytes));
  }
}

// Size of a turnip attachment per pixel in GMEM (cpp = bytes x samples). D24S8 and D32F are single
// planes here; Tessera has no separate-stencil D32S8 format.
uint32_t turnip_cpp(const TileAttachment& a) { return uint32_t(format_info(a.format).bytes) * a.samples; }

}  // namespace

TileSize panfrost_tile_size(const std::vector<TileAttachment>& colours, bool has_depth, uint32_t depth_samples,
                            uint32_t tib_bytes, uint32_t zs_budget_bytes, uint32_t max_tile_px) {
  TESSERA_CHECK(std::has_single_bit(tib_bytes) && tib_bytes >= 1024, "Panfrost tile buffer is a power of two >= 1 KiB");
  uint32_t bpp = 0;
  for (const TileAttachment& a : colours) bpp += panfrost_tib_bytes(a.format) * a.samples;
  if (colours.empty()) bpp = 4 * std::max(1u, depth_samples);  // the hardware needs one render target
  uint32_t px = tib_bytes >> ceil_log2(bpp);
  if (has_depth) {
    TESSERA_CHECK(std::has_single_bit(zs_budget_bytes) && zs_budget_bytes >= 1024, "Panfrost depth budget");
    px = std::min(px, zs_budget_bytes >> ceil_log2(4 * std::max(1u, depth_samples)));
  }
  if (px < 16) px *= 2;  // too much tile memory: give up pipelining for the other half of the budget
  px = std::min(px, max_tile_px);
  TileSize t;
  t.bytes_per_pixel = bpp;
  const uint32_t log2 = uint32_t(std::bit_width(px) - 1);
  t.height_px = 1u << (log2 / 2);
  t.width_px = px / t.height_px;
  return t;
}

TileSize asahi_tile_size(const std::vector<TileAttachment>& colours, uint32_t max_bytes_per_tile) {
  constexpr uint32_t kMaxBytesPerSample = 64, kMinTilePx = 16 * 16;
  TileSize t;
  uint32_t offset = 0, samples = 1;
  for (const TileAttachment& a : colours) {
    samples = std::max(samples, a.samples);
    const uint32_t size = format_info(a.format).bytes;  // natural alignment = size
    const uint32_t at = align_up(offset, size);
    const uint32_t end = at + size;
    const bool fits = end <= kMaxBytesPerSample && align_up(end, 8) * kMinTilePx * a.samples <= max_bytes_per_tile;
    if (fits) offset = end;
    else ++t.spilled;
  }
  if (samples > 1) offset = std::max(offset, 1u);  // multisampling needs a nonempty allocation
  const uint32_t sample_bytes = align_up(offset, 8);
  t.bytes_per_pixel = sample_bytes * samples;
  const uint32_t sizes[3][2] = {{32, 32}, {32, 16}, {16, 16}};
  for (const auto& s : sizes) {
    if (t.bytes_per_pixel * s[0] * s[1] <= max_bytes_per_tile) {
      t.width_px = s[0];
      t.height_px = s[1];
      return t;
    }
  }
  throw InternalError("no Asahi tile size fits " + std::to_string(t.bytes_per_pixel) + " bytes per pixel");
}

uint64_t turnip_usable_gmem(const GmemConfig& g) {
  const double reserved = double(g.ccu_count) * 65536.0 * g.ccu_reserved_fraction;
  return g.gmem_bytes > reserved ? uint64_t(double(g.gmem_bytes) - reserved) : 0;
}

TurnipBins turnip_bins(const std::vector<TileAttachment>& atts, uint32_t W, uint32_t H, uint32_t layers,
                       const GmemConfig& g) {
  TurnipBins b;
  // Step 1: GMEM is cut into blocks of 8 x align_w x align_h bytes, shared out in proportion to each
  // attachment's cpp (aligned to cpp/8 blocks); the pixels that fit are the smallest share's.
  const uint64_t block_bytes = 8ull * g.align_w_px * g.align_h_px;
  uint64_t blocks = turnip_usable_gmem(g) / block_bytes;
  uint64_t cpp_total = 0;
  for (const TileAttachment& a : atts) cpp_total += turnip_cpp(a);
  uint64_t pixels = ~0ull;
  bool all_fit = true;
  for (const TileAttachment& a : atts) {
    const uint64_t cpp = turnip_cpp(a);
    const uint64_t align = std::max<uint64_t>(1, cpp >> 3);
    const uint64_t share = std::max<uint64_t>((blocks * cpp / cpp_total) & ~(align - 1), align);
    if (share > blocks) {
      all_fit = false;
      break;
    }
    blocks -= share;
    cpp_total -= cpp;
    pixels = std::min(pixels, share * block_bytes / cpp);
  }
  if (atts.empty()) pixels = turnip_usable_gmem(g);  // nothing in GMEM: the area alone bounds the tile
  if (!all_fit || pixels == 0) return b;  // GMEM impossible: the pass renders to sysmem
  b.gmem_pixels = pixels;

  // Step 2: for each tile width, the tallest aligned height that fits; fewest tiles, then most square.
  bool found = false;
  const uint32_t last_w = std::min(g.max_w_px, align_up(W, g.align_w_px));
  for (uint32_t w = g.align_w_px; w <= last_w; w += g.align_w_px) {
    uint64_t h64 = pixels / (uint64_t(w) * std::max(1u, layers));
    uint32_t h = uint32_t(std::min<uint64_t>(h64, g.max_h_px));
    h = h / g.align_h_px * g.align_h_px;
    if (h == 0) continue;
    const uint32_t tx = div_up(W, w);
    uint32_t ty = div_up(H, h);
    h = align_up(div_up(H, ty), g.align_h_px);  // rebalance the rows
    ty = div_up(H, h);
    const uint64_t count = uint64_t(tx) * ty;
    const auto squareness = [](uint32_t a, uint32_t c) { return double(std::max(a, c)) / double(std::min(a, c)); };
    if (!found || count < b.tiles() || (count == b.tiles() && squareness(w, h) < squareness(b.tile_w_px, b.tile_h_px))) {
      b.tile_w_px = w;
      b.tile_h_px = h;
      b.tiles_x = tx;
      b.tiles_y = ty;
      found = true;
    }
  }
  if (!found) {
    b.gmem_pixels = 0;
    return b;
  }

  // Step 3: grow pipe 0 (width and height in turn) until the pipes fit the visibility-stream count.
  b.pipes_x = b.tiles_x;
  b.pipes_y = b.tiles_y;
  while (b.pipes_x * b.pipes_y > g.vsc_pipes) {
    if (b.pipe_w < b.pipe_h) {
      ++b.pipe_w;
      b.pipes_x = div_up(b.tiles_x, b.pipe_w);
    } else {
      ++b.pipe_h;
      b.pipes_y = div_up(b.tiles_y, b.pipe_h);
    }
  }
  b.binning = b.tiles() > 2;
  b.hw_binning = b.binning && b.pipe_w * b.pipe_h <= 32;
  return b;
}

bool turnip_prefers_sysmem(const std::vector<TileAttachment>& atts, uint64_t pixels, double draw_bytes, bool has_history,
                           uint32_t draw_count) {
  bool msaa = false;
  double gmem_bpp = 0.0, sysmem_bpp = 0.0;
  for (const TileAttachment& a : atts) {
    const double cpp = double(turnip_cpp(a));
    msaa |= a.samples > 1;
    if (a.load) gmem_bpp += cpp;
    if (a.store) gmem_bpp += cpp;
    if (a.clear) sysmem_bpp += cpp;
    if (a.resolve) sysmem_bpp += cpp + cpp / double(a.samples);
  }
  if (!has_history) return !(msaa || draw_count > 5);
  const double sysmem_cost = sysmem_bpp * double(pixels) + draw_bytes;
  const double gmem_cost = 1.1 * gmem_bpp * double(pixels) + 0.1 * draw_bytes;
  return sysmem_cost <= gmem_cost;
}

}  // namespace tessera
