// The encoding of the fast inputs a model records per pass (arch/fast_inputs.h), internal to arch/.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "fast_inputs.h"
#include "fragments.h"
#include "model_parts.h"

namespace tessera::arch {

// Every parameter a fast render pass's fragment result depends on (grid, HSR rule, texture filter,
// the record layout); compute passes: the filter's size and line. `version` is the blob's layout:
// render/v4 and compute/v3 (written since format 5) keep every cache domain's miss count with its other
// figures and all the miss addresses after them, so a re-cost that needs only the counts steps over the
// addresses; render/v3 and compute/v2 (format 3 and 4 files) have each domain's addresses inline.
inline constexpr int kFastRenderVersion = 4, kFastComputeVersion = 3;
std::string fast_render_key(const CostGrid& g, const HsrRule& rule, uint64_t texture_bytes, uint32_t texture_line_bytes,
                            uint32_t texture_ways, int version = kFastRenderVersion);
std::string fast_compute_key(uint64_t texture_bytes, uint32_t texture_line_bytes, uint32_t texture_ways,
                             int version = kFastComputeVersion);

using Blob = FastInputs::Blob;

std::vector<uint8_t> encode_fragments(const FragmentResult& r);
// Throws InputError naming `where` when the blob does not decode or does not fit `tiles` cost tiles.
// Version 4: the domains' addresses are not decoded (their miss_addresses stay empty): `deferred` gets
// where they start and each domain's count, for decode_miss_addresses. Version 3: decoded with the rest.
FragmentResult decode_fragments(Blob blob, size_t tiles, const std::string& where, int version, DeferredMisses& deferred);

// Compute passes: the chunks (by sink index) that read texels, and what their filters sent on.
struct IndexedMisses {
  uint32_t index = 0;
  TextureMisses misses;
  uint64_t deferred = 0;  // compute/v3 decoded: the miss count (misses.miss_addresses stays empty)
};
std::vector<uint8_t> encode_units(const std::vector<IndexedMisses>& units);
// Version 3: addresses deferred as decode_fragments' version 4; version 2: decoded.
std::vector<IndexedMisses> decode_units(Blob blob, const std::string& where, int version, size_t* misses_at = nullptr);
// The deferred miss addresses of a render/v4 or compute/v3 blob into `units` (in recorded order, with
// deferred.counts[k] addresses for units[k]): throws InputError naming `where` unless they are exactly
// that many and fill the blob's rest.
void decode_miss_addresses(Blob blob, const DeferredMisses& deferred, const std::vector<TextureMisses*>& units,
                           const std::string& where);

// The fast texture L2's work on the recorded misses, which depends only on them and the L2 line: each
// access's stack distance (cost_textures) and the pass's distinct lines (texture_footprint_bytes),
// under the pass's fast key with the line size, so a re-cost reads them instead of recomputing them.
// `kind` is "l2-distances" or "l2-distinct".
std::string fast_l2_key(const char* kind, const std::string& fast_key, uint32_t l2_line);
std::vector<uint8_t> encode_distances(const std::vector<uint32_t>& d);
// Throws InputError naming `where` unless the blob holds `accesses` distances, each possible at its place.
std::vector<uint32_t> decode_distances(Blob blob, size_t accesses, const std::string& where);
// The L2 table (make_l2_table): per texture (0 none, else id + 1, ascending) its row count, then per row
// its distance code (0 cold, else distance + 1) as a delta from the row before, and its count.
std::vector<uint8_t> encode_l2_table(const std::vector<L2Row>& rows);
// Throws InputError naming `where` unless the rows are in order, each possible, and count `accesses` in all.
std::vector<L2Row> decode_l2_table(Blob blob, uint64_t accesses, const std::string& where);
std::vector<uint8_t> encode_distinct(uint64_t accesses, uint64_t distinct);
uint64_t decode_distinct(Blob blob, uint64_t accesses, const std::string& where);
// The runs of consecutive lines of the pass's texture L2 footprint (l2-runs/v1): the accesses, the
// distinct lines and the sum of the runs' squared lengths; throws InputError naming `where` unless possible.
std::vector<uint8_t> encode_runs(uint64_t accesses, uint64_t lines, uint64_t squares);
void decode_runs(Blob blob, uint64_t accesses, uint64_t& lines, uint64_t& squares, const std::string& where);

// DVS (geometry.mode = dvs), fast: the pass's distinct vertex input lines the binning fetch read and those
// of them a binned primitive's vertex lies in (dvs-lines/v1, fast_l2_key), the share of the lines the
// fragment phase fetches again; throws InputError naming `where` unless the fetch had `fetched_lines` and
// the survivors are no more.
std::vector<uint8_t> encode_dvs_lines(uint64_t fetched_lines, uint64_t survived_lines);
uint64_t decode_dvs_lines(Blob blob, uint64_t fetched_lines, const std::string& where);
// dvs-lines/v2 (key: dvs_lines_key): the same two counts, then each surviving line's LRU stack distance
// (in vertex lines) at its first re-fetch, ascending, as runs (the distinct values as deltas, each with
// its count). Throws InputError naming `where` unless the counts are as v1's, the runs count the
// survivors, the values ascend and none reaches fetched + survived lines (the longest possible).
std::vector<uint8_t> encode_dvs_distances(uint64_t fetched_lines, const std::vector<uint32_t>& sorted_distances);
uint64_t decode_dvs_distances(Blob blob, uint64_t fetched_lines, std::vector<uint32_t>& sorted_distances, const std::string& where);

// Shader buffer writes of a pass whose every written byte came with an address: under "buffer-writes/v1 of"
// the pass's fast key (which names the texture line the lines are in), the written bytes and the distinct
// written lines, ascending, as deltas. A pass without such writes has no blob (and keeps the per-byte rule).
std::string fast_writes_key(const std::string& fast_key);
std::vector<uint8_t> encode_written_lines(uint64_t addressed_bytes, const std::vector<uint64_t>& distinct_lines);
// Throws InputError naming `where` unless the lines ascend strictly and fill the blob.
std::vector<uint64_t> decode_written_lines(Blob blob, uint64_t& addressed_bytes, const std::string& where);

// Shader buffer reads of a compute pass whose every read byte came with an address (fast fidelity,
// compute_buffer_lines): under "buffer-l1/v1 of" the pass's fast key (which names the first level's
// geometry), the addressed bytes, the first-level misses, the new lines, the re-reference distances
// (ascending, as deltas) and the conflict misses (distance delta, weight). A pass without such reads has
// no blob (and keeps the per-byte rule, as a file recorded before the key does).
std::string fast_buffer_l1_key(const std::string& fast_key);
std::vector<uint8_t> encode_buffer_l1(uint64_t addressed_bytes, const ComputeBufferLines& b);
// Throws InputError naming `where` unless the figures are possible: the misses at least the distinct
// lines of the chunks (new lines plus re-references), distances ascending, each weight non-zero.
ComputeBufferLines decode_buffer_l1(Blob blob, uint64_t& addressed_bytes, const std::string& where);
// A render pass's vertex-stage buffer reads (sim/vertex_stage.h), all with addresses: under "vertex-reads/v1
// of" the pass's fast key, their bytes, the misses of their lines through a cold first level and their
// distinct lines no shaded quad of the pass reads (texture lines). A pass without such reads has no blob.
std::string fast_vertex_reads_key(const std::string& fast_key);
std::vector<uint8_t> encode_vertex_reads(uint64_t addressed_bytes, uint64_t l1_misses, uint64_t distinct_lines);
// Throws InputError naming `where` unless bytes and misses are above 0, distinct <= misses and the three
// fill the blob.
void decode_vertex_reads(Blob blob, uint64_t& addressed_bytes, uint64_t& l1_misses, uint64_t& distinct_lines,
                         const std::string& where);

// A pass with several subpasses (IMR and sysmem render targets, subpass_target_fragments): per group of
// attachments written by the same subpasses (in the order of their first attachment), the cost tiles of
// those subpasses' fragments and the blocks a later subpass touches again (crossing_blocks, empty when one
// subpass writes them). From the quads, so the key is the pass's fast key ("targets/v1 of render/v4 ...":
// grid, HSR rule and FragTile layout). attachments = 0: the run had no pixel planes for the pass (every
// fragment touches every attachment).
using TileBlocks = std::array<std::array<uint64_t, FragTile::kBlockShapes>, 2>;
struct TargetGroup {
  std::vector<FragTile> tiles;
  std::vector<TileBlocks> crossing;
};
std::string fast_targets_key(const std::string& fast_key);
// Each group as its tiles and crossing blocks (the model's own vectors, not copied).
using TargetGroupRef = std::pair<const std::vector<FragTile>*, const std::vector<TileBlocks>*>;
std::vector<uint8_t> encode_targets(uint64_t attachments, const std::vector<TargetGroupRef>& groups);
// Throws InputError naming `where` unless every group has `tiles` cost tiles (crossing: none or as many)
// and nothing follows; returns the attachment count.
uint64_t decode_targets(Blob blob, size_t tiles, const std::string& where, std::vector<TargetGroup>& groups);

// Surface writes (compression, TE): keyed by every configuration value (their results depend on the
// whole model's path and TE history); each call as its argument words and its SurfaceWrite.
std::string fast_surface_key(const ArchConfig& cfg);
void put_surface_write(std::vector<uint8_t>& b, const std::vector<uint64_t>& args, const SurfaceWrite& w);
SurfaceWrite take_surface_write(Blob blob, size_t& at, std::vector<uint64_t>& args, const std::string& where);

// A render pass's index and vertex fetch (geometry/v1, session 12): what on_draw's fetch_stream and
// end_pass's geometry_fetch compute from the recorded draws, which depends only on them, the L2 line and
// the post-transform cache's entries (the key's two values). Per draw of the pass (draws_, dispatches
// included) its vertices_shaded, fetch_known and fetch_instances; then the pass's GeometryFetch (known,
// its six sums as IEEE-754 bit patterns, the two sorted reuse lists as runs of equal values). A fast
// re-cost that finds it walks no index stream.
struct GeometryDraw {
  int64_t vertices_shaded = -1;
  bool fetch_known = false;
  uint32_t fetch_instances = 0;
};
std::string fast_geometry_key(uint32_t l2_line_bytes, uint32_t vertex_cache_entries);
std::vector<uint8_t> encode_geometry(const std::vector<GeometryDraw>& draws, const ObservingModel::GeometryFetch& g);
// Throws InputError naming `where` unless the blob holds `draws` draws, sorted reuse lists and nothing after.
std::vector<GeometryDraw> decode_geometry(Blob blob, size_t draws, const std::string& where, ObservingModel::GeometryFetch& g);

// A tiler's binned-data replay (binned/v1 of the surfaces/v1 key): its argument words, then the
// parameter-buffer and varyings bytes that missed. decode_binned throws InputError naming `where` unless
// the blob decodes exactly; returns true.
std::vector<uint8_t> encode_binned(const std::vector<uint64_t>& args, uint64_t parameter_buffer, uint64_t varyings);
bool decode_binned(Blob blob, std::vector<uint64_t>& args, uint64_t& parameter_buffer, uint64_t& varyings, const std::string& where);

}  // namespace tessera::arch
