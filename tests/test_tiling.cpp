// Tile sizes by the Panfrost, Asahi and turnip rules, each checked against an independent implementation
// written here (searches over candidates rather than the drivers' formulas) over a table of attachment
// formats, sample counts and memory sizes, plus hand-computed cases.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>

#include "arch/config.h"
#include "arch/model_parts.h"
#include "arch/tiling.h"

using namespace tessera;
using namespace tessera::arch;

namespace {

const Format kColourFormats[] = {Format::R8, Format::RGBA8, Format::RGBA8_SRGB, Format::RGB10A2, Format::R11G11B10F,
                                 Format::RG16F, Format::RGBA16F, Format::R32F, Format::RGBA32F};

// Attachment sets: 1..4 colour targets drawn from the formats above, at one sample count.
std::vector<std::vector<TileAttachment>> colour_sets(uint32_t samples) {
  std::vector<std::vector<TileAttachment>> sets;
  const size_t n = std::size(kColourFormats);
  for (size_t a = 0; a < n; ++a) {
    sets.push_back({{kColourFormats[a], samples}});
    for (size_t b = 0; b < n; b += 2) {
      sets.push_back({{kColourFormats[a], samples}, {kColourFormats[b], samples}});
      for (size_t c = 1; c < n; c += 3)
        sets.push_back({{kColourFormats[a], samples}, {kColourFormats[b], samples}, {kColourFormats[c], samples},
                        {Format::RGBA8, samples}});
    }
  }
  return sets;
}

// Panfrost, from the driver's text rather than our implementation (Mesa src/panfrost/lib/pan_desc.c,
// pan_select_tile_size, and pan_props.c): "maximize (pixels per tile) such that it is a power of two and
// (bytes per pixel) (pixels per tile) <= (max bytes per tile)", the budget being half the tile buffer
// (panfrost_query_optimal_tib_size); bytes per pixel sum each target's tile-buffer bytes times its samples,
// 4 for the blendable formats with an internal format (8-bit UNORM/sRGB, RGB10A2 in pan_format.c) and the
// block size rounded up to a power of two for raw ones; no target counts as a dummy RGBA8 (4 B x samples);
// outside v6 a tile under 4x4 gives up pipelining and doubles; then the hardware limit. Searched over
// candidates with the real byte count, not computed with the shift the implementation uses.
uint32_t panfrost_reference_px(const std::vector<TileAttachment>& cs, uint32_t tib, uint32_t max_px) {
  uint64_t bpp = 0;
  for (const auto& a : cs) {
    const bool internal = a.format == Format::R8 || a.format == Format::RG8 || a.format == Format::RGBA8 ||
                          a.format == Format::RGBA8_SRGB || a.format == Format::RGB10A2;
    uint32_t raw = 1;
    while (raw < format_info(a.format).bytes) raw *= 2;
    bpp += uint64_t(internal ? 4 : raw) * a.samples;
  }
  if (cs.empty()) bpp = 4;  // the dummy RGBA8 target (single-sampled in these cases)
  uint32_t best = 0;
  for (uint32_t p = 1; p <= (1u << 20); p *= 2)
    if (bpp * p <= tib / 2) best = p;
  if (best < 4 * 4) best *= 2;
  uint32_t limit = 1;
  while (limit * 2 <= max_px) limit *= 2;  // pan_max_effective_tile_size is a power of two
  return std::min(best, limit);
}

// The tile's shape for a pixel count (pan_desc.c, the tile size's block: height 2^(log2(px) / 2), width
// 2^((log2(px) + 1) / 2), integer halves), i.e. square or twice as wide as high.
std::pair<uint32_t, uint32_t> panfrost_reference_shape(uint32_t px) {
  uint32_t log2 = 0;
  while ((2u << log2) <= px) ++log2;
  return {1u << ((log2 + 1) / 2), 1u << (log2 / 2)};
}

}  // namespace

TEST(Tiling, PanfrostMatchesAnIndependentSearch) {
  int cases = 0;
  for (uint32_t samples : {1u, 2u, 4u, 8u})
    for (const auto& set : colour_sets(samples))
      for (uint32_t tib : {8192u, 16384u, 32768u}) {
        TileSize t = panfrost_tile_size(set, tib, 1024);
        const uint32_t px = panfrost_reference_px(set, tib, 1024);
        ASSERT_EQ(t.width_px * t.height_px, px) << "tib " << tib << " samples " << samples << " targets " << set.size();
        const auto [w, h] = panfrost_reference_shape(px);
        ASSERT_EQ(t.width_px, w) << px;
        ASSERT_EQ(t.height_px, h) << px;
        ++cases;
      }
  EXPECT_GT(cases, 500);
  for (uint32_t tib : {2048u, 8192u, 32768u})
    for (uint32_t max_px : {256u, 576u, 1024u}) {
      const TileSize t = panfrost_tile_size({}, tib, max_px);
      EXPECT_EQ(t.width_px * t.height_px, panfrost_reference_px({}, tib, max_px)) << "no colour target, tib " << tib;
    }
  // By hand: Mali-G710-like, 32 KiB tib, so a 16 KiB budget, 32x32 at most.
  EXPECT_EQ(panfrost_tile_size({{Format::RGBA8, 1}}, 32768, 1024).width_px, 32u);
  TileSize gbuf = panfrost_tile_size({{Format::RGBA8, 1}, {Format::RGB10A2, 1}, {Format::RGBA8, 1}}, 32768, 1024);
  EXPECT_EQ(gbuf.bytes_per_pixel, 12u);
  EXPECT_EQ(gbuf.width_px * gbuf.height_px, 1024u) << "16384 >> ceil(log2 12) = 1024";
  TileSize wide = panfrost_tile_size({{Format::RGBA32F, 4}}, 32768, 1024);
  EXPECT_EQ(wide.bytes_per_pixel, 64u);
  EXPECT_EQ(wide.width_px, 16u);
  EXPECT_EQ(wide.height_px, 16u) << "16384 >> 6 = 256 px";
  TileSize old = panfrost_tile_size({{Format::RGBA16F, 4}}, 16384, 256);
  EXPECT_EQ(old.width_px * old.height_px, 256u) << "8192 >> 5 = 256";
  // No colour attachment (a depth-only pass): nothing to budget, the largest tile.
  EXPECT_EQ(panfrost_tile_size({}, 32768, 1024).width_px * panfrost_tile_size({}, 32768, 1024).height_px, 1024u);
  // The upper bound is a pixel count, rounded down to a power of two (24x24 allows 512 px: 32x16).
  TileSize capped = panfrost_tile_size({{Format::RGBA8, 1}}, 32768, 24 * 24);
  EXPECT_EQ(capped.width_px, 32u);
  EXPECT_EQ(capped.height_px, 16u);
}

namespace {

// Asahi, from the driver's text (Mesa src/asahi/lib/agx_tilebuffer.c agx_build_tilebuffer_layout and
// agx_select_tile_size, the Mesa 25-series text with spilling; read again for issue 17): render targets in
// order; each at an offset aligned to the block size of its physical (internal) format, taking that block
// size times the logical format's component count when the physical format has one component (else one
// block); "fits" when the new end is <= MAX_BYTES_PER_SAMPLE (64) and ALIGN_POT(end, 8) x MIN_TILE_SIZE_PX
// (16 x 16) x samples <= MAX_BYTES_PER_TILE (32767), otherwise spilled; with samples > 1 at least 1 byte;
// sample size = end aligned to 8; tile 32x32, else 32x16, else 16x16, the first whose sample size x samples x
// pixels <= 32767. Physical formats (agx_formats.c AGX_FMT's internal column, agx_internal_formats.h):
// 8-bit UNORM -> U8NORM = R8_UNORM (1 B, one component), sRGB8 -> SRGBA8 = R8G8B8A8_SRGB (4 B), RGB10A2 ->
// RGB10A2 (4 B), R11G11B10F -> RG11B10F (4 B), half floats -> F16 = R16_FLOAT (2 B, one component), 32-bit
// floats -> I32 = R32_UINT (4 B, one component). Later Mesa (the ail layout library) also sorts the targets
// by descending alignment before packing; Tessera follows the 25-series text (docs/arch-models.md).
// Storage per format: {alignment, bytes}.
std::pair<uint32_t, uint32_t> agx_unit(Format f) {
  switch (f) {
    case Format::R8: return {1, 1};
    case Format::RG8: return {1, 2};
    case Format::RGBA8: return {1, 4};
    case Format::RGBA8_SRGB: return {4, 4};
    case Format::RGB10A2: return {4, 4};
    case Format::R11G11B10F: return {4, 4};
    case Format::R16F: return {2, 2};
    case Format::RG16F: return {2, 4};
    case Format::RGBA16F: return {2, 8};
    case Format::R32F: return {4, 4};
    case Format::RG32F: return {4, 8};
    case Format::RGBA32F: return {4, 16};
    default: return {0, 0};
  }
}

}  // namespace

TEST(Tiling, AsahiMatchesAnIndependentPacking) {
  int cases = 0;
  for (uint32_t samples : {1u, 2u, 4u})
    for (const auto& set : colour_sets(samples)) {
      // Independently: pack with the storage unit's alignment, spilling what does not fit; then the largest tile.
      uint32_t used = 0, spilled = 0;
      for (const auto& a : set) {
        auto [al, sz] = agx_unit(a.format);
        ASSERT_GT(al, 0u);
        uint32_t at = (used % al) ? used + (al - used % al) : used;
        uint32_t end = at + sz;
        if (end <= 64 && (end + 7) / 8 * 8 * 256 * samples <= 32767) used = end;
        else ++spilled;
      }
      if (samples > 1 && used == 0) used = 1;
      const uint32_t per_px = (used + 7) / 8 * 8 * samples;
      uint32_t area = 0, w = 0, h = 0;
      for (auto [cw, ch] : {std::pair{32u, 32u}, {32u, 16u}, {16u, 16u}})
        if (per_px * cw * ch <= 32767 && cw * ch > area) {
          area = cw * ch;
          w = cw;
          h = ch;
        }
      TileSize t = asahi_tile_size(set, 32767);
      ASSERT_EQ(t.width_px, w);
      ASSERT_EQ(t.height_px, h);
      ASSERT_EQ(t.spilled, spilled);
      ++cases;
    }
  EXPECT_GT(cases, 300);
  // By hand (agx_tilebuffer.c): up to 24 bytes per sample keeps 32x32; 32 bytes needs 32x16.
  EXPECT_EQ(asahi_tile_size({{Format::RGBA8, 1}}, 32767).width_px, 32u);
  TileSize four_half = asahi_tile_size({{Format::RGBA16F, 1}, {Format::RGBA16F, 1}, {Format::RGBA16F, 1}, {Format::RGBA16F, 1}}, 32767);
  EXPECT_EQ(four_half.bytes_per_pixel, 32u);
  EXPECT_EQ(four_half.height_px, 16u);
  // RGBA8 is stored as four R8 units (alignment 1) and RGBA16F as R16 units (alignment 2): 12 + 8 = 20 B,
  // rounded up to 24.
  TileSize mixed = asahi_tile_size({{Format::RGBA8, 1}, {Format::RGBA8, 1}, {Format::RGBA8, 1}, {Format::RGBA16F, 1}}, 32767);
  EXPECT_EQ(mixed.bytes_per_pixel, 24u);
  EXPECT_EQ(mixed.height_px, 32u);
  // An R8 then an RGBA8_SRGB: the sRGB word is 4-byte aligned, so 1 + 3 padding + 4 = 8 B.
  EXPECT_EQ(asahi_tile_size({{Format::R8, 1}, {Format::RGBA8_SRGB, 1}}, 32767).bytes_per_pixel, 8u);
  // The upper bound filters the shapes: at most 16 px high leaves 32x16.
  TileSize low = asahi_tile_size({{Format::RGBA8, 1}}, 32767, 32, 16);
  EXPECT_EQ(low.width_px, 32u);
  EXPECT_EQ(low.height_px, 16u);
}

namespace {

// turnip, from the driver's text (Mesa src/freedreno/vulkan/tu_util.cc, tu_tiling_config_update_tile_layout,
// as of the Mesa 25 series; read again for issue 17, not taken from arch/tiling.cpp): "walk all [tile widths]
// finding which produces the lowest number of bins": widths tile_align_w, 2 tile_align_w, ... up to
// min(tile_max_w, W aligned up to tile_align_w); for each, height = gmem_pixels / (width x layers), at most
// min(tile_max_h, H aligned up to tile_align_h), rounded down to tile_align_h, skipped if 0; bins = ceil(W /
// width) x ceil(H / height); then "drop the height of the tile down to split tiles more evenly":
// height = align(ceil(H / rows), tile_align_h); keep the fewest bins, on a tie "the most square tiles"
// (strictly smaller |width - height|, the first width wins otherwise). With more than one layer the
// layer stride tile_align_h x tile_align_w x min_cpp must be a multiple of 4096 (RB_RESOLVE_GMEM_BUFFER_BASE
// ignores the low 12 bits): tile_align_h is shifted left by 12 - (trailing zeros of that stride).
// Written as a search over every multiple of the alignment below the limit, not with the rounding above.
struct RefBins {
  uint32_t w = 0, h = 0, tx = 0, ty = 0;
};
RefBins turnip_reference(uint64_t gmem_pixels, uint32_t W, uint32_t H, const GmemConfig& g, uint32_t layers = 1,
                         uint32_t min_cpp = 4) {
  uint32_t ah = g.align_h_px;
  if (layers > 1)
    while ((uint64_t(ah) * g.align_w_px * min_cpp) % 4096 != 0) ah *= 2;  // the smallest power-of-two multiple
  const uint32_t width_limit = std::min(g.max_w_px, (W + g.align_w_px - 1) / g.align_w_px * g.align_w_px);
  const uint32_t height_limit = std::min(g.max_h_px, (H + ah - 1) / ah * ah);
  RefBins best;
  uint64_t best_count = 0;
  uint32_t best_skew = 0;
  for (uint32_t w = g.align_w_px; w <= width_limit; w += g.align_w_px) {
    uint32_t h = 0;  // the tallest multiple of ah within the limit whose w x h x layers fits
    for (uint32_t c = ah; c <= height_limit; c += ah)
      if (uint64_t(w) * c * layers <= gmem_pixels) h = c;
    if (!h) continue;
    const uint32_t tx = (W + w - 1) / w, ty = (H + h - 1) / h;
    uint32_t even = ah;  // the smallest multiple of ah with ty rows covering H
    while (uint64_t(even) * ty < H) even += ah;
    const uint64_t count = uint64_t(tx) * ty;
    const uint32_t skew = w > even ? w - even : even - w;
    if (!best.w || count < best_count || (count == best_count && skew < best_skew)) {
      best = {w, even, tx, ty};
      best_count = count;
      best_skew = skew;
    }
  }
  return best;
}

}  // namespace

TEST(Tiling, TurnipMatchesAnIndependentSearch) {
  GmemConfig a7;  // A740-like: 96x32 alignment, 6 CCUs, 1/8 of 64 KiB per CCU in the AVOID_CCU layout
  GmemConfig a6;
  a6.align_w_px = 32;
  a6.align_h_px = 16;
  a6.ccu_count = 2;
  a6.ccu_reserved_fraction = 0.25;
  a6.max_w_px = 1024;
  a6.max_h_px = 1008;
  int cases = 0;
  for (const GmemConfig* base : {&a7, &a6})
    for (uint32_t gmem : {524288u, 1048576u, 1572864u, 3145728u})
      for (auto [W, H] : {std::pair{1920u, 1080u}, {2220u, 1080u}, {1280u, 720u}, {640u, 480u}, {4096u, 2160u}})
        for (uint32_t samples : {1u, 4u}) {
          GmemConfig g = *base;
          g.gmem_bytes = gmem;
          std::vector<TileAttachment> atts = {{Format::RGBA8, samples}, {Format::D32F, samples}};
          for (int extra = 0; extra < 3; ++extra) {
            TurnipBins b = turnip_bins(atts, W, H, 1, g, extra == 2 ? TurnipLayout::AvoidCcu : TurnipLayout::Full);
            if (b.gmem_pixels) {
              RefBins r = turnip_reference(b.gmem_pixels, W, H, g);
              ASSERT_EQ(b.tile_w_px, r.w) << gmem << " " << W << "x" << H << " atts " << atts.size();
              ASSERT_EQ(b.tile_h_px, r.h);
              ASSERT_EQ(b.tiles_x, r.tx);
              ASSERT_EQ(b.tiles_y, r.ty);
              ASSERT_LE(uint64_t(b.tile_w_px) * b.tile_h_px, b.gmem_pixels);
              ASSERT_LE(b.pipes_x * b.pipes_y, g.vsc_pipes);
              ASSERT_EQ(b.binning, b.hw_binning && b.tiles() > 2);
              ++cases;
            }
            atts.push_back({extra == 1 ? Format::RGBA16F : Format::RGBA8, samples});
          }
        }
  EXPECT_GT(cases, 200);

  // Layered passes: the stride rule above. A630-like (32x16 alignment) with RGBA8 + D32F: 16 x 32 x 4 =
  // 2048 B, so tile heights become multiples of 32; A740-like (96x32) with 4-byte attachments: 12288 B =
  // 3 x 4096, unchanged; with a 2-byte (R16F) one: 6144 B, heights multiples of 64.
  int layered = 0;
  for (const GmemConfig* base : {&a7, &a6})
    for (uint32_t layers : {2u, 6u})
      for (Format f : {Format::RGBA8, Format::R16F})
        for (auto [W, H] : {std::pair{1920u, 1080u}, {1024u, 1024u}, {640u, 480u}}) {
          GmemConfig g = *base;
          g.gmem_bytes = 1572864;
          const std::vector<TileAttachment> atts = {{f, 1}, {Format::D32F, 1}};
          const TurnipBins b = turnip_bins(atts, W, H, layers, g, TurnipLayout::Full);
          ASSERT_GT(b.gmem_pixels, 0u);
          const uint32_t min_cpp = f == Format::R16F ? 2 : 4;
          const RefBins r = turnip_reference(b.gmem_pixels, W, H, g, layers, min_cpp);
          ASSERT_EQ(b.tile_w_px, r.w) << layers << " layers " << W << "x" << H << " min_cpp " << min_cpp;
          ASSERT_EQ(b.tile_h_px, r.h) << layers << " layers " << W << "x" << H << " min_cpp " << min_cpp;
          ASSERT_EQ(b.tiles_x, r.tx);
          ASSERT_EQ(b.tiles_y, r.ty);
          ++layered;
        }
  EXPECT_EQ(layered, 24);
  {
    GmemConfig g = a6;
    g.gmem_bytes = 1 << 20;
    const TurnipBins b = turnip_bins({{Format::RGBA8, 1}, {Format::D32F, 1}}, 1920, 1080, 2, g, TurnipLayout::Full);
    EXPECT_EQ(b.tile_h_px % 32, 0u) << "2 layers on a 32x16-aligned part: 2048-byte stride, so 32-row alignment";
  }

  // By hand: A630-like, 1 MiB with 2 CCUs x 1/4 of 64 KiB kept by the AVOID_CCU layout (ccu_offset_gmem
  // 0xF8000, as in the reference); FULL uses the whole MiB (a6xx has no VPC attribute buffer in GMEM).
  GmemConfig a630 = a6;
  a630.gmem_bytes = 1 << 20;
  EXPECT_EQ(turnip_gmem_bytes(a630, TurnipLayout::AvoidCcu), 0xF8000u);
  EXPECT_EQ(turnip_gmem_bytes(a630, TurnipLayout::Full), 0x100000u);
  // One RGBA8 attachment, 4 bytes per pixel: 0xF8000 / 4096-byte blocks = 248 blocks, 253,952 pixels.
  TurnipBins one = turnip_bins({{Format::RGBA8, 1}}, 1920, 1080, 1, a630, TurnipLayout::AvoidCcu);
  EXPECT_EQ(one.gmem_pixels, 248u * 4096u / 4u);
  EXPECT_EQ(one.layout, TurnipLayout::AvoidCcu);
  // A gen3 part keeps a VPC attribute buffer per CCU out of both layouts (tu_device.cc).
  GmemConfig a750 = a7;
  a750.gmem_bytes = 3 << 20;
  a750.vpc_attr_buf_bytes = 49152;
  EXPECT_EQ(turnip_gmem_bytes(a750, TurnipLayout::Full), (3u << 20) - 6u * 49152u);
  EXPECT_EQ(turnip_gmem_bytes(a750, TurnipLayout::AvoidCcu), (3u << 20) - 6u * 49152u - 6u * 8192u);
  // A 1-byte attachment doubles a 96 px alignment to 192 (texture pitch of 64 px multiples); blocks stay
  // 4 x 192 x 32 = 24576 B: 128 blocks of 3 MiB, all to the R8, 3 MiB of pixels.
  GmemConfig a740 = a7;
  a740.gmem_bytes = 3 << 20;
  TurnipBins r8 = turnip_bins({{Format::R8, 1}}, 1920, 1080, 1, a740, TurnipLayout::Full);
  EXPECT_EQ(r8.gmem_pixels, 3u << 20);
  EXPECT_EQ(r8.tile_w_px % 192, 0u);
}

TEST(Tiling, TurnipSysmemChoice) {
  std::vector<TileAttachment> simple = {{Format::RGBA8, 1, false, true, true, false}};
  EXPECT_TRUE(turnip_prefers_sysmem(simple, 1920 * 1080, 0, false, 3)) << "no history, 1x, few draws";
  EXPECT_FALSE(turnip_prefers_sysmem(simple, 1920 * 1080, 0, false, 6)) << "no history, more than 5 draws";
  std::vector<TileAttachment> msaa = {{Format::RGBA8, 4, false, false, true, true}};
  EXPECT_FALSE(turnip_prefers_sysmem(msaa, 1920 * 1080, 0, false, 1)) << "no history, MSAA";
  // With history: sysmem = 4 B/px (clear) x px + draws; GMEM = 1.1 x 4 B/px (store) x px + 0.1 draws.
  const double px = 1e6;
  EXPECT_TRUE(turnip_prefers_sysmem(simple, uint64_t(px), 0.3e6, true, 10)) << "4e6 + 0.3e6 <= 4.4e6 + 0.03e6";
  EXPECT_FALSE(turnip_prefers_sysmem(simple, uint64_t(px), 1e6, true, 10)) << "5e6 > 4.5e6";
}

// ---- The presets' tile sizes against the drivers (docs/arch-models.md, "Tile sizes against the drivers") ----
//
// Passes (workloads/forward.cpp, workloads/deferred.cpp): forward = RGBA16F colour + D32F depth, at 4x the
// colour resolved into a 1x RGBA16F; G-buffer = RGBA8_SRGB albedo + RGB10A2 normals + RGBA8_SRGB emissive +
// D32F depth (none resolved); subpass-merged G-buffer = those + the RGBA16F lit target, at 4x resolved.
// Every expected value below is worked out by hand from the Mesa 25.0 sources named, not by our functions.

namespace {

struct PassSpec {
  std::vector<AttachmentDesc> descs;
  std::vector<PassAttachment> atts;
};

PassSpec pass_of(const std::vector<std::pair<Format, bool>>& formats_resolved, uint32_t samples) {
  PassSpec p;
  p.descs.resize(formats_resolved.size());
  for (size_t i = 0; i < formats_resolved.size(); ++i) {
    AttachmentDesc& d = p.descs[i];
    d.load = LoadOp::Clear;
    d.store = is_depth_stencil(formats_resolved[i].first) ? StoreOp::DontCare : StoreOp::Store;
    if (formats_resolved[i].second) d.resolve_to = 1;  // any resource: the colour is resolved at the end
  }
  for (size_t i = 0; i < formats_resolved.size(); ++i) {
    PassAttachment a;
    a.desc = &p.descs[i];
    a.format = formats_resolved[i].first;
    a.samples = samples;
    a.bytes_per_sample = format_info(a.format).bytes;
    a.depth = is_depth_stencil(a.format);
    a.used = true;
    p.atts.push_back(a);
  }
  return p;
}

PassSpec forward(uint32_t n) { return pass_of({{Format::RGBA16F, n > 1}, {Format::D32F, false}}, n); }
PassSpec gbuffer(uint32_t n) {
  return pass_of({{Format::RGBA8_SRGB, false}, {Format::RGB10A2, false}, {Format::RGBA8_SRGB, false}, {Format::D32F, false}}, n);
}
PassSpec merged(uint32_t n) {
  return pass_of({{Format::RGBA8_SRGB, false}, {Format::RGB10A2, false}, {Format::RGBA8_SRGB, false}, {Format::D32F, false},
                  {Format::RGBA16F, n > 1}},
                 n);
}

struct Expect {
  const char* pass;
  PassSpec spec;
  uint32_t w, h;
};

void expect_sizes(const std::string& preset, const std::vector<Expect>& cases, const std::vector<std::string>& sets = {}) {
  ArchConfig cfg = load_arch(preset);
  apply_arch_sets(cfg, parse_arch_sets(sets));
  std::string arch_set;
  for (const auto& s : sets) arch_set += s + " ";
  const std::unique_ptr<TileSizer> sizer = make_tile_sizer(cfg);
  for (const Expect& e : cases) {
    const TilePlan p = sizer->plan(e.spec.atts, 1920, 1080, 100);
    EXPECT_EQ(p.tile_w, e.w) << preset << " " << arch_set << ": " << e.pass;
    EXPECT_EQ(p.tile_h, e.h) << preset << " " << arch_set << ": " << e.pass;
  }
}

}  // namespace

TEST(TileSizes, MaliG710LikeAgainstPanfrost) {
  // pan_props.c panfrost_query_optimal_tib_size: budget = tilebuffer_size / 2 = 32768 / 2 = 16384 B
  // (MODEL G610 "TVIx": 32768; G710 is the same Valhall v10 generation). pan_desc.c pan_select_tile_size:
  // tile px = 16384 >> ceil(log2(colour B/px)), clamped to panfrost_max_effective_tile_size(v10) = 32x32;
  // shape h = 2^floor(log2(px)/2), w = px / h. Bytes (pan_bytes_per_pixel_tib): RGBA16F is not in the
  // blendable table (pan_format.c) so raw, 8 B; RGBA8_SRGB and RGB10A2 are blendable, 4 B. Depth is not
  // in the colour budget.
  //   forward 1x: 8 B -> 16384 >> 3 = 2048 -> 1024 -> 32x32
  //   forward 4x: 32 B -> 16384 >> 5 = 512 -> 32x16 (the driver value)
  //   G-buffer 1x: 12 B -> ceil(log2 12) = 4 -> 1024 -> 32x32
  //   G-buffer 4x: 48 B -> 6 -> 256 -> 16x16
  //   merged 1x: 12 + 8 = 20 B -> 5 -> 512 -> 32x16
  //   merged 4x: 80 B -> 7 -> 128 -> h = 2^3 = 8, w = 16 -> 16x8
  expect_sizes("mali-g710-like", {{"forward 1x", forward(1), 32, 32},
                                  {"forward 4x", forward(4), 32, 16},
                                  {"G-buffer 1x", gbuffer(1), 32, 32},
                                  {"G-buffer 4x", gbuffer(4), 16, 16},
                                  {"merged 1x", merged(1), 32, 16},
                                  {"merged 4x", merged(4), 16, 8}});
}

TEST(TileSizes, HalvingMaliTileBufferShrinksCommonPasses) {
  // tile.buffer_bytes = 16384: budget 8192 B.
  //   forward 1x: 8192 >> 3 = 1024 -> still 32x32 (8 B x 1024 px = 8 KiB fits exactly)
  //   forward 4x: 8192 >> 5 = 256 -> 16x16;  G-buffer 1x: 8192 >> 4 = 512 -> 32x16
  //   G-buffer 4x: 8192 >> 6 = 128 -> 16x8;  merged 1x: 8192 >> 5 = 256 -> 16x16
  expect_sizes("mali-g710-like",
               {{"forward 1x", forward(1), 32, 32},
                {"forward 4x", forward(4), 16, 16},
                {"G-buffer 1x", gbuffer(1), 32, 16},
                {"G-buffer 4x", gbuffer(4), 16, 8},
                {"merged 1x", merged(1), 16, 16}},
               {"tile.buffer_bytes=16384"});
}

TEST(TileSizes, AppleLikeAgainstAsahi) {
  // agx_tilebuffer.c agx_build_tilebuffer_layout with MAX_BYTES_PER_TILE = 32767, MAX_BYTES_PER_SAMPLE = 64;
  // storage per agx_formats.c / agx_internal_formats.h: RGBA16F as F16 = R16_FLOAT units (align 2, 8 B),
  // RGBA8_SRGB as SRGBA8 = R8G8B8A8_SRGB (align 4, 4 B), RGB10A2 (align 4, 4 B). Sample size = align(offset, 8);
  // agx_select_tile_size: first of 32x32, 32x16, 16x16 with sample size x samples x px <= 32767. Depth is not
  // in the tile buffer.
  //   forward 1x: 8 B; 8 x 1024 = 8192 -> 32x32
  //   forward 4x: 8 x 4 = 32 B; 32 x 1024 = 32768 > 32767 -> 32 x 512 = 16384 -> 32x16
  //   G-buffer 1x: 4 + 4 + 4 = 12 -> 16 B; 16384 -> 32x32
  //   G-buffer 4x: 16 x 4 = 64 B; 32x16: 32768 > 32767 -> 16x16 (16384)
  //   merged 1x: 12, RGBA16F at 12 (align 2) -> 20 -> 24 B; 24576 -> 32x32
  //   merged 4x: 24 x 4 = 96 B; 32x16: 49152 no -> 16x16 (24576). No spill: 20 x 256 x 4 = 20480 <= 32767.
  expect_sizes("apple-like", {{"forward 1x", forward(1), 32, 32},
                              {"forward 4x", forward(4), 32, 16},
                              {"G-buffer 1x", gbuffer(1), 32, 32},
                              {"G-buffer 4x", gbuffer(4), 16, 16},
                              {"merged 1x", merged(1), 32, 32},
                              {"merged 4x", merged(4), 16, 16}});
}

TEST(TileSizes, Adreno740LikeAgainstTurnip) {
  // A740 (a7xx_gpu.py FD740: num_ccu 6, tile_align 96x32; a7xx_base: sysmem_per_ccu_color_cache_size 64 KiB,
  // gmem_ccu_color_cache_fraction EIGHTH; a7xx_gen2: no GMEM VPC attribute buffer; adreno_gpu.py: a7xx bins up
  // to 1728x1728), 3 MiB GMEM (a6xx_catalog.c). tu_device.cc: usable_gmem_size_gmem = gmem_size = 3145728;
  // ccu_offset_gmem = 3145728 - 6 x 65536 / 8 = 3096576. tu_pass.cc tu_render_pass_gmem_config: blocks of
  // 8 x 96 x 32 = 24576 B, FULL 128 blocks, AVOID_CCU 126; each attachment gets (blocks x cpp / cpp_left) &
  // ~(cpp/8 - 1) blocks, pixels = min(blocks x 24576 / cpp). tu_clear_blit.cc tu_choose_gmem_layout: AVOID_CCU
  // when a resolved attachment fails blit_can_resolve (RGBA16F: 16-bit channels > 10). tu_util.cc: for w = 96,
  // 192, .. 1728: h = min(pixels / w, align(1080, 32) = 1088) rounded down to 32; ty = ceil(1080 / h);
  // h = align(ceil(1080 / ty), 32); fewest tiles, then smallest |w - h|.
  //   forward 1x, FULL: cpp 8 + 4; 128 x 8 / 12 = 85 blocks -> 261120 px; D32F 43 blocks -> 264192; 261120.
  //     w = 480: h = 544, 4 x 2 = 8 tiles (w = 960: 4 x 4... h 288, 2 x 4 = 8, |960 - 288| > |480 - 544|) -> 480x544
  //     (the old always-AVOID_CCU rule with 2 CCUs gave 672x384, 9 tiles)
  //   forward 4x, AVOID_CCU: cpp 32 + 16; 126 x 32 / 48 = 84 & ~3 = 84 -> 64512 px; D32F 42 & ~1 = 42 -> 64512.
  //     w = 960: h = 67 -> 64, ty = 17, 2 x 17 = 34 tiles; no width gives fewer -> 960x64
  //   G-buffer 1x, FULL: 4 x cpp 4; 32 blocks each -> 196608 px. w = 480: h = 409 -> 384, 4 x 3 = 12 -> 480x384
  //   G-buffer 4x, FULL (nothing resolved): cpp 16 each, 32 blocks -> 49152 px. w = 384: h = 128, 5 x 9 = 45 -> 384x128
  //   merged 1x, FULL: cpp 4,4,4,4,8 (total 24): 21,21,21,21 blocks (129024 px) then 44 (135168) -> 129024.
  //     w = 672: h = 192, 3 x 6 = 18 -> 672x192
  //   merged 4x, AVOID_CCU: cpp 16,16,16,16,32 (96): 20,20,20 (30720 px), 22, 44 -> 30720. w = 480: h = 64, 4 x 17 = 68 -> 480x64
  expect_sizes("adreno-740-like", {{"forward 1x", forward(1), 480, 544},
                                   {"forward 4x", forward(4), 960, 64},
                                   {"G-buffer 1x", gbuffer(1), 480, 384},
                                   {"G-buffer 4x", gbuffer(4), 384, 128},
                                   {"merged 1x", merged(1), 672, 192},
                                   {"merged 4x", merged(4), 480, 64}});
  // The layout choice itself (blit_can_resolve).
  EXPECT_EQ(turnip_choose_layout({{Format::RGBA16F, 4, false, true, true, true}}), TurnipLayout::AvoidCcu);
  EXPECT_EQ(turnip_choose_layout({{Format::RGBA8, 4, false, true, true, true}}), TurnipLayout::Full) << "UNORM8 resolves by blit";
  EXPECT_EQ(turnip_choose_layout({{Format::RGBA8_SRGB, 4, false, true, true, true}}), TurnipLayout::AvoidCcu) << "sRGB does not";
  EXPECT_EQ(turnip_choose_layout({{Format::RGBA16F, 1}}), TurnipLayout::Full) << "nothing resolved";
}

TEST(TileSizes, TileWidthAndHeightBoundEveryDriverRule) {
  // turnip, forward 1x (261120 px in GMEM, see above). tile.width_px = 384: widths 96..384 only; w = 384:
  // h = 680 -> 672, ty = 2, h = align(540, 32) = 544, 5 x 2 = 10 tiles (w = 288: 7 x 2 = 14) -> 384x544.
  expect_sizes("adreno-740-like", {{"forward 1x", forward(1), 384, 544}}, {"tile.width_px=384"});
  // tile.width_px = 480, tile.height_px = 256: w = 480: h = min(544, 256) = 256, ty = 5, h = align(216, 32) = 224,
  // 4 x 5 = 20 tiles (w = 384: 5 x 5 = 25) -> 480x224.
  expect_sizes("adreno-740-like", {{"forward 1x", forward(1), 480, 224}}, {"tile.width_px=480", "tile.height_px=256"});
  // Asahi: at most 16 px high leaves 32x16 even where 32x32 fits.
  expect_sizes("apple-like", {{"forward 1x", forward(1), 32, 16}}, {"tile.height_px=16"});
  // Panfrost bounds the pixel count (the hardware limit is one, panfrost_max_effective_tile_size) and keeps
  // the driver's shape: 16x16 = 256 px -> 16x16; 16x32 = 512 px -> the driver's 32x16.
  expect_sizes("mali-g710-like", {{"forward 1x", forward(1), 16, 16}}, {"tile.width_px=16", "tile.height_px=16"});
  expect_sizes("mali-g710-like", {{"forward 1x", forward(1), 32, 16}}, {"tile.width_px=16"});
}
