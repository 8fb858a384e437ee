// Workloads are the lighting techniques of a frame: each contributes the nodes (geometry, lighting) of
// the frame's render graph (workloads/frame/). One interface; implementations register by name and are
// chosen with --workload; their options are declared once with defaults and docs.
#pragma once
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "sim/device.h"
#include "sim/graph.h"
#include "sim/scene.h"

namespace tessera {

struct OptionSpec {
  std::string key;
  std::string default_value;
  std::vector<std::string> allowed;  // empty: any value accepted by `parse`
  std::string doc;
};

struct CameraParams {
  glm::vec3 eye{0.0f, 0.0f, 5.0f}, target{0.0f}, up{0.0f, 1.0f, 0.0f};
  float fovy_deg = 60.0f;
  float znear = 0.1f, zfar = 1000.0f;
};

// What a workload gets for one frame.
struct FrameInput {
  int frame = 0;
  float time_s = 0.0f;
  uint32_t width = 0, height = 0;
  CameraParams camera;
  glm::mat4 view{1.0f}, proj{1.0f};
  SceneInstant scene;                 // transforms resolved at time_s
  std::vector<WorldLight> lights;     // scene lights plus generated ones
};

// An effect's ground truth (--reference): its reference image and the error of its result against it.
struct EffectReference {
  std::string effect;          // e.g. "gtao": written as reference/<effect>.exr
  std::string pass;            // the pass whose stats get error_vs_reference
  uint32_t width = 0, height = 0;
  std::vector<float> image;    // `channels` interleaved per pixel, row 0 at the top
  uint32_t channels = 1;       // 1: written as Y; 3: as R, G, B (reflections, indirect light)
  nlohmann::json error;        // psnr_db, ssim, mean_abs, mean_signed, reference_spp, ...
  double host_ms = 0.0;
};

struct FrameOutput {
  ResourceId hdr = kNoResource;       // linear HDR colour before tone mapping (frame.exr)
  ResourceId display = kNoResource;   // RGBA8_SRGB display image (frame.png)
  std::vector<RenderGraph::Culled> culled;
  std::vector<RenderGraph::PassUses> uses;       // resource versions each pass read and wrote
  std::vector<EffectReference> references;       // with --reference
};

struct FrameNode;

class Workload {
 public:
  virtual ~Workload() = default;
  virtual std::string name() const = 0;
  virtual std::string description() const = 0;
  virtual std::vector<OptionSpec> options() const { return {}; }
  // Values already checked against options(); the workload parses and keeps them.
  virtual void configure(const std::map<std::string, std::string>& values) { (void)values; }
  // Once per run: upload the scene's meshes and textures.
  virtual void prepare(Device& dev, const Scene& scene) = 0;
  // The workload's nodes of one frame (see workloads/frame/feature.h), after uploading what the frame
  // needs from the host (light records). `wanted` names what the frame's effects read, so a workload adds
  // what only they need (the forward family's depth/normal pre-pass). Node build functions run later in
  // the same frame; per-frame state lives in the workload.
  virtual std::vector<FrameNode> frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) = 0;
  // Why this workload, as configured, cannot publish `name` ("" when it simply does not).
  virtual std::string why_missing(const std::string& name) const {
    (void)name;
    return "";
  }
  // The fixed exposure multiplier of the tone map (--set exposure).
  virtual float exposure() const { return 1.0f; }
  // The uniform grey ambient radiance the lighting adds as ambient x albedo x AO (references shade with it).
  virtual float ambient() const { return 0.0f; }
  // Reversed-Z (--set depth=reversed): the frame's projection and depth tests follow it.
  virtual bool reversed_z() const { return false; }
};

using WorkloadFactory = std::function<std::unique_ptr<Workload>()>;
void register_workload(const std::string& name, WorkloadFactory f);
std::vector<std::string> workload_names();
// Throws InputError listing the known names when `name` is unknown.
std::unique_ptr<Workload> make_workload(const std::string& name);
// Checks --set values against the workload's options (unknown key or value: InputError listing the valid
// ones) and returns every option's resolved value.
std::map<std::string, std::string> resolve_options(const Workload& w, const std::map<std::string, std::string>& set);
// The same for any owner's options: `owner` names it in errors ("effect 'ssao'"), `prefix` is how its keys
// are typed ("ssao.").
std::map<std::string, std::string> resolve_option_values(const std::vector<OptionSpec>& opts,
                                                         const std::map<std::string, std::string>& set,
                                                         const std::string& owner, const std::string& prefix);

// A positive (or, with allow_zero, non-negative) number, or an InputError naming the key.
float parse_number(const std::string& s, const std::string& key, bool allow_zero = false);
uint32_t parse_count(const std::string& s, const std::string& key, uint32_t lo, uint32_t hi);

// The default camera: frames the scene's bounds from +Z like glref does (same eye, near and far).
CameraParams frame_bounds(const glm::vec3& lo, const glm::vec3& hi, float fovy_deg);
// `count` deterministic point and spot lights spread over the bounds, each with a finite range.
std::vector<WorldLight> generate_lights(const glm::vec3& lo, const glm::vec3& hi, int count);

}  // namespace tessera
