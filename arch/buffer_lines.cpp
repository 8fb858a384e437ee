// Shader buffer lines per quad (QuadBufferLines) and their one list per raster tile and line size for
// every model of a run (BufferLineShare). See buffer_lines.h and docs/arch-models.md ("Fast, by lines").
#include "buffer_lines.h"

#include <algorithm>
#include <cstring>

namespace tessera {

void QuadBufferLines::begin(int line_shift) {
  shift_ = line_shift;
  cur_ = -1;
  buffer_runs.clear();
  buffer_line.clear();
  buffer_addressed_bytes = 0;
  quad_begin_ = 0;
  have_last_ = matching_ = false;
  last_calls_.clear(), calls_now_.clear();
}

// The closing quad's lines, when they equal the previous run's, become a reference to that run's range.
void QuadBufferLines::close_run() {
  const size_t n = buffer_runs.size();
  if (n < 2 || buffer_runs[n - 1].begin != quad_begin_ || buffer_runs[n - 1].quad != uint32_t(cur_)) return;
  BufferRun& r = buffer_runs[n - 1];
  const BufferRun& p = buffer_runs[n - 2];
  r.end = uint32_t(buffer_line.size());
  const size_t len = r.end - r.begin;
  if (len != p.end - p.begin || std::memcmp(buffer_line.data() + r.begin, buffer_line.data() + p.begin, len * sizeof(uint64_t)))
    return;
  buffer_line.resize(r.begin);
  r.begin = p.begin, r.end = p.end;
}

void QuadBufferLines::on_quad(int32_t quad) {
  if (cur_ >= 0) close_quad();
  cur_ = quad;
  matched_ = 0;
  calls_now_.clear();
  matching_ = have_last_;
  if (!matching_) start_quad();
}

// The open quad's look-up state, from an empty list (quad_begin_ is where its lines will start).
void QuadBufferLines::start_quad() {
  quad_begin_ = buffer_line.size();
  replay_ = 0;
  hashed_ = 0;
  track_ = !buffer_runs.empty();
  if (track_) prev_begin_ = buffer_runs.back().begin, prev_len_ = buffer_runs.back().end - buffer_runs.back().begin;
  call_count_ = 0;
  if (++stamp_ == 0) std::fill(seen_stamp_.begin(), seen_stamp_.end(), 0u), stamp_ = 1;
}

// The open quad's calls so far equal the first `matched_` of the quad that made the last run, so its lines
// so far are the first lines those calls gave that run: copied, they are the quad's kept lines, a prefix
// of the previous run's (the state start_quad sets up: the hash is filled from the kept lines when a
// look-up needs it; the calls seen are only a short cut and start empty).
void QuadBufferLines::diverge() {
  matching_ = false;
  start_quad();
  if (matched_ == 0) return;
  const BufferRun last = buffer_runs.back();
  const uint32_t n = last_calls_.lines_after[matched_ - 1];
  if (buffer_line.capacity() - buffer_line.size() < n)
    buffer_line.reserve(std::max<size_t>(2 * buffer_line.capacity(), buffer_line.size() + n + 4096));
  const size_t at = buffer_line.size();
  buffer_line.resize(at + n);
  std::memcpy(buffer_line.data() + at, buffer_line.data() + last.begin, size_t(n) * sizeof(uint64_t));
  buffer_runs.push_back({uint32_t(cur_), uint32_t(at), uint32_t(at + n)});
  for (uint32_t i = 0; i < matched_; ++i) {
    const Call& c = last_calls_.calls[i];
    calls_now_.add(last_calls_.addresses.data() + c.begin, c.count, c.bytes);
    calls_now_.lines_after.push_back(last_calls_.lines_after[i]);
  }
}

void QuadBufferLines::close_quad() {
  if (matching_) {
    if (matched_ == 0) return;  // no reads: no run
    if (matched_ == last_calls_.calls.size()) {
      // The same calls: the same lines, so the range of the last run (as close_run would find).
      const BufferRun last = buffer_runs.back();
      buffer_runs.push_back({uint32_t(cur_), last.begin, last.end});
      return;
    }
    diverge();  // a prefix of them only
  }
  close_run();
  if (!calls_now_.calls.empty()) std::swap(last_calls_, calls_now_), have_last_ = true;  // it made the last run
}

void QuadBufferLines::end_subpass() {
  if (cur_ >= 0) close_quad();
  cur_ = -1;
}

void QuadBufferLines::on_buffer_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes) {
  // Reads outside a quad (none in render passes) stay unaddressed: the pass then keeps the footprint rule.
  if (cur_ < 0 || bytes == 0 || count == 0) return;
  buffer_addressed_bytes += uint64_t(count) * bytes;
  if (matching_) {
    if (matched_ < last_calls_.calls.size() && last_calls_.same(matched_, addresses, count, bytes)) {
      ++matched_;
      return;
    }
    diverge();
  }
  calls_now_.add(addresses, count, bytes);
  add_reads(addresses, count, bytes);
  calls_now_.lines_after.push_back(uint32_t(buffer_line.size() - quad_begin_));
}

void QuadBufferLines::add_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes) {
  if (seen_line_.empty()) seen_line_.assign(kSeen, 0), seen_stamp_.assign(kSeen, 0), seen_pos_.assign(kSeen, 0);
  const uint32_t quad = uint32_t(cur_);
  if (buffer_runs.empty() || buffer_runs.back().quad != quad || buffer_runs.back().begin != quad_begin_)
    buffer_runs.push_back({quad, uint32_t(quad_begin_), uint32_t(quad_begin_)});
  if (buffer_line.capacity() - buffer_line.size() < size_t(count) * 4 + 64)
    buffer_line.reserve(std::max<size_t>(2 * buffer_line.capacity(), buffer_line.size() + size_t(count) * 4 + 4096));
  const uint64_t* kept = buffer_line.data() + quad_begin_;  // stable: no reallocation below
  const uint64_t* prev = buffer_line.data() + prev_begin_;
  size_t n = buffer_line.size() - quad_begin_;
  if (n < kSeen / 2) {
    for (uint32_t c = 0; c < call_count_; ++c) {
      const Call& k = calls_[c];
      if (calls_now_.equals(k, addresses, count, bytes)) return;
    }
    // This call is the last of calls_now_ (on_buffer_reads added it): the short cut reads its copy there.
    if (call_count_ < kCalls && count <= kCallAddresses) calls_[call_count_++] = {calls_now_.calls.back().begin, count, bytes};
  }
  for (uint32_t i = 0; i < count; ++i) {
    const uint64_t first = addresses[i] >> shift_, last = (addresses[i] + bytes - 1) >> shift_;
    for (uint64_t line = first; line <= last; ++line) {
      // Once per quad: a quad's lanes read the same records (a light loop's lines for every lane).
      // Beyond half the table, lines are kept as they come (a repeat is then an L1 hit anyway).
      if (n < kSeen / 2) {
        // The line just kept again (4-B gathers of neighbouring lights share a line): already seen.
        if (n > 0 && kept[n - 1] == line) continue;
        // A kept line is a repeat whatever the hash says: the next one of the kept list, or its first.
        if (replay_ < n && kept[replay_] == line) {
          ++replay_;
          continue;
        }
        if (n > 0 && kept[0] == line) {
          replay_ = 1;
          continue;
        }
        // The kept lines are the previous run's first n, all distinct: its next one is not among them.
        if (track_ && n < prev_len_ && prev[n] == line) goto keep;
        for (; hashed_ < n; ++hashed_) {
          uint32_t h = uint32_t((kept[hashed_] * 0x9E3779B97F4A7C15ull) >> 54);
          while (seen_stamp_[h] == stamp_) h = (h + 1) & (kSeen - 1);
          seen_stamp_[h] = stamp_, seen_line_[h] = kept[hashed_], seen_pos_[h] = hashed_;
        }
        {  // a block: the `goto keep` above must not jump over these initialisations
          uint32_t h = uint32_t((line * 0x9E3779B97F4A7C15ull) >> 54);
          bool found = false;
          while (seen_stamp_[h] == stamp_) {
            if (seen_line_[h] == line) {
              found = true;
              break;
            }
            h = (h + 1) & (kSeen - 1);
          }
          if (found) {
            replay_ = seen_pos_[h] + 1;
            continue;
          }
          seen_stamp_[h] = stamp_, seen_line_[h] = line, seen_pos_[h] = uint32_t(n);
          hashed_ = uint32_t(n) + 1;
          track_ = false;
        }
      }
    keep:
      if (buffer_line.size() == buffer_line.capacity()) {
        buffer_line.reserve(2 * buffer_line.capacity());
        kept = buffer_line.data() + quad_begin_;
        prev = buffer_line.data() + prev_begin_;
      }
      buffer_line.push_back(line);
      ++n;
    }
  }
  buffer_runs.back().end = uint32_t(buffer_line.size());
}

void BufferLineShare::begin_pass(const RenderPassDesc&) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++pass_;
}

QuadBufferLines* BufferLineShare::lines(uint32_t tile, int line_shift, bool& collect) {
  std::lock_guard<std::mutex> lock(mutex_);
  collect = true;
  if (pass_ == 0) return nullptr;  // not in the fan-out (no pass seen): every sink keeps its own
  if (tiles_.size() <= tile) tiles_.resize(size_t(tile) + 1);
  std::vector<Entry>& entries = tiles_[tile];
  auto it = std::find_if(entries.begin(), entries.end(), [&](const Entry& e) { return e.shift == line_shift; });
  if (it == entries.end()) {
    entries.push_back({line_shift, 0, std::make_unique<QuadBufferLines>()});
    it = entries.end() - 1;
  }
  collect = it->pass != pass_;
  if (collect) {
    it->pass = pass_;
    it->lines->begin(line_shift);
  }
  return it->lines.get();
}

}  // namespace tessera
