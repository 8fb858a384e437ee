// The functional GPU: resources, render passes with load/store ops and subpasses, draws and dispatches.
// Workloads talk to the pipeline only through these commands (the command list that traces record).
// It computes what happens (images, counters) and reports events to an observer; what the events cost
// is the architecture model's business.
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "big_alloc.h"
#include "counters.h"
#include "pipeline.h"
#include "texture.h"

namespace tessera {

namespace trace {
class CommandRecorder;
}

enum class LoadOp : uint8_t { Load, Clear, DontCare };
enum class StoreOp : uint8_t { Store, DontCare };
enum class PassKind : uint8_t { Geometry, Fullscreen, Compute };
enum BarrierBits : uint32_t { kBarrierColor = 1, kBarrierDepth = 2, kBarrierShaderRead = 4, kBarrierShaderWrite = 8, kBarrierTransfer = 16 };
const char* to_string(LoadOp op);
const char* to_string(StoreOp op);
const char* to_string(PassKind k);

struct AttachmentDesc {
  std::string name;                 // e.g. "color", "depth"
  ResourceId texture = kNoResource;
  LoadOp load = LoadOp::Clear;
  StoreOp store = StoreOp::Store;
  glm::vec4 clear_color{0.0f};
  float clear_depth = 1.0f;
  uint8_t clear_stencil = 0;
  bool transient = false;           // lives only inside this render pass (memoryless on a tiler)
  ResourceId resolve_to = kNoResource;  // MSAA resolve target (single-sample) written at the pass end
  uint32_t level = 0, layer = 0;    // the view rendered to: a mip level and array layer (3D: slice)
};

struct SubpassDesc {
  std::vector<int> colors;          // attachment indices, in colour-target order
  int depth_stencil = -1;
  std::vector<int> inputs;          // attachments read as input attachments at the same pixel
};

struct RenderPassDesc {
  std::string name;
  PassKind kind = PassKind::Geometry;
  std::vector<AttachmentDesc> attachments;
  std::vector<SubpassDesc> subpasses;  // empty: one subpass with every colour attachment and the depth one
  uint32_t width = 0, height = 0;      // 0: from the first attachment
};

// Per-pixel counts of a geometry pass (for counters/<pass>.exr and the overdraw map).
struct PixelCounts {
  // Grown without zeroing: Device zeroes or writes each raster tile's counts on the thread that
  // rasterizes it (or at the pass end, in parallel), so a serial value-initialisation would only add the
  // first-touch page faults of three screen-sized planes on one thread.
  using Plane = std::vector<uint32_t, BigAllocatorNoInit<uint32_t>>;
  uint32_t width = 0, height = 0;
  Plane rasterized, depth_passed, shaded;
};

// What a finished pass leaves behind for reports.
struct PassRecord {
  std::string name;
  PassKind kind = PassKind::Geometry;
  std::vector<AttachmentDesc> attachments;  // as executed
  struct AttachmentInfo {
    Format format = Format::RGBA8;
    uint32_t samples = 1;
    std::string resolve_name;  // empty: no resolve
  };
  std::vector<AttachmentInfo> attachment_info;  // parallel to attachments
  uint32_t draws = 0, dispatches = 0;
  std::vector<ResourceId> storage_textures;  // compute passes: textures their dispatches wrote, in first-use order
  Counters counters;
  double host_ms = 0.0;                      // wall time Tessera spent on the pass (not a simulated time)
  std::shared_ptr<PixelCounts> pixels;       // geometry passes only
};

// Events for architecture models. Per-tile calls arrive from worker threads, each tile from one thread.
struct ScreenTile {
  uint32_t x0, y0, x1, y1;   // pixels [x0, x1) x [y0, y1)
};
class PipelineObserver {
 public:
  virtual ~PipelineObserver() = default;
  virtual void begin_pass(const RenderPassDesc&) {}
  // After setup of a subpass, in submission order: each primitive that reaches the rasterizer with its
  // pixel bounds (inclusive), draw index and index within its draw: instance x (count / 3) + triangle, so
  // triangle t of instance i reads indices 3t .. 3t+2 of the draw (the pieces clipping cuts a triangle
  // into share it). `primitive` is null when the source does not know it (a .tsev of version 3 or older).
  virtual void on_primitives(const uint32_t* draw, const uint32_t* primitive, const int16_t* bounds_px /*x0,y0,x1,y1 each*/,
                             size_t count) {
    (void)draw; (void)primitive; (void)bounds_px; (void)count;
  }
  // The sink of raster tile `tile_index` of a render pass, or of workgroup chunk `tile_index` of a
  // compute pass (numbered across the pass's dispatches); always below Device::kMaxTexelSinks. Each
  // index is used by one thread at a time.
  virtual TexelSink* texel_sink(uint32_t tile_index) { (void)tile_index; return nullptr; }
  // A tile of a subpass finished: its primitive count and its counters.
  virtual void on_tile(uint32_t tile_index, const ScreenTile& tile, uint32_t primitives, const Counters& c) {
    (void)tile_index; (void)tile; (void)primitives; (void)c;
  }
  virtual void end_pass(const PassRecord&) {}
  // Every valid draw, in submission order, before its primitives are set up (shader cost annotations and
  // vertex layout for the models).
  virtual void on_draw(const DrawCommand& cmd) { (void)cmd; }
  // The render pass moved to its next subpass (draws after this belong to it).
  virtual void on_next_subpass() {}
  // A dispatch of the current compute pass, before its workgroups run (its shader and bindings).
  virtual void on_dispatch(const DispatchCommand& cmd) { (void)cmd; }
};

class Device {
 public:
  Device();
  ~Device();

  // Raster tile size used for parallel work; does not change any result.
  static constexpr uint32_t kTilePx = 64;
  // Texel sink indices of a pass are below this: 16384 x 16384 pixels in 64 x 64 raster tiles.
  static constexpr uint32_t kMaxTexelSinks = (16384 / kTilePx) * (16384 / kTilePx);
  // A compute dispatch's workgroups, in linear order (x fastest), are cut into chunks of this many
  // consecutive groups; each chunk runs on one thread with its own texel sink (docs/pipeline.md).
  static constexpr uint32_t kComputeChunkGroups = 64;

  ResourceId create_texture(const TextureDesc& desc);
  ResourceId create_buffer(const std::string& name, size_t size_bytes);
  void upload_texture(ResourceId t, uint32_t level, uint32_t layer, const void* data, size_t bytes);
  // Decodes a PNG/JPEG (as the glTF loader does) into level 0, layer 0 of an RGBA8(_SRGB) texture of the
  // image's size. `known_rgba8`, when given, must be the loader's decode of the same bytes: it saves a
  // second decode and is never recorded (a replay decodes the recorded bytes).
  void upload_image(ResourceId t, const uint8_t* encoded, size_t bytes, const std::vector<uint8_t>* known_rgba8 = nullptr);
  void generate_mips(ResourceId t);
  void upload_buffer(ResourceId b, size_t offset_bytes, const void* data, size_t bytes);
  void destroy(ResourceId r);
  Texture& texture(ResourceId t);
  const Texture& texture(ResourceId t) const;
  Buffer& buffer(ResourceId b);
  // A buffer bound as a view block (checked to hold kViewBlockBytes); `what` names the binder in errors.
  const Buffer& view_block(ResourceId b, const std::string& what);
  bool is_texture(ResourceId r) const;

  void begin_render_pass(const RenderPassDesc& desc);
  void next_subpass();
  void draw(const DrawCommand& cmd);
  void end_render_pass();
  // Compute passes: one pass (one PassRecord, one stats entry) of any number of dispatches, e.g. a mip
  // chain. Dispatches run in order, each to completion; barriers between them are allowed. A render pass
  // or a copy inside a compute pass, a nested compute pass, or a dispatch outside one is an error.
  void begin_compute_pass(const std::string& name);
  void dispatch(const DispatchCommand& cmd);
  void end_compute_pass();
  // A compute pass of one dispatch: begin_compute_pass(pass_name), dispatch(cmd), end_compute_pass().
  void dispatch(const std::string& pass_name, const DispatchCommand& cmd);
  // Copies outside render passes: a whole texture (every level, layer and sample) into one of the same
  // format and shape, or a byte range between buffers.
  void copy_texture(ResourceId src, ResourceId dst);
  void copy_buffer(ResourceId src, ResourceId dst, size_t src_offset_bytes, size_t dst_offset_bytes, size_t bytes);
  // Sets every level, layer and sample of a texture, outside passes: colour formats to `value`, depth
  // formats to depth value.r and stencil 0.
  void clear_texture(ResourceId t, const glm::vec4& value);
  // An execution and memory dependency between commands. The functional device runs every command to
  // completion in order, so it changes nothing here; it is recorded for architecture models and traces.
  // `flags` is a bitmask of BarrierBits.
  void barrier(uint32_t flags);

  void set_observer(PipelineObserver* o) { observer_ = o; }
  // Every command above is passed to the recorder (when set) as it starts, with its arguments.
  void set_recorder(trace::CommandRecorder* r) { recorder_ = r; }
  trace::CommandRecorder* recorder() const { return recorder_; }
  // Resources created so far (the next creation gets this id).
  ResourceId resource_count() const;
  // Progress for long runs: (pass name, unit "draws" or "tiles", done, total or 0 when unknown).
  using ProgressFn = std::function<void(const std::string&, const char*, size_t, size_t)>;
  void set_progress(ProgressFn f) { progress_ = std::move(f); }

  const std::vector<PassRecord>& passes() const { return passes_; }
  void clear_passes() { passes_.clear(); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  PipelineObserver* observer_ = nullptr;
  trace::CommandRecorder* recorder_ = nullptr;
  ProgressFn progress_;
  std::vector<PassRecord> passes_;
  friend void flush_subpass(Device& dev);
};

}  // namespace tessera
