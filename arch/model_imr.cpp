// The immediate-mode model: primitives in submission order, attachments in DRAM behind ROP caches and
// L2, Hi-Z and early Z, fast clears and colour compression computed from the data. The direct-rendering
// parts are also used by tile-based GPUs for passes they render straight to memory (turnip "sysmem").
#include <algorithm>
#include <bit>
#include <cmath>
#include <set>

#include "fast_inputs_codec.h"
#include "model_parts.h"
#include "sim/common.h"

namespace tessera::arch {

void ObservingModel::sum_kills(const std::vector<FragTile>& frag, PassCost& cost) const {
  for (const FragTile& f : frag) {
    cost.kills += f.kills;
    cost.modelled_fragments_shaded += f.modelled_shaded;
  }
}

double ObservingModel::cost_geometry_direct(const PassRecord& r, PassCost& cost, double repeat) const {
  const Counters& c = r.counters;
  const double shaded = vertices_shaded(r);
  // Without the draws' fetch streams (no device attached), the rule: 4 B per index fetched and every
  // shaded vertex's attributes, each byte once through L2. With them, charge_geometry_fetch costs the
  // stream (replayed through L2 in the detailed fidelity, the footprint rule in the fast one).
  if (!fetch_.known) {
    cost.add_read(Traffic::Index, uint64_t(std::llround(double(c.vertices_fetched) * 4.0 * repeat)));
    cost.add_read(Traffic::Vertex, uint64_t(std::llround(shaded * mean_vertex_input_bytes() * repeat)));
  }
  const double alu_rate = double(cfg_.i("core.shader_cores")) * double(cfg_.i("core.fp32_fma_per_clk"));
  const double vs = shaded * mean_vs_cost().alu_ops * repeat / alu_rate;
  const double setup = double(c.primitives_in) * repeat / cfg_.f("raster.primitives_per_clk");
  cost.units["shader"].busy_cycles += vs;
  cost.units["setup"].busy_cycles += setup;
  return std::max(vs, setup);
}

void ObservingModel::cost_direct_attachments(const PassRecord& r, const std::vector<FragTile>& frag, PassCost& cost,
                                             uint64_t& onchip_r, uint64_t& onchip_w) {
  const std::vector<PassAttachment> atts = pass_attachments(r);
  const uint64_t pixels = uint64_t(width_) * height_;
  const bool fast_clear = cfg_.b("compression.fast_clear");
  const uint64_t rop_partitions = uint64_t(cfg_.i("cache.rop_partitions"));
  uint64_t covered = 0;
  for (const FragTile& f : frag) covered += f.covered;
  // Draw sampling: the detailed render-target caches see only the sampled draws' touches; each
  // attachment's bytes are estimated per stratum from the sampled draws' parts, and the interval is of
  // the pass's attachment bytes (the draws' parts summed over attachments, one sample for all).
  const bool draw_sampled = detailed_ && r.pixels && !r.pixels->rasterized.empty() && plan_draw_sample();
  std::vector<double> unit_bytes(draw_sampled ? draw_units_.plan.sampled.size() : 0, 0.0);
  for (size_t ai = 0; ai < atts.size(); ++ai) {
    const PassAttachment& a = atts[ai];
    if (!a.used) continue;
    const uint64_t B = a.bytes_per_px();  // the N-sample surface lives in DRAM
    // The ROP caches of all partitions together (lines are spread over partitions by address).
    const uint64_t rop_bytes = uint64_t(cfg_.i(a.depth ? "cache.depth_bytes" : "cache.colour_bytes")) * rop_partitions;
    // Clears: metadata only with fast clears, else the whole surface.
    const bool cleared_fast = a.desc->load == LoadOp::Clear && fast_clear;
    if (a.desc->load == LoadOp::Clear) {
      if (fast_clear) cost.add_write(Traffic::CompressionMetadata, (pixels * B + 255) / 256);
      else cost.add_write(Traffic::AttachmentStore, pixels * B);
    }
    // Per raster tile: the pixels touched, the compulsory reads of old values (depth tests always,
    // colour when blending, nothing from a fast-cleared surface) and the re-touches of pixels already
    // touched in this pass (overdraw). Depth is touched by every fragment Hi-Z/LRZ did not kill, colour
    // by every shaded (kept) fragment; early-Z-killed fragments read depth but write nothing.
    // With subpasses, only the fragments of the subpasses that write this attachment.
    const bool by_subpass = ai < target_frag_.size();
    const std::vector<FragTile>& af = by_subpass ? target_frag_[ai].frag.tiles : frag;
    const PixelCounts* apx = by_subpass ? &target_frag_[ai].frag.pixels : r.pixels.get();
    // The fast rule's surface bytes are whole ROP lines: a line holds a block of 2^k pixels (as the
    // detailed replay lays them out), and a pass writes back every line a fragment touched, however few
    // of its pixels, and reads (where the old value is needed) every such line once.
    const uint64_t rop_line = uint64_t(cfg_.i("cache.rop_line_bytes"));
    const int shape = std::min(FragTile::kBlockShapes - 1, std::countr_zero(std::bit_floor(std::max<uint64_t>(1, rop_line / B))));
    const uint64_t block_bytes = std::max<uint64_t>(1, (B + rop_line - 1) / rop_line) * rop_line;
    // Re-touches within a subpass: the replay gives a block's touches to the first primitives whose
    // bounds cover it, so a line's next touch comes after what the primitives in between swept; it
    // misses where that is more than the ROP cache and L2 share hold (far_primitive_pairs). A later
    // subpass touches a line again only after the earlier subpass touched the whole attachment: those
    // re-touches miss as the attachment's footprint does.
    const std::vector<std::array<std::array<uint64_t, FragTile::kBlockShapes>, 2>>* crossing =
        by_subpass && !target_frag_[ai].crossing_blocks.empty() ? &target_frag_[ai].crossing_blocks : nullptr;
    uint64_t distinct = 0, line_bytes = 0, line_reads = 0, cross_w = 0, cross_r = 0, retouch_w = 0, retouch_r = 0;
    std::vector<uint64_t> tile_retouch(af.size(), 0);
    for (size_t t = 0; t < af.size(); ++t) {
      const FragTile& f = af[t];
      const bool need_old = a.depth || f.blend_ops != 0;
      const uint64_t blocks = f.touched_blocks[a.depth ? 1 : 0][shape];
      line_bytes += blocks * block_bytes;
      if (!cleared_fast && need_old) line_reads += blocks * block_bytes;
      if (crossing) {
        const uint64_t again = (*crossing)[t][a.depth ? 1 : 0][shape] * block_bytes;
        cross_w += again;
        if (need_old) cross_r += again;
      }
      const uint64_t killed_early = a.depth ? f.kills.hiz + f.kills.lrz : 0;
      const uint64_t touches = a.depth ? (f.rasterized > killed_early ? f.rasterized - killed_early : 0) : f.modelled_shaded;
      if (touches == 0) continue;
      const bool blends = f.blend_ops != 0;
      distinct += f.covered * B;
      const uint64_t re = touches > f.covered ? (touches - f.covered) * B : 0;
      tile_retouch[t] = re;
      retouch_w += re;
      if (need_old) retouch_r += re;
      onchip_w += (a.depth ? f.depth_passed : f.modelled_shaded) * B;
      onchip_r += (a.depth ? f.rasterized : (blends ? f.modelled_shaded : 0)) * B;
    }
    // Each target's part of the L2 every client shares.
    const uint64_t l2_share = this->l2_share(ai < l2_targets_.size() ? l2_targets_[ai] : kNoClient);
    double written = 0.0, read = 0.0;
    if (detailed_ && r.pixels && !r.pixels->rasterized.empty()) {
      const TargetTraffic tt = simulate_target(a, af, *apx, by_subpass ? &target_frag_[ai].epochs : nullptr, cleared_fast,
                                               rop_bytes, l2_share, draw_sampled ? &draw_units_ : nullptr);
      written = tt.write_bytes, read = tt.read_bytes;
      if (draw_sampled) {
        const sampling::Plan& plan = draw_units_.plan;
        if (plan.sample_size() < plan.sampled.size()) {  // every draw sampled: the replay's own sums, exact
          written = sampling::estimate_total(plan, tt.unit_write).total + tt.rest_write;
          read = sampling::estimate_total(plan, tt.unit_read).total + tt.rest_read;
        }
        for (size_t u = 0; u < unit_bytes.size(); ++u) unit_bytes[u] += tt.unit_write[u] + tt.unit_read[u];
      }
      cost.caches[a.depth ? "rop_depth" : "rop_colour"] += tt.rop;
      cost.caches["l2_targets"] += tt.l2;
    } else if (distinct) {
      // A later subpass's re-touch misses the ROP cache and the L2 share with the probability that its
      // line was evicted (footprint larger than the cache: 1 - capacity / footprint each); a miss costs
      // the dirty line's write-back and, where the old value is needed, its refill.
      const double S = double(line_bytes);
      const double miss = S > 0 ? (1.0 - std::min(1.0, double(rop_bytes) / S)) * (1.0 - std::min(1.0, double(l2_share) / S)) : 0.0;
      // Within-subpass re-touches: each cost tile's re-touches at its share of far primitive pairs; all
      // re-touches less a later subpass's (charged with the footprint miss), in proportion.
      std::vector<uint64_t> retouch_px(af.size(), 0);
      for (size_t t = 0; t < af.size(); ++t) retouch_px[t] = tile_retouch[t] / B;
      const std::vector<double> far =
          far_primitive_pairs(by_subpass ? &target_frag_[ai].epochs : nullptr, a, rop_bytes, l2_share, retouch_px);
      double far_w = 0.0, far_r = 0.0;
      for (size_t t = 0; t < af.size(); ++t) {
        const double x = double(tile_retouch[t]) * far[t];
        far_w += x;
        if (a.depth || af[t].blend_ops != 0) far_r += x;
      }
      const double near_share_w = retouch_w ? double(retouch_w > cross_w ? retouch_w - cross_w : 0) / double(retouch_w) : 0.0;
      const double near_share_r = retouch_r ? double(retouch_r > cross_r ? retouch_r - cross_r : 0) / double(retouch_r) : 0.0;
      written = S + far_w * near_share_w + double(cross_w) * miss;
      read = double(line_reads) + far_r * near_share_r + double(cross_r) * miss;
    }
    // Compression ratio from the final surface's data.
    double ratio = 1.0;
    const std::string comp = cfg_.s(a.depth ? "compression.depth" : "compression.colour");
    std::unique_ptr<Compressor> c = make_compressor(comp);
    if (c && dev_ && c->applies(a.samples) && distinct > 0) {
      const Texture& tex = dev_->texture(a.desc->texture);
      // Over the blocks the pass touched (the untouched, fast-cleared rest compresses best but is never
      // written); metadata once per touched block.
      const PixelCounts* touched = apx && !apx->rasterized.empty() ? apx : nullptr;
      const SurfaceWrite w = write_surface(tex, width_, height_, c.get(), nullptr, 16, touched, a.desc->level, a.desc->layer);
      if (w.raw_bytes) ratio = double(w.payload_bytes) / double(w.raw_bytes);
      cost.add_write(Traffic::CompressionMetadata, w.metadata_bytes);
      record_direct_store(a, w, pixels * B);
    } else if (distinct > 0) {
      stored_surfaces_.erase(a.desc->texture);  // written uncompressed: later reads are raw
    }
    cost.add_write(Traffic::AttachmentStore, uint64_t(std::llround(written * ratio)));
    cost.add_read(Traffic::AttachmentLoad, uint64_t(std::llround(read * ratio)));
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
  if (draw_sampled) {
    const sampling::Plan& plan = draw_units_.plan;
    PassCost::DrawSampling& ds = cost.draw_sampling;
    ds.on = true;
    ds.rate = cfg_.f("model.draw_sampling_rate");
    ds.draws = plan.sampled.size();
    ds.draws_sampled = plan.sample_size();
    for (uint64_t n : plan.population) ds.strata += n != 0;
    // Before compression (the ratio of each surface is known exactly, the sample's spread is not).
    ds.dram_bytes_ci95 = ds.draws_sampled < ds.draws ? sampling::estimate_total(plan, unit_bytes).ci95 : 0.0;
  }
}

std::vector<double> ObservingModel::far_primitive_pairs(const std::vector<uint8_t>* epochs, const PassAttachment& a,
                                                        uint64_t rop_bytes, uint64_t l2_bytes,
                                                        const std::vector<uint64_t>& retouch_px) const {
  const uint64_t B = a.bytes_per_px();
  const uint32_t rop_line = uint32_t(cfg_.i("cache.rop_line_bytes"));
  const uint32_t block_px = uint32_t(std::bit_floor(std::max<uint64_t>(1, rop_line / B)));
  const uint64_t lines_per_block = std::max<uint64_t>(1, (B + rop_line - 1) / rop_line);
  const uint32_t bw = 1u << ((std::countr_zero(block_px) + 1) / 2), bh = block_px / bw;
  const uint32_t bx = (width_ + bw - 1) / bw, by = (height_ + bh - 1) / bh;
  auto each_bounds = [&](auto&& f) {
    for (size_t e = 0; e < subpasses_.size(); ++e) {
      if (epochs && (e >= epochs->size() || !(*epochs)[e])) continue;
      const std::vector<int16_t>& b = subpasses_[e].bounds;
      for (size_t p = 0; p + 3 < b.size(); p += 4) {
        const int x0 = std::max<int>(0, b[p]), y0 = std::max<int>(0, b[p + 1]);
        const int x1 = std::min<int>(int(width_) - 1, b[p + 2]), y1 = std::min<int>(int(height_) - 1, b[p + 3]);
        if (x1 < x0 || y1 < y0) continue;
        f(uint32_t(x0) / bw, uint32_t(x1) / bw, uint32_t(y0) / bh, uint32_t(y1) / bh);
      }
    }
  };
  // The swept lines come in runs: a bounds' row of blocks is consecutive lines (the replay numbers
  // blocks row by row); the run a swept line lies in, length-weighted (h rows of w blocks: w).
  double run_squares = 0.0, run_lines = 0.0;
  each_bounds([&](uint32_t xb0, uint32_t xb1, uint32_t yb0, uint32_t yb1) {
    const double w = double(xb1 - xb0 + 1) * double(lines_per_block), h = double(yb1 - yb0 + 1);
    run_squares += h * w * w, run_lines += h * w;
  });
  const double run = run_lines > 0.0 ? run_squares / run_lines : 1.0;
  // Miss probability by distance (in blocks), tabulated until it reaches 1 (it grows with the distance).
  std::vector<double> p_of;
  bool saturated = false;
  const uint32_t rop_ways = uint32_t(cfg_.i("cache.rop_ways")), l2_line = uint32_t(cfg_.i("cache.l2_line_bytes"));
  const uint32_t l2_ways = uint32_t(cfg_.i("cache.l2_ways"));
  auto miss_at = [&](uint64_t d) {
    while (!saturated && p_of.size() <= d) {
      p_of.push_back(pair_miss_probability(p_of.size() * lines_per_block, rop_bytes, rop_line, rop_ways, l2_bytes, l2_line, l2_ways, run));
      saturated = p_of.back() >= 1.0;
    }
    return d < p_of.size() ? p_of[d] : 1.0;
  };
  // The bounds' blocks in submission order (each bounds row by row); each block's cost tile (that of its
  // first pixel).
  std::vector<uint64_t> stream;
  each_bounds([&](uint32_t xb0, uint32_t xb1, uint32_t yb0, uint32_t yb1) {
    for (uint32_t yb = yb0; yb <= yb1; ++yb)
      for (uint32_t xb = xb0; xb <= xb1; ++xb) stream.push_back(uint64_t(yb) * bx + xb);
  });
  std::vector<uint32_t> tile_of(size_t(bx) * by);
  for (uint32_t yb = 0; yb < by; ++yb)
    for (uint32_t xb = 0; xb < bx; ++xb)
      tile_of[size_t(yb) * bx + xb] = grid_.tile_of(std::min(xb * bw, width_ - 1), std::min(yb * bh, height_ - 1));
  // Pairs per tile and level: a block's (l+2)-th primitive after its (l+1)-th is a pair of level l.
  constexpr uint32_t kLevels = 16;  // deeper re-touches of a block are rare; they take the levels' mean
  std::vector<uint8_t> level(size_t(bx) * by, 0);
  std::vector<std::array<double, kLevels>> pairs(grid_.tiles()), missed(grid_.tiles());
  for (auto& x : pairs) x.fill(0.0);
  for (auto& x : missed) x.fill(0.0);
  std::vector<uint8_t> seen(size_t(bx) * by, 0);
  for (uint64_t k : stream) {
    if (seen[k] && level[k] < kLevels) pairs[tile_of[k]][level[k]++] += 1.0;
    seen[k] = 1;
  }
  // A tile's re-touches in blocks take the levels in order (every first pair, then every second, ...):
  // w[t][l] of level l. The primitives over a block past the levels taken touch nothing in the replay
  // (the block's touches are spent), so they leave the stream the distances are counted on.
  std::vector<std::array<double, kLevels>> taken(grid_.tiles());
  std::vector<uint8_t> depth(grid_.tiles(), 0);
  for (size_t t = 0; t < taken.size(); ++t) {
    taken[t].fill(0.0);
    double left = t < retouch_px.size() ? double(retouch_px[t]) / double(block_px) : 0.0;
    for (uint32_t l = 0; l < kLevels && left > 0.0 && pairs[t][l] > 0.0; ++l) {
      taken[t][l] = std::min(left, pairs[t][l]);
      left -= taken[t][l];
      depth[t] = uint8_t(l + 1);
    }
  }
  std::vector<uint64_t> kept;
  kept.reserve(stream.size());
  std::fill(level.begin(), level.end(), 0);
  std::fill(seen.begin(), seen.end(), 0);
  for (uint64_t k : stream) {
    if (seen[k] && level[k] >= depth[tile_of[k]]) continue;
    if (seen[k]) ++level[k];
    seen[k] = 1;
    kept.push_back(k);
  }
  // A pair's distance: the LRU stack distance of its later access in what is left, the distinct blocks
  // the primitives in between touched.
  const std::vector<uint32_t> dist = stack_distances(kept);
  std::fill(level.begin(), level.end(), 0);
  for (size_t i = 0; i < kept.size(); ++i) {
    const uint64_t k = kept[i];
    if (dist[i] == kColdDistance) continue;
    missed[tile_of[k]][level[k]++] += miss_at(dist[i]);
  }
  std::vector<double> far(grid_.tiles(), 0.0);
  for (size_t t = 0; t < far.size(); ++t) {
    double sum = 0.0, miss = 0.0;
    for (uint32_t l = 0; l < depth[t]; ++l) sum += taken[t][l], miss += taken[t][l] * missed[t][l] / pairs[t][l];
    far[t] = sum > 0.0 ? miss / sum : 0.0;
  }
  return far;
}

bool ObservingModel::plan_draw_sample() {
  if (!sampled_ || cfg_.f("model.draw_sampling_rate") <= 0.0) return false;
  // Units: the draws of each flush (draw indices restart with every subpass's flush), in order; stratum:
  // the unit's primitives, log2 classes.
  DrawUnits& u = draw_units_;
  u.first.clear();
  std::vector<uint64_t> prims;
  for (const Subpass& s : subpasses_) {
    u.first.push_back(uint32_t(prims.size()));
    uint32_t n = 0;
    for (uint32_t d : s.draws) n = std::max(n, d + 1);
    prims.resize(prims.size() + n, 0);
    for (uint32_t d : s.draws) ++prims[u.first.back() + d];
  }
  if (prims.empty()) return false;
  std::vector<uint32_t> strata(prims.size());
  for (size_t i = 0; i < prims.size(); ++i) strata[i] = sampling::draw_stratum(prims[i]);
  // Seeded like the tile sample (another constant, so the two samples are independent).
  const uint64_t seed = uint64_t(cfg_.i("model.sampling_seed")) * 0x100000001B3ull + uint64_t(frame_index_) * 4096 +
                        passes_.size() + 0x5DEECE66Dull;
  u.plan = sampling::plan_stratified(strata, cfg_.f("model.draw_sampling_rate"), seed);
  return true;
}

void ObservingModel::record_direct_store(const PassAttachment& a, const SurfaceWrite& w, uint64_t surface_raw_bytes) {
  if (w.raw_bytes == 0 || surface_raw_bytes == 0) return;
  // The surface as a later pass reads it: the blocks this pass wrote at their payload; the others hold
  // a clear (no payload: the metadata says "clear", with fast clears or a constant-compressed clear) or,
  // when loaded, what they held before (the previous record's ratio, raw without one). Metadata exists
  // for every block at the touched blocks' rate.
  const double untouched = double(surface_raw_bytes - std::min(surface_raw_bytes, w.raw_bytes));
  const double old_ratio = a.desc->load == LoadOp::Load ? stored_ratio(a.desc->texture).payload_per_raw : 0.0;
  StoredSurface s;
  s.payload_per_raw = (double(w.payload_bytes) + untouched * old_ratio) / double(surface_raw_bytes);
  s.metadata_per_raw = double(w.metadata_bytes) / double(w.raw_bytes);
  stored_surfaces_[a.desc->texture] = s;
}

std::vector<ObservingModel::TargetDemand> ObservingModel::direct_target_demand(const PassRecord& r,
                                                                             const std::vector<FragTile>& frag) const {
  const std::vector<PassAttachment> atts = pass_attachments(r);
  std::vector<TargetDemand> out(atts.size());
  for (size_t ai = 0; ai < atts.size(); ++ai) {
    const PassAttachment& a = atts[ai];
    if (!a.used) continue;
    // As cost_direct_attachments counts them: the covered pixels of the tiles the target is touched in
    // (distinct), and every touch (overdraw re-touches the same lines).
    for (const FragTile& f : ai < target_frag_.size() ? target_frag_[ai].frag.tiles : frag) {
      const uint64_t killed_early = a.depth ? f.kills.hiz + f.kills.lrz : 0;
      const uint64_t touches = a.depth ? (f.rasterized > killed_early ? f.rasterized - killed_early : 0) : f.modelled_shaded;
      if (!touches) continue;
      out[ai].footprint += double(f.covered * a.bytes_per_px());
      out[ai].accessed += double(std::max(touches, f.covered) * a.bytes_per_px());
    }
  }
  return out;
}

void ObservingModel::subpass_target_fragments(const PassRecord& r) {
  if (targets_done_) return;
  targets_done_ = true;
  target_frag_.clear();
  if (desc_.subpasses.size() < 2) return;
  const bool record = fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Record && !detailed_;
  // A fast re-cost has no quads or pixel planes: what the recording computed below.
  std::vector<TargetGroup> loaded;
  const uint64_t loaded_attachments = targets_blob_ ? decode_targets(*targets_blob_, grid_.tiles(), fast_where(), loaded) : 0;
  if (targets_blob_ ? loaded_attachments == 0 : !r.pixels || r.pixels->rasterized.empty()) {
    if (record) fast_inputs_->put(fast_pass_, fast_targets_key(fast_key_), encode_targets(0, {}));
    return;
  }
  if (targets_blob_ && loaded_attachments != r.attachments.size())
    throw InputError(fast_where() + ": per-attachment fragments for another number of attachments");
  size_t next_loaded = 0;
  std::vector<size_t> group_first;  // record: the first attachment of each group, in order
  std::vector<QuadStreamSink*> sinks;
  for (size_t i = 0; i < quad_sinks_.size(); ++i) sinks.push_back(quad_sink_used_[i] ? quad_sinks_[i].get() : nullptr);
  target_frag_.resize(r.attachments.size());
  // Attachments written by the same subpasses (a G-buffer's targets) share one resolve.
  std::map<std::vector<uint8_t>, size_t> first;
  for (size_t ai = 0; ai < target_frag_.size(); ++ai) {
    std::vector<uint8_t>& epochs = target_frag_[ai].epochs;
    epochs.assign(subpasses_.size(), 0);
    for (size_t e = 0; e < subpasses_.size(); ++e) {
      const uint32_t sp = subpasses_[e].index;
      if (sp >= desc_.subpasses.size()) continue;
      const SubpassDesc& d = desc_.subpasses[sp];
      epochs[e] = d.depth_stencil == int(ai) || std::find(d.colors.begin(), d.colors.end(), int(ai)) != d.colors.end();
    }
    auto [it, fresh] = first.emplace(epochs, ai);
    if (!fresh) {
      target_frag_[ai].frag = target_frag_[it->second].frag;
      target_frag_[ai].crossing_blocks = target_frag_[it->second].crossing_blocks;
      continue;
    }
    if (targets_blob_) {
      if (next_loaded == loaded.size()) throw InputError(fast_where() + ": fewer per-attachment fragment groups than the pass has");
      target_frag_[ai].frag.tiles = std::move(loaded[next_loaded].tiles);
      target_frag_[ai].crossing_blocks = std::move(loaded[next_loaded].crossing);
      ++next_loaded;
      continue;
    }
    group_first.push_back(ai);  // its vectors are final after the loop
    target_frag_[ai].frag = resolve_epoch_fragments(grid_, sinks, hsr_, epochs);
    if (detailed_) continue;  // the replay sees each touch in order
    // Fast fidelity: each of these subpasses alone, for the lines two of them touch.
    std::set<uint32_t> writers;
    for (size_t e = 0; e < subpasses_.size(); ++e)
      if (epochs[e]) writers.insert(subpasses_[e].index);
    if (writers.size() < 2) continue;
    auto& crossing = target_frag_[ai].crossing_blocks;
    crossing.assign(grid_.tiles(), {});
    for (uint32_t sp : writers) {
      std::vector<uint8_t> one(subpasses_.size(), 0);
      for (size_t e = 0; e < subpasses_.size(); ++e) one[e] = epochs[e] && subpasses_[e].index == sp;
      const SubsetFragments alone = resolve_epoch_fragments(grid_, sinks, hsr_, one);
      for (size_t t = 0; t < crossing.size(); ++t)
        for (int d = 0; d < 2; ++d)
          for (int k = 0; k < FragTile::kBlockShapes; ++k) crossing[t][d][k] += alone.tiles[t].touched_blocks[d][k];
    }
    const std::vector<FragTile>& all = target_frag_[ai].frag.tiles;
    for (size_t t = 0; t < crossing.size(); ++t)
      for (int d = 0; d < 2; ++d)
        for (int k = 0; k < FragTile::kBlockShapes; ++k) crossing[t][d][k] -= all[t].touched_blocks[d][k];
  }
  if (targets_blob_ && next_loaded != loaded.size())
    throw InputError(fast_where() + ": more per-attachment fragment groups than the pass has");
  if (record) {
    std::vector<TargetGroupRef> refs;
    for (size_t ai : group_first) refs.emplace_back(&target_frag_[ai].frag.tiles, &target_frag_[ai].crossing_blocks);
    fast_inputs_->put(fast_pass_, fast_targets_key(fast_key_), encode_targets(target_frag_.size(), refs));
  }
}

ObservingModel::BufferDemand ObservingModel::begin_direct_l2(const PassRecord& r, const std::vector<FragTile>& frag,
                                                             PassCost& cost) {
  const BufferDemand buffers = buffer_demand(r, &frag);
  subpass_target_fragments(r);
  l2_.clear();
  double tex_sent = 0;
  const double tex = texture_footprint_bytes(&tex_sent);
  l2_tex_ = l2_.add(tex, tex_sent);
  l2_buf_ = l2_.add(buffers.l2_footprint(), buffers.l2_accessed());
  l2_targets_.clear();
  for (const TargetDemand& t : direct_target_demand(r, frag)) l2_targets_.push_back(l2_.add(t.footprint, t.accessed));
  // Vertex and index fetch (charged before) and stores stream through L2: each byte once.
  // (Detailed fidelity: access by access, as two clients of their distinct and accessed lines.)
  if (!add_geometry_l2(1.0)) {
    const double geometry = double(cost.dram_bytes[int(Traffic::Index)] + cost.dram_bytes[int(Traffic::Vertex)]);
    l2_.add(geometry, geometry);
  }
  // (Addressed buffer writes are in the buffers' client.)
  const double writes = buffers.unaddressed_written + double(r.counters.texture_bytes_written);
  l2_.add(writes, writes);
  l2_.solve(double(cfg_.i("cache.l2_bytes")));
  charge_geometry_fetch(cost, 1.0);
  return buffers;
}

ObservingModel::TargetTraffic ObservingModel::simulate_target(const PassAttachment& a, const std::vector<FragTile>& frag,
                                                              const PixelCounts& px, const std::vector<uint8_t>* epochs,
                                                              bool cleared_fast, uint64_t rop_bytes, uint64_t l2_bytes,
                                                              const DrawUnits* units) const {
  TargetTraffic out;
  const uint32_t W = px.width, H = px.height;
  const uint64_t B = a.bytes_per_px();
  const uint32_t rop_line = uint32_t(cfg_.i("cache.rop_line_bytes")), l2_line = uint32_t(cfg_.i("cache.l2_line_bytes"));
  // A ROP line holds a compact block of pixels (bw x bh, as wide as high or twice as wide); a pixel
  // wider than a line spans several lines.
  const uint32_t block_px = uint32_t(std::bit_floor(std::max<uint64_t>(1, rop_line / B)));
  const uint32_t lines_per_block = uint32_t(std::max<uint64_t>(1, (B + rop_line - 1) / rop_line));
  const uint32_t bw = 1u << ((std::countr_zero(block_px) + 1) / 2), bh = block_px / bw;
  const uint32_t bx = (W + bw - 1) / bw, by = (H + bh - 1) / bh;
  // Hi-Z blocks that are fully covered reject the depth-failed fragments before they touch depth.
  const bool hiz = a.depth && cfg_.b("zs.hiz") && cfg_.s("hsr.mode") == "none";
  const uint32_t hb = uint32_t(cfg_.i("zs.hiz_block_px"));
  const uint32_t hbx = (W + hb - 1) / hb, hby = (H + hb - 1) / hb;
  std::vector<uint8_t> hiz_full;
  if (hiz) {
    hiz_full.assign(size_t(hbx) * hby, 1);
    for (uint32_t y = 0; y < H; ++y)
      for (uint32_t x = 0; x < W; ++x)
        if (px.rasterized[size_t(y) * W + x] == 0) hiz_full[size_t(y / hb) * hbx + x / hb] = 0;
  }
  // Touches of each block: the most fragments any of its pixels receives.
  std::vector<uint32_t> budget(size_t(bx) * by, 0);
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x;
      uint32_t n = a.depth ? px.rasterized[i] : px.shaded[i];
      if (hiz && hiz_full[size_t(y / hb) * hbx + x / hb]) n = px.depth_passed[i];
      uint32_t& b = budget[size_t(y / bh) * bx + x / bw];
      b = std::max(b, n);
    }
  auto blends = [&](uint32_t blk_x, uint32_t blk_y) {
    const uint32_t x = std::min(blk_x * bw, grid_.width - 1), y = std::min(blk_y * bh, grid_.height - 1);
    const uint32_t t = grid_.tile_of(x, y);
    return t < frag.size() && frag[t].blend_ops != 0;
  };
  const uint64_t surface_lines = (uint64_t(bx) * by * lines_per_block * rop_line + l2_line - 1) / l2_line;
  std::vector<uint8_t> in_dram(surface_lines + 1, cleared_fast ? 0 : 1);  // old contents must come from DRAM
  WriteBackCache rop(rop_bytes, rop_line, uint32_t(cfg_.i("cache.rop_ways")));
  WriteBackCache l2(l2_bytes, l2_line, uint32_t(cfg_.i("cache.l2_ways")));
  // Draw units: who last dirtied each ROP and L2 line (-1: a touch of no primitive), who touches now.
  std::vector<int32_t> rop_owner, l2_owner;
  int32_t cur = -1;
  if (units) {
    rop_owner.assign(size_t(bx) * by * lines_per_block, -1);
    l2_owner.assign(surface_lines + 1, -1);
    out.unit_write.assign(units->plan.sampled.size(), 0.0);
    out.unit_read.assign(units->plan.sampled.size(), 0.0);
  }
  auto charge = [&](bool write, int32_t unit, double bytes) {
    if (unit >= 0) (write ? out.unit_write : out.unit_read)[size_t(unit)] += bytes;
    else (write ? out.rest_write : out.rest_read) += bytes;
  };
  auto l2_access = [&](uint64_t line, bool write, int32_t owner) {
    const uint64_t first = line * rop_line / l2_line, last = (line * rop_line + rop_line - 1) / l2_line;
    for (uint64_t L = first; L <= last; ++L) {
      ++out.l2.accesses;
      const WriteBackCache::Access x = l2.access(L, write);
      if (x.hit) ++out.l2.hits;
      if (x.evicted_dirty) {
        out.write_bytes += l2_line, in_dram[x.victim] = 1;
        if (units) charge(true, l2_owner[x.victim], l2_line);
      }
      if (!x.hit && !write && in_dram[L]) {
        out.read_bytes += l2_line;
        if (units) charge(false, cur, l2_line);
      }
      if (units && write) l2_owner[L] = owner;
    }
  };
  auto touch = [&](uint32_t blk_x, uint32_t blk_y) {
    const bool need_read = a.depth || blends(blk_x, blk_y);
    const uint64_t blk = uint64_t(blk_y) * bx + blk_x;
    for (uint32_t k = 0; k < lines_per_block; ++k) {
      const uint64_t line = blk * lines_per_block + k;
      ++out.rop.accesses;
      const WriteBackCache::Access x = rop.access(line, true);
      const int32_t victim_owner = units && x.evicted_dirty ? rop_owner[x.victim] : -1;
      if (units) rop_owner[line] = cur;
      if (x.hit) {
        ++out.rop.hits;
        continue;
      }
      if (x.evicted_dirty) l2_access(x.victim, true, victim_owner);
      if (need_read) l2_access(line, false, -1);
    }
  };
  // Primitives in submission order, each touching the blocks of its bounds that still have touches left.
  for (size_t e = 0; e < subpasses_.size(); ++e) {
    const Subpass& s = subpasses_[e];
    if (epochs && (e >= epochs->size() || !(*epochs)[e])) continue;  // a subpass that does not write it
    for (size_t p = 0; p < s.draws.size(); ++p) {
      // An unsampled draw's touches use up their blocks' budgets without reaching the caches.
      const bool skip = units && !units->plan.sampled[units->first[e] + s.draws[p]];
      if (units) cur = int32_t(units->first[e] + s.draws[p]);
      const int16_t* b = &s.bounds[4 * p];
      const int x0 = std::max<int>(0, b[0]), y0 = std::max<int>(0, b[1]);
      const int x1 = std::min<int>(int(W) - 1, b[2]), y1 = std::min<int>(int(H) - 1, b[3]);
      if (x1 < x0 || y1 < y0) continue;
      for (uint32_t yb = uint32_t(y0) / bh; yb <= uint32_t(y1) / bh; ++yb)
        for (uint32_t xb = uint32_t(x0) / bw; xb <= uint32_t(x1) / bw; ++xb) {
          uint32_t& left = budget[size_t(yb) * bx + xb];
          if (left == 0) continue;
          --left;
          if (!skip) touch(xb, yb);
        }
    }
  }
  // Touches no primitive's bounds accounted for (full-screen passes without primitive events): in
  // raster order.
  cur = -1;
  for (uint32_t yb = 0; yb < by; ++yb)
    for (uint32_t xb = 0; xb < bx; ++xb)
      for (uint32_t& left = budget[size_t(yb) * bx + xb]; left; --left) touch(xb, yb);
  // The pass ends: dirty ROP lines go to L2, dirty L2 lines to DRAM.
  for (uint64_t line : rop.take_dirty()) l2_access(line, true, units ? rop_owner[line] : -1);
  const std::vector<uint64_t> dirty = l2.take_dirty();
  out.write_bytes += double(dirty.size()) * l2_line;
  if (units)
    for (uint64_t L : dirty) charge(true, l2_owner[L], l2_line);
  return out;
}

void ObservingModel::cost_compute(const PassRecord& r, PassCost& cost) {
  const Counters& c = r.counters;
  const double cores = double(cfg_.i("core.shader_cores"));
  const double alu_rate = cores * double(cfg_.i("core.fp32_fma_per_clk"));
  const double tex_rate = cores * cfg_.f("core.texels_per_clk");
  // Each dispatch's own ALU ops per invocation, weighted by its invocations; model.default_cs_alu_ops
  // only for invocations no dispatch event described (a model fed without on_dispatch).
  double alu_ops = 0.0;
  uint64_t described = 0;
  for (const DrawCost& d : draws_) {
    alu_ops += double(d.invocations) * double(d.fs.alu_ops);
    described += d.invocations;
  }
  if (c.invocations > described) alu_ops += double(c.invocations - described) * double(cfg_.i("model.default_cs_alu_ops"));
  const double shader = alu_ops / alu_rate;
  // As for fragments: texel_fetches counts texels, the texture unit's rate is in bilinear samples of 4.
  const double texture = double(c.texel_fetches) / 4.0 / tex_rate;
  cost.units["shader"].busy_cycles += shader;
  cost.units["texture"].busy_cycles += texture;
  // Texel reads through each workgroup chunk's texture cache, then L2, shared with the buffers and the
  // stores (no render targets).
  const BufferDemand buffers = buffer_demand(r);
  l2_.clear();
  double tex_sent = 0;
  const double tex = texture_footprint_bytes(&tex_sent);
  l2_tex_ = l2_.add(tex, tex_sent);
  l2_buf_ = l2_.add(buffers.l2_footprint(), buffers.l2_accessed());
  const double writes = double(c.texture_bytes_written) + buffers.unaddressed_written;
  l2_.add(writes, writes);
  l2_.solve(double(cfg_.i("cache.l2_bytes")));
  cost_textures(cost, l2_share(l2_tex_));
  // Storage image writes: a write-back L2 writes each stored byte to DRAM once.
  cost.add_write(Traffic::Texture, c.texture_bytes_written);
  cost_buffers(r, cost, buffers);
  const double latency = exposed_latency_cycles(cost, std::ceil(double(c.invocations) / double(cfg_.i("core.warp_lanes"))),
                                                double(c.texel_fetches) / 4.0 + double(c.buffer_bytes_read) / 16.0);
  finish_timing(cost, std::max({shader, texture, dram_cycles(cost.dram_total_bytes()), latency}));
  add_energy(cost, texel_bytes_read(), 0);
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
    const BufferDemand buffers = begin_direct_l2(r, frag, cost);
    uint64_t onchip_r = 0, onchip_w = 0;
    cost_direct_attachments(r, frag, cost, onchip_r, onchip_w);
    cost_textures(cost, l2_share(l2_tex_));
    cost_buffers(r, cost, buffers);
    const double fragments = fragment_cycles(r, frag, cost);
    const double latency = exposed_latency_cycles(cost, fragment_warps(frag), fragment_loads(frag));
    // Geometry, fragments and memory overlap on an IMR: the slowest bounds the pass (memory by its
    // bandwidth or by the latency the resident warps leave exposed). The shader cores serve both
    // vertex and fragment work.
    const double composed =
        std::max({geometry, fragments, cost.units["shader"].busy_cycles, dram_cycles(cost.dram_total_bytes()), latency});
    finish_timing(cost, composed);
    add_energy(cost, onchip_r + texel_bytes_read(), onchip_w);
  }
};

}  // namespace

void register_imr_models() {
  // One class: the fidelity picks the texture and render-target cache models (model.fidelity).
  register_arch_model("imr/fast", [](const ArchConfig& c) { return std::make_unique<ImrModel>(c); });
  register_arch_model("imr/detailed", [](const ArchConfig& c) { return std::make_unique<ImrModel>(c); });
  register_arch_model("imr/sampled", [](const ArchConfig& c) { return std::make_unique<ImrModel>(c); });
}

}  // namespace tessera::arch
