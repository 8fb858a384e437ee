// Workloads build each frame as a render graph on the device. One interface; implementations register
// by name and are chosen with --workload; their options are declared once with defaults and docs.
#pragma once
#include <functional>
#include <map>
#include <memory>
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

struct FrameOutput {
  ResourceId hdr = kNoResource;       // linear HDR colour before tone mapping (frame.exr)
  ResourceId display = kNoResource;   // RGBA8_SRGB display image (frame.png)
  std::vector<RenderGraph::Culled> culled;
};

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
  virtual FrameOutput render(Device& dev, const FrameInput& in) = 0;
};

using WorkloadFactory = std::function<std::unique_ptr<Workload>()>;
void register_workload(const std::string& name, WorkloadFactory f);
std::vector<std::string> workload_names();
// Throws InputError listing the known names when `name` is unknown.
std::unique_ptr<Workload> make_workload(const std::string& name);
// Checks --set values against the workload's options (unknown key or value: InputError listing the valid
// ones) and returns every option's resolved value.
std::map<std::string, std::string> resolve_options(const Workload& w, const std::map<std::string, std::string>& set);

// The default camera: frames the scene's bounds from +Z like glref does (same eye, near and far).
CameraParams frame_bounds(const glm::vec3& lo, const glm::vec3& hi, float fovy_deg);
// `count` deterministic point and spot lights spread over the bounds, each with a finite range.
std::vector<WorldLight> generate_lights(const glm::vec3& lo, const glm::vec3& hi, int count);

}  // namespace tessera
