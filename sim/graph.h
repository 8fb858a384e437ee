// A frame as a render graph: passes declare what they read, write and render to; compile() culls the
// passes nobody consumes, computes lifetimes and each attachment's store op and transience (what a
// tiler needs), then execute() records the surviving passes on the device in order.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "device.h"

namespace tessera {

class RenderGraph {
 public:
  using Handle = int;

  explicit RenderGraph(Device& dev) : dev_(dev) {}
  // Textures the graph made are released with it, except outputs (the caller destroys those).
  ~RenderGraph();
  RenderGraph(const RenderGraph&) = delete;
  RenderGraph& operator=(const RenderGraph&) = delete;

  Handle create_texture(const TextureDesc& desc);               // made when first needed
  Handle import_texture(const std::string& name, ResourceId id);  // lives outside the graph (history, outputs)
  void mark_output(Handle h);                                   // a frame result: its writers are never culled

  struct Attachment {
    Handle texture = -1;
    LoadOp load = LoadOp::Clear;
    glm::vec4 clear_color{0.0f};
    float clear_depth = 1.0f;
    uint8_t clear_stencil = 0;
    Handle resolve_to = -1;
  };

  class Builder {
   public:
    void read(Handle h) { reads_.push_back(h); }        // sampled, fetched or read as input attachment
    void write(Handle h) { writes_.push_back(h); }      // storage writes (compute)
    int attach(const Attachment& a) { attachments_.push_back(a); return int(attachments_.size() - 1); }
    void subpasses(std::vector<SubpassDesc> s) { subpasses_ = std::move(s); }
    void side_effect() { side_effect_ = true; }        // e.g. writes read back by the host
   private:
    friend class RenderGraph;
    std::vector<Handle> reads_, writes_;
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

  void add_pass(const std::string& name, PassKind kind, const Setup& setup, const Execute& exec);

  void compile();
  void execute();

  struct Culled {
    std::string name, reason;
  };
  const std::vector<Culled>& culled() const { return culled_; }
  ResourceId physical(Handle h) const;
  // Store op and transience chosen by compile() for an attachment of a pass (for tests and reports).
  StoreOp store_op(const std::string& pass, int attachment) const;
  bool transient(const std::string& pass, int attachment) const;

 private:
  struct Res {
    std::string name;
    TextureDesc desc;
    bool imported = false, output = false;
    ResourceId id = kNoResource;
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
  const Pass& find(const std::string& name) const;

  Device& dev_;
  std::vector<Res> res_;
  std::vector<Pass> passes_;
  std::vector<Culled> culled_;
  bool compiled_ = false;
};

}  // namespace tessera
