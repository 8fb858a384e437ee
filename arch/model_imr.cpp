// The immediate-mode model: primitives in submission order, attachments in DRAM behind ROP caches and
// L2, Hi-Z and early Z, fast clears and colour compression computed from the data. The direct-rendering
// parts are also used by tile-based GPUs for passes they render straight to memory (turnip "sysmem").
#include <algorithm>
#include <cmath>

#include "model_parts.h"

namespace tessera::arch {

void ObservingModel::sum_kills(const std::vector<FragTile>& frag, PassCost& cost) const {
  for (const FragTile& f : frag) {
    cost.kills += f.kills;
    cost.modelled_fragments_shaded += f.modelled_shaded;
  }
}

double ObservingModel::cost_geometry_direct(const PassRecord& r, PassCost& cost, double repeat) const {
  const Counters& c = r.counters;
  cost.add_read(Traffic::Index, uint64_t(std::llround(double(c.vertices_fetched) * 4.0 * repeat)));
  cost.add_read(Traffic::Vertex, uint64_t(std::llround(double(c.vertices_shaded) * mean_vertex_input_bytes() * repeat)));
  const double alu_rate = double(cfg_.i("core.shader_cores")) * double(cfg_.i("core.fp32_fma_per_clk"));
  const double vs = double(c.vertices_shaded) * mean_vs_cost().alu_ops * repeat / alu_rate;
  const double setup = double(c.primitives_in) * repeat / cfg_.f("raster.primitives_per_clk");
  cost.units["shader"].busy_cycles += vs;
  cost.units["setup"].busy_cycles += setup;
  return std::max(vs, setup);
}

void ObservingModel::cost_direct_attachments(const PassRecord& r, const std::vector<FragTile>& frag, PassCost& cost,
                                             uint64_t& onchip_r, uint64_t& onchip_w) const {
  const std::vector<PassAttachment> atts = pass_attachments(r);
  const uint64_t pixels = uint64_t(width_) * height_;
  const bool fast_clear = cfg_.b("compression.fast_clear");
  const uint64_t rop_partitions = uint64_t(cfg_.i("cache.rop_partitions"));
  uint32_t used = 0;
  for (const PassAttachment& a : atts) used += a.used;
  // Render targets share L2 with each other and with textures.
  const double l2_share = double(cfg_.i("cache.l2_bytes")) / double(used + 1);
  uint64_t covered = 0;
  for (const FragTile& f : frag) covered += f.covered;
  for (size_t ai = 0; ai < atts.size(); ++ai) {
    const PassAttachment& a = atts[ai];
    if (!a.used) continue;
    const uint64_t B = a.bytes_per_px();  // the N-sample surface lives in DRAM
    const uint64_t rop_bytes = uint64_t(cfg_.i(a.depth ? "cache.depth_bytes" : "cache.colour_bytes")) * rop_partitions;
    // Clears: metadata only with fast clears, else the whole surface.
    const bool cleared_fast = a.desc->load == LoadOp::Clear && fast_clear;
    if (a.desc->load == LoadOp::Clear) {
      if (fast_clear) cost.add_write(Traffic::CompressionMetadata, (pixels * B + 255) / 256);
      else cost.add_write(Traffic::AttachmentStore, pixels * B);
    }
    // Writes through the ROP cache: a raster tile whose footprint fits is written back once per pixel,
    // otherwise every fragment writes through to L2.
    uint64_t distinct = 0, stream = 0, reads = 0;
    for (size_t t = 0; t < frag.size(); ++t) {
      const FragTile& f = frag[t];
      const uint64_t frags = a.depth ? f.depth_passed : f.modelled_shaded;
      if (frags == 0 && !(a.depth && f.rasterized)) continue;
      const uint64_t touched = frags ? f.covered : 0;
      distinct += touched * B;
      stream += (f.covered * B <= rop_bytes ? touched : frags) * B;
      onchip_w += frags * B;
      // Reads of the old value: depth tests always, colour only when blending; a fast-cleared surface
      // reads its metadata instead.
      const bool blends = t < raster_tiles_.size() && raster_tiles_[t] && raster_tiles_[t]->counters.blend_ops;
      if (!cleared_fast && (a.depth || blends)) reads += f.covered * B;
      onchip_r += (a.depth ? f.rasterized : (blends ? frags : 0)) * B;
    }
    // L2 absorbs re-writes while the surface fits in its share.
    double written = double(distinct);
    if (double(distinct) > l2_share && stream > distinct)
      written += double(stream - distinct) * (1.0 - l2_share / double(distinct));
    // Compression ratio from the final surface's data.
    double ratio = 1.0;
    const std::string comp = cfg_.s(a.depth ? "compression.depth" : "compression.colour");
    std::unique_ptr<Compressor> c = make_compressor(comp);
    if (c && dev_ && c->applies(a.samples) && distinct > 0) {
      const Texture& tex = dev_->texture(a.desc->texture);
      const SurfaceWrite w = surface_write(tex, width_, height_, c.get(), nullptr, 16);
      const uint64_t raw = uint64_t(std::min(width_, tex.width())) * std::min(height_, tex.height()) * tex.texel_bytes() * tex.samples();
      if (raw) ratio = double(w.payload_bytes) / double(raw);
      cost.add_write(Traffic::CompressionMetadata, uint64_t(double(w.metadata_bytes) * double(distinct) / double(pixels * B)));
    }
    cost.add_write(Traffic::AttachmentStore, uint64_t(std::llround(written * ratio)));
    cost.add_read(Traffic::AttachmentLoad, uint64_t(std::llround(double(reads) * ratio)));
    // Subpass input attachments: read once per reading subpass at the covered pixels.
    for (const SubpassDesc& s : desc_.subpasses)
      for (int in : s.inputs)
        if (size_t(in) == ai) cost.add_read(Traffic::AttachmentLoad, uint64_t(std::llround(double(covered * B) * ratio)));
    // Explicit resolve at the pass end: N samples read, one written.
    if (a.desc->resolve_to != kNoResource) {
      cost.add_read(Traffic::Resolve, pixels * B);
      cost.add_write(Traffic::Resolve, pixels * a.bytes_per_sample);
    }
  }
}

void ObservingModel::cost_compute(const PassRecord& r, PassCost& cost) {
  const double alu_rate = double(cfg_.i("core.shader_cores")) * double(cfg_.i("core.fp32_fma_per_clk"));
  const double shader = double(r.counters.invocations) * double(cfg_.i("model.default_cs_alu_ops")) / alu_rate;
  cost.units["shader"].busy_cycles += shader;
  cost_textures(cost);
  finish_timing(cost, std::max(shader, dram_cycles(cost.dram_total_bytes())));
  add_energy(cost, 0, 0);
}

namespace {

class ImrModel final : public ObservingModel {
 public:
  using ObservingModel::ObservingModel;
  std::string name() const override { return "imr/" + cfg_.s("model.fidelity"); }

 protected:
  void cost_pass(const PassRecord& r, PassCost& cost) override {
    cost.mode = "imr";
    if (r.kind == PassKind::Compute) return cost_compute(r, cost);
    std::vector<FragTile> frag = fragment_tiles(r);
    sum_kills(frag, cost);
    const double geometry = cost_geometry_direct(r, cost);
    uint64_t onchip_r = 0, onchip_w = 0;
    cost_direct_attachments(r, frag, cost, onchip_r, onchip_w);
    cost_textures(cost);
    const double fragments = fragment_cycles(r, frag, cost);
    // Geometry, fragments and memory overlap on an IMR: the slowest bounds the pass. The shader cores
    // serve both vertex and fragment work.
    const double composed = std::max({geometry, fragments, cost.units["shader"].busy_cycles, dram_cycles(cost.dram_total_bytes())});
    finish_timing(cost, composed);
    uint64_t tex_bytes = 0;
    for (const auto& t : raster_tiles_)
      if (t && t->texture) tex_bytes += t->texture->bytes_read;
    add_energy(cost, onchip_r + tex_bytes, onchip_w);
  }
};

}  // namespace

void register_imr_models() {
  register_arch_model("imr/fast", [](const ArchConfig& c) { return std::make_unique<ImrModel>(c); });
}

}  // namespace tessera::arch
