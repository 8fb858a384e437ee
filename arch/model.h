// Architecture models: what the functional pipeline's work costs on an immediate-mode (IMR), tile-based
// (TBR) or tile-based deferred (TBDR) GPU. A model is a PipelineObserver attached to a Device; after each
// pass it holds a PassCost (cycles, bottleneck, DRAM bytes by category, on-chip figures, kills, energy)
// and a running frame total, both writable in the contract's stats.json names (to_json).
//
// Models and their components are chosen from the config by name (model.kind, model.fidelity = fast or
// detailed, tile.sizing, hsr.mode, compression.colour), never by `if (isTBR)` branches: see the registry
// below and docs/arch-models.md for what each counts and every approximation.
#pragma once
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "config.h"
#include "sim/big_alloc.h"
#include "sim/device.h"

namespace tessera {

class FastInputs;  // arch/fast_inputs.h
class BufferLineShare;  // arch/buffer_lines.h

// The contract's DRAM traffic categories, in its order.
enum class Traffic : uint8_t {
  Vertex, Index, Varyings, ParameterBuffer, Texture, AttachmentLoad, AttachmentStore, Resolve, Buffer,
  DepthMetadata, CompressionMetadata, Count
};
const char* to_string(Traffic t);
inline constexpr int kTrafficCount = int(Traffic::Count);

struct UnitCost {
  double busy_cycles = 0.0;
  double utilisation = 0.0;  // busy / pass cycles
};

struct CacheStats {
  uint64_t accesses = 0, hits = 0;
  double hit_rate() const { return accesses ? double(hits) / double(accesses) : 0.0; }
  CacheStats& operator+=(const CacheStats& o) { accesses += o.accesses; hits += o.hits; return *this; }
};

struct OnChip {
  uint32_t tile_width = 0, tile_height = 0;  // 0 on IMR (and on TBR passes rendered direct)
  uint64_t tiles = 0;
  uint32_t bytes_per_pixel = 0;             // all attachments of the pass, samples included
  uint32_t budget_bytes_per_pixel = 0;      // tile.budget_bits_per_pixel / 8
  uint64_t tile_memory_bytes = 0;           // capacity: tile buffer or usable GMEM
  uint64_t peak_occupancy_bytes = 0;        // attachments of one tile at once
};

struct Kills {
  uint64_t early_z = 0, hiz = 0, hsr = 0, fpk = 0, lrz = 0;
  Kills& operator+=(const Kills& o) {
    early_z += o.early_z; hiz += o.hiz; hsr += o.hsr; fpk += o.fpk; lrz += o.lrz;
    return *this;
  }
};

// The cost of one pass (or, summed, of a frame).
struct PassCost {
  std::string name;
  std::string mode;             // how the pass was rendered: "imr", "tbr", "tbdr", "sysmem" (TBR direct)
  double cycles = 0.0;
  double time_ms = 0.0;
  std::string bottleneck;       // the unit with the most busy cycles
  std::map<std::string, UnitCost> units;
  uint64_t dram_read_bytes = 0, dram_write_bytes = 0;
  uint64_t dram_bytes[kTrafficCount] = {};
  OnChip onchip;
  std::map<std::string, CacheStats> caches;  // "texture", "l2"
  Kills kills;
  uint64_t modelled_fragments_shaded = 0;    // functional fragments_shaded minus HSR/FPK/LRZ kills
  uint64_t te_blocks = 0, te_skipped_blocks = 0;  // transaction elimination
  // Fragment work on the cores: cost tiles scheduled, the makespan, and the time a perfect balance
  // would take (imbalance = makespan / balanced).
  struct Schedule {
    uint64_t tiles = 0;
    uint32_t cores = 0;
    double makespan_cycles = 0.0, balanced_cycles = 0.0;
    // Tilers: tiles whose buffer cannot hold the next tile as well (2 x peak occupancy > tile memory)
    // load and store on their core's time: those cycles, in the makespan.
    uint64_t single_buffered_tiles = 0;
    double tile_io_serial_cycles = 0.0;
  } schedule;
  // Tilers' binning: (primitive, tile) pairs of the bounds, the visibility stream (Adreno) written in
  // binning and read by the bins, and the vertices shaded again in the fragment phase (per bin, or DVS).
  // Uniform-block fetches of the pass's draws and dispatches (one per block per draw; both fidelities),
  // the bytes they ask of L2 (whole lines) and the bytes L2 missed (in the `buffer` category).
  struct UniformReads {
    uint64_t blocks = 0, l2_bytes = 0, dram_bytes = 0;
  } uniform_reads;
  struct Binning {
    uint64_t primitive_tile_pairs = 0;
    uint64_t visibility_stream_write_bytes = 0, visibility_stream_read_bytes = 0;
    double vertices_reshaded = 0.0;
    double flush_cycles = 0.0;  // partial renders: the barrier's cycles
    // geometry.overlaps_fragments: binning cycles hidden behind the previous render pass's fragment phase.
    double overlapped_cycles = 0.0;
  } binning;
  // Memory latency the resident warps do not hide (docs/arch-models.md, "Latency hidden by occupancy"):
  // the shader's L2 requests (texture-cache and buffer L1 misses), the DRAM misses among them, the warps
  // the pass issues and their load instructions, the warps a core keeps resident, the warps in flight on
  // the GPU (min of the pass's and the cores' capacity) and exposed = waits x (L2 latency + DRAM share x
  // DRAM latency) / warps in flight with waits = min(l2_requests, warp_loads), the latency roof beside
  // the bandwidth roof. Frame totals: sums; the two warp
  // capacities their largest.
  struct Latency {
    double l2_requests = 0.0, dram_misses = 0.0, warps_issued = 0.0;
    double warp_loads = 0.0;  // warp-wide load instructions (bilinear samples and 16 B buffer loads / lanes)
    double resident_warps_per_core = 0.0, warps_in_flight = 0.0, exposed_cycles = 0.0;
  } latency;
  uint32_t partial_renders = 0;              // parameter-buffer overflows
  // Tilers: draws that sampled, as a texture, an attachment of their own render pass that the pass had
  // written (cleared or rendered to): each flushes every tile's written attachments and reloads them.
  uint32_t render_pass_splits = 0;
  // "Skip what is not needed": cost tiles with no rasterized fragment and no primitive to set up, which
  // cost no cycles (no shading, no per-tile overhead); stats.json "skipped": {"empty_tiles"}.
  uint64_t skipped_empty_tiles = 0;
  // model.fidelity = sampled: the detailed texture caches ran on a stratified sample of the cost tiles;
  // the texture and compression-metadata bytes are estimates with 95% half-widths (docs/fidelity.md).
  struct TileSampling {
    bool on = false;
    double rate = 0.0;
    uint64_t tiles = 0, tiles_sampled = 0, strata = 0;
    double dram_bytes_ci95 = 0.0, cycles_ci95 = 0.0;
  } tile_sampling;
  // model.draw_sampling_rate > 0 (sampled fidelity): the detailed render-target caches of IMR and sysmem
  // passes ran on the touches of a stratified sample of the draws; the attachment bytes are estimates
  // with 95% half-widths. The pass's `dram_bytes_ci95`/`cycles_ci95` add both samples' in quadrature.
  struct DrawSampling {
    bool on = false;
    double rate = 0.0;
    uint64_t draws = 0, draws_sampled = 0, strata = 0;
    double dram_bytes_ci95 = 0.0, cycles_ci95 = 0.0;
  } draw_sampling;
  // Primitives binned to each architecture tile (row-major, tiles_x x tiles_y; TBR passes that bin).
  uint32_t tiles_x = 0, tiles_y = 0;
  std::vector<uint32_t> primitives_per_tile;
  // For timelines and tile heat maps (not in stats.json): the cycles of the phase before fragment work
  // (TBR binning), and the fragment cycles of each cost tile (row-major on a cost_tiles_x x cost_tiles_y
  // grid of cost_tile_w x cost_tile_h px; IMR: its work blocks) on the core that ran it.
  double binning_cycles = 0.0;
  uint32_t cost_tiles_x = 0, cost_tiles_y = 0, cost_tile_w = 0, cost_tile_h = 0;
  std::vector<double> cycles_per_tile;
  double energy_dram_pj = 0.0, energy_onchip_pj = 0.0;

  uint64_t dram_total_bytes() const { return dram_read_bytes + dram_write_bytes; }
  void add_read(Traffic t, uint64_t bytes) { dram_bytes[int(t)] += bytes; dram_read_bytes += bytes; }
  void add_write(Traffic t, uint64_t bytes) { dram_bytes[int(t)] += bytes; dram_write_bytes += bytes; }
  // Contract names: cycles, time_ms, bottleneck, dram_read_bytes, dram_write_bytes, dram_bytes{...},
  // onchip{..., cache hit rates}, *_killed, energy_pj{dram, onchip}, plus "units" and extras.
  nlohmann::json to_json() const;
  // Frame totals: cycles and bytes add, units add, onchip keeps the peak.
  void accumulate(const PassCost& pass);
};

// What the model knows about a draw beyond the observer events (optional; see ArchModel::on_draw).
struct DrawCost {
  ShaderCost vs, fs;
  uint32_t vertex_input_bytes = 0;  // fetched per shaded vertex
  uint32_t varying_floats = 0;      // vertex outputs besides the position
  std::vector<ResourceId> buffers;  // storage/uniform buffers bound to the draw (buffer traffic footprint)
  std::vector<ResourceId> textures; // textures the draw samples (render-pass feedback on tilers)
  uint32_t subpass = 0;             // subpass of the render pass the draw belongs to
  bool writes_color = false;        // a fragment shader with a colour write mask
  bool writes_depth = false;        // depth test with depth writes
  uint64_t invocations = 0;         // dispatches: workgroups x local size (the shader cost is in `fs`)
  // Uniform blocks the draw or dispatch reads (detailed fidelity: fetched once each through L2): its own
  // uniform bytes (Bindings::uniforms) and the bound view block's buffer (address and size; 0 = none).
  uint32_t uniform_bytes = 0;
  uint64_t view_block_address = 0, view_block_bytes = 0;
  // Draws: vertex shader invocations of all instances through a FIFO post-transform cache of
  // geometry.vertex_cache_entries on the index stream (every vertex when non-indexed); -1 = unknown.
  int64_t vertices_shaded = -1;
  // Device attached (both fidelities): the L2 lines (address /
  // cache.l2_line_bytes) one instance's index and vertex fetch sends to L2, in fetch order (index i, then
  // the attributes of its vertex if the post-transform cache missed it); vertex lines carry kVertexLine.
  // A stream's line equal to its previous one is left out (coalesced). `fetch_known` false: the rule.
  static constexpr uint64_t kVertexLine = 1ull << 63;
  bool fetch_known = false;
  uint32_t fetch_instances = 0;
  // Detailed fidelity on tilers that fetch a binned primitive again in the fragment phase
  // (geometry.mode visibility_stream: per bin; dvs: once): where primitive t of an instance reads its 3
  // indices (index_address + 12 t; 0 = non-indexed, vertices 3t .. 3t+2) and each per-vertex attribute
  // of vertex v (address + v x stride, bytes). Device attached, draws of 3 or more vertices only.
  struct Refetch {
    bool known = false;
    uint64_t index_address = 0;
    std::vector<uint32_t> indices;  // the draw's index range (empty when non-indexed)
    uint32_t triangles = 0;         // per instance
    uint32_t vertices = 0;          // per instance: max index + 1 (count when non-indexed)
    struct Attribute {
      uint64_t address = 0, stride = 0, bytes = 0;
    };
    std::vector<Attribute> attributes;
  } refetch;
  // The lines are entries [fetch_begin, fetch_begin + fetch_count) of the model's pass-wide array
  // (ArchModel::fetch_lines(d)): one array kept from pass to pass, not one fresh vector per draw, whose
  // first-touch page faults were most of fetch_stream's time.
  size_t fetch_begin = 0, fetch_count = 0;
};

class ArchModel : public PipelineObserver {
 public:
  explicit ArchModel(const ArchConfig& cfg) : cfg_(cfg) {}
  virtual std::string name() const = 0;
  const ArchConfig& config() const { return cfg_; }

  // Textures are read through the Device (transaction-elimination CRCs and compression are computed
  // from the stored texels). Without a device the model assumes incompressible, always-changed data.
  void attach_device(const Device* dev) { dev_ = dev; }
  // Recorded fast inputs (arch/fast_inputs.h): a fast model records its per-pass inputs into a recording
  // store, or takes them from a replay store instead of the tile streams. Null: neither.
  void attach_fast_inputs(FastInputs* f) { fast_inputs_ = f; }
  // The run's one list of shader buffer lines per raster tile and line size (arch/buffer_lines.h), shared
  // with the other models attached to it (the share must be in the same fan-out). Null: its own lists.
  virtual void share_buffer_lines(BufferLineShare* share) { (void)share; }
  // A new frame: the frame total restarts; per-attachment history (TE CRCs) is kept.
  virtual void begin_frame(int frame_index);
  // Optional, in the order of Device::draw calls: the shader cost annotations and vertex layout of a
  // draw. Without it the model uses the model.default_* parameters (the observer events carry no shader).
  virtual void on_draw(const DrawCommand& cmd);
  void on_next_subpass() override { ++subpass_; }
  // A dispatch's shader cost weighs its invocations; its bindings count like a draw's (buffer footprint).
  void on_dispatch(const DispatchCommand& cmd) override;

  const std::vector<PassCost>& pass_costs() const { return passes_; }  // this frame's passes, in order
  const PassCost& last_pass() const { return passes_.back(); }
  const PassCost& frame() const { return frame_; }
  int frame_index() const { return frame_index_; }

 protected:
  void finish_pass(PassCost cost);
  // The draw's index and vertex fetch lines into d.fetch_lines (see DrawCost).
  void fetch_stream(const DrawCommand& cmd, DrawCost& d) const;
  // The draw's addresses for a primitive's re-fetch into d.refetch (see DrawCost::Refetch).
  void refetch_layout(const DrawCommand& cmd, DrawCost& d) const;
  // The pass's fetch lines, draw after draw (DrawCost::fetch_begin); emptied when a pass begins.
  mutable std::vector<uint64_t, BigAllocatorNoInit<uint64_t>> fetch_pool_;
  std::span<const uint64_t> fetch_lines(const DrawCost& d) const { return {fetch_pool_.data() + d.fetch_begin, d.fetch_count}; }
  // fetch_stream's FIFO: per vertex index the insertion number it last got, and the last number given.
  mutable std::vector<uint32_t> fifo_stamp_;
  mutable uint64_t fifo_clock_ = 0;
  // A fast re-cost whose pass has its recorded fetch results (geometry/v1): on_draw leaves the index
  // stream alone and end_pass takes the draws' figures from the recording.
  bool fetch_from_inputs_ = false;
  // The uniform blocks of a draw's or dispatch's bindings into d.uniform_bytes / view_block_*.
  void uniform_blocks(const Bindings& b, DrawCost& d) const;
  const ArchConfig cfg_;
  const Device* dev_ = nullptr;
  FastInputs* fast_inputs_ = nullptr;
  std::vector<DrawCost> pending_draws_;  // on_draw calls since the last pass ended
  uint32_t subpass_ = 0;                 // current subpass (reset when a pass begins)
  // Bytes shaders wrote to buffers in this frame's earlier passes (light lists): the part of a large
  // buffer later passes can touch.
  mutable uint64_t frame_buffer_written_bytes_ = 0;
  std::vector<ResourceId> frame_written_buffers_;  // storage buffers of this frame's dispatches
  std::vector<PassCost> passes_;
  PassCost frame_;
  int frame_index_ = 0;
};

// Registry: implementations by "kind/fidelity" (e.g. "tbr/fast").
using ArchModelFactory = std::function<std::unique_ptr<ArchModel>(const ArchConfig&)>;
void register_arch_model(const std::string& kind_fidelity, ArchModelFactory f);
std::vector<std::string> arch_model_names();
// The model the config names (model.kind, model.fidelity). Throws InputError if none is registered.
std::unique_ptr<ArchModel> make_arch_model(const ArchConfig& cfg);

}  // namespace tessera
