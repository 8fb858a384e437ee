// A frame is one render graph built from features: the lighting workload contributes its nodes
// (geometry, lighting), each effect one node. Nodes find each other's results by name on a blackboard
// (`depth`, `normals`, `gbuffer.*`, `hdr`, `ao`, `display`, ...), the way Filament's renderer composes
// its FrameGraph: a feature knows what it reads and publishes, never who produced it. The frame orders
// the nodes by what they read and write (frame_renderer.h), then each node adds its passes.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "sim/graph.h"
#include "sim/scene.h"
#include "view.h"
#include "workloads/gbuffer.h"
#include "workloads/workload.h"

namespace tessera {

// Where a node sits in the seed's HDR pipeline (AO -> lighting -> SSR/SSGI -> volumetrics -> DOF ->
// motion blur -> bloom -> auto-exposure -> tone mapping -> grading). Orders nodes the reads and
// writes leave unordered, e.g. two effects that both composite into `hdr`.
enum class Stage : int {
  Geometry = 0, AmbientOcclusion, Lighting, ScreenSpaceLighting, Sky, Volumetrics, DepthOfField, MotionBlur, Bloom,
  Exposure, ToneMap, Grade
};
// Sky: the first of the volumetrics, the far ones (the cloud layer), composited before the fog in front
// of them whatever order --effects lists them in.
const char* to_string(Stage s);

// Named resources of the frame. A name maps to a graph handle; re-publishing a name (a new `hdr` that
// composites onto the old one) replaces it for the nodes after.
class Blackboard {
 public:
  void put(const std::string& name, RenderGraph::Handle h) { entries_[name] = h; }
  RenderGraph::Handle find(const std::string& name) const {
    auto it = entries_.find(name);
    return it == entries_.end() ? -1 : it->second;
  }
  RenderGraph::Handle get(const std::string& name) const;  // InternalError when absent
  bool has(const std::string& name) const { return entries_.count(name) > 0; }

  // How the published `normals` are encoded (G-buffer RT1 or the pre-pass normals).
  NormalEncoding normal_encoding = NormalEncoding::OctRgb10a2;

 private:
  std::map<std::string, RenderGraph::Handle> entries_;
};

class FrameBuild;

// One node of the frame's order: what it reads and publishes, and the function that adds its passes.
struct FrameNode {
  std::string name;
  Stage stage = Stage::Lighting;
  std::vector<std::string> reads;           // must be published by an earlier node
  std::vector<std::string> optional_reads;  // read when some node publishes them (lighting's `ao`)
  std::vector<std::string> writes;          // published (new, or a new version of a name it reads)
  std::function<void(FrameBuild&)> build;
};

// What a node's build() works with. Pass data must not point into the node's stack: the graph runs
// the passes after every node has been built.
class FrameBuild {
 public:
  Device& dev;
  RenderGraph& graph;
  Blackboard& board;
  const FrameInput& in;       // with the projection of the frame's depth convention
  const Scene& scene;
  const ViewUniforms& view;
  ResourceId view_buffer;     // the per-view block: set Bindings::view to it on every draw and dispatch
  float exposure = 1.0f;      // the workload's fixed exposure (used by the tone map without auto-exposure)
  float ambient = 0.0f;       // the workload's ambient radiance

  FrameBuild(Device& d, RenderGraph& g, Blackboard& b, const FrameInput& i, const Scene& s, const ViewUniforms& v,
             ResourceId vb, const std::set<std::string>& wanted, class HistoryStore& history)
      : dev(d), graph(g), board(b), in(i), scene(s), view(v), view_buffer(vb), wanted_(wanted), history_(history) {}

  // Whether a node of this frame reads `name`.
  bool wanted(const std::string& name) const { return wanted_.count(name) > 0; }

  // A resource that lives across frames: the texture as the previous frame left it (`previous`, zero
  // and `valid` false on the first frame or after its description changed) and the texture this frame
  // writes (`current`), which the next frame gets as its `previous`. Both are graph imports, and
  // `current` is an output, so its writers are never culled.
  struct History {
    RenderGraph::Handle previous = -1, current = -1;
    bool valid = false;
  };
  History history(const std::string& name, const TextureDesc& desc);

  // A full-resolution 2D texture description of the frame.
  TextureDesc texture(const std::string& name, Format f, uint32_t samples = 1) const;

 private:
  const std::set<std::string>& wanted_;
  HistoryStore& history_;
};

// Textures kept across frames (ping-pong pairs), owned by the frame renderer.
class HistoryStore {
 public:
  explicit HistoryStore(Device& dev) : dev_(dev) {}
  ~HistoryStore();
  FrameBuild::History import(RenderGraph& g, const std::string& name, const TextureDesc& desc, int frame);
  // After a frame: what it wrote becomes the next frame's previous.
  void swap();

 private:
  struct Entry {
    TextureDesc desc;
    ResourceId a = kNoResource, b = kNoResource;  // a: previous, b: current
    int written_frame = -1;
  };
  Device& dev_;
  std::map<std::string, Entry> entries_;
};

// After the frame's passes ran, before its graph releases them.
struct ReferenceContext {
  Device& dev;
  const RenderGraph& graph;
  const Blackboard& board;
  const FrameInput& in;
  const Scene& scene;
  const ViewUniforms& view;
  float exposure = 1.0f;  // the tone map's fixed exposure (references compared display-referred)
  float ambient = 0.0f;   // the lighting's ambient radiance (references shade hit points with it)
};

// Screen-space, post and volumetric effects: one interface, implementations registered by name and
// picked with --effects; options are namespaced by the effect's name (--set ssao.samples=32).
class Effect {
 public:
  virtual ~Effect() = default;
  virtual std::string name() const = 0;
  virtual std::string description() const = 0;
  virtual std::vector<OptionSpec> options() const { return {}; }
  // Values already checked against options().
  virtual void configure(const std::map<std::string, std::string>& values) { (void)values; }
  virtual Stage stage() const = 0;
  virtual std::vector<std::string> reads() const = 0;
  virtual std::vector<std::string> optional_reads() const { return {}; }
  virtual std::vector<std::string> writes() const = 0;
  // Once per run.
  virtual void prepare(Device& dev, const Scene& scene) { (void)dev; (void)scene; }
  virtual void build(FrameBuild& f) = 0;
  // Ray-traced ground truth of the effect's result (--reference); nullopt when it has none.
  virtual bool has_reference() const { return false; }
  virtual std::optional<EffectReference> reference(const ReferenceContext& ctx, uint32_t spp) {
    (void)ctx;
    (void)spp;
    return std::nullopt;
  }
};

using EffectFactory = std::function<std::unique_ptr<Effect>()>;
void register_effect(const std::string& name, EffectFactory f);
std::vector<std::string> effect_names();
// Throws InputError listing the known names when `name` is unknown.
std::unique_ptr<Effect> make_effect(const std::string& name);

}  // namespace tessera
