// Components shared by the architecture models (internal to arch/): caches, compressors, hidden-surface
// removers, tile sizers, and the observer plumbing that collects a pass's events. Each component kind
// has one small interface; the implementation is picked by name from the config.
#pragma once
#include <algorithm>
#include <array>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "analysis/sampling.h"
#include "fast_inputs.h"
#include "sim/crc32c.h"
#include "fragments.h"
#include "model.h"
#include "tiling.h"

namespace tessera::arch {

// ---- caches ----

// Set-associative LRU cache of line addresses (tags only: the data lives in the functional textures).
class SetAssocCache {
 public:
  // How a line picks its set. Low17: (line ^ line >> 17) masked to the sets, the first-level caches' and
  // most L2 replays' index (contiguous streams fill the sets evenly under it). Fibonacci: the top
  // log2(sets) bits of line x 2^64 / golden ratio (Knuth, TAOCP vol. 3, 6.4, multiplicative hashing),
  // for the texture L2: linear texture rows are power-of-two line strides apart (a 2048-texel RGBA8 row
  // is 128 lines), which Low17 maps to sets / stride distinct sets per column, where a hashed L2 index
  // spreads them as the fast rule's binomial set-conflict term assumes.
  enum class SetIndex { Low17, Fibonacci };
  SetAssocCache(uint64_t bytes, uint32_t line_bytes, uint32_t ways, SetIndex index = SetIndex::Low17);
  bool access_line(uint64_t line);  // true on a hit; a miss allocates the line (LRU victim)
  void reset();
  uint32_t line_bytes() const { return line_bytes_; }
  uint64_t set_of(uint64_t line) const;

 private:
  uint32_t line_bytes_, ways_;
  SetIndex index_ = SetIndex::Low17;
  int set_bits_ = 0;
  uint64_t sets_;
  uint64_t clock_ = 0;
  std::vector<uint64_t> tags_;   // sets x ways; ~0 = empty
  std::vector<uint64_t> stamp_;  // last use, for LRU
};

// Write-back, write-allocate set-associative LRU cache with a dirty bit per line (ROP caches and the
// L2 share of a render target in the detailed fidelity).
class WriteBackCache {
 public:
  WriteBackCache(uint64_t bytes, uint32_t line_bytes, uint32_t ways);
  struct Access {
    bool hit = false;
    bool evicted_dirty = false;  // the LRU victim was dirty: `victim` must be written to the next level
    uint64_t victim = 0;
  };
  Access access(uint64_t line, bool write);
  // The dirty lines still held (written back when the pass ends), in set/way order; marks them clean.
  std::vector<uint64_t> take_dirty();
  uint32_t line_bytes() const { return line_bytes_; }
  uint64_t lines() const { return sets_ * ways_; }

 private:
  uint32_t line_bytes_, ways_;
  uint64_t sets_;
  uint64_t clock_ = 0;
  std::vector<uint64_t> tags_, stamp_;
  std::vector<uint8_t> dirty_;
};

// Texel accesses of one cache domain (a cost tile's block, replayed after the pass) or of one compute
// workgroup chunk: a cold texture cache each, so what it records depends only on its own accesses
// (deterministic for any thread count). `miss_addresses` are resolved against L2 at the end of the pass.
class TileTexture : public TexelSink, public TextureMisses {
 public:
  // Back to a cold cache for the next pass (the tile's buffers keep their capacity).
  virtual void reset() {
    stats = {};
    bytes_read = 0;
    miss_addresses.clear();
    buffer_lines.clear();
    buffer_addressed_bytes = 0;
    buffer_writes.clear();
  }
  // Compute chunks (wants_buffer_reads): the lines (address >> buffer_line_shift)
  // the chunk's buffer reads touch, in read order; a line equal to the previous one is left out (an LRU
  // hit that changes nothing).
  int buffer_line_shift = 6;
  std::vector<uint64_t> buffer_lines;
  uint64_t buffer_addressed_bytes = 0;
  void on_buffer_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes) override {
    buffer_addressed_bytes += uint64_t(count) * bytes;
    for (uint32_t k = 0; k < count; ++k)
      for (uint64_t l = addresses[k] >> buffer_line_shift; l <= (addresses[k] + bytes - 1) >> buffer_line_shift; ++l)
        if (buffer_lines.empty() || buffer_lines.back() != l) buffer_lines.push_back(l);
  }
  // The chunk's buffer writes (both fidelities, wants_buffer_writes), at the same line size.
  BufferWriteLines buffer_writes;
  void on_buffer_writes(const uint64_t* addresses, uint32_t count, uint32_t bytes) override {
    buffer_writes.add(addresses, count, bytes);
  }
};

// Detailed fidelity: every texel through a cold set-associative LRU texture cache per tile.
class TileTextureCache final : public TileTexture {
 public:
  TileTextureCache(uint64_t bytes, uint32_t line_bytes, uint32_t ways) : cache_(bytes, line_bytes, ways) {}
  void on_texels(const uint64_t* addresses, uint32_t count, uint32_t texel_bytes) override;
  void reset() override {
    TileTexture::reset();
    cache_.reset();
    last_line_ = ~0ull;
  }

 private:
  SetAssocCache cache_;
  uint64_t last_line_ = ~0ull;
};

// Fast fidelity: the texture cache's own sets and ways (cache.texture_ways) as a move-to-front list per
// set, no LRU clock: the same hits as TileTextureCache's LRU at about a direct-mapped filter's cost (a
// direct-mapped filter sent 15-20% more lines to L2 than the 4-way cache on DamagedHelmet).
class TileTextureFootprint final : public TileTexture {
 public:
  TileTextureFootprint(uint64_t bytes, uint32_t line_bytes, uint32_t ways = 1);
  void on_texels(const uint64_t* addresses, uint32_t count, uint32_t texel_bytes) override;
  // As on_texels(lines << line shift, count, 0), from line numbers (a quad stream's own lines): no
  // addresses made and shifted back, no virtual call.
  template <class Line>
  void on_lines(const Line* lines, uint32_t count) {
    walk(count, [lines](uint32_t i) { return uint64_t(lines[i]); });
  }
  void reset() override {
    if (stats.accesses) std::fill(slots_.begin(), slots_.end(), ~0ull);  // untouched: already clean
    TileTexture::reset();
    last_line_ = ~0ull;
  }

 private:
  template <class LineAt>
  void walk(uint32_t count, LineAt line_at) {
    if (slots_.empty()) slots_.assign((mask_ + 1) * ways_, ~0ull);
    stats.accesses += count;
    uint32_t misses = 0;
    for (uint32_t i = 0; i < count; ++i) {
      const uint64_t line = line_at(i);
      if (line == last_line_) continue;
      last_line_ = line;
      // The set as SetAssocCache hashes it; a hit moves the line to the front, a miss drops the last way.
      uint64_t* set = &slots_[((line ^ (line >> 17)) & mask_) * ways_];
      if (set[0] == line) continue;
      uint32_t w = 1;
      while (w < ways_ && set[w] != line) ++w;
      const bool hit = w < ways_;
      for (uint32_t k = hit ? w : ways_ - 1; k > 0; --k) set[k] = set[k - 1];
      set[0] = line;
      if (hit) continue;
      ++misses;
      miss_addresses.push_back(line << shift_);
    }
    stats.hits += count - misses;
  }
  int shift_;
  uint32_t ways_;
  uint64_t mask_;
  uint64_t last_line_ = ~0ull;
  // Per set its ways, most recent first; made on the first texel (a chunk costed from recorded fast
  // inputs sees none, and a fill of ~0 per chunk was a page-fault cost of the re-cost).
  std::vector<uint64_t> slots_;
};

// ---- compression ----

struct CompressedSize {
  uint64_t payload_bytes = 0;
  uint64_t metadata_bytes = 0;
};

// Framebuffer compression estimated from the texels actually stored (constant blocks compress best).
class Compressor {
 public:
  virtual ~Compressor() = default;
  virtual std::string name() const = 0;
  // Block size for a format of `bytes_per_px` (UBWC blocks depend on it).
  virtual void block_px(uint32_t bytes_per_px, uint32_t& w, uint32_t& h) const = 0;
  // Whether the compressor applies (AFBC: not for MSAA).
  virtual bool applies(uint32_t samples) const { return samples == 1; }
  // Size of one block whose rows start at `rows[y]` (w texels each, `bytes_per_px` each).
  virtual CompressedSize block(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bytes_per_px) const = 0;
};
std::unique_ptr<Compressor> make_compressor(const std::string& name);  // "none" -> nullptr

// Bits needed per byte lane of a block: for each byte position of a texel, ceil(log2(max - min + 1)) over
// the block. A constant block needs 0. The common estimator of AFBC/UBWC/DCC sizes (docs/arch-models.md).
uint64_t block_payload_bits(const uint8_t* const* rows, uint32_t w, uint32_t h, uint32_t bytes_per_px);

// Size of a whole surface (level 0, layer 0) through `c`; blocks inside `skip` (TE) are not written.
struct SurfaceWrite {
  uint64_t payload_bytes = 0, metadata_bytes = 0;
  uint64_t raw_bytes = 0;  // the written blocks uncompressed
  uint64_t te_blocks = 0, te_skipped = 0;
};
// `te_crcs`: when not null, transaction elimination on blocks of te_block_px: compared with and replaced
// by this write's CRCs.
// `touched`, when not null: only blocks with a rasterized pixel in it are written (IMR write-backs).
// `level`, `layer`: the view the pass rendered to.
SurfaceWrite surface_write(const Texture& t, uint32_t width, uint32_t height, const Compressor* c,
                           std::vector<uint32_t>* te_crcs, uint32_t te_block_px, const PixelCounts* touched = nullptr,
                           uint32_t level = 0, uint32_t layer = 0);
// Transaction elimination's block signature: CRC-32C (sim/crc32c.h, shared with the .tsev checksums).
using tessera::crc32c;
using tessera::crc32c_table;

// ---- tile sizing ----

struct PassAttachment {
  const AttachmentDesc* desc = nullptr;
  Format format = Format::RGBA8;
  uint32_t samples = 1;
  uint32_t bytes_per_sample = 4;
  bool depth = false;
  bool used = false;  // referenced by a subpass (as colour, depth or input)
  uint64_t bytes_per_px() const { return uint64_t(bytes_per_sample) * samples; }
};

struct TilePlan {
  uint32_t tile_w = 0, tile_h = 0;
  uint64_t tiles = 0;
  uint32_t tiles_x = 0, tiles_y = 0;
  uint64_t capacity_bytes = 0;   // tile buffer or usable GMEM
  uint32_t spilled = 0;          // attachments that do not fit on chip
  bool binning = true;           // a binning pass runs (turnip: more than 2 tiles)
  bool sysmem = false;           // render direct to memory instead (turnip autotune)
  uint32_t pipe_w = 0, pipe_h = 0; // bins per visibility-stream pipe (turnip; 0: the sizer has no pipes)
};

class TileSizer {
 public:
  virtual ~TileSizer() = default;
  virtual std::string name() const = 0;
  virtual TilePlan plan(const std::vector<PassAttachment>& atts, uint32_t width, uint32_t height,
                        uint32_t draws) const = 0;
  // Whether some plan can be sysmem (then a pass's per-attachment fragments are recorded: targets/v1).
  virtual bool may_render_direct() const { return false; }
};
std::unique_ptr<TileSizer> make_tile_sizer(const ArchConfig& cfg);

// ---- reuse estimates ----

// Bytes of `refs` references (`distinct` of them different) that miss a cache of `capacity` bytes: each
// distinct one once, the re-references with probability 1 - capacity / footprint (uniform reuse: an LRU
// cache holds that share of a footprint larger than itself), 0 while the footprint fits.
double footprint_misses(double refs, double distinct, double footprint_bytes, double capacity_bytes);
// The bytes an LRU of `capacity_bytes` holds when its sets are rounded down to a power of two, as
// SetAssocCache (and so the detailed fidelity's caches of an L2 share) builds it; 0 for no capacity.
double lru_held_bytes(double capacity_bytes, uint32_t line_bytes, uint32_t ways);
// Bytes missed by a stream of `distinct` bytes of first references plus the re-references whose reuse
// distances (lines referenced since the line's last use, sorted ascending) are `reuse_lines`, in an
// LRU of `capacity_bytes` (SetAssocCache's sets x `ways`): each re-reference misses with
// set_conflict_miss_probability of its distance; all of them without capacity.
double reuse_misses(double distinct, const std::vector<uint32_t>& reuse_lines, double capacity_bytes, uint32_t line_bytes, uint32_t ways);
// Bytes of `read_bytes` reads of data already in the cache (written or read just before, e.g. binned
// data read back in the fragment phase) that miss: none while the footprint fits, else the share
// 1 - capacity / footprint of the reads (uniform reuse, as above).
double resident_misses(double read_bytes, double footprint_bytes, double capacity_bytes);
// LRU stack distances of a stream of lines: per access, the distinct other lines accessed since the
// previous access of its line; kColdDistance for a line's first access.
constexpr uint32_t kColdDistance = ~0u;
// Counted on all cores in blocks of `block_accesses` (0: a size chosen from the stream's; the result is the
// same for any block size and thread count).
std::vector<uint32_t> stack_distances(const std::vector<uint64_t>& lines, size_t block_accesses = 0);
// The same into out[0, lines.size()) (every entry written, on all cores).
void stack_distances(std::span<const uint64_t> lines, uint32_t* out, size_t block_accesses = 0);
// The probability that a re-reference at stack distance d misses a set-associative LRU of `sets` x
// `ways` whose lines fall in sets uniformly at random: at least `ways` of the d lines in between share
// its set, P(Binomial(d, 1 / sets) >= ways) (Smith, "Cache memories", ACM Comput. Surv. 14(3), 1982,
// uses the same independence; one set is the fully associative LRU: d >= ways).
// `run_lines` > 1: the d lines come in runs of that many consecutive lines (the texture L2's
// multiplicative set hash puts a run of up to `sets` consecutive lines in distinct sets, evenly spread:
// the three-distance theorem, Knuth TAOCP vol. 3, 6.4), so the runs, not the lines, land independently:
// floor(d / r) runs of r = min(run_lines, sets) lines, each in the set with probability r / sets, and the
// remaining d - floor(d / r) r lines as one more run. r = 1 is the binomial above.
double set_conflict_miss_probability(uint64_t d, uint64_t sets, uint32_t ways, double run_lines = 1.0);
// The probability that a render-target ROP line touched again after `d_lines` other lines of the target
// (its LRU stack distance) misses both a ROP cache of `rop_bytes` and an L2 share of `l2_bytes`, each
// built as SetAssocCache builds it (sets rounded down to a power of two): the product of the two caches'
// set_conflict_miss_probability, the swept lines in runs of `run_lines` consecutive lines. The L2 sees
// the same distance: the lines the ROP evicts in between are written to it, and a line the ROP missed
// is read from it. A cache of no capacity always misses.
double pair_miss_probability(uint64_t d_lines, uint64_t rop_bytes, uint32_t rop_line, uint32_t rop_ways, uint64_t l2_bytes,
                             uint32_t l2_line, uint32_t l2_ways, double run_lines = 1.0);
// The runs of consecutive lines in `lines` (sorted, distinct): their length-weighted mean, the sum of
// the runs' squared lengths over the lines (1 for none), which is the run a line drawn from them lies
// in: a footprint of whole targets is long runs, one of texels scattered over a texture short ones.
struct LineRuns {
  uint64_t lines = 0, squares = 0;  // distinct lines; sum over maximal runs of length^2
  double mean() const { return lines ? double(squares) / double(lines) : 1.0; }
};
LineRuns line_runs(std::span<const uint64_t> sorted_distinct_lines);
// The fast texture L2's accesses of a pass as a table: per texture an access's line lies in and per
// stack distance, how many accesses (l2-table/v1 in the fast inputs). Rows by texture (kNoResource, an
// address in no texture, first; then by id) and within a texture by distance (kColdDistance, a line's
// first access, first; then ascending). The fast L2's miss bytes depend on the accesses only through
// it, so a run and a re-cost that reads it from the file sum the same rows in the same order.
struct L2Row {
  ResourceId texture = kNoResource;
  uint32_t distance = kColdDistance;
  uint64_t count = 0;
};
// A live texture's addresses [begin, end).
struct TextureRange {
  uint64_t begin = 0, end = 0;
  ResourceId id = kNoResource;
};
// The rows of the units' miss addresses (units in order, null ones send nothing) at their stack
// distances `dist` (one per address, in the same order); `textures` sorted by begin, not overlapping.
std::vector<L2Row> make_l2_table(const std::vector<const TextureMisses*>& units, const std::vector<uint32_t>& dist,
                                 const std::vector<TextureRange>& textures);
// The table's misses in an L2 of `sets` x `ways` with lines of `line_bytes`: a row of distance d misses
// count x set_conflict_miss_probability(d) times (a cold row count times), summed row by row. Each miss
// moves line_bytes, or, for a texture `stored` gives a ratio for (a surface stored compressed), its
// payload and metadata per raw byte.
struct L2TableMisses {
  double misses = 0, payload_bytes = 0, metadata_bytes = 0;
};
L2TableMisses l2_table_misses(const std::vector<L2Row>& rows, uint64_t sets, uint32_t ways, double line_bytes,
                              const std::function<const std::pair<double, double>*(ResourceId)>& stored, double run_lines = 1.0);
// One L2 shared by every client of a pass (texture misses, render targets in DRAM, tile loads and stores,
// binned data, shader buffers, vertex and index fetch, stores). Client i brings a footprint of F_i bytes
// and accesses A_i bytes through L2 (each of its lines n_i = A_i / F_i times, spread over the pass). LRU
// by Che's approximation (Che, Tung, Wang, IEEE JSAC 20(7), 2002): a line stays while fewer than T bytes
// of accesses (the characteristic time) have passed since its last use, so a line of client i is
// resident with probability 1 - exp(-n_i T / A), A = sum A_i, and T solves sum F_i (1 - exp(-n_i T / A))
// = C. Client i then holds H_i = F_i (1 - exp(-n_i T / A)): a hot small buffer keeps its lines, a stream
// read once holds few. Clients of equal n share C in proportion to F. While sum F_i <= C nothing is
// evicted and a client may count on C - the others' footprints.
class SharedL2 {
 public:
  size_t add(double footprint_bytes, double accessed_bytes);  // the client's index
  void solve(double capacity_bytes);
  double capacity_of(size_t client) const;  // the bytes of L2 the client can count on
  bool fits() const { return fits_; }
  void clear() { clients_.clear(); }

 private:
  struct Client {
    double footprint = 0, accessed = 0;
  };
  std::vector<Client> clients_;
  double capacity_ = 0, total_footprint_ = 0, total_accessed_ = 0, t_ = 0;
  bool fits_ = true;
};

// ---- the observer plumbing both models share ----

// A compute pass's workgroup chunk: its texture cache.
struct RasterTileState {
  std::unique_ptr<TileTexture> texture;      // created on first texel_sink
};

// The tiles of a tiles_x x tiles_y grid (index y x tiles_x + x) in the order `order` (tile.order) walks
// them: "raster" row-major; "morton" by interleaved bits of x (even) and y (odd); "hilbert" by the
// distance along the Hilbert curve of the smallest power-of-two square holding the grid, starting at
// (0, 0) towards (0, 1). Tiles outside the grid are skipped.
std::vector<uint32_t> tile_walk(uint32_t tiles_x, uint32_t tiles_y, const std::string& order);

// An exact open-addressing map line -> 32-bit value for the lines whose hash falls in one part (parts
// run in parallel; each line's state lives in one part only, so results do not depend on how many
// parts there are). Grown while more than half full; cleared, not freed, between passes.
struct LinePart {
  std::vector<uint64_t> keys;
  std::vector<uint32_t> values;
  uint64_t size = 0;
};

// Collects a pass's events; subclasses turn them into a PassCost in cost_pass().
class ObservingModel : public ArchModel {
 public:
  explicit ObservingModel(const ArchConfig& cfg);
  void begin_pass(const RenderPassDesc& d) override;
  void on_primitives(const uint32_t* draw, const uint32_t* primitive, const int16_t* bounds_px, size_t count) override;
  TexelSink* texel_sink(uint32_t tile_index) override;
  void on_tile(uint32_t tile_index, const ScreenTile& tile, uint32_t primitives, const Counters& c) override;
  void end_pass(const PassRecord& r) override;
  void share_buffer_lines(BufferLineShare* share) override { buffer_share_ = share; }

 protected:
  struct Subpass {
    std::vector<int16_t> bounds;   // x0,y0,x1,y1 per primitive (inclusive)
    std::vector<uint32_t> draws;   // draw index of each primitive
    std::vector<uint32_t> primitives;  // detailed fidelity: each primitive's index within its draw
    uint32_t index = 0;            // the render pass's subpass these primitives belong to
  };
  // Detailed fidelity: every on_primitives call of this pass carried the primitives' indices.
  bool primitives_known_ = true;
  virtual void cost_pass(const PassRecord& r, PassCost& cost) = 0;

  // The grid this render pass is costed on (called at begin_pass): IMR work blocks; tilers override it
  // with their tile plan.
  virtual CostGrid cost_grid(const RenderPassDesc& d) const;

  // Helpers for cost_pass.
  std::vector<PassAttachment> pass_attachments(const PassRecord& r) const;
  // The same from the pass description and the device's textures (what begin_pass knows).
  std::vector<PassAttachment> desc_attachments(const RenderPassDesc& d) const;
  // Fragment counts per cost tile with this config's hidden-surface removal applied, and each cache
  // domain's texture misses (kept for cost_textures).
  std::vector<FragTile> fragment_tiles(const PassRecord& r);
  // Texture-cache misses resolved against `l2_bytes` of L2: detailed = replayed through a set-associative
  // LRU L2 in domain (compute: chunk) order; fast = distinct lines of the pass plus re-fetches estimated
  // by reuse distance at domain granularity. DRAM texture bytes and cache stats into `cost`.
  void cost_textures(PassCost& cost, uint64_t l2_bytes);
  // The shared L2 of this pass: its clients, added and solved by cost_pass before the first client is
  // charged, and the capacity a client gets (npos: not a client, all of L2).
  static constexpr size_t kNoClient = ~size_t(0);
  SharedL2 l2_;
  size_t l2_tex_ = kNoClient, l2_buf_ = kNoClient;
  std::vector<size_t> l2_targets_;  // per attachment (IMR/sysmem)
  uint64_t l2_share(size_t client) const;
  // Distinct L2 lines the texture caches of this pass sent on, in bytes (the textures' L2 footprint);
  // `sent_bytes`: all the lines they sent, in bytes (what they access in L2).
  double texture_footprint_bytes(double* sent_bytes = nullptr);
  // Index and vertex fetch of the pass's draws (DrawCost::fetch_lines): access by access through L2 in
  // the detailed fidelity, by the footprint rule on the same lines in the fast one. `known` when every draw has its stream (else the rule of cost_geometry_direct); distinct and
  // accessed bytes per kind at L2-line granularity, for the L2 shares. Public for the fast-inputs codec.
 public:
  struct GeometryFetch {
    bool known = false;
    double index_distinct = 0, index_accessed = 0, vertex_distinct = 0, vertex_accessed = 0;
    // Per draw's distinct lines, summed over draws and instances: the fast rule's references (a
    // draw's re-fetches of its own recent lines, post-transform cache misses, hit; another draw or
    // instance of the same mesh comes back after the whole draw).
    double index_draw_distinct = 0, vertex_draw_distinct = 0;
    // Fast fidelity: per kind, for each reference of a line another draw fetched before, the lines
    // of that kind referenced in between (per-draw distinct lines of the draws between, an upper bound
    // of the LRU stack distance), sorted; an instance's re-fetch of its draw's lines is one reference
    // at the draw's own distinct lines. charge_geometry_fetch misses those beyond the kind's L2 share.
    std::vector<uint32_t> index_reuse_lines, vertex_reuse_lines;
  };
 protected:
  GeometryFetch geometry_fetch() const;
  GeometryFetch fetch_;  // this pass's (end_pass)
  // Fast re-cost: the pass's recorded geometry/v1 (fetch_ and each draw's vertex figures), or null; with
  // it, on_draw walks no index stream (ArchModel::fetch_from_inputs_).
  const FastInputs::Blob* geometry_blob_ = nullptr;
  std::string geometry_key_;
  // The stream `repeats` times (tilers without a binning pass fetch it per tile) through LRUs of the
  // given bytes; the bytes of the lines that missed.
  struct FetchMisses {
    uint64_t index = 0, vertex = 0;
  };
  // `then`, when given: lines (kVertexLine tags as DrawCost::fetch_lines) sent after the stream through
  // the same LRUs (a tiler's fragment-phase re-fetch), their misses into `then_misses`.
  FetchMisses replay_fetch(double repeats, uint64_t index_capacity, uint64_t vertex_capacity,
                           const std::vector<uint64_t>* then = nullptr, FetchMisses* then_misses = nullptr) const;
  // With fetch_.known: index and vertex data as two clients of l2_ (before solve; returns 1), and after
  // the solve their misses charged as Index/Vertex reads (returns the bytes). Without: 0, nothing done.
  size_t l2_index_ = kNoClient, l2_vertex_ = kNoClient;
  uint64_t add_geometry_l2(double repeats);
  // Detailed fidelity with `refetch` (see replay_fetch's `then`): its misses into `refetch_misses`, not charged.
  uint64_t charge_geometry_fetch(PassCost& cost, double repeats, const std::vector<uint64_t>* refetch = nullptr,
                                 FetchMisses* refetch_misses = nullptr) const;
  // Shader buffer reads after the first-level cache: bytes sent to L2 and their distinct footprint.
  // `frag`, when given, says which cost tile read what (the first-level cache's reuse domain).
  struct BufferDemand {
    double l2_reads = 0, distinct = 0;
    // Detailed fidelity, a render pass whose every buffer read came with an address: the first level's
    // misses (texture-line numbers) in cost-tile order, for an LRU of the buffers' L2 share.
    bool replayed = false;
    std::vector<uint64_t> l1_miss_lines;
    // Fast fidelity, the same passes: l2_reads and distinct come from the per-tile lines (add_buffer_lines),
    // or a compute pass's per-chunk lines (compute_buffer_lines), whose own re-reference distances and
    // conflict misses are then here (own_reuse; a render pass's are buffer_reuse_lines_ and
    // buffer_conflict_misses_).
    bool by_lines = false, own_reuse = false;
    std::vector<uint32_t> reuse_lines;
    std::vector<std::pair<uint32_t, uint64_t>> conflict_misses;
    // The uniform-block fetches of the pass's draws (L2-line numbers, draw order), their blocks and
    // distinct bytes (uniform_lines); the detailed fidelity replays them, the fast one takes their stack
    // distances (cost_buffers).
    std::vector<uint64_t> uniform_lines;
    uint64_t uniform_blocks = 0;
    double uniform_distinct = 0;
    // Shader buffer writes. When every written byte came with an address (writes_by_lines): the written
    // lines (texture-line numbers, a line equal to the previous one left out) in unit order (raster tiles
    // or compute chunks; detailed fidelity only, it replays them), the distinct written bytes in whole L2
    // lines, and the bytes written; they are then part of the buffers' client. Otherwise the per-byte
    // rule: `unaddressed_written` bytes, a client of their own, each written back once.
    bool writes_by_lines = false;
    std::vector<uint64_t> write_lines;
    double write_distinct = 0, write_accessed = 0, unaddressed_written = 0;
    // The buffers' L2 client: distinct bytes and bytes sent to L2, uniform fetches (and addressed writes) included.
    double l2_footprint() const { return distinct + uniform_distinct + write_distinct; }
    double l2_accessed() const { return l2_reads + double(uniform_lines.size()) * line_bytes + write_accessed; }
    double line_bytes = 0;
  };
  // The pass's buffer writes into `out` (the sinks' written lines, or the recorded fast inputs).
  void buffer_write_demand(const PassRecord& r, BufferDemand& out) const;
  BufferDemand buffer_demand(const PassRecord& r, const std::vector<FragTile>* frag = nullptr) const;
  void uniform_lines(BufferDemand& out) const;
  void replay_buffer_l1(size_t units, const std::function<const std::vector<uint64_t>*(size_t)>& lines_of,
                        BufferDemand& out) const;
  // Shader buffer traffic (buffer_bytes_read/written) through the shared L2 into the `buffer` category.
  void cost_buffers(const PassRecord& r, PassCost& cost, const BufferDemand& d) const;
  // IMR/sysmem render passes: every client into l2_ and solved; returns the buffers' demand. After
  // geometry, before the other clients are charged.
  BufferDemand begin_direct_l2(const PassRecord& r, const std::vector<FragTile>& frag, PassCost& cost);
  // Each attachment of an IMR/sysmem pass: the distinct bytes it touches in DRAM and the bytes of its
  // touches (0 for unused ones).
  struct TargetDemand {
    double footprint = 0, accessed = 0;
  };
  std::vector<TargetDemand> direct_target_demand(const PassRecord& r, const std::vector<FragTile>& frag) const;
  // Mean shader cost per invocation over this pass's draws (weighted by rasterized primitives).
  ShaderCost mean_fs_cost() const;
  ShaderCost mean_vs_cost() const;
  double mean_vertex_input_bytes() const;
  // Vertex shader invocations of the pass through geometry.vertex_cache_entries (the functional
  // 32-entry count when a draw's index stream was not seen).
  double vertices_shaded(const PassRecord& r) const;
  double mean_varying_floats() const;
  // Cycles of the fragment work of a pass. Per cost tile: each unit's cycles at one core's rates (warps
  // of core.warp_lanes lanes, texels, raster, depth/stencil, blending, `setup_per_tile[t]` primitive
  // set-ups), the slowest unit plus `overhead_per_tile`; then the tiles are scheduled on the cores in
  // order, each to the core that frees first (grid_.tiles_in_sequence: one after another, each spread
  // over all cores). Returns the makespan; units' busy cycles (GPU-wide) and the schedule into `cost`.
  double fragment_cycles(const PassRecord& r, const std::vector<FragTile>& frag, PassCost& cost,
                         const std::vector<uint32_t>* setup_per_tile = nullptr, double overhead_per_tile = 0.0) const;
  // Occupancy: warps resident per core (warp slots and register file), the warps a render pass's cost
  // tiles issue, and the latency roof of the pass's shader requests (cost.latency, filled by
  // cost_textures and cost_buffers) with `warps_issued` more warps, into cost.latency and the
  // "memory_latency" unit.
  double resident_warps_per_core() const;
  double fragment_warps(const std::vector<FragTile>& frag) const;
  // `loads`: the pass's per-lane loads (bilinear samples + buffer bytes / 16).
  double exposed_latency_cycles(PassCost& cost, double warps_issued, double loads) const;
  static double fragment_loads(const std::vector<FragTile>& frag);
  // Cycles to move `bytes` at the achievable DRAM bandwidth (dram.bandwidth_gbps x dram.efficiency).
  double dram_cycles(uint64_t bytes) const;
  // cost.cycles = the composed cycles (overlap already applied by the caller) + pipeline fill/drain;
  // the dram unit's busy cycles, utilisations and the bottleneck.
  void finish_timing(PassCost& cost, double composed_cycles) const;
  // Shared by IMR and by TBR passes rendered direct to memory (model_imr.cpp).
  // Index and vertex fetch; returns the geometry front end's cycles (setup and vertex shading).
  double cost_geometry_direct(const PassRecord& r, PassCost& cost, double repeat = 1.0) const;
  // Attachments in DRAM through ROP caches and L2; on-chip (ROP cache) bytes into onchip_r/w.
  void cost_direct_attachments(const PassRecord& r, const std::vector<FragTile>& frag, PassCost& cost,
                               uint64_t& onchip_r, uint64_t& onchip_w);
  // Detailed fidelity: one render target's pixel-line accesses through its ROP cache and L2 share.
  struct TargetTraffic {
    double write_bytes = 0, read_bytes = 0;
    CacheStats rop, l2;
    // With draw units: each unit's part (a write-back goes to the unit whose touch last dirtied the
    // line, a refill to the touching one) and the part of touches no primitive accounts for.
    std::vector<double> unit_write, unit_read;
    double rest_write = 0, rest_read = 0;
  };
  // Draw sampling: the units (one per draw of each flush, `first[e]` the first of flush e) and which
  // of them are sampled; simulate_target touches only for sampled units' primitives.
  struct DrawUnits {
    std::vector<uint32_t> first;
    sampling::Plan plan;
  };
  DrawUnits draw_units_;
  bool plan_draw_sample();  // false: draw sampling is off for this pass
  // `px`: the per-pixel planes of the fragments that touch it; `epochs`, when not null: only the primitives
  // of the marked flushes (subpasses_ entries) touch it.
  TargetTraffic simulate_target(const PassAttachment& a, const std::vector<FragTile>& frag, const PixelCounts& px,
                                const std::vector<uint8_t>* epochs, bool cleared_fast, uint64_t rop_bytes,
                                uint64_t l2_bytes, const DrawUnits* units = nullptr) const;
  // A render pass with several subpasses (IMR/sysmem): per attachment, the fragments of the subpasses
  // that write it (as colour or depth/stencil) and which flushes those are; empty for other passes, where
  // every fragment of the pass touches every attachment. Built by begin_direct_l2.
  struct TargetFragments {
    SubsetFragments frag;
    std::vector<uint8_t> epochs;
    // Fast fidelity: per cost tile, [depth][shape] of FragTile::touched_blocks, the blocks a later subpass
    // touches again after an earlier one did (the subpasses' blocks summed, less the blocks of all of them
    // together); empty when one subpass writes the attachment.
    std::vector<std::array<std::array<uint64_t, FragTile::kBlockShapes>, 2>> crossing_blocks;
  };
  std::vector<TargetFragments> target_frag_;
  // Once per pass (a recording fast model in fragment_tiles, for every model alike, so the recorded
  // targets/v1 blob does not depend on whether the pass renders direct; else in begin_direct_l2); a fast
  // re-cost decodes them from targets_blob_, which begin_pass requires of a pass with several subpasses.
  void subpass_target_fragments(const PassRecord& r);
  // Whether a pass may be rendered direct (IMR; a tiler whose sizer can choose sysmem): only such a model
  // records and asks for targets/v1 (a tiler that never renders direct would carry it for nothing).
  virtual bool may_render_direct() const { return true; }
  bool targets_done_ = false;
  const FastInputs::Blob* targets_blob_ = nullptr;
  // Fast fidelity, IMR render targets, per cost tile: the expected share of the re-touches that miss
  // both the ROP cache and the L2 share. Every primitive over a block after the first makes a pair with
  // the one before it (the replay gives a block's touches to its first primitives, in submission order);
  // a pair at distance d (bounds' blocks swept from the earlier one's start to the later one's) misses
  // with pair_miss_probability(d). A tile's re-touches (`retouch_px`: touches less covered pixels) take
  // the pairs level by level (every block's first pair, then every second pair, ...), as a block's
  // touches come from its first primitives. From the bounds of the flushes marked in `epochs` (all when null).
  std::vector<double> far_primitive_pairs(const std::vector<uint8_t>* epochs, const PassAttachment& a, uint64_t rop_bytes,
                                          uint64_t l2_bytes, const std::vector<uint64_t>& retouch_px) const;
  void cost_compute(const PassRecord& r, PassCost& cost);
  // Kills, modelled shading and on-chip fragment bytes from the fragment tiles.
  void sum_kills(const std::vector<FragTile>& frag, PassCost& cost) const;
  void add_energy(PassCost& cost, uint64_t onchip_read_bytes, uint64_t onchip_write_bytes) const;
  // Texel bytes delivered to shaders in this pass (on-chip energy).
  uint64_t texel_bytes_read() const;

  // Surfaces as they were last stored compressed by a pass (payload and metadata per raw byte), kept
  // across passes and frames: a later LOAD, reload or texture read of that surface moves those bytes.
  struct StoredSurface {
    double payload_per_raw = 1.0, metadata_per_raw = 0.0;
  };
  std::map<ResourceId, StoredSurface> stored_surfaces_;
  void record_store(ResourceId texture, const SurfaceWrite& w, bool compressed);
  // IMR and sysmem passes: an attachment written compressed over its touched blocks (`w`) of a
  // surface of `surface_raw_bytes`.
  void record_direct_store(const PassAttachment& a, const SurfaceWrite& w, uint64_t surface_raw_bytes);
  // Bytes a read of `raw` bytes of `texture` moves: its stored payload and metadata.
  StoredSurface stored_ratio(ResourceId texture) const;

  RenderPassDesc desc_;
  uint32_t width_ = 0, height_ = 0;
  std::vector<Subpass> subpasses_;
  std::mutex tiles_mutex_;
  // Compute passes: one texture cache per workgroup chunk (kept across passes, buffers reused, reset).
  std::vector<std::unique_ptr<RasterTileState>> raster_tiles_;
  void reset_raster_tiles();
  // Render passes: the quads of each raster tile, and the grid they are costed on.
  bool compute_pass_ = false;
  CostGrid grid_;
  std::vector<std::unique_ptr<QuadStreamSink>> quad_sinks_;
  std::vector<uint8_t> quad_sink_used_;
  // Render passes: the vertex stage's buffer reads and writes with their addresses (Device::draw at
  // kVertexSinkIndex, sim/vertex_stage.h), draws in order; both fidelities.
  std::unique_ptr<TileTexture> vertex_sink_;
  bool vertex_sink_used_ = false;
  // Those reads' bytes, the misses of their lines through a cold first level (the texture cache's
  // geometry) and their distinct lines that no shaded quad of the pass reads; from the sink or, at a
  // fast re-cost, the recorded fast inputs.
  struct VertexReads {
    uint64_t addressed = 0, l1_misses = 0, distinct = 0;
  };
  VertexReads vertex_reads() const;
  BufferLineShare* buffer_share_ = nullptr;  // the run's shared buffer-line lists, if any
  std::vector<TextureMisses> domain_textures_;  // this render pass's cache domains, in order
  std::vector<uint32_t> buffer_reuse_lines_;     // fast, addressed buffer reads (FragmentResult)
  std::vector<std::pair<uint32_t, uint64_t>> buffer_conflict_misses_;
  HsrRule hsr_;
  // The texture caches' L2 accesses of this pass in stream order: for each, the lines the units
  // strictly between it and the last unit that sent the same line sent (0: the same unit; kColdGap: the
  // line's first access). texture_footprint_bytes fills it (the distinct lines are its cold accesses)
  // and the fast L2 estimate of cost_textures compares it with the L2 share; `l2_gap_pass_` says for
  // which pass (frame, pass number, accesses) it is.
  static constexpr uint32_t kColdGap = ~0u;
  std::vector<uint32_t, BigAllocatorNoInit<uint32_t>> l2_gap_;  // every entry written before it is read
  std::vector<LinePart> l2_parts_;  // line -> last unit, one map per part of the lines' hashes
  std::array<uint64_t, 3> l2_gap_pass_{~0ull, ~0ull, ~0ull};
  std::array<uint64_t, 3> l2_parts_pass_{~0ull, ~0ull, ~0ull};  // the pass whose lines l2_parts_ hold
  size_t l2_parts_used_ = 0;                                      // in its first this many parts
  uint64_t l2_gap_distinct_ = 0;
  // Fills l2_gap_ for `units` (null entries send nothing); returns the distinct lines.
  uint64_t texture_l2_gaps(const std::vector<const TextureMisses*>& units, uint32_t l2_line);
  // Fast fidelity: stack_distances of the units' L2 lines, and texture_l2_gaps' distinct lines, taken
  // from or put in the recorded fast inputs (fast_l2_key) when there are some; otherwise computed.
  std::vector<uint32_t> fast_stack_distances(const std::vector<const TextureMisses*>& units, uint32_t l2_line);
  uint64_t fast_l2_distinct(const std::vector<const TextureMisses*>& units, uint64_t refs, uint32_t l2_line);
  // The runs of consecutive lines in the units' L2 footprint (line_runs), taken from or put in the
  // recorded fast inputs (l2-runs) when there are some; a recording without them gives none (mean 1, the
  // plain binomial it was costed with).
  LineRuns fast_l2_runs(const std::vector<const TextureMisses*>& units, uint64_t refs, uint32_t l2_line);
  // The plain fast fidelity's L2 table of the units (make_l2_table of the device's live textures),
  // taken from or put in the recorded fast inputs (l2-table/v1) when there are some.
  std::vector<L2Row> fast_l2_table(const std::vector<const TextureMisses*>& units, uint32_t l2_line);
  std::vector<DrawCost> draws_;   // draws of this pass (from on_draw), in submission order
  bool detailed_ = false;         // model.fidelity = "detailed" (or "sampled": detailed outside the sampled caches)
  bool sampled_ = false;          // model.fidelity = "sampled"
  // Sampled fidelity, this render pass: the cost tiles' strata and sample, and the sampled tiles'
  // domains through the detailed texture cache (same order as domain_textures_).
  sampling::Plan tile_plan_;
  std::vector<uint32_t> domain_tiles_;
  std::vector<TextureMisses> detailed_domains_;
  void plan_tile_sample(const PassRecord& r);
  void cost_textures_sampled(PassCost& cost, uint64_t l2_bytes);
  double clock_mhz_;
  // Recorded fast inputs (arch/fast_inputs.h): this pass's ordinal in the run, its key, and in a replay
  // the recorded inputs used instead of the tile streams (null: the streams are replayed).
  uint64_t passes_begun_ = 0;
  uint64_t fast_pass_ = 0;
  std::string fast_key_;
  const FastInputs::Blob* fast_blob_ = nullptr;
  int fast_blob_version_ = 0;  // the key's layout version (render/v4 and compute/v3 defer the miss addresses)
  // A plain fast re-cost reads only how many lines each texture cache of the pass missed: their
  // addresses stay in fast_blob_ (at deferred_.at) until load_deferred_misses decodes them into
  // deferred_units_ (in recorded order) for a model that needs them. deferred_misses_: their number.
  std::vector<TextureMisses*> deferred_units_;
  DeferredMisses deferred_;
  uint64_t deferred_misses_ = 0;
  void load_deferred_misses();
  std::string fast_where() const;
  void fast_compute_inputs();  // compute passes, at end_pass: record or restore the chunks' misses
  // surface_write (compression and transaction elimination from the stored texels) through the fast
  // inputs: a recording model keeps each call's result, in call order, under a key of its whole
  // configuration (the results depend on its TE history, which the same configuration repeats); a
  // replay with that key takes them back and never reads the texels.
  SurfaceWrite write_surface(const Texture& t, uint32_t width, uint32_t height, const Compressor* c,
                             std::vector<uint32_t>* te_crcs, uint32_t te_block_px, const PixelCounts* touched,
                             uint32_t level, uint32_t layer) const;
  std::string surface_key_;
  const FastInputs::Blob* surface_blob_ = nullptr;
  mutable size_t surface_at_ = 0;           // replay: the next recorded call's offset in the blob
  mutable std::vector<uint8_t> surface_rec_;  // record: this pass's calls
  // Largest buffer footprint bound to the pass's draws (from on_draw), bytes; 0 when unknown.
  uint64_t bound_buffer_bytes_ = 0;
};

}  // namespace tessera::arch
