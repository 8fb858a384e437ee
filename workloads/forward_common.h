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
#include "frame/feature.h"
#include "gbuffer.h"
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
  DepthOnly,    // pre-pass: opaque without a fragment shader, masked with an alpha-test-only one
  DepthNormals, // pre-pass that also writes the shading normal (for screen-space effects)
  DepthNormalsAlbedo,  // ... and albedo + metallic (for the screen-space lighting effects)
  Shade,        // nearer-depth test with writes (no pre-pass)
  ShadeEqual,   // after a pre-pass: depth EQUAL, no writes
  Blend,        // source-over blending, nearer-depth test, no writes
};

// How a frame's draws are issued. Resource ids are the device's: a pass fills in the graph resources
// (light grid and lists, screen-space AO) when it executes.
struct ForwardDrawer {
  const Scene* scene = nullptr;
  const GpuScene* gpu = nullptr;
  const LightBuffers* lights = nullptr;
  ResourceId view = kNoResource;           // the per-view block
  bool reversed_z = false;
  float ambient = 0.03f;
  bool specular_occlusion = false;
  LightSource source = LightSource::DrawRange;
  ResourceId light_indices = kNoResource;  // kBufLightIndices
  ResourceId light_grid = kNoResource;     // kBufLightGrid (tiles, clusters)
  const LightGridParams* grid = nullptr;   // tiles, clusters
  ResourceId ao = kNoResource;             // kTexScreenAO: the frame's ambient occlusion, when it has one

  void draw(Device& dev, const std::vector<ForwardItem>& items, DrawPhase phase) const;
};
// Each item's list of the lights that can reach its world bounds (ascending), appended to `indices`.
void assign_draw_lights(std::vector<ForwardItem>& items, const std::vector<GpuLight>& lights,
                        std::vector<uint32_t>& indices);

// The lit shader of a light source (masked: with the alpha test), the pre-pass alpha-test shader and the
// depth/normal pre-pass shader (writes the octahedral shading normal, RGB10A2).
const FragmentShader* lit_fs(LightSource source, bool masked);
const FragmentShader* alpha_test_fs();
const FragmentShader* prepass_normals_fs(bool masked, bool albedo = false);
inline constexpr NormalEncoding kPrepassNormals = NormalEncoding::OctRgb10a2;

// Options every lighting workload has: exposure, ambient, depth; the forward family adds msaa.
std::vector<OptionSpec> lighting_common_options();
std::vector<OptionSpec> forward_common_options();
struct ForwardCommonConfig {
  float exposure = 1.0f, ambient = 0.03f;
  uint32_t msaa = 1;
  bool reversed_z = false;
  bool specular_occlusion = false;
};
ForwardCommonConfig parse_forward_common(const std::map<std::string, std::string>& v);

// HDR colour (single-sample output), the colour actually rendered to (MSAA or the same), depth and
// (with a depth/normal pre-pass) normals.
struct ForwardTargets {
  RenderGraph::Handle hdr = -1, color = -1, depth = -1, normals = -1;
  uint32_t samples = 1;
  bool reversed_z = false;
  RenderGraph::Attachment color_attachment() const;  // cleared; resolves into hdr when MSAA
  RenderGraph::Attachment depth_attachment(LoadOp load) const;
};

// Base of the forward-family workloads: the scene on the device, the common options, the light buffers,
// and the frame's nodes: an optional depth (and normal) pre-pass, then the lit pass.
class ForwardFamilyWorkload : public Workload {
 public:
  void prepare(Device& dev, const Scene& scene) override {
    scene_ = &scene;
    gpu_ = upload_scene(dev, scene);
  }
  float exposure() const override { return common_.exposure; }
  float ambient() const override { return common_.ambient; }
  bool reversed_z() const override { return common_.reversed_z; }

 protected:
  // What one frame's nodes share, valid from frame_nodes() until the frame has run.
  struct Frame {
    std::vector<GpuLight> lights;  // the frame's lights as uploaded
    ForwardDraws draws;
    ForwardTargets targets;
    ForwardDrawer drawer;
    bool prepass = false;  // a depth pre-pass runs (the lit pass loads its depth and tests EQUAL)
    bool normals = false;  // the pre-pass also writes normals
    bool albedo = false;   // ... and gbuffer.albedo_metallic (RGBA8_SRGB: albedo, metallic)
  };
  // Starts a frame: draw lists, light buffers, the drawer of `source`.
  void begin_frame(Device& dev, const FrameInput& in, LightSource source);
  // Uploads the per-draw light lists (ForwardItem offsets into `indices`) and points the drawer at them.
  void upload_draw_lights(Device& dev, std::vector<uint32_t> indices);
  // Whether the frame's effects need the depth (and normals) only a pre-pass gives the forward family.
  static bool prepass_wanted(const std::set<std::string>& wanted) {
    return wanted.count("depth") > 0 || wanted.count("normals") > 0;
  }
  // "depth_prepass": opaque and masked draws into depth (and normals when `normals`); publishes `depth`
  // (and `normals`).
  // With `albedo` also gbuffer.albedo_metallic (and normals, whose RT1 carries the roughness).
  FrameNode prepass_node(bool normals, bool albedo = false);
  // The lit node `name`: reads `ao` when published and, after a pre-pass, `depth`; publishes `hdr`.
  // `before_lit(f)` adds the passes that must run first in the node (light culling).
  FrameNode lit_node(const std::string& name, std::function<void(FrameBuild&)> before_lit = {});
  // The frame's colour (and, without a pre-pass, depth) targets, made by the first node that needs them.
  void make_targets(FrameBuild& f);
  // The graph's view of the workload's per-frame device buffers (light records, per-draw lists).
  void import_light_buffers(FrameBuild& f);

  const Scene* scene_ = nullptr;
  GpuScene gpu_;
  ForwardCommonConfig common_;
  LightBuffers light_buffers_;
  ResourceId index_buffer_ = kNoResource;  // per-draw light lists (forward, deferred's blended draws)
  Frame frame_;
  RenderGraph::Handle lights_h_ = -1, cull_h_ = -1, indices_h_ = -1;
  RenderGraph::Handle grid_h_ = -1, lists_h_ = -1;  // light grid and lists (graph buffers of the frame)
};

// Base of the workloads that build light lists in compute (forward-plus, clustered): the view-space
// light spheres, the per-tile or per-cluster list headers ("grid") and the lists, as graph buffers.
class LightGridWorkload : public ForwardFamilyWorkload {
 protected:
  // The parameters every grid shares: view, projection, size, light count, list capacity, depth range.
  LightGridParams grid_params(const FrameInput& in, uint32_t light_count) const;
  // The "light_bounds" compute pass (every light's view-space bounding sphere) into a new graph buffer,
  // and the grid and list buffers of these sizes.
  void add_light_bounds_pass(FrameBuild& f, const std::string& grid_name, size_t grid_bytes,
                             const std::string& lists_name, size_t lists_bytes);
  // A dispatch of a list-building shader: reads the spheres, writes the grid and the lists.
  DispatchCommand list_dispatch(const ComputeShader* cs, glm::uvec3 groups, const RenderGraph::Context& ctx) const;

  uint32_t capacity_ = 0xFFFFFFFFu;  // list_capacity (0xFFFFFFFF: all lights)
  LightGridParams grid_;             // this frame's (shader uniforms point at it)
  RenderGraph::Handle spheres_h_ = -1;
};

// `list_capacity` of the tiled and clustered workloads: indices reserved per list ('all' = the light
// count, parsed as 0xFFFFFFFF); `per` names the list ("tile list"), `owner` what has it ("tile").
OptionSpec list_capacity_option(const std::string& per, const std::string& owner);
uint32_t parse_list_capacity(const std::string& value);

// Replaces a per-frame device buffer with a new one of `bytes` (at least 4).
ResourceId recreate_buffer(Device& dev, ResourceId& slot, const std::string& name, size_t bytes);

}  // namespace tessera
