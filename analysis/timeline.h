// timeline.json: a run's frames on one architecture in the Chrome trace-event format (the JSON object form
// with "traceEvents", which Perfetto and chrome://tracing open). Times are microseconds from the start of
// the first frame, frames one after another. One process per architecture; its threads are the tracks:
//   1 "passes"            one slice per pass, dur = the pass's time_ms x 1000 (exactly)
//   2 "geometry/binning"  the binning phase of a tiler's render pass (TBR/TBDR)
//   3 "fragment"          render-pass work after binning (IMR and direct passes: the whole pass)
//   4 "compute"           compute passes
//   5 "DRAM"              per pass, the time DRAM is busy with its bytes (from the pass's start)
//   0 "frames"            one slice per frame
// Counter tracks ("C"): "dram_bandwidth" (GB/s averaged over each pass) and "tile_memory"
// (peak_occupancy_bytes of each pass's tile). docs/report.md describes the file.
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace tessera {

struct TimelinePass {
  std::string name, kind, mode;  // kind: geometry|fullscreen|compute; mode: the model's render_mode
  double time_ms = 0.0;          // the pass's time_ms in stats.json
  double binning_ms = 0.0;       // of that, the phase before fragment work (0: none)
  double dram_busy_ms = 0.0;     // DRAM busy time for the pass's bytes (clamped to time_ms)
  uint64_t dram_bytes = 0;       // read + write
  uint64_t tile_memory_bytes = 0;  // peak tile occupancy (0 on IMR and direct passes)
};

struct TimelineFrame {
  int frame = 0;
  std::vector<TimelinePass> passes;
};

// Thread ids of the tracks above.
enum TimelineTrack : int { kTrackFrames = 0, kTrackPasses = 1, kTrackBinning = 2, kTrackFragment = 3, kTrackCompute = 4, kTrackDram = 5 };

nlohmann::json timeline_json(const std::string& arch, const std::vector<TimelineFrame>& frames);

}  // namespace tessera
