// Tile sizes by the Panfrost, Asahi and turnip rules, each checked against an independent implementation
// written here (searches over candidates rather than the drivers' formulas) over a table of attachment
// formats, sample counts and memory sizes, plus hand-computed cases.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>

#include "arch/tiling.h"

using namespace tessera;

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

// Panfrost, independently: the largest power-of-two pixel count whose colour and depth storage fit.
uint32_t panfrost_reference_px(const std::vector<TileAttachment>& cs, bool depth, uint32_t ds, uint32_t tib, uint32_t zs,
                               uint32_t max_px) {
  uint32_t bpp = 0;
  for (const auto& a : cs) {
    const bool blendable_32bit = a.format == Format::R8 || a.format == Format::RG8 || a.format == Format::RGBA8 ||
                                 a.format == Format::RGBA8_SRGB || a.format == Format::RGB10A2;
    uint32_t bytes = format_info(a.format).bytes;
    uint32_t stored = blendable_32bit ? 4 : 1;
    while (stored < bytes) stored *= 2;
    bpp += stored * a.samples;
  }
  if (cs.empty()) bpp = 4 * ds;
  uint32_t best = 1;
  for (uint32_t p = 1; p <= (1u << 20); p *= 2) {
    uint32_t pow2_bpp = 1;
    while (pow2_bpp < bpp) pow2_bpp *= 2;  // storage is allocated in power-of-two steps
    bool fits = uint64_t(p) * pow2_bpp <= tib;
    if (depth) fits = fits && uint64_t(p) * 4 * ds <= zs;
    if (fits) best = p;
  }
  if (best < 16) best *= 2;
  return std::min(best, max_px);
}

}  // namespace

TEST(Tiling, PanfrostMatchesAnIndependentSearch) {
  int cases = 0;
  for (uint32_t samples : {1u, 2u, 4u, 8u})
    for (const auto& set : colour_sets(samples))
      for (uint32_t tib : {8192u, 16384u, 32768u})
        for (bool depth : {false, true}) {
          TileSize t = panfrost_tile_size(set, depth, samples, tib, tib, 1024);
          const uint32_t px = panfrost_reference_px(set, depth, samples, tib, tib, 1024);
          ASSERT_EQ(t.width_px * t.height_px, px) << "tib " << tib << " samples " << samples << " targets " << set.size();
          ASSERT_TRUE(t.width_px == t.height_px || t.width_px == 2 * t.height_px);
          ++cases;
        }
  EXPECT_GT(cases, 1000);
  // By hand: Mali-G710-like, 32 KiB, 32x32 at most.
  EXPECT_EQ(panfrost_tile_size({{Format::RGBA8, 1}}, true, 1, 32768, 32768, 1024).width_px, 32u);
  TileSize gbuf = panfrost_tile_size({{Format::RGBA8, 1}, {Format::RGB10A2, 1}, {Format::RGBA8, 1}}, true, 1, 32768, 32768, 1024);
  EXPECT_EQ(gbuf.bytes_per_pixel, 12u);
  EXPECT_EQ(gbuf.width_px * gbuf.height_px, 1024u) << "32768 >> ceil(log2 12) = 2048, clamped to 1024";
  TileSize wide = panfrost_tile_size({{Format::RGBA32F, 4}}, true, 4, 32768, 32768, 1024);
  EXPECT_EQ(wide.bytes_per_pixel, 64u);
  EXPECT_EQ(wide.width_px, 32u);
  EXPECT_EQ(wide.height_px, 16u) << "32768 >> 6 = 512 px";
  TileSize old = panfrost_tile_size({{Format::RGBA16F, 4}}, false, 4, 8192, 8192, 256);
  EXPECT_EQ(old.width_px * old.height_px, 256u) << "8192 >> 5 = 256";
}

TEST(Tiling, AsahiMatchesAnIndependentPacking) {
  int cases = 0;
  for (uint32_t samples : {1u, 2u, 4u})
    for (const auto& set : colour_sets(samples)) {
      // Independently: pack with natural alignment, spilling what does not fit; then the largest tile.
      uint32_t used = 0, spilled = 0;
      for (const auto& a : set) {
        uint32_t sz = format_info(a.format).bytes;
        uint32_t at = (used % sz) ? used + (sz - used % sz) : used;
        uint32_t end = at + sz;
        uint32_t end8 = (end + 7) / 8 * 8;
        if (end <= 64 && end8 * 256 * a.samples <= 32767) used = end;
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
  TileSize mixed = asahi_tile_size({{Format::RGBA8, 1}, {Format::RGBA8, 1}, {Format::RGBA8, 1}, {Format::RGBA16F, 1}}, 32767);
  EXPECT_EQ(mixed.bytes_per_pixel, 24u) << "12 bytes of RGBA8, aligned to 16 for the RGBA16F, 24 in all";
  EXPECT_EQ(mixed.height_px, 32u);
}

namespace {

// turnip, independently: enumerate every aligned tile shape, keep those that hold gmem_pixels, pick the
// fewest tiles and then the most square.
struct RefBins {
  uint32_t w = 0, h = 0, tx = 0, ty = 0;
};
RefBins turnip_reference(uint64_t gmem_pixels, uint32_t W, uint32_t H, const GmemConfig& g) {
  RefBins best;
  double best_sq = 0;
  for (uint32_t w = g.align_w_px; w <= std::min(g.max_w_px, (W + g.align_w_px - 1) / g.align_w_px * g.align_w_px); w += g.align_w_px) {
    // The tallest aligned height within the limits and the pixels, then the rows rebalanced.
    uint32_t h = 0;
    for (uint32_t c = g.align_h_px; c <= g.max_h_px; c += g.align_h_px)
      if (uint64_t(w) * c <= gmem_pixels) h = c;
    if (!h) continue;
    uint32_t ty = (H + h - 1) / h;
    h = ((H + ty - 1) / ty + g.align_h_px - 1) / g.align_h_px * g.align_h_px;
    ty = (H + h - 1) / h;
    uint32_t tx = (W + w - 1) / w;
    double sq = double(std::max(w, h)) / std::min(w, h);
    if (!best.w || uint64_t(tx) * ty < uint64_t(best.tx) * best.ty || (uint64_t(tx) * ty == uint64_t(best.tx) * best.ty && sq < best_sq)) {
      best = {w, h, tx, ty};
      best_sq = sq;
    }
  }
  return best;
}

}  // namespace

TEST(Tiling, TurnipMatchesAnIndependentSearch) {
  GmemConfig a7;  // A740-like: 96x32 alignment, 1/8 of 64 KiB per CCU reserved
  GmemConfig a6;
  a6.align_w_px = 32;
  a6.align_h_px = 16;
  a6.ccu_reserved_fraction = 0.25;
  int cases = 0;
  for (const GmemConfig* base : {&a7, &a6})
    for (uint32_t gmem : {524288u, 1048576u, 1572864u, 3145728u})
      for (auto [W, H] : {std::pair{1920u, 1080u}, {2220u, 1080u}, {1280u, 720u}, {640u, 480u}, {4096u, 2160u}})
        for (uint32_t samples : {1u, 4u}) {
          GmemConfig g = *base;
          g.gmem_bytes = gmem;
          std::vector<TileAttachment> atts = {{Format::RGBA8, samples}, {Format::D32F, samples}};
          for (int extra = 0; extra < 3; ++extra) {
            TurnipBins b = turnip_bins(atts, W, H, 1, g);
            if (b.gmem_pixels) {
              RefBins r = turnip_reference(b.gmem_pixels, W, H, g);
              ASSERT_EQ(b.tile_w_px, r.w) << gmem << " " << W << "x" << H << " atts " << atts.size();
              ASSERT_EQ(b.tile_h_px, r.h);
              ASSERT_EQ(b.tiles_x, r.tx);
              ASSERT_EQ(b.tiles_y, r.ty);
              ASSERT_LE(uint64_t(b.tile_w_px) * b.tile_h_px, b.gmem_pixels);
              ASSERT_LE(b.pipes_x * b.pipes_y, g.vsc_pipes);
              ASSERT_EQ(b.binning, b.tiles() > 2);
              ++cases;
            }
            atts.push_back({extra == 1 ? Format::RGBA16F : Format::RGBA8, samples});
          }
        }
  EXPECT_GT(cases, 200);

  // By hand: A630-like, 1 MiB with 2 CCUs x 1/4 of 64 KiB reserved (0xF8000 usable, as in the reference).
  GmemConfig a630 = a6;
  a630.gmem_bytes = 1 << 20;
  EXPECT_EQ(turnip_usable_gmem(a630), 0xF8000u);
  // One RGBA8 attachment, 4 bytes per pixel: 0xF8000 / 4096-byte blocks = 248 blocks, 253,952 pixels.
  TurnipBins one = turnip_bins({{Format::RGBA8, 1}}, 1920, 1080, 1, a630);
  EXPECT_EQ(one.gmem_pixels, 248u * 4096u / 4u);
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
