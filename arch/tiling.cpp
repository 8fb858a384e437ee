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

// Bytes a format takes in Mali's tile buffer (pan_desc.c pan_bytes_per_pixel_tib): the blendable formats
// of pan_format.c (8-bit UNORM/sRGB, RGB10A2) are stored in 32 bits, raw ones at their size rounded up to a
// power of two.
uint32_t panfrost_tib_bytes(Format f) {
  switch (f) {
    case Format::R8: case Format::RG8: case Format::RGBA8: case Format::RGBA8_SRGB: case Format::RGB10A2:
    case Format::BGRA8: case Format::BGRA8_SRGB:
      return 4;
    default:
      return std::bit_ceil(uint32_t(format_info(f).bytes));
  }
}

// Size of a turnip attachment per pixel in GMEM (cpp = bytes x samples). D24S8 and D32F are single
// planes here; Tessera has no separate-stencil D32S8 format.
uint32_t turnip_cpp(const TileAttachment& a) { return uint32_t(format_info(a.format).bytes) * a.samples; }

}  // namespace

TileSize panfrost_tile_size(const std::vector<TileAttachment>& colours, uint32_t tile_buffer_bytes, uint32_t max_tile_px) {
  TESSERA_CHECK(std::has_single_bit(tile_buffer_bytes) && tile_buffer_bytes >= 2048,
                "Panfrost tile buffer is a power of two >= 2 KiB");
  TESSERA_CHECK(max_tile_px >= 16, "Panfrost tiles hold at least 4x4 px");
  const uint32_t budget = tile_buffer_bytes / 2;  // half, so that the next tile can be in flight
  uint32_t bpp = 0;
  for (const TileAttachment& a : colours) bpp += panfrost_tib_bytes(a.format) * a.samples;
  // The hardware needs a render target: a pass without one budgets a dummy RGBA8 (pan_cbuf_bytes_per_pixel).
  if (colours.empty()) bpp = 4;
  uint32_t px = budget >> ceil_log2(bpp);
  if (px < 16) px *= 2;  // too much tile memory: give up pipelining for the other half of the buffer
  px = std::min(px, std::bit_floor(max_tile_px));
  TileSize t;
  t.bytes_per_pixel = bpp;
  const uint32_t log2 = uint32_t(std::bit_width(px) - 1);
  t.height_px = 1u << (log2 / 2);
  t.width_px = px / t.height_px;
  return t;
}

namespace {

// Asahi's tile-buffer storage of a format: the unit it is stored in (its alignment) and its bytes.
struct AgxStorage {
  uint32_t align, bytes;
};
AgxStorage agx_storage(Format f) {
  const uint32_t channels = format_info(f).channels;
  switch (f) {
    case Format::R8: case Format::RG8: case Format::RGBA8: case Format::BGRA8: return {1, channels};  // U8NORM = R8_UNORM units
    case Format::R16F: case Format::RG16F: case Format::RGBA16F: return {2, 2 * channels};  // F16 = R16_FLOAT
    case Format::R32F: case Format::RG32F: case Format::RGBA32F: return {4, 4 * channels};  // I32 = R32_UINT
    default: return {uint32_t(format_info(f).bytes), uint32_t(format_info(f).bytes)};  // SRGBA8, RGB10A2, RG11B10F
  }
}

}  // namespace

TileSize asahi_tile_size(const std::vector<TileAttachment>& colours, uint32_t max_bytes_per_tile, uint32_t max_w_px,
                         uint32_t max_h_px) {
  constexpr uint32_t kMaxBytesPerSample = 64, kMinTilePx = 16 * 16;
  TileSize t;
  uint32_t samples = 1;
  for (const TileAttachment& a : colours) samples = std::max(samples, a.samples);  // the pass's sample count
  uint32_t offset = 0;
  for (const TileAttachment& a : colours) {
    const AgxStorage st = agx_storage(a.format);
    const uint32_t at = align_up(offset, st.align);
    const uint32_t end = at + st.bytes;
    // The fit check uses the end rounded up to 8 bytes, as the Mesa 25-series text does (an older text
    // checked the unrounded end and could reach agx_select_tile_size's unreachable). Later Mesa also
    // sorts the targets by descending alignment first; Tessera keeps the 25-series order
    // (docs/arch-models.md; the comment in tiling.h predates this re-reading).
    if (end <= kMaxBytesPerSample && align_up(end, 8) * kMinTilePx * samples <= max_bytes_per_tile) offset = end;
    else ++t.spilled;
  }
  if (samples > 1) offset = std::max(offset, 1u);  // multisampling needs a nonempty allocation
  const uint32_t sample_bytes = align_up(offset, 8);
  t.bytes_per_pixel = sample_bytes * samples;
  const uint32_t sizes[3][2] = {{32, 32}, {32, 16}, {16, 16}};
  for (const auto& s : sizes) {
    if (s[0] > max_w_px || s[1] > max_h_px) continue;
    if (t.bytes_per_pixel * s[0] * s[1] <= max_bytes_per_tile) {
      t.width_px = s[0];
      t.height_px = s[1];
      return t;
    }
  }
  throw InputError("tile.buffer_bytes = " + std::to_string(max_bytes_per_tile) + " holds no Asahi tile of " +
                   std::to_string(t.bytes_per_pixel) + " bytes per pixel within tile.width_px x tile.height_px = " +
                   std::to_string(max_w_px) + "x" + std::to_string(max_h_px));
}

const char* to_string(TurnipLayout l) { return l == TurnipLayout::Full ? "full" : "avoid_ccu"; }

uint64_t turnip_gmem_bytes(const GmemConfig& g, TurnipLayout layout) {
  const double full = double(g.gmem_bytes) - double(g.ccu_count) * double(g.vpc_attr_buf_bytes);
  const double bytes = layout == TurnipLayout::Full ? full : full - double(g.ccu_count) * 65536.0 * g.ccu_reserved_fraction;
  return bytes > 0 ? uint64_t(bytes) : 0;
}

bool turnip_blit_can_resolve(Format f) {
  const FormatInfo& fi = format_info(f);
  if (fi.is_srgb || fi.is_float) return false;  // sRGB; channels wider than 10 bits (all float formats)
  switch (f) {
    case Format::RG8: case Format::D24S8: return false;  // the blit event cannot resolve these when tiled
    case Format::D32F: return false;                      // 32-bit channel
    default: return true;
  }
}

TurnipLayout turnip_choose_layout(const std::vector<TileAttachment>& atts) {
  for (const TileAttachment& a : atts)
    if ((a.resolve && !turnip_blit_can_resolve(a.format)) || (a.store && a.format == Format::S8)) return TurnipLayout::AvoidCcu;
  return TurnipLayout::Full;
}

TurnipBins turnip_bins(const std::vector<TileAttachment>& atts, uint32_t W, uint32_t H, uint32_t layers, const GmemConfig& g,
                       TurnipLayout layout) {
  TurnipBins b;
  b.layout = layout;
  // Step 1: GMEM is cut into blocks of 8 x align_w x align_h bytes, shared out in proportion to each
  // attachment's cpp (aligned to cpp/8 blocks); the pixels that fit are the smallest share's. A 1-byte
  // attachment needs a tile width that is a multiple of 64 px (texture pitch): the width alignment doubles
  // and the block alignment halves, so the block size stays the same.
  uint32_t align_w = g.align_w_px, block_align_shift = 3;
  uint64_t cpp_total = 0;
  for (const TileAttachment& a : atts) {
    cpp_total += turnip_cpp(a);
    if (turnip_cpp(a) == 1 && align_w % 64 != 0) {
      align_w *= 2;
      block_align_shift -= 1;
    }
  }
  const uint64_t block_bytes = (1ull << block_align_shift) * align_w * g.align_h_px;
  uint64_t blocks = turnip_gmem_bytes(g, layout) / block_bytes;
  uint64_t pixels = ~0ull;
  bool all_fit = true;
  for (const TileAttachment& a : atts) {
    const uint64_t cpp = turnip_cpp(a);
    const uint64_t align = std::max<uint64_t>(1, cpp >> block_align_shift);
    const uint64_t share = std::max<uint64_t>((blocks * cpp / cpp_total) & ~(align - 1), align);
    if (share > blocks) {
      all_fit = false;
      break;
    }
    blocks -= share;
    cpp_total -= cpp;
    pixels = std::min(pixels, share * block_bytes / cpp);
  }
  if (atts.empty()) pixels = 1024 * 1024;  // nothing in GMEM: tu_pass.cc's placeholder so tiling still works
  if (!all_fit || pixels == 0) return b;  // GMEM impossible: the pass renders to sysmem
  b.gmem_pixels = pixels;

  // Step 2 (tu_util.cc tu_tiling_config_update_tile_layout): for each tile width, the tallest aligned height
  // that fits, then the rows rebalanced; fewest tiles, on a tie the smallest |width - height|.
  // With more than one layer the layer stride (align_h x align_w x the smallest cpp) must be a multiple of
  // 4 KiB (RB_RESOLVE_GMEM_BUFFER_BASE ignores the low 12 bits): the height alignment doubles until it is.
  uint32_t align_h = g.align_h_px;
  if (layers > 1 && !atts.empty()) {
    uint64_t min_cpp = ~0ull;
    for (const TileAttachment& a : atts) min_cpp = std::min<uint64_t>(min_cpp, turnip_cpp(a));
    const uint64_t stride = uint64_t(align_h) * align_w * min_cpp;
    if (stride % 4096 != 0) align_h <<= 12 - std::countr_zero(stride);
  }
  bool found = false;
  const uint32_t last_w = std::min(g.max_w_px, align_up(W, align_w));
  const uint32_t max_h = std::min(g.max_h_px, align_up(H, align_h));
  for (uint32_t w = align_w; w <= last_w; w += align_w) {
    const uint64_t h64 = pixels / (uint64_t(w) * std::max(1u, layers));
    uint32_t h = uint32_t(std::min<uint64_t>(h64, max_h));
    h = h / align_h * align_h;
    if (h == 0) continue;
    const uint32_t tx = div_up(W, w);
    const uint32_t ty = div_up(H, h);
    h = align_up(div_up(H, ty), align_h);
    const uint64_t count = uint64_t(tx) * ty;
    const auto skew = [](uint32_t a, uint32_t c) { return a > c ? a - c : c - a; };
    if (!found || count < b.tiles() || (count == b.tiles() && skew(w, h) < skew(b.tile_w_px, b.tile_h_px))) {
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
  b.hw_binning = b.pipe_w * b.pipe_h <= 32;
  b.binning = b.hw_binning && b.tiles() > 2;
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
