// The fast fidelity's per-pass inputs that come from the tile streams (docs/fidelity.md, "Fast inputs"):
// a render pass's fragment result (per cost tile counts with the HSR rule's kills, each cache domain's
// direct-mapped filter misses) and a compute pass's per-chunk filter misses. A recording run's fast models
// put what they computed, under a key naming every parameter it depends on (the cost grid, the HSR rule,
// the texture cache's size and line); `tessera recost --fidelity fast` reads them back, so it replays no
// quad or texel. A model whose key is missing for a pass asks for the streams of that pass.
//
// Header-only and free of arch types so the .tsev reader and writer (traces/) can own it without linking
// the models; the blobs' encoding is the models' (arch/fast_inputs.cpp).
#pragma once
#include <cstdint>
#include <map>
#include <mutex>
#include <set>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace tessera {

// Where a render/v4 or compute/v3 blob's miss addresses start, and per texture cache (in recorded
// order) how many there are: a model that needs only the counts never decodes them.
struct DeferredMisses {
  size_t at = 0;
  std::vector<uint64_t> counts;
};

class FastInputs {
 public:
  enum class Mode { Record, Replay };
  // A recorded blob as a model reads it: in a replay it points into the reader's memory (the mapped file
  // for version 5, whose fast inputs are stored as they are, or the inflated section), not a copy.
  using Blob = std::span<const uint8_t>;
  explicit FastInputs(Mode m, std::string source = {}) : mode_(m), source_(std::move(source)) {}
  Mode mode() const { return mode_; }
  const std::string& source() const { return source_; }  // the file, for error messages

  // Recording: pass = the pass's ordinal in the run (begin_pass calls so far). Two architectures with the
  // same key compute the same inputs, so the first is kept.
  void put(uint64_t pass, const std::string& key, std::vector<uint8_t> blob) {
    std::lock_guard<std::mutex> lock(m_);
    items_.emplace(std::make_pair(pass, key), std::move(blob));
  }
  // Replay: the loaded blob of (pass, key), or nullptr.
  const Blob* find(uint64_t pass, const std::string& key) const {
    std::lock_guard<std::mutex> lock(m_);
    auto it = loaded_.find({pass, key});
    return it == loaded_.end() ? nullptr : &it->second;
  }
  // Replay: whether any pass has a blob under `key`.
  bool has_key(const std::string& key) const {
    std::lock_guard<std::mutex> lock(m_);
    for (const auto& item : loaded_)
      if (item.first.second == key) return true;
    return false;
  }
  // Replay: a model that cannot use recorded inputs for `pass` needs its tile streams.
  void need_streams(uint64_t pass) {
    std::lock_guard<std::mutex> lock(m_);
    need_.insert(pass);
  }
  bool streams_needed(uint64_t pass) const {
    std::lock_guard<std::mutex> lock(m_);
    return need_.count(pass) != 0;
  }
  // Recording, in (pass, key) order: the file's section is deterministic.
  const std::map<std::pair<uint64_t, std::string>, std::vector<uint8_t>>& items() const { return items_; }
  // Replay: `blob` must outlive this object (the reader's mapping or inflated section).
  void add_loaded(uint64_t pass, std::string key, Blob blob) { loaded_[{pass, std::move(key)}] = blob; }

 private:
  Mode mode_;
  std::string source_;
  mutable std::mutex m_;
  std::map<std::pair<uint64_t, std::string>, std::vector<uint8_t>> items_;
  std::map<std::pair<uint64_t, std::string>, Blob> loaded_;
  std::set<uint64_t> need_;
};

}  // namespace tessera
