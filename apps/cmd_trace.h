// `tessera replay`, `tessera trace info|validate` and the recording half of `tessera run --record`.
#pragma once
#include <CLI/CLI.hpp>
#include <memory>
#include <optional>
#include <string>

#include "run_report.h"
#include "traces/trace.h"

namespace tessera {

// Records a run: attach before the workload prepares, mark frames, finish() after the last frame and
// commit() once the run's outputs are written. The trace goes to a temporary name and is renamed by
// commit(); without it (a failed run) nothing is left.
class RunRecording {
 public:
  RunRecording(const std::string& path, Device& dev);
  ~RunRecording();
  void frame_begin(int frame, float time_s, const CameraParams& camera);
  void frame_end(int frame, const FrameOutput& out);
  void finish(const RunInfo& info);
  void commit();
  uint64_t blob_raw_bytes() const { return recorder_->blob_raw_bytes(); }

 private:
  std::string path_, tmp_;
  Device& dev_;
  std::unique_ptr<trace::TraceRecorder> recorder_;
  int frames_ = 0;
  bool committed_ = false;
};

// Adds `replay` and `trace info|validate` to the command line; run_trace_commands() runs whichever was
// chosen (nullopt when none was).
void add_trace_commands(CLI::App& app);
std::optional<int> run_trace_commands();

}  // namespace tessera
