// Workload "deferred": a geometry pass writes the G-buffer (RT0 albedo + metallic RGBA8_SRGB, RT1 normal +
// roughness in the chosen encoding, RT2 emissive + AO RGBA8_SRGB, depth), a lighting pass reconstructs
// each pixel's position from depth and adds its lights, then blended materials are drawn forward on top
// and the result is tone-mapped. Variants:
//   lighting=fullscreen  one full-screen pass evaluating every light at every lit pixel
//   lighting=volumes     a base draw (ambient + emissive), then per light a stencil-marking draw of its
//                        volume (sphere for points, cone for spots, z-fail counting) and a draw of the
//                        volume's back faces shading only the marked pixels, summed by additive blending
//   merge=subpass        G-buffer, lighting and blended draws in one render pass with subpasses; the
//                        lighting reads the G-buffer as input attachments, so it can be transient
//   msaa=2|4             per-sample G-buffer; full-screen lighting shades every sample and averages
//                        (volumes shade once per pixel from sample 0, so their edge pixels approximate)
#include <algorithm>
#include <cmath>
#include <map>

#include "forward_common.h"
#include "gbuffer.h"
#include "lighting.h"
#include "scene_gpu.h"
#include "shading.h"
#include "workload.h"

namespace tessera {

namespace {

template <NormalEncoding E, bool kMasked>
class GBufferFS final : public FragmentShader {
 public:
  GBufferFS() : name_(std::string("deferred.gbuffer.") + kEncodingNames[int(E)] + (kMasked ? ".masked" : "")) {}
  const char* name() const override { return name_.c_str(); }
  ShaderCost cost() const override { return {90, 5, kMeshVaryings, 0}; }
  bool may_discard() const override { return kMasked; }
  void run(FragmentQuad& q) const override {
    const MaterialUniforms& m = q.res->u<DrawUniforms>().material;
    SurfacePoint s[4];
    glm::vec3 emissive[4];
    float ao[4], alpha[4];
    evaluate_material(q, s, emissive, ao, alpha);
    for (int lane = 0; lane < 4; ++lane) {
      if (kMasked && alpha[lane] < m.alpha_cutoff) q.discarded |= 1u << lane;
      q.color[0][lane] = glm::vec4(s[lane].albedo, s[lane].metallic);
      q.color[1][lane] = encode_rt1<E>(s[lane].normal, s[lane].roughness);
      q.color[2][lane] = glm::vec4(emissive[lane] * m.emissive_encode_scale, ao[lane]);
    }
  }

 private:
  std::string name_;
};

// Uniforms of every lighting draw (base, full-screen, volume); the camera is in the view block.
struct LightingUniforms {
  glm::mat4 model{1.0f};           // volume mesh to world
  glm::vec4 ambient{0.0f};
  float emissive_decode_scale = 1.0f;
  uint32_t width = 0, height = 0, samples = 1;
  uint32_t light_index = 0, specular_occlusion = 0, pad[2] = {0, 0};
};

// Full-screen triangle at the far plane: with the depth test that passes farther surfaces (GREATER, or
// LESS under reversed-Z) against the G-buffer depth it reaches exactly the pixels that hold geometry
// (the background stays at the clear depth, the far plane).
class FarFullscreenVS final : public VertexShader {
 public:
  const char* name() const override { return "deferred.fullscreen_far.vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {8, 0, 0, 0}; }
  void run(const ShaderResources& res, const VertexInput& in, VertexOutput& out) const override {
    const float x = float((in.vertex_index << 1) & 2), y = float(in.vertex_index & 2);
    out.clip = glm::vec4(x * 2.0f - 1.0f, 1.0f - y * 2.0f, far_depth(view_uniforms(res).reversed_z != 0), 1.0f);
  }
};

class VolumeVS final : public VertexShader {
 public:
  const char* name() const override { return "deferred.volume.vs"; }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {32, 0, 0, 0}; }
  void run(const ShaderResources& res, const VertexInput& in, VertexOutput& out) const override {
    const LightingUniforms& u = res.u<LightingUniforms>();
    out.clip = view_uniforms(res).view_proj * (u.model * glm::vec4(glm::vec3(in.attr[kAttrPosition]), 1.0f));
  }
};

enum class LightMode { Base, AllLights, OneLight };
constexpr const char* kModeNames[] = {"base", "fullscreen", "volume"};

// Reads the G-buffer at a pixel (textures by texel fetch, or input attachments on chip) and lights it.
template <NormalEncoding E, bool kInputs, LightMode kMode>
class LightingFS final : public FragmentShader {
 public:
  LightingFS()
      : name_(std::string("deferred.light.") + kModeNames[int(kMode)] + "." + kEncodingNames[int(E)] +
              (kInputs ? ".input" : "")) {}
  const char* name() const override { return name_.c_str(); }
  ShaderCost cost() const override {
    // G-buffer decode and position reconstruction; the light loop's cost is per light.
    return {kMode == LightMode::Base ? 24u : 48u, 0, 0, kMode == LightMode::Base ? 0u : 60u};
  }
  void run(FragmentQuad& q) const override {
    const LightingUniforms& u = q.res->u<LightingUniforms>();
    const ViewUniforms& view = view_uniforms(*q.res);
    const LightSet ls = light_set(*q.res);
    // Only the full-screen loop shades every sample; base and volume draws write MSAA targets per pixel.
    const uint32_t samples = kMode == LightMode::AllLights ? u.samples : 1;
    const uint32_t alive = q.live & ~q.discarded;
    for (int lane = 0; lane < 4; ++lane) {
      q.color[0][lane] = glm::vec4(0.0f);
      if (!((alive >> lane) & 1)) continue;
      const int px = q.x + (lane & 1), py = q.y + (lane >> 1);
      glm::vec3 sum(0.0f);
      uint32_t lit = 0;
      // The frame's screen-space AO (one value per pixel) darkens the ambient term with the material's.
      const bool sao = kMode != LightMode::OneLight && q.res->textures[kTexScreenAO];
      const float screen = sao ? screen_ao(*q.res, px, py, *q.sampling) : 1.0f;
      for (uint32_t smp = 0; smp < samples; ++smp) {
        glm::vec4 t[4];
        for (int i = 0; i < 4; ++i) {
          if constexpr (kInputs) t[i] = q.input_attachments[i]->load(0, 0, uint32_t(px), uint32_t(py), smp);
          else t[i] = fetch_texel(*q.res->textures[i], glm::ivec2(px, py), 0, 0, smp, *q.sampling);
        }
        const float depth = t[3].x;
        if (is_background(view, depth)) continue;  // background sample: nothing to light (MSAA edges)
        ++lit;
        glm::vec4 ndc((float(px) + 0.5f) / float(u.width) * 2.0f - 1.0f, 1.0f - (float(py) + 0.5f) / float(u.height) * 2.0f,
                      depth, 1.0f);
        glm::vec4 w = view.inv_view_proj * ndc;
        SurfacePoint s;
        s.position = glm::vec3(w) / w.w;
        decode_rt1<E>(t[1], s.normal, s.roughness);
        s.albedo = glm::vec3(t[0]);
        s.metallic = t[0].a;
        glm::vec3 v = glm::vec3(view.camera_pos) - s.position;
        const float vl = glm::length(v);
        s.view = vl > 0.0f ? v / vl : s.normal;
        const float ao = sao ? t[2].a * screen : t[2].a;
        if constexpr (kMode == LightMode::Base) {
          sum += glm::vec3(u.ambient) * s.albedo * ao + glm::vec3(t[2]) * u.emissive_decode_scale;
          if (u.specular_occlusion) sum += ambient_specular(s, ao, glm::vec3(u.ambient));
          q.counters->lit_fragments += 1;
        } else if constexpr (kMode == LightMode::AllLights) {
          glm::vec3 c = glm::vec3(u.ambient) * s.albedo * ao + glm::vec3(t[2]) * u.emissive_decode_scale;
          if (u.specular_occlusion) c += ambient_specular(s, ao, glm::vec3(u.ambient));
          sum += c + shade_lights(ls, nullptr, ls.count, s, *q.counters, false, buffer_sink(q.sampling));
        } else {
          sum += shade_lights(ls, &u.light_index, 1, s, *q.counters, true);
        }
      }
      // Alpha as a forward render resolves it: the covered share of the samples (volumes add none).
      q.color[0][lane] = glm::vec4(sum / float(samples), kMode == LightMode::OneLight ? 0.0f : float(lit) / float(samples));
    }
  }

 private:
  std::string name_;
};

// Every shader variant, registered at start-up so a replay finds them by name.
struct Shaders {
  const FragmentShader* gbuffer[3][2];                // [encoding][masked]
  const FragmentShader* lighting[3][2][3];            // [encoding][inputs][mode]
  FarFullscreenVS far_vs;
  VolumeVS volume_vs;
};

template <NormalEncoding E> void make_encoding(Shaders& s) {
  static const GBufferFS<E, false> g0;
  static const GBufferFS<E, true> g1;
  static const LightingFS<E, false, LightMode::Base> l00;
  static const LightingFS<E, false, LightMode::AllLights> l01;
  static const LightingFS<E, false, LightMode::OneLight> l02;
  static const LightingFS<E, true, LightMode::Base> l10;
  static const LightingFS<E, true, LightMode::AllLights> l11;
  static const LightingFS<E, true, LightMode::OneLight> l12;
  const int e = int(E);
  s.gbuffer[e][0] = &g0;
  s.gbuffer[e][1] = &g1;
  s.lighting[e][0][0] = &l00;
  s.lighting[e][0][1] = &l01;
  s.lighting[e][0][2] = &l02;
  s.lighting[e][1][0] = &l10;
  s.lighting[e][1][1] = &l11;
  s.lighting[e][1][2] = &l12;
}

const Shaders& shaders() {
  static const Shaders* s = [] {
    auto* p = new Shaders();
    make_encoding<NormalEncoding::XyzRgb10a2>(*p);
    make_encoding<NormalEncoding::OctRgb10a2>(*p);
    make_encoding<NormalEncoding::XyzRgba16f>(*p);
    for (auto& e : p->gbuffer)
      for (const FragmentShader* f : e) register_shader(f);
    for (auto& e : p->lighting)
      for (auto& i : e)
        for (const FragmentShader* f : i) register_shader(f);
    register_shader(&p->far_vs);
    register_shader(&p->volume_vs);
    return p;
  }();
  return *s;
}
const bool shaders_registered = (shaders(), true);

// Unit light volumes: an icosphere (80 faces) scaled so its faces lie outside the unit sphere, and a
// 16-sided cone (apex at the origin, axis -Z, height 1, base circumscribing the unit circle).
struct VolumeMesh {
  std::vector<float> positions;
  std::vector<uint32_t> indices;
};
VolumeMesh make_sphere() {
  VolumeMesh m;
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  std::vector<glm::vec3> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                              {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p = glm::normalize(p);
  std::vector<glm::uvec3> f = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                               {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                               {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  std::map<std::pair<uint32_t, uint32_t>, uint32_t> mid;
  auto midpoint = [&](uint32_t a, uint32_t b) {
    auto key = std::minmax(a, b);
    auto it = mid.find(key);
    if (it != mid.end()) return it->second;
    v.push_back(glm::normalize(v[a] + v[b]));
    return mid[key] = uint32_t(v.size() - 1);
  };
  std::vector<glm::uvec3> f2;
  for (auto& tri : f) {
    uint32_t a = midpoint(tri.x, tri.y), b = midpoint(tri.y, tri.z), c = midpoint(tri.z, tri.x);
    f2.insert(f2.end(), {{tri.x, a, c}, {tri.y, b, a}, {tri.z, c, b}, {a, b, c}});
  }
  // The smallest distance from the centre to a face plane: scaling by its inverse puts every face
  // outside the unit sphere, so the mesh contains the light's range sphere.
  float inradius = 1.0f;
  for (auto& tri : f2) {
    glm::vec3 n = glm::normalize(glm::cross(v[tri.y] - v[tri.x], v[tri.z] - v[tri.x]));
    inradius = std::min(inradius, std::abs(glm::dot(n, v[tri.x])));
  }
  const float scale = 1.0f / inradius * (1.0f + 1e-4f);
  for (auto& p : v) m.positions.insert(m.positions.end(), {p.x * scale, p.y * scale, p.z * scale});
  for (auto& tri : f2) m.indices.insert(m.indices.end(), {tri.x, tri.y, tri.z});
  return m;
}
constexpr int kConeSides = 16;
VolumeMesh make_cone() {
  VolumeMesh m;
  const float kPi = 3.14159265358979f;
  const float r = 1.0f / std::cos(kPi / kConeSides) * (1.0f + 1e-4f);
  m.positions = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, -1.0f};  // apex, base centre
  for (int i = 0; i < kConeSides; ++i) {
    const float a = 2.0f * kPi * float(i) / kConeSides;
    m.positions.insert(m.positions.end(), {r * std::cos(a), r * std::sin(a), -1.0f});
  }
  for (uint32_t i = 0; i < kConeSides; ++i) {
    const uint32_t a = 2 + i, b = 2 + (i + 1) % kConeSides;
    m.indices.insert(m.indices.end(), {0u, a, b});  // side, outward facing (counter-clockwise outside)
    m.indices.insert(m.indices.end(), {1u, b, a});  // base
  }
  return m;
}

struct GpuVolume {
  ResourceId vertices = kNoResource, indices = kNoResource;
  uint32_t index_count = 0;
};

class Deferred final : public ForwardFamilyWorkload {
 public:
  std::string name() const override { return "deferred"; }
  std::string description() const override {
    return "deferred shading: G-buffer, full-screen or light-volume (stencil) lighting, optional subpass merge, "
           "blended materials forward on top, ACES";
  }
  std::vector<OptionSpec> options() const override {
    std::vector<OptionSpec> o = {
        {"lighting", "fullscreen", {"fullscreen", "volumes"},
         "full-screen pass over every light, or per-light volumes with the stencil test"},
        {"merge", "none", {"none", "subpass"},
         "separate passes, or one render pass with subpasses and a transient G-buffer (input attachments)"},
        {"normals", "oct-rgb10a2", {"xyz-rgb10a2", "oct-rgb10a2", "xyz-rgba16f"},
         "RT1 layout: xyz + 2-bit roughness in RGB10A2, octahedral + 10-bit roughness in RGB10A2, or xyz in RGBA16F"},
        {"msaa", "1", {"1", "2", "4"}, "samples per pixel of the G-buffer and depth"},
        {"gbuffer", "compact", {"compact", "float32"},
         "compact: RT0 and RT2 RGBA8_SRGB, RT1 per `normals`; float32: the same layouts in RGBA32F, unquantised "
         "(what the compact encodings cost in image and in bytes)"}};
    for (const OptionSpec& c : lighting_common_options()) o.push_back(c);
    return o;
  }
  void configure(const std::map<std::string, std::string>& v) override {
    common_ = parse_forward_common(v);
    volumes_ = v.at("lighting") == "volumes";
    subpass_ = v.at("merge") == "subpass";
    float32_ = v.at("gbuffer") == "float32";
    const std::string& n = v.at("normals");
    encoding_ = n == "xyz-rgb10a2" ? NormalEncoding::XyzRgb10a2
                : n == "oct-rgb10a2" ? NormalEncoding::OctRgb10a2 : NormalEncoding::XyzRgba16f;
  }
  void prepare(Device& dev, const Scene& scene) override {
    ForwardFamilyWorkload::prepare(dev, scene);
    auto upload = [&](const VolumeMesh& m, const std::string& name) {
      GpuVolume g;
      g.vertices = dev.create_buffer(name + ".positions", m.positions.size() * 4);
      dev.upload_buffer(g.vertices, 0, m.positions.data(), m.positions.size() * 4);
      g.indices = dev.create_buffer(name + ".indices", m.indices.size() * 4);
      dev.upload_buffer(g.indices, 0, m.indices.data(), m.indices.size() * 4);
      g.index_count = uint32_t(m.indices.size());
      return g;
    };
    sphere_ = upload(make_sphere(), "light_volume_sphere");
    cone_ = upload(make_cone(), "light_volume_cone");
    // UNORM emissive needs a scale: the largest emissive component of any material maps to 1.
    float max_emissive = 1.0f;
    for (const Material& m : scene.materials)
      for (int i = 0; i < 3; ++i) max_emissive = std::max(max_emissive, m.emissive_factor[i] * m.emissive_strength);
    emissive_scale_ = max_emissive;
  }
  std::vector<FrameNode> frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>& wanted) override;
  std::string why_missing(const std::string& name) const override {
    if (subpass_ && (name == "depth" || name == "normals" || name.rfind("gbuffer.", 0) == 0))
      return "deferred with merge=subpass keeps the G-buffer and depth on chip inside one render pass, where no pass "
             "can read neighbouring pixels; use --set merge=none";
    return "";
  }

 private:
  // What the G-buffer and lighting passes share in one frame.
  struct DeferredFrame {
    std::vector<const DrawItem*> opaque;
    RenderGraph::Handle albedo = -1, normal = -1, emissive = -1, depth = -1, hdr = -1, hdr_ms = -1;
    uint32_t width = 0, height = 0;
    bool has_blended = false;
  };
  void draw_gbuffer(Device& d, ResourceId view) const;
  // t[0..3]: the G-buffer and depth as textures (kNoResource: input attachments); `ao`: the frame's
  // screen-space AO or kNoResource.
  void draw_lighting(Device& d, ResourceId view, const ResourceId t[4], bool inputs, ResourceId ao) const;
  void add_gbuffer_targets(FrameBuild& f);
  void gbuffer_attachments(RenderGraph::Builder& b) const;
  int color_target(RenderGraph::Builder& b, LoadOp load, bool resolve_here) const;
  void add_subpass_merged(FrameBuild& f);
  void add_lighting(FrameBuild& f);

  GpuVolume sphere_, cone_;
  float emissive_scale_ = 1.0f;
  bool volumes_ = false, subpass_ = false;
  NormalEncoding encoding_ = NormalEncoding::OctRgb10a2;
  bool float32_ = false;  // gbuffer=float32: every G-buffer target RGBA32F; the shaders do not change
  DeferredFrame df_;
};

void Deferred::draw_gbuffer(Device& d, ResourceId view) const {
  const Scene& scene = *scene_;
  for (const DrawItem* di : df_.opaque) {
    const Primitive& p = scene.meshes[di->mesh].primitives[di->primitive];
    const Material* mat = p.material >= 0 ? &scene.materials[p.material] : nullptr;
    DrawCommand cmd;
    bind_primitive(gpu_.meshes[di->mesh][di->primitive], cmd);
    cmd.bindings.view = view;
    DrawUniforms u;
    u.mesh.model = di->world;
    u.mesh.normal_matrix = glm::transpose(glm::inverse(di->world));
    bind_material(mat, gpu_, u.material, cmd.bindings);
    if (!p.colors.empty()) u.material.texture_mask |= 1u << 8;
    u.material.emissive_encode_scale = 1.0f / emissive_scale_;
    cmd.bindings.set_uniforms(u);
    cmd.pipeline.vs = mesh_vs();
    const bool masked = mat && mat->alpha_mode == AlphaMode::Mask;
    cmd.pipeline.fs = shaders().gbuffer[int(encoding_)][masked ? 1 : 0];
    cmd.pipeline.raster.cull = (mat && mat->double_sided) ? CullMode::None : CullMode::Back;
    cmd.pipeline.depth_stencil.depth_compare = nearer(common_.reversed_z);
    cmd.label = scene.meshes[di->mesh].name;
    d.draw(cmd);
  }
}

// Rotation and scale taking the unit cone (apex at the origin, axis -Z) onto a spot light's cone.
glm::mat4 cone_model(const glm::vec3& pos, const glm::vec3& dir, float radius, float length) {
  const glm::vec3 z = -glm::normalize(dir);
  const glm::vec3 up = std::abs(z.y) < 0.99f ? glm::vec3(0.0f, 1.0f, 0.0f) : glm::vec3(1.0f, 0.0f, 0.0f);
  const glm::vec3 x = glm::normalize(glm::cross(up, z));
  const glm::vec3 y = glm::cross(z, x);
  glm::mat4 m(1.0f);
  m[0] = glm::vec4(x * radius, 0.0f);
  m[1] = glm::vec4(y * radius, 0.0f);
  m[2] = glm::vec4(z * length, 0.0f);
  m[3] = glm::vec4(pos, 1.0f);
  return m;
}

void Deferred::draw_lighting(Device& d, ResourceId view, const ResourceId t[4], bool inputs, ResourceId ao) const {
  const Shaders& sh = shaders();
  const std::vector<GpuLight>& lights = frame_.lights;
  const int e = int(encoding_), ii = inputs ? 1 : 0;
  LightingUniforms u;
  u.ambient = glm::vec4(glm::vec3(common_.ambient), 0.0f);
  u.emissive_decode_scale = emissive_scale_;
  u.width = df_.width;
  u.height = df_.height;
  u.samples = common_.msaa;
  u.specular_occlusion = common_.specular_occlusion ? 1u : 0u;
  auto base_cmd = [&](const FragmentShader* fs) {
    DrawCommand cmd;
    cmd.pipeline.fs = fs;
    cmd.bindings.view = view;
    for (int i = 0; i < 4; ++i) {
      cmd.bindings.textures[i] = inputs ? kNoResource : t[i];
      cmd.bindings.samplers[i].mag = cmd.bindings.samplers[i].min = Filter::Nearest;
      cmd.bindings.samplers[i].mip = MipFilter::None;
    }
    bind_screen_ao(cmd.bindings, ao);
    light_buffers_.bind(cmd.bindings);
    cmd.pipeline.raster.cull = CullMode::None;
    return cmd;
  };
  // Full-screen draws reach only pixels with geometry through the depth test (single-sampled targets);
  // with MSAA the lighting target has no depth attachment and the shader skips background samples.
  const bool depth_tested = volumes_ || common_.msaa == 1 || subpass_;
  auto fullscreen = [&](DrawCommand cmd, const std::string& label) {
    cmd.pipeline.vs = &sh.far_vs;
    cmd.pipeline.depth_stencil.depth_test = depth_tested;
    cmd.pipeline.depth_stencil.depth_write = false;
    cmd.pipeline.depth_stencil.depth_compare = farther(common_.reversed_z);
    cmd.bindings.set_uniforms(u);
    cmd.count = 3;
    cmd.label = label;
    d.draw(cmd);
  };
  if (!volumes_) {
    fullscreen(base_cmd(sh.lighting[e][ii][int(LightMode::AllLights)]), "lighting");
    return;
  }
  fullscreen(base_cmd(sh.lighting[e][ii][int(LightMode::Base)]), "ambient");
  BlendTarget add;
  add.enable = true;
  add.src_color = add.dst_color = add.src_alpha = add.dst_alpha = BlendFactor::One;
  for (uint32_t i = 0; i < lights.size(); ++i) {
    const GpuLight& l = lights[i];
    u.light_index = i;
    const float range = l.position_range.w;
    const int type = int(l.color_type.a);
    const glm::vec3 pos(l.position_range);
    const GpuVolume* vol = nullptr;
    if (type != int(LightType::Directional) && range > 0.0f) {
      const float outer = std::acos(std::clamp(-l.cone.y / std::max(l.cone.x, 1e-6f), -1.0f, 1.0f));
      if (type == int(LightType::Spot) && outer < 1.2f) {
        vol = &cone_;
        u.model = cone_model(pos, glm::vec3(l.direction), range * std::tan(outer), range);
      } else {
        vol = &sphere_;
        u.model = glm::mat4(range);
        u.model[3] = glm::vec4(pos, 1.0f);
      }
    }
    DrawCommand light = base_cmd(sh.lighting[e][ii][int(LightMode::OneLight)]);
    light.pipeline.blend[0] = add;
    if (!vol) {  // directional or unbounded: every lit pixel
      fullscreen(light, "light " + std::to_string(i));
      continue;
    }
    // Stencil marking (z-fail counting): back faces behind the surface add one, front faces behind it
    // take one away, so exactly the pixels whose surface lies inside the volume end non-zero.
    DrawCommand mark;
    mark.pipeline.vs = &sh.volume_vs;
    mark.pipeline.fs = nullptr;
    mark.pipeline.raster.cull = CullMode::None;
    mark.pipeline.depth_stencil.depth_write = false;
    mark.pipeline.depth_stencil.depth_compare = nearer(common_.reversed_z);
    mark.bindings.view = view;
    mark.pipeline.depth_stencil.stencil_test = true;
    mark.pipeline.depth_stencil.back.depth_fail = StencilOp::IncrementWrap;
    mark.pipeline.depth_stencil.front.depth_fail = StencilOp::DecrementWrap;
    for (auto& b : mark.pipeline.blend) b.write_mask = 0;
    mark.attributes[kAttrPosition].buffer = vol->vertices;
    mark.attributes[kAttrPosition].stride_bytes = 12;
    mark.attributes[kAttrPosition].format = AttribFormat::Float3;
    mark.index_buffer = vol->indices;
    mark.count = vol->index_count;
    mark.bindings.set_uniforms(u);
    mark.label = "light " + std::to_string(i) + " stencil";
    d.draw(mark);
    // Shading: the volume's back faces (so a camera inside the volume still covers it), where the
    // stencil is set; the stencil goes back to zero for the next light.
    light.pipeline.vs = &sh.volume_vs;
    light.pipeline.raster.cull = CullMode::Front;
    light.pipeline.depth_stencil.depth_test = false;
    light.pipeline.depth_stencil.depth_write = false;
    light.pipeline.depth_stencil.stencil_test = true;
    for (StencilFace* f : {&light.pipeline.depth_stencil.front, &light.pipeline.depth_stencil.back}) {
      f->compare = CompareOp::NotEqual;
      f->reference = 0;
      f->pass = StencilOp::Zero;
    }
    light.attributes[kAttrPosition] = mark.attributes[kAttrPosition];
    light.index_buffer = vol->indices;
    light.count = vol->index_count;
    light.bindings.set_uniforms(u);
    light.label = "light " + std::to_string(i);
    d.draw(light);
  }
}

std::vector<FrameNode> Deferred::frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>&) {
  begin_frame(dev, in, LightSource::DrawRange);
  df_ = DeferredFrame{};
  df_.width = in.width;
  df_.height = in.height;
  // Opaque and masked draws go to the G-buffer in node order; blended ones are drawn forward by the
  // forward workloads' drawer, back to front, each with the lights that can reach its bounds.
  for (const ForwardItem& it : frame_.draws.opaque) df_.opaque.push_back(it.draw);
  std::vector<uint32_t> indices;
  assign_draw_lights(frame_.draws.blended, frame_.lights, indices);
  upload_draw_lights(dev, std::move(indices));
  df_.has_blended = !frame_.draws.blended.empty();

  if (subpass_) {
    FrameNode node;
    node.name = "deferred";
    node.stage = Stage::Lighting;
    node.writes = {"hdr"};
    node.build = [this](FrameBuild& f) { add_subpass_merged(f); };
    return {node};
  }
  FrameNode gbuffer;
  gbuffer.name = "gbuffer";
  gbuffer.stage = Stage::Geometry;
  gbuffer.writes = {"depth", "normals", "gbuffer.albedo_metallic", "gbuffer.normal_roughness", "gbuffer.emissive_ao"};
  gbuffer.build = [this](FrameBuild& f) {
    add_gbuffer_targets(f);
    f.graph.add_pass(
        "gbuffer", PassKind::Geometry, [this](RenderGraph::Builder& b) { gbuffer_attachments(b); },
        [this, view = f.view_buffer](Device& d, const RenderGraph::Context&) { draw_gbuffer(d, view); });
    f.board.put("depth", df_.depth);
    f.board.put("normals", df_.normal);
    f.board.normal_encoding = encoding_;
    f.board.put("gbuffer.albedo_metallic", df_.albedo);
    f.board.put("gbuffer.normal_roughness", df_.normal);
    f.board.put("gbuffer.emissive_ao", df_.emissive);
  };
  FrameNode lighting;
  lighting.name = "lighting";
  lighting.stage = Stage::Lighting;
  lighting.reads = {"depth", "gbuffer.albedo_metallic", "gbuffer.normal_roughness", "gbuffer.emissive_ao"};
  lighting.optional_reads = {"ao"};
  lighting.writes = {"hdr"};
  lighting.build = [this](FrameBuild& f) { add_lighting(f); };
  return {gbuffer, lighting};
}

void Deferred::add_gbuffer_targets(FrameBuild& f) {
  const uint32_t n = common_.msaa;
  // The formats quantise, the shaders only lay the values out: in RGBA32F every value stays as computed.
  const auto compact = [&](Format f) { return float32_ ? Format::RGBA32F : f; };
  df_.albedo = f.graph.create_texture(f.texture("gbuffer.albedo_metallic", compact(Format::RGBA8_SRGB), n));
  df_.normal = f.graph.create_texture(f.texture("gbuffer.normal_roughness", compact(rt1_format(encoding_)), n));
  df_.emissive = f.graph.create_texture(f.texture("gbuffer.emissive_ao", compact(Format::RGBA8_SRGB), n));
  // Light volumes need a stencil: D24S8 then, else D32F (the precision position reconstruction wants).
  df_.depth = f.graph.create_texture(f.texture("depth", volumes_ ? Format::D24S8 : Format::D32F, n));
  df_.hdr = f.graph.create_texture(f.texture("hdr", Format::RGBA16F));
  // With MSAA the lit image and the blended draws live in a multisampled target, resolved into hdr.
  df_.hdr_ms = n > 1 ? f.graph.create_texture(f.texture("hdr_msaa", Format::RGBA16F, n)) : -1;
  import_light_buffers(f);
}

void Deferred::gbuffer_attachments(RenderGraph::Builder& b) const {
  RenderGraph::Attachment a;
  for (auto h : {df_.albedo, df_.normal, df_.emissive}) {
    a.texture = h;
    b.attach(a);
  }
  a.texture = df_.depth;
  a.clear_depth = far_depth(common_.reversed_z);
  b.attach(a);
}

int Deferred::color_target(RenderGraph::Builder& b, LoadOp load, bool resolve_here) const {
  RenderGraph::Attachment c;
  c.texture = df_.hdr_ms >= 0 ? df_.hdr_ms : df_.hdr;
  c.load = load;
  if (df_.hdr_ms >= 0 && resolve_here) c.resolve_to = df_.hdr;
  return b.attach(c);
}

void Deferred::add_subpass_merged(FrameBuild& f) {
  add_gbuffer_targets(f);
  f.graph.add_pass(
      "deferred", PassKind::Geometry,
      [this](RenderGraph::Builder& b) {
        for (RenderGraph::Handle h : {lights_h_, cull_h_, indices_h_}) b.read(h);
        gbuffer_attachments(b);                 // 0..3
        color_target(b, LoadOp::Clear, true);   // 4
        SubpassDesc s0, s1, s2;
        s0.colors = {0, 1, 2};
        s0.depth_stencil = 3;
        s1.colors = {4};
        s1.depth_stencil = 3;
        s1.inputs = {0, 1, 2, 3};
        s2.colors = {4};
        s2.depth_stencil = 3;
        std::vector<SubpassDesc> subs = {s0, s1};
        if (df_.has_blended) subs.push_back(s2);
        b.subpasses(subs);
      },
      [this, view = f.view_buffer](Device& d, const RenderGraph::Context&) {
        draw_gbuffer(d, view);
        d.next_subpass();
        const ResourceId none[4] = {kNoResource, kNoResource, kNoResource, kNoResource};
        draw_lighting(d, view, none, true, kNoResource);
        if (df_.has_blended) {
          d.next_subpass();
          frame_.drawer.draw(d, frame_.draws.blended, DrawPhase::Blend);
        }
      });
  f.board.put("hdr", df_.hdr);
}

void Deferred::add_lighting(FrameBuild& f) {
  const bool depth_attached = volumes_ || common_.msaa == 1;
  const RenderGraph::Handle ao = f.board.find("ao");
  f.graph.add_pass(
      "lighting", PassKind::Fullscreen,
      [&](RenderGraph::Builder& b) {
        for (auto h : {df_.albedo, df_.normal, df_.emissive, df_.depth}) b.read(h);
        for (RenderGraph::Handle h : {lights_h_, cull_h_, ao})
          if (h >= 0) b.read(h);
        color_target(b, LoadOp::Clear, !df_.has_blended);
        if (depth_attached) {
          // Read-only depth (stencil written by volumes) while the same depth is fetched as a texture.
          RenderGraph::Attachment z;
          z.texture = df_.depth;
          z.load = LoadOp::Load;
          b.attach(z);
        }
      },
      [this, ao, view = f.view_buffer](Device& d, const RenderGraph::Context& ctx) {
        const ResourceId t[4] = {ctx(df_.albedo), ctx(df_.normal), ctx(df_.emissive), ctx(df_.depth)};
        draw_lighting(d, view, t, false, ao >= 0 ? ctx(ao) : kNoResource);
      });
  if (df_.has_blended)
    f.graph.add_pass(
        "transparent", PassKind::Geometry,
        [&](RenderGraph::Builder& b) {
          for (RenderGraph::Handle h : {lights_h_, cull_h_, indices_h_}) b.read(h);
          color_target(b, LoadOp::Load, true);
          RenderGraph::Attachment z;
          z.texture = df_.depth;
          z.load = LoadOp::Load;
          b.attach(z);
        },
        [this](Device& d, const RenderGraph::Context&) { frame_.drawer.draw(d, frame_.draws.blended, DrawPhase::Blend); });
  f.board.put("hdr", df_.hdr);
}

const bool registered = (register_workload("deferred", [] { return std::make_unique<Deferred>(); }), true);

}  // namespace

}  // namespace tessera
