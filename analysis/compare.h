// Side-by-side architecture comparison: given several architectures' stats (name -> stats.json-like
// object with "passes": [{"name", architecture counters...}] and "frame"), writes compare.csv and
// compare.md with one row per pass and the frame, and per architecture the columns cycles, time_ms,
// bottleneck, dram_bytes (read + write), dram_read_bytes, dram_write_bytes, energy_pj_dram.
#pragma once
#include <map>
#include <nlohmann/json.hpp>
#include <string>

namespace tessera {

// Rows in the order of the first architecture's passes, then passes only others have, then "frame".
// Writes to temporary names and renames, so a failure leaves no half-written file.
void write_arch_comparison(const std::map<std::string, nlohmann::json>& stats_by_arch, const std::string& out_dir);

}  // namespace tessera
