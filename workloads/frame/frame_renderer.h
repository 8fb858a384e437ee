// The frame: a lighting workload and the effects of --effects, composed into one render graph per
// frame. It owns what lives across frames (history textures, the previous view-projection, the per-view
// block's buffer), orders the nodes by what they read and write, builds, compiles and runs the graph,
// and (with --reference) asks each effect for its ground truth before the graph releases its textures.
//
// Ordering: for every name, the nodes that publish it without reading it come first, then the nodes
// that read and re-publish it (by stage), then the nodes that only read it; among nodes these rules
// leave free, the seed's pipeline stage and then declaration order decide. A required read nobody
// publishes, two publishers of one name (e.g. two AO effects) or a cycle is bad input naming them.
#pragma once
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "feature.h"

namespace tessera {

// --set values split by owner: plain keys belong to the workload, "EFFECT.KEY" to that effect.
struct FrameOptions {
  std::map<std::string, std::string> workload;                         // resolved (every option)
  std::map<std::string, std::map<std::string, std::string>> effects;  // per effect, resolved
};

// The effects of a frame from --effects (comma-separated, in any order; "tonemap" is added when not
// listed: frame.png is the display image). Unknown or repeated names are bad input.
std::vector<std::unique_ptr<Effect>> make_effects(const std::string& list);
// Checks every --set key against the workload's and the effects' options (InputError naming the key and
// listing the valid ones) and returns every option's resolved value.
FrameOptions resolve_frame_options(const Workload& w, const std::vector<std::unique_ptr<Effect>>& effects,
                                   const std::map<std::string, std::string>& sets);

class FrameRenderer {
 public:
  FrameRenderer(Workload& workload, std::vector<std::unique_ptr<Effect>> effects);
  ~FrameRenderer();
  // Once per run: the workload's and effects' uploads. The device must outlive the renderer (it holds
  // the history textures and the view block's buffer).
  void prepare(Device& dev, const Scene& scene);
  // Renders one frame; with `reference_spp` > 0 also each effect's ground truth at that many samples.
  FrameOutput render(Device& dev, const FrameInput& in, uint32_t reference_spp = 0);
  // The node order of the last frame (node names), for tests and `tessera effects`.
  const std::vector<std::string>& order() const { return order_; }
  const std::vector<std::unique_ptr<Effect>>& effects() const { return effects_; }

 private:
  Workload& workload_;
  std::vector<std::unique_ptr<Effect>> effects_;
  const Scene* scene_ = nullptr;
  std::unique_ptr<HistoryStore> history_;
  ResourceId view_buffer_ = kNoResource;
  bool have_prev_ = false;
  glm::mat4 prev_view_proj_{1.0f};
  std::vector<std::string> order_;
};

// The nodes in frame order (the rules above); throws InputError on a missing input, a name published
// twice or a cycle. `why_missing(name)` may explain a missing name (e.g. merge=subpass).
std::vector<const FrameNode*> order_nodes(const std::vector<FrameNode>& nodes,
                                          const std::function<std::string(const std::string&)>& why_missing);

}  // namespace tessera
