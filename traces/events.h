// Model events (`.tsev`, docs/fidelity.md): what the functional pipeline hands the architecture models,
// recorded at the PipelineObserver boundary so `tessera recost` can cost a run again on any architecture
// without rendering. Re-costing feeds the same calls, in the same order per raster tile, into the same
// model code, so its costs equal the run's by construction (and keep doing so when the models change).
//
// Recorded: begin_pass, on_primitives, on_draw (with the indices it reads), on_next_subpass, on_dispatch, every texel sink's
// on_quad / on_texels and on_tile per sink index (the order within an index is the pipeline's; the
// models do not depend on the order across indices), end_pass with its PassRecord (counters, per-pixel
// planes) and the texels of the views it stored (the models read them for compression and transaction
// elimination), the sizes of the buffers draws and dispatches bind, frame boundaries, and each frame's
// functional stats (the part of stats.json that does not depend on the architecture).
#pragma once
#include <array>
#include <cstdlib>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "arch/fast_inputs.h"
#include "sim/big_alloc.h"
#include "sim/device.h"

namespace tessera::trace {

// Version 2: draws carry the indices they read (the models' vertex cache runs on them) and resources
// their virtual addresses. Version 3: the tile ops in a section of their own (the serial events say
// where), and the fast models' per-pass inputs in another, so a fast re-cost neither inflates nor
// replays the tile ops. Version 4: each binned primitive's index within its draw in the Primitives
// record (a tiler's per-bin re-fetch of its indices and attributes). Version 2 and 3 files are still read
// (version 2's passes always replay the tile ops; neither knows the primitives' indices).
// Version 5: CRC-32C checksums (the CPU's instruction) instead of zlib's CRC-32, the events and fast
// inputs stored as they are (read in place from the mapped file), and the fast inputs' render/v4 and
// compute/v3 blobs with the miss addresses after every count (a plain fast re-cost never decodes them).
// Versions 2 to 4 are still read. Version 6: the tile ops carry shader buffer writes' addresses (an op of
// their own, like the reads'); version 5 files, which have none, are still read (their writes keep the
// per-byte rule).
inline constexpr uint32_t kEventsFormatVersion = 6;

// Records the observer events of a run into memory (compressed as it goes); write() makes the file.
class EventRecorder final : public PipelineObserver {
 public:
  explicit EventRecorder(const Device& dev);
  ~EventRecorder() override;
  void begin_frame(int frame);
  // The frame's architecture-independent stats (passes, frame counters, culled passes, camera).
  void end_frame(int frame, const nlohmann::json& functional);

  void begin_pass(const RenderPassDesc& d) override;
  void on_primitives(const uint32_t* draw, const uint32_t* primitive, const int16_t* bounds_px, size_t count) override;
  TexelSink* texel_sink(uint32_t tile_index) override;
  void on_tile(uint32_t tile_index, const ScreenTile& tile, uint32_t primitives, const Counters& c) override;
  void end_pass(const PassRecord& r) override;
  void on_draw(const DrawCommand& cmd) override;
  void on_next_subpass() override;
  void on_dispatch(const DispatchCommand& cmd) override;

  // Writes the file (to a temporary name, renamed into place): meta is the run's description.
  void write(const std::string& path, const nlohmann::json& meta);
  uint64_t raw_bytes() const { return raw_total_; }
  // The fast models of the run put their per-pass inputs here (RunReport attaches it to every model).
  FastInputs& fast_inputs() { return fast_; }
  // Per frame: offsets in the inflated events of its BeginFrame record, of its EndFrame record and just
  // past it (meta "frame_spans"), so a re-cost can cost some frames only.
  const std::vector<std::array<uint64_t, 3>>& frame_spans() const { return spans_; }

  struct Slot;

 private:
  void flush_tiles();  // the per-index records since the last serial event
  void serial(const std::vector<uint8_t>& bytes);
  void note_texture(ResourceId id);
  void note_buffer(ResourceId id);
  void note_bindings(const Bindings& b);
  const Device& dev_;
  struct Stream;
  std::unique_ptr<Stream> stream_;
  std::unique_ptr<Stream> tiles_;  // the per-index tile ops (section `tiles`)
  uint64_t tiles_raw_ = 0;
  std::unique_ptr<Stream> views_;  // pixel planes and stored texels at each pass end (section `views`)
  uint64_t views_raw_ = 0;
  FastInputs fast_{FastInputs::Mode::Record};
  // The shader buffer reads (kOpBuffers) are always recorded, since models at both fidelities read them;
  // meta "buffer_reads" says so, for readers of files that may lack them.
  static constexpr bool buffer_reads_ = true;
  std::vector<std::unique_ptr<Slot>> slots_;
  std::mutex dirty_mutex_;
  std::vector<uint32_t> dirty_;
  // The resources the models read through the Device: id -> texture desc or buffer size.
  struct Res {
    bool texture = false;
    TextureDesc desc;
    uint64_t buffer_bytes = 0;
    uint64_t address = 0;  // the run's virtual GPU address
  };
  std::vector<std::pair<ResourceId, Res>> resources_;
  std::vector<uint8_t> known_;  // by id: 1 once in resources_
  uint64_t raw_total_ = 0;
  std::vector<std::array<uint64_t, 3>> spans_;
};

// A whole .tsev file, checked (magic, version, header and section checksums, sizes) and inflated.
// Any fault is an InputError naming the file and what is wrong.
class EventReader {
 public:
  explicit EventReader(const std::string& path);
  const nlohmann::json& meta() const { return meta_; }
  const std::string& path() const { return path_; }
  uint64_t file_bytes() const { return file_bytes_; }
  uint64_t events_raw_bytes() const { return events_.size(); }
  [[noreturn]] void fail(const std::string& what) const;

  struct Hooks {
    std::function<void(int)> begin_frame;
    std::function<void(int, const nlohmann::json&)> end_frame;
  };
  // Creates the recorded resources in `dev` (which must be fresh) and feeds every event to `obs`. With
  // `fast` (this file's fast_inputs(), attached to every model of `obs`): the tile ops of a pass are
  // replayed only if a model asked for them at its begin_pass (the section is inflated on first need).
  void replay(Device& dev, PipelineObserver& obs, const Hooks& hooks, const FastInputs* fast = nullptr) const;
  // The same in parts: the resources once, then any record-aligned span [from, to) of the events.
  void create_resources(Device& dev) const;
  void replay_span(Device& dev, PipelineObserver& obs, const Hooks& hooks, uint64_t from, uint64_t to,
                   const FastInputs* fast = nullptr) const;
  uint32_t version() const { return version_; }
  // Meta "buffer_reads" (absent before it existed: they were always recorded).
  bool buffer_reads_recorded() const { return buffer_reads_recorded_; }
  // The recorded fast inputs (empty for version 2), in replay mode; their blobs are checked when used.
  FastInputs* fast_inputs() { return &fast_; }
  // Whether a replay inflated the tile ops, the pixel planes and texels (a fast re-cost from fast inputs does not).
  bool tiles_inflated() const { return tiles_ready_; }
  bool views_inflated() const { return views_ready_; }
  // Of the render and compute passes replayed: those costed from fast inputs alone.
  uint64_t passes_replayed() const { return passes_replayed_; }
  uint64_t passes_from_fast_inputs() const { return passes_fast_; }
  // Frame spans from meta, checked against the events; and one frame's recorded functional stats.
  std::vector<std::array<uint64_t, 3>> frame_spans() const;
  nlohmann::json frame_stats(const std::array<uint64_t, 3>& span) const;

 private:
  std::function<void(uint64_t, const std::string&)> on_error(const char* section) const;
  std::string path_;
  uint64_t file_bytes_ = 0;
  nlohmann::json meta_;
  std::span<const uint8_t> resources_;  // in the mapped file
  // The events: in the mapped file (version 5 stores them as they are), or inflated into events_owned_
  // (not zero-filled first, and on transparent huge pages where the kernel offers them, since zeroing and
  // faulting in 4 KiB pages was a fifth of a fast recost).
  std::span<const uint8_t> events_;
  std::vector<uint8_t, BigAllocatorNoInit<uint8_t>> events_owned_;
  // The fast inputs' section, inflated (versions 3 and 4): the loaded blobs point into it (version 5:
  // into the mapping).
  std::vector<uint8_t, BigAllocatorNoInit<uint8_t>> fast_owned_;
  uint32_t version_ = 0;
  bool buffer_reads_recorded_ = true;
  // Version 3: the tile ops, deflated until a pass needs them.
  const uint8_t* tile_data(uint64_t offset, uint64_t n) const;
  // The whole file, mapped read-only (a copy cost the kernel's copy and a fault per fresh page); the
  // resources, the tile ops and views are read from it in place.
  struct Mapping {
    const uint8_t* p = nullptr;
    size_t n = 0;
    Mapping() = default;
    Mapping(const Mapping&) = delete;
    Mapping& operator=(const Mapping&) = delete;
    ~Mapping();  // unmaps, also when the constructor refuses the file
  } map_;
  std::span<const uint8_t> tiles_z_;
  uint64_t tiles_raw_n_ = 0;
  mutable std::vector<uint8_t, BigAllocatorNoInit<uint8_t>> tiles_;
  mutable bool tiles_ready_ = false;
  const uint8_t* view_data(uint64_t offset, uint64_t n) const;
  std::span<const uint8_t> views_z_;
  uint64_t views_raw_n_ = 0;
  mutable std::vector<uint8_t, BigAllocatorNoInit<uint8_t>> views_;
  mutable bool views_ready_ = false;
  mutable uint64_t passes_replayed_ = 0, passes_fast_ = 0;
  FastInputs fast_{FastInputs::Mode::Replay};
};

}  // namespace tessera::trace
