// The tile-based models (TBR, and TBDR which differs only in its hidden-surface remover, chosen by
// hsr.mode): a binning phase writes vertex data and polygon lists, a fragment phase renders each tile in
// on-chip memory and loads/stores only what the render pass asks for. Tile size by tile.sizing.
#include <algorithm>
#include <cmath>

#include "model_parts.h"

namespace tessera::arch {

namespace {

// Vertex output bytes: the position (4 floats) and the varyings.
constexpr double kPositionBytes = 16.0;

class TileModel final : public ObservingModel {
 public:
  TileModel(const ArchConfig& cfg, std::string kind) : ObservingModel(cfg), kind_(std::move(kind)), sizer_(make_tile_sizer(cfg)) {}
  std::string name() const override { return kind_ + "/" + cfg_.s("model.fidelity"); }

 protected:
  // The pass's tiles (what the tile sizer gives for its attachments); a pass rendered direct to memory
  // (turnip sysmem) is still placed on them, cut into work blocks.
  CostGrid cost_grid(const RenderPassDesc& d) const override {
    std::vector<PassAttachment> atts;
    for (const PassAttachment& a : desc_attachments(d))
      if (a.used) atts.push_back(a);
    const TilePlan plan = sizer_->plan(atts, width_, height_, 0);
    CostGrid g;
    g.width = width_, g.height = height_;
    g.tile_w = std::max(1u, std::min(plan.tile_w, std::max(1u, width_)));
    g.tile_h = std::max(1u, std::min(plan.tile_h, std::max(1u, height_)));
    g.block_px = uint32_t(cfg_.i("core.work_block_px"));
    g.tiles_in_sequence = !cfg_.b("tile.per_core");
    g.finish();
    return g;
  }

  void cost_pass(const PassRecord& r, PassCost& cost) override {
    cost.mode = kind_;
    if (r.kind == PassKind::Compute) return cost_compute(r, cost);
    std::vector<PassAttachment> all = pass_attachments(r), atts;
    for (const PassAttachment& a : all)
      if (a.used) atts.push_back(a);
    const TilePlan plan = sizer_->plan(atts, width_, height_, r.draws);
    std::vector<FragTile> frag = fragment_tiles(r);
    sum_kills(frag, cost);
    const uint64_t tex_bytes = texel_bytes_read();
    if (plan.sysmem) {
      // Rendered direct to memory, as an IMR would (turnip's sysmem mode).
      cost.mode = "sysmem";
      const double geometry = cost_geometry_direct(r, cost);
      uint64_t onchip_r = 0, onchip_w = 0;
      cost_direct_attachments(r, frag, cost, onchip_r, onchip_w);
      cost_textures(cost, texture_l2_share(r));
      cost_buffers(r, cost, &frag);
      const double fragments = fragment_cycles(r, frag, cost);
      finish_timing(cost, std::max({geometry, fragments, cost.units["shader"].busy_cycles, dram_cycles(cost.dram_total_bytes())}));
      add_energy(cost, onchip_r + tex_bytes, onchip_w);
      return;
    }
    const uint64_t pixels = uint64_t(width_) * height_;
    uint64_t bpp = 0;
    for (const PassAttachment& a : atts) bpp += a.bytes_per_px();
    cost.onchip.tile_width = plan.tile_w;
    cost.onchip.tile_height = plan.tile_h;
    cost.onchip.tiles = plan.tiles;
    cost.onchip.bytes_per_pixel = uint32_t(bpp);
    cost.onchip.budget_bytes_per_pixel = uint32_t(cfg_.i("tile.budget_bits_per_pixel") / 8);
    cost.onchip.tile_memory_bytes = plan.capacity_bytes;
    cost.onchip.peak_occupancy_bytes = uint64_t(std::min(plan.tile_w, width_)) * std::min(plan.tile_h, height_) * bpp;

    // ---- geometry phase ----
    const Counters& c = r.counters;
    // Without a binning pass (turnip, at most 2 tiles) every tile runs the geometry again.
    const double geometry_front = plan.binning ? cost_geometry_direct(r, cost) : cost_geometry_direct(r, cost, double(plan.tiles));
    uint64_t entries = 0;
    const uint64_t pb_bytes = plan.binning && c.primitives_in ? bin(plan, entries) : 0;
    if (plan.binning) count_per_tile(plan, cost);
    const double tiler = plan.binning ? double(c.primitives_in) / cfg_.f("geometry.tiler_primitives_per_clk") : 0.0;
    cost.units["tiler"].busy_cycles += tiler;
    double vertex_reads = 0;  // fragment-phase reads of binned vertex data
    if (plan.binning && c.primitives_in) {
      const double varying_bytes = 4.0 * mean_varying_floats();
      const double V = double(c.vertices_shaded);
      const double survivors = V * double(c.primitives_rasterized) / double(c.primitives_in);
      // Each binned primitive reads its share of unique vertices (shaded vertices per primitive).
      const double per_entry = V / double(c.primitives_in);
      const std::string& mode = cfg_.s("geometry.mode");
      if (mode == "full") {
        cost.add_write(Traffic::Varyings, uint64_t(std::llround(V * (kPositionBytes + varying_bytes))));
        vertex_reads = double(entries) * per_entry * (kPositionBytes + varying_bytes);
      } else if (mode == "idvs") {
        cost.add_write(Traffic::Varyings, uint64_t(std::llround(V * kPositionBytes + survivors * varying_bytes)));
        vertex_reads = double(entries) * per_entry * (kPositionBytes + varying_bytes);
      } else {  // dvs: positions in binning, varyings shaded again in the fragment phase from fresh inputs
        cost.add_write(Traffic::Varyings, uint64_t(std::llround(V * kPositionBytes)));
        vertex_reads = double(entries) * per_entry * kPositionBytes;
        cost.add_read(Traffic::Vertex, uint64_t(std::llround(survivors * mean_vertex_input_bytes())));
        const double alu_rate = double(cfg_.i("core.shader_cores")) * double(cfg_.i("core.fp32_fma_per_clk"));
        cost.units["shader"].busy_cycles += survivors * mean_vs_cost().alu_ops / alu_rate;
      }
      cost.add_write(Traffic::ParameterBuffer, pb_bytes);
    }
    const double geometry_dram = dram_cycles(cost.dram_total_bytes());
    const double geometry = std::max({geometry_front, tiler, geometry_dram});
    const uint64_t fragment_dram_start = cost.dram_total_bytes();
    if (plan.binning) {
      cost.add_read(Traffic::ParameterBuffer, pb_bytes);
      cost.add_read(Traffic::Varyings, uint64_t(std::llround(vertex_reads)));
    }
    // Parameter-buffer overflow: each flush stores every attachment and reloads it.
    const uint64_t pb_capacity = uint64_t(cfg_.i("geometry.parameter_buffer_bytes"));
    if (pb_bytes > pb_capacity) {
      cost.partial_renders = uint32_t((pb_bytes + pb_capacity - 1) / pb_capacity - 1);
      cost.add_write(Traffic::AttachmentStore, cost.partial_renders * pixels * bpp);
      cost.add_read(Traffic::AttachmentLoad, cost.partial_renders * pixels * bpp);
    }
    split_on_feedback(r, atts, pixels, cost);

    // ---- fragment phase: attachments ----
    uint64_t onchip_r = 0, onchip_w = 0;
    uint32_t spill = plan.spilled;
    for (const PassAttachment& a : atts) {
      const uint64_t B = a.bytes_per_px();
      // Asahi spills the last colour attachments that do not fit: they live in memory, read and
      // written once per pass per pixel (approximation).
      if (spill && !a.depth) {
        --spill;
        cost.add_read(Traffic::AttachmentLoad, pixels * B);
        cost.add_write(Traffic::AttachmentStore, pixels * B);
        continue;
      }
      onchip_w += pixels * B;  // clear, load or shading fills tile memory once at least
      if (a.desc->transient) continue;
      if (a.desc->load == LoadOp::Load) cost.add_read(Traffic::AttachmentLoad, pixels * B);
      if (a.desc->resolve_to != kNoResource) {
        // MSAA resolved at tile write-back: only the 1x data leaves the chip.
        store(dev_ ? &dev_->texture(a.desc->resolve_to) : nullptr, a, 1, Traffic::Resolve, cost);
        onchip_r += pixels * B;
      }
      if (a.desc->store == StoreOp::Store) {
        store(dev_ ? &dev_->texture(a.desc->texture) : nullptr, a, a.samples, Traffic::AttachmentStore, cost);
        onchip_r += pixels * B;
      }
    }
    // Tile memory traffic of shading: colour writes per kept fragment, depth reads per test.
    for (const FragTile& f : frag) {
      for (const PassAttachment& a : atts) {
        if (a.depth) onchip_r += f.rasterized * a.bytes_per_px(), onchip_w += f.depth_passed * a.bytes_per_px();
        else onchip_w += f.modelled_shaded * a.bytes_per_px();
      }
    }
    cost_textures(cost, uint64_t(cfg_.i("cache.l2_bytes")));
    cost_buffers(r, cost, &frag);
    // Per tile: the primitives its list holds are set up again there, plus a fixed cost (tile start,
    // tile-buffer clear and write-back setup).
    const bool same_grid = cost.tiles_x == grid_.tiles_x && cost.tiles_y == grid_.tiles_y;
    const double fragments = std::max(fragment_cycles(r, frag, cost, same_grid ? &cost.primitives_per_tile : nullptr,
                                                      cfg_.f("tile.overhead_cycles")),
                                      dram_cycles(cost.dram_total_bytes() - fragment_dram_start));
    // The binning phase precedes the pass's fragment phase.
    cost.binning_cycles = geometry;
    finish_timing(cost, geometry + fragments);
    add_energy(cost, onchip_r + tex_bytes, onchip_w);
  }

 private:
  // A draw that samples an attachment of its own render pass (as a texture, not an input attachment)
  // after the pass wrote it needs that data in memory: the tiler renders every tile so far, stores its
  // written attachments and reloads all of them to go on (the seed's "avoid reading from the framebuffer
  // mid-pass"). A clear or DONT_CARE load counts as written (the tile holds what memory does not); a
  // read-only depth attachment (LOAD, no depth writes) can be sampled freely.
  void split_on_feedback(const PassRecord& r, const std::vector<PassAttachment>& atts, uint64_t pixels,
                         PassCost& cost) const {
    std::vector<bool> dirty(atts.size());
    for (size_t i = 0; i < atts.size(); ++i) dirty[i] = atts[i].desc->load != LoadOp::Load;
    auto subpass_writes = [&](const DrawCost& d, size_t i) {
      const int index = int(atts[i].desc - r.attachments.data());
      if (desc_.subpasses.empty()) return atts[i].depth ? d.writes_depth : d.writes_color;
      if (d.subpass >= desc_.subpasses.size()) return false;
      const SubpassDesc& sp = desc_.subpasses[d.subpass];
      if (atts[i].depth) return d.writes_depth && sp.depth_stencil == index;
      return d.writes_color && std::find(sp.colors.begin(), sp.colors.end(), index) != sp.colors.end();
    };
    for (const DrawCost& d : draws_) {
      bool feedback = false;
      for (ResourceId t : d.textures)
        for (size_t i = 0; i < atts.size(); ++i) feedback = feedback || (dirty[i] && atts[i].desc->texture == t);
      if (feedback) {
        ++cost.render_pass_splits;
        for (size_t i = 0; i < atts.size(); ++i) {
          if (dirty[i]) cost.add_write(Traffic::AttachmentStore, pixels * atts[i].bytes_per_px());
          cost.add_read(Traffic::AttachmentLoad, pixels * atts[i].bytes_per_px());
          dirty[i] = false;
        }
      }
      for (size_t i = 0; i < atts.size(); ++i) dirty[i] = dirty[i] || subpass_writes(d, i);
    }
  }

  // Primitives whose bounds touch each tile (what a flat tiler lists there), for the heat map.
  void count_per_tile(const TilePlan& plan, PassCost& cost) const {
    cost.tiles_x = plan.tiles_x ? plan.tiles_x : (width_ + plan.tile_w - 1) / plan.tile_w;
    cost.tiles_y = plan.tiles_y ? plan.tiles_y : (height_ + plan.tile_h - 1) / plan.tile_h;
    cost.primitives_per_tile.assign(size_t(cost.tiles_x) * cost.tiles_y, 0);
    for (const Subpass& s : subpasses_)
      for (size_t p = 0; p < s.draws.size(); ++p) {
        const int16_t* b = &s.bounds[4 * p];
        const uint32_t x0 = uint32_t(b[0]) / plan.tile_w, x1 = std::min(uint32_t(b[2]) / plan.tile_w, cost.tiles_x - 1);
        const uint32_t y0 = uint32_t(b[1]) / plan.tile_h, y1 = std::min(uint32_t(b[3]) / plan.tile_h, cost.tiles_y - 1);
        for (uint32_t y = y0; y <= y1; ++y)
          for (uint32_t x = x0; x <= x1; ++x) ++cost.primitives_per_tile[size_t(y) * cost.tiles_x + x];
      }
  }

  // Polygon-list bytes: 8 B per primitive per bin it is listed in, plus an 8 B header per bin (flat).
  // Hierarchical (Panfrost pan_tiler.c): a primitive is listed at the smallest level (bins 16x16 ..
  // 4096x4096) where it spans at most 4 bins; a 64 B prologue and an 8 B header per bin per level.
  uint64_t bin(const TilePlan& plan, uint64_t& entries) const {
    const bool hierarchical = cfg_.s("geometry.tiler") == "hierarchical";
    const uint64_t entry_bytes = 8, header_bytes = 8;
    uint64_t headers = 0;
    entries = 0;
    if (!hierarchical) {
      for (const Subpass& s : subpasses_)
        for (size_t p = 0; p < s.draws.size(); ++p) {
          const int16_t* b = &s.bounds[4 * p];
          const uint64_t nx = uint64_t(b[2] / int(plan.tile_w) - b[0] / int(plan.tile_w) + 1);
          const uint64_t ny = uint64_t(b[3] / int(plan.tile_h) - b[1] / int(plan.tile_h) + 1);
          entries += nx * ny;
        }
      headers = plan.tiles * header_bytes;
    } else {
      for (const Subpass& s : subpasses_)
        for (size_t p = 0; p < s.draws.size(); ++p) {
          const int16_t* b = &s.bounds[4 * p];
          for (int side = 16;; side *= 2) {
            const uint64_t n = uint64_t(b[2] / side - b[0] / side + 1) * uint64_t(b[3] / side - b[1] / side + 1);
            if (n <= 4 || side >= 4096) {
              entries += n;
              break;
            }
          }
        }
      headers = 64;
      for (uint64_t side = 16; side <= 4096; side *= 2) headers += ((width_ + side - 1) / side) * ((height_ + side - 1) / side) * header_bytes;
    }
    return entries * entry_bytes + headers;
  }

  // Writes one attachment (or its resolve target at `samples` = 1) through compression and TE.
  void store(const Texture* tex, const PassAttachment& a, uint32_t samples, Traffic category, PassCost& cost) {
    const uint64_t raw = uint64_t(width_) * height_ * a.bytes_per_sample * samples;
    if (!tex) {
      cost.add_write(category, raw);
      return;
    }
    std::unique_ptr<Compressor> c = make_compressor(cfg_.s(a.depth ? "compression.depth" : "compression.colour"));
    if (c && !c->applies(samples)) c.reset();
    const bool te = cfg_.b("compression.transaction_elimination") && !a.depth && samples == 1;
    std::vector<uint32_t>* crcs = te ? &te_history_[desc_.name + "/" + a.desc->name + "/" + std::to_string(category == Traffic::Resolve)] : nullptr;
    // A resolve target is written whole; an attachment at the view the pass rendered to.
    const bool view = category != Traffic::Resolve;
    const SurfaceWrite w = surface_write(*tex, width_, height_, c.get(), crcs, uint32_t(cfg_.i("compression.te_block_px")),
                                         nullptr, view ? a.desc->level : 0, view ? a.desc->layer : 0);
    cost.add_write(category, w.payload_bytes);
    cost.add_write(Traffic::CompressionMetadata, w.metadata_bytes);
    cost.te_blocks += w.te_blocks;
    cost.te_skipped_blocks += w.te_skipped;
  }

  std::string kind_;
  std::unique_ptr<TileSizer> sizer_;
  std::map<std::string, std::vector<uint32_t>> te_history_;  // last CRCs per pass/attachment, across frames
};

}  // namespace

void register_tbr_models() {
  register_arch_model("tbr/fast", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbr"); });
  register_arch_model("tbdr/fast", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbdr"); });
  register_arch_model("tbr/detailed", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbr"); });
  register_arch_model("tbdr/detailed", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbdr"); });
}

}  // namespace tessera::arch
