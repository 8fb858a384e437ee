// Quads on the architecture's grid: recording (QuadStreamSink), hidden-surface removal from submission
// order, per-tile counts and per-domain texture caches. See fragments.h and docs/arch-models.md.
#include "fragments.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <unordered_map>

#include "model_parts.h"

namespace tessera::arch {

static_assert(QuadStreamSink::kSide == Device::kTilePx, "the quad sink covers one raster tile");

void QuadStreamSink::begin(const CostGrid& grid, uint32_t tx0, uint32_t ty0, int line_shift, uint32_t kill_window) {
  grid_ = &grid;
  x0 = tx0, y0 = ty0;
  shift_ = line_shift;
  window_ = kill_window;
  epoch_ = 0;
  cur_ = -1;
  last_line_ = ~0ull;
  snap_lights_ = snap_blend_ = snap_buffer_ = 0;
  last_key_ = ~0ull;
  domains.clear();
  quads.clear();
  narrow_count = 0;
  wide_lines.clear();
  wide = false;
  last_quad.assign(size_t(kSide) * kSide, -1);
  // Each quad column's and row's cost tile and work block (CostGrid::domain_key without its divisions).
  for (uint32_t i = 0; i < kSide / 2; ++i) {
    const uint32_t x = tx0 + 2 * i, y = ty0 + 2 * i;
    col_tile_[i] = x / grid.tile_w, col_block_[i] = x / grid.block_px;
    row_tile_[i] = (y / grid.tile_h) * grid.tiles_x, row_block_[i] = y / grid.block_px;
  }
  own_buffers_.begin(line_shift);
  buffer_writes.clear();
  buffer_writes.shift = line_shift;
  buffers_ = &own_buffers_;
}

void QuadStreamSink::use_buffer_lines(QuadBufferLines* shared, bool collect) {
  buffers_ = shared ? shared : &own_buffers_;
  wants_buffer_reads = !shared || collect;
}

void QuadStreamSink::close_quad(const Counters& c) {
  if (cur_ >= 0) {
    QuadRec& q = quads[size_t(cur_)];
    q.line_end = uint32_t(line_count());
    q.lights = uint32_t(c.lights_evaluated - snap_lights_);
    q.blend_ops = uint32_t(c.blend_ops - snap_blend_);
    q.buffer_bytes = uint32_t(c.buffer_bytes_read - snap_buffer_);
  }
  snap_lights_ = c.lights_evaluated, snap_blend_ = c.blend_ops, snap_buffer_ = c.buffer_bytes_read;
}

void QuadStreamSink::on_quad(const QuadEvent& e, const Counters& c) {
  close_quad(c);
  // The quads' numbers are their places in `quads` (early-Z rejected ones too), as in every sink of the tile.
  if (wants_buffer_reads) buffers_->on_quad(e.live == 0 ? -1 : int32_t(quads.size()));
  const int32_t self = int32_t(quads.size());
  // Written in place: a record built on the stack and copied in was read back in wider loads than its
  // fields' stores (a store-forwarding stall per quad).
  QuadRec& q = quads.emplace_back();
  q.x = uint16_t(e.x_px), q.y = uint16_t(e.y_px);
  q.covered = uint8_t(e.covered);
  q.flags = uint8_t(e.flags);
  q.nearest = e.nearest, q.farthest = e.farthest;
  q.epoch = epoch_;
  q.line_begin = q.line_end = uint32_t(line_count());
  if (e.live == 0) {
    // Rejected by early Z: kept only for depth bounds (LRZ), never shaded, no reads follow.
    q.domain = ~0u;
    cur_ = -1;
    return;
  }
  // A quad always lies inside one raster tile (tiles are even-sized and quads start on even pixels).
  const uint32_t lx = e.x_px - x0, ly = e.y_px - y0;
  const uint64_t key = lx < kSide && ly < kSide ? uint64_t(row_tile_[ly / 2] + col_tile_[lx / 2]) << 32 |
                                                      uint64_t(row_block_[ly / 2]) << 16 | col_block_[lx / 2]
                                                : grid_->domain_key(e.x_px, e.y_px);
  if (key != last_key_) {
    uint32_t d = 0;
    while (d < domains.size() && domains[d].key != key) ++d;
    if (d == domains.size()) domains.push_back({key, 0});
    last_key_ = key, last_domain_ = d;
  }
  q.domain = last_domain_;
  q.seq = domains[last_domain_].quads++;
  q.live = uint8_t(e.live);
  const bool opaque = e.flags & QuadEvent::kOpaque;
  for (uint32_t lane = 0; lane < 4; ++lane) {
    if (!((e.live >> lane) & 1)) continue;
    const uint32_t px = lx + (lane & 1), py = ly + (lane >> 1);
    if (px >= kSide || py >= kSide) continue;
    int32_t& last = last_quad[size_t(py) * kSide + px];
    if (last >= 0 && window_ && opaque) {
      QuadRec& o = quads[size_t(last)];
      // The earlier fragment was still waiting (within the window) and nothing of it survives this one.
      if (o.epoch == epoch_ && (o.flags & QuadEvent::kOpaque) && q.domain == o.domain && q.seq - o.seq <= window_)
        o.killed |= uint8_t(1u << lane);  // the same pixel is the same lane in every aligned quad
    }
    last = self;
  }
  cur_ = self;
  last_line_ = ~0ull;
}

void QuadStreamSink::on_texels(const uint64_t* addresses, uint32_t count, uint32_t texel_bytes) {
  // Reads outside a quad do not occur in render passes (the rasterizer reports every quad it shades).
  if (cur_ < 0) return;
  QuadRec& q = quads[size_t(cur_)];
  q.texels += count;
  q.texel_bytes += count * texel_bytes;
  uint32_t i = 0;
  if (!wide) {
    if (narrow_count + count > lines.size()) lines.resize(std::max<size_t>({2 * lines.size(), narrow_count + count, 4096}));
    uint32_t* out = lines.data() + narrow_count;
    for (; i < count; ++i) {
      const uint64_t line = addresses[i] >> shift_;
      if (line == last_line_) continue;  // the same line again: a hit in any cache
      if (line > 0xFFFFFFFFull) break;   // from here on, 64-bit lines
      last_line_ = line;
      *out++ = uint32_t(line);
    }
    narrow_count = size_t(out - lines.data());
    if (i == count) return;
    wide = true;
    wide_lines.assign(lines.begin(), lines.begin() + ptrdiff_t(narrow_count));
  }
  for (; i < count; ++i) {
    const uint64_t line = addresses[i] >> shift_;
    if (line == last_line_) continue;
    last_line_ = line;
    wide_lines.push_back(line);
  }
}

void QuadStreamSink::on_buffer_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes) {
  buffers_->on_buffer_reads(addresses, count, bytes);
}

void QuadStreamSink::end_subpass(const Counters& c) {
  close_quad(c);
  if (wants_buffer_reads) buffers_->end_subpass();
  cur_ = -1;
  ++epoch_;
  snap_lights_ = snap_blend_ = snap_buffer_ = 0;  // the next subpass's counters start at zero
}

HsrRule make_hsr_rule(const ArchConfig& cfg) {
  HsrRule r;
  r.mode = cfg.s("hsr.mode");
  r.early_z = cfg.b("zs.early_z");
  if (r.mode == "fpk") r.kill_window = uint32_t(cfg.i("hsr.fpk_queue_depth"));
  if (r.mode == "hsr") r.kill_window = std::numeric_limits<uint32_t>::max();
  if (r.mode == "lrz") r.lrz = true, r.lrz_block_px = uint32_t(cfg.i("hsr.lrz_block_px"));
  if (r.mode == "none") r.hiz = cfg.b("zs.hiz"), r.hiz_block_px = uint32_t(cfg.i("zs.hiz_block_px"));
  return r;
}

namespace {

// LRZ: the binning pass leaves, per block, the farthest depth of the surfaces that end up visible there
// (valid when every pixel of the block ends under an opaque, depth-ordered quad). A quad whose nearest
// lane is beyond it is rejected whole before shading. Conservative: only quads that reached shading are
// judged (fragments that failed early Z stay early-Z kills).
void apply_lrz(const CostGrid& g, const std::vector<QuadStreamSink*>& sinks, uint32_t block) {
  const uint32_t bx = (g.width + block - 1) / block, by = (g.height + block - 1) / block;
  std::vector<float> far(size_t(bx) * by, -1.0f);
  std::vector<uint32_t> filled(size_t(bx) * by, 0);
  for (const QuadStreamSink* s : sinks) {
    if (!s) continue;
    for (uint32_t ly = 0; ly < QuadStreamSink::kSide; ++ly)
      for (uint32_t lx = 0; lx < QuadStreamSink::kSide; ++lx) {
        const uint32_t x = s->x0 + lx, y = s->y0 + ly;
        if (x >= g.width || y >= g.height) continue;
        const int32_t qi = s->last_quad[size_t(ly) * QuadStreamSink::kSide + lx];
        if (qi < 0) continue;
        const QuadRec& q = s->quads[size_t(qi)];
        const size_t b = size_t(y / block) * bx + x / block;
        if ((q.flags & (QuadEvent::kOpaque | QuadEvent::kDepthOrdered)) != (QuadEvent::kOpaque | QuadEvent::kDepthOrdered)) {
          filled[b] = ~0u;  // not a surface LRZ can bound
          continue;
        }
        if (filled[b] != ~0u) ++filled[b];
        far[b] = std::max(far[b], q.farthest);
      }
  }
  for (uint32_t y = 0; y < by; ++y)
    for (uint32_t x = 0; x < bx; ++x) {
      const uint32_t w = std::min(block, g.width - x * block), h = std::min(block, g.height - y * block);
      const size_t b = size_t(y) * bx + x;
      if (filled[b] != w * h) far[b] = 2.0f;  // not fully covered: rejects nothing
    }
  for (QuadStreamSink* s : sinks) {
    if (!s) continue;
    for (QuadRec& q : s->quads) {
      // Any depth-ordered quad beyond the bound is hidden (blended or not); the bound comes from opaque ones.
      if (!(q.flags & QuadEvent::kDepthOrdered)) continue;
      if (q.nearest > far[size_t(q.y / block) * bx + q.x / block]) q.lrz_killed = true;
    }
  }
}

void hiz_counts(const CostGrid& g, const PixelCounts& px, const HsrRule& rule, std::vector<FragTile>& tiles,
                std::vector<uint8_t>& covered);

// FragTile::touched_blocks: a mask of touched pixels (bit 0 colour, bit 1 depth), then each shape's
// blocks from the previous shape's by pairs (side by side from a square shape, one over the other from a
// wide one), so every shape costs a pass over a mask half the size of the one before. Integer sums, so
// neither the order nor the thread count changes the counts.
void touched_block_counts(const CostGrid& g, const PixelCounts& px, const HsrRule& rule, const std::vector<uint8_t>& hiz_full,
                          std::vector<FragTile>& tiles) {
  const uint32_t W = g.width, H = g.height;
  if (W == 0 || H == 0) return;
  const uint32_t hb = rule.hiz_block_px, hbx = rule.hiz ? (W + hb - 1) / hb : 0;
  std::vector<uint8_t> m(size_t(W) * H);
  tbb::parallel_for(uint32_t(0), H, [&](uint32_t y) {
    const size_t row = size_t(y) * px.width;
    for (uint32_t x = 0; x < W; ++x) {
      const bool full = !hiz_full.empty() && hiz_full[size_t(y / hb) * hbx + x / hb];
      const uint32_t depth = full ? px.depth_passed[row + x] : px.rasterized[row + x];
      m[size_t(y) * W + x] = uint8_t((px.shaded[row + x] != 0) | (depth != 0) << 1);
    }
  });
  // The halved masks go to a second buffer (each shape's mask is at most half the first), so their rows
  // can be made in parallel.
  std::vector<uint8_t> m2(size_t((W + 1) / 2) * H);
  uint8_t* cur = m.data();
  uint8_t* next = m2.data();
  std::vector<uint32_t> runs;  // first block row of each run of block rows in one cost-tile row
  uint32_t w = W, h = H;       // the mask's size in blocks of shape k
  for (int k = 0; k < FragTile::kBlockShapes; ++k) {
    const uint32_t bw = 1u << ((k + 1) / 2), bh = 1u << (k / 2);
    // Block rows by the cost-tile row they count into (rows ascend, so each row's blocks are one run):
    // one task per run writes its tiles alone.
    runs.clear();
    uint32_t last_row = ~0u;
    for (uint32_t yb = 0; yb < h; ++yb) {
      const uint32_t row = g.tile_of(0, std::min(yb * bh, H - 1)) / g.tiles_x;
      if (row != last_row) runs.push_back(yb), last_row = row;
    }
    runs.push_back(h);
    tbb::parallel_for(size_t(0), runs.size() - 1, [&](size_t r) {
      for (uint32_t yb = runs[r]; yb < runs[r + 1]; ++yb)
        for (uint32_t xb = 0; xb < w; ++xb) {
          const uint8_t v = cur[size_t(yb) * w + xb];
          if (!v) continue;
          FragTile& t = tiles[g.tile_of(std::min(xb * bw, W - 1), std::min(yb * bh, H - 1))];
          t.touched_blocks[0][k] += v & 1;
          t.touched_blocks[1][k] += v >> 1;
        }
    });
    if (k + 1 == FragTile::kBlockShapes) break;
    if (k % 2 == 0) {  // square -> twice as wide
      const uint32_t w2 = (w + 1) / 2;
      tbb::parallel_for(uint32_t(0), h, [&](uint32_t yb) {
        for (uint32_t xb = 0; xb < w2; ++xb) {
          const size_t i = size_t(yb) * w + 2 * xb;
          next[size_t(yb) * w2 + xb] = uint8_t(cur[i] | (2 * xb + 1 < w ? cur[i + 1] : 0));
        }
      });
      w = w2;
    } else {  // wide -> square
      const uint32_t h2 = (h + 1) / 2;
      tbb::parallel_for(uint32_t(0), h2, [&](uint32_t yb) {
        for (uint32_t xb = 0; xb < w; ++xb)
          next[size_t(yb) * w + xb] =
              uint8_t(cur[size_t(2 * yb) * w + xb] | (2 * yb + 1 < h ? cur[size_t(2 * yb + 1) * w + xb] : 0));
      });
      h = h2;
    }
    std::swap(cur, next);
  }
}

// Functional counts of each cost tile from the per-pixel planes; depth-failed fragments are early-Z
// kills, or Hi-Z kills inside Hi-Z blocks that are fully covered (a block's depth bound rejects only then).
void pixel_counts(const CostGrid& g, const PixelCounts& px, const HsrRule& rule, std::vector<FragTile>& tiles) {
  // Rows of cost tiles in parallel: each row's tiles are written by one task.
  tbb::parallel_for(uint32_t(0), g.tiles_y, [&](uint32_t ty) {
    const uint32_t y1 = std::min(g.height, (ty + 1) * g.tile_h);
    for (uint32_t y = ty * g.tile_h; y < y1; ++y) {
      const size_t row = size_t(y) * px.width;
      for (uint32_t x = 0; x < g.width; ++x) {
        const uint32_t r = px.rasterized[row + x], d = px.depth_passed[row + x], s = px.shaded[row + x];
        FragTile& f = tiles[size_t(ty) * g.tiles_x + x / g.tile_w];
        f.rasterized += r, f.depth_passed += d, f.shaded += s;
        f.covered += r != 0;
        f.kills.early_z += r - std::min(r, d);
      }
    }
  });
  std::vector<uint8_t> covered;  // Hi-Z blocks fully covered (empty without Hi-Z)
  if (rule.hiz) hiz_counts(g, px, rule, tiles, covered);
  touched_block_counts(g, px, rule, covered, tiles);
}

// Hi-Z: which Hi-Z blocks are fully covered, and the depth-failed fragments inside them are Hi-Z kills.
void hiz_counts(const CostGrid& g, const PixelCounts& px, const HsrRule& rule, std::vector<FragTile>& tiles,
                std::vector<uint8_t>& covered) {
  const uint32_t b = rule.hiz_block_px;
  const uint32_t bx = (g.width + b - 1) / b, by = (g.height + b - 1) / b;
  // Which Hi-Z blocks are fully covered (rows of blocks in parallel), then their depth-failed
  // fragments per cost-tile row in parallel, as above (integer sums: the order does not matter).
  covered.assign(size_t(bx) * by, 1);
  tbb::parallel_for(uint32_t(0), by, [&](uint32_t yb) {
    const uint32_t y1 = std::min(g.height, (yb + 1) * b);
    for (uint32_t xb = 0; xb < bx; ++xb) {
      const uint32_t x0 = xb * b, x1 = std::min(g.width, x0 + b);
      bool full = true;
      for (uint32_t y = yb * b; y < y1 && full; ++y)
        for (uint32_t x = x0; x < x1; ++x)
          if (px.rasterized[size_t(y) * px.width + x] == 0) {
            full = false;
            break;
          }
      covered[size_t(yb) * bx + xb] = full;
    }
  });
  tbb::parallel_for(uint32_t(0), g.tiles_y, [&](uint32_t ty) {
    const uint32_t y1 = std::min(g.height, (ty + 1) * g.tile_h);
    for (uint32_t y = ty * g.tile_h; y < y1; ++y) {
      const size_t row = size_t(y) * px.width;
      const uint8_t* cov = &covered[size_t(y / b) * bx];
      for (uint32_t xb = 0; xb < bx; ++xb) {
        if (!cov[xb]) continue;
        for (uint32_t x = xb * b; x < std::min(g.width, (xb + 1) * b); ++x) {
          const uint32_t failed = px.rasterized[row + x] - std::min(px.rasterized[row + x], px.depth_passed[row + x]);
          FragTile& t = tiles[size_t(ty) * g.tiles_x + x / g.tile_w];
          t.kills.hiz += failed;
          t.kills.early_z -= failed;
        }
      }
    }
  });
}

// Quads into their cost tiles (only those of the epochs marked in `epochs`, when given); kills by the
// rule that made them.
void add_quads(const CostGrid& g, const std::vector<QuadStreamSink*>& sinks, const HsrRule& rule,
               const std::vector<uint8_t>* epochs, std::vector<FragTile>& tiles) {
  const bool fpk = rule.mode == "fpk";
  auto add_sink = [&](const QuadStreamSink* s) {
    for (const QuadRec& q : s->quads) {
      if (q.x >= g.width || q.y >= g.height) continue;
      if (epochs && (q.epoch >= epochs->size() || !(*epochs)[q.epoch])) continue;
      FragTile& f = tiles[g.tile_of(q.x, q.y)];
      f.functional_buffer_bytes += q.buffer_bytes;
      const uint32_t live = std::popcount(uint32_t(q.live));
      if (q.lrz_killed) {
        // All its covered lanes: those early Z would have failed are LRZ's now.
        const uint32_t failed = std::popcount(uint32_t(q.covered & ~q.live));
        f.kills.lrz += live + failed;
        f.modelled_shaded -= std::min<uint64_t>(f.modelled_shaded, live);
        f.kills.early_z -= std::min<uint64_t>(f.kills.early_z, failed);
        continue;
      }
      if (live == 0) continue;  // rejected by early Z (counted from the planes)
      const uint32_t killed = std::popcount(uint32_t(q.killed & q.live));
      if (killed) (fpk ? f.kills.fpk : f.kills.hsr) += killed;
      f.modelled_shaded -= std::min<uint64_t>(f.modelled_shaded, killed);
      if (killed == live) continue;  // the whole quad never shades: no reads, lights or blends
      ++f.quads;
      f.helpers += 4 - live;
      f.texels += q.texels, f.lights += q.lights, f.blend_ops += q.blend_ops, f.buffer_bytes += q.buffer_bytes;
    }
  };
  // Cost tiles that divide the raster tile lie inside one sink's raster tile, so sinks in parallel touch
  // disjoint cost tiles, each fed in the serial loop's quad order (the same sums, the same clamps).
  if (QuadStreamSink::kSide % g.tile_w == 0 && QuadStreamSink::kSide % g.tile_h == 0)
    tbb::parallel_for(size_t(0), sinks.size(), [&](size_t i) {
      if (sinks[i]) add_sink(sinks[i]);
    });
  else
    for (const QuadStreamSink* s : sinks)
      if (s) add_sink(s);
  for (FragTile& f : tiles) {
    if (!rule.early_z) {
      // Late Z only: the fragments that fail the test are shaded first.
      f.late_shaded = f.kills.early_z;
      f.modelled_shaded += f.late_shaded;
      f.kills.early_z = 0;
    }
  }
}

// The fast fidelity's shader buffer reads per cost tile (the rule is in buffer_demand/cost_buffers,
// model_common.cpp). Only when every buffer byte of the pass's quads came with an address; else the tiles
// keep zeros and the pass keeps the footprint rule. The first level is the texture cache's sets and ways
// (the detailed replay's L1, cold per cost tile). A set that receives no more distinct lines than it has
// ways never evicts, so its misses are exactly its distinct lines, whatever the order: the closed form
// (every fragment of a tile reading one light list is this case). Only a set that receives more needs
// the order: an access at LRU stack distance d (distinct other lines since its line's last read) misses
// when at least `ways` of those d lines share its set. Of the tile's D - 1 other lines, K = (its set's
// distinct lines) - 1 do, so with the d drawn at random among them that is a hypergeometric tail
// (the uniform set-conflict term of the texture L2, with the set's real occupancy: exactly 1 when every
// line in between is in the set, 0 when the set has no more lines than ways). These conflict misses go
// to L2 again: the pass keeps their mass by stack distance (`conflict`), costed once the share is known.
// For L2 the pass keeps, in
// cost-tile order, each tile's distinct lines in first-read order; a line an earlier tile read is a
// re-reference at the stack distance of that stream (`reuse`, sorted), costed once the L2 share is known.
// P(X >= w) for X ~ Hypergeometric(N, K, n): of n lines drawn without replacement from N, of which K lie
// in one set, at least w do.
double hypergeometric_tail(uint64_t N, uint64_t K, uint64_t n, uint32_t w) {
  if (K < w || n < w) return 0.0;
  if (n > N - K && n - (N - K) >= w) return 1.0;  // at least n - (N - K) of them are in the set
  // P(X = k) from P(X = lo), k rising by the pmf's ratio; lo = the smallest possible k.
  const uint64_t lo = n > N - K ? n - (N - K) : 0;
  auto lc = [](double a, double b) { return std::lgamma(a + 1) - std::lgamma(b + 1) - std::lgamma(a - b + 1); };
  double p = std::exp(lc(double(K), double(lo)) + lc(double(N - K), double(n - lo)) - lc(double(N), double(n)));
  double below = 0;
  for (uint64_t k = lo; k < w; ++k) {
    below += p;
    p *= double(K - k) * double(n - k) / (double(k + 1) * double(N - K - n + k + 1));
  }
  return std::clamp(1.0 - below, 0.0, 1.0);
}

// One first-level cache unit's buffer lines (a cost tile's runs of quad lines, or a compute chunk's
// lines as one run) through the fast rule: while no set of a cold cache gets more distinct lines than its
// ways each distinct line misses once; else every access by the set-conflict term of its stack distance.
struct LineSpan {
  const uint64_t* p;
  uint32_t n;
};
struct UnitLines {
  uint64_t accesses = 0, l1_misses = 0;
  std::vector<uint64_t> first;                          // distinct lines, first-read order
  std::vector<std::pair<uint32_t, double>> conflicts;   // (distance, miss probability)
};
void unit_buffer_lines(const LineSpan* runs, size_t nruns, uint64_t sets, uint32_t ways, UnitLines& u) {
  auto set_of = [&](uint64_t line) { return (line ^ (line >> 17)) & (sets - 1); };  // SetAssocCache's hash
  // Each line's first read (an open-addressing set of line + 1, grown at half load) and the distinct
  // lines per set. Neighbouring quads read the same lines, so most lookups find theirs at once, and a
  // run that repeats the unit's previous one (the same range) has no line to add.
  std::vector<uint64_t> seen(1024, 0);
  std::vector<uint32_t> per_set(sets, 0);
  std::vector<uint64_t>& first = u.first;
  auto slot = [&](uint64_t key) -> uint64_t& {
    const uint64_t mask = seen.size() - 1;
    uint64_t h = (key * 0x9E3779B97F4A7C15ull) >> 20;
    while (seen[h & mask] != 0 && seen[h & mask] != key) ++h;
    return seen[h & mask];
  };
  uint64_t n = 0;
  for (size_t r = 0; r < nruns; ++r) {
    n += runs[r].n;
    if (r > 0 && runs[r].p == runs[r - 1].p && runs[r].n == runs[r - 1].n) continue;
    for (uint32_t i = 0; i < runs[r].n; ++i) {
      const uint64_t line = runs[r].p[i];
      uint64_t& e = slot(line + 1);
      if (e) continue;
      e = line + 1;
      first.push_back(line);
      ++per_set[set_of(line)];
      if (2 * first.size() > seen.size()) {
        seen.assign(seen.size() * 2, 0);
        for (uint64_t l : first) slot(l + 1) = l + 1;
      }
    }
  }
  u.accesses = n;
  bool overflow = false;
  for (uint32_t d : per_set) overflow |= d > ways;
  if (!overflow) {
    u.l1_misses = first.size();
    return;
  }
  // Stack distances over the stream without the runs that repeat the unit's previous run (the same
  // range, at most kSeen / 2 distinct lines): in such a repeat each access is at distance (run length
  // - 1), and dropping it changes no other access's distance (the copy kept holds the same lines in
  // the same order, so every window that spans the repeats sees the same distinct lines).
  auto repeat = [&](size_t r) {
    return r > 0 && runs[r].p == runs[r - 1].p && runs[r].n == runs[r - 1].n && runs[r].n <= QuadBufferLines::kDistinctRun;
  };
  std::vector<uint64_t> stream;
  for (size_t r = 0; r < nruns; ++r)
    if (!repeat(r)) stream.insert(stream.end(), runs[r].p, runs[r].p + runs[r].n);
  const std::vector<uint32_t> d = stack_distances(stream);
  double misses = 0;
  std::unordered_map<uint64_t, double> tail;  // by (K, d): a unit has few set sizes and distances
  size_t at = 0;
  for (size_t r = 0; r < nruns; ++r) {
    const bool again = repeat(r);
    for (uint32_t i = 0; i < runs[r].n; ++i) {
      const uint64_t line = runs[r].p[i];
      const uint32_t dist = again ? runs[r].n - 1 : d[at++];
      const uint64_t set = set_of(line);
      if (dist == kColdDistance) {
        misses += 1.0;
      } else if (per_set[set] > ways) {
        const auto [it, fresh] = tail.try_emplace(uint64_t(per_set[set]) << 32 | dist, 0.0);
        if (fresh) it->second = hypergeometric_tail(first.size() - 1, per_set[set] - 1, dist, ways);
        const double p = it->second;
        if (p > 0) misses += p, u.conflicts.emplace_back(dist, p);
      }
    }
  }
  u.l1_misses = uint64_t(std::llround(misses));
}

// The units' conflict misses by distance, summed in unit order (the same sums for any thread count), and
// the stack distances of the re-references in the stream of the units' distinct lines, units in order.
void pass_buffer_lines(const std::vector<UnitLines>& units, std::vector<uint64_t>& new_lines, std::vector<uint32_t>& reuse,
                       std::vector<std::pair<uint32_t, uint64_t>>& conflict) {
  std::map<uint32_t, double> by_distance;
  for (const UnitLines& u : units)
    for (const auto& [dist, p] : u.conflicts) by_distance[dist] += p;
  for (const auto& [dist, p] : by_distance)
    if (const uint64_t w = uint64_t(std::llround(p * FragmentResult::kMissUnit))) conflict.emplace_back(dist, w);
  std::vector<uint64_t> pass;
  for (const UnitLines& u : units) pass.insert(pass.end(), u.first.begin(), u.first.end());
  const std::vector<uint32_t> d = stack_distances(pass);
  new_lines.assign(units.size(), 0);
  size_t at = 0;
  for (size_t t = 0; t < units.size(); ++t)
    for (size_t i = 0; i < units[t].first.size(); ++i, ++at)
      if (d[at] == kColdDistance) ++new_lines[t];
      else reuse.push_back(d[at]);
  std::sort(reuse.begin(), reuse.end());
}

uint64_t l1_sets(const TextureCacheShape& tex) {
  const uint32_t ways = std::max(1u, tex.ways);
  return std::bit_floor(std::max<uint64_t>(1, tex.bytes / std::max(1u, tex.line_bytes) / ways));
}

void add_buffer_lines(const CostGrid& g, const std::vector<QuadStreamSink*>& sinks, const TextureCacheShape& tex,
                      std::vector<FragTile>& tiles, std::vector<uint32_t>& reuse,
                      std::vector<std::pair<uint32_t, uint64_t>>& conflict) {
  uint64_t addressed = 0, counted = 0;
  for (const QuadStreamSink* s : sinks)
    if (s) addressed += s->buffer_lines().buffer_addressed_bytes;
  for (const FragTile& f : tiles) counted += f.functional_buffer_bytes;
  if (addressed == 0 || addressed != counted) return;
  // Each cost tile's runs of lines of the quads that ran, in the replay's order (a stable counting sort by
  // tile); a run is a quad's lines, a range shared by the quads that read the same list.
  std::vector<uint64_t> start(tiles.size() + 1, 0);
  auto for_each_run = [&](auto&& f) {
    for (const QuadStreamSink* s : sinks) {
      if (!s) continue;
      const QuadBufferLines& b = s->buffer_lines();
      for (const QuadBufferLines::BufferRun& r : b.buffer_runs) {
        const QuadRec& q = s->quads[r.quad];
        if (q.x >= g.width || q.y >= g.height || !q.shaded() || r.end == r.begin) continue;
        f(g.tile_of(q.x, q.y), LineSpan{b.buffer_line.data() + r.begin, r.end - r.begin});
      }
    }
  };
  for_each_run([&](uint32_t t, LineSpan) { ++start[t + 1]; });
  for (size_t t = 0; t < tiles.size(); ++t) start[t + 1] += start[t];
  std::vector<LineSpan> spans(start.back());
  {
    std::vector<uint64_t> at(start.begin(), start.end() - 1);
    for_each_run([&](uint32_t t, LineSpan r) { spans[at[t]++] = r; });
  }
  const uint32_t ways = std::max(1u, tex.ways);
  const uint64_t sets = l1_sets(tex);
  std::vector<UnitLines> units(tiles.size());
  tbb::parallel_for(size_t(0), tiles.size(), [&](size_t t) {
    if (start[t + 1] == start[t]) return;
    unit_buffer_lines(spans.data() + start[t], start[t + 1] - start[t], sets, ways, units[t]);
    FragTile& f = tiles[t];
    f.buffer_lines = units[t].accesses;
    f.buffer_distinct_lines = units[t].first.size();
    f.buffer_l1_misses = units[t].l1_misses;
  });
  std::vector<uint64_t> new_lines;
  pass_buffer_lines(units, new_lines, reuse, conflict);
  for (size_t t = 0; t < tiles.size(); ++t) {
    tiles[t].buffer_addressed_bytes = tiles[t].functional_buffer_bytes;
    tiles[t].buffer_new_lines = new_lines[t];
  }
}

std::unique_ptr<TileTexture> make_cache(const TextureCacheShape& s) {
  if (s.detailed) return std::make_unique<TileTextureCache>(s.bytes, s.line_bytes, s.ways);
  return std::make_unique<TileTextureFootprint>(s.bytes, s.line_bytes, s.ways);
}

}  // namespace

FragmentResult resolve_fragments(const CostGrid& g, const PixelCounts* px, const std::vector<QuadStreamSink*>& sinks,
                                 const HsrRule& rule, const TextureCacheShape& tex) {
  FragmentResult out;
  out.tiles.assign(g.tiles(), FragTile{});
  if (!px || px->rasterized.empty()) return out;
  if (rule.lrz) apply_lrz(g, sinks, rule.lrz_block_px);
  pixel_counts(g, *px, rule, out.tiles);
  for (FragTile& f : out.tiles) f.modelled_shaded = f.shaded;

  add_quads(g, sinks, rule, nullptr, out.tiles);
  // The detailed and sampled fidelities replay buffer reads access by access (buffer_demand).
  if (!tex.detailed && !tex.detailed_tiles) add_buffer_lines(g, sinks, tex, out.tiles, out.buffer_reuse_lines, out.buffer_conflict_misses);

  // Cache domains in (tile, block row, block column) order, each a cold texture cache over the reads of
  // its quads that still ran, in submission order.
  struct DomainRef {
    uint64_t key;
    const QuadStreamSink* sink;
    uint32_t index;
  };
  std::vector<DomainRef> refs;
  std::vector<std::vector<std::vector<uint32_t>>> members(sinks.size());  // sink -> domain -> quads
  tbb::parallel_for(size_t(0), sinks.size(), [&](size_t si) {  // each sink's lists by one task
    const QuadStreamSink* s = sinks[si];
    if (!s) return;
    members[si].resize(s->domains.size());
    for (uint32_t qi = 0; qi < s->quads.size(); ++qi) {
      const QuadRec& q = s->quads[qi];
      if (!q.shaded()) continue;
      members[si][q.domain].push_back(qi);
    }
  });
  for (size_t si = 0; si < sinks.size(); ++si) {
    const QuadStreamSink* s = sinks[si];
    if (!s) continue;
    for (uint32_t d = 0; d < s->domains.size(); ++d) refs.push_back({s->domains[d].key, s, d});
  }
  std::vector<size_t> sink_of;
  sink_of.reserve(refs.size());
  {
    size_t si = 0;
    for (const DomainRef& r : refs) {
      while (sinks[si] != r.sink) ++si;
      sink_of.push_back(si);
    }
  }
  std::vector<size_t> order(refs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return refs[a].key < refs[b].key; });
  out.domains.resize(refs.size());
  out.domain_tiles.resize(refs.size());
  if (tex.detailed_tiles) out.detailed_domains.resize(refs.size());
  TextureCacheShape detailed_shape = tex;
  detailed_shape.detailed = true;
  tbb::enumerable_thread_specific<std::unique_ptr<TileTexture>> caches([&] { return make_cache(tex); });
  tbb::enumerable_thread_specific<std::unique_ptr<TileTexture>> detailed_caches([&] { return make_cache(detailed_shape); });
  const int shift = std::countr_zero(std::bit_floor(tex.line_bytes));
  tbb::parallel_for(size_t(0), order.size(), [&](size_t k) {
    const DomainRef& r = refs[order[k]];
    const uint32_t tile = uint32_t(r.key >> 32);
    out.domain_tiles[k] = tile;
    std::unique_ptr<TileTexture>& cache = caches.local();
    cache->reset();
    TileTexture* second = nullptr;
    if (tex.detailed_tiles && tile < tex.detailed_tiles->size() && (*tex.detailed_tiles)[tile]) {
      second = detailed_caches.local().get();
      second->reset();
    }
    // The fast footprint alone takes the quads' line numbers as they are (the same walk as on_texels).
    TileTextureFootprint* fast = !tex.detailed && !second ? static_cast<TileTextureFootprint*>(cache.get()) : nullptr;
    std::vector<uint64_t> addr;
    uint64_t collapsed = 0, bytes = 0;
    for (uint32_t qi : members[sink_of[order[k]]][r.index]) {
      const QuadRec& q = r.sink->quads[qi];
      const uint32_t n = q.line_end - q.line_begin;
      if (fast) {
        if (r.sink->wide) fast->on_lines(r.sink->wide_lines.data() + q.line_begin, n);
        else fast->on_lines(r.sink->lines.data() + q.line_begin, n);
      } else {
        addr.clear();
        for (uint32_t i = q.line_begin; i < q.line_end; ++i) addr.push_back(r.sink->line(i) << shift);
        cache->on_texels(addr.data(), uint32_t(addr.size()), 0);
        if (second) second->on_texels(addr.data(), uint32_t(addr.size()), 0);
      }
      collapsed += q.texels - n;  // repeats of one line inside a quad: hits
      bytes += q.texel_bytes;
    }
    auto fill = [&](TextureMisses& m, const TileTexture& c) {
      m.stats = c.stats;
      m.stats.accesses += collapsed;
      m.stats.hits += collapsed;
      m.bytes_read = bytes;
      m.miss_addresses = c.miss_addresses;
    };
    fill(out.domains[k], *cache);
    if (second) fill(out.detailed_domains[k], *second);
  });
  return out;
}

SubsetFragments resolve_epoch_fragments(const CostGrid& g, const std::vector<QuadStreamSink*>& sinks, const HsrRule& rule,
                                       const std::vector<uint8_t>& epochs) {
  SubsetFragments out;
  out.tiles.assign(g.tiles(), FragTile{});
  PixelCounts& px = out.pixels;
  px.width = g.width, px.height = g.height;
  const size_t n = size_t(g.width) * g.height;
  px.rasterized.assign(n, 0), px.depth_passed.assign(n, 0), px.shaded.assign(n, 0);
  // The planes of these subpasses from their quads: a covered lane is a rasterized fragment, a live lane
  // one that passed early depth and was shaded (one thread per sink: sinks cover disjoint raster tiles).
  tbb::parallel_for(size_t(0), sinks.size(), [&](size_t si) {
    const QuadStreamSink* s = sinks[si];
    if (!s) return;
    for (const QuadRec& q : s->quads) {
      if (q.epoch >= epochs.size() || !epochs[q.epoch]) continue;
      for (uint32_t lane = 0; lane < 4; ++lane) {
        const uint32_t x = q.x + (lane & 1), y = q.y + (lane >> 1);
        if (x >= g.width || y >= g.height || !((q.covered >> lane) & 1)) continue;
        const size_t i = size_t(y) * g.width + x;
        ++px.rasterized[i];
        if ((q.live >> lane) & 1) ++px.depth_passed[i], ++px.shaded[i];
      }
    }
  });
  pixel_counts(g, px, rule, out.tiles);
  for (FragTile& f : out.tiles) f.modelled_shaded = f.shaded;
  add_quads(g, sinks, rule, &epochs, out.tiles);
  return out;
}

ComputeBufferLines compute_buffer_lines(const std::vector<const std::vector<uint64_t>*>& units, const TextureCacheShape& tex) {
  ComputeBufferLines out;
  const uint32_t ways = std::max(1u, tex.ways);
  const uint64_t sets = l1_sets(tex);
  std::vector<UnitLines> lines(units.size());
  tbb::parallel_for(size_t(0), units.size(), [&](size_t u) {
    if (!units[u] || units[u]->empty()) return;
    const LineSpan run{units[u]->data(), uint32_t(units[u]->size())};
    unit_buffer_lines(&run, 1, sets, ways, lines[u]);
  });
  for (const UnitLines& u : lines) out.l1_misses += u.l1_misses;
  std::vector<uint64_t> new_lines;
  pass_buffer_lines(lines, new_lines, out.reuse_lines, out.conflict_misses);
  for (uint64_t n : new_lines) out.new_lines += n;
  return out;
}

}  // namespace tessera::arch
