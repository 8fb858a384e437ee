// A frame as a render graph: passes declare what they read, write and render to; compile() culls the
// passes nobody consumes, numbers the versions of every resource, computes lifetimes and each
// attachment's store op and transience (what a tiler needs), then execute() records the surviving
// passes on the device in order.
//
// Resources are textures and buffers, made by the graph when first needed (and released with it) or
// imported (history, per-run buffers, outputs). Accesses may name a view: one mip level and array layer
// (or 3D slice) of a texture. Versions follow Filament's FrameGraph: every pass that writes a resource
// makes its next version, and a reader sees the version the last earlier writer made, so a pass that
// reads and writes one resource (compositing, a mip chain) reads version n and leaves version n + 1.
// Pass data belongs to the graph: add_pass<Data> allocates it, setup fills it and execute gets it back,
// so nothing a pass runs with lives on the stack of the code that built the frame.
#pragma once
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "device.h"

namespace tessera {

// One mip level and array layer (or 3D slice) of a texture that a pass reads or writes; buffers ignore it.
struct GraphView {
  uint32_t level = 0, layer = 0;
};

// The memory a run may use for its frame resources: TESSERA_MEMORY_LIMIT_BYTES if set, else the host's
// available memory (MemAvailable), so a frame that cannot fit is refused instead of killed half-way.
uint64_t memory_limit_bytes();
// Bytes of a texture's storage: every level, layer, slice and sample.
uint64_t texture_bytes(const TextureDesc& desc);

class RenderGraph {
 public:
  using Handle = int;
  using View = GraphView;

  explicit RenderGraph(Device& dev) : dev_(dev) {}
  // Resources the graph made are released with it, except outputs (the caller destroys those).
  ~RenderGraph();
  RenderGraph(const RenderGraph&) = delete;
  RenderGraph& operator=(const RenderGraph&) = delete;

  Handle create_texture(const TextureDesc& desc);                 // made when first needed
  Handle create_buffer(const std::string& name, size_t size_bytes);  // likewise, zero-filled
  Handle import_texture(const std::string& name, ResourceId id);    // lives outside the graph
  Handle import_buffer(const std::string& name, ResourceId id);
  // An imported texture whose storage this run made for its frames (a history's ping-pong pair): it counts
  // in estimated_bytes() like the graph's own, since it is part of what the frame needs.
  void count_in_estimate(Handle h);
  void mark_output(Handle h);                                     // a frame result: its writers are never culled
  // A pass a feature did not add because it has nothing to do (a volumetric effect without media):
  // listed in culled() with the reason, after the passes compile() culls.
  void skip_pass(const std::string& name, const std::string& reason) { skipped_.push_back({name, reason}); }

  bool is_buffer(Handle h) const;
  const std::string& name(Handle h) const;
  const TextureDesc& texture_desc(Handle h) const;  // textures only

  struct Attachment {
    Handle texture = -1;
    LoadOp load = LoadOp::Clear;
    glm::vec4 clear_color{0.0f};
    float clear_depth = 1.0f;
    uint8_t clear_stencil = 0;
    Handle resolve_to = -1;
    uint32_t level = 0, layer = 0;  // the view rendered to
  };

  class Builder {
   public:
    // Sampled, fetched or read as an input attachment (textures), or read by shaders (buffers).
    void read(Handle h, View v = {}) { reads_.push_back({h, v}); }
    // Storage writes (compute) or shader writes to a buffer.
    void write(Handle h, View v = {}) { writes_.push_back({h, v}); }
    int attach(const Attachment& a) { attachments_.push_back(a); return int(attachments_.size() - 1); }
    void subpasses(std::vector<SubpassDesc> s) { subpasses_ = std::move(s); }
    void side_effect() { side_effect_ = true; }        // e.g. writes read back by the host
   private:
    friend class RenderGraph;
    struct Access {
      Handle h;
      View view;
    };
    std::vector<Access> reads_, writes_;
    std::vector<Attachment> attachments_;
    std::vector<SubpassDesc> subpasses_;
    bool side_effect_ = false;
  };

  // Resolves graph handles to device resources while a pass executes.
  class Context {
   public:
    ResourceId operator()(Handle h) const { return graph_.physical(h); }
   private:
    friend class RenderGraph;
    explicit Context(const RenderGraph& g) : graph_(g) {}
    const RenderGraph& graph_;
  };

  using Setup = std::function<void(Builder&)>;
  using Execute = std::function<void(Device&, const Context&)>;

  // A graphics pass executes inside a render pass of its attachments; a compute pass inside a compute
  // pass of the device, where it may issue several dispatches.
  void add_pass(const std::string& name, PassKind kind, const Setup& setup, const Execute& exec);
  // The same with pass data owned by the graph: `setup(builder, data)` fills it when the pass is added,
  // `exec(data, device, context)` reads it when the pass runs. Returns the data (valid for the graph's life).
  template <class Data, class SetupFn, class ExecFn>
  const Data& add_pass(const std::string& name, PassKind kind, SetupFn&& setup, ExecFn&& exec) {
    auto holder = std::make_unique<DataHolder<Data>>();
    Data* data = &holder->value;
    pass_data_.push_back(std::move(holder));
    add_pass(
        name, kind, [&setup, data](Builder& b) { setup(b, *data); },
        [data, exec = std::forward<ExecFn>(exec)](Device& d, const Context& ctx) { exec(static_cast<const Data&>(*data), d, ctx); });
    return *data;
  }

  void compile();  // throws InternalError on misuse: a never-written texture read, a colour feedback loop
  void execute();  // throws InputError, before creating anything, when estimated_bytes() exceeds memory_limit_bytes()
  // Bytes of the textures and buffers the surviving passes create, plus the imported textures marked with
  // count_in_estimate() (other imported ones excluded): the frame's resources all live until the graph
  // ends, so this is its peak. After compile().
  uint64_t estimated_bytes() const;
  // The part of estimated_bytes() that already exists (the counted imported textures) and so is already
  // out of the host's available memory.
  uint64_t resident_estimated_bytes() const;

  struct Culled {
    std::string name, reason;
  };
  const std::vector<Culled>& culled() const { return culled_; }
  ResourceId physical(Handle h) const;
  // Store op and transience chosen by compile() for an attachment of a pass (for tests and reports).
  StoreOp store_op(const std::string& pass, int attachment) const;
  bool transient(const std::string& pass, int attachment) const;

  // What compile() found for each surviving pass: the version of each resource it read and wrote
  // (version 0 = the contents a resource has before any pass of this graph writes it).
  struct Use {
    std::string resource;
    View view;
    uint32_t version = 0;
  };
  struct PassUses {
    std::string pass;
    std::vector<Use> reads, writes;
  };
  const std::vector<PassUses>& uses() const { return uses_; }
  // First and last surviving pass (indices into the order passes were added) that touch a resource;
  // -1 when none does.
  std::pair<int, int> lifetime(Handle h) const;

 private:
  struct DataBase {
    virtual ~DataBase() = default;
  };
  template <class Data> struct DataHolder final : DataBase {
    Data value{};
  };
  struct Res {
    std::string name;
    bool buffer = false;
    TextureDesc desc;
    size_t buffer_bytes = 0;
    bool imported = false, output = false, counted = false;
    ResourceId id = kNoResource;
    int first = -1, last = -1;
  };
  struct Pass {
    std::string name;
    PassKind kind;
    Builder b;
    Execute exec;
    bool culled = false;
    std::vector<StoreOp> store;
    std::vector<bool> transient;
  };
  std::vector<Handle> written_by(const Pass& p) const;
  // Whether a pass replaces every byte of a resource (so earlier contents are dead): a whole-texture
  // attachment that is not loaded. Storage writes, views and buffers may write part of it.
  std::vector<Handle> overwritten_by(const Pass& p) const;
  std::vector<Handle> read_by(const Pass& p) const;  // reads and loaded attachments
  const Pass& find(const std::string& name) const;
  void check(Handle h, const char* what) const;
  void check_usage() const;  // reads of never-written textures, feedback loops

  Device& dev_;
  std::vector<Res> res_;
  std::vector<Pass> passes_;
  std::vector<std::unique_ptr<DataBase>> pass_data_;
  std::vector<Culled> culled_;
  std::vector<Culled> skipped_;
  std::vector<PassUses> uses_;
  bool compiled_ = false;
};

}  // namespace tessera
