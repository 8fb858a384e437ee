#include "timeline.h"

#include <algorithm>

namespace tessera {

nlohmann::json timeline_json(const std::string& arch, const std::vector<TimelineFrame>& frames) {
  const int pid = 1;
  nlohmann::json ev = nlohmann::json::array();
  ev.push_back({{"name", "process_name"}, {"ph", "M"}, {"pid", pid}, {"tid", 0}, {"args", {{"name", arch}}}});
  const std::pair<int, const char*> tracks[] = {{kTrackFrames, "frames"},   {kTrackPasses, "passes"},
                                                {kTrackBinning, "geometry/binning"}, {kTrackFragment, "fragment"},
                                                {kTrackCompute, "compute"}, {kTrackDram, "DRAM"}};
  for (const auto& [tid, name] : tracks) {
    ev.push_back({{"name", "thread_name"}, {"ph", "M"}, {"pid", pid}, {"tid", tid}, {"args", {{"name", name}}}});
    ev.push_back({{"name", "thread_sort_index"}, {"ph", "M"}, {"pid", pid}, {"tid", tid}, {"args", {{"sort_index", tid}}}});
  }
  auto slice = [&](const std::string& name, const char* cat, int tid, double ts, double dur, nlohmann::json args) {
    ev.push_back({{"name", name}, {"cat", cat}, {"ph", "X"}, {"ts", ts}, {"dur", dur}, {"pid", pid}, {"tid", tid},
                  {"args", std::move(args)}});
  };
  auto counter = [&](const char* name, double ts, const char* key, double value) {
    ev.push_back({{"name", name}, {"ph", "C"}, {"ts", ts}, {"pid", pid}, {"tid", 0}, {"args", {{key, value}}}});
  };
  double t = 0.0;  // microseconds
  for (const TimelineFrame& f : frames) {
    const double frame_start = t;
    for (const TimelinePass& p : f.passes) {
      const double dur = p.time_ms * 1000.0;
      const double end = t + dur;
      slice(p.name, "pass", kTrackPasses, t, dur,
            {{"frame", f.frame}, {"kind", p.kind}, {"render_mode", p.mode}, {"time_ms", p.time_ms}, {"dram_bytes", p.dram_bytes}});
      if (p.kind == "compute") {
        slice(p.name, "compute", kTrackCompute, t, dur, {{"frame", f.frame}});
      } else {
        // Phases end where the pass ends; the fragment phase's duration is what remains after binning.
        const double bin = std::clamp(p.binning_ms * 1000.0, 0.0, dur);
        if (bin > 0.0) slice(p.name + " (binning)", "binning", kTrackBinning, t, bin, {{"frame", f.frame}});
        if (bin < dur) slice(p.name, "fragment", kTrackFragment, t + bin, end - (t + bin), {{"frame", f.frame}});
      }
      const double busy = std::clamp(p.dram_busy_ms * 1000.0, 0.0, dur);
      if (busy > 0.0) slice(p.name + " (DRAM)", "dram", kTrackDram, t, busy, {{"frame", f.frame}, {"dram_bytes", p.dram_bytes}});
      // bytes per microsecond / 1000 = GB/s
      counter("dram_bandwidth", t, "GB/s", dur > 0.0 ? double(p.dram_bytes) / dur / 1000.0 : 0.0);
      counter("tile_memory", t, "peak_occupancy_bytes", double(p.tile_memory_bytes));
      t = end;
    }
    slice("frame " + std::to_string(f.frame), "frame", kTrackFrames, frame_start, t - frame_start, {{"frame", f.frame}});
  }
  // Frames follow one another without idle time; the counters drop to 0 after the last one.
  counter("dram_bandwidth", t, "GB/s", 0.0);
  counter("tile_memory", t, "peak_occupancy_bytes", 0.0);
  return {{"traceEvents", ev}, {"displayTimeUnit", "ns"},
          {"otherData", {{"generator", "tessera"}, {"arch", arch}, {"time_unit", "us"}}}};
}

}  // namespace tessera
