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
#include <string>
#include <utility>
#include <vector>

namespace tessera {

class FastInputs {
 public:
  enum class Mode { Record, Replay };
  explicit FastInputs(Mode m, std::string source = {}) : mode_(m), source_(std::move(source)) {}
  Mode mode() const { return mode_; }
  const std::string& source() const { return source_; }  // the file, for error messages

  // Recording: pass = the pass's ordinal in the run (begin_pass calls so far). Two architectures with the
  // same key compute the same inputs, so the first is kept.
  void put(uint64_t pass, const std::string& key, std::vector<uint8_t> blob) {
    std::lock_guard<std::mutex> lock(m_);
    items_.emplace(std::make_pair(pass, key), std::move(blob));
  }
  const std::vector<uint8_t>* find(uint64_t pass, const std::string& key) const {
    std::lock_guard<std::mutex> lock(m_);
    auto it = items_.find({pass, key});
    return it == items_.end() ? nullptr : &it->second;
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
  // In (pass, key) order: the file's section is deterministic.
  const std::map<std::pair<uint64_t, std::string>, std::vector<uint8_t>>& items() const { return items_; }
  void add_loaded(uint64_t pass, std::string key, std::vector<uint8_t> blob) { items_[{pass, std::move(key)}] = std::move(blob); }

 private:
  Mode mode_;
  std::string source_;
  mutable std::mutex m_;
  std::map<std::pair<uint64_t, std::string>, std::vector<uint8_t>> items_;
  std::set<uint64_t> need_;
};

}  // namespace tessera
