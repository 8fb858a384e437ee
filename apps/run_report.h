// What `run` and `replay` both write: the output directory of a run (images, targets, per-pixel
// counters, the overdraw map, stats.json and config.json), built from the frames the device rendered.
#pragma once
#include <tbb/task_group.h>

#include <array>
#include <chrono>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "analysis/image_io.h"
#include "analysis/output_dir.h"
#include "analysis/timeline.h"
#include "arch/buffer_lines.h"
#include "arch/model.h"
#include "sim/observers.h"
#include "sim/device.h"
#include "workloads/workload.h"

namespace tessera {
namespace trace {
class EventRecorder;
}

struct RunInfo;
struct TexelCopy;
// The frame's effects with their options: [{"name", "options"}] in frame order of listing.
nlohmann::json effects_json(const std::vector<std::pair<std::string, std::map<std::string, std::string>>>& effects);

// Progress on a terminal, for runs longer than a second; silent otherwise.
struct Progress {
  // Called by the device while it works.
  bool tty = isatty(2) != 0;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  bool shown = false;
  int frame = 0, frames = 1;
  void operator()(const std::string& pass, const char* unit, size_t done, size_t total) {
    if (!tty) return;
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (s < 1.0) return;
    // Multi-frame runs: the time left, at the mean time of the frames done so far.
    char eta[32] = "";
    if (frames > 1 && frame > 0) std::snprintf(eta, sizeof eta, " ETA %.0fs", s / frame * (frames - frame));
    if (total) std::fprintf(stderr, "\r[%.1fs] frame %d/%d%s  pass %-12s %s %zu/%zu      ", s, frame + 1, frames, eta, pass.c_str(), unit, done, total);
    else std::fprintf(stderr, "\r[%.1fs] frame %d/%d%s  pass %-12s %s %zu          ", s, frame + 1, frames, eta, pass.c_str(), unit, done);
    shown = true;
  }
  void note(const char* what) {
    if (!tty) return;
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (s < 1.0) return;
    std::fprintf(stderr, "\r[%.1fs] %-60s", s, what);
    shown = true;
  }
  void finish() {
    if (shown) std::fprintf(stderr, "\n");
  }
};

struct RunInfo {
  std::string scene_name, scene_source;
  size_t scene_triangles = 0;
  std::string workload;
  std::map<std::string, std::string> options;
  // The frame's effects in the order given (tonemap included) with their resolved options.
  std::vector<std::pair<std::string, std::map<std::string, std::string>>> effects;
  uint32_t reference_spp = 0;  // 0: no --reference
  std::string arch;
  nlohmann::json arch_config;  // resolved parameters (ArchConfig::to_json)
  uint32_t width = 0, height = 0;
  int frames = 1;
  double fps = 30.0;
  int lights = 0, threads = 0;
  // --outputs minimal: stats.json, config.json, the frame images (frame.exr, frame.png, frames/NNNN.png)
  // and reference/<effect>.exr only; no targets/, counters/, overdraw.png or per-architecture pictures.
  bool minimal_outputs = false;
};

// Collects the frames of a run and writes its output directory. The device's observer is taken over to
// capture every attachment of the last frame while the textures still exist.
class RunReport {
 public:
  RunReport(Device& dev, OutputDir& out, const RunInfo& info);
  ~RunReport();
  // An architecture that costs the run: its model observes the same functional events. With one, its
  // counters go into stats.json; with several, each gets DIR/<name>/stats.json and config.json (the images
  // do not depend on the architecture and are written once, in DIR), plus DIR/compare.csv and compare.md.
  void add_architecture(const ArchConfig& arch);
  void begin_frame(int frame);
  // After rendering a frame: its passes, counters and (for multi-frame runs) its display image.
  void end_frame(int frame, float time_s, const FrameOutput& out, const CameraParams& camera);
  void add_host_ms(const std::string& phase, double ms) { host_ms_[phase] = ms; }
  // --record-events: the recorder sees every model event and each frame's functional stats.
  void set_event_recorder(trace::EventRecorder* r);
  // Every model (and those added later) records into, or costs from, these fast inputs (arch/fast_inputs.h).
  void set_fast_inputs(FastInputs* f);
  // Re-costing recorded events (`tessera recost`): no device frames, no images; the observer the events
  // are fed to, and each frame's recorded functional stats in place of end_frame.
  void set_images(bool on) { images_ = on; }
  PipelineObserver* observer() { return &fanout_; }
  // Every architecture's costs of the frame just costed, to give to frames that were not (frame sampling).
  struct CostSnapshot {
    std::vector<std::vector<PassCost>> passes;  // per architecture
    std::vector<PassCost> frame;
  };
  CostSnapshot snapshot_costs() const;
  void end_frame_recorded(int frame, const nlohmann::json& functional, const CostSnapshot* costs = nullptr);
  size_t architectures() const { return archs_.size(); }
  // Added to that architecture's stats.json as "sampling".
  void set_sampling_stats(size_t arch, const nlohmann::json& j) { archs_.at(arch).extra = j; }
  // Added to that architecture's stats.json as "recost" (a fast recost without fast inputs for it).
  void set_recost_stats(size_t arch, const nlohmann::json& j) { archs_.at(arch).recost = j; }
  // Writes everything and commits the directory.
  void write();
  // One line for stdout: what the models skipped over all frames (empty tiles per architecture, culled
  // passes), e.g. "tessera: skipped 120 empty tiles (desktop-imr), 1 culled pass".
  std::string skipped_line() const;

 private:
  class Capture;
  class TimedModel;
  std::vector<std::unique_ptr<TimedModel>> timed_models_;
  double model_pass_end_ms_ = 0.0;  // every architecture's begin_pass/end_pass work, all frames
  struct Arch {
    std::unique_ptr<ArchModel> model;
    nlohmann::json config;
    nlohmann::json frames = nlohmann::json::array();
    nlohmann::json last_frame, last_passes;
    // The last frame's binned geometry pass with the most primitives, for the primitives-per-tile map.
    std::string tiled_pass;
    uint32_t tiles_x = 0, tiles_y = 0, tile_w = 0, tile_h = 0;
    std::vector<uint32_t> primitives_per_tile;
    nlohmann::json extra;  // "sampling" (recost --fidelity sampled)
    nlohmann::json recost;  // "recost" (recost --fidelity fast of a configuration the recording did not cost)
    std::vector<TimelineFrame> timeline;  // every frame's passes, for timeline.json
    nlohmann::json tiles;                 // the last frame's per-tile maps, tiles.json
    uint64_t skipped_empty_tiles = 0;     // over all frames costed (stdout)
  };
  void write_arch_pictures(const Arch& a, const std::string& prefix);
  void write_images();
  // frame_exr_texels: the captured copy frame.exr equals (its file is then copied to frame_exr), or null.
  // `copies` run after every encode is done (file copies of finished files).
  void write_diagnostic_images(std::vector<std::function<void()>>& writes, std::vector<std::function<void()>>& copies,
                               const TexelCopy* frame_exr_texels, const std::string& frame_exr);
  std::vector<uint32_t> overdraw_;  // written by write_diagnostic_images' job
  // The costs of every architecture merged into a frame's functional stats.
  void cost_frame(int frame, float time_s, const nlohmann::json& passes, const nlohmann::json& fj, const nlohmann::json& culled,
                  const CostSnapshot* snap = nullptr);
  nlohmann::json stats_json(const Arch* arch) const;
  nlohmann::json config_json(const Arch* arch) const;
  Device& dev_;
  OutputDir& out_;
  RunInfo info_;
  std::unique_ptr<Capture> capture_;
  // Every architecture's quad sinks take their shader buffer lines from here (one list per raster tile
  // and line size, filled once for all of them).
  BufferLineShare buffer_lines_;
  ObserverFanOut fanout_;
  std::vector<Arch> archs_;
  nlohmann::json frames_json_ = nlohmann::json::array();
  nlohmann::json camera_json_, last_frame_, last_passes_, last_culled_;
  std::vector<PassRecord> last_records_;
  FrameOutput last_out_;
  std::map<std::string, double> host_ms_;
  trace::EventRecorder* events_ = nullptr;
  FastInputs* fast_inputs_ = nullptr;
  bool images_ = true;
  // Multi-frame runs: frames/NNNN.png is encoded on a worker while the next frame renders, from one of
  // two reused copies of the display image (reused so the copy does not fault in fresh pages each frame).
  std::array<std::vector<uint8_t>, 2> frame_png_;
  std::array<tbb::task_group, 2> frame_png_jobs_;
  void wait_frame_pngs();
  uint64_t skipped_culled_passes_ = 0;  // over all frames
};

}  // namespace tessera
