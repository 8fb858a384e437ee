// The tile sizers of the tile-based models: a pass's attachments -> its tile plan, by a fixed size or by a
// driver's rule (arch/tiling.h). tile.width_px x tile.height_px is the fixed size, or an upper bound every
// driver rule respects: Panfrost's pixel count (the driver's own maximum, 32x32 on v10, is the preset's
// value), Asahi's candidate shapes (32x32, 32x16, 16x16), turnip's bin width and height (together with
// the GPU's gmem.tile_max_*).
#include <algorithm>

#include "model_parts.h"
#include "sim/common.h"

namespace tessera::arch {

namespace {

std::vector<TileAttachment> colour_set(const std::vector<PassAttachment>& atts) {
  std::vector<TileAttachment> out;
  for (const PassAttachment& a : atts)
    if (!a.depth) out.push_back({a.format, a.samples});
  return out;
}

void finish_plan(TilePlan& p, uint32_t width, uint32_t height) {
  p.tiles_x = (width + p.tile_w - 1) / p.tile_w;
  p.tiles_y = (height + p.tile_h - 1) / p.tile_h;
  p.tiles = uint64_t(p.tiles_x) * p.tiles_y;
}

class FixedSizer final : public TileSizer {
 public:
  FixedSizer(uint32_t w, uint32_t h, uint64_t capacity) : w_(w), h_(h), capacity_(capacity) {}
  std::string name() const override { return "fixed"; }
  TilePlan plan(const std::vector<PassAttachment>&, uint32_t width, uint32_t height, uint32_t) const override {
    TilePlan p;
    p.tile_w = w_;
    p.tile_h = h_;
    p.capacity_bytes = capacity_;
    finish_plan(p, width, height);
    return p;
  }

 private:
  uint32_t w_, h_;
  uint64_t capacity_;
};

class PanfrostSizer final : public TileSizer {
 public:
  PanfrostSizer(uint32_t tib, uint32_t max_w, uint32_t max_h) : tib_(tib), max_px_(max_w * max_h) {}
  std::string name() const override { return "panfrost"; }
  TilePlan plan(const std::vector<PassAttachment>& atts, uint32_t width, uint32_t height, uint32_t) const override {
    const TileSize t = panfrost_tile_size(colour_set(atts), tib_, max_px_);
    TilePlan p;
    p.tile_w = t.width_px;
    p.tile_h = t.height_px;
    p.capacity_bytes = tib_;  // the whole buffer (a tile uses half of it while the next is in flight)
    finish_plan(p, width, height);
    return p;
  }

 private:
  uint32_t tib_, max_px_;
};

class AsahiSizer final : public TileSizer {
 public:
  AsahiSizer(uint32_t bytes, uint32_t max_w, uint32_t max_h) : bytes_(bytes), max_w_(max_w), max_h_(max_h) {}
  std::string name() const override { return "asahi"; }
  TilePlan plan(const std::vector<PassAttachment>& atts, uint32_t width, uint32_t height, uint32_t) const override {
    const TileSize t = asahi_tile_size(colour_set(atts), bytes_, max_w_, max_h_);
    TilePlan p;
    p.tile_w = t.width_px;
    p.tile_h = t.height_px;
    p.spilled = t.spilled;
    p.capacity_bytes = bytes_;
    finish_plan(p, width, height);
    return p;
  }

 private:
  uint32_t bytes_, max_w_, max_h_;
};

class TurnipSizer final : public TileSizer {
 public:
  TurnipSizer(const GmemConfig& g, bool autotune) : g_(g), autotune_(autotune) {}
  std::string name() const override { return "turnip"; }
  bool may_render_direct() const override { return true; }  // nothing fits, or the autotune
  TilePlan plan(const std::vector<PassAttachment>& atts, uint32_t width, uint32_t height, uint32_t draws) const override {
    std::vector<TileAttachment> ta;
    for (const PassAttachment& a : atts) {
      TileAttachment t{a.format, a.samples};
      t.load = a.desc->load == LoadOp::Load;
      t.clear = a.desc->load == LoadOp::Clear;
      t.store = a.desc->store == StoreOp::Store && !a.desc->transient;
      t.resolve = a.desc->resolve_to != kNoResource;
      ta.push_back(t);
    }
    const TurnipLayout layout = turnip_choose_layout(ta);
    const TurnipBins b = turnip_bins(ta, width, height, 1, g_, layout);
    TilePlan p;
    p.capacity_bytes = turnip_gmem_bytes(g_, layout);
    if (b.gmem_pixels == 0 || b.tiles() == 0) {
      p.sysmem = true;  // nothing fits in GMEM
      p.tile_w = width, p.tile_h = height;
    } else {
      p.tile_w = b.tile_w_px;
      p.tile_h = b.tile_h_px;
      p.binning = b.binning;
      p.pipe_w = b.pipe_w, p.pipe_h = b.pipe_h;
    }
    finish_plan(p, width, height);
    // No history in a single run: the draw-count rule decides (a draw estimate of 0 bytes).
    if (autotune_ && turnip_prefers_sysmem(ta, uint64_t(width) * height, 0.0, false, draws)) p.sysmem = true;
    return p;
  }

 private:
  GmemConfig g_;
  bool autotune_;
};

}  // namespace

std::unique_ptr<TileSizer> make_tile_sizer(const ArchConfig& cfg) {
  const std::string& s = cfg.s("tile.sizing");
  const uint32_t w = uint32_t(cfg.i("tile.width_px")), h = uint32_t(cfg.i("tile.height_px"));
  if (s == "panfrost") return std::make_unique<PanfrostSizer>(uint32_t(cfg.i("tile.buffer_bytes")), w, h);
  if (s == "asahi") return std::make_unique<AsahiSizer>(uint32_t(cfg.i("tile.buffer_bytes")), w, h);
  if (s == "turnip") {
    GmemConfig g;
    g.gmem_bytes = uint32_t(cfg.i("gmem.bytes"));
    g.ccu_count = uint32_t(cfg.i("gmem.ccu_count"));
    g.ccu_reserved_fraction = cfg.f("gmem.ccu_reserved_fraction");
    g.vpc_attr_buf_bytes = uint32_t(cfg.i("gmem.vpc_attr_buf_bytes"));
    g.align_w_px = uint32_t(cfg.i("gmem.tile_align_w_px"));
    g.align_h_px = uint32_t(cfg.i("gmem.tile_align_h_px"));
    g.max_w_px = std::min(uint32_t(cfg.i("gmem.tile_max_w_px")), w);
    g.max_h_px = std::min(uint32_t(cfg.i("gmem.tile_max_h_px")), h);
    g.vsc_pipes = uint32_t(cfg.i("gmem.vsc_pipes"));
    return std::make_unique<TurnipSizer>(g, cfg.b("gmem.sysmem_autotune"));
  }
  return std::make_unique<FixedSizer>(w, h, uint64_t(cfg.i("tile.buffer_bytes")));
}

}  // namespace tessera::arch
