// The parts every architecture model shares: PassCost JSON, the registry, caches, compressors,
// hidden-surface removers, tile sizers and the observer plumbing. See docs/arch-models.md.
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <span>

#include "fast_inputs_codec.h"
#include "sim/vertex_stage.h"
#include "model_parts.h"
#include "sim/big_alloc.h"
#include "sim/common.h"
#include "sim/raster.h"

namespace tessera {

const char* to_string(Traffic t) {
  static const char* names[] = {"vertex", "index", "varyings", "parameter_buffer", "texture", "attachment_load",
                                "attachment_store", "resolve", "buffer", "depth_metadata", "compression_metadata"};
  return names[int(t)];
}

nlohmann::json PassCost::to_json() const {
  nlohmann::json j;
  if (!primitives_per_tile.empty()) {
    // Histogram in power-of-two buckets: [0], [1], [2,3], [4,7], ...
    std::vector<uint64_t> buckets;
    uint64_t sum = 0, max = 0;
    for (uint32_t n : primitives_per_tile) {
      const size_t b = n == 0 ? 0 : size_t(std::bit_width(n));
      if (buckets.size() <= b) buckets.resize(b + 1, 0);
      ++buckets[b];
      sum += n;
      max = std::max<uint64_t>(max, n);
    }
    nlohmann::json h = nlohmann::json::array();
    for (size_t b = 0; b < buckets.size(); ++b) {
      const uint64_t lo = b == 0 ? 0 : (1ull << (b - 1)), hi = b == 0 ? 0 : (1ull << b) - 1;
      h.push_back({{"min", lo}, {"max", hi}, {"tiles", buckets[b]}});
    }
    j["primitives_per_tile"] = {{"mean", double(sum) / double(primitives_per_tile.size())}, {"max", max}, {"histogram", h}};
  }
  j["cycles"] = uint64_t(std::llround(cycles));
  j["time_ms"] = time_ms;
  j["bottleneck"] = bottleneck;
  j["render_mode"] = mode;
  j["dram_read_bytes"] = dram_read_bytes;
  j["dram_write_bytes"] = dram_write_bytes;
  nlohmann::json by = nlohmann::json::object();
  for (int t = 0; t < kTrafficCount; ++t) by[to_string(Traffic(t))] = dram_bytes[t];
  j["dram_bytes"] = by;
  nlohmann::json oc;
  oc["tile_width"] = onchip.tile_width;
  oc["tile_height"] = onchip.tile_height;
  oc["tiles"] = onchip.tiles;
  oc["bytes_per_pixel"] = onchip.bytes_per_pixel;
  oc["budget_bytes_per_pixel"] = onchip.budget_bytes_per_pixel;
  oc["tile_memory_bytes"] = onchip.tile_memory_bytes;
  oc["peak_occupancy_bytes"] = onchip.peak_occupancy_bytes;
  for (const auto& [cache, s] : caches) {
    oc[cache + "_hit_rate"] = s.hit_rate();
    oc[cache + "_accesses"] = s.accesses;
  }
  j["onchip"] = oc;
  j["early_z_killed"] = kills.early_z;
  j["hiz_killed"] = kills.hiz;
  j["hsr_killed"] = kills.hsr;
  j["fpk_killed"] = kills.fpk;
  j["lrz_killed"] = kills.lrz;
  j["modelled_fragments_shaded"] = modelled_fragments_shaded;
  j["transaction_elimination"] = {{"blocks", te_blocks}, {"skipped_blocks", te_skipped_blocks}};
  if (schedule.tiles)
    j["schedule"] = {{"tiles", schedule.tiles},
                     {"cores", schedule.cores},
                     {"makespan_cycles", uint64_t(std::llround(schedule.makespan_cycles))},
                     {"balanced_cycles", uint64_t(std::llround(schedule.balanced_cycles))},
                     {"imbalance", schedule.balanced_cycles > 0 ? schedule.makespan_cycles / schedule.balanced_cycles : 1.0},
                     {"single_buffered_tiles", schedule.single_buffered_tiles},
                     {"tile_io_serial_cycles", uint64_t(std::llround(schedule.tile_io_serial_cycles))}};
  if (binning.primitive_tile_pairs)
    j["binning"] = {{"primitive_tile_pairs", binning.primitive_tile_pairs},
                    {"visibility_stream_write_bytes", binning.visibility_stream_write_bytes},
                    {"visibility_stream_read_bytes", binning.visibility_stream_read_bytes},
                    {"vertices_reshaded", uint64_t(std::llround(binning.vertices_reshaded))},
                    {"partial_render_cycles", uint64_t(std::llround(binning.flush_cycles))},
                    {"overlapped_cycles", uint64_t(std::llround(binning.overlapped_cycles))}};
  j["partial_renders"] = partial_renders;
  if (uniform_reads.blocks)
    j["uniform_reads"] = {{"blocks", uniform_reads.blocks}, {"l2_bytes", uniform_reads.l2_bytes}, {"dram_bytes", uniform_reads.dram_bytes}};
  if (latency.l2_requests > 0)
    j["latency"] = {{"l2_requests", uint64_t(std::llround(latency.l2_requests))},
                    {"dram_misses", uint64_t(std::llround(latency.dram_misses))},
                    {"warps_issued", uint64_t(std::llround(latency.warps_issued))},
                    {"warp_loads", uint64_t(std::llround(latency.warp_loads))},
                    {"resident_warps_per_core", uint64_t(std::llround(latency.resident_warps_per_core))},
                    {"warps_in_flight", uint64_t(std::llround(latency.warps_in_flight))},
                    {"exposed_cycles", uint64_t(std::llround(latency.exposed_cycles))}};
  j["render_pass_splits"] = render_pass_splits;
  j["skipped"] = {{"empty_tiles", skipped_empty_tiles}};
  if (tile_sampling.on || draw_sampling.on) {
    // Tiles and draws are sampled independently: half-widths in quadrature (hypot(x, 0) is x exactly).
    j["cycles_ci95"] = std::hypot(tile_sampling.cycles_ci95, draw_sampling.cycles_ci95);
    j["dram_bytes_ci95"] = std::hypot(tile_sampling.dram_bytes_ci95, draw_sampling.dram_bytes_ci95);
  }
  if (tile_sampling.on)
    j["tile_sampling"] = {{"rate", tile_sampling.rate}, {"tiles", tile_sampling.tiles},
                          {"tiles_sampled", tile_sampling.tiles_sampled}, {"strata", tile_sampling.strata}};
  if (draw_sampling.on)
    j["draw_sampling"] = {{"rate", draw_sampling.rate}, {"draws", draw_sampling.draws},
                          {"draws_sampled", draw_sampling.draws_sampled}, {"strata", draw_sampling.strata},
                          {"dram_bytes_ci95", draw_sampling.dram_bytes_ci95}, {"cycles_ci95", draw_sampling.cycles_ci95}};
  j["energy_pj"] = {{"dram", energy_dram_pj}, {"onchip", energy_onchip_pj}};
  nlohmann::json u = nlohmann::json::object();
  for (const auto& [unit, c] : units) u[unit] = {{"busy_cycles", uint64_t(std::llround(c.busy_cycles))}, {"utilisation", c.utilisation}};
  j["units"] = u;
  return j;
}

void PassCost::accumulate(const PassCost& p) {
  cycles += p.cycles;
  time_ms += p.time_ms;
  for (const auto& [unit, c] : p.units) units[unit].busy_cycles += c.busy_cycles;
  double best = -1.0;
  for (auto& [unit, c] : units) {
    c.utilisation = cycles > 0 ? c.busy_cycles / cycles : 0.0;
    if (c.busy_cycles > best) best = c.busy_cycles, bottleneck = unit;
  }
  dram_read_bytes += p.dram_read_bytes;
  dram_write_bytes += p.dram_write_bytes;
  for (int t = 0; t < kTrafficCount; ++t) dram_bytes[t] += p.dram_bytes[t];
  onchip.tile_width = std::max(onchip.tile_width, p.onchip.tile_width);
  onchip.tile_height = std::max(onchip.tile_height, p.onchip.tile_height);
  onchip.tiles += p.onchip.tiles;
  onchip.bytes_per_pixel = std::max(onchip.bytes_per_pixel, p.onchip.bytes_per_pixel);
  onchip.budget_bytes_per_pixel = std::max(onchip.budget_bytes_per_pixel, p.onchip.budget_bytes_per_pixel);
  onchip.tile_memory_bytes = std::max(onchip.tile_memory_bytes, p.onchip.tile_memory_bytes);
  onchip.peak_occupancy_bytes = std::max(onchip.peak_occupancy_bytes, p.onchip.peak_occupancy_bytes);
  for (const auto& [cache, s] : p.caches) caches[cache] += s;
  kills += p.kills;
  modelled_fragments_shaded += p.modelled_fragments_shaded;
  te_blocks += p.te_blocks;
  te_skipped_blocks += p.te_skipped_blocks;
  schedule.tiles += p.schedule.tiles;
  schedule.cores = std::max(schedule.cores, p.schedule.cores);
  schedule.makespan_cycles += p.schedule.makespan_cycles;
  schedule.balanced_cycles += p.schedule.balanced_cycles;
  schedule.single_buffered_tiles += p.schedule.single_buffered_tiles;
  schedule.tile_io_serial_cycles += p.schedule.tile_io_serial_cycles;
  binning.primitive_tile_pairs += p.binning.primitive_tile_pairs;
  binning.visibility_stream_write_bytes += p.binning.visibility_stream_write_bytes;
  binning.visibility_stream_read_bytes += p.binning.visibility_stream_read_bytes;
  binning.vertices_reshaded += p.binning.vertices_reshaded;
  binning.flush_cycles += p.binning.flush_cycles;
  binning.overlapped_cycles += p.binning.overlapped_cycles;
  latency.l2_requests += p.latency.l2_requests;
  latency.dram_misses += p.latency.dram_misses;
  latency.warps_issued += p.latency.warps_issued;
  latency.warp_loads += p.latency.warp_loads;
  latency.exposed_cycles += p.latency.exposed_cycles;
  latency.resident_warps_per_core = std::max(latency.resident_warps_per_core, p.latency.resident_warps_per_core);
  latency.warps_in_flight = std::max(latency.warps_in_flight, p.latency.warps_in_flight);
  partial_renders += p.partial_renders;
  uniform_reads.blocks += p.uniform_reads.blocks;
  uniform_reads.l2_bytes += p.uniform_reads.l2_bytes;
  uniform_reads.dram_bytes += p.uniform_reads.dram_bytes;
  render_pass_splits += p.render_pass_splits;
  skipped_empty_tiles += p.skipped_empty_tiles;
  if (p.tile_sampling.on) {
    // Passes are sampled independently: variances add (half-widths in quadrature).
    TileSampling& t = tile_sampling;
    t.on = true;
    t.rate = p.tile_sampling.rate;
    t.tiles += p.tile_sampling.tiles, t.tiles_sampled += p.tile_sampling.tiles_sampled, t.strata += p.tile_sampling.strata;
    t.dram_bytes_ci95 = std::hypot(t.dram_bytes_ci95, p.tile_sampling.dram_bytes_ci95);
    t.cycles_ci95 = std::hypot(t.cycles_ci95, p.tile_sampling.cycles_ci95);
  }
  if (p.draw_sampling.on) {
    DrawSampling& t = draw_sampling;
    t.on = true;
    t.rate = p.draw_sampling.rate;
    t.draws += p.draw_sampling.draws, t.draws_sampled += p.draw_sampling.draws_sampled, t.strata += p.draw_sampling.strata;
    t.dram_bytes_ci95 = std::hypot(t.dram_bytes_ci95, p.draw_sampling.dram_bytes_ci95);
    t.cycles_ci95 = std::hypot(t.cycles_ci95, p.draw_sampling.cycles_ci95);
  }
  energy_dram_pj += p.energy_dram_pj;
  energy_onchip_pj += p.energy_onchip_pj;
}

void ArchModel::begin_frame(int frame_index) {
  frame_index_ = frame_index;
  passes_.clear();
  frame_ = PassCost{};
  frame_.name = "frame";
  frame_buffer_written_bytes_ = 0;
  frame_written_buffers_.clear();
}

void ArchModel::on_draw(const DrawCommand& cmd) {
  DrawCost d;
  if (cmd.pipeline.vs) {
    d.vs = cmd.pipeline.vs->cost();
    d.varying_floats = uint32_t(cmd.pipeline.vs->varying_count());
  }
  if (cmd.pipeline.fs) d.fs = cmd.pipeline.fs->cost();
  for (const VertexAttribute& a : cmd.attributes)
    if (a.buffer != kNoResource && !a.per_instance) d.vertex_input_bytes += (uint32_t(a.format) + 1) * 4;
  for (ResourceId b : cmd.bindings.buffers)
    if (b != kNoResource) d.buffers.push_back(b);
  for (ResourceId t : cmd.bindings.textures)
    if (t != kNoResource) d.textures.push_back(t);
  d.subpass = subpass_;
  if (cmd.count >= 3) uniform_blocks(cmd.bindings, d);
  if (cmd.pipeline.fs)
    for (const BlendTarget& b : cmd.pipeline.blend) d.writes_color = d.writes_color || b.write_mask != 0;
  d.writes_depth = cmd.pipeline.depth_stencil.depth_test && cmd.pipeline.depth_stencil.depth_write;
  // Vertex shader invocations through the architecture's post-transform cache (a FIFO, as the
  // functional pipeline's 32-entry count). Indexed draws: fetch_stream counts them on the index stream
  // it walks anyway (the misses of count_vertex_cache_misses' FIFO), so the stream is read once.
  if (cmd.count < 3) {
    d.vertices_shaded = 0;
  } else if (cmd.index_buffer == kNoResource) {
    d.vertices_shaded = int64_t(cmd.count) * cmd.instance_count;
  }
  // Both fidelities see the fetch stream (the fast one through a closed-form L2, charge_geometry_fetch):
  // a mesh drawn again in a pass re-reads lines L2 still holds, which a per-draw rule cannot know.
  if (dev_) {
    if (cmd.count >= 3) {
      if (!fetch_from_inputs_) fetch_stream(cmd, d);
    }
    else d.fetch_known = true;  // the device draws nothing: no fetch
  }
  // Detailed tilers that fetch binned primitives again in the fragment phase need each primitive's
  // addresses (arch/model_tbr.cpp refetch_stream); the fast fidelity keeps its closed form.
  // Fast DVS: the layout too, for the share of the vertex lines that binned primitives touch (dvs_lines).
  if (dev_ && cmd.count >= 3 && cfg_.s("model.kind") != "imr") {
    const std::string& mode = cfg_.s("geometry.mode");
    if ((mode == "visibility_stream" && cfg_.s("model.fidelity") != "fast") || mode == "dvs") refetch_layout(cmd, d);
  }
  pending_draws_.push_back(std::move(d));
}

namespace {
// A draw's index range and per-vertex attribute streams at their buffers' addresses, as fetch_stream and
// refetch_layout read them (per-instance data is not counted, as in the fast rule). `valid` false: the
// index range is outside its buffer (the device refuses the draw).
struct VertexStreams {
  bool valid = true;
  const uint32_t* indices = nullptr;  // null: non-indexed
  uint64_t index_address = 0;
  std::vector<DrawCost::Refetch::Attribute> attributes;
};
VertexStreams vertex_streams(Device& dev, const DrawCommand& cmd) {
  VertexStreams v;
  if (cmd.index_buffer != kNoResource) {
    const Buffer& ib = dev.buffer(cmd.index_buffer);
    if ((uint64_t(cmd.first_index) + cmd.count) * 4 > ib.bytes.size()) return VertexStreams{false};
    v.indices = reinterpret_cast<const uint32_t*>(ib.bytes.data()) + cmd.first_index;
    v.index_address = ib.base_address + uint64_t(cmd.first_index) * 4;
  }
  for (const VertexAttribute& a : cmd.attributes)
    if (a.buffer != kNoResource && !a.per_instance)
      v.attributes.push_back({dev.buffer(a.buffer).base_address + a.offset_bytes, a.stride_bytes, (uint32_t(a.format) + 1) * 4ull});
  return v;
}
}  // namespace

void ArchModel::refetch_layout(const DrawCommand& cmd, DrawCost& d) const {
  VertexStreams v = vertex_streams(*const_cast<Device*>(dev_), cmd);  // Device::buffer has no const overload; only read
  if (!v.valid) return;
  DrawCost::Refetch& r = d.refetch;
  r.triangles = cmd.count / 3;
  r.vertices = cmd.count;
  if (v.indices) {
    r.indices.assign(v.indices, v.indices + cmd.count);  // a copy: the buffer may change after the pass
    r.index_address = v.index_address;
    r.vertices = r.indices.empty() ? 0 : *std::max_element(r.indices.begin(), r.indices.end()) + 1;
  }
  r.attributes = std::move(v.attributes);
  r.known = true;
}

void ArchModel::fetch_stream(const DrawCommand& cmd, DrawCost& d) const {
  Device& dev = *const_cast<Device*>(dev_);  // Device::buffer has no const overload; only read
  const uint64_t line = uint64_t(cfg_.i("cache.l2_line_bytes"));
  // A shift for the usual power-of-two line: two divisions per touch were most of this loop's time.
  const int shift = std::has_single_bit(line) ? std::countr_zero(line) : -1;
  auto line_of = [line, shift](uint64_t a) { return shift >= 0 ? a >> shift : a / line; };
  const VertexStreams streams = vertex_streams(dev, cmd);
  if (!streams.valid) return;  // the device refuses it
  const uint32_t* idx = streams.indices;
  const uint64_t index_base = streams.index_address;
  const std::vector<DrawCost::Refetch::Attribute>& attrs = streams.attributes;
  // Each stream (the indices, each attribute) sends a line to L2 when it leaves the line it read last
  // (a one-line fetch buffer per stream: consecutive indices and vertices of a line coalesce).
  std::vector<uint64_t> last(attrs.size() + 1, ~0ull);
  // Address space for 16 M lines (128 MiB) at once: the allocator advises it as transparent huge pages
  // and only the pages written are faulted in, where a vector doubling from small would fault and copy
  // every size on its way (its clears were more than the 4 KiB faults of a vector per draw).
  if (fetch_pool_.capacity() == 0) fetch_pool_.reserve(size_t(1) << 24);
  d.fetch_begin = fetch_pool_.size();
  auto touch = [&](uint64_t begin, uint64_t bytes, uint64_t tag, size_t stream) {
    uint64_t& prev = last[stream];
    for (uint64_t l = line_of(begin), e = line_of(begin + bytes - 1); l <= e; ++l)
      if ((l | tag) != prev) fetch_pool_.push_back(prev = l | tag);
  };
  // The FIFO post-transform cache of count_vertex_cache_misses (its misses are d.vertices_shaded):
  // indexed draws fetch a vertex's attributes when it misses; non-indexed draws read no index buffer and fetch every
  // vertex (no reuse without indices). A vertex is held while fewer than `entries` vertices were inserted
  // after it: its insertion number is kept per vertex index, numbered on from draw to draw (fifo_stamp_),
  // so an entry of an earlier draw is below this draw's first number and the table is never cleared.
  const uint32_t entries = uint32_t(cfg_.i("geometry.vertex_cache_entries"));
  uint64_t insertions = 0;
  if (idx) {
    if (fifo_clock_ > ~uint32_t(0) - uint64_t(cmd.count)) {  // the numbers would wrap: start again from 0
      std::fill(fifo_stamp_.begin(), fifo_stamp_.end(), 0u);
      fifo_clock_ = 0;
    }
    const uint32_t start = uint32_t(fifo_clock_);
    uint32_t clock = start;
    for (uint32_t i = 0; i < cmd.count; ++i) {
      touch(index_base + uint64_t(i) * 4, 4, 0, 0);
      const uint32_t v = idx[i];
      if (v >= fifo_stamp_.size()) fifo_stamp_.resize(std::max<size_t>(size_t(v) + 1, fifo_stamp_.size() * 2), 0u);
      uint32_t& at = fifo_stamp_[v];
      if (at > start && clock - at < entries) continue;
      at = ++clock;
      for (size_t k = 0; k < attrs.size(); ++k)
        touch(attrs[k].address + uint64_t(v) * attrs[k].stride, attrs[k].bytes, DrawCost::kVertexLine, k + 1);
    }
    insertions = clock - start;
    fifo_clock_ = clock;
  } else {
    for (uint32_t v = 0; v < cmd.count; ++v)
      for (size_t k = 0; k < attrs.size(); ++k)
        touch(attrs[k].address + uint64_t(v) * attrs[k].stride, attrs[k].bytes, DrawCost::kVertexLine, k + 1);
  }
  if (idx) d.vertices_shaded = int64_t(insertions) * cmd.instance_count;
  d.fetch_count = fetch_pool_.size() - d.fetch_begin;
  d.fetch_known = true;
  d.fetch_instances = cmd.instance_count;
}

void ArchModel::uniform_blocks(const Bindings& b, DrawCost& d) const {
  d.uniform_bytes = uint32_t(b.uniforms.size());
  if (b.view != kNoResource && dev_) {
    const Buffer& v = const_cast<Device*>(dev_)->buffer(b.view);  // Device::buffer has no const overload; only read
    d.view_block_address = v.base_address;
    d.view_block_bytes = v.bytes.size();
  }
}

void ArchModel::on_dispatch(const DispatchCommand& cmd) {
  DrawCost d;
  if (uint64_t(cmd.groups.x) * cmd.groups.y * cmd.groups.z != 0) uniform_blocks(cmd.bindings, d);
  if (cmd.cs) {
    d.fs = cmd.cs->dispatch_cost(cmd.bindings.uniforms);  // loop counts in uniforms set the cost
    const glm::uvec3 ls = cmd.cs->local_size();
    d.invocations = uint64_t(cmd.groups.x) * cmd.groups.y * cmd.groups.z * (uint64_t(ls.x) * ls.y * ls.z);
  }
  for (ResourceId b : cmd.bindings.buffers)
    if (b != kNoResource) d.buffers.push_back(b);
  for (ResourceId b : cmd.rw_buffers)
    if (b != kNoResource) {
      d.buffers.push_back(b);
      frame_written_buffers_.push_back(b);
    }
  pending_draws_.push_back(std::move(d));
}

void ArchModel::finish_pass(PassCost cost) {
  cost.time_ms = cost.cycles / (cfg_.f("core.clock_mhz") * 1e3);
  frame_.name = "frame";
  frame_.mode = cost.mode;
  frame_.accumulate(cost);
  passes_.push_back(std::move(cost));
  pending_draws_.clear();
}

namespace {
std::map<std::string, ArchModelFactory>& registry() {
  static std::map<std::string, ArchModelFactory> r;
  return r;
}
}  // namespace

void register_arch_model(const std::string& kind_fidelity, ArchModelFactory f) { registry()[kind_fidelity] = std::move(f); }

std::vector<std::string> arch_model_names() {
  std::vector<std::string> names;
  for (const auto& [n, f] : registry()) names.push_back(n);
  return names;
}

namespace arch {
void register_imr_models();
void register_tbr_models();
}  // namespace arch

std::unique_ptr<ArchModel> make_arch_model(const ArchConfig& cfg) {
  // Explicit registration: static initialisers in a static library are dropped by the linker.
  static const bool registered = [] {
    arch::register_imr_models();
    arch::register_tbr_models();
    return true;
  }();
  (void)registered;
  const std::string key = cfg.s("model.kind") + "/" + cfg.s("model.fidelity");
  auto it = registry().find(key);
  if (it == registry().end()) {
    std::string have;
    for (const auto& n : arch_model_names()) have += (have.empty() ? "" : ", ") + n;
    throw InputError("architecture '" + cfg.name + "': no model for model.kind/model.fidelity = " + key +
                     " (" + cfg.set_by.at("model.fidelity") + "); available: " + have);
  }
  return it->second(cfg);
}

}  // namespace tessera

namespace tessera::arch {

// ---- caches ----

SetAssocCache::SetAssocCache(uint64_t bytes, uint32_t line_bytes, uint32_t ways, SetIndex index)
    : line_bytes_(line_bytes), ways_(std::max(1u, ways)), index_(index) {
  // Sets rounded down to a power of two so the index is a mask (the host cost of a lookup matters).
  sets_ = std::bit_floor(std::max<uint64_t>(1, bytes / line_bytes / ways_));
  set_bits_ = std::countr_zero(sets_);
  tags_.assign(sets_ * ways_, ~0ull);
  stamp_.assign(sets_ * ways_, 0);
}

void SetAssocCache::reset() {
  std::fill(tags_.begin(), tags_.end(), ~0ull);
  std::fill(stamp_.begin(), stamp_.end(), 0);
  clock_ = 0;
}

uint64_t SetAssocCache::set_of(uint64_t line) const {
  if (index_ == SetIndex::Low17 || set_bits_ == 0) return (line ^ (line >> 17)) & (sets_ - 1);
  return (line * 0x9E3779B97F4A7C15ull) >> (64 - set_bits_);
}

bool SetAssocCache::access_line(uint64_t line) {
  // Lines are hashed to sets so power-of-two texture strides do not all land in one set.
  const uint64_t set = set_of(line);
  uint64_t* tag = &tags_[set * ways_];
  uint64_t* stamp = &stamp_[set * ways_];
  ++clock_;
  uint32_t victim = 0;
  for (uint32_t w = 0; w < ways_; ++w) {
    if (tag[w] == line) {
      stamp[w] = clock_;
      return true;
    }
    if (stamp[w] < stamp[victim]) victim = w;
  }
  tag[victim] = line;
  stamp[victim] = clock_;
  return false;
}

void TileTextureCache::on_texels(const uint64_t* addresses, uint32_t count, uint32_t texel_bytes) {
  const uint32_t line_bytes = cache_.line_bytes();
  const bool pow2 = std::has_single_bit(line_bytes);
  const int shift = std::countr_zero(line_bytes);
  bytes_read += uint64_t(count) * texel_bytes;
  stats.accesses += count;
  for (uint32_t i = 0; i < count; ++i) {
    const uint64_t line = pow2 ? addresses[i] >> shift : addresses[i] / line_bytes;
    if (line == last_line_ || cache_.access_line(line)) {
      ++stats.hits;
    } else {
      miss_addresses.push_back(line * line_bytes);
    }
    last_line_ = line;
  }
}

TileTextureFootprint::TileTextureFootprint(uint64_t bytes, uint32_t line_bytes, uint32_t ways)
    : shift_(std::countr_zero(std::bit_floor(line_bytes))),
      ways_(std::max(1u, ways)),
      mask_(std::bit_floor(std::max<uint64_t>(1, bytes / line_bytes / ways_)) - 1) {}

void TileTextureFootprint::on_texels(const uint64_t* addresses, uint32_t count, uint32_t texel_bytes) {
  bytes_read += uint64_t(count) * texel_bytes;
  const int shift = shift_;
  walk(count, [addresses, shift](uint32_t i) { return addresses[i] >> shift; });
}

WriteBackCache::WriteBackCache(uint64_t bytes, uint32_t line_bytes, uint32_t ways)
    : line_bytes_(line_bytes), ways_(std::max(1u, ways)) {
  sets_ = std::bit_floor(std::max<uint64_t>(1, bytes / line_bytes / ways_));
  tags_.assign(sets_ * ways_, ~0ull);
  stamp_.assign(sets_ * ways_, 0);
  dirty_.assign(sets_ * ways_, 0);
}

WriteBackCache::Access WriteBackCache::access(uint64_t line, bool write) {
  const uint64_t set = (line ^ (line >> 17)) & (sets_ - 1);
  const size_t base = size_t(set * ways_);
  ++clock_;
  Access out;
  uint32_t victim = 0;
  for (uint32_t w = 0; w < ways_; ++w) {
    if (tags_[base + w] == line) {
      stamp_[base + w] = clock_;
      dirty_[base + w] |= uint8_t(write);
      out.hit = true;
      return out;
    }
    if (stamp_[base + w] < stamp_[base + victim]) victim = w;
  }
  const size_t v = base + victim;
  if (tags_[v] != ~0ull && dirty_[v]) out.evicted_dirty = true, out.victim = tags_[v];
  tags_[v] = line;
  stamp_[v] = clock_;
  dirty_[v] = uint8_t(write);
  return out;
}

std::vector<uint64_t> WriteBackCache::take_dirty() {
  std::vector<uint64_t> out;
  for (size_t i = 0; i < tags_.size(); ++i)
    if (tags_[i] != ~0ull && dirty_[i]) out.push_back(tags_[i]), dirty_[i] = 0;
  return out;
}

// ---- compression ----

namespace {
// The first-level texture cache's geometry from the preset (cache.texture_*): the cost tiles' and compute
// chunks' buffer rules take it from here (resolve_fragments, compute_buffer_lines).
TextureCacheShape texture_cache_shape(const ArchConfig& cfg) {
  TextureCacheShape shape;
  shape.bytes = uint64_t(cfg.i("cache.texture_bytes"));
  shape.line_bytes = uint32_t(cfg.i("cache.texture_line_bytes"));
  shape.ways = uint32_t(cfg.i("cache.texture_ways"));
  return shape;
}

// Min and max of every byte lane over the block, one pass over contiguous bytes; BPP > 0 fixes the
// pixel size at compile time so the lane loop unrolls (the common 4/8/16-byte pixels).
template <uint32_t BPP>
void lane_bounds(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bpp_runtime, uint8_t* lo, uint8_t* hi) {
  const uint32_t bpp = BPP ? BPP : bpp_runtime;
  for (uint32_t y = 0; y < h; ++y) {
    const uint8_t* p = rows[y];
    for (uint32_t x = 0; x < w; ++x, p += bpp)
      for (uint32_t lane = 0; lane < bpp; ++lane) {
        lo[lane] = std::min(lo[lane], p[lane]);
        hi[lane] = std::max(hi[lane], p[lane]);
      }
  }
}
}  // namespace

uint64_t block_payload_bits(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bpp) {
  uint8_t lo[256], hi[256];
  TESSERA_CHECK(bpp <= 256, "compression block of at most 256 bytes per pixel");
  std::fill(lo, lo + bpp, uint8_t(255));
  std::fill(hi, hi + bpp, uint8_t(0));
  switch (bpp) {
    case 4: lane_bounds<4>(rows, w, h, bpp, lo, hi); break;
    case 8: lane_bounds<8>(rows, w, h, bpp, lo, hi); break;
    case 16: lane_bounds<16>(rows, w, h, bpp, lo, hi); break;
    default: lane_bounds<0>(rows, w, h, bpp, lo, hi); break;
  }
  uint64_t bits = 0;
  for (uint32_t lane = 0; lane < bpp; ++lane) {
    const uint32_t range = uint32_t(hi[lane] - lo[lane]) + 1;
    const uint32_t lane_bits = range <= 1 ? 0 : uint32_t(std::bit_width(range - 1));
    // A lane that varies stores a base byte plus lane_bits per texel.
    if (lane_bits) bits += 8 + uint64_t(lane_bits) * w * h;
  }
  return bits;
}

namespace {

// A block's estimated payload rounded up to the format's storage unit, never more than the raw block.
uint64_t payload_in_units(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bpp, uint64_t unit_bytes) {
  const uint64_t raw = uint64_t(w) * h * bpp;
  const uint64_t bytes = (block_payload_bits(rows, w, h, bpp) + 7) / 8;
  return std::min(raw, (bytes + unit_bytes - 1) / unit_bytes * unit_bytes);
}

// AFBC: 16x16 superblocks, a 16-byte header each; the body in 16-byte units; a constant block is
// header only (Arm's "solid colour" blocks). Not for MSAA.
class Afbc final : public Compressor {
 public:
  std::string name() const override { return "afbc"; }
  void block_px(uint32_t, uint32_t& w, uint32_t& h) const override { w = h = 16; }
  CompressedSize block(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bpp) const override {
    return {payload_in_units(rows, w, h, bpp, 16), 16};
  }
};

// UBWC: 256-byte blocks (16x4 px for <= 4 B/px, 8x4 for 8, 4x4 for 16: Mesa fd6_layout.c), stored in
// 32-byte units; 1 byte of metadata per block.
class Ubwc final : public Compressor {
 public:
  std::string name() const override { return "ubwc"; }
  bool applies(uint32_t) const override { return true; }
  void block_px(uint32_t bpp, uint32_t& w, uint32_t& h) const override {
    w = bpp <= 4 ? 16 : bpp <= 8 ? 8 : 4;
    h = 4;
  }
  CompressedSize block(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bpp) const override {
    return {payload_in_units(rows, w, h, bpp, 32), 1};
  }
};

// DCC (delta colour compression): 8x8 blocks compressed to 1/8, 1/4, 1/2 or 1/1 of their size (the
// Pascal whitepaper's 8:1/4:1/2:1 modes); half a byte of metadata per block, rounded up per surface.
class Dcc final : public Compressor {
 public:
  std::string name() const override { return "dcc"; }
  bool applies(uint32_t) const override { return true; }
  void block_px(uint32_t, uint32_t& w, uint32_t& h) const override { w = h = 8; }
  CompressedSize block(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bpp) const override {
    const uint64_t raw = uint64_t(w) * h * bpp;
    const uint64_t bytes = (block_payload_bits(rows, w, h, bpp) + 7) / 8;
    uint64_t out = raw;
    for (uint64_t ratio : {8, 4, 2})
      if (bytes <= raw / ratio) {
        out = raw / ratio;
        break;
      }
    return {out, 0};  // metadata added per surface by surface_write (half a byte per block)
  }
};

// Apple AGX (Mesa src/asahi/layout/layout.h): render targets compressed by the pixel back end in 16x16
// tiles of eight 8x4 subtiles, 8 bytes of metadata per tile (one mode byte per subtile); a solid subtile
// is metadata only. MSAA surfaces compress too. Subtile bodies in 16-byte units (Tessera assumption).
class Agx final : public Compressor {
 public:
  std::string name() const override { return "agx"; }
  bool applies(uint32_t) const override { return true; }
  void block_px(uint32_t, uint32_t& w, uint32_t& h) const override { w = h = 16; }
  CompressedSize block(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bpp) const override {
    uint64_t payload = 0;
    const uint8_t* sub[4];
    for (uint32_t y0 = 0; y0 < h; y0 += 4)
      for (uint32_t x0 = 0; x0 < w; x0 += 8) {
        const uint32_t sw = std::min(8u, w - x0), sh = std::min(4u, h - y0);
        for (uint32_t y = 0; y < sh; ++y) sub[y] = rows[y0 + y] + size_t(x0) * bpp;
        payload += payload_in_units(sub, sw, sh, bpp, 16);
      }
    return {payload, 8};
  }
};

}  // namespace

std::unique_ptr<Compressor> make_compressor(const std::string& name) {
  if (name == "afbc") return std::make_unique<Afbc>();
  if (name == "ubwc" || name == "plane") return std::make_unique<Ubwc>();  // depth "plane": same estimator
  if (name == "dcc") return std::make_unique<Dcc>();
  if (name == "agx") return std::make_unique<Agx>();
  return nullptr;
}

SurfaceWrite surface_write(const Texture& t, uint32_t width, uint32_t height, const Compressor* c,
                           std::vector<uint32_t>* te_crcs, uint32_t te_block_px, const PixelCounts* touched,
                           uint32_t level, uint32_t layer) {
  SurfaceWrite out;
  const uint32_t bpp = t.texel_bytes() * t.samples();  // samples of a pixel are adjacent
  width = std::min(width, t.width(level));
  height = std::min(height, t.height(level));
  // Transaction elimination first: which TE blocks are unchanged since the last write.
  std::vector<uint8_t> skip;
  uint32_t te_x = 0;
  if (te_crcs) {
    te_x = (width + te_block_px - 1) / te_block_px;
    const uint32_t te_y = (height + te_block_px - 1) / te_block_px;
    std::vector<uint32_t> crcs(size_t(te_x) * te_y);
    // Every block's signature is independent: rows of blocks in parallel (a full-screen surface is
    // megabytes of CRC at the end of each pass).
    tbb::parallel_for(uint32_t(0), te_y, [&](uint32_t by) {
      for (uint32_t bx = 0; bx < te_x; ++bx) {
        uint32_t crc = 0;
        const uint32_t x0 = bx * te_block_px, x1 = std::min(width, x0 + te_block_px);
        for (uint32_t y = by * te_block_px; y < std::min(height, (by + 1) * te_block_px); ++y)
          crc = crc32c(t.data(t.offset(level, layer, x0, y)), size_t(x1 - x0) * bpp, crc);
        crcs[size_t(by) * te_x + bx] = crc;
      }
    });
    skip.assign(crcs.size(), 0);
    if (te_crcs->size() == crcs.size())
      for (size_t i = 0; i < crcs.size(); ++i) skip[i] = crcs[i] == (*te_crcs)[i];
    out.te_blocks = crcs.size();
    out.te_skipped = uint64_t(std::count(skip.begin(), skip.end(), 1));
    *te_crcs = std::move(crcs);
  }
  uint32_t bw = te_block_px ? te_block_px : 16, bh = bw;
  if (c) c->block_px(bpp, bw, bh);
  // Rows of compression blocks in parallel; their integer sums are added in row order.
  struct RowSum {
    uint64_t blocks = 0, raw = 0, payload = 0, metadata = 0;
  };
  const uint32_t block_rows = (height + bh - 1) / bh;
  std::vector<RowSum> row_sums(block_rows);
  tbb::parallel_for(uint32_t(0), block_rows, [&](uint32_t r) {
    RowSum& sum = row_sums[r];
    const uint32_t y0 = r * bh, h = std::min(bh, height - y0);
    std::vector<const uint8_t*> rows(bh);
    for (uint32_t x0 = 0; x0 < width; x0 += bw) {
      const uint32_t w = std::min(bw, width - x0);
      if (te_crcs && skip[size_t(y0 / te_block_px) * te_x + x0 / te_block_px]) continue;
      if (touched && touched->width >= width && touched->height >= height) {
        bool any = false;
        for (uint32_t y = y0; y < y0 + h && !any; ++y)
          for (uint32_t x = x0; x < x0 + w && !any; ++x) any = touched->rasterized[size_t(y) * touched->width + x] != 0;
        if (!any) continue;
      }
      ++sum.blocks;
      sum.raw += uint64_t(w) * h * bpp;
      if (!c) {
        sum.payload += uint64_t(w) * h * bpp;
        continue;
      }
      for (uint32_t y = 0; y < h; ++y) rows[y] = t.data(t.offset(level, layer, x0, y0 + y));
      CompressedSize s = c->block(rows.data(), w, h, bpp);
      sum.payload += s.payload_bytes;
      sum.metadata += s.metadata_bytes;
    }
  });
  uint64_t blocks = 0;
  for (const RowSum& r : row_sums) {
    blocks += r.blocks;
    out.raw_bytes += r.raw;
    out.payload_bytes += r.payload;
    out.metadata_bytes += r.metadata;
  }
  if (c && c->name() == "dcc") out.metadata_bytes += (blocks + 1) / 2;
  return out;
}

// ---- tile sizing: arch/tile_sizers.cpp ----

// ---- observer plumbing ----

ObservingModel::ObservingModel(const ArchConfig& cfg)
    : ArchModel(cfg),
      hsr_(make_hsr_rule(cfg)),  // from the config alone: one rule for every pass
      detailed_(cfg.s("model.fidelity") != "fast"),
      sampled_(cfg.s("model.fidelity") == "sampled"),
      clock_mhz_(cfg.f("core.clock_mhz")) {
  // A work block must tile the functional raster tile exactly (so no cache domain spans two of them).
  const int64_t b = cfg.i("core.work_block_px");
  if (!std::has_single_bit(uint64_t(b)) || Device::kTilePx % uint32_t(b) != 0)
    throw InputError("architecture '" + cfg.name + "': core.work_block_px = " + std::to_string(b) +
                     " must be a power of two from 8 to " + std::to_string(Device::kTilePx) + " (" +
                     cfg.set_by.at("core.work_block_px") + ")");
}

void ObservingModel::begin_pass(const RenderPassDesc& d) {
  desc_ = d;
  width_ = d.width;
  height_ = d.height;
  if ((width_ == 0 || height_ == 0) && dev_ && !d.attachments.empty() && d.attachments[0].texture != kNoResource) {
    width_ = dev_->texture(d.attachments[0].texture).width();
    height_ = dev_->texture(d.attachments[0].texture).height();
  }
  subpasses_.clear();
  primitives_known_ = true;
  reset_raster_tiles();
  pending_draws_.clear();  // on_draw calls come after begin_render_pass
  fetch_pool_.clear();     // the last pass's draws_ are costed: their lines are not read again
  subpass_ = 0;
  compute_pass_ = d.kind == PassKind::Compute;
  domain_textures_.clear();
  std::fill(quad_sink_used_.begin(), quad_sink_used_.end(), 0);
  if (!compute_pass_) {
    grid_ = cost_grid(d);
  }
  fast_pass_ = passes_begun_++;
  fast_blob_ = surface_blob_ = targets_blob_ = nullptr;
  targets_done_ = false;
  deferred_units_.clear();
  deferred_.counts.clear();
  deferred_misses_ = 0;
  surface_at_ = 0;
  surface_rec_.clear();
  if (fast_inputs_) {
    const uint64_t tb = uint64_t(cfg_.i("cache.texture_bytes"));
    const uint32_t tl = uint32_t(cfg_.i("cache.texture_line_bytes"));
    const uint32_t tw = uint32_t(cfg_.i("cache.texture_ways"));
    fast_key_ = compute_pass_ ? fast_compute_key(tb, tl, tw) : fast_render_key(grid_, hsr_, tb, tl, tw);
    if (surface_key_.empty()) surface_key_ = fast_surface_key(cfg_);
    if (fast_inputs_->mode() == FastInputs::Mode::Replay) {
      if (!detailed_) {
        fast_blob_ = fast_inputs_->find(fast_pass_, fast_key_);
        fast_blob_version_ = compute_pass_ ? kFastComputeVersion : kFastRenderVersion;
        if (!fast_blob_) {
          // Format 3 and 4 files: the layout before the deferred addresses, under its own key (which the
          // pass's L2 keys then name too).
          const int v = fast_blob_version_ - 1;
          std::string legacy = compute_pass_ ? fast_compute_key(tb, tl, tw, v) : fast_render_key(grid_, hsr_, tb, tl, tw, v);
          if ((fast_blob_ = fast_inputs_->find(fast_pass_, legacy))) fast_key_ = std::move(legacy), fast_blob_version_ = v;
        }
      }
      if (fast_blob_) surface_blob_ = fast_inputs_->find(fast_pass_, surface_key_);
      // Several subpasses: each attachment's fragments too (a file from before targets/v1 has none).
      const bool by_target = fast_blob_ && !compute_pass_ && d.subpasses.size() >= 2 && may_render_direct();
      if (by_target) targets_blob_ = fast_inputs_->find(fast_pass_, fast_targets_key(fast_key_));
      // Without all, this pass needs what the file holds beside them: tile ops, pixel planes, texels.
      if (!fast_blob_ || !surface_blob_ || (by_target && !targets_blob_))
        fast_blob_ = surface_blob_ = targets_blob_ = nullptr, fast_inputs_->need_streams(fast_pass_);
    }
  }
  // The index and vertex fetch (geometry/v1): fast render passes with a device, recorded or read back
  // whether or not the pass's other inputs are (it depends on the draws alone).
  geometry_blob_ = nullptr;
  geometry_key_.clear();
  if (fast_inputs_ && !detailed_ && !compute_pass_ && dev_) {
    geometry_key_ = fast_geometry_key(uint32_t(cfg_.i("cache.l2_line_bytes")), uint32_t(cfg_.i("geometry.vertex_cache_entries")));
    if (fast_inputs_->mode() == FastInputs::Mode::Replay) geometry_blob_ = fast_inputs_->find(fast_pass_, geometry_key_);
  }
  fetch_from_inputs_ = geometry_blob_ != nullptr;
}

SurfaceWrite ObservingModel::write_surface(const Texture& t, uint32_t width, uint32_t height, const Compressor* c,
                                           std::vector<uint32_t>* te_crcs, uint32_t te_block_px, const PixelCounts* touched,
                                           uint32_t level, uint32_t layer) const {
  // The call's arguments as far as they are known without texels and pixel planes: a replay checks them.
  const std::vector<uint64_t> args = {t.base_address(), width, height, level, layer, te_block_px, uint64_t(te_crcs != nullptr),
                                      c ? std::hash<std::string>{}(c->name()) & 0xFFFFFFFF : 0};
  if (surface_blob_) {
    std::vector<uint64_t> got;
    const SurfaceWrite w = take_surface_write(*surface_blob_, surface_at_, got, fast_where());
    if (got != args) throw InputError(fast_where() + ": a recorded surface write does not match the pass's");
    return w;
  }
  const SurfaceWrite w = surface_write(t, width, height, c, te_crcs, te_block_px, touched, level, layer);
  if (fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Record && !detailed_) put_surface_write(surface_rec_, args, w);
  return w;
}

void ObservingModel::load_deferred_misses() {
  if (deferred_units_.empty()) return;
  decode_miss_addresses(*fast_blob_, deferred_, deferred_units_, fast_where());
  deferred_units_.clear();
  deferred_.counts.clear();
  deferred_misses_ = 0;
}

std::string ObservingModel::fast_where() const {
  return fast_inputs_->source() + ": fast inputs of pass " + std::to_string(fast_pass_);
}

void ObservingModel::fast_compute_inputs() {
  if (!fast_inputs_) return;
  const uint64_t bytes = uint64_t(cfg_.i("cache.texture_bytes"));
  const uint32_t line = uint32_t(cfg_.i("cache.texture_line_bytes"));
  if (fast_blob_) {
    // The chunks' miss counts; their addresses stay in the blob until a model needs them.
    for (IndexedMisses& u : decode_units(*fast_blob_, fast_where(), fast_blob_version_, &deferred_.at)) {
      if (raster_tiles_.size() <= u.index) raster_tiles_.resize(size_t(u.index) + 1);
      auto& t = raster_tiles_[u.index];
      if (!t) t = std::make_unique<RasterTileState>();
      if (!t->texture) t->texture = std::make_unique<TileTextureFootprint>(bytes, line, uint32_t(cfg_.i("cache.texture_ways")));
      static_cast<TextureMisses&>(*t->texture) = std::move(u.misses);
      if (u.deferred) deferred_units_.push_back(t->texture.get()), deferred_.counts.push_back(u.deferred), deferred_misses_ += u.deferred;
    }
  } else if (fast_inputs_->mode() == FastInputs::Mode::Record && !detailed_) {
    std::vector<IndexedMisses> units;
    for (size_t i = 0; i < raster_tiles_.size(); ++i)
      if (raster_tiles_[i] && raster_tiles_[i]->texture && raster_tiles_[i]->texture->stats.accesses)
        units.push_back({uint32_t(i), *raster_tiles_[i]->texture});
    fast_inputs_->put(fast_pass_, fast_key_, encode_units(units));
  }
}

CostGrid ObservingModel::cost_grid(const RenderPassDesc&) const {
  // An IMR's raster engines hand screen blocks to the cores: the block is the cost tile.
  CostGrid g;
  g.width = width_, g.height = height_;
  g.block_px = uint32_t(cfg_.i("core.work_block_px"));
  g.tile_w = g.tile_h = g.block_px;
  g.finish();
  return g;
}

std::vector<PassAttachment> ObservingModel::desc_attachments(const RenderPassDesc& d) const {
  std::vector<PassAttachment> out;
  for (const AttachmentDesc& ad : d.attachments) {
    PassAttachment a;
    a.desc = &ad;
    if (dev_ && ad.texture != kNoResource) {
      const Texture& t = dev_->texture(ad.texture);
      a.format = t.format();
      a.samples = t.samples();
    }
    a.bytes_per_sample = format_info(a.format).bytes;
    a.depth = is_depth_stencil(a.format);
    out.push_back(a);
  }
  if (d.subpasses.empty()) {
    for (auto& a : out) a.used = true;
  } else {
    for (const SubpassDesc& s : d.subpasses) {
      for (int c : s.colors) out[size_t(c)].used = true;
      for (int c : s.inputs) out[size_t(c)].used = true;
      if (s.depth_stencil >= 0) out[size_t(s.depth_stencil)].used = true;
    }
  }
  return out;
}

void ObservingModel::reset_raster_tiles() {
  if (vertex_sink_) vertex_sink_->reset();
  vertex_sink_used_ = false;
  for (auto& t : raster_tiles_) {
    if (!t) continue;
    if (t->texture) t->texture->reset();
  }
}

void ObservingModel::on_primitives(const uint32_t* draw, const uint32_t* primitive, const int16_t* bounds_px, size_t count) {
  Subpass& s = subpasses_.emplace_back();
  s.index = subpass_;  // a subpass with no primitive has no flush, so flushes and subpasses can differ
  s.draws.assign(draw, draw + count);
  s.bounds.assign(bounds_px, bounds_px + 4 * count);
  // Only the detailed re-fetch and the fast DVS line share read them.
  if (!detailed_ && (cfg_.s("model.kind") == "imr" || cfg_.s("geometry.mode") != "dvs")) return;
  if (primitive) s.primitives.assign(primitive, primitive + count);
  else primitives_known_ = false;
}

TexelSink* ObservingModel::texel_sink(uint32_t tile_index) {
  if (fast_blob_) return nullptr;  // costed from recorded fast inputs
  std::lock_guard<std::mutex> lock(tiles_mutex_);
  if (tile_index == kVertexSinkIndex) {
    // The vertex stage's buffer accesses, draw after draw (serial): its lines as a compute chunk's.
    if (compute_pass_) return nullptr;
    if (!vertex_sink_) {
      const uint32_t line = uint32_t(cfg_.i("cache.texture_line_bytes"));
      vertex_sink_ = std::make_unique<TileTextureFootprint>(uint64_t(cfg_.i("cache.texture_bytes")), line,
                                                            uint32_t(cfg_.i("cache.texture_ways")));
      vertex_sink_->wants_buffer_reads = vertex_sink_->wants_buffer_writes = true;
      vertex_sink_->buffer_line_shift = vertex_sink_->buffer_writes.shift = std::countr_zero(std::bit_floor(line));
    }
    vertex_sink_used_ = true;
    return vertex_sink_.get();
  }
  if (!compute_pass_) {
    // A render pass's raster tile: its quads and their reads.
    if (quad_sinks_.size() <= tile_index) quad_sinks_.resize(tile_index + 1), quad_sink_used_.resize(tile_index + 1, 0);
    auto& q = quad_sinks_[tile_index];
    if (!q) q = std::make_unique<QuadStreamSink>();
    if (!quad_sink_used_[tile_index]) {
      const uint32_t T = Device::kTilePx, tx = (width_ + T - 1) / T;
      const int shift = std::countr_zero(std::bit_floor(uint32_t(cfg_.i("cache.texture_line_bytes"))));
      q->begin(grid_, (tile_index % tx) * T, (tile_index / tx) * T, shift, hsr_.kill_window);
      // Buffer reads per access in the detailed and sampled fidelities (buffers are not among the sampled
      // caches: at any rate they replay whole); fast: their lines per cost tile (add_buffer_lines).
      // One list per raster tile and line size for every model sharing them (the first to ask fills it).
      bool collect = true;
      QuadBufferLines* shared = buffer_share_ ? buffer_share_->lines(tile_index, shift, collect) : nullptr;
      q->use_buffer_lines(shared, collect);
      quad_sink_used_[tile_index] = 1;
    }
    return q.get();
  }
  if (raster_tiles_.size() <= tile_index) raster_tiles_.resize(tile_index + 1);
  auto& t = raster_tiles_[tile_index];
  if (!t) t = std::make_unique<RasterTileState>();
  if (!t->texture) {
    const uint64_t bytes = uint64_t(cfg_.i("cache.texture_bytes"));
    const uint32_t line = uint32_t(cfg_.i("cache.texture_line_bytes"));
    if (detailed_) t->texture = std::make_unique<TileTextureCache>(bytes, line, uint32_t(cfg_.i("cache.texture_ways")));
    else t->texture = std::make_unique<TileTextureFootprint>(bytes, line, uint32_t(cfg_.i("cache.texture_ways")));
    // The chunk's buffer reads per access in every fidelity, as a render pass's: the detailed and sampled
    // ones replay them, the fast one takes each chunk's first-level misses (compute_buffer_lines).
    t->texture->wants_buffer_reads = true;
    t->texture->buffer_line_shift = t->texture->buffer_writes.shift = std::countr_zero(std::bit_floor(line));
    t->texture->wants_buffer_writes = true;
  }
  return t->texture.get();
}

void ObservingModel::on_tile(uint32_t tile_index, const ScreenTile&, uint32_t, const Counters& c) {
  if (compute_pass_) return;
  QuadStreamSink* q = nullptr;
  {
    std::lock_guard<std::mutex> lock(tiles_mutex_);
    if (tile_index < quad_sinks_.size() && quad_sink_used_[tile_index]) q = quad_sinks_[tile_index].get();
  }
  if (q) q->end_subpass(c);  // one thread per tile at a time
}

void ObservingModel::end_pass(const PassRecord& r) {
  if (r.pixels && (width_ == 0 || height_ == 0)) width_ = r.pixels->width, height_ = r.pixels->height;
  draws_ = std::move(pending_draws_);
  pending_draws_.clear();
  if (compute_pass_) fast_compute_inputs();
  if (geometry_blob_) {
    const std::vector<GeometryDraw> g = decode_geometry(*geometry_blob_, draws_.size(), fast_where(), fetch_);
    for (size_t k = 0; k < draws_.size(); ++k)
      draws_[k].vertices_shaded = g[k].vertices_shaded, draws_[k].fetch_known = g[k].fetch_known,
      draws_[k].fetch_instances = g[k].fetch_instances;
  } else {
    fetch_ = geometry_fetch();
    if (!geometry_key_.empty() && fast_inputs_->mode() == FastInputs::Mode::Record) {
      std::vector<GeometryDraw> g(draws_.size());
      for (size_t k = 0; k < draws_.size(); ++k)
        g[k] = {draws_[k].vertices_shaded, draws_[k].fetch_known, draws_[k].fetch_instances};
      fast_inputs_->put(fast_pass_, geometry_key_, encode_geometry(g, fetch_));
    }
  }
  PassCost cost;
  cost.name = r.name;
  cost_pass(r, cost);
  if (surface_blob_ && surface_at_ != surface_blob_->size())
    throw InputError(fast_where() + ": recorded surface writes the pass did not make");
  if (fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Record && !detailed_)
    fast_inputs_->put(fast_pass_, surface_key_, surface_rec_);
  if (cost.tile_sampling.on && cost.bottleneck == "dram")
    // Linearised: only a DRAM-bound pass's cycles move with its estimated bytes.
    cost.tile_sampling.cycles_ci95 = dram_cycles(uint64_t(std::llround(cost.tile_sampling.dram_bytes_ci95)));
  if (cost.draw_sampling.on && cost.bottleneck == "dram")
    cost.draw_sampling.cycles_ci95 = dram_cycles(uint64_t(std::llround(cost.draw_sampling.dram_bytes_ci95)));
  finish_pass(std::move(cost));
  reset_raster_tiles();
  subpasses_.clear();
}

std::vector<PassAttachment> ObservingModel::pass_attachments(const PassRecord& r) const {
  std::vector<PassAttachment> out;
  for (size_t i = 0; i < r.attachments.size(); ++i) {
    PassAttachment a;
    a.desc = &r.attachments[i];
    a.format = r.attachment_info[i].format;
    a.samples = r.attachment_info[i].samples;
    a.bytes_per_sample = format_info(a.format).bytes;
    a.depth = is_depth_stencil(a.format);
    out.push_back(a);
  }
  const std::vector<SubpassDesc>& sps = desc_.subpasses;
  if (sps.empty()) {
    for (auto& a : out) a.used = true;
  } else {
    for (const SubpassDesc& s : sps) {
      for (int c : s.colors) out[size_t(c)].used = true;
      for (int c : s.inputs) out[size_t(c)].used = true;
      if (s.depth_stencil >= 0) out[size_t(s.depth_stencil)].used = true;
    }
  }
  return out;
}

std::vector<FragTile> ObservingModel::fragment_tiles(const PassRecord& r) {
  if (fast_blob_) {
    FragmentResult res = decode_fragments(*fast_blob_, grid_.tiles(), fast_where(), fast_blob_version_, deferred_);
    domain_textures_ = std::move(res.domains);
    if (!deferred_.counts.empty())
      for (size_t d = 0; d < domain_textures_.size(); ++d) deferred_units_.push_back(&domain_textures_[d]), deferred_misses_ += deferred_.counts[d];
    domain_tiles_ = std::move(res.domain_tiles);
    detailed_domains_.clear();
    buffer_reuse_lines_ = std::move(res.buffer_reuse_lines);
    buffer_conflict_misses_ = std::move(res.buffer_conflict_misses);
    return std::move(res.tiles);
  }
  std::vector<QuadStreamSink*> sinks;
  for (size_t i = 0; i < quad_sinks_.size(); ++i) sinks.push_back(quad_sink_used_[i] ? quad_sinks_[i].get() : nullptr);
  TextureCacheShape shape = texture_cache_shape(cfg_);
  shape.detailed = detailed_;
  if (sampled_) {
    plan_tile_sample(r);
    shape.detailed = false;
    shape.detailed_tiles = &tile_plan_.sampled;
  }
  FragmentResult res = resolve_fragments(grid_, r.pixels.get(), sinks, hsr_, shape);
  if (fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Record && !detailed_) {
    fast_inputs_->put(fast_pass_, fast_key_, encode_fragments(res));
    // Records targets/v1 (after resolve_fragments, which marks the LRZ kills), whether or not this pass
    // then renders direct: the blob is the same for every model with the key.
    if (may_render_direct()) subpass_target_fragments(r);
  }
  domain_textures_ = std::move(res.domains);
  domain_tiles_ = std::move(res.domain_tiles);
  detailed_domains_ = std::move(res.detailed_domains);
  buffer_reuse_lines_ = std::move(res.buffer_reuse_lines);
  buffer_conflict_misses_ = std::move(res.buffer_conflict_misses);
  return std::move(res.tiles);
}

void ObservingModel::plan_tile_sample(const PassRecord& r) {
  // Strata from what the functional pipeline knows before any cache runs: primitives whose bounds touch
  // the cost tile, and its overdraw (fragments shaded / pixels).
  const uint32_t T = grid_.tiles();
  std::vector<uint64_t> prims(T, 0), shaded(T, 0);
  for (const Subpass& s : subpasses_)
    for (size_t p = 0; p < s.draws.size(); ++p) {
      const int16_t* b = &s.bounds[4 * p];
      if (b[2] < 0 || b[3] < 0 || grid_.tiles_x == 0) continue;
      const uint32_t x0 = uint32_t(std::max<int16_t>(b[0], 0)) / grid_.tile_w, y0 = uint32_t(std::max<int16_t>(b[1], 0)) / grid_.tile_h;
      const uint32_t x1 = std::min(uint32_t(b[2]) / grid_.tile_w, grid_.tiles_x - 1), y1 = std::min(uint32_t(b[3]) / grid_.tile_h, grid_.tiles_y - 1);
      for (uint32_t y = y0; y <= y1; ++y)
        for (uint32_t x = x0; x <= x1; ++x) ++prims[size_t(y) * grid_.tiles_x + x];
    }
  if (r.pixels && r.pixels->width >= grid_.width && r.pixels->height >= grid_.height)
    for (uint32_t y = 0; y < grid_.height; ++y)
      for (uint32_t x = 0; x < grid_.width; ++x) shaded[grid_.tile_of(x, y)] += r.pixels->shaded[size_t(y) * r.pixels->width + x];
  std::vector<uint32_t> strata(T, 0);
  for (uint32_t t = 0; t < T; ++t) {
    const uint32_t tx = t % std::max(1u, grid_.tiles_x), ty = t / std::max(1u, grid_.tiles_x);
    const double area = double(std::min(grid_.tile_w, grid_.width - tx * grid_.tile_w)) * std::min(grid_.tile_h, grid_.height - ty * grid_.tile_h);
    strata[t] = sampling::tile_stratum(prims[t], area > 0 ? double(shaded[t]) / area : 0.0);
  }
  // Strata ids made dense (the estimator sizes its tables by the largest id).
  std::vector<uint32_t> ids = strata;
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (uint32_t& s : strata) s = uint32_t(std::lower_bound(ids.begin(), ids.end(), s) - ids.begin());
  // A different draw in every pass and frame, the same for any thread count.
  const uint64_t seed = uint64_t(cfg_.i("model.sampling_seed")) * 0x100000001B3ull + uint64_t(frame_index_) * 4096 + passes_.size();
  tile_plan_ = sampling::plan_stratified(strata, cfg_.f("model.sampling_rate"), seed);
}

uint64_t ObservingModel::texel_bytes_read() const {
  uint64_t bytes = 0;
  if (compute_pass_) {
    for (const auto& t : raster_tiles_)
      if (t && t->texture) bytes += t->texture->bytes_read;
  } else {
    for (const TextureMisses& d : domain_textures_) bytes += d.bytes_read;
  }
  return bytes;
}

double footprint_misses(double refs, double distinct, double footprint_bytes, double capacity_bytes) {
  if (refs <= distinct || footprint_bytes <= capacity_bytes) return distinct;
  return distinct + (refs - distinct) * (1.0 - capacity_bytes / footprint_bytes);
}

double lru_held_bytes(double capacity_bytes, uint32_t line_bytes, uint32_t ways) {
  if (capacity_bytes <= 0) return 0.0;
  ways = std::max(1u, ways);
  const uint64_t sets = std::bit_floor(std::max<uint64_t>(1, uint64_t(std::max(capacity_bytes, double(line_bytes))) / line_bytes / ways));
  return double(sets * ways * line_bytes);
}

double reuse_misses(double distinct, const std::vector<uint32_t>& reuse_lines, double capacity_bytes, uint32_t line_bytes, uint32_t ways) {
  if (capacity_bytes <= 0) return distinct + double(reuse_lines.size()) * line_bytes;
  ways = std::max(1u, ways);
  const uint64_t sets = uint64_t(lru_held_bytes(capacity_bytes, line_bytes, ways)) / line_bytes / ways;
  double missed = 0;
  for (size_t i = 0; i < reuse_lines.size(); ++i) {
    if (reuse_lines[i] < ways) continue;
    const double p = set_conflict_miss_probability(reuse_lines[i], sets, ways);
    if (p >= 1.0 - 1e-15) {  // sorted: every longer distance misses too
      missed += double(reuse_lines.size() - i);
      break;
    }
    missed += p;
  }
  return distinct + missed * line_bytes;
}

namespace {

constexpr uint32_t kNoAccess = ~0u;

// Per access, the position of its line's previous access (kNoAccess for the line's first one). The lines
// are split into parts by hash and each part's positions followed in order by its own table, in
// parallel: a line's accesses all fall in one part, so the split does not change the result.
void previous_accesses(std::span<const uint64_t> lines, std::vector<uint32_t, BigAllocatorNoInit<uint32_t>>& prev) {
  const size_t n = lines.size();
  constexpr int kPartBits = 6;
  constexpr size_t kParts = size_t(1) << kPartBits, kChunk = size_t(1) << 16;
  const size_t chunks = (n + kChunk - 1) / kChunk;
  auto part_of = [](uint64_t l) { return size_t((l * 0x9E3779B97F4A7C15ull) >> (64 - kPartBits)); };
  std::vector<uint32_t> at(chunks * kParts, 0);  // per chunk and part: its count, then where it goes
  tbb::parallel_for(size_t(0), chunks, [&](size_t c) {
    uint32_t* k = &at[c * kParts];
    for (size_t i = c * kChunk, e = std::min(n, i + kChunk); i < e; ++i) ++k[part_of(lines[i])];
  });
  std::vector<size_t> part_begin(kParts + 1, 0);
  size_t total = 0;
  for (size_t p = 0; p < kParts; ++p) {  // part-major, chunks in order: each part's positions ascend
    part_begin[p] = total;
    for (size_t c = 0; c < chunks; ++c) {
      const uint32_t k = at[c * kParts + p];
      at[c * kParts + p] = uint32_t(total);
      total += k;
    }
  }
  part_begin[kParts] = total;
  // Each part's lines and positions side by side, so a part's walk reads one contiguous run (reading
  // lines[pos] instead costs a memory line per access in every part).
  const std::vector<uint32_t> start(at);
  std::vector<std::pair<uint64_t, uint32_t>, BigAllocatorNoInit<std::pair<uint64_t, uint32_t>>> run(n);
  tbb::parallel_for(size_t(0), chunks, [&](size_t c) {
    uint32_t* to = &at[c * kParts];
    for (size_t i = c * kChunk, e = std::min(n, i + kChunk); i < e; ++i) run[to[part_of(lines[i])]++] = {lines[i], uint32_t(i)};
  });
  std::vector<uint32_t, BigAllocatorNoInit<uint32_t>> prev_in_run(n);
  tbb::parallel_for(size_t(0), kParts, [&](size_t p) {
    // Open addressing (key line + 1, 0 = empty; line -> its latest position), grown at half load. At
    // most 1024 slots to start, fewer for a small part (a part holds no more distinct lines than
    // accesses): 64 fixed tables of 16 KiB were zero-filled for every pass, most of them for a few lines.
    const size_t count = part_begin[p + 1] - part_begin[p];
    if (count == 0) return;
    std::vector<std::pair<uint64_t, uint32_t>> last(std::min<size_t>(1024, std::bit_ceil(2 * count + 2)), {0, 0});
    size_t used = 0;
    auto slot = [&](uint64_t key) -> std::pair<uint64_t, uint32_t>& {
      const uint64_t mask = last.size() - 1;
      uint64_t h = (key * 0x9E3779B97F4A7C15ull) >> 17;
      while (last[h & mask].first != 0 && last[h & mask].first != key) ++h;
      return last[h & mask];
    };
    for (size_t k = part_begin[p]; k < part_begin[p + 1]; ++k) {
      const auto [line, i] = run[k];
      auto* e = &slot(line + 1);
      if (e->first != 0) {
        prev_in_run[k] = e->second;
      } else {
        prev_in_run[k] = kNoAccess;
        e->first = line + 1;
        if (2 * ++used > last.size()) {
          std::vector<std::pair<uint64_t, uint32_t>> old(std::move(last));
          last.assign(old.size() * 2, {0, 0});
          for (const auto& o : old)
            if (o.first) slot(o.first) = o;
          e = &slot(line + 1);
        }
      }
      e->second = i;
    }
  });
  prev.resize(n);
  tbb::parallel_for(size_t(0), chunks, [&](size_t c) {  // back into stream order
    std::array<uint32_t, kParts> from;
    std::copy_n(&start[c * kParts], kParts, from.begin());
    for (size_t i = c * kChunk, e = std::min(n, i + kChunk); i < e; ++i) prev[i] = prev_in_run[from[part_of(lines[i])]++];
  });
}

// Fenwick tree over [0, size): add and prefix counts.
struct Counts {
  std::vector<uint32_t> t;
  explicit Counts(size_t size) : t(size + 1, 0) {}
  void add(size_t i, uint32_t v) {
    for (++i; i < t.size(); i += i & (~i + 1)) t[i] += v;
  }
  uint32_t prefix(size_t i) const {  // entries in [0, i)
    uint32_t s = 0;
    for (; i > 0; i -= i & (~i + 1)) s += t[i];
    return s;
  }
};

}  // namespace

std::vector<uint32_t> stack_distances(const std::vector<uint64_t>& lines, size_t block) {
  std::vector<uint32_t> out(lines.size());
  stack_distances(lines, out.data(), block);
  return out;
}

void stack_distances(std::span<const uint64_t> lines, uint32_t* out, size_t block) {
  const size_t n = lines.size();
  TESSERA_CHECK(n < kColdDistance, "fewer than 2^32 accesses in one stream");
  if (n == 0) return;
  // The distance of access i whose line was last accessed at p is the number of distinct lines in
  // (p, i). The stream is cut into blocks counted in parallel (a serial sweep keeps one Fenwick tree
  // over all positions; here each block has small ones of its own):
  // - p in i's block: the i - p - 1 accesses in between less those that repeat a line of (p, i), which
  //   are the ones whose previous access is after p (a tree over the block's previous positions);
  // - p in an earlier block a, i in block b (starting at s): the lines of (p, s), plus those of [s, i),
  //   less the lines in both, which are the earlier first-in-block accesses k of the block whose
  //   previous access lies in (p, s). The lines of (p, s) are the positions j in (p, s) whose next access
  //   is at s or later: in block a, counted per block in a backward sweep over the blocks their next
  //   accesses fall in; in the blocks between, a per-block table of how many of their positions are
  //   next accessed in block b or later.
  // All counts are integers, so the result does not depend on the blocks or the threads.
  if (block == 0) block = std::max<size_t>(size_t(1) << 16, (n + 1023) / 1024);
  const size_t blocks = (n + block - 1) / block;
  std::vector<uint32_t, BigAllocatorNoInit<uint32_t>> prev, next(n);
  previous_accesses(lines, prev);
  const size_t chunks = (n + (size_t(1) << 16) - 1) >> 16;
  tbb::parallel_for(size_t(0), chunks, [&](size_t c) {
    for (size_t i = c << 16, e = std::min(n, i + (size_t(1) << 16)); i < e; ++i) next[i] = kNoAccess;
  });
  tbb::parallel_for(size_t(0), chunks, [&](size_t c) {
    for (size_t i = c << 16, e = std::min(n, i + (size_t(1) << 16)); i < e; ++i)
      if (prev[i] != kNoAccess) next[prev[i]] = uint32_t(i);
  });
  // The block of j's next access (`blocks` for none).
  auto dies = [&](size_t j) { return next[j] == kNoAccess ? blocks : size_t(next[j]) / block; };
  // beyond[b * (blocks + 1) + c]: positions of blocks c' in [0, c), c' < b, whose next access is in block b
  // or later (only c <= b is filled): the column sums of the survivors table, prefix over c.
  std::vector<uint32_t> beyond(blocks * (blocks + 1), 0);
  {
    std::vector<uint32_t> survive(blocks * (blocks + 1), 0);  // [c * (blocks + 1) + b]: of block c, next at block >= b
    tbb::parallel_for(size_t(0), blocks, [&](size_t c) {
      uint32_t* h = &survive[c * (blocks + 1)];
      for (size_t j = c * block, e = std::min(n, j + block); j < e; ++j) ++h[dies(j)];
      for (size_t b = blocks; b-- > 0;) h[b] += h[b + 1];
    });
    tbb::parallel_for(size_t(0), blocks, [&](size_t b) {
      uint32_t* col = &beyond[b * (blocks + 1)];
      for (size_t c = 0; c < b; ++c) col[c + 1] = col[c] + survive[c * (blocks + 1) + b];
    });
  }
  // Per j whose next access i is in a later block b: the positions after j in j's block whose next access
  // is in block b or later (kept in out[i] until i's block is swept).
  tbb::parallel_for(size_t(0), blocks, [&](size_t a) {
    Counts later(blocks + 1);
    uint32_t inserted = 0;
    for (size_t j = std::min(n, (a + 1) * block); j-- > a * block;) {
      const size_t d = dies(j);
      if (d == a) continue;
      if (d < blocks) out[next[j]] = inserted - later.prefix(d);
      later.add(d, 1), ++inserted;
    }
  });
  tbb::parallel_for(size_t(0), blocks, [&](size_t b) {
    const size_t s = b * block, e = std::min(n, s + block);
    std::vector<uint32_t> crossing;  // previous accesses (before s) of the block's first-in-block accesses
    for (size_t i = s; i < e; ++i)
      if (prev[i] != kNoAccess && prev[i] < s) crossing.push_back(prev[i]);
    std::sort(crossing.begin(), crossing.end());  // distinct: one next access each
    // In-block re-references so far by their previous access (position - s): of the accesses in (p, i),
    // those whose previous access is after p repeat a line, the others are the distinct lines.
    Counts repeats(e - s), crossed(crossing.size());
    uint32_t seen = 0, repeated = 0, crossed_so_far = 0;  // distinct lines in [s, i); in-block re-references; crossings
    const uint32_t* col = &beyond[b * (blocks + 1)];
    for (size_t i = s; i < e; ++i) {
      const uint32_t p = prev[i];
      if (p == kNoAccess) {
        out[i] = kColdDistance;
        ++seen;
      } else if (p >= s) {
        out[i] = uint32_t(i - p - 1) - (repeated - repeats.prefix(p - s + 1));
        repeats.add(p - s, 1), ++repeated;
      } else {
        const size_t a = p / block;
        const uint32_t before_s = out[i] + (col[b] - col[a + 1]);  // lines of (p, s)
        const size_t r = size_t(std::lower_bound(crossing.begin(), crossing.end(), p) - crossing.begin());
        const uint32_t both = crossed_so_far - crossed.prefix(r);  // earlier crossings from after p
        out[i] = before_s + seen - both;
        crossed.add(r, 1), ++crossed_so_far, ++seen;
      }
    }
  });
}

double set_conflict_miss_probability(uint64_t d, uint64_t sets, uint32_t ways, double run_lines) {
  if (d < ways) return 0.0;
  if (sets <= 1) return 1.0;  // fully associative: the d lines in between are all in its set
  const double r = std::clamp(run_lines, 1.0, double(sets));
  if (r == 1.0) {
    // P(Binomial(d, 1/sets) >= ways) = 1 - sum_{k < ways} C(d, k) p^k (1 - p)^(d - k).
    const double p = 1.0 / double(sets), q = 1.0 - p;
    double term = std::exp(double(d) * std::log1p(-p)), below = 0.0;
    for (uint32_t k = 0; k < ways; ++k) {
      below += term;
      term *= double(d - k) / double(k + 1) * p / q;
    }
    return std::clamp(1.0 - below, 0.0, 1.0);
  }
  // n whole runs, each in the set with probability p, and a partial run of `rest` lines (probability
  // rest / sets): P(X >= ways) = P(B >= ways) + (rest / sets) P(B = ways - 1), B ~ Binomial(n, p).
  const uint64_t n = uint64_t(std::floor(double(d) / r));
  const double rest_p = (double(d) - double(n) * r) / double(sets);
  const double p = r / double(sets);
  if (p >= 1.0) return n >= ways ? 1.0 : (n + 1 == ways ? rest_p : 0.0);  // runs of a whole sweep of the sets
  if (n + 1 < ways) return 0.0;
  const double q = 1.0 - p;
  double term = std::exp(double(n) * std::log1p(-p)), below = 0.0, last = 0.0;
  for (uint32_t k = 0; k < ways; ++k) {
    below += term, last = term;  // after the loop: P(B = ways - 1)
    term = k < n ? term * double(n - k) / double(k + 1) * p / q : 0.0;
  }
  return std::clamp(1.0 - below + rest_p * last, 0.0, 1.0);
}

double pair_miss_probability(uint64_t d_lines, uint64_t rop_bytes, uint32_t rop_line, uint32_t rop_ways, uint64_t l2_bytes,
                             uint32_t l2_line, uint32_t l2_ways, double run_lines) {
  auto miss = [&](uint64_t bytes, uint32_t line, uint32_t ways, uint64_t d) {
    ways = std::max(1u, ways);
    if (bytes < uint64_t(line) * ways) return 1.0;  // not one set of `ways` lines
    const uint64_t sets = uint64_t(lru_held_bytes(double(bytes), line, ways)) / line / ways;
    return set_conflict_miss_probability(d, sets, ways, run_lines);
  };
  const double p_rop = miss(rop_bytes, rop_line, rop_ways, d_lines);
  if (p_rop == 0.0) return 0.0;
  // In L2 lines: a ROP line is part of an L2 line, or several of them make one.
  const uint64_t d_l2 = l2_line >= rop_line ? d_lines * rop_line / l2_line : d_lines * (rop_line / l2_line);
  return p_rop * miss(l2_bytes, l2_line, l2_ways, d_l2);
}

LineRuns line_runs(std::span<const uint64_t> lines) {
  LineRuns out;
  out.lines = lines.size();
  for (size_t i = 0; i < lines.size();) {
    size_t j = i + 1;
    while (j < lines.size() && lines[j] == lines[j - 1] + 1) ++j;
    out.squares += uint64_t(j - i) * uint64_t(j - i);
    i = j;
  }
  return out;
}

std::vector<L2Row> make_l2_table(const std::vector<const TextureMisses*>& units, const std::vector<uint32_t>& dist,
                                 const std::vector<TextureRange>& textures) {
  // Per access its texture's slot (0: none; slots in order of first access) and its distance code (0
  // cold, d + 1); then the counts per (slot, code), dense when that array is a few times the accesses.
  const size_t refs = dist.size();
  std::vector<uint32_t> slot_of(textures.size(), 0), slot(refs);
  std::vector<ResourceId> slot_texture{kNoResource};
  uint64_t codes = 1;
  size_t g = 0, cur = textures.size();  // cur: the range of the last access (textures.size(): none)
  for (const TextureMisses* t : units) {
    if (!t) continue;
    for (uint64_t addr : t->miss_addresses) {
      TESSERA_CHECK(g < refs, "one stack distance per texture L2 access");
      if (cur == textures.size() || addr < textures[cur].begin || addr >= textures[cur].end) {
        auto it = std::upper_bound(textures.begin(), textures.end(), addr, [](uint64_t a, const TextureRange& r) { return a < r.begin; });
        cur = it != textures.begin() && addr < std::prev(it)->end ? size_t(std::prev(it) - textures.begin()) : textures.size();
      }
      uint32_t s = 0;
      if (cur != textures.size()) {
        if (!slot_of[cur]) slot_of[cur] = uint32_t(slot_texture.size()), slot_texture.push_back(textures[cur].id);
        s = slot_of[cur];
      }
      slot[g] = s;
      if (dist[g] != kColdDistance) codes = std::max<uint64_t>(codes, uint64_t(dist[g]) + 2);
      ++g;
    }
  }
  TESSERA_CHECK(g == refs, "one stack distance per texture L2 access");
  auto code_of = [&](size_t i) { return dist[i] == kColdDistance ? uint64_t(0) : uint64_t(dist[i]) + 1; };
  // Slots by texture id (none first): the rows' order.
  std::vector<uint32_t> order(slot_texture.size());
  for (uint32_t s = 0; s < order.size(); ++s) order[s] = s;
  auto cls = [&](uint32_t s) { return slot_texture[s] == kNoResource ? uint64_t(0) : uint64_t(slot_texture[s]) + 1; };
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return cls(a) < cls(b); });
  std::vector<L2Row> rows;
  auto row = [&](uint32_t s, uint64_t code, uint64_t n) {
    rows.push_back({slot_texture[s], code == 0 ? kColdDistance : uint32_t(code - 1), n});
  };
  const uint64_t cells = uint64_t(slot_texture.size()) * codes;
  if (cells <= 4 * uint64_t(refs) + 65536) {
    std::vector<uint32_t> count(cells, 0);
    for (size_t i = 0; i < refs; ++i) ++count[slot[i] * codes + code_of(i)];
    for (uint32_t s : order)
      for (uint64_t c = 0; c < codes; ++c)
        if (const uint32_t n = count[s * codes + c]) row(s, c, n);
  } else {  // distances too spread for an array: the same rows by sorting (rank of the slot, code)
    std::vector<uint32_t> rank(order.size());
    for (uint32_t r = 0; r < order.size(); ++r) rank[order[r]] = r;
    std::vector<std::pair<uint32_t, uint64_t>> keys(refs);
    for (size_t i = 0; i < refs; ++i) keys[i] = {rank[slot[i]], code_of(i)};
    std::sort(keys.begin(), keys.end());
    for (size_t i = 0; i < refs;) {
      size_t e = i;
      while (e < refs && keys[e] == keys[i]) ++e;
      row(order[keys[i].first], keys[i].second, e - i);
      i = e;
    }
  }
  return rows;
}

L2TableMisses l2_table_misses(const std::vector<L2Row>& rows, uint64_t sets, uint32_t ways, double line_bytes,
                              const std::function<const std::pair<double, double>*(ResourceId)>& stored, double run_lines) {
  // Each distance's miss probability once, on all cores (its exp and log1p are the costly part).
  uint32_t max_d = 0;
  for (const L2Row& r : rows)
    if (r.distance != kColdDistance) max_d = std::max(max_d, r.distance + 1);
  std::vector<uint8_t> used(max_d, 0);
  for (const L2Row& r : rows)
    if (r.distance != kColdDistance) used[r.distance] = 1;
  std::vector<double, BigAllocatorNoInit<double>> p_of_distance(max_d);
  tbb::parallel_for(uint32_t(0), (max_d + 4095) / 4096, [&](uint32_t c) {
    for (uint32_t d = c * 4096, e = std::min(max_d, d + 4096); d < e; ++d)
      if (used[d]) p_of_distance[d] = set_conflict_miss_probability(d, sets, ways, run_lines);
  });
  L2TableMisses out;
  const std::pair<double, double>* ratio = nullptr;
  for (size_t i = 0; i < rows.size(); ++i) {
    const L2Row& r = rows[i];
    if (i == 0 || r.texture != rows[i - 1].texture) ratio = r.texture == kNoResource ? nullptr : stored(r.texture);
    const double p = r.distance == kColdDistance ? 1.0 : p_of_distance[r.distance];
    if (!(p > 0)) continue;
    const double w = double(r.count) * p;
    out.misses += w;
    if (ratio) {
      out.payload_bytes += w * line_bytes * ratio->first;
      out.metadata_bytes += w * line_bytes * ratio->second;
    } else {
      out.payload_bytes += w * line_bytes;
    }
  }
  return out;
}

double resident_misses(double read_bytes, double footprint_bytes, double capacity_bytes) {
  if (footprint_bytes <= capacity_bytes) return 0.0;
  return read_bytes * (1.0 - capacity_bytes / footprint_bytes);
}

void ObservingModel::record_store(ResourceId texture, const SurfaceWrite& w, bool compressed) {
  if (!compressed) {
    stored_surfaces_.erase(texture);
    return;
  }
  // Blocks transaction elimination skipped keep their stored (same) content: the ratio stays.
  if (w.raw_bytes == 0) return;
  stored_surfaces_[texture] = {double(w.payload_bytes) / double(w.raw_bytes), double(w.metadata_bytes) / double(w.raw_bytes)};
}

ObservingModel::StoredSurface ObservingModel::stored_ratio(ResourceId texture) const {
  auto it = stored_surfaces_.find(texture);
  return it == stored_surfaces_.end() ? StoredSurface{} : it->second;
}

size_t SharedL2::add(double footprint_bytes, double accessed_bytes) {
  clients_.push_back({std::max(0.0, footprint_bytes), std::max(accessed_bytes, footprint_bytes)});
  return clients_.size() - 1;
}

void SharedL2::solve(double capacity_bytes) {
  capacity_ = capacity_bytes;
  total_footprint_ = total_accessed_ = 0;
  for (const Client& c : clients_) total_footprint_ += c.footprint, total_accessed_ += c.accessed;
  fits_ = total_footprint_ <= capacity_;
  if (fits_) return;
  // sum F_i (1 - exp(-n_i T / A)) rises from 0 to sum F_i > C with T: bisection on T in bytes accessed.
  auto held = [&](double t) {
    double h = 0;
    for (const Client& c : clients_)
      if (c.footprint > 0) h += c.footprint * -std::expm1(-(c.accessed / c.footprint) * t / total_accessed_);
    return h;
  };
  double lo = 0, hi = total_accessed_;
  while (held(hi) < capacity_) hi *= 2;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (held(mid) < capacity_ ? lo : hi) = mid;
  }
  t_ = 0.5 * (lo + hi);
}

double SharedL2::capacity_of(size_t client) const {
  if (client >= clients_.size()) return capacity_;
  const Client& c = clients_[client];
  if (fits_) return capacity_ - (total_footprint_ - c.footprint);
  if (c.footprint <= 0) return 0.0;
  return c.footprint * -std::expm1(-(c.accessed / c.footprint) * t_ / total_accessed_);
}

uint64_t ObservingModel::l2_share(size_t client) const {
  if (client == kNoClient) return uint64_t(cfg_.i("cache.l2_bytes"));
  return uint64_t(std::llround(l2_.capacity_of(client)));
}

namespace {

constexpr uint64_t kLineHash = 0x9E3779B97F4A7C15ull;

// How many LineParts the end-of-pass line maps use: one per worker (any number gives the same result).
size_t line_part_count() {
  const size_t limit = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
  return std::max<size_t>(1, std::min<size_t>(size_t(tbb::this_task_arena::max_concurrency()), limit));
}

// The part of a line: the top bits of its hash (the slots use the low ones).
inline size_t line_part_of(uint64_t line, size_t parts) { return size_t((((line * kLineHash) >> 32) * parts) >> 32); }

void clear_part(LinePart& p, bool values) {
  const size_t cap = std::max<size_t>(size_t(1) << 12, p.keys.size());
  p.keys.assign(cap, ~0ull);
  if (values) p.values.assign(cap, 0);
  p.size = 0;
}

// The slot of `line`: where it is, or the empty slot it goes into.
inline size_t part_slot(const LinePart& p, uint64_t line) {
  const size_t mask = p.keys.size() - 1;
  for (uint64_t h = (line * kLineHash) >> 20;; ++h) {
    const size_t i = size_t(h & mask);
    if (p.keys[i] == line || p.keys[i] == ~0ull) return i;
  }
}

// After an insertion: rehash into twice the slots while more than half full.
void grow_part(LinePart& p, bool values) {
  if (p.size * 2 <= p.keys.size()) return;
  std::vector<uint64_t> keys = std::move(p.keys);
  std::vector<uint32_t> vals = std::move(p.values);
  p.keys.assign(keys.size() * 2, ~0ull);
  if (values) p.values.assign(keys.size() * 2, 0);
  for (size_t k = 0; k < keys.size(); ++k)
    if (keys[k] != ~0ull) {
      const size_t j = part_slot(p, keys[k]);
      p.keys[j] = keys[k];
      if (values) p.values[j] = vals[k];
    }
}

}  // namespace

uint64_t ObservingModel::texture_l2_gaps(const std::vector<const TextureMisses*>& units, uint32_t l2_line) {
  std::vector<uint64_t> before(units.size() + 1, 0);  // accesses of the units before each unit
  for (size_t u = 0; u < units.size(); ++u) before[u + 1] = before[u] + (units[u] ? units[u]->miss_addresses.size() : 0);
  const uint64_t refs = before[units.size()];
  TESSERA_CHECK(refs < kColdGap, "fewer than 2^32 texture L2 accesses in one pass");
  if (l2_gap_.size() < refs) l2_gap_.resize(refs);
  // Each part follows its own lines over the whole stream (a line's gaps depend on its accesses only),
  // so the gaps and the distinct count (integer sum) do not depend on the number of parts.
  const size_t parts = line_part_count();
  if (l2_parts_.size() < parts) l2_parts_.resize(parts);
  const int shift = std::has_single_bit(l2_line) ? std::countr_zero(l2_line) : -1;
  std::vector<uint64_t> distinct(parts, 0);
  tbb::parallel_for(size_t(0), parts, [&](size_t pi) {
    LinePart& p = l2_parts_[pi];
    clear_part(p, true);
    for (uint32_t u = 0; u < units.size(); ++u) {
      const TextureMisses* t = units[u];
      if (!t) continue;
      uint64_t g = before[u];
      for (uint64_t addr : t->miss_addresses) {
        const uint64_t line = shift >= 0 ? addr >> shift : addr / l2_line;
        const uint64_t at = g++;
        if (parts > 1 && line_part_of(line, parts) != pi) continue;
        const size_t i = part_slot(p, line);
        if (p.keys[i] == line) {
          const uint32_t last = p.values[i];
          l2_gap_[at] = last == u ? 0 : uint32_t(at - before[last + 1]);
          p.values[i] = u;
        } else {
          p.keys[i] = line, p.values[i] = u, ++p.size;
          l2_gap_[at] = kColdGap;
          grow_part(p, true);
        }
      }
    }
    distinct[pi] = p.size;
  }, tbb::simple_partitioner());
  uint64_t total = 0;
  for (uint64_t d : distinct) total += d;
  l2_gap_pass_ = {uint64_t(frame_index_), uint64_t(passes_.size()), refs};
  l2_parts_pass_ = l2_gap_pass_, l2_parts_used_ = parts;
  l2_gap_distinct_ = total;
  return total;
}

double ObservingModel::texture_footprint_bytes(double* sent_bytes) {
  const uint32_t l2_line = uint32_t(cfg_.i("cache.l2_line_bytes"));
  std::vector<const TextureMisses*> units;
  if (compute_pass_) {
    for (const auto& t : raster_tiles_)
      if (t && t->texture) units.push_back(t->texture.get());
  } else {
    for (const TextureMisses& d : domain_textures_) units.push_back(&d);
  }
  uint64_t refs = 0;
  for (const TextureMisses* t : units) refs += t->miss_addresses.size();
  refs += deferred_misses_;  // the pass's units are the ones deferred
  if (sent_bytes) *sent_bytes = double(refs) * l2_line;
  if (refs == 0) return 0.0;
  return double(fast_l2_distinct(units, refs, l2_line)) * l2_line;
}

// Only the plain fast fidelity (sampled is detailed_ too), and in a replay only for a pass costed from
// fast inputs: its misses are the recorded ones, so are their distances.
std::vector<uint32_t> ObservingModel::fast_stack_distances(const std::vector<const TextureMisses*>& units, uint32_t l2_line) {
  auto computed = [&] {
    load_deferred_misses();
    std::vector<size_t> before(units.size() + 1, 0);  // accesses of the units before each
    for (size_t u = 0; u < units.size(); ++u) before[u + 1] = before[u] + (units[u] ? units[u]->miss_addresses.size() : 0);
    const size_t refs = before[units.size()];
    // The lines written in full on all cores (a value-initialised vector would zero them on this thread).
    std::vector<uint64_t, BigAllocatorNoInit<uint64_t>> lines(refs);
    tbb::parallel_for(size_t(0), units.size(), [&](size_t u) {
      if (units[u])
        for (size_t k = 0; k < units[u]->miss_addresses.size(); ++k) lines[before[u] + k] = units[u]->miss_addresses[k] / l2_line;
    });
    std::vector<uint32_t> dist(refs);
    stack_distances(std::span<const uint64_t>(lines.data(), refs), dist.data());
    return dist;
  };
  // Recordings since the L2 table (fast_l2_table) keep the table instead; earlier files have the
  // distances, from which a re-cost makes the table as the run did.
  if (!fast_inputs_ || detailed_ || fast_inputs_->mode() != FastInputs::Mode::Replay) return computed();
  const std::string key = fast_l2_key("l2-distances", fast_key_, l2_line);
  if (const FastInputs::Blob* b = fast_blob_ ? fast_inputs_->find(fast_pass_, key) : nullptr) {
    size_t refs = 0;  // the lines themselves are not needed
    for (const TextureMisses* t : units) refs += t ? t->miss_addresses.size() : 0;
    refs += deferred_misses_;
    return decode_distances(*b, refs, fast_where());
  }
  return computed();
}

std::vector<L2Row> ObservingModel::fast_l2_table(const std::vector<const TextureMisses*>& units, uint32_t l2_line) {
  const bool inputs = fast_inputs_ && !detailed_;
  const std::string key = inputs ? fast_l2_key("l2-table", fast_key_, l2_line) : std::string();
  if (inputs && fast_inputs_->mode() == FastInputs::Mode::Replay && fast_blob_)
    if (const FastInputs::Blob* b = fast_inputs_->find(fast_pass_, key)) {
      uint64_t refs = 0;
      for (const TextureMisses* t : units) refs += t ? t->miss_addresses.size() : 0;
      refs += deferred_misses_;
      return decode_l2_table(*b, refs, fast_where());
    }
  load_deferred_misses();  // the table is made from the addresses
  // The live textures' ranges (addresses grow with the creation index, but sorted all the same).
  std::vector<TextureRange> textures;
  if (dev_)
    for (ResourceId id = 0; id < dev_->resource_count(); ++id)
      if (dev_->is_texture(id)) {
        const Texture& t = dev_->texture(id);
        textures.push_back({t.base_address(), t.base_address() + t.size_bytes(), id});
      }
  std::sort(textures.begin(), textures.end(), [](const TextureRange& a, const TextureRange& b) { return a.begin < b.begin; });
  std::vector<L2Row> rows = make_l2_table(units, fast_stack_distances(units, l2_line), textures);
  if (inputs && fast_inputs_->mode() == FastInputs::Mode::Record) fast_inputs_->put(fast_pass_, key, encode_l2_table(rows));
  return rows;
}

uint64_t ObservingModel::fast_l2_distinct(const std::vector<const TextureMisses*>& units, uint64_t refs, uint32_t l2_line) {
  if (!fast_inputs_ || detailed_) return texture_l2_gaps(units, l2_line);
  const std::string key = fast_l2_key("l2-distinct", fast_key_, l2_line);
  if (fast_inputs_->mode() == FastInputs::Mode::Replay) {
    if (const FastInputs::Blob* b = fast_blob_ ? fast_inputs_->find(fast_pass_, key) : nullptr) {
      // texture_l2_gaps' table is not read by anyone else: only its count is needed.
      l2_gap_distinct_ = decode_distinct(*b, refs, fast_where());
      l2_gap_pass_ = {uint64_t(frame_index_), uint64_t(passes_.size()), refs};
      return l2_gap_distinct_;
    }
    load_deferred_misses();
    return texture_l2_gaps(units, l2_line);
  }
  const uint64_t distinct = texture_l2_gaps(units, l2_line);
  fast_inputs_->put(fast_pass_, key, encode_distinct(refs, distinct));
  return distinct;
}

LineRuns ObservingModel::fast_l2_runs(const std::vector<const TextureMisses*>& units, uint64_t refs, uint32_t l2_line) {
  const std::string key = fast_inputs_ && !detailed_ ? fast_l2_key("l2-runs", fast_key_, l2_line) : std::string();
  if (fast_inputs_ && !detailed_ && fast_inputs_->mode() == FastInputs::Mode::Replay && fast_blob_) {
    LineRuns r;
    if (const FastInputs::Blob* b = fast_inputs_->find(fast_pass_, key)) decode_runs(*b, refs, r.lines, r.squares, fast_where());
    return r;  // none recorded: mean 1, the binomial the recording was costed with
  }
  load_deferred_misses();
  std::vector<uint64_t, BigAllocatorNoInit<uint64_t>> lines;
  if (l2_parts_pass_ == std::array<uint64_t, 3>{uint64_t(frame_index_), uint64_t(passes_.size()), refs}) {
    // texture_l2_gaps already has the pass's distinct lines (texture_footprint_bytes ran): sort those only.
    lines.reserve(l2_gap_distinct_);
    for (size_t pi = 0; pi < l2_parts_used_; ++pi)
      for (uint64_t k : l2_parts_[pi].keys)
        if (k != ~0ull) lines.push_back(k);
  } else {
    lines.reserve(refs);
    for (const TextureMisses* t : units)
      if (t)
        for (uint64_t addr : t->miss_addresses) lines.push_back(addr / l2_line);
  }
  // On all cores: the sorted keys are the same for any sort (the serial sort was most of this pass's
  // single-thread time on DamagedHelmet).
  tbb::parallel_sort(lines.begin(), lines.end());
  lines.erase(std::unique(lines.begin(), lines.end()), lines.end());
  const LineRuns r = line_runs(std::span<const uint64_t>(lines.data(), lines.size()));
  if (!key.empty() && fast_inputs_->mode() == FastInputs::Mode::Record) fast_inputs_->put(fast_pass_, key, encode_runs(refs, r.lines, r.squares));
  return r;
}

void ObservingModel::cost_textures(PassCost& cost, uint64_t l2_bytes) {
  const uint32_t l2_line = uint32_t(cfg_.i("cache.l2_line_bytes"));
  // The texture caches of the pass in order: render passes' cache domains, compute passes' chunks.
  std::vector<const TextureMisses*> units;
  if (compute_pass_) {
    for (const auto& t : raster_tiles_) units.push_back(t && t->texture ? t->texture.get() : nullptr);
  } else {
    for (const TextureMisses& d : domain_textures_) units.push_back(&d);
  }
  // Lines of surfaces a pass stored compressed (render targets sampled later) are fetched compressed,
  // with their metadata (AFBC headers, UBWC flags): address ranges of those textures, sorted.
  struct Range {
    uint64_t begin, end;
    StoredSurface ratio;
  };
  std::vector<Range> compressed;
  if (dev_)
    for (auto it = stored_surfaces_.begin(); it != stored_surfaces_.end();) {
      if (!dev_->is_texture(it->first)) {  // destroyed since it was stored
        it = stored_surfaces_.erase(it);
        continue;
      }
      const Texture& t = dev_->texture(it->first);
      compressed.push_back({t.base_address(), t.base_address() + t.size_bytes(), it->second});
      ++it;
    }
  std::sort(compressed.begin(), compressed.end(), [](const Range& a, const Range& b) { return a.begin < b.begin; });
  double miss_payload = 0, miss_metadata = 0;
  auto miss = [&](uint64_t addr, double p = 1.0) {  // p: the probability that the access misses
    if (!compressed.empty()) {
      auto it = std::upper_bound(compressed.begin(), compressed.end(), addr, [](uint64_t a, const Range& r) { return a < r.begin; });
      if (it != compressed.begin() && addr < (--it)->end) {
        miss_payload += p * double(l2_line) * it->ratio.payload_per_raw;
        miss_metadata += p * double(l2_line) * it->ratio.metadata_per_raw;
        return;
      }
    }
    miss_payload += p * double(l2_line);
  };
  // `done(u)` after each unit (the sampled fidelity attributes bytes to cost tiles).
  auto no_op = [](uint32_t) {};
  auto run_lru = [&](const std::vector<const TextureMisses*>& us, CacheStats& tex, CacheStats& l2, auto&& done) {
    // Hashed sets (SetAssocCache::SetIndex): texture rows lie power-of-two strides apart.
    SetAssocCache cache(l2_bytes, l2_line, uint32_t(cfg_.i("cache.l2_ways")), SetAssocCache::SetIndex::Fibonacci);
    uint64_t last = ~0ull;
    for (uint32_t ui = 0; ui < us.size(); ++ui) {
      const TextureMisses* t = us[ui];
      if (!t) continue;
      tex += t->stats;
      for (uint64_t addr : t->miss_addresses) {
        const uint64_t line = addr / l2_line;
        ++l2.accesses;
        if (line == last || cache.access_line(line)) ++l2.hits;
        else miss(addr);
        last = line;
      }
      done(ui);
    }
  };
  auto run_reuse = [&](const std::vector<const TextureMisses*>& us, CacheStats& tex, CacheStats& l2, auto&& done) {
    // Each access's LRU stack distance d (distinct lines since its line's last access) against the
    // detailed L2's geometry: it misses with the probability that at least `ways` of those d lines fell
    // in its set (lines spread uniformly over the sets, as the set hash makes them): conflict misses
    // included, not only capacity ones. The bytes of the misses are summed in stream order.
    const uint32_t ways = uint32_t(std::max<int64_t>(1, cfg_.i("cache.l2_ways")));
    const uint64_t sets = std::bit_floor(std::max<uint64_t>(1, l2_bytes / l2_line / ways));  // as SetAssocCache
    const std::vector<uint32_t> dist = fast_stack_distances(us, l2_line);
    const uint64_t refs = dist.size();
    // The probability depends only on d here (sets and ways are fixed, d < refs): each distance's is
    // computed once, on all cores (its exp and log1p were half of a fast recost's time).
    uint32_t max_d = 0;
    for (uint32_t d : dist)
      if (d != kColdDistance) max_d = std::max(max_d, d + 1);
    std::vector<double, BigAllocatorNoInit<double>> p_of_distance(max_d);
    tbb::parallel_for(uint32_t(0), (max_d + 4095) / 4096, [&](uint32_t c) {
      for (uint32_t d = c * 4096, e = std::min(max_d, d + 4096); d < e; ++d) p_of_distance[d] = set_conflict_miss_probability(d, sets, ways);
    });
    double misses = 0;
    uint64_t g = 0;
    for (uint32_t ti = 0; ti < us.size(); ++ti) {
      const TextureMisses* t = us[ti];
      if (!t) continue;
      tex += t->stats;
      for (uint64_t addr : t->miss_addresses) {
        const uint32_t d = dist[g++];
        const double p = d == kColdDistance ? 1.0 : p_of_distance[d];
        if (p > 0) misses += p, miss(addr, p);
      }
      done(ti);
    }
    l2.accesses = refs;
    l2.hits = refs - std::min<uint64_t>(refs, uint64_t(std::llround(misses)));
  };
  CacheStats tex, l2;
  if (sampled_ || detailed_) load_deferred_misses();  // they walk the addresses (and never have recorded inputs)
  if (sampled_ && !compute_pass_) {
    // Sampled fidelity. Every domain went through the fast filter; the domains of the sampled cost tiles
    // also through the detailed cache. (1) The fast estimate with each tile's bytes x_t. (2) The detailed
    // L2 on the sampled tiles' detailed misses, kept warm by the other tiles' fast misses (functional
    // warming, as SMARTS does), with each sampled tile's bytes y_t. (3) Per stratum the difference
    // estimator X_h + N_h mean(y - x) and its variance (Cochran ch. 7, stratified).
    const std::vector<uint8_t>& sampled = tile_plan_.sampled;
    const size_t T = sampled.size();
    std::vector<double> xp(T, 0.0), xm(T, 0.0), yp(T, 0.0), ym(T, 0.0);
    auto attribute = [&](std::vector<double>& p, std::vector<double>& m) {
      return [&, pp = &p, mm = &m, p0 = 0.0, m0 = 0.0](uint32_t u) mutable {
        const uint32_t tile = domain_tiles_[u];
        (*pp)[tile] += miss_payload - p0, (*mm)[tile] += miss_metadata - m0;
        p0 = miss_payload, m0 = miss_metadata;
      };
    };
    CacheStats fast_tex, fast_l2;
    run_reuse(units, fast_tex, fast_l2, attribute(xp, xm));
    const double fast_payload = miss_payload, fast_metadata = miss_metadata;
    std::vector<const TextureMisses*> mixed(units.size());
    for (size_t u = 0; u < units.size(); ++u) mixed[u] = sampled[domain_tiles_[u]] ? &detailed_domains_[u] : units[u];
    miss_payload = miss_metadata = 0;
    run_lru(mixed, tex, l2, attribute(yp, ym));
    const uint64_t n = tile_plan_.sample_size();
    PassCost::TileSampling& ts = cost.tile_sampling;
    ts.on = true;
    ts.rate = cfg_.f("model.sampling_rate");
    ts.tiles = T;
    ts.tiles_sampled = n;
    for (uint64_t N : tile_plan_.population) ts.strata += N > 0;
    if (n < T) {  // every tile sampled: the detailed L2's bytes as they are (equal to the detailed fidelity)
      std::vector<double> y(T), x(T);
      for (size_t t = 0; t < T; ++t) y[t] = yp[t] + ym[t], x[t] = xp[t] + xm[t];
      miss_payload = std::max(0.0, sampling::estimate_difference(tile_plan_, fast_payload, yp, xp).total);
      miss_metadata = std::max(0.0, sampling::estimate_difference(tile_plan_, fast_metadata, ym, xm).total);
      ts.dram_bytes_ci95 = sampling::estimate_difference(tile_plan_, fast_payload + fast_metadata, y, x).ci95;
    }
  } else if (detailed_) {
    // Tilers' render passes: the cache domains tile by tile in tile.order (a tile's domains in their
    // order). An IMR lists tile.order as unused: its work blocks keep raster order.
    const std::string& order = cfg_.s("tile.order");
    if (!compute_pass_ && order != "raster" && cfg_.s("model.kind") != "imr" && domain_tiles_.size() == units.size()) {
      std::vector<uint32_t> rank(size_t(grid_.tiles_x) * grid_.tiles_y, 0);
      const std::vector<uint32_t> walk = tile_walk(grid_.tiles_x, grid_.tiles_y, order);
      for (uint32_t i = 0; i < walk.size(); ++i) rank[walk[i]] = i;
      std::vector<uint32_t> idx(units.size());
      for (uint32_t u = 0; u < idx.size(); ++u) idx[u] = u;
      std::stable_sort(idx.begin(), idx.end(), [&](uint32_t a, uint32_t b) {
        const uint32_t ta = domain_tiles_[a], tb = domain_tiles_[b];
        return (ta < rank.size() ? rank[ta] : ta) < (tb < rank.size() ? rank[tb] : tb);
      });
      std::vector<const TextureMisses*> walked;
      for (uint32_t u : idx) walked.push_back(units[u]);
      units = std::move(walked);
    }
    run_lru(units, tex, l2, no_op);
  } else {
    // Plain fast: run_reuse's estimate from the pass's L2 table, summed row by row (fast_l2_table: the
    // same rows in a run and in a re-cost that reads them from the file).
    for (const TextureMisses* t : units)
      if (t) tex += t->stats;
    const uint32_t ways = uint32_t(std::max<int64_t>(1, cfg_.i("cache.l2_ways")));
    const uint64_t sets = std::bit_floor(std::max<uint64_t>(1, l2_bytes / l2_line / ways));  // as SetAssocCache
    const std::vector<L2Row> rows = fast_l2_table(units, l2_line);
    uint64_t table_refs = 0;
    for (const L2Row& r : rows) table_refs += r.count;
    // The lines in between two uses of a line come in runs as long as the footprint's: a pass that
    // sweeps whole targets (a blur's second read) spreads them over the sets evenly, not at random.
    const double run_lines = table_refs ? fast_l2_runs(units, table_refs, l2_line).mean() : 1.0;
    // The stored surfaces (the erase above left the live ones): a row of one moves its stored bytes.
    std::map<ResourceId, std::pair<double, double>> ratio_of;
    for (const auto& [id, s] : stored_surfaces_) ratio_of[id] = {s.payload_per_raw, s.metadata_per_raw};
    const L2TableMisses m = l2_table_misses(rows, sets, ways, double(l2_line), [&](ResourceId id) -> const std::pair<double, double>* {
      auto it = ratio_of.find(id);
      return it == ratio_of.end() ? nullptr : &it->second;
    }, run_lines);
    miss_payload = m.payload_bytes, miss_metadata = m.metadata_bytes;
    uint64_t refs = 0;
    for (const L2Row& r : rows) refs += r.count;
    l2.accesses = refs;
    l2.hits = refs - std::min<uint64_t>(refs, uint64_t(std::llround(m.misses)));
  }
  cost.add_read(Traffic::Texture, uint64_t(std::llround(miss_payload)));
  cost.add_read(Traffic::CompressionMetadata, uint64_t(std::llround(miss_metadata)));
  cost.caches["texture"] = tex;
  cost.caches["l2"] = l2;
  // Each texture-cache miss is a shader request waiting on L2, and on DRAM when L2 misses too.
  cost.latency.l2_requests += double(l2.accesses);
  cost.latency.dram_misses += double(l2.accesses - l2.hits);
}

std::vector<uint32_t> tile_walk(uint32_t tx, uint32_t ty, const std::string& order) {
  std::vector<std::pair<uint64_t, uint32_t>> keyed;  // (position along the walk, tile)
  keyed.reserve(size_t(tx) * ty);
  uint64_t n = 1;
  while (n < tx || n < ty) n *= 2;
  for (uint32_t y = 0; y < ty; ++y)
    for (uint32_t x = 0; x < tx; ++x) {
      uint64_t key = uint64_t(y) * tx + x;
      if (order == "morton") {
        key = 0;
        for (int b = 0; b < 32; ++b) key |= (uint64_t((x >> b) & 1) << (2 * b)) | (uint64_t((y >> b) & 1) << (2 * b + 1));
      } else if (order == "hilbert") {
        // xy -> d on an n x n Hilbert curve (the classic rotate-and-flip iteration).
        uint64_t rx, ry, d = 0, hx = x, hy = y;
        for (uint64_t sq = n / 2; sq > 0; sq /= 2) {
          rx = (hx & sq) > 0;
          ry = (hy & sq) > 0;
          d += sq * sq * ((3 * rx) ^ ry);
          if (ry == 0) {
            if (rx == 1) hx = n - 1 - hx, hy = n - 1 - hy;
            std::swap(hx, hy);
          }
        }
        key = d;
      }
      keyed.push_back({key, y * tx + x});
    }
  std::sort(keyed.begin(), keyed.end());
  std::vector<uint32_t> out;
  out.reserve(keyed.size());
  for (const auto& [k, t] : keyed) out.push_back(t);
  return out;
}

ObservingModel::GeometryFetch ObservingModel::geometry_fetch() const {
  GeometryFetch g;
  if (compute_pass_) return g;
  const double line = double(cfg_.i("cache.l2_line_bytes"));
  uint64_t lo = ~0ull, hi = 0, n = 0;
  for (const DrawCost& d : draws_) {
    if (d.invocations) continue;  // a dispatch
    if (!d.fetch_known) return GeometryFetch{};
    for (uint64_t l : fetch_lines(d)) {
      (l & DrawCost::kVertexLine ? g.vertex_accessed : g.index_accessed) += line * d.fetch_instances;
      const uint64_t a = l & ~DrawCost::kVertexLine;
      lo = std::min(lo, a), hi = std::max(hi, a);
    }
    n += fetch_lines(d).size();
  }
  g.known = true;
  if (n == 0) return g;
  // Distinct lines of the pass, and of each draw (fast fidelity), counted in bitmaps over the pass's
  // line range (bit 2 x (line - lo) + 1 for vertex lines) in one pass over the streams: the fast
  // fidelity runs this for every pass, and sorting a 1M-triangle mesh's stream costs more than its
  // raster. A range too wide for a bitmap (sparse addresses) sorts instead; both count the same lines.
  const bool own_too = !detailed_;
  // Fast: per kind, the time (per-draw distinct lines of the kind so far) of each line's last draw, in
  // an open-addressing table (key line + 1, 0 = empty) that doubles at half load.
  std::vector<std::pair<uint64_t, uint64_t>> last_use(own_too ? 1024 : 0);
  uint64_t used = 0, now[2] = {0, 0};
  auto slot = [&](uint64_t key) -> std::pair<uint64_t, uint64_t>& {
    const uint64_t mask = last_use.size() - 1;
    uint64_t h = (key * 0x9E3779B97F4A7C15ull) >> 20;
    while (last_use[h & mask].first != 0 && last_use[h & mask].first != key) ++h;
    return last_use[h & mask];
  };
  auto reuse = [&](uint64_t l) {
    const int kind = l & DrawCost::kVertexLine ? 1 : 0;
    std::vector<uint32_t>& out = kind ? g.vertex_reuse_lines : g.index_reuse_lines;
    auto& e = slot(l + 1);
    if (e.first != 0) out.push_back(uint32_t(std::min<uint64_t>(now[kind] - e.second - 1, ~0u)));
    else {
      e.first = l + 1;
      if (2 * ++used > last_use.size()) {  // rehash into a table twice the size
        std::vector<std::pair<uint64_t, uint64_t>> old(std::move(last_use));
        last_use.assign(old.size() * 2, {0, 0});
        for (const auto& o : old)
          if (o.first) slot(o.first) = o;
      }
    }
    slot(l + 1).second = now[kind]++;
  };
  auto instance_reuse = [&](const DrawCost& d, double own_index, double own_vertex) {
    // Instances after the first fetch the draw's lines again, the draw's own lines in between.
    for (uint32_t k = 1; k < d.fetch_instances; ++k) {
      g.index_reuse_lines.insert(g.index_reuse_lines.end(), size_t(own_index), uint32_t(own_index));
      g.vertex_reuse_lines.insert(g.vertex_reuse_lines.end(), size_t(own_vertex), uint32_t(own_vertex));
    }
  };
  auto finish_reuse = [&]() {
    std::sort(g.index_reuse_lines.begin(), g.index_reuse_lines.end());
    std::sort(g.vertex_reuse_lines.begin(), g.vertex_reuse_lines.end());
  };
  const uint64_t span = hi - lo + 1;
  if (span <= (uint64_t(1) << 26)) {
    std::vector<uint64_t> pass_bits((2 * span + 63) / 64, 0), own_bits(own_too ? pass_bits.size() : 0, 0);
    // Fast: the lines a later draw fetches again (`shared`); only they go through the reuse table, in a
    // second walk (the other lines only advance the clock), so a pass of meshes that share no lines
    // keeps no table.
    std::vector<uint64_t> shared(own_too ? pass_bits.size() : 0, 0);
    bool any_shared = false;
    auto bit = [lo](uint64_t l) { return 2 * ((l & ~DrawCost::kVertexLine) - lo) + (l & DrawCost::kVertexLine ? 1 : 0); };
    for (const DrawCost& d : draws_) {
      if (d.invocations) continue;
      double own[2] = {0, 0};
      for (uint64_t l : fetch_lines(d)) {
        const uint64_t b = bit(l), m = uint64_t(1) << (b & 63);
        const bool vertex = l & DrawCost::kVertexLine;
        const bool earlier = pass_bits[b >> 6] & m;  // before this draw's first fetch of it: an earlier draw's
        if (!earlier) pass_bits[b >> 6] |= m, (vertex ? g.vertex_distinct : g.index_distinct) += line;
        if (own_too && !(own_bits[b >> 6] & m)) {
          own_bits[b >> 6] |= m, (vertex ? g.vertex_draw_distinct : g.index_draw_distinct) += line * d.fetch_instances;
          if (earlier) shared[b >> 6] |= m, any_shared = true;
          ++own[vertex];
        }
      }
      if (own_too) {
        instance_reuse(d, own[0], own[1]);
        for (uint64_t l : fetch_lines(d)) own_bits[bit(l) >> 6] = 0;  // clear this draw's words for the next
      }
    }
    if (own_too && any_shared)
      for (const DrawCost& d : draws_) {
        if (d.invocations) continue;
        for (uint64_t l : fetch_lines(d)) {
          const uint64_t b = bit(l), m = uint64_t(1) << (b & 63);
          if (own_bits[b >> 6] & m) continue;
          own_bits[b >> 6] |= m;
          if (shared[b >> 6] & m) reuse(l);
          else ++now[l & DrawCost::kVertexLine ? 1 : 0];
        }
        for (uint64_t l : fetch_lines(d)) own_bits[bit(l) >> 6] = 0;
      }
    if (own_too) finish_reuse();
    return g;
  }
  std::vector<uint64_t> lines, own;
  lines.reserve(n);
  for (const DrawCost& d : draws_) {
    if (d.invocations) continue;
    lines.insert(lines.end(), fetch_lines(d).begin(), fetch_lines(d).end());
    if (own_too) {
      own.assign(fetch_lines(d).begin(), fetch_lines(d).end());
      std::sort(own.begin(), own.end());
      own.erase(std::unique(own.begin(), own.end()), own.end());
      double own_lines[2] = {0, 0};
      for (uint64_t l : own) {
        (l & DrawCost::kVertexLine ? g.vertex_draw_distinct : g.index_draw_distinct) += line * d.fetch_instances;
        reuse(l);
        ++own_lines[l & DrawCost::kVertexLine ? 1 : 0];
      }
      instance_reuse(d, own_lines[0], own_lines[1]);
    }
  }
  if (own_too) finish_reuse();
  std::sort(lines.begin(), lines.end());
  lines.erase(std::unique(lines.begin(), lines.end()), lines.end());
  for (uint64_t l : lines) (l & DrawCost::kVertexLine ? g.vertex_distinct : g.index_distinct) += line;
  return g;
}

ObservingModel::FetchMisses ObservingModel::replay_fetch(double repeats, uint64_t index_capacity, uint64_t vertex_capacity,
                                                        const std::vector<uint64_t>* then, FetchMisses* then_misses) const {
  FetchMisses out;
  const uint32_t line = uint32_t(cfg_.i("cache.l2_line_bytes")), ways = uint32_t(cfg_.i("cache.l2_ways"));
  // Index and vertex data each in an LRU of its L2 share (as replay_binned's streams); no share: every
  // access misses.
  SetAssocCache ic(std::max<uint64_t>(index_capacity, line), line, ways), vc(std::max<uint64_t>(vertex_capacity, line), line, ways);
  const uint64_t n = uint64_t(std::llround(std::max(1.0, repeats)));
  for (uint64_t k = 0; k < n; ++k)
    for (const DrawCost& d : draws_)
      for (uint32_t inst = 0; inst < d.fetch_instances; ++inst)
        for (uint64_t l : fetch_lines(d)) {
          const bool vertex = l & DrawCost::kVertexLine;
          const bool hit = vertex ? vertex_capacity && vc.access_line(l & ~DrawCost::kVertexLine) : index_capacity && ic.access_line(l);
          if (!hit) (vertex ? out.vertex : out.index) += line;
        }
  if (then && then_misses)
    for (uint64_t l : *then) {
      const bool vertex = l & DrawCost::kVertexLine;
      const bool hit = vertex ? vertex_capacity && vc.access_line(l & ~DrawCost::kVertexLine) : index_capacity && ic.access_line(l);
      if (!hit) (vertex ? then_misses->vertex : then_misses->index) += line;
    }
  return out;
}

uint64_t ObservingModel::add_geometry_l2(double repeats) {
  if (!fetch_.known) return 0;
  l2_index_ = l2_.add(fetch_.index_distinct, fetch_.index_accessed * repeats);
  l2_vertex_ = l2_.add(fetch_.vertex_distinct, fetch_.vertex_accessed * repeats);
  return 1;
}

uint64_t ObservingModel::charge_geometry_fetch(PassCost& cost, double repeats, const std::vector<uint64_t>* refetch,
                                              FetchMisses* refetch_misses) const {
  if (!fetch_.known) return 0;
  FetchMisses m;
  if (detailed_) {
    m = replay_fetch(repeats, l2_share(l2_index_), l2_share(l2_vertex_), refetch, refetch_misses);
  } else {
    // Fast: a closed form on the same stream. Each distinct line of the pass misses once; a line one
    // draw fetches again (its post-transform cache misses) hits, as it was just used; a line another
    // draw or instance fetches again misses when its reuse distance reaches the kind's L2 share.
    auto misses = [&](double distinct, const std::vector<uint32_t>& reuse, size_t client) {
      const double share = double(l2_share(client));
      // The stream's first walk by its reuse distances (a line the previous draw also fetched, e.g. the
      // line two consecutive index ranges share, is still held). Each further walk (tilers without a
      // binning pass fetch per tile) meets every line after the whole stream's other lines: all held
      // while the footprint fits, else (LRU on a cyclic stream) it misses as the first walk did.
      const uint32_t line = uint32_t(cfg_.i("cache.l2_line_bytes")), ways = uint32_t(cfg_.i("cache.l2_ways"));
      const double first = reuse_misses(distinct, reuse, share, line, ways);
      const double again = repeats > 1.0 && distinct > lru_held_bytes(share, line, ways) ? (repeats - 1.0) * first : 0.0;
      return uint64_t(std::llround(first + again));
    };
    m.index = misses(fetch_.index_distinct, fetch_.index_reuse_lines, l2_index_);
    m.vertex = misses(fetch_.vertex_distinct, fetch_.vertex_reuse_lines, l2_vertex_);
  }
  cost.add_read(Traffic::Index, m.index);
  cost.add_read(Traffic::Vertex, m.vertex);
  return m.index + m.vertex;
}

// Each unit's lines (a compute chunk's or a cost tile's) through a cold first-level LRU of the texture
// cache's geometry, units in parallel; the misses in unit order are what reaches the buffers' L2 share.
void ObservingModel::replay_buffer_l1(size_t units, const std::function<const std::vector<uint64_t>*(size_t)>& lines_of,
                                      BufferDemand& out) const {
  const uint64_t l1_bytes = uint64_t(cfg_.i("cache.texture_bytes"));
  const uint32_t l1_line = uint32_t(cfg_.i("cache.texture_line_bytes")), ways = uint32_t(cfg_.i("cache.texture_ways"));
  std::vector<std::vector<uint64_t>> unit_misses(units);
  tbb::parallel_for(size_t(0), units, [&](size_t u) {
    const std::vector<uint64_t>* lines = lines_of(u);
    if (!lines || lines->empty()) return;
    SetAssocCache l1(l1_bytes, l1_line, ways);
    for (uint64_t l : *lines)
      if (!l1.access_line(l)) unit_misses[u].push_back(l);
  });
  for (const std::vector<uint64_t>& m : unit_misses) out.l1_miss_lines.insert(out.l1_miss_lines.end(), m.begin(), m.end());
  std::vector<uint64_t> distinct = out.l1_miss_lines;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  out.replayed = true;
  out.l2_reads = double(out.l1_miss_lines.size()) * l1_line;
  out.distinct = double(distinct.size()) * l1_line;
}

// Calls f(quad, first line, end) for each shaded quad's buffer reads that lie inside the cost grid,
// sinks in index order and quads in stream order (the order the detailed replay and the fast rule take).
template <class F>
static void each_shaded_buffer_run(const std::vector<std::unique_ptr<QuadStreamSink>>& sinks,
                                   const std::vector<uint8_t>& used, const CostGrid& grid, F&& f) {
  for (size_t i = 0; i < sinks.size(); ++i) {
    if (!used[i]) continue;
    const QuadStreamSink& s = *sinks[i];
    const QuadBufferLines& b = s.buffer_lines();
    for (const QuadBufferLines::BufferRun& r : b.buffer_runs) {
      const QuadRec& q = s.quads[r.quad];
      if (q.x >= grid.width || q.y >= grid.height || !q.shaded()) continue;
      f(q, b.buffer_line.begin() + r.begin, b.buffer_line.begin() + r.end);
    }
  }
}

ObservingModel::BufferDemand ObservingModel::buffer_demand(const PassRecord& r, const std::vector<FragTile>* frag) const {
  const Counters& c = r.counters;
  BufferDemand out;
  uniform_lines(out);  // both fidelities fetch them; cost_buffers charges them by each fidelity's rule
  buffer_write_demand(r, out);
  if (c.buffer_bytes_read == 0) return out;
  const uint64_t written_before = frame_buffer_written_bytes_;
  // Reads: the footprint is at most the distinct buffers bound to the pass's draws and dispatches.
  // Uploaded buffers (light records) count whole; buffers this frame's dispatches wrote (light grids
  // and lists, allocated for the worst case) only as far as shaders wrote into them, which is all of
  // them a later shader can find.
  uint64_t uploaded = 0, produced = 0;
  if (dev_) {
    std::vector<ResourceId> ids;
    for (const DrawCost& d : draws_) ids.insert(ids.end(), d.buffers.begin(), d.buffers.end());
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    // Device::buffer has no const overload; the size is only read.
    for (ResourceId id : ids) {
      const uint64_t size = const_cast<Device*>(dev_)->buffer(id).bytes.size();
      const bool written = std::find(frame_written_buffers_.begin(), frame_written_buffers_.end(), id) !=
                           frame_written_buffers_.end();
      (written ? produced : uploaded) += size;
    }
    produced = std::min(produced, written_before);
  }
  const uint64_t footprint = uploaded + produced;
  const double reads = double(c.buffer_bytes_read);
  // First level (render passes, whose reads are placed on cost tiles): the shader core's L1 serves the
  // fragments of a tile, which read the uploaded buffers and their tile's share of the produced ones (a
  // tile's light lists); what misses it goes to L2. Reads of quads HSR/FPK/LRZ killed never happen;
  // reads outside quads (none today) go to L2 as they are.
  double l2_reads = reads;
  if (compute_pass_ && detailed_ && !fast_blob_) {
    // Detailed compute pass whose every buffer byte came with an address: each workgroup chunk's lines
    // through a cold L1 LRU (as a cost tile's), chunks in launch order; the misses go to L2.
    uint64_t addressed = 0;
    for (const auto& t : raster_tiles_)
      if (t && t->texture) addressed += t->texture->buffer_addressed_bytes;
    if (addressed == c.buffer_bytes_read) {
      replay_buffer_l1(raster_tiles_.size(), [&](size_t i) -> const std::vector<uint64_t>* {
        const auto& t = raster_tiles_[i];
        return t && t->texture ? &t->texture->buffer_lines : nullptr;
      }, out);
      return out;
    }
  }
  if (compute_pass_ && !detailed_) {
    // Fast compute pass whose every buffer byte came with an address: each chunk's cold first level by
    // the cost tiles' rule, what misses it to L2 in chunk order (as the detailed replay sends it), the
    // L2 by the re-references' stack distances (cost_buffers, by lines). A re-cost reads the recorded
    // figures; a file recorded without them keeps the per-byte rule below.
    uint64_t addressed = 0;
    ComputeBufferLines l;
    bool known = false;
    if (fast_blob_) {
      if (const FastInputs::Blob* b = fast_inputs_->find(fast_pass_, fast_buffer_l1_key(fast_key_))) {
        l = decode_buffer_l1(*b, addressed, fast_where());
        if (addressed != c.buffer_bytes_read) throw InputError(fast_where() + ": buffer first-level misses for another number of bytes read");
        known = true;
      }
    } else {
      std::vector<const std::vector<uint64_t>*> units;
      for (const auto& t : raster_tiles_) {
        units.push_back(t && t->texture ? &t->texture->buffer_lines : nullptr);
        if (t && t->texture) addressed += t->texture->buffer_addressed_bytes;
      }
      if (addressed == c.buffer_bytes_read) {
        l = compute_buffer_lines(units, texture_cache_shape(cfg_));
        known = l.new_lines > 0;
        if (known && fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Record)
          fast_inputs_->put(fast_pass_, fast_buffer_l1_key(fast_key_), encode_buffer_l1(addressed, l));
      }
    }
    if (known) {
      const double l1_line = double(cfg_.i("cache.texture_line_bytes"));
      out.by_lines = true;
      out.l2_reads = double(l.l1_misses) * l1_line;
      out.distinct = double(l.new_lines) * l1_line;
      out.own_reuse = true;
      out.reuse_lines = std::move(l.reuse_lines);
      out.conflict_misses = std::move(l.conflict_misses);
      return out;
    }
  }
  const VertexReads vertex = compute_pass_ ? VertexReads{} : vertex_reads();
  if (((frag && !frag->empty()) || vertex.addressed) && detailed_ && !fast_blob_) {
    // Detailed: when every buffer byte the pass read came with an address, each cost tile's reads of
    // the quads that ran go through an L1 LRU (cache.texture_bytes), in submission order per raster
    // tile, raster tiles in order; the misses, in cost-tile order, go to L2 (cost_buffers). The vertex
    // stage's lines (draws in order) go first, through a cold L1 of their own, as a compute chunk's.
    uint64_t addressed = vertex.addressed;
    for (size_t i = 0; i < quad_sinks_.size(); ++i)
      if (quad_sink_used_[i]) addressed += quad_sinks_[i]->buffer_lines().buffer_addressed_bytes;
    if (addressed == c.buffer_bytes_read) {
      std::vector<std::vector<uint64_t>> tile_lines(grid_.tiles() + 1);
      if (vertex.addressed) tile_lines[0] = vertex_sink_->buffer_lines;
      each_shaded_buffer_run(quad_sinks_, quad_sink_used_, grid_, [&](const QuadRec& q, auto begin, auto end) {
        std::vector<uint64_t>& to = tile_lines[1 + grid_.tile_of(q.x, q.y)];
        to.insert(to.end(), begin, end);
      });
      replay_buffer_l1(tile_lines.size(), [&](size_t t) { return &tile_lines[t]; }, out);
      return out;
    }
  }
  if (((frag && !frag->empty()) || vertex.addressed) && !detailed_) {
    // Fast, when every buffer byte the pass read came with an address: per cost tile the first-level
    // misses of add_buffer_lines (fragments.cpp: a set's distinct lines while they fit its ways, else by
    // the set-conflict term of each access's stack distance), and the pass's distinct lines; L2 in
    // cost_buffers. The vertex stage's misses (its cold L1, as detailed) add to them, and its lines no
    // shaded quad reads to the distinct ones (each a first read in the pass; one a quad reads too is
    // that quad's tile's first read already, and a hit after the vertex stage's miss at detailed).
    uint64_t addressed = vertex.addressed, misses = vertex.l1_misses, lines = vertex.distinct;
    if (frag)
      for (const FragTile& f : *frag) addressed += f.buffer_addressed_bytes, misses += f.buffer_l1_misses, lines += f.buffer_new_lines;
    if (addressed == c.buffer_bytes_read) {
      const double l1_line = double(cfg_.i("cache.texture_line_bytes"));
      out.by_lines = true;
      out.l2_reads = double(misses) * l1_line;
      out.distinct = double(lines) * l1_line;
      return out;
    }
  }
  if (frag && footprint && width_ && height_) {
    const double l1 = double(cfg_.i("cache.texture_bytes"));
    const double share = double(grid_.tile_w) * grid_.tile_h / (double(width_) * height_);
    uint64_t in_quads = 0;
    l2_reads = 0.0;
    for (const FragTile& f : *frag) {
      in_quads += f.functional_buffer_bytes;
      if (!f.buffer_bytes) continue;
      const double rd = double(f.buffer_bytes);
      const double distinct = std::min(rd, double(uploaded) + double(produced) * share);
      l2_reads += footprint_misses(rd, distinct, distinct, l1);
    }
    l2_reads += double(c.buffer_bytes_read - std::min(c.buffer_bytes_read, in_quads));
  }
  out.l2_reads = l2_reads;
  out.distinct = footprint ? std::min(l2_reads, double(footprint)) : l2_reads;
  return out;
}

ObservingModel::VertexReads ObservingModel::vertex_reads() const {
  VertexReads v;
  const bool replay = fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Replay;
  if (fast_blob_) {
    if (const FastInputs::Blob* b = fast_inputs_->find(fast_pass_, fast_vertex_reads_key(fast_key_)))
      decode_vertex_reads(*b, v.addressed, v.l1_misses, v.distinct, fast_where());
    return v;
  }
  if (!vertex_sink_used_ || !vertex_sink_->buffer_addressed_bytes) return v;
  const std::vector<uint64_t>& lines = vertex_sink_->buffer_lines;
  v.addressed = vertex_sink_->buffer_addressed_bytes;
  SetAssocCache l1(uint64_t(cfg_.i("cache.texture_bytes")), uint32_t(cfg_.i("cache.texture_line_bytes")),
                   uint32_t(cfg_.i("cache.texture_ways")));
  for (uint64_t l : lines) v.l1_misses += !l1.access_line(l);
  std::vector<uint64_t> d = lines;
  std::sort(d.begin(), d.end());
  d.erase(std::unique(d.begin(), d.end()), d.end());
  // The lines no shaded quad of the pass reads (the quads' are the fragments' first reads already).
  std::vector<uint64_t> quad_lines;
  each_shaded_buffer_run(quad_sinks_, quad_sink_used_, grid_,
                         [&](const QuadRec&, auto begin, auto end) { quad_lines.insert(quad_lines.end(), begin, end); });
  std::sort(quad_lines.begin(), quad_lines.end());
  for (uint64_t l : d) v.distinct += !std::binary_search(quad_lines.begin(), quad_lines.end(), l);
  if (!replay && fast_inputs_ && !detailed_)
    fast_inputs_->put(fast_pass_, fast_vertex_reads_key(fast_key_), encode_vertex_reads(v.addressed, v.l1_misses, v.distinct));
  return v;
}

void ObservingModel::buffer_write_demand(const PassRecord& r, BufferDemand& out) const {
  const uint64_t written = r.counters.buffer_bytes_written;
  out.unaddressed_written = double(written);
  if (written == 0) return;
  // The sinks' written lines in unit order (raster tiles or compute chunks by index), or at a fast
  // re-cost the pass's recorded distinct lines.
  uint64_t addressed = 0;
  std::vector<uint64_t> lines;
  const bool replay = fast_inputs_ && fast_inputs_->mode() == FastInputs::Mode::Replay;
  if (fast_blob_) {
    if (const FastInputs::Blob* b = fast_inputs_->find(fast_pass_, fast_writes_key(fast_key_)))
      lines = decode_written_lines(*b, addressed, fast_where());
  } else if (compute_pass_) {
    for (const auto& t : raster_tiles_)
      if (t && t->texture) {
        addressed += t->texture->buffer_writes.addressed_bytes;
        lines.insert(lines.end(), t->texture->buffer_writes.lines.begin(), t->texture->buffer_writes.lines.end());
      }
  } else {
    // The vertex stage's first (its draws run their vertices before their fragments).
    if (vertex_sink_used_) {
      const BufferWriteLines& w = vertex_sink_->buffer_writes;
      addressed += w.addressed_bytes;
      lines.insert(lines.end(), w.lines.begin(), w.lines.end());
    }
    for (size_t i = 0; i < quad_sinks_.size(); ++i)
      if (quad_sink_used_[i]) {
        const BufferWriteLines& w = quad_sinks_[i]->buffer_writes;
        addressed += w.addressed_bytes;
        lines.insert(lines.end(), w.lines.begin(), w.lines.end());
      }
  }
  if (addressed != written) return;  // some write without an address (light lists): the per-byte rule
  const uint32_t l1_line = uint32_t(cfg_.i("cache.texture_line_bytes")), line = uint32_t(cfg_.i("cache.l2_line_bytes"));
  const int s1 = std::countr_zero(std::bit_floor(l1_line)), s2 = std::countr_zero(std::bit_floor(line));
  // The distinct texture lines, ascending; their L2 lines then come out ascending too, so neighbours are
  // the only repeats.
  std::vector<uint64_t> d1 = lines;
  std::sort(d1.begin(), d1.end());
  d1.erase(std::unique(d1.begin(), d1.end()), d1.end());
  std::vector<uint64_t> distinct;
  for (uint64_t l : d1) {
    const uint64_t a = l << s1;
    for (uint64_t m = a >> s2; m <= (a + l1_line - 1) >> s2; ++m)
      if (distinct.empty() || distinct.back() != m) distinct.push_back(m);
  }
  // Recording: the texture-line numbers, distinct and ascending (the L2 line is the re-cost's own).
  if (!replay && fast_inputs_ && !detailed_)
    fast_inputs_->put(fast_pass_, fast_writes_key(fast_key_), encode_written_lines(addressed, d1));
  out.writes_by_lines = true;
  out.write_distinct = double(distinct.size()) * line;
  out.write_accessed = double(written);
  out.unaddressed_written = 0;
  if (detailed_) out.write_lines = std::move(lines);
}

void ObservingModel::uniform_lines(BufferDemand& out) const {
  // Assumptions (Tessera): a draw's or dispatch's uniform blocks are fetched once per draw through L2 into
  // the cores' constant storage (as Mali's and Adreno's constant-fetch units do ahead of the warps), in whole
  // L2 lines, before its shaders' buffer reads. Its own uniforms were written by the CPU for this draw
  // alone: a fresh line-aligned slot of an upload ring (never in L2 before); the view block is the bound
  // buffer, read whole, shared by the view's draws.
  const uint64_t line = uint64_t(cfg_.i("cache.l2_line_bytes"));
  out.line_bytes = double(line);
  // The ring's slots: above any device allocation, per pass from 0 (each slot is fresh either way).
  constexpr uint64_t kRingBase = uint64_t(1) << 62;
  uint64_t ring = kRingBase / line;
  for (const DrawCost& d : draws_) {
    if (d.view_block_bytes) {
      for (uint64_t l = d.view_block_address / line; l <= (d.view_block_address + d.view_block_bytes - 1) / line; ++l)
        out.uniform_lines.push_back(l);
      ++out.uniform_blocks;
    }
    if (d.uniform_bytes) {
      for (uint64_t k = 0; k < (d.uniform_bytes + line - 1) / line; ++k) out.uniform_lines.push_back(ring++);
      ++out.uniform_blocks;
    }
  }
  std::vector<uint64_t> distinct = out.uniform_lines;
  std::sort(distinct.begin(), distinct.end());
  out.uniform_distinct = double(std::unique(distinct.begin(), distinct.end()) - distinct.begin()) * double(line);
}

void ObservingModel::cost_buffers(const PassRecord& r, PassCost& cost, const BufferDemand& d) const {
  const Counters& c = r.counters;
  frame_buffer_written_bytes_ += c.buffer_bytes_written;
  // Writes without addresses (light lists, written once each) are written back to DRAM byte for byte.
  // Addressed writes (SPIR-V stores and atomics) dirty whole L2 lines, each written back once when L2
  // evicts it or the pass ends (the rule the detailed render-target L2 follows): the fast fidelity charges
  // the distinct written lines, the detailed one replays them through the share's write-back LRU (below).
  if (!d.writes_by_lines) cost.add_write(Traffic::Buffer, c.buffer_bytes_written);
  else if (!detailed_) cost.add_write(Traffic::Buffer, uint64_t(d.write_distinct));
  if (c.buffer_bytes_read == 0 && d.uniform_lines.empty() && !(detailed_ && d.writes_by_lines)) return;
  // L2 misses: the distinct bytes once, re-reads as far as the buffers' share of the shared L2 holds them
  // (detailed, addressed reads: the first level's misses through an LRU of that share, after the
  // uniform fetches of the pass's draws).
  double misses = 0;
  if (!detailed_ && !d.uniform_lines.empty()) {
    // Fast: the uniform fetches by their LRU stack distances in the pass's fetch stream, fully associative
    // as the fast buffer rule by lines (below): a line's first fetch misses (every draw's own block is a
    // fresh line), a re-fetch (the shared view block) misses when the distinct lines fetched since its
    // last fetch reach what the share's LRU holds. One view block of V lines shared by consecutive draws
    // with u own lines each: re-fetched at distance V - 1 + u, so it misses once while L2 holds V + u lines.
    const uint32_t line = uint32_t(cfg_.i("cache.l2_line_bytes")), ways = uint32_t(cfg_.i("cache.l2_ways"));
    const uint64_t held_lines = uint64_t(lru_held_bytes(double(l2_share(l2_buf_)), line, ways)) / line;
    uint64_t missed = 0;
    for (uint32_t dist : stack_distances(d.uniform_lines)) missed += dist == kColdDistance || dist >= held_lines;
    const uint64_t uniform_missed = missed * line;
    cost.uniform_reads.blocks += d.uniform_blocks;
    cost.uniform_reads.l2_bytes += uint64_t(d.uniform_lines.size()) * line;
    cost.uniform_reads.dram_bytes += uniform_missed;
    cost.add_read(Traffic::Buffer, uniform_missed);
  }
  if (detailed_ && (d.replayed || !d.uniform_lines.empty() || d.writes_by_lines)) {
    const uint32_t l1_line = uint32_t(cfg_.i("cache.texture_line_bytes"));
    const uint32_t line = uint32_t(cfg_.i("cache.l2_line_bytes")), ways = uint32_t(cfg_.i("cache.l2_ways"));
    const uint64_t share = l2_share(l2_buf_);
    // Write-back LRU (reads leave lines clean; a read access is SetAssocCache's, same sets and victims).
    WriteBackCache l2(std::max<uint64_t>(share, line), line, ways);
    uint64_t written_back = 0;
    auto access = [&](uint64_t m, bool write) {
      if (!share) {
        written_back += write ? line : 0;  // no share: a write goes straight through
        return false;
      }
      const WriteBackCache::Access x = l2.access(m, write);
      if (x.evicted_dirty) written_back += line;
      return x.hit;
    };
    uint64_t uniform_missed = 0;
    for (uint64_t m : d.uniform_lines)
      if (!access(m, false)) uniform_missed += line;
    cost.uniform_reads.blocks += d.uniform_blocks;
    cost.uniform_reads.l2_bytes += uint64_t(d.uniform_lines.size()) * line;
    cost.uniform_reads.dram_bytes += uniform_missed;
    cost.add_read(Traffic::Buffer, uniform_missed);
    if (d.replayed) {
      const int s1 = std::countr_zero(std::bit_floor(l1_line)), s2 = std::countr_zero(std::bit_floor(line));
      uint64_t missed = 0;
      for (uint64_t l : d.l1_miss_lines) {
        const uint64_t a = l << s1;
        for (uint64_t m = a >> s2; m <= (a + l1_line - 1) >> s2; ++m)
          if (!access(m, false)) missed += line;
      }
      misses = double(missed);
    }
    if (d.writes_by_lines) {
      // After the pass's reads (an atomic's read half went through the L1 with them): stores and the
      // write halves of atomics go to L2 (the L1s do not keep buffer writes), allocating without a fill
      // (byte-masked lines); what is still dirty is written back when the pass ends.
      const int s1 = std::countr_zero(std::bit_floor(l1_line)), s2 = std::countr_zero(std::bit_floor(line));
      uint64_t last = ~0ull;
      for (uint64_t l : d.write_lines) {
        const uint64_t a = l << s1;
        for (uint64_t m = a >> s2; m <= (a + l1_line - 1) >> s2; ++m)
          if (m != last) access(m, true), last = m;
      }
      written_back += uint64_t(l2.take_dirty().size()) * line;
      cost.add_write(Traffic::Buffer, written_back);
    }
  }
  if (c.buffer_bytes_read == 0) return;
  if (d.replayed) {
    // misses: the replay above.
  } else if (d.by_lines) {
    // Fast, by lines: each line's first read in the pass misses; a line an earlier cost tile read misses
    // when its distance in the stream of the tiles' distinct lines reaches what the share's LRU holds
    // (fully associative: the lines a light loop reads are a few contiguous arrays, which the set hash
    // spreads evenly, so a set holds its part of them until the distance reaches the capacity; the
    // binomial set-conflict term, which assumes random placement, gave about 4x the replay's re-read misses on
    // desktop-imr's deferred lighting); a tile's L1 conflict misses of its own lines likewise by their
    // distance in its stream (an upper bound of the distance in what reaches L2).
    const uint32_t line = uint32_t(cfg_.i("cache.l2_line_bytes")), ways = uint32_t(cfg_.i("cache.l2_ways"));
    const double l1_line = double(cfg_.i("cache.texture_line_bytes"));
    const double held = lru_held_bytes(double(l2_share(l2_buf_)), line, ways);
    const uint32_t held_lines = uint32_t(held / l1_line);
    misses = reuse_misses(d.distinct, d.own_reuse ? d.reuse_lines : buffer_reuse_lines_, held, uint32_t(l1_line), std::max(1u, held_lines));
    uint64_t conflict = 0;
    for (const auto& [dist, w] : d.own_reuse ? d.conflict_misses : buffer_conflict_misses_)
      if (dist >= held_lines) conflict += w;
    misses += double(conflict) / FragmentResult::kMissUnit * l1_line;
  } else {
    misses = footprint_misses(d.l2_reads, d.distinct, d.distinct, double(l2_share(l2_buf_)));
  }
  cost.add_read(Traffic::Buffer, uint64_t(std::llround(misses)));
  // Buffer loads wait as texel reads do: one request per L2 line of what the first level missed.
  const double line = double(cfg_.i("cache.l2_line_bytes"));
  cost.latency.l2_requests += std::ceil(d.l2_reads / line);
  cost.latency.dram_misses += std::ceil(misses / line);
}

ShaderCost ObservingModel::mean_fs_cost() const {
  // Draw indices restart in every subpass (the device's draw list is per subpass).
  double alu = 0, tex = 0, n = 0;
  size_t offset = 0;
  for (const Subpass& s : subpasses_) {
    uint32_t max_draw = 0;
    for (uint32_t d : s.draws) {
      max_draw = std::max(max_draw, d);
      if (offset + d < draws_.size()) {
        const ShaderCost& c = draws_[offset + d].fs;
        alu += c.alu_ops, tex += c.texture_samples, n += 1;
      }
    }
    offset += s.draws.empty() ? 0 : max_draw + 1;
  }
  ShaderCost out;
  if (n == 0) {
    out.alu_ops = uint32_t(cfg_.i("model.default_fs_alu_ops"));
    out.per_light_alu_ops = uint32_t(cfg_.i("model.default_per_light_alu_ops"));
    return out;
  }
  out.alu_ops = uint32_t(std::lround(alu / n));
  out.texture_samples = uint32_t(std::lround(tex / n));
  // Only lighting shaders evaluate lights: take theirs (the largest of the pass), not a mean diluted by
  // the pass's other draws (a subpass-merged deferred pass has many G-buffer draws and one light draw).
  uint32_t per_light = 0;
  for (const DrawCost& d : draws_) per_light = std::max(per_light, d.fs.per_light_alu_ops);
  out.per_light_alu_ops = per_light;
  return out;
}

ShaderCost ObservingModel::mean_vs_cost() const {
  if (draws_.empty()) {
    ShaderCost c;
    c.alu_ops = uint32_t(cfg_.i("model.default_vs_alu_ops"));
    return c;
  }
  double alu = 0;
  for (const DrawCost& d : draws_) alu += d.vs.alu_ops;
  ShaderCost c;
  c.alu_ops = uint32_t(std::lround(alu / double(draws_.size())));
  return c;
}

double ObservingModel::vertices_shaded(const PassRecord& r) const {
  if (draws_.empty()) return double(r.counters.vertices_shaded);
  int64_t n = 0;
  for (const DrawCost& d : draws_) {
    if (d.invocations) continue;  // a dispatch
    if (d.vertices_shaded < 0) return double(r.counters.vertices_shaded);
    n += d.vertices_shaded;
  }
  return double(n);
}

double ObservingModel::mean_vertex_input_bytes() const {
  if (draws_.empty()) return double(cfg_.i("model.default_vertex_input_bytes"));
  double b = 0;
  for (const DrawCost& d : draws_) b += d.vertex_input_bytes;
  return b / double(draws_.size());
}

double ObservingModel::mean_varying_floats() const {
  if (draws_.empty()) return double(cfg_.i("model.default_varying_floats"));
  double v = 0;
  for (const DrawCost& d : draws_) v += d.varying_floats;
  return v / double(draws_.size());
}

double ObservingModel::fragment_cycles(const PassRecord& r, const std::vector<FragTile>& frag, PassCost& cost,
                                       const std::vector<uint32_t>* setup_per_tile, double overhead_per_tile) const {
  // One core's rates: per-core parameters as they are, GPU-wide fixed-function rates shared evenly.
  const double cores = double(cfg_.i("core.shader_cores"));
  const double alu_rate = double(cfg_.i("core.fp32_fma_per_clk"));
  const double tex_rate = cfg_.f("core.texels_per_clk");
  const double rop_rate = cfg_.f("core.pixels_per_clk");
  const double raster_rate = cfg_.f("raster.pixels_per_clk") / cores;
  const double zs_rate = cfg_.f("zs.samples_per_clk") / cores;
  const double setup_rate = cfg_.f("raster.primitives_per_clk") / cores;
  const double lanes = double(cfg_.i("core.warp_lanes"));
  uint32_t samples = 1;
  for (const auto& info : r.attachment_info) samples = std::max(samples, info.samples);
  const ShaderCost fs = mean_fs_cost();
  double shader = 0, texture = 0, raster = 0, zs = 0, rop = 0, setup = 0;
  std::vector<double> tile_cycles(frag.size(), 0.0);
  for (size_t t = 0; t < frag.size(); ++t) {
    const FragTile& f = frag[t];
    // Lanes issue in whole warps (a tile's quads fill its warps; the last one runs partly empty). Late-Z
    // shading (zs.early_z off) adds the depth-failed fragments at the tile's mean cost per fragment.
    const double late = f.late_shaded;
    const double per_fragment = f.modelled_shaded > late ? 1.0 / double(f.modelled_shaded - f.late_shaded) : 0.0;
    const double late_scale = 1.0 + late * per_fragment;
    const double issued = std::ceil((double(f.quads) * 4.0 + late) / lanes) * lanes;
    const double u_shader = (issued * fs.alu_ops + double(f.lights) * late_scale * fs.per_light_alu_ops) / alu_rate;
    // texel counts are texels; a bilinear sample is 4 of them.
    const double u_tex = double(f.texels) * late_scale / 4.0 / tex_rate;
    const double u_raster = double(f.rasterized) / raster_rate;
    const double u_zs = double(f.rasterized) * samples / zs_rate;
    const double u_rop = double(f.modelled_shaded) / rop_rate;
    const double u_setup = setup_per_tile && t < setup_per_tile->size() ? double((*setup_per_tile)[t]) / setup_rate : 0.0;
    const bool empty = f.rasterized == 0 && u_setup == 0.0;
    tile_cycles[t] = std::max({u_shader, u_tex, u_raster, u_zs, u_rop, u_setup}) + (empty ? 0.0 : overhead_per_tile);
    cost.skipped_empty_tiles += empty;
    shader += u_shader, texture += u_tex, raster += u_raster, zs += u_zs, rop += u_rop, setup += u_setup;
  }
  cost.units["shader"].busy_cycles += shader / cores;
  cost.units["texture"].busy_cycles += texture / cores;
  cost.units["raster"].busy_cycles += raster / cores;
  cost.units["zs"].busy_cycles += zs / cores;
  cost.units["rop"].busy_cycles += rop / cores;
  if (setup_per_tile) cost.units["setup"].busy_cycles += setup / cores;
  // The schedule: tiles in order, each to the core that frees first; or, with one tile memory for the
  // whole GPU, tiles one after another, each spread evenly over all cores.
  const uint32_t n_cores = uint32_t(cores);
  double makespan = 0.0, total = 0.0;
  for (double c : tile_cycles) total += c;
  if (grid_.tiles_in_sequence) {
    makespan = total / cores;
  } else {
    std::vector<double> free_at(n_cores, 0.0);  // a binary heap on the earliest free core
    auto later = [](double a, double b) { return a > b; };
    for (double c : tile_cycles) {
      if (c == 0.0) continue;
      std::pop_heap(free_at.begin(), free_at.end(), later);
      free_at.back() += c;
      makespan = std::max(makespan, free_at.back());
      std::push_heap(free_at.begin(), free_at.end(), later);
    }
  }
  if (cost.cycles_per_tile.size() == tile_cycles.size()) {
    for (size_t t = 0; t < tile_cycles.size(); ++t) cost.cycles_per_tile[t] += tile_cycles[t];
  } else {
    cost.cycles_per_tile = tile_cycles;
  }
  cost.cost_tiles_x = grid_.tiles_x, cost.cost_tiles_y = grid_.tiles_y;
  cost.cost_tile_w = grid_.tile_w, cost.cost_tile_h = grid_.tile_h;
  cost.schedule.tiles += frag.size();
  cost.schedule.cores = n_cores;
  cost.schedule.makespan_cycles += makespan;
  cost.schedule.balanced_cycles += total / cores;
  return makespan;
}

double ObservingModel::resident_warps_per_core() const {
  // A warp needs a warp slot and registers_per_thread x 4 B for each of its lanes; at least one runs.
  const double lanes = double(cfg_.i("core.warp_lanes"));
  const double by_slots = std::floor(double(cfg_.i("core.max_threads")) / lanes);
  const double by_registers =
      std::floor(double(cfg_.i("core.register_file_bytes")) / (double(cfg_.i("core.registers_per_thread")) * 4.0 * lanes));
  return std::max(1.0, std::min(by_slots, by_registers));
}

double ObservingModel::fragment_warps(const std::vector<FragTile>& frag) const {
  // As fragment_cycles issues them: a tile's lanes (its quads' and late-Z shading's) in whole warps.
  const double lanes = double(cfg_.i("core.warp_lanes"));
  double warps = 0.0;
  for (const FragTile& f : frag) warps += std::ceil((double(f.quads) * 4.0 + double(f.late_shaded)) / lanes);
  return warps;
}

double ObservingModel::fragment_loads(const std::vector<FragTile>& frag) {
  double loads = 0.0;
  for (const FragTile& f : frag) loads += double(f.texels) / 4.0 + double(f.buffer_bytes) / 16.0;
  return loads;
}

double ObservingModel::exposed_latency_cycles(PassCost& cost, double warps_issued, double loads) const {
  // Little's law: W warps in flight, each waiting on one load instruction at a time, complete W waits
  // per latency, so the pass's waits take at least waits x latency / W cycles whatever the bandwidth.
  // The lines one instruction misses are fetched together, and a line serves every instruction that
  // hits it once fetched: waits = min(L2 lines requested, warp-wide load instructions). Loads are
  // bilinear samples and 16-byte (vec4) buffer loads per lane (Tessera assumption), and a warp issues
  // no further load before its pending one returns (no memory-level parallelism within a warp: this
  // errs towards exposing latency). The caller takes the larger of this and the bandwidth roof (and the
  // units' busy cycles), so it moves a pass only where too few warps are resident to cover the latency.
  PassCost::Latency& l = cost.latency;
  const double lanes = double(cfg_.i("core.warp_lanes"));
  l.warps_issued += warps_issued;
  l.warp_loads += loads / lanes;
  l.resident_warps_per_core = resident_warps_per_core();
  l.warps_in_flight = std::min(double(cfg_.i("core.shader_cores")) * l.resident_warps_per_core, l.warps_issued);
  if (l.l2_requests <= 0 || l.warps_in_flight <= 0) return 0.0;
  const double l2_latency = double(cfg_.i("cache.l2_latency_cycles"));
  const double dram_latency = cfg_.f("dram.latency_ns") * clock_mhz_ / 1e3;
  const double waits = std::min(l.l2_requests, std::max(1.0, std::ceil(l.warp_loads)));
  l.exposed_cycles = waits * (l2_latency + l.dram_misses / l.l2_requests * dram_latency) / l.warps_in_flight;
  cost.units["memory_latency"].busy_cycles = l.exposed_cycles;
  return l.exposed_cycles;
}

double ObservingModel::dram_cycles(uint64_t bytes) const {
  // GB/s / MHz = kB/clk, at the share of the peak that DRAM sustains (refresh, bank conflicts, turnarounds).
  const double bytes_per_clk = cfg_.f("dram.bandwidth_gbps") * cfg_.f("dram.efficiency") * 1e3 / clock_mhz_;
  return double(bytes) / bytes_per_clk;
}

void ObservingModel::finish_timing(PassCost& cost, double composed_cycles) const {
  cost.units["dram"].busy_cycles = dram_cycles(cost.dram_total_bytes());
  // Pipeline fill and drain: one DRAM latency per pass.
  const double fill = cfg_.f("dram.latency_ns") * clock_mhz_ / 1e3;
  cost.cycles = composed_cycles > 0 ? composed_cycles + fill : 0.0;
  double best = -1;
  for (auto& [unit, u] : cost.units) {
    u.utilisation = cost.cycles > 0 ? std::min(1.0, u.busy_cycles / cost.cycles) : 0.0;
    if (u.busy_cycles > best) best = u.busy_cycles, cost.bottleneck = unit;
  }
}

void ObservingModel::add_energy(PassCost& cost, uint64_t onchip_read_bytes, uint64_t onchip_write_bytes) const {
  cost.energy_dram_pj = double(cost.dram_total_bytes()) * 8.0 * cfg_.f("energy.dram_pj_per_bit");
  cost.energy_onchip_pj = double(onchip_read_bytes) * 8.0 * cfg_.f("energy.sram_read_pj_per_bit") +
                          double(onchip_write_bytes) * 8.0 * cfg_.f("energy.sram_write_pj_per_bit");
}

}  // namespace tessera::arch
