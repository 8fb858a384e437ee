// Workload "forward": one geometry pass shading every light per fragment (lights culled per draw by
// range, which cannot change the image), opaque and masked draws in glTF node order, then blended draws
// sorted back to front; RGBA16F HDR colour with D32F depth; ACES (Hill) tone mapping to sRGB.
#include <algorithm>
#include <cmath>

#include "post.h"
#include "scene_gpu.h"
#include "lighting.h"
#include "shading.h"
#include "sim/common.h"
#include "workload.h"

namespace tessera {

namespace {

template <bool kMasked>
class ForwardFS final : public FragmentShader {
 public:
  const char* name() const override { return kMasked ? "forward.pbr_masked" : "forward.pbr"; }
  ShaderCost cost() const override { return {120, 5, kMeshVaryings, 60}; }
  bool may_discard() const override { return kMasked; }
  void run(FragmentQuad& q) const override {
    const MaterialUniforms& m = q.res->u<DrawUniforms>().material;
    SurfacePoint s[4];
    glm::vec3 emissive[4];
    float ao[4], alpha[4];
    evaluate_material(q, s, emissive, ao, alpha);
    const LightSet ls = light_set(*q.res);
    const uint32_t* list = reinterpret_cast<const uint32_t*>(q.res->buffers[kBufLightIndices]->bytes.data()) + m.light_offset;
    for (int lane = 0; lane < 4; ++lane) {
      if (kMasked && alpha[lane] < m.alpha_cutoff) q.discarded |= 1u << lane;
      glm::vec3 c = glm::vec3(m.ambient) * s[lane].albedo * ao[lane] + emissive[lane];
      // Lighting needs no derivatives, so helper and discarded lanes skip it: their colour is dropped.
      if (((q.live & ~q.discarded) >> lane) & 1) c += shade_lights(ls, list, m.light_count, s[lane], *q.counters);
      q.color[0][lane] = glm::vec4(c, alpha[lane]);
    }
  }
};

const FragmentShader* forward_fs(bool masked) {
  static const ForwardFS<false> opaque;
  static const ForwardFS<true> masked_fs;
  static const bool r = (register_shader(&opaque), register_shader(&masked_fs), true);
  (void)r;
  return masked ? static_cast<const FragmentShader*>(&masked_fs) : &opaque;
}
// Registered at start-up, not on first use, so a replay finds them by name without running the workload.
const bool shaders_registered = (forward_fs(false), true);

class Forward final : public Workload {
 public:
  std::string name() const override { return "forward"; }
  std::string description() const override {
    return "forward shading: GGX + Lambert, every light per fragment, opaque/masked then sorted blended, ACES";
  }
  std::vector<OptionSpec> options() const override {
    return {{"exposure", "1", {}, "linear exposure multiplier before tone mapping"},
            {"ambient", "0.03", {}, "ambient radiance (grey) added as ambient x albedo x AO"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    exposure_ = parse_positive(v.at("exposure"), "exposure");
    ambient_ = parse_positive(v.at("ambient"), "ambient", true);
  }
  void prepare(Device& dev, const Scene& scene) override {
    scene_ = &scene;
    gpu_ = upload_scene(dev, scene);
  }
  FrameOutput render(Device& dev, const FrameInput& in) override;

 private:
  static float parse_positive(const std::string& s, const std::string& key, bool allow_zero = false) {
    char* end = nullptr;
    float v = std::strtof(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0' || !std::isfinite(v) || v < 0.0f || (!allow_zero && v == 0.0f))
      throw InputError("--set: bad value '" + s + "' for " + key + " (a " + (allow_zero ? "non-negative" : "positive") +
                       " number)");
    return v;
  }
  const Scene* scene_ = nullptr;
  GpuScene gpu_;
  float exposure_ = 1.0f, ambient_ = 0.03f;
  LightBuffers light_buffers_;
  ResourceId index_buffer_ = kNoResource;
};

FrameOutput Forward::render(Device& dev, const FrameInput& in) {
  const Scene& scene = *scene_;
  // Lights for this frame, and each draw's list of lights that can reach its bounds.
  std::vector<GpuLight> lights = pack_lights(in.lights);
  struct Item {
    const DrawItem* draw;
    uint32_t light_offset, light_count;
    float distance;
  };
  std::vector<Item> opaque, blended;
  std::vector<uint32_t> indices;
  const glm::vec3 eye = in.camera.eye;
  for (const DrawItem& d : in.scene.draws) {
    const Primitive& p = scene.meshes[d.mesh].primitives[d.primitive];
    std::vector<uint32_t> touching = in.lights.empty() ? std::vector<uint32_t>{} : lights_touching(lights, d.world_min, d.world_max);
    Item it{&d, uint32_t(indices.size()), uint32_t(touching.size()), glm::length((d.world_min + d.world_max) * 0.5f - eye)};
    indices.insert(indices.end(), touching.begin(), touching.end());
    const Material* mat = p.material >= 0 ? &scene.materials[p.material] : nullptr;
    if (mat && mat->alpha_mode == AlphaMode::Blend) blended.push_back(it);
    else opaque.push_back(it);
  }
  if (indices.empty()) indices.push_back(0);
  std::stable_sort(blended.begin(), blended.end(), [](const Item& a, const Item& b) { return a.distance > b.distance; });

  upload_lights(dev, lights, light_buffers_);
  if (index_buffer_ != kNoResource) dev.destroy(index_buffer_);
  index_buffer_ = dev.create_buffer("light_indices", indices.size() * 4);
  dev.upload_buffer(index_buffer_, 0, indices.data(), indices.size() * 4);

  RenderGraph g(dev);
  TextureDesc cd;
  cd.name = "hdr";
  cd.format = Format::RGBA16F;
  cd.width = in.width;
  cd.height = in.height;
  auto hdr = g.create_texture(cd);
  TextureDesc dd = cd;
  dd.name = "depth";
  dd.format = Format::D32F;
  auto depth = g.create_texture(dd);
  TextureDesc od = cd;
  od.name = "display";
  od.format = Format::RGBA8_SRGB;
  auto display = g.create_texture(od);
  g.mark_output(hdr);
  g.mark_output(display);

  const glm::mat4 view_proj = in.proj * in.view;
  auto draw_items = [&, view_proj](Device& d, const std::vector<Item>& items, bool blend) {
    for (const Item& it : items) {
      const DrawItem& di = *it.draw;
      const Primitive& p = scene.meshes[di.mesh].primitives[di.primitive];
      const Material* mat = p.material >= 0 ? &scene.materials[p.material] : nullptr;
      DrawCommand cmd;
      bind_primitive(gpu_.meshes[di.mesh][di.primitive], cmd);
      DrawUniforms u;
      u.mesh.model = di.world;
      u.mesh.normal_matrix = glm::transpose(glm::inverse(di.world));
      u.mesh.view_proj = view_proj;
      bind_material(mat, gpu_, u.material, cmd.bindings);
      if (!p.colors.empty()) u.material.texture_mask |= 1u << 8;
      u.material.camera_pos = glm::vec4(eye, 1.0f);
      u.material.ambient = glm::vec4(glm::vec3(ambient_), 0.0f);
      u.material.light_offset = it.light_offset;
      u.material.light_count = it.light_count;
      cmd.bindings.set_uniforms(u);
      light_buffers_.bind(cmd.bindings);
      cmd.bindings.buffers[kBufLightIndices] = index_buffer_;
      cmd.pipeline.vs = mesh_vs();
      const bool masked = mat && mat->alpha_mode == AlphaMode::Mask;
      cmd.pipeline.fs = forward_fs(masked);
      cmd.pipeline.raster.cull = (mat && mat->double_sided) ? CullMode::None : CullMode::Back;
      if (blend) {
        cmd.pipeline.depth_stencil.depth_write = false;
        BlendTarget& bt = cmd.pipeline.blend[0];
        bt.enable = true;
        bt.src_color = BlendFactor::SrcAlpha;
        bt.dst_color = BlendFactor::OneMinusSrcAlpha;
        bt.src_alpha = BlendFactor::One;
        bt.dst_alpha = BlendFactor::OneMinusSrcAlpha;
      }
      cmd.label = scene.meshes[di.mesh].name;
      d.draw(cmd);
    }
  };

  g.add_pass(
      "forward", PassKind::Geometry,
      [&](RenderGraph::Builder& b) {
        RenderGraph::Attachment c;
        c.texture = hdr;
        c.load = LoadOp::Clear;
        b.attach(c);
        RenderGraph::Attachment z;
        z.texture = depth;
        z.load = LoadOp::Clear;
        z.clear_depth = 1.0f;
        b.attach(z);
      },
      [&](Device& d, const RenderGraph::Context&) {
        draw_items(d, opaque, false);
        draw_items(d, blended, true);
      });
  add_tonemap_pass(g, hdr, display, exposure_);
  g.compile();
  g.execute();
  FrameOutput out;
  out.hdr = g.physical(hdr);
  out.display = g.physical(display);
  out.culled = g.culled();
  return out;
}

const bool registered = (register_workload("forward", [] { return std::make_unique<Forward>(); }), true);

}  // namespace

}  // namespace tessera
