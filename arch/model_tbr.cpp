// The tile-based models (TBR, and TBDR which differs only in its hidden-surface remover, chosen by
// hsr.mode): a binning phase writes vertex data and polygon lists, a fragment phase renders each tile in
// on-chip memory and loads/stores only what the render pass asks for. Tile size by tile.sizing.
#include <algorithm>
#include <cmath>
#include <cstring>

#include "fast_inputs_codec.h"
#include "model_parts.h"
#include "sim/common.h"

namespace tessera::arch {

namespace {

// Vertex output bytes: the position (4 floats) and the varyings.
constexpr double kPositionBytes = 16.0;

class TileModel final : public ObservingModel {
 public:
  TileModel(const ArchConfig& cfg, std::string kind) : ObservingModel(cfg), kind_(std::move(kind)), sizer_(make_tile_sizer(cfg)) {}
  std::string name() const override { return kind_ + "/" + cfg_.s("model.fidelity"); }

 protected:
  bool may_render_direct() const override { return sizer_->may_render_direct(); }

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
    if (r.kind == PassKind::Compute) {
      prev_fragment_cycles_ = 0.0;  // compute jobs share the vertex/compute queue: no overlap across them
      return cost_compute(r, cost);
    }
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
      const BufferDemand buffers = begin_direct_l2(r, frag, cost);
      uint64_t onchip_r = 0, onchip_w = 0;
      cost_direct_attachments(r, frag, cost, onchip_r, onchip_w);
      cost_textures(cost, l2_share(l2_tex_));
      cost_buffers(r, cost, buffers);
      const double fragments = fragment_cycles(r, frag, cost);
      const double latency = exposed_latency_cycles(cost, fragment_warps(frag), fragment_loads(frag));
      finish_timing(cost, std::max({geometry, fragments, cost.units["shader"].busy_cycles, dram_cycles(cost.dram_total_bytes()), latency}));
      add_energy(cost, onchip_r + tex_bytes, onchip_w);
      prev_fragment_cycles_ = 0.0;  // no tiled fragment phase for the next pass's binning to hide behind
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
    const std::string& mode = cfg_.s("geometry.mode");
    const bool vis_stream = mode == "visibility_stream";
    uint64_t entries = 0;
    VisibilityStream vs_bytes;
    std::vector<VscPipe> vsc_layout;  // detailed fidelity
    uint64_t pb_bytes = 0;
    if (plan.binning && c.primitives_in) {
      if (vis_stream) {
        vs_bytes = visibility_stream(plan, entries, detailed_ ? &vsc_layout : nullptr);
        pb_bytes = vs_bytes.write_bytes;
      } else {
        pb_bytes = bin(plan, entries);
      }
    }
    if (plan.binning) count_per_tile(plan, cost);
    const double tiler = plan.binning ? double(c.primitives_in) / cfg_.f("geometry.tiler_primitives_per_clk") : 0.0;
    cost.units["tiler"].busy_cycles += tiler;
    // Binned data goes through L2: written back to DRAM whole (nothing discards it), read back in the
    // fragment phase where it hits as far as its part of the shared L2 still holds it (below).
    double vertex_reads = 0, vertex_written = 0;  // binned vertex data: read in the fragment phase, written in binning
    double rerun_vertices = 0;                    // visibility stream / DVS: vertices shaded again in the fragment phase
    double rerun_index_reads = 0, rerun_vertex_reads = 0;  // visibility stream, DVS: re-fetches through L2
    double dvs_survive = 0;                                // the primitives that survive binning, as a share
    double dvs_line_survive = 0;                           // DVS, fast: the fetched vertex lines they touch, as a share
    DvsLines dvs_fast;                                     // DVS, fast: that share and the lines' re-fetch distances
    const double alu_rate = double(cfg_.i("core.shader_cores")) * double(cfg_.i("core.fp32_fma_per_clk"));
    // Detailed fidelity: the fragment phase's re-fetch of the binned primitives line by line (Adreno per
    // bin, DVS once per vertex), after the binning fetch through the same LRUs; else the rules below.
    std::vector<uint64_t> refetch_lines;
    uint64_t refetch_shaded = 0;  // the vertices that walk shades again (FIFO misses per bin; DVS: each once)
    const bool refetch_replayed = detailed_ && fetch_.known && plan.binning && c.primitives_in && (vis_stream || mode == "dvs") &&
                                  refetch_stream(plan, vis_stream, refetch_lines, refetch_shaded);
    double refetch_index_accessed = 0, refetch_vertex_accessed = 0;
    const double l2_line = double(cfg_.i("cache.l2_line_bytes"));
    for (const uint64_t l : refetch_lines) (l & DrawCost::kVertexLine ? refetch_vertex_accessed : refetch_index_accessed) += l2_line;
    if (plan.binning && c.primitives_in) {
      // The position stays fp32 (4 floats); varyings at geometry.varying_bytes_per_component.
      const double varying_bytes = double(cfg_.i("geometry.varying_bytes_per_component")) * mean_varying_floats();
      const double V = vertices_shaded(r);
      dvs_survive = double(c.primitives_rasterized) / double(c.primitives_in);
      // A vertex line comes back when any of its vertices is a binned primitive's, so the fast re-fetch
      // takes the lines' share where it is known (dvs_lines), the triangles' otherwise.
      if (mode == "dvs" && fetch_.known && !detailed_) dvs_fast = dvs_lines(plan, dvs_survive);
      dvs_line_survive = mode == "dvs" && fetch_.known && !detailed_ ? dvs_fast.share : dvs_survive;
      const double survivors = V * dvs_survive;
      // Each binned primitive reads its share of unique vertices (shaded vertices per primitive).
      const double per_entry = V / double(c.primitives_in);
      if (mode == "full") {
        vertex_written = V * (kPositionBytes + varying_bytes);
        vertex_reads = double(entries) * per_entry * (kPositionBytes + varying_bytes);
      } else if (mode == "idvs") {
        vertex_written = V * kPositionBytes + survivors * varying_bytes;
        vertex_reads = double(entries) * per_entry * (kPositionBytes + varying_bytes);
      } else if (mode == "dvs") {  // positions in binning, varyings shaded again in the fragment phase from fresh inputs
        vertex_written = V * kPositionBytes;
        vertex_reads = double(entries) * per_entry * kPositionBytes;
        // The survivors' inputs are fetched again in the fragment phase, through L2 (charged below): in the
        // fast fidelity each draw instance's own lines once, scaled by the survivors' share.
        if (!refetch_replayed)
          rerun_vertex_reads = fetch_.known && !detailed_ ? dvs_line_survive * fetch_.vertex_draw_distinct : survivors * mean_vertex_input_bytes();
        rerun_vertices = refetch_replayed ? double(refetch_shaded) : survivors;
      } else {
        // Adreno: the binning pass shades positions only and writes the visibility stream; every bin
        // fetches the indices and attributes of its visible primitives again and runs the whole vertex
        // shader on them (varyings stay on chip). Re-fetches hit L2 as far as the vertex data fits.
        rerun_vertices = refetch_replayed ? double(refetch_shaded) : double(entries) * per_entry;
        const double index_per_entry = double(c.vertices_fetched) * 4.0 / double(c.primitives_in);
        rerun_index_reads = double(entries) * index_per_entry;
        rerun_vertex_reads = rerun_vertices * mean_vertex_input_bytes();
      }
      cost.add_write(Traffic::Varyings, uint64_t(std::llround(vertex_written)));
      cost.add_write(Traffic::ParameterBuffer, pb_bytes);
    }
    // Adreno's LRZ buffer (freedreno lrz.rst; Mesa fd6_resource.c setup_lrz): one Z16 per
    // hsr.lrz_block_px block (per sample under MSAA) of the depth attachment, written by the binning
    // pass and read by the bins, through L2 like the other binned data.
    uint64_t lrz_bytes = 0;
    uint32_t lrz_samples = 0;
    if (plan.binning && cfg_.s("hsr.mode") == "lrz")
      for (const PassAttachment& a : atts)
        if (a.depth) {
          lrz_samples = a.samples;
          const uint64_t block = uint64_t(cfg_.i("hsr.lrz_block_px"));
          lrz_bytes = ((width_ + block - 1) / block) * ((height_ + block - 1) / block) * 2 * a.samples;
          cost.add_write(Traffic::DepthMetadata, lrz_bytes);
        }
    cost.binning.primitive_tile_pairs = entries;
    cost.binning.visibility_stream_write_bytes = vs_bytes.write_bytes;
    cost.binning.visibility_stream_read_bytes = vs_bytes.read_bytes;
    cost.binning.vertices_reshaded = rerun_vertices;
    const double rerun_vs_cycles = rerun_vertices * mean_vs_cost().alu_ops / alu_rate;
    cost.units["shader"].busy_cycles += rerun_vs_cycles;
    const double geometry_dram = dram_cycles(cost.dram_total_bytes());
    double geometry = std::max({geometry_front, tiler, geometry_dram});
    uint64_t fragment_dram_start = cost.dram_total_bytes();
    // The geometry's L2 clients: the indices and vertex attributes fetched (what Adreno's bins fetch again).
    // Without a binning pass every tile fetched the same data again: the footprint is one fetch.
    const double geometry_repeats = plan.binning ? 1.0 : double(std::max<uint64_t>(1, plan.tiles));
    // Detailed fidelity: the fetch stream's distinct lines, and its accesses (every repeat).
    const bool fetched = fetch_.known;
    const double index_footprint = fetched ? fetch_.index_distinct : double(cost.dram_bytes[int(Traffic::Index)]) / geometry_repeats;
    const double vertex_footprint = fetched ? fetch_.vertex_distinct : double(cost.dram_bytes[int(Traffic::Vertex)]) / geometry_repeats;
    const double index_accessed = fetched ? fetch_.index_accessed * geometry_repeats : index_footprint;
    const double vertex_accessed = fetched ? fetch_.vertex_accessed * geometry_repeats : vertex_footprint;
    // Parameter-buffer overflow: each flush renders every tile so far, stores every attachment and
    // reloads it before binning goes on. PowerVR/Apple keep the transformed vertices in the parameter
    // buffer too (TBDR), the others' vertex data has its own buffers.
    const uint64_t pb_capacity = uint64_t(cfg_.i("geometry.parameter_buffer_bytes"));
    const uint64_t pb_held = pb_bytes + (kind_ == "tbdr" ? uint64_t(std::llround(vertex_written)) : 0);
    if (pb_held > pb_capacity) cost.partial_renders = uint32_t((pb_held + pb_capacity - 1) / pb_capacity - 1);
    // Whole-surface stores and reloads besides the render pass's own (partial renders, splits).
    std::vector<uint32_t> extra_stores(atts.size(), cost.partial_renders), extra_loads(atts.size(), cost.partial_renders);
    split_on_feedback(r, atts, cost, extra_stores, extra_loads);

    // ---- fragment phase: attachments ----
    uint64_t onchip_r = 0, onchip_w = 0;
    const uint64_t tile_io_start = cost.dram_total_bytes();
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
      if (a.desc->load == LoadOp::Load) {
        // Read as it was stored: compressed payload and its metadata (raw if never stored compressed).
        const StoredSurface s = stored_ratio(a.desc->texture);
        cost.add_read(Traffic::AttachmentLoad, uint64_t(std::llround(double(pixels * B) * s.payload_per_raw)));
        cost.add_read(Traffic::CompressionMetadata, uint64_t(std::llround(double(pixels * B) * s.metadata_per_raw)));
      }
      if (a.desc->resolve_to != kNoResource) {
        // MSAA resolved at tile write-back: only the 1x data leaves the chip.
        store(dev_ ? &dev_->texture(a.desc->resolve_to) : nullptr, a, 1, Traffic::Resolve, cost, a.desc->resolve_to);
        onchip_r += pixels * B;
      }
      if (a.desc->store == StoreOp::Store) {
        store(dev_ ? &dev_->texture(a.desc->texture) : nullptr, a, a.samples, Traffic::AttachmentStore, cost, a.desc->texture);
        onchip_r += pixels * B;
      }
    }
    // Flushes and reloads move the attachments compressed where the vendor compresses them (their
    // content at the end of the pass stands for the content at the flush: approximation).
    uint64_t flush_bytes = 0;
    for (size_t i = 0; i < atts.size(); ++i) {
      if (!extra_stores[i] && !extra_loads[i]) continue;
      const StoredSurface s = transfer_ratio(atts[i]);
      const double raw = double(pixels * atts[i].bytes_per_px());
      const uint64_t payload = uint64_t(std::llround(raw * s.payload_per_raw)), meta = uint64_t(std::llround(raw * s.metadata_per_raw));
      cost.add_write(Traffic::AttachmentStore, extra_stores[i] * payload);
      cost.add_write(Traffic::CompressionMetadata, extra_stores[i] * meta);
      cost.add_read(Traffic::AttachmentLoad, extra_loads[i] * payload);
      cost.add_read(Traffic::CompressionMetadata, extra_loads[i] * meta);
      if (cost.partial_renders) flush_bytes += 2 * uint64_t(cost.partial_renders) * (payload + meta);
    }
    // A partial render is a barrier: every tile starts and writes back once more, and the store and
    // reload cannot overlap shading.
    const double flush_cycles =
        cost.partial_renders ? double(cost.partial_renders) * double(plan.tiles) * cfg_.f("tile.overhead_cycles") /
                                       double(cfg_.i("core.shader_cores")) +
                                   dram_cycles(flush_bytes)
                             : 0.0;
    cost.binning.flush_cycles = flush_cycles;
    // ---- one L2 for every client of the pass ----
    // Tile loads, stores, resolves, spills and flushes stream through L2 and take their part of it.
    const double tile_io = double(cost.dram_total_bytes() - tile_io_start);
    const BufferDemand buffers = buffer_demand(r, &frag);
    l2_.clear();
    double tex_sent = 0;
    const double tex = texture_footprint_bytes(&tex_sent);
    l2_tex_ = l2_.add(tex, tex_sent);
    l2_buf_ = l2_.add(buffers.l2_footprint(), buffers.l2_accessed());
    l2_.add(tile_io, tile_io);
    const double pb_reads = vis_stream ? double(vs_bytes.read_bytes) : double(pb_bytes);
    const size_t l2_index = l2_index_ =
        l2_.add(index_footprint, index_accessed + (refetch_replayed ? refetch_index_accessed : rerun_index_reads));
    const size_t l2_vertex = l2_vertex_ =
        l2_.add(vertex_footprint, vertex_accessed + (refetch_replayed ? refetch_vertex_accessed : rerun_vertex_reads));
    const size_t l2_pb = l2_.add(double(pb_bytes), double(pb_bytes) + (plan.binning ? pb_reads : 0.0));
    const size_t l2_varyings = l2_.add(vertex_written, vertex_written + vertex_reads);
    const size_t l2_lrz = l2_.add(double(lrz_bytes), 2.0 * double(lrz_bytes));
    l2_.add(buffers.unaddressed_written, buffers.unaddressed_written);  // addressed writes: in the buffers' client
    l2_.solve(double(cfg_.i("cache.l2_bytes")));
    FetchMisses refetch_missed;  // charged in the fragment phase (below)
    if (fetched) {
      // The binning phase's (or every tile's) fetch, access by access: its DRAM time is the geometry
      // phase's, not the fragments'.
      const uint64_t fetch_bytes = charge_geometry_fetch(cost, geometry_repeats, refetch_replayed ? &refetch_lines : nullptr, &refetch_missed);
      geometry = std::max(geometry, dram_cycles(fragment_dram_start + fetch_bytes));
      fragment_dram_start += fetch_bytes;
    }
    if (plan.binning && c.primitives_in) {
      auto resident = [&](double reads, double footprint, size_t client) {
        return uint64_t(std::llround(resident_misses(reads, footprint, double(l2_share(client)))));
      };
      if (!vis_stream) {
        // Both fidelities: the polygon lists and vertex records access by access, in whole L2 lines (a
        // real tiler's bursts) through LRUs of their shares (replay_binned, O(pairs)). No closed form
        // tracked it in the fast one: the tiles' lists read the records in an order whose reuse
        // (primitives neighbouring tiles share, consecutive records in a line) the footprint rule
        // cannot see: -9% to +15% of frame DRAM on Mali and Apple over the suite (docs/fidelity.md).
        const BinnedMisses m = binned_misses(plan, double(pb_bytes), vertex_written, vertex_reads, l2_share(l2_pb), l2_share(l2_varyings));
        cost.add_read(Traffic::ParameterBuffer, m.parameter_buffer);
        cost.add_read(Traffic::Varyings, m.varyings);
      } else if (detailed_) {
        // Detailed fidelity, Adreno: the visibility stream access by access (no vertex outputs are binned).
        cost.add_read(Traffic::ParameterBuffer, replay_visibility_stream(vsc_layout, l2_share(l2_pb)));
        cost.add_read(Traffic::Varyings, resident(vertex_reads, vertex_written, l2_varyings));
      } else {
        cost.add_read(Traffic::ParameterBuffer, resident(pb_reads, double(pb_bytes), l2_pb));
        cost.add_read(Traffic::Varyings, resident(vertex_reads, vertex_written, l2_varyings));
      }
      if (detailed_ && lrz_bytes) cost.add_read(Traffic::DepthMetadata, replay_lrz(plan, lrz_samples, l2_share(l2_lrz)));
      else cost.add_read(Traffic::DepthMetadata, resident(double(lrz_bytes), double(lrz_bytes), l2_lrz));
      if (refetch_replayed) {
        cost.add_read(Traffic::Index, refetch_missed.index);
        cost.add_read(Traffic::Vertex, refetch_missed.vertex);
      } else if (vis_stream) {
        cost.add_read(Traffic::Index, resident(rerun_index_reads, index_footprint, l2_index));
        cost.add_read(Traffic::Vertex, resident(rerun_vertex_reads, vertex_footprint, l2_vertex));
      } else if (mode == "dvs") {
        // Fast: the closed form on the fetch's lines; without them (no device, or a detailed re-cost of
        // events without primitive indices) as Adreno's re-reads, by the share Che's rule leaves.
        cost.add_read(Traffic::Vertex, fetched && !detailed_ ? dvs_refetch_misses(dvs_fast, l2_share(l2_vertex))
                                                             : resident(rerun_vertex_reads, vertex_footprint, l2_vertex));
      }
    }
    // Tile memory traffic of shading: colour writes per kept fragment, depth reads per test.
    for (const FragTile& f : frag) {
      for (const PassAttachment& a : atts) {
        if (a.depth) onchip_r += f.rasterized * a.bytes_per_px(), onchip_w += f.depth_passed * a.bytes_per_px();
        else onchip_w += f.modelled_shaded * a.bytes_per_px();
      }
    }
    cost_textures(cost, l2_share(l2_tex_));
    cost_buffers(r, cost, buffers);
    // Per tile: the primitives its list holds are set up again there, plus a fixed cost (tile start,
    // tile-buffer clear and write-back setup).
    const bool same_grid = cost.tiles_x == grid_.tiles_x && cost.tiles_y == grid_.tiles_y;
    // Tile double-buffering: a tile memory that holds two tiles' attachments lets a core shade the next
    // tile while this one loads and stores (why Panfrost budgets half the tile buffer per tile: Mesa
    // pan_props.c panfrost_query_optimal_tib_size), so those transfers hide behind shading (the DRAM
    // roofline below). A tile that fills more than half (turnip's GMEM bins, Panfrost's fallback for too
    // many bytes per pixel) loads and stores on its core's time: its share of the pass's tile I/O at the
    // core's share of the bandwidth (all cores transfer at once: 1/cores of it each).
    const bool double_buffered = 2 * cost.onchip.peak_occupancy_bytes <= plan.capacity_bytes;
    double io_per_tile = 0.0;
    if (!double_buffered && !frag.empty()) {
      const double io_bytes = std::max(0.0, tile_io - double(flush_bytes));
      io_per_tile = dram_cycles(uint64_t(std::llround(io_bytes / double(frag.size())))) * double(cfg_.i("core.shader_cores"));
    }
    // Vertex shading repeated in the fragment phase (visibility stream per bin, DVS) runs on the same
    // cores before the fragments it feeds; partial-render flushes add their barrier.
    const double shaded = fragment_cycles(r, frag, cost, same_grid ? &cost.primitives_per_tile : nullptr,
                                          cfg_.f("tile.overhead_cycles") + io_per_tile);
    if (!double_buffered) {
      uint64_t busy_tiles = 0;
      for (size_t t = 0; t < frag.size(); ++t)
        busy_tiles += frag[t].rasterized != 0 || (same_grid && t < cost.primitives_per_tile.size() && cost.primitives_per_tile[t] != 0);
      cost.schedule.single_buffered_tiles += busy_tiles;
      cost.schedule.tile_io_serial_cycles += double(busy_tiles) * io_per_tile / (grid_.tiles_in_sequence ? double(cfg_.i("core.shader_cores")) : 1.0);
    }
    // The fragment phase's memory roofs: its bandwidth, and the latency of its shader requests that
    // the resident warps leave exposed.
    const double latency = exposed_latency_cycles(cost, fragment_warps(frag), fragment_loads(frag));
    const double fragments = std::max({shaded + rerun_vs_cycles,
                                       dram_cycles(cost.dram_total_bytes() - fragment_dram_start - flush_bytes), latency}) +
                             flush_cycles;
    // The binning phase precedes the pass's fragment phase; where the vendor pipelines them it runs
    // during the previous render pass's fragment phase, hidden as far as that lasts. (Approximation:
    // the binning's vertex shading is taken to fit in the cores' issue slots the fragments leave.)
    cost.binning_cycles = geometry;
    const double hidden = plan.binning && cfg_.b("geometry.overlaps_fragments") ? std::min(geometry, prev_fragment_cycles_) : 0.0;
    cost.binning.overlapped_cycles = hidden;
    prev_fragment_cycles_ = fragments;
    finish_timing(cost, geometry + fragments - hidden);
    add_energy(cost, onchip_r + tex_bytes, onchip_w);
  }

 private:
  // A draw that samples an attachment of its own render pass (as a texture, not an input attachment)
  // after the pass wrote it needs that data in memory: the tiler renders every tile so far, stores its
  // written attachments and reloads all of them to go on (the seed's "avoid reading from the framebuffer
  // mid-pass"). A clear or DONT_CARE load counts as written (the tile holds what memory does not); a
  // read-only depth attachment (LOAD, no depth writes) can be sampled freely.
  void split_on_feedback(const PassRecord& r, const std::vector<PassAttachment>& atts, PassCost& cost,
                         std::vector<uint32_t>& stores, std::vector<uint32_t>& loads) const {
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
          stores[i] += dirty[i];
          ++loads[i];
          dirty[i] = false;
        }
      }
      for (size_t i = 0; i < atts.size(); ++i) dirty[i] = dirty[i] || subpass_writes(d, i);
    }
  }

  // Fast fidelity, DVS: the share of the binning fetch's distinct vertex lines that hold a binned
  // primitive's vertex and, where known, each such line's LRU stack distance (vertex lines) at its first
  // re-fetch, ascending.
  struct DvsLines {
    double share = 0;
    bool distances_known = false;
    std::vector<uint32_t> distances;
  };

  // Fast fidelity, DVS: the fragment phase's re-fetch of the survivors' vertex lines, the bytes that miss
  // the vertex share of L2 (`share_bytes`), fully associative as the buffer rule by lines (vertex buffers
  // are contiguous arrays that the set hash spreads evenly over the sets): an access misses when its stack
  // distance reaches the lines the share holds. First re-fetches: each surviving line by its distance
  // (dvs_first_distances); without them (older fast inputs) every one at D - 1 for D distinct lines, of
  // which the lines' share comes back. A line that another draw or instance fetched again in binning is
  // re-fetched again at the distance it had there (fetch_.vertex_reuse_lines), by the lines' share.
  uint64_t dvs_refetch_misses(const DvsLines& lines, uint64_t share_bytes) const {
    const uint32_t line = uint32_t(cfg_.i("cache.l2_line_bytes")), ways = uint32_t(cfg_.i("cache.l2_ways"));
    const double held_lines = lru_held_bytes(double(share_bytes), line, ways) / double(line);
    const uint32_t held = uint32_t(std::min(held_lines, 4294967295.0));
    const double distinct_lines = fetch_.vertex_distinct / double(line);
    const std::vector<uint32_t>& reuse = fetch_.vertex_reuse_lines;  // sorted
    const double first = lines.distances_known
                             ? double(lines.distances.end() - std::lower_bound(lines.distances.begin(), lines.distances.end(), held))
                             : lines.share * (distinct_lines > held_lines ? distinct_lines : 0.0);
    const double again = double(reuse.end() - std::lower_bound(reuse.begin(), reuse.end(), held));
    return uint64_t(std::llround((first + lines.share * again) * double(line)));
  }

  // Fast fidelity, DVS: the binned primitives' vertex lines (dvs_first_distances), or a replay's recorded
  // figures (dvs-lines/v2, else v1's share alone) when its pass has fast inputs; without either the share
  // is `triangle_share`. Recorded (v2) in a fast recording run.
  DvsLines dvs_lines(const TilePlan& plan, double triangle_share) const {
    DvsLines out;
    out.share = triangle_share;
    const uint64_t line = uint64_t(cfg_.i("cache.l2_line_bytes"));
    const uint64_t fetched_lines = uint64_t(std::llround(fetch_.vertex_distinct / double(line)));
    if (fetched_lines == 0) return out;
    const bool replay = fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Replay;
    // The distances depend on the fragment phase's tile walk: its tiles and order are in the key.
    const std::string key = fast_inputs_ ? "dvs-lines/v2 l2_line=" + std::to_string(line) + " tile=" + std::to_string(plan.tile_w) + "x" +
                                               std::to_string(plan.tile_h) + " order=" + cfg_.s("tile.order") + " of " + fast_key_
                                         : std::string();
    if (replay && fast_blob_) {
      if (const FastInputs::Blob* b = fast_inputs_->find(fast_pass_, key)) {
        out.share = double(decode_dvs_distances(*b, fetched_lines, out.distances, fast_where())) / double(fetched_lines);
        out.distances_known = true;
        return out;
      }
      if (const FastInputs::Blob* b = fast_inputs_->find(fast_pass_, fast_l2_key("dvs-lines", fast_key_, uint32_t(line)))) {
        out.share = double(decode_dvs_lines(*b, fetched_lines, fast_where())) / double(fetched_lines);
        return out;
      }
    }
    if (!dvs_first_distances(plan, out.distances)) return out;
    out.distances_known = true;
    out.share = double(out.distances.size()) / double(fetched_lines);
    if (fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Record) fast_inputs_->put(fast_pass_, key, encode_dvs_distances(fetched_lines, out.distances));
    return out;
  }

  // Fast fidelity, DVS: each binning-fetched vertex line (cache.l2_line_bytes) that a binned primitive's
  // vertex lies in, its LRU stack distance at the fragment phase's first fetch of it, ascending; false
  // without every primitive's index and its draw's layout. After binning the vertex lines stand in the
  // order of their last fetch (the draws' streams, as the binning fetch sends them): a line of rank p of
  // D has the D - 1 - p lines fetched after it above it. The walk (tile.order) first fetches a line in
  // the first tile of the walk that one of its primitives' bounds touch, at that primitive's place in
  // submission order (the tile's primitives in order); the lines the walk fetched before it, and that
  // binning fetched before it too, come above it as well (those fetched after it already are):
  //   distance = (D - 1 - p) + #{walked earlier, rank < p}.
  // One draw walked in submission order: every line at D - 1 - p + (survivors of rank < p). Exact for a
  // fully associative LRU when each line comes back once (a line whose vertices' first uses lie in
  // different tiles is fetched again each time: not counted, as in dvs11's rule).
  bool dvs_first_distances(const TilePlan& plan, std::vector<uint32_t>& out) const {
    out.clear();
    if (!primitives_known_) return false;
    std::vector<std::vector<const DrawCost*>> by_subpass;  // as refetch_stream
    for (const DrawCost& d : draws_) {
      if (d.invocations) continue;
      if (by_subpass.size() <= d.subpass) by_subpass.resize(size_t(d.subpass) + 1);
      by_subpass[d.subpass].push_back(&d);
    }
    const uint64_t line = uint64_t(cfg_.i("cache.l2_line_bytes"));
    // The vertex lines by their last fetch in binning: an open-addressing table (key line + 1) of each
    // line's last fetch time, then its rank, and the walk's first key for it.
    struct Slot {
      uint64_t key = 0, time = 0, walk = ~0ull;
    };
    size_t size = 1024;
    while (size < 2 * std::max<uint64_t>(1, uint64_t(fetch_.vertex_distinct / double(line)))) size *= 2;
    std::vector<Slot> table(size);
    auto find = [&](uint64_t l) -> Slot& {
      uint64_t h = ((l + 1) * 0x9E3779B97F4A7C15ull) >> 20;
      while (table[h & (size - 1)].key != 0 && table[h & (size - 1)].key != l + 1) ++h;
      return table[h & (size - 1)];
    };
    uint64_t now = 0, used = 0;
    for (const DrawCost& d : draws_) {
      if (d.invocations) continue;
      for (const uint64_t l : fetch_lines(d)) {
        if (!(l & DrawCost::kVertexLine)) continue;
        Slot& e = find(l & ~DrawCost::kVertexLine);
        if (e.key == 0) {
          if (2 * ++used > size) return false;  // more lines than the fetch counted: not this rule's case
          e.key = (l & ~DrawCost::kVertexLine) + 1;
        }
        e.time = now++;  // instances repeat the draw's stream: the lines' last order is the same
      }
    }
    std::vector<std::pair<uint64_t, Slot*>> by_time;
    by_time.reserve(size_t(used));
    for (Slot& e : table)
      if (e.key) by_time.push_back({e.time, &e});
    std::sort(by_time.begin(), by_time.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (size_t r = 0; r < by_time.size(); ++r) by_time[r].second->time = r;  // now the rank
    const uint64_t D = by_time.size();
    // The walk's tiles and each tile's place in it.
    const uint32_t tx = plan.tiles_x ? plan.tiles_x : (width_ + plan.tile_w - 1) / plan.tile_w;
    const uint32_t ty = plan.tiles_y ? plan.tiles_y : (height_ + plan.tile_h - 1) / plan.tile_h;
    const std::string& order = cfg_.s("tile.order");
    const std::vector<uint32_t> walk = tile_walk(tx, ty, order);
    std::vector<uint32_t> place(walk.size());
    for (size_t k = 0; k < walk.size(); ++k) place[walk[k]] = uint32_t(k);
    uint64_t prims = 0;
    for (const Subpass& sp : subpasses_) prims += sp.draws.size();
    uint64_t seq = 0;
    for (const Subpass& sp : subpasses_) {
      if (sp.primitives.size() != sp.draws.size()) return false;
      const std::vector<const DrawCost*>* ds = sp.index < by_subpass.size() ? &by_subpass[sp.index] : nullptr;
      for (size_t p = 0; p < sp.draws.size(); ++p, ++seq) {
        if (!ds || sp.draws[p] >= ds->size())
          throw InputError("model events: a binned primitive names draw " + std::to_string(sp.draws[p]) + " of subpass " +
                           std::to_string(sp.index) + ", which has " + std::to_string(ds ? ds->size() : 0) + " draws");
        const DrawCost::Refetch& r = (*ds)[sp.draws[p]]->refetch;
        if (!r.known || r.triangles == 0) return false;
        // The primitive's first tile in the walk: row-major and Morton keys grow with x and y, so the
        // bounds' top-left tile; Hilbert's do not, so every tile of the bounds.
        const int16_t* b = &sp.bounds[4 * p];
        const uint32_t x0 = std::min(uint32_t(b[0]) / plan.tile_w, tx - 1), y0 = std::min(uint32_t(b[1]) / plan.tile_h, ty - 1);
        uint32_t first = place[size_t(y0) * tx + x0];
        if (order == "hilbert")
          for (uint32_t y = y0; y <= std::min(uint32_t(b[3]) / plan.tile_h, ty - 1); ++y)
            for (uint32_t x = x0; x <= std::min(uint32_t(b[2]) / plan.tile_w, tx - 1); ++x) first = std::min(first, place[size_t(y) * tx + x]);
        const uint64_t walk_key = uint64_t(first) * prims + seq;
        const uint32_t tri = sp.primitives[p] % r.triangles;  // every instance reads the same lines
        for (uint32_t j = 0; j < 3; ++j) {
          const uint64_t v = r.indices.empty() ? 3ull * tri + j : r.indices[3 * size_t(tri) + j];
          for (const DrawCost::Refetch::Attribute& a : r.attributes)
            for (uint64_t l = (a.address + v * a.stride) / line; l <= (a.address + v * a.stride + a.bytes - 1) / line; ++l) {
              Slot& e = find(l);
              if (e.key) e.walk = std::min(e.walk, walk_key);  // a line binning did not fetch: not among D
            }
        }
      }
    }
    // The survivors in walk order (ties, one primitive's lines: by rank, as its vertices come), each
    // counting the earlier-walked lines of lower rank in a Fenwick tree over the ranks.
    std::vector<std::pair<uint64_t, uint64_t>> walked;  // (walk key, rank)
    for (const auto& [t, e] : by_time)
      if (e->walk != ~0ull) walked.push_back({e->walk, e->time});
    std::sort(walked.begin(), walked.end());
    std::vector<uint32_t> tree(size_t(D) + 1, 0);
    out.reserve(walked.size());
    for (const auto& [w, rank] : walked) {
      uint64_t below = 0;
      for (uint64_t i = rank; i > 0; i -= i & (~i + 1)) below += tree[i];
      for (uint64_t i = rank + 1; i <= D; i += i & (~i + 1)) ++tree[i];
      out.push_back(uint32_t(std::min<uint64_t>(D - 1 - rank + below, ~0u)));
    }
    std::sort(out.begin(), out.end());
    return true;
  }

  // Detailed fidelity: the lines the fragment phase fetches again for the binned primitives, in order,
  // tagged as DrawCost::fetch_lines. Adreno (`per_bin`): the bins in bin_order; in each, the primitives
  // whose bounds touch it in submission order (the pieces clipping cut a triangle into once), each its 3
  // indices and, for the vertices a FIFO post-transform cache of geometry.vertex_cache_entries misses
  // (fresh for each draw instance in the bin, as the binning fetch's for each draw), their attributes.
  // DVS: the tiles in the fragment phase's walk (tile.order), each vertex of a binned primitive on its
  // first use in the pass (its varyings are shaded then), attributes only (the binned record names the
  // vertex). Each stream sends a line when it leaves the line it read last (as fetch_stream), afresh for
  // each draw instance. `shaded_vertices`: the vertices the walk shades (each FIFO miss, or every vertex of
  // a non-indexed draw, per bin; DVS each vertex once). False without every primitive's index and its
  // draw's layout (the rule then).
  bool refetch_stream(const TilePlan& plan, bool per_bin, std::vector<uint64_t>& out, uint64_t& shaded_vertices) const {
    shaded_vertices = 0;
    if (!primitives_known_) return false;
    // Each subpass's draws in on_draw order: the device numbers a subpass's draws from 0.
    std::vector<std::vector<const DrawCost*>> by_subpass;
    for (const DrawCost& d : draws_) {
      if (d.invocations) continue;
      if (by_subpass.size() <= d.subpass) by_subpass.resize(size_t(d.subpass) + 1);
      by_subpass[d.subpass].push_back(&d);
    }
    const uint32_t tx = plan.tiles_x ? plan.tiles_x : (width_ + plan.tile_w - 1) / plan.tile_w;
    const uint32_t ty = plan.tiles_y ? plan.tiles_y : (height_ + plan.tile_h - 1) / plan.tile_h;
    struct Prim {
      const DrawCost* draw;
      uint32_t primitive;
    };
    std::vector<Prim> prims;
    std::vector<uint64_t> start(size_t(tx) * ty + 1, 0);
    for (const Subpass& sp : subpasses_) {
      if (sp.primitives.size() != sp.draws.size()) return false;
      for (size_t p = 0; p < sp.draws.size(); ++p) {
        const std::vector<const DrawCost*>* ds = sp.index < by_subpass.size() ? &by_subpass[sp.index] : nullptr;
        if (!ds || sp.draws[p] >= ds->size())
          throw InputError("model events: a binned primitive names draw " + std::to_string(sp.draws[p]) + " of subpass " +
                           std::to_string(sp.index) + ", which has " + std::to_string(ds ? ds->size() : 0) + " draws");
        const DrawCost* d = (*ds)[sp.draws[p]];
        if (!d->refetch.known) return false;
        if (sp.primitives[p] >= uint64_t(d->refetch.triangles) * d->fetch_instances)
          throw InputError("model events: binned primitive " + std::to_string(sp.primitives[p]) + " is beyond its draw's " +
                           std::to_string(uint64_t(d->refetch.triangles) * d->fetch_instances));
        prims.push_back({d, sp.primitives[p]});
        const int16_t* b = &sp.bounds[4 * p];
        for (uint32_t y = uint32_t(b[1]) / plan.tile_h; y <= std::min(uint32_t(b[3]) / plan.tile_h, ty - 1); ++y)
          for (uint32_t x = uint32_t(b[0]) / plan.tile_w; x <= std::min(uint32_t(b[2]) / plan.tile_w, tx - 1); ++x)
            ++start[size_t(y) * tx + x + 1];
      }
    }
    for (size_t t = 0; t + 1 < start.size(); ++t) start[t + 1] += start[t];
    std::vector<uint32_t> list(start.back());  // per tile, its primitives (indices into prims) in order
    {
      std::vector<uint64_t> fill(start.begin(), start.end() - 1);
      uint32_t k = 0;
      for (const Subpass& sp : subpasses_)
        for (size_t p = 0; p < sp.draws.size(); ++p, ++k) {
          const int16_t* b = &sp.bounds[4 * p];
          for (uint32_t y = uint32_t(b[1]) / plan.tile_h; y <= std::min(uint32_t(b[3]) / plan.tile_h, ty - 1); ++y)
            for (uint32_t x = uint32_t(b[0]) / plan.tile_w; x <= std::min(uint32_t(b[2]) / plan.tile_w, tx - 1); ++x)
              list[fill[size_t(y) * tx + x]++] = k;
        }
    }
    const uint64_t line = uint64_t(cfg_.i("cache.l2_line_bytes"));
    const uint32_t entries = uint32_t(cfg_.i("geometry.vertex_cache_entries"));
    // Per draw: the FIFO's insertion stamps by vertex (Adreno; a stamp before the run's start is a miss)
    // or the vertices of each instance shaded so far (DVS).
    std::map<const DrawCost*, std::vector<uint64_t>> stamps;
    std::map<const DrawCost*, std::vector<bool>> shaded;
    uint64_t insertions = 0, run_start = 0;
    std::vector<uint64_t> last;  // per stream (indices, then each attribute) the line it read last
    auto touch = [&](uint64_t begin, uint64_t bytes, uint64_t tag, size_t stream) {
      for (uint64_t l = begin / line; l <= (begin + bytes - 1) / line; ++l)
        if ((l | tag) != last[stream]) out.push_back(last[stream] = l | tag);
    };
    auto walk_tile = [&](uint32_t t) {
      const DrawCost* run_draw = nullptr;
      uint32_t run_instance = 0, prev_primitive = 0;
      for (uint64_t i = start[t]; i < start[t + 1]; ++i) {
        const Prim& pr = prims[list[i]];
        const DrawCost::Refetch& r = pr.draw->refetch;
        const uint32_t instance = pr.primitive / r.triangles, tri = pr.primitive % r.triangles;
        if (pr.draw == run_draw && instance == run_instance && pr.primitive == prev_primitive) continue;  // a clipped piece
        if (pr.draw != run_draw || instance != run_instance) {  // a new draw instance: fresh fetch buffers and FIFO
          run_draw = pr.draw, run_instance = instance;
          last.assign(r.attributes.size() + 1, ~0ull);
          run_start = insertions;
        }
        prev_primitive = pr.primitive;
        if (per_bin && r.index_address) touch(r.index_address + 12ull * tri, 12, 0, 0);
        for (uint32_t j = 0; j < 3; ++j) {
          const uint32_t v = r.indices.empty() ? 3 * tri + j : r.indices[3 * size_t(tri) + j];
          if (per_bin && !r.indices.empty()) {
            std::vector<uint64_t>& at = stamps[pr.draw];
            if (at.empty()) at.assign(r.vertices, 0);
            if (at[v] > run_start && insertions - at[v] < entries) continue;  // the FIFO holds it
            at[v] = ++insertions;
          } else if (!per_bin) {
            std::vector<bool>& done = shaded[pr.draw];
            if (done.empty()) done.assign(size_t(r.vertices) * pr.draw->fetch_instances, false);
            const size_t key = size_t(instance) * r.vertices + v;
            if (done[key]) continue;
            done[key] = true;
          }
          ++shaded_vertices;
          for (size_t k = 0; k < r.attributes.size(); ++k)
            touch(r.attributes[k].address + uint64_t(v) * r.attributes[k].stride, r.attributes[k].bytes, DrawCost::kVertexLine, k + 1);
        }
      }
    };
    if (per_bin) {
      for (const auto& [x, y] : bin_order(plan))
        if (x < tx && y < ty) walk_tile(y * tx + x);
    } else {
      for (const uint32_t t : tile_walk(tx, ty, cfg_.s("tile.order"))) walk_tile(t);
    }
    return true;
  }

  // Both fidelities: binned data through LRU caches of its L2 shares (`pb_capacity`, `vertex_capacity`
  // bytes, cache.l2_line_bytes / l2_ways), access by access. Binning writes (write-allocate, so the lines
  // are resident) in submission order: each primitive's vertex record, then one entry in the list of
  // each tile its bounds touch. The fragment phase reads tile by tile (row-major): the tile's list, then
  // the vertex record of every primitive in it. Layout: one list per tile, its entries in primitive
  // order, each of the pass's mean entry size (pb_bytes / (primitive, tile) pairs); one record per
  // binned primitive of vertex_written / primitives bytes, of which a pair reads vertex_reads / pairs
  // from its start. Returns the bytes of the lines read that missed (writes are charged whole
  // elsewhere: a write-back L2 writes every dirty line once).
  struct BinnedMisses {
    uint64_t parameter_buffer = 0, varyings = 0;
  };
  BinnedMisses replay_binned(const TilePlan& plan, double pb_bytes, double vertex_written, double vertex_reads,
                             uint64_t pb_capacity, uint64_t vertex_capacity) const {
    const uint32_t tx = plan.tiles_x ? plan.tiles_x : (width_ + plan.tile_w - 1) / plan.tile_w;
    const uint32_t ty = plan.tiles_y ? plan.tiles_y : (height_ + plan.tile_h - 1) / plan.tile_h;
    const size_t tiles = size_t(tx) * ty;
    struct Rect {
      uint32_t x0, y0, x1, y1;
    };
    std::vector<Rect> rects;
    std::vector<uint64_t> start(tiles + 1, 0);
    for (const Subpass& sp : subpasses_)
      for (size_t p = 0; p < sp.draws.size(); ++p) {
        const int16_t* b = &sp.bounds[4 * p];
        const Rect r{uint32_t(b[0]) / plan.tile_w, uint32_t(b[1]) / plan.tile_h, std::min(uint32_t(b[2]) / plan.tile_w, tx - 1),
                     std::min(uint32_t(b[3]) / plan.tile_h, ty - 1)};
        rects.push_back(r);
        for (uint32_t y = r.y0; y <= r.y1; ++y)
          for (uint32_t x = r.x0; x <= r.x1; ++x) ++start[size_t(y) * tx + x + 1];
      }
    for (size_t t = 0; t < tiles; ++t) start[t + 1] += start[t];
    const uint64_t pairs = start[tiles];
    BinnedMisses out;
    if (pairs == 0 || rects.empty()) return out;
    const uint32_t line = uint32_t(cfg_.i("cache.l2_line_bytes")), ways = uint32_t(cfg_.i("cache.l2_ways"));
    struct Stream {
      SetAssocCache cache;
      bool none;  // no capacity: every access misses
      uint64_t last = ~0ull, missed = 0;
    };
    Stream pb{SetAssocCache(std::max<uint64_t>(pb_capacity, line), line, ways), pb_capacity == 0};
    Stream vx{SetAssocCache(std::max<uint64_t>(vertex_capacity, line), line, ways), vertex_capacity == 0};
    // The lines of [begin, end) in order; the line just used hits (consecutive records share it).
    auto touch = [line](Stream& s, double begin, double end, bool read) {
      if (end <= begin) return;
      const uint64_t l0 = uint64_t(begin) / line, l1 = (uint64_t(std::ceil(end)) - 1) / line;
      for (uint64_t l = l0; l <= l1; ++l) {
        const bool hit = !s.none && (l == s.last || s.cache.access_line(l));
        s.last = l;
        if (read && !hit) ++s.missed;
      }
    };
    const double entry = pb_bytes / double(pairs), record = vertex_written / double(rects.size());
    const double read = vertex_reads / double(pairs);
    // Binning, in submission order: each primitive's record, then its entry k in each tile's list.
    std::vector<uint32_t> list(pairs);  // per tile, its primitives in order
    std::vector<uint64_t> fill(start.begin(), start.end() - 1);
    for (uint32_t p = 0; p < rects.size(); ++p) {
      touch(vx, p * record, (p + 1) * record, false);
      for (uint32_t y = rects[p].y0; y <= rects[p].y1; ++y)
        for (uint32_t x = rects[p].x0; x <= rects[p].x1; ++x) {
          const uint64_t k = fill[size_t(y) * tx + x]++;
          list[k] = p;
          touch(pb, double(k) * entry, double(k + 1) * entry, false);
        }
    }
    for (const uint32_t t : tile_walk(tx, ty, cfg_.s("tile.order"))) {  // the fragment phase's walk
      touch(pb, double(start[t]) * entry, double(start[t + 1]) * entry, true);
      // A read ends at the last record: past it is no data binning wrote (the mean read can exceed the
      // mean record, and the last primitive's would run into lines never written: a cold miss of nothing).
      for (uint64_t i = start[t]; i < start[t + 1]; ++i)
        touch(vx, list[i] * record, std::min(list[i] * record + read, vertex_written), true);
    }
    out.parameter_buffer = pb.missed * line;
    out.varyings = vx.missed * line;
    return out;
  }

  // replay_binned through the fast inputs (binned/v1, session 12): a fast recording keeps its arguments
  // and result under the pass's whole-configuration key (the result depends on the recorded primitives'
  // bounds and the tile walk, which that configuration and file fix); a fast re-cost whose arguments are
  // the recorded ones takes the result and replays no (primitive, tile) pair. Arguments that differ (they
  // cannot for the same configuration and file): computed, as without a blob.
  BinnedMisses binned_misses(const TilePlan& plan, double pb_bytes, double vertex_written, double vertex_reads,
                             uint64_t pb_capacity, uint64_t vertex_capacity) const {
    if (!fast_inputs_ || detailed_ || !dev_) return replay_binned(plan, pb_bytes, vertex_written, vertex_reads, pb_capacity, vertex_capacity);
    auto bits = [](double x) {
      uint64_t u;
      std::memcpy(&u, &x, sizeof u);
      return u;
    };
    const std::vector<uint64_t> args = {plan.tile_w, plan.tile_h, plan.tiles_x, plan.tiles_y, bits(pb_bytes), bits(vertex_written),
                                        bits(vertex_reads), pb_capacity, vertex_capacity, width_, height_, binned_primitives()};
    const std::string key = "binned/v1 of " + surface_key_;
    if (fast_inputs_->mode() == FastInputs::Mode::Replay) {
      if (const FastInputs::Blob* b = fast_inputs_->find(fast_pass_, key)) {
        std::vector<uint64_t> got;
        BinnedMisses m;
        if (decode_binned(*b, got, m.parameter_buffer, m.varyings, fast_where()) && got == args) return m;
      }
      return replay_binned(plan, pb_bytes, vertex_written, vertex_reads, pb_capacity, vertex_capacity);
    }
    const BinnedMisses m = replay_binned(plan, pb_bytes, vertex_written, vertex_reads, pb_capacity, vertex_capacity);
    fast_inputs_->put(fast_pass_, key, encode_binned(args, m.parameter_buffer, m.varyings));
    return m;
  }

  uint64_t binned_primitives() const {
    uint64_t n = 0;
    for (const Subpass& sp : subpasses_) n += sp.draws.size();
    return n;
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

  // Adreno's visibility stream (freedreno wiki "Visibility-Stream-Format", as Mesa fd6_vsc.cc sizes it):
  // one stream per VSC pipe (a block of pipe_w x pipe_h bins). The primitive stream is run-length coded:
  // a packet per run of consecutive primitives of a draw that cover the same bins of the pipe, holding
  // the bitfield of the pipe's bins (worst case bins + 1 bits), the run length (a number n takes
  // 2 x bit_length(n) - 1 bits) and a checksum bit; each draw's primitive stream is padded to a dword.
  // The draw stream holds per draw a packet of the bitfield, a last-instance bit, the size of the draw's
  // primitive stream in dwords (a number) and a checksum bit; a final packet of bins + 19 bits ends it.
  // Written in binning; every bin of a pipe reads the pipe's draw stream and the primitive streams of
  // the draws that touch it. `entries` = (primitive, bin) pairs by bounds, as a flat tiler counts them.
  struct VisibilityStream {
    uint64_t write_bytes = 0, read_bytes = 0;
  };
  // The detailed fidelity's layout of the streams: per pipe (in bin order) its bins, its draw stream's
  // bytes, and per draw its primitive stream's bytes and the pipe's bins it touches ([u0, u1)).
  struct VscChunk {
    uint64_t bytes = 0;
    uint32_t ux0 = 0, uy0 = 0, ux1 = 0, uy1 = 0;
  };
  struct VscPipe {
    uint32_t px0 = 0, py0 = 0, px1 = 0, py1 = 0;
    uint64_t draw_stream_bytes = 0;
    std::vector<VscChunk> draws;
  };
  // Detailed fidelity: an LRU of `capacity` bytes of L2 (cache.l2_line_bytes / l2_ways) that counts the
  // lines reads miss; writes allocate (write-back: their DRAM bytes are charged whole elsewhere). The
  // line just used hits. No capacity: every read misses.
  struct LineStream {
    SetAssocCache cache;
    bool none;
    uint32_t line;
    uint64_t last = ~0ull, missed = 0;
    LineStream(uint64_t capacity, uint32_t line_bytes, uint32_t ways)
        : cache(std::max<uint64_t>(capacity, line_bytes), line_bytes, ways), none(capacity == 0), line(line_bytes) {}
    void touch(uint64_t begin, uint64_t end, bool read) {  // bytes [begin, end)
      if (end <= begin) return;
      for (uint64_t l = begin / line; l <= (end - 1) / line; ++l) {
        const bool hit = !none && (l == last || cache.access_line(l));
        last = l;
        if (read && !hit) ++missed;
      }
    }
    uint64_t missed_bytes() const { return missed * line; }
  };
  LineStream line_stream(uint64_t capacity) const {
    return LineStream(capacity, uint32_t(cfg_.i("cache.l2_line_bytes")), uint32_t(cfg_.i("cache.l2_ways")));
  }
  // The bins in the order the fragment phase renders them: pipe by pipe, row-major within a pipe (our
  // reading of turnip's tu_cmd_render_tiles: pipes, then their bins).
  std::vector<std::pair<uint32_t, uint32_t>> bin_order(const TilePlan& plan) const {
    const uint32_t tx = plan.tiles_x ? plan.tiles_x : (width_ + plan.tile_w - 1) / plan.tile_w;
    const uint32_t ty = plan.tiles_y ? plan.tiles_y : (height_ + plan.tile_h - 1) / plan.tile_h;
    const auto [pw, ph] = pipe_size(plan, tx, ty);
    std::vector<std::pair<uint32_t, uint32_t>> out;
    for (uint32_t py0 = 0; py0 < ty; py0 += ph)
      for (uint32_t px0 = 0; px0 < tx; px0 += pw)
        for (uint32_t y = py0; y < std::min(py0 + ph, ty); ++y)
          for (uint32_t x = px0; x < std::min(px0 + pw, tx); ++x) out.push_back({x, y});
    return out;
  }
  // Detailed visibility stream: pipes' streams back to back, each its draw stream then its draws'
  // primitive streams. Binning writes, draw by draw, each pipe's primitive stream of the draw and its
  // share of the pipe's draw stream; each bin, in bin order, reads its pipe's draw stream and the
  // primitive streams of the draws that touch it. Returns the bytes of the lines reads missed.
  uint64_t replay_visibility_stream(const std::vector<VscPipe>& pipes, uint64_t capacity) const {
    LineStream s = line_stream(capacity);
    std::vector<uint64_t> base(pipes.size() + 1, 0);
    std::vector<std::vector<uint64_t>> chunk(pipes.size());  // offset of each draw's primitive stream
    for (size_t p = 0; p < pipes.size(); ++p) {
      uint64_t o = base[p] + pipes[p].draw_stream_bytes;
      for (const VscChunk& c : pipes[p].draws) chunk[p].push_back(o), o += c.bytes;
      base[p + 1] = o;
    }
    const size_t draws = pipes.empty() ? 0 : pipes[0].draws.size();
    for (size_t d = 0; d < draws; ++d)
      for (size_t p = 0; p < pipes.size(); ++p) {
        const uint64_t ds = pipes[p].draw_stream_bytes;
        s.touch(base[p] + ds * d / draws, base[p] + ds * (d + 1) / draws, false);
        s.touch(chunk[p][d], chunk[p][d] + pipes[p].draws[d].bytes, false);
      }
    for (size_t p = 0; p < pipes.size(); ++p)
      for (uint32_t y = pipes[p].py0; y < pipes[p].py1; ++y)
        for (uint32_t x = pipes[p].px0; x < pipes[p].px1; ++x) {
          s.touch(base[p], base[p] + pipes[p].draw_stream_bytes, true);
          for (size_t d = 0; d < pipes[p].draws.size(); ++d) {
            const VscChunk& c = pipes[p].draws[d];
            if (x >= c.ux0 && x < c.ux1 && y >= c.uy0 && y < c.uy1) s.touch(chunk[p][d], chunk[p][d] + c.bytes, true);
          }
        }
    return s.missed_bytes();
  }
  // Detailed LRZ buffer: row-major blocks of hsr.lrz_block_px (2 B per sample each; the row pitch is
  // the blocks across, a Tessera assumption: Mesa pads it). Binning writes, primitive by primitive, the
  // blocks under its bounds; each bin, in bin order, reads its blocks. Returns the bytes of the lines
  // reads missed.
  uint64_t replay_lrz(const TilePlan& plan, uint32_t samples, uint64_t capacity) const {
    LineStream s = line_stream(capacity);
    const uint64_t block = uint64_t(cfg_.i("hsr.lrz_block_px")), B = 2ull * samples;
    const uint64_t wb = (width_ + block - 1) / block, hb = (height_ + block - 1) / block;
    auto rows = [&](uint64_t x0, uint64_t y0, uint64_t x1, uint64_t y1, bool read) {  // pixels, inclusive
      for (uint64_t by = y0 / block; by <= std::min(y1 / block, hb - 1); ++by)
        s.touch((by * wb + x0 / block) * B, (by * wb + std::min(x1 / block, wb - 1) + 1) * B, read);
    };
    for (const Subpass& sp : subpasses_)
      for (size_t p = 0; p < sp.draws.size(); ++p) {
        const int16_t* b = &sp.bounds[4 * p];
        rows(uint64_t(b[0]), uint64_t(b[1]), uint64_t(b[2]), uint64_t(b[3]), false);
      }
    for (const auto& [x, y] : bin_order(plan)) {
      const uint64_t x0 = uint64_t(x) * plan.tile_w, y0 = uint64_t(y) * plan.tile_h;
      if (x0 >= width_ || y0 >= height_) continue;
      rows(x0, y0, std::min<uint64_t>(x0 + plan.tile_w, width_) - 1, std::min<uint64_t>(y0 + plan.tile_h, height_) - 1, true);
    }
    return s.missed_bytes();
  }
  // The pipe size in bins: the sizer's, or turnip's rule for a sizer without pipes (grow pipe 0 until
  // the pipes fit gmem.vsc_pipes).
  std::pair<uint32_t, uint32_t> pipe_size(const TilePlan& plan, uint32_t tx, uint32_t ty) const {
    uint32_t pw = plan.pipe_w, ph = plan.pipe_h;
    if (pw == 0 || ph == 0) {
      pw = ph = 1;
      const uint32_t pipes = uint32_t(cfg_.i("gmem.vsc_pipes"));
      while (uint64_t((tx + pw - 1) / pw) * ((ty + ph - 1) / ph) > pipes) (pw < ph ? pw : ph) += 1;
    }
    return {pw, ph};
  }
  VisibilityStream visibility_stream(const TilePlan& plan, uint64_t& entries, std::vector<VscPipe>* layout = nullptr) const {
    const uint32_t tx = plan.tiles_x ? plan.tiles_x : (width_ + plan.tile_w - 1) / plan.tile_w;
    const uint32_t ty = plan.tiles_y ? plan.tiles_y : (height_ + plan.tile_h - 1) / plan.tile_h;
    const auto [pw, ph] = pipe_size(plan, tx, ty);
    auto number_bits = [](uint64_t n) {
      uint64_t len = 0;
      for (uint64_t v = std::max<uint64_t>(n, 1); v; v >>= 1) ++len;
      return 2 * len - 1;
    };
    auto dword_align = [](uint64_t bits) { return (bits + 31) / 32 * 32; };
    VisibilityStream out;
    entries = 0;
    for (const Subpass& s : subpasses_)
      for (size_t p = 0; p < s.draws.size(); ++p) {
        const int16_t* b = &s.bounds[4 * p];
        entries += uint64_t(std::min<uint32_t>(uint32_t(b[2]) / plan.tile_w, tx - 1) - uint32_t(b[0]) / plan.tile_w + 1) *
                   (std::min<uint32_t>(uint32_t(b[3]) / plan.tile_h, ty - 1) - uint32_t(b[1]) / plan.tile_h + 1);
      }
    for (uint32_t py0 = 0; py0 < ty; py0 += ph)
      for (uint32_t px0 = 0; px0 < tx; px0 += pw) {
        const uint32_t px1 = std::min(px0 + pw, tx), py1 = std::min(py0 + ph, ty);  // exclusive
        const uint64_t bins = uint64_t(px1 - px0) * (py1 - py0);
        VscPipe* pipe = layout ? &layout->emplace_back() : nullptr;
        if (pipe) pipe->px0 = px0, pipe->py0 = py0, pipe->px1 = px1, pipe->py1 = py1;
        uint64_t draw_bits = dword_align(1 + bins + 17 + 1), read_bits = 0;
        for (const Subpass& s : subpasses_) {
          size_t p = 0;
          while (p < s.draws.size()) {
            // One draw: its runs of primitives with the same clipped bin rectangle.
            const uint32_t draw = s.draws[p];
            uint64_t prim_bits = 0, run = 0;
            int64_t key = -2;
            uint32_t ux0 = ~0u, uy0 = ~0u, ux1 = 0, uy1 = 0;  // the bins the draw touches (bounding box)
            for (; p < s.draws.size() && s.draws[p] == draw; ++p) {
              const int16_t* b = &s.bounds[4 * p];
              const uint32_t x0 = std::max(uint32_t(b[0]) / plan.tile_w, px0), x1 = std::min(uint32_t(b[2]) / plan.tile_w + 1, px1);
              const uint32_t y0 = std::max(uint32_t(b[1]) / plan.tile_h, py0), y1 = std::min(uint32_t(b[3]) / plan.tile_h + 1, py1);
              const bool empty = x0 >= x1 || y0 >= y1;
              const int64_t k = empty ? -1 : int64_t(((uint64_t(x0) * 4096 + x1) * 4096 + y0) * 4096 + y1);
              if (!empty) ux0 = std::min(ux0, x0), uy0 = std::min(uy0, y0), ux1 = std::max(ux1, x1), uy1 = std::max(uy1, y1);
              if (k != key && run) prim_bits += bins + 1 + number_bits(run) + 1, run = 0;
              key = k, ++run;
            }
            if (run) prim_bits += bins + 1 + number_bits(run) + 1;
            prim_bits = dword_align(prim_bits);
            draw_bits += bins + 1 + 1 + number_bits(prim_bits / 32) + 1;
            out.write_bytes += prim_bits / 8;
            if (ux1 > ux0) read_bits += prim_bits * uint64_t(ux1 - ux0) * (uy1 - uy0);
            if (pipe) pipe->draws.push_back(ux1 > ux0 ? VscChunk{prim_bits / 8, ux0, uy0, ux1, uy1} : VscChunk{prim_bits / 8});
          }
        }
        out.write_bytes += (draw_bits + 7) / 8;
        if (pipe) pipe->draw_stream_bytes = (draw_bits + 7) / 8;
        out.read_bytes += (read_bits + 7) / 8 + (draw_bits + 7) / 8 * bins;
      }
    return out;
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
  void store(const Texture* tex, const PassAttachment& a, uint32_t samples, Traffic category, PassCost& cost, ResourceId id) {
    const uint64_t raw = uint64_t(width_) * height_ * a.bytes_per_sample * samples;
    if (!tex) {
      cost.add_write(category, raw);
      return;
    }
    std::unique_ptr<Compressor> c = make_compressor(cfg_.s(a.depth ? "compression.depth" : "compression.colour"));
    if (c && !c->applies(samples)) c.reset();
    const bool te = cfg_.b("compression.transaction_elimination") && !a.depth && samples == 1;
    const std::string te_key = desc_.name + "/" + a.desc->name + "/" + std::to_string(category == Traffic::Resolve);
    std::vector<uint32_t>* crcs = te ? &te_history_[te_key] : nullptr;
    // A resolve target is written whole; an attachment at the view the pass rendered to.
    const bool view = category != Traffic::Resolve;
    const SurfaceWrite w = write_surface(*tex, width_, height_, c.get(), crcs, uint32_t(cfg_.i("compression.te_block_px")),
                                         nullptr, view ? a.desc->level : 0, view ? a.desc->layer : 0);
    cost.add_write(category, w.payload_bytes);
    cost.add_write(Traffic::CompressionMetadata, w.metadata_bytes);
    record_store(id, w, c != nullptr);
    // Every block unchanged since the last store of this pass's attachment (TE, keyed by name, as the
    // CRCs are): the surface holds that store's content, so it reads at that store's ratio (a history
    // ping-pong texture may never have been written whole under its own id).
    if (c && te) {
      if (w.raw_bytes) te_ratio_[te_key] = stored_ratio(id);
      else if (auto it = te_ratio_.find(te_key); it != te_ratio_.end()) stored_surfaces_[id] = it->second;
    }
    // Transaction elimination writes every block's new signature and reads the previous one where there
    // is one: the first store of this pass's attachment (a run's first frame) or a store whose block count
    // changed has nothing to compare with, so it reads none (and skips no block).
    const uint64_t signatures = w.te_blocks * uint64_t(cfg_.i("compression.te_signature_bytes"));
    bool had_signatures = false;
    if (te) {
      auto [it, first] = te_signed_blocks_.try_emplace(te_key, w.te_blocks);
      had_signatures = !first && it->second == w.te_blocks;
      it->second = w.te_blocks;
    }
    cost.add_read(Traffic::CompressionMetadata, had_signatures ? signatures : 0);
    cost.add_write(Traffic::CompressionMetadata, signatures);
    cost.te_blocks += w.te_blocks;
    cost.te_skipped_blocks += w.te_skipped;
  }

  // Payload and metadata per raw byte of one attachment moved whole (flush or reload): its compressor on
  // the content at the end of the pass; raw without one.
  StoredSurface transfer_ratio(const PassAttachment& a) const {
    std::unique_ptr<Compressor> c = make_compressor(cfg_.s(a.depth ? "compression.depth" : "compression.colour"));
    if (!c || !c->applies(a.samples) || !dev_) return {};
    const SurfaceWrite w = write_surface(dev_->texture(a.desc->texture), width_, height_, c.get(), nullptr, 16, nullptr,
                                         a.desc->level, a.desc->layer);
    if (w.raw_bytes == 0) return {};
    return {double(w.payload_bytes) / double(w.raw_bytes), double(w.metadata_bytes) / double(w.raw_bytes)};
  }

  std::string kind_;
  std::unique_ptr<TileSizer> sizer_;
  // The fragment-phase cycles of the last render pass (kept across frames: the next frame's first pass
  // bins during the previous frame's last); 0 after a compute or direct-rendered pass.
  double prev_fragment_cycles_ = 0.0;
  std::map<std::string, std::vector<uint32_t>> te_history_;  // last CRCs per pass/attachment, across frames
  std::map<std::string, StoredSurface> te_ratio_;            // and the compression ratios of that store
  std::map<std::string, uint64_t> te_signed_blocks_;         // and its signature's block count (from the store's result,
                                                             // which a fast re-cost has without the CRCs)
};

}  // namespace

void register_tbr_models() {
  register_arch_model("tbr/fast", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbr"); });
  register_arch_model("tbdr/fast", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbdr"); });
  register_arch_model("tbr/detailed", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbr"); });
  register_arch_model("tbdr/detailed", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbdr"); });
  register_arch_model("tbr/sampled", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbr"); });
  register_arch_model("tbdr/sampled", [](const ArchConfig& c) { return std::make_unique<TileModel>(c, "tbdr"); });
}

}  // namespace tessera::arch
