// What the forward-family workloads (forward, forward-plus, clustered) share: the draw list in its order
// (opaque and masked in glTF node order, then blended back to front), material binding, blend and depth
// state per phase, the lit fragment shaders (which differ only in where a fragment finds its light
// list), the depth-only pre-pass shaders, MSAA targets with their resolve, and the common options.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "light_culling.h"
#include "lighting.h"
#include "scene_gpu.h"
#include "shading.h"
#include "workload.h"

namespace tessera {

// Where a lit fragment finds its lights.
enum class LightSource : uint8_t {
  DrawRange,  // forward: material.light_offset/light_count in kBufLightIndices; offset kListAllLights = all
  Tiles,      // forward-plus: its screen tile's list (light_culling.h)
  Clusters,   // clustered: its cluster's list
};

struct ForwardItem {
  const DrawItem* draw = nullptr;
  const Material* material = nullptr;  // nullptr: default material
  uint32_t light_offset = 0, light_count = 0;
  float distance = 0.0f;               // eye to the centre of the world bounds
  bool masked() const { return material && material->alpha_mode == AlphaMode::Mask; }
};

struct ForwardDraws {
  std::vector<ForwardItem> opaque;   // opaque and masked, node order
  std::vector<ForwardItem> blended;  // back to front (stable)
};
ForwardDraws collect_draws(const Scene& scene, const FrameInput& in);

// Uniforms of the forward lit shaders: the draw's, then the world bounds its light list was culled to.
struct ForwardDrawUniforms {
  DrawUniforms draw;
  glm::vec4 bounds_min{0.0f}, bounds_max{0.0f};
  uint32_t light_count_all = 0, pad[3] = {0, 0, 0};
};

// Uniforms of the tiled and clustered lit shaders: the draw's, then the light grid's.
struct GridDrawUniforms {
  DrawUniforms draw;
  LightGridParams grid;
};

enum class DrawPhase : uint8_t {
  DepthOnly,   // pre-pass: opaque without a fragment shader, masked with an alpha-test-only one
  Shade,       // depth test LESS with writes (no pre-pass)
  ShadeEqual,  // after a pre-pass: depth EQUAL, no writes
  Blend,       // source-over blending, depth LESS, no writes
};

struct ForwardDrawer {
  const Scene* scene = nullptr;
  const GpuScene* gpu = nullptr;
  const LightBuffers* lights = nullptr;
  glm::mat4 view_proj{1.0f};
  glm::vec3 eye{0.0f};
  float ambient = 0.03f;
  LightSource source = LightSource::DrawRange;
  ResourceId light_indices = kNoResource;  // kBufLightIndices
  ResourceId light_grid = kNoResource;     // kBufLightGrid (tiles, clusters)
  const LightGridParams* grid = nullptr;   // tiles, clusters

  void draw(Device& dev, const std::vector<ForwardItem>& items, DrawPhase phase) const;
};
// A drawer for this frame's camera with the given lights and light source (lists and grid unset).
ForwardDrawer make_drawer(const Scene& scene, const GpuScene& gpu, const LightBuffers& lights, const FrameInput& in,
                          float ambient, LightSource source);
// Each item's list of the lights that can reach its world bounds (ascending), appended to `indices`.
void assign_draw_lights(std::vector<ForwardItem>& items, const std::vector<GpuLight>& lights,
                        std::vector<uint32_t>& indices);

// The lit shader of a light source (masked: with the alpha test) and the pre-pass alpha-test shader.
const FragmentShader* lit_fs(LightSource source, bool masked);
const FragmentShader* alpha_test_fs();

// Options every forward-family workload has: exposure, ambient, msaa.
std::vector<OptionSpec> forward_common_options();
struct ForwardCommonConfig {
  float exposure = 1.0f, ambient = 0.03f;
  uint32_t msaa = 1;
};
ForwardCommonConfig parse_forward_common(const std::map<std::string, std::string>& v);
// A positive (or, with allow_zero, non-negative) number, or an InputError naming the key.
float parse_number(const std::string& s, const std::string& key, bool allow_zero = false);
uint32_t parse_count(const std::string& s, const std::string& key, uint32_t lo, uint32_t hi);

// HDR colour (single-sample output), the colour actually rendered to (MSAA or the same) and depth.
struct ForwardTargets {
  RenderGraph::Handle hdr = -1, color = -1, depth = -1, display = -1;
  uint32_t samples = 1;
  RenderGraph::Attachment color_attachment() const;  // cleared; resolves into hdr when MSAA
  RenderGraph::Attachment depth_attachment(LoadOp load) const;
};
ForwardTargets make_forward_targets(RenderGraph& g, uint32_t width, uint32_t height, uint32_t samples);
// The lit pass of a forward-family frame: opaque and masked draws in `opaque_phase`, then the blended
// ones, into the targets' colour and depth (depth cleared, or loaded after a pre-pass).
void add_forward_pass(RenderGraph& g, const std::string& name, const ForwardTargets& t, const ForwardDrawer& drawer,
                      const ForwardDraws& draws, DrawPhase opaque_phase, LoadOp depth_load);
// Adds the tone-map pass, compiles and executes the graph, and returns the frame's outputs.
FrameOutput finish_forward_frame(RenderGraph& g, const ForwardTargets& t, float exposure);

// Base of the forward-family workloads: the scene on the device, the common options, the light buffers.
class ForwardFamilyWorkload : public Workload {
 public:
  void prepare(Device& dev, const Scene& scene) override {
    scene_ = &scene;
    gpu_ = upload_scene(dev, scene);
  }

 protected:
  const Scene* scene_ = nullptr;
  GpuScene gpu_;
  ForwardCommonConfig common_;
  LightBuffers light_buffers_;
};

// Base of the workloads that build light lists in compute (forward-plus, clustered): the view-space
// light spheres, the per-tile or per-cluster list headers ("grid") and the lists, and what both build
// them with.
class LightGridWorkload : public ForwardFamilyWorkload {
 protected:
  // The parameters every grid shares: view, projection, size, light count, list capacity, depth range.
  LightGridParams grid_params(const FrameInput& in, uint32_t light_count) const;
  // Replaces the frame's buffers: spheres for p.light_count lights, then grid and lists of these sizes.
  void recreate_grid_buffers(Device& dev, const LightGridParams& p, const std::string& grid_name, size_t grid_bytes,
                             const std::string& lists_name, size_t lists_bytes);
  // The "light_bounds" compute pass: every light's view-space bounding sphere. `p` must outlive the graph.
  void add_light_bounds_pass(RenderGraph& g, const LightGridParams& p);
  // A dispatch of a list-building shader: reads the spheres, writes the grid and the lists.
  DispatchCommand list_dispatch(const ComputeShader* cs, glm::uvec3 groups, const LightGridParams& p) const;
  // Points the drawer's lit shaders at the grid and lists.
  void bind_lists(ForwardDrawer& drawer, const LightGridParams& p) const;

  uint32_t capacity_ = 0xFFFFFFFFu;  // list_capacity (0xFFFFFFFF: all lights)
  ResourceId spheres_ = kNoResource, grid_ = kNoResource, lists_ = kNoResource;
};

// `list_capacity` of the tiled and clustered workloads: indices reserved per list ('all' = the light
// count, parsed as 0xFFFFFFFF); `per` names the list ("tile list"), `owner` what has it ("tile").
OptionSpec list_capacity_option(const std::string& per, const std::string& owner);
uint32_t parse_list_capacity(const std::string& value);

// Replaces a per-frame device buffer with a new one of `bytes` (at least 4).
ResourceId recreate_buffer(Device& dev, ResourceId& slot, const std::string& name, size_t bytes);

}  // namespace tessera
