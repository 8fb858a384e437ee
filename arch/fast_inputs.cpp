// Fast inputs (fast_inputs.h): varints, zigzag deltas for the miss addresses.
#include "fast_inputs_codec.h"

#include <cstdio>
#include <cstring>
#include <limits>
#include <variant>
#include <type_traits>

#include "sim/common.h"
#include "sim/varint.h"

namespace tessera::arch {

namespace {

// FragTile is coded word by word, so a counter added to it is recorded without a change here; the key
// carries its size, so a file of another layout is not used (its passes replay their streams).
static_assert(std::is_trivially_copyable_v<FragTile> && sizeof(FragTile) % sizeof(uint64_t) == 0,
              "FragTile is coded as u64 words");
constexpr size_t kTileWords = sizeof(FragTile) / sizeof(uint64_t);


struct Reader {
  const uint8_t *p, *end;
  const std::string& where;
  [[noreturn]] void fail(const char* what) const { throw InputError(where + ": " + what); }
  uint64_t v() {
    uint64_t out = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (p == end) fail("truncated fast inputs");
      const uint8_t c = *p++;
      out |= uint64_t(c & 0x7F) << shift;
      if (!(c & 0x80)) return out;
    }
    fail("varint longer than 10 bytes in fast inputs");
  }
  // A count of items each at least one byte long: never more than the bytes left.
  uint64_t count() {
    const uint64_t n = v();
    if (n > uint64_t(end - p)) fail("count larger than the fast inputs");
    return n;
  }
};

// render/v3, compute/v2: the figures and the addresses together.
TextureMisses get_misses(Reader& in, uint64_t& prev) {
  TextureMisses m;
  m.stats.accesses = in.v(), m.stats.hits = in.v(), m.bytes_read = in.v();
  if (m.stats.hits > m.stats.accesses) in.fail("texture hits above accesses in fast inputs");
  const uint64_t n = in.count();
  m.miss_addresses.reserve(size_t(n));  // not resized: zero-filling first was a tenth of a fast recost
  for (uint64_t k = 0; k < n; ++k) prev += uint64_t(unzigzag(in.v())), m.miss_addresses.push_back(prev);
  return m;
}

// render/v4, compute/v3: the figures and the miss count here, the addresses after every domain's.
void put_counts(std::vector<uint8_t>& b, const TextureMisses& m) {
  varint(b, m.stats.accesses), varint(b, m.stats.hits), varint(b, m.bytes_read), varint(b, m.miss_addresses.size());
}
TextureMisses get_counts(Reader& in, uint64_t& misses) {
  TextureMisses m;
  m.stats.accesses = in.v(), m.stats.hits = in.v(), m.bytes_read = in.v();
  if (m.stats.hits > m.stats.accesses) in.fail("texture hits above accesses in fast inputs");
  misses = in.v();  // bounded by the address block's bytes (skip_addresses)
  return m;
}
// The address block: its byte length, then every unit's addresses as zigzag deltas running across units.
void put_addresses(std::vector<uint8_t>& b, const std::vector<const TextureMisses*>& units) {
  std::vector<uint8_t> a;
  uint64_t prev = 0;
  for (const TextureMisses* m : units)
    for (uint64_t x : m->miss_addresses) varint(a, zigzag(int64_t(x - prev))), prev = x;
  varint(b, a.size());
  b.insert(b.end(), a.begin(), a.end());
}
// Checks the block's length against the blob's rest (each address at least one byte) without decoding it.
size_t skip_addresses(Reader& in, const Blob& blob, uint64_t misses) {
  const size_t at = size_t(in.p - blob.data());
  const uint64_t n = in.v();
  if (n != uint64_t(in.end - in.p)) in.fail("bytes after the fast inputs");
  if (misses > n) in.fail("miss addresses beyond the fast inputs");
  return at;
}

}  // namespace

std::string fast_render_key(const CostGrid& g, const HsrRule& r, uint64_t texture_bytes, uint32_t texture_line_bytes,
                            uint32_t texture_ways, int version) {
  return "render/v" + std::to_string(version) + " frag_tile_bytes=" + std::to_string(sizeof(FragTile)) + " grid=" +
         std::to_string(g.width) + "x" + std::to_string(g.height) + " tile=" + std::to_string(g.tile_w) + "x" +
         std::to_string(g.tile_h) + " block=" + std::to_string(g.block_px) + " hsr=" + r.mode + " window=" +
         std::to_string(r.kill_window) + " lrz=" + std::to_string(r.lrz) + "/" + std::to_string(r.lrz_block_px) +
         " hiz=" + std::to_string(r.hiz) + "/" + std::to_string(r.hiz_block_px) + " early_z=" + std::to_string(r.early_z) +
         " texture=" + std::to_string(texture_bytes) + "/" + std::to_string(texture_line_bytes) + "/" +
         std::to_string(texture_ways);
}

std::string fast_compute_key(uint64_t texture_bytes, uint32_t texture_line_bytes, uint32_t texture_ways, int version) {
  return "compute/v" + std::to_string(version) + " texture=" + std::to_string(texture_bytes) + "/" +
         std::to_string(texture_line_bytes) + "/" + std::to_string(texture_ways);
}

std::vector<uint8_t> encode_fragments(const FragmentResult& r) {
  std::vector<uint8_t> b;
  varint(b, r.tiles.size());
  for (const FragTile& t : r.tiles) {
    uint64_t w[kTileWords];
    std::memcpy(w, &t, sizeof t);
    for (uint64_t x : w) varint(b, x);
  }
  varint(b, r.domains.size());
  for (size_t d = 0; d < r.domains.size(); ++d) {
    varint(b, r.domain_tiles[d]);
    put_counts(b, r.domains[d]);
  }
  // The buffer reads' L2 reuse distances, sorted, as deltas.
  varint(b, r.buffer_reuse_lines.size());
  uint32_t last = 0;
  for (uint32_t x : r.buffer_reuse_lines) varint(b, x - last), last = x;
  varint(b, r.buffer_conflict_misses.size());
  last = 0;
  for (const auto& [dist, w] : r.buffer_conflict_misses) varint(b, dist - last), varint(b, w), last = dist;
  // render/v4: the miss addresses last.
  std::vector<const TextureMisses*> units;
  for (const TextureMisses& m : r.domains) units.push_back(&m);
  put_addresses(b, units);
  return b;
}

FragmentResult decode_fragments(Blob blob, size_t tiles, const std::string& where, int version, DeferredMisses& deferred) {
  if (version != 3 && version != 4) throw InternalError("render fast inputs: no layout version " + std::to_string(version));
  Reader in{blob.data(), blob.data() + blob.size(), where};
  FragmentResult r;
  if (in.count() != tiles) in.fail("fast inputs for another number of cost tiles");
  r.tiles.resize(tiles);
  for (FragTile& t : r.tiles) {
    uint64_t w[kTileWords];
    for (uint64_t& x : w) x = in.v();
    std::memcpy(static_cast<void*>(&t), w, sizeof t);
  }
  const uint64_t nd = in.count();
  r.domains.resize(nd);
  r.domain_tiles.resize(nd);
  deferred.counts.assign(version == 4 ? nd : 0, 0);
  uint64_t prev = 0, misses = 0;
  for (size_t d = 0; d < nd; ++d) {
    const uint64_t tile = in.v();
    if (tile >= tiles) in.fail("a cache domain outside the cost tiles in fast inputs");
    r.domain_tiles[d] = uint32_t(tile);
    if (version == 3) {
      r.domains[d] = get_misses(in, prev);
    } else {
      r.domains[d] = get_counts(in, deferred.counts[d]);
      misses += deferred.counts[d];
    }
  }
  const uint64_t nr = in.count();
  r.buffer_reuse_lines.reserve(size_t(nr));
  uint64_t last = 0;
  for (uint64_t k = 0; k < nr; ++k) {
    last += in.v();
    if (last >= 0xFFFFFFFFull) in.fail("a buffer reuse distance out of range in fast inputs");
    r.buffer_reuse_lines.push_back(uint32_t(last));
  }
  const uint64_t nc = in.count();
  r.buffer_conflict_misses.reserve(size_t(nc));
  last = 0;
  for (uint64_t k = 0; k < nc; ++k) {
    last += in.v();
    const uint64_t w = in.v();
    if (last >= 0xFFFFFFFFull) in.fail("a buffer conflict distance out of range in fast inputs");
    r.buffer_conflict_misses.emplace_back(uint32_t(last), w);
  }
  if (version == 4) {
    deferred.at = skip_addresses(in, blob, misses);
    return r;
  }
  if (in.p != in.end) in.fail("bytes after the fast inputs");
  return r;
}

std::vector<uint8_t> encode_units(const std::vector<IndexedMisses>& units) {
  std::vector<uint8_t> b;
  varint(b, units.size());
  std::vector<const TextureMisses*> ms;
  for (const IndexedMisses& u : units) {
    varint(b, u.index);
    put_counts(b, u.misses);
    ms.push_back(&u.misses);
  }
  put_addresses(b, ms);  // compute/v3: the miss addresses last
  return b;
}

std::vector<IndexedMisses> decode_units(Blob blob, const std::string& where, int version, size_t* misses_at) {
  if (version != 2 && version != 3) throw InternalError("compute fast inputs: no layout version " + std::to_string(version));
  Reader in{blob.data(), blob.data() + blob.size(), where};
  std::vector<IndexedMisses> out(in.count());
  uint64_t prev = 0, misses = 0;
  int64_t last = -1;
  for (IndexedMisses& u : out) {
    const uint64_t i = in.v();
    if (int64_t(i) <= last || i >= Device::kMaxTexelSinks) in.fail("compute chunk index out of order or range in fast inputs");
    last = int64_t(i);
    u.index = uint32_t(i);
    if (version == 2) {
      u.misses = get_misses(in, prev);
    } else {
      u.misses = get_counts(in, u.deferred);
      misses += u.deferred;
    }
  }
  if (version == 3) {
    const size_t at = skip_addresses(in, blob, misses);
    if (misses_at) *misses_at = at;
    return out;
  }
  if (in.p != in.end) in.fail("bytes after the fast inputs");
  return out;
}

void decode_miss_addresses(Blob blob, const DeferredMisses& deferred, const std::vector<TextureMisses*>& units,
                           const std::string& where) {
  if (deferred.at > blob.size() || deferred.counts.size() != units.size()) throw InternalError("deferred miss addresses do not fit their blob");
  Reader in{blob.data() + deferred.at, blob.data() + blob.size(), where};
  const uint64_t n = in.v();
  if (n != uint64_t(in.end - in.p)) in.fail("bytes after the fast inputs");
  uint64_t prev = 0;
  for (size_t u = 0; u < units.size(); ++u) {
    TextureMisses* m = units[u];
    const uint64_t k = deferred.counts[u];
    m->miss_addresses.reserve(m->miss_addresses.size() + size_t(k));  // not resized: no zero-fill first
    for (uint64_t i = 0; i < k; ++i) prev += uint64_t(unzigzag(in.v())), m->miss_addresses.push_back(prev);
  }
  if (in.p != in.end) in.fail("bytes after the miss addresses in fast inputs");
}

std::string fast_l2_key(const char* kind, const std::string& fast_key, uint32_t l2_line) {
  return std::string(kind) + "/v1 l2_line=" + std::to_string(l2_line) + " of " + fast_key;
}

std::vector<uint8_t> encode_distances(const std::vector<uint32_t>& d) {
  std::vector<uint8_t> b;
  b.reserve(d.size() * 2 + 8);
  varint(b, d.size());
  for (uint32_t x : d) varint(b, x == kColdDistance ? 0 : uint64_t(x) + 1);  // cold, the most frequent, in one byte
  return b;
}

std::vector<uint32_t> decode_distances(Blob blob, size_t accesses, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  if (in.count() != accesses) in.fail("L2 stack distances for another number of texture L2 accesses");
  std::vector<uint32_t> out(accesses);
  for (size_t i = 0; i < accesses; ++i) {
    const uint64_t x = in.v();
    // At most i distinct lines come before access i.
    if (x > i) in.fail("an L2 stack distance longer than the accesses before it");
    out[i] = x == 0 ? kColdDistance : uint32_t(x - 1);
  }
  if (in.p != in.end) in.fail("bytes after the L2 stack distances");
  return out;
}

std::vector<uint8_t> encode_l2_table(const std::vector<L2Row>& rows) {
  std::vector<uint8_t> b;
  auto cls = [](const L2Row& r) { return r.texture == kNoResource ? uint64_t(0) : uint64_t(r.texture) + 1; };
  auto code = [](const L2Row& r) { return r.distance == kColdDistance ? uint64_t(0) : uint64_t(r.distance) + 1; };
  uint64_t classes = 0;
  for (size_t i = 0; i < rows.size(); ++i) classes += i == 0 || cls(rows[i]) != cls(rows[i - 1]);
  varint(b, classes);
  for (size_t i = 0; i < rows.size();) {
    size_t e = i;
    while (e < rows.size() && cls(rows[e]) == cls(rows[i])) ++e;
    varint(b, cls(rows[i])), varint(b, e - i);
    uint64_t prev = 0;
    for (; i < e; ++i) varint(b, code(rows[i]) - prev), varint(b, rows[i].count), prev = code(rows[i]);
  }
  return b;
}

std::vector<L2Row> decode_l2_table(Blob blob, uint64_t accesses, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  std::vector<L2Row> rows;
  const uint64_t classes = in.count();
  uint64_t prev_cls = 0, total = 0;
  for (uint64_t c = 0; c < classes; ++c) {
    const uint64_t cls = in.v();
    if ((c > 0 && cls <= prev_cls) || cls > uint64_t(kNoResource)) in.fail("L2 table textures out of order or range");
    prev_cls = cls;
    const uint64_t n = in.count();
    if (n == 0) in.fail("an L2 table texture without rows");
    uint64_t code = 0;
    for (uint64_t k = 0; k < n; ++k) {
      const uint64_t delta = in.v();
      // A distance counts distinct lines between two accesses: fewer than the accesses.
      if ((k > 0 && delta == 0) || delta > accesses - code) in.fail("an L2 table distance out of order or longer than the accesses");
      code += delta;
      if (code > uint64_t(kColdDistance)) in.fail("an L2 table distance out of range");
      const uint64_t count = in.v();
      if (count == 0 || count > accesses - total) in.fail("L2 table counts beyond the pass's texture L2 accesses");
      total += count;
      rows.push_back({cls == 0 ? kNoResource : ResourceId(cls - 1), code == 0 ? kColdDistance : uint32_t(code - 1), count});
    }
  }
  if (total != accesses) in.fail("an L2 table for another number of texture L2 accesses");
  if (in.p != in.end) in.fail("bytes after the L2 table");
  return rows;
}

std::vector<uint8_t> encode_distinct(uint64_t accesses, uint64_t distinct) {
  std::vector<uint8_t> b;
  varint(b, accesses), varint(b, distinct);
  return b;
}

uint64_t decode_distinct(Blob blob, uint64_t accesses, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  if (in.v() != accesses) in.fail("distinct L2 lines for another number of texture L2 accesses");
  const uint64_t distinct = in.v();
  if (distinct > accesses || (accesses > 0 && distinct == 0)) in.fail("distinct L2 lines impossible for the accesses");
  if (in.p != in.end) in.fail("bytes after the distinct L2 lines");
  return distinct;
}

std::vector<uint8_t> encode_runs(uint64_t accesses, uint64_t lines, uint64_t squares) {
  std::vector<uint8_t> b;
  varint(b, accesses), varint(b, lines), varint(b, squares);
  return b;
}

void decode_runs(Blob blob, uint64_t accesses, uint64_t& lines, uint64_t& squares, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  if (in.v() != accesses) in.fail("L2 line runs for another number of texture L2 accesses");
  lines = in.v(), squares = in.v();
  // Runs of 1 .. lines lines: lines <= squares <= lines^2.
  if (lines > accesses || (accesses > 0 && lines == 0) || squares < lines || (lines > 0 && squares / lines > lines))
    in.fail("L2 line runs impossible for the accesses");
  if (in.p != in.end) in.fail("bytes after the L2 line runs");
}

std::vector<uint8_t> encode_dvs_lines(uint64_t fetched_lines, uint64_t survived_lines) {
  std::vector<uint8_t> b;
  varint(b, fetched_lines), varint(b, survived_lines);
  return b;
}

uint64_t decode_dvs_lines(Blob blob, uint64_t fetched_lines, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  if (in.v() != fetched_lines) in.fail("DVS vertex lines for another number of fetched lines");
  const uint64_t survived = in.v();
  if (survived > fetched_lines) in.fail("more surviving DVS vertex lines than fetched ones");
  if (in.p != in.end) in.fail("bytes after the DVS vertex lines");
  return survived;
}

std::vector<uint8_t> encode_dvs_distances(uint64_t fetched_lines, const std::vector<uint32_t>& d) {
  std::vector<uint8_t> b;
  varint(b, fetched_lines), varint(b, d.size());
  size_t runs = 0;
  for (size_t k = 0; k < d.size(); ++k) runs += k == 0 || d[k] != d[k - 1];
  varint(b, runs);
  uint64_t prev = 0;
  for (size_t k = 0; k < d.size();) {
    size_t e = k;
    while (e < d.size() && d[e] == d[k]) ++e;
    varint(b, d[k] - prev), varint(b, e - k);
    prev = d[k], k = e;
  }
  return b;
}

uint64_t decode_dvs_distances(Blob blob, uint64_t fetched_lines, std::vector<uint32_t>& d, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  if (in.v() != fetched_lines) in.fail("DVS vertex lines for another number of fetched lines");
  const uint64_t survived = in.v();
  if (survived > fetched_lines) in.fail("more surviving DVS vertex lines than fetched ones");
  const uint64_t runs = in.count();
  d.clear();
  d.reserve(size_t(survived));
  uint64_t value = 0;
  for (uint64_t r = 0; r < runs; ++r) {
    const uint64_t delta = in.v(), n = in.v();
    if ((r > 0 && delta == 0) || n == 0 || n > survived - d.size()) in.fail("DVS re-fetch distances out of order or more than the survivors");
    value += delta;
    if (value >= fetched_lines + survived) in.fail("a DVS re-fetch distance beyond the pass's lines");
    d.insert(d.end(), size_t(n), uint32_t(value));
  }
  if (d.size() != survived) in.fail("DVS re-fetch distances for another number of surviving lines");
  if (in.p != in.end) in.fail("bytes after the DVS re-fetch distances");
  return survived;
}

std::string fast_writes_key(const std::string& fast_key) { return "buffer-writes/v1 of " + fast_key; }

std::vector<uint8_t> encode_written_lines(uint64_t addressed_bytes, const std::vector<uint64_t>& distinct_lines) {
  std::vector<uint8_t> b;
  varint(b, addressed_bytes), varint(b, distinct_lines.size());
  uint64_t prev = 0;
  for (size_t k = 0; k < distinct_lines.size(); ++k) varint(b, distinct_lines[k] - (k ? prev : 0)), prev = distinct_lines[k];
  return b;
}

std::vector<uint64_t> decode_written_lines(Blob blob, uint64_t& addressed_bytes, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  addressed_bytes = in.v();
  std::vector<uint64_t> out(size_t(in.count()));
  uint64_t line = 0;
  for (size_t k = 0; k < out.size(); ++k) {
    const uint64_t d = in.v();
    if (k && d == 0) in.fail("written buffer lines out of order in fast inputs");
    if (d > ~line) in.fail("a written buffer line out of range in fast inputs");
    out[k] = line += d;
  }
  if (addressed_bytes == 0 || out.empty()) in.fail("buffer writes without bytes or lines in fast inputs");
  if (in.p != in.end) in.fail("bytes after the written buffer lines");
  return out;
}

std::string fast_buffer_l1_key(const std::string& fast_key) { return "buffer-l1/v1 of " + fast_key; }

std::vector<uint8_t> encode_buffer_l1(uint64_t addressed_bytes, const ComputeBufferLines& l) {
  std::vector<uint8_t> b;
  varint(b, addressed_bytes), varint(b, l.l1_misses), varint(b, l.new_lines), varint(b, l.reuse_lines.size());
  uint32_t last = 0;
  for (uint32_t x : l.reuse_lines) varint(b, x - last), last = x;
  varint(b, l.conflict_misses.size());
  last = 0;
  for (const auto& [dist, w] : l.conflict_misses) varint(b, dist - last), varint(b, w), last = dist;
  return b;
}

ComputeBufferLines decode_buffer_l1(Blob blob, uint64_t& addressed_bytes, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  ComputeBufferLines l;
  addressed_bytes = in.v();
  l.l1_misses = in.v(), l.new_lines = in.v();
  const uint64_t nr = in.count();
  l.reuse_lines.reserve(size_t(nr));
  uint64_t last = 0;
  for (uint64_t k = 0; k < nr; ++k) {
    last += in.v();
    if (last > std::numeric_limits<uint32_t>::max()) in.fail("a buffer re-reference distance out of range in fast inputs");
    l.reuse_lines.push_back(uint32_t(last));
  }
  const uint64_t nc = in.count();
  last = 0;
  for (uint64_t k = 0; k < nc; ++k) {
    const uint64_t d = in.v();
    if (k && d == 0) in.fail("buffer conflict misses out of order in fast inputs");
    last += d;
    const uint64_t w = in.v();
    if (last > std::numeric_limits<uint32_t>::max() || w == 0) in.fail("a buffer conflict miss impossible in fast inputs");
    l.conflict_misses.emplace_back(uint32_t(last), w);
  }
  // Each chunk's distinct lines miss its cold first level: a new line or a re-reference each.
  if (addressed_bytes == 0 || l.new_lines == 0 || l.new_lines > l.l1_misses || nr > l.l1_misses - l.new_lines)
    in.fail("buffer first-level misses impossible in fast inputs");
  if (in.p != in.end) in.fail("bytes after the buffer first-level misses");
  return l;
}

std::string fast_vertex_reads_key(const std::string& fast_key) { return "vertex-reads/v1 of " + fast_key; }

std::vector<uint8_t> encode_vertex_reads(uint64_t addressed_bytes, uint64_t l1_misses, uint64_t distinct_lines) {
  std::vector<uint8_t> b;
  varint(b, addressed_bytes), varint(b, l1_misses), varint(b, distinct_lines);
  return b;
}

void decode_vertex_reads(Blob blob, uint64_t& addressed_bytes, uint64_t& l1_misses, uint64_t& distinct_lines,
                         const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  addressed_bytes = in.v(), l1_misses = in.v(), distinct_lines = in.v();
  if (addressed_bytes == 0 || l1_misses == 0 || distinct_lines > l1_misses)
    in.fail("vertex-stage buffer reads impossible in fast inputs");
  if (in.p != in.end) in.fail("bytes after the vertex-stage buffer reads");
}

std::string fast_targets_key(const std::string& fast_key) { return "targets/v1 of " + fast_key; }

std::vector<uint8_t> encode_targets(uint64_t attachments, const std::vector<TargetGroupRef>& groups) {
  std::vector<uint8_t> b;
  varint(b, attachments), varint(b, groups.size());
  for (const auto& [tiles, crossing] : groups) {
    varint(b, tiles->size());
    for (const FragTile& t : *tiles) {
      uint64_t w[kTileWords];
      std::memcpy(w, &t, sizeof t);
      for (uint64_t x : w) varint(b, x);
    }
    varint(b, crossing->size());
    for (const TileBlocks& c : *crossing)
      for (const auto& shapes : c)
        for (uint64_t x : shapes) varint(b, x);
  }
  return b;
}

uint64_t decode_targets(Blob blob, size_t tiles, const std::string& where, std::vector<TargetGroup>& groups) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  const uint64_t attachments = in.v();
  const uint64_t n = in.count();
  if (n > attachments) in.fail("more per-attachment fragment groups than attachments in fast inputs");
  groups.assign(size_t(n), {});
  for (TargetGroup& g : groups) {
    if (in.count() != tiles) in.fail("per-attachment fragments for another number of cost tiles");
    g.tiles.resize(tiles);
    for (FragTile& t : g.tiles) {
      uint64_t w[kTileWords];
      for (uint64_t& x : w) x = in.v();
      std::memcpy(static_cast<void*>(&t), w, sizeof t);
    }
    const uint64_t nc = in.count();
    if (nc != 0 && nc != tiles) in.fail("crossing blocks for another number of cost tiles");
    g.crossing.resize(size_t(nc));
    for (TileBlocks& c : g.crossing)
      for (auto& shapes : c)
        for (uint64_t& x : shapes) x = in.v();
  }
  if (in.p != in.end) in.fail("bytes after the per-attachment fragments");
  return attachments;
}

std::string fast_surface_key(const ArchConfig& cfg) {
  // FNV-1a over key=value of every parameter (not where each was set).
  uint64_t h = 0xcbf29ce484222325ull;
  for (const auto& [key, value] : cfg.values) {
    std::string text = key + "=";
    std::visit([&](const auto& x) {
      if constexpr (std::is_same_v<std::decay_t<decltype(x)>, std::string>) text += x;
      else text += nlohmann::json(x).dump();
    }, value);
    text += "\n";
    for (unsigned char ch : text) h = (h ^ ch) * 0x100000001b3ull;
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return std::string("surfaces/v1 config=") + hex;
}

void put_surface_write(std::vector<uint8_t>& b, const std::vector<uint64_t>& args, const SurfaceWrite& w) {
  varint(b, args.size());
  for (uint64_t a : args) varint(b, a);
  for (uint64_t v : {w.payload_bytes, w.metadata_bytes, w.raw_bytes, w.te_blocks, w.te_skipped}) varint(b, v);
}

SurfaceWrite take_surface_write(Blob blob, size_t& at, std::vector<uint64_t>& args, const std::string& where) {
  if (at >= blob.size()) throw InputError(where + ": more surface writes than recorded");
  Reader in{blob.data() + at, blob.data() + blob.size(), where};
  args.resize(in.count());
  for (uint64_t& a : args) a = in.v();
  SurfaceWrite w;
  w.payload_bytes = in.v(), w.metadata_bytes = in.v(), w.raw_bytes = in.v(), w.te_blocks = in.v(), w.te_skipped = in.v();
  at = size_t(in.p - blob.data());
  return w;
}

std::string fast_geometry_key(uint32_t l2_line_bytes, uint32_t vertex_cache_entries) {
  return "geometry/v1 l2_line=" + std::to_string(l2_line_bytes) + " vertex_cache=" + std::to_string(vertex_cache_entries);
}

namespace {
uint64_t double_bits(double x) {
  uint64_t u;
  std::memcpy(&u, &x, sizeof u);
  return u;
}
double bits_double(uint64_t u) {
  double x;
  std::memcpy(&x, &u, sizeof x);
  return x;
}
// A sorted list as runs of one value: the count of runs, then per run its value's delta and its length
// (an instanced draw repeats one reuse distance per line and instance).
void put_runs(std::vector<uint8_t>& b, const std::vector<uint32_t>& sorted) {
  std::vector<std::pair<uint32_t, uint64_t>> runs;
  for (uint32_t x : sorted)
    if (!runs.empty() && runs.back().first == x) ++runs.back().second;
    else runs.push_back({x, 1});
  varint(b, runs.size());
  uint32_t prev = 0;
  for (const auto& [x, n] : runs) varint(b, x - prev), varint(b, n), prev = x;
}
std::vector<uint32_t> get_runs(Reader& in) {
  std::vector<uint32_t> out;
  const uint64_t runs = in.count();
  uint64_t prev = 0;
  for (uint64_t r = 0; r < runs; ++r) {
    const uint64_t x = prev + in.v(), n = in.v();
    if (x > ~uint32_t(0) || (r && x == prev) || n == 0) in.fail("geometry reuse list out of order in fast inputs");
    if (n > (uint64_t(1) << 32) - out.size()) in.fail("geometry reuse list too long in fast inputs");
    out.insert(out.end(), size_t(n), uint32_t(x));
    prev = x;
  }
  return out;
}
}  // namespace

std::vector<uint8_t> encode_geometry(const std::vector<GeometryDraw>& draws, const ObservingModel::GeometryFetch& g) {
  std::vector<uint8_t> b;
  varint(b, draws.size());
  for (const GeometryDraw& d : draws)
    varint(b, zigzag(d.vertices_shaded)), varint(b, d.fetch_known ? 1 : 0), varint(b, d.fetch_instances);
  varint(b, g.known ? 1 : 0);
  for (double x : {g.index_distinct, g.index_accessed, g.vertex_distinct, g.vertex_accessed, g.index_draw_distinct,
                   g.vertex_draw_distinct})
    varint(b, double_bits(x));
  put_runs(b, g.index_reuse_lines);
  put_runs(b, g.vertex_reuse_lines);
  return b;
}

std::vector<GeometryDraw> decode_geometry(Blob blob, size_t draws, const std::string& where, ObservingModel::GeometryFetch& g) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  if (in.count() != draws) in.fail("geometry of another draw count in fast inputs");
  std::vector<GeometryDraw> out(draws);
  for (GeometryDraw& d : out) {
    d.vertices_shaded = unzigzag(in.v());
    const uint64_t known = in.v(), instances = in.v();
    if (known > 1 || instances > ~uint32_t(0)) in.fail("geometry draw that does not decode in fast inputs");
    d.fetch_known = known == 1, d.fetch_instances = uint32_t(instances);
  }
  const uint64_t known = in.v();
  if (known > 1) in.fail("geometry that does not decode in fast inputs");
  g = ObservingModel::GeometryFetch{};
  g.known = known == 1;
  for (double* x : {&g.index_distinct, &g.index_accessed, &g.vertex_distinct, &g.vertex_accessed, &g.index_draw_distinct,
                    &g.vertex_draw_distinct})
    *x = bits_double(in.v());
  g.index_reuse_lines = get_runs(in);
  g.vertex_reuse_lines = get_runs(in);
  if (in.p != in.end) in.fail("bytes after the fast inputs");
  return out;
}

std::vector<uint8_t> encode_binned(const std::vector<uint64_t>& args, uint64_t parameter_buffer, uint64_t varyings) {
  std::vector<uint8_t> b;
  varint(b, args.size());
  for (uint64_t a : args) varint(b, a);
  varint(b, parameter_buffer), varint(b, varyings);
  return b;
}

bool decode_binned(Blob blob, std::vector<uint64_t>& args, uint64_t& parameter_buffer, uint64_t& varyings, const std::string& where) {
  Reader in{blob.data(), blob.data() + blob.size(), where};
  args.resize(size_t(in.count()));
  for (uint64_t& a : args) a = in.v();
  parameter_buffer = in.v(), varyings = in.v();
  if (in.p != in.end) in.fail("bytes after the fast inputs");
  return true;
}

}  // namespace tessera::arch
