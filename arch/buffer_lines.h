// Shader buffer reads of a render pass's quads, as lines: each quad's distinct lines once, in first-read
// order (QuadBufferLines), and one such list per raster tile and line size shared by every architecture
// model of a run (BufferLineShare): the models see the same quads in the same order, so their lists at
// one line size are equal, and collecting them once per model cost the fast fidelity most of its frame.
#pragma once
#include <cstdint>
#include <cstring>
#include <memory>
#include <mutex>
#include <vector>

#include "sim/device.h"

namespace tessera {

// One sink's shader buffer writes (a raster tile's or a compute chunk's, every quad's, killed ones too:
// the functional counters count them all): the lines (2^shift bytes) they touch in write order, a line
// equal to the previous one left out (it is dirty already), and the bytes they came with.
struct BufferWriteLines {
  int shift = 6;
  std::vector<uint64_t> lines;
  uint64_t addressed_bytes = 0;
  void clear() {
    lines.clear();
    addressed_bytes = 0;
  }
  void add(const uint64_t* addresses, uint32_t count, uint32_t bytes) {
    addressed_bytes += uint64_t(count) * bytes;
    for (uint32_t k = 0; k < count; ++k)
      for (uint64_t l = addresses[k] >> shift; l <= (addresses[k] + bytes - 1) >> shift; ++l)
        if (lines.empty() || lines.back() != l) lines.push_back(l);
  }
};

// One raster tile's buffer lines (2^line_shift bytes) per quad, beside the quad records of its sinks:
// quads are numbered in on_quad order, so a run's `quad` indexes every sink's `quads` of that tile.
// Stored as runs: a quad's lines are a range of `buffer_line`, and a quad whose lines equal the previous
// run's shares that run's range (neighbouring quads read the same light list), so the lines of a frame's
// quads are stored about once per list instead of once per quad.
class QuadBufferLines {
 public:
  void begin(int line_shift);  // a new pass: empty
  // The next quad: its index, or -1 for one no reads follow (early Z rejected it whole).
  void on_quad(int32_t quad);
  void on_buffer_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes);
  void end_subpass();  // the tile's subpass ended: no quad is open
  int line_shift() const { return shift_; }

  struct BufferRun {
    uint32_t quad = 0;
    uint32_t begin = 0, end = 0;  // its lines: buffer_line[begin, end)
  };
  std::vector<BufferRun> buffer_runs;  // in quad order, one per quad with buffer lines
  static constexpr uint32_t kDistinctRun = 512;  // a run of at most this many lines has no line twice (kSeen / 2)
  std::vector<uint64_t> buffer_line;
  // Every (quad, line) pair in quad order, as detailed and fast read them.
  template <class F> void for_each_buffer_line(F&& f) const {
    for (const BufferRun& r : buffer_runs)
      for (uint32_t k = r.begin; k < r.end; ++k) f(r.quad, buffer_line[k]);
  }
  uint64_t buffer_addressed_bytes = 0;  // bytes reported with an address (all quads; reads outside one: none)

 private:
  struct Call {
    uint32_t begin, count, bytes;  // its addresses: [begin, begin + count) of its list
  };
  // A quad's reads as calls (addresses, count, bytes), in order.
  struct Calls {
    std::vector<Call> calls;
    std::vector<uint64_t> addresses;
    std::vector<uint32_t> lines_after;  // the quad's lines after each call
    void clear() { calls.clear(), addresses.clear(), lines_after.clear(); }
    void add(const uint64_t* a, uint32_t count, uint32_t bytes) {
      calls.push_back({uint32_t(addresses.size()), count, bytes});
      addresses.insert(addresses.end(), a, a + count);
    }
    // Whether call `c` (its addresses in this list) is the call (a, count, bytes).
    bool equals(const Call& c, const uint64_t* a, uint32_t count, uint32_t bytes) const {
      return c.count == count && c.bytes == bytes && addresses[c.begin] == a[0] &&
             !std::memcmp(addresses.data() + c.begin, a, size_t(count) * sizeof(uint64_t));
    }
    bool same(size_t i, const uint64_t* a, uint32_t count, uint32_t bytes) const { return equals(calls[i], a, count, bytes); }
  };
  void add_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes);
  void start_quad();
  void close_quad();
  void diverge();
  void close_run();
  int shift_ = 6;
  // A quad's lines are a function of its calls alone (from an empty list), so a quad whose calls equal
  // those of the quad that made the last run has that run's lines: `last_calls_` are that quad's calls,
  // and while the open quad's calls match them (`matched_` so far) nothing else is done. At the first
  // call that differs, the lines those calls gave the last run (a prefix of its lines) are copied in,
  // then the quad goes on as any other, its calls kept in `calls_now_` to compare the next quads with.
  Calls last_calls_, calls_now_;
  bool have_last_ = false;  // last_calls_ made buffer_runs.back()
  bool matching_ = false;
  uint32_t matched_ = 0;
  int32_t cur_ = -1;
  size_t quad_begin_ = 0;  // the current quad's first entry in buffer_line
  // The current quad's buffer lines so far (open addressing, entries valid when their stamp is the quad's).
  static constexpr uint32_t kSeen = 2 * kDistinctRun;
  std::vector<uint64_t> seen_line_;
  std::vector<uint32_t> seen_stamp_;
  std::vector<uint32_t> seen_pos_;  // the line's position in the quad's kept lines
  uint32_t stamp_ = 0;
  // The kept line expected next when the quad's lanes read its lines again in the same order (each lane
  // of a light loop reads the list the first lane did): a match is a repeat without the hash.
  uint32_t replay_ = 0;
  // While the quad's kept lines are a prefix of the previous run's (a neighbour reading the same list),
  // the next line of that run is new without a look-up; the hash then gets the kept lines only when a
  // look-up needs them (`hashed_`: how many of them it holds).
  bool track_ = false;
  uint32_t prev_begin_ = 0, prev_len_ = 0, hashed_ = 0;
  // The quad's first calls (each lane repeats the first lane's calls): a call equal to one of them, while
  // every kept line is still in the hash, adds no line (each line of that call was kept or found then).
  static constexpr uint32_t kCalls = 8, kCallAddresses = 256;
  Call calls_[kCalls];  // their addresses in calls_now_
  uint32_t call_count_ = 0;
};

// The lists of one run's render passes, per (raster tile, line size), for the quad sinks of every model
// attached to it (ArchModel::share_buffer_lines). The first sink of a pass to ask for a (tile, line size)
// fills the list; the others read it at the pass end. It is an observer only to learn where passes begin
// (add it to the fan-out the models are in): a list is kept until the next pass begins, after every
// model's end_pass. Before its first begin_pass it shares nothing (lines() returns null).
class BufferLineShare final : public PipelineObserver {
 public:
  void begin_pass(const RenderPassDesc&) override;
  // The list of raster tile `tile` at 2^line_shift-byte lines for the current pass; `collect` is set when
  // the caller is the first to ask in this pass (it then fills the list, which is emptied now).
  QuadBufferLines* lines(uint32_t tile, int line_shift, bool& collect);

 private:
  struct Entry {
    int shift = 0;
    uint64_t pass = 0;  // the pass it was last filled in
    std::unique_ptr<QuadBufferLines> lines;
  };
  std::mutex mutex_;
  std::vector<std::vector<Entry>> tiles_;  // per raster tile, one entry per line size asked for
  uint64_t pass_ = 0;                      // passes begun
};

}  // namespace tessera
