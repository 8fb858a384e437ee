#include "forward_common.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "sim/common.h"

namespace tessera {

namespace {

template <LightSource kSource, bool kMasked>
class LitFS final : public FragmentShader {
 public:
  const char* name() const override {
    switch (kSource) {
      case LightSource::Tiles: return kMasked ? "forward_plus.pbr_masked" : "forward_plus.pbr";
      case LightSource::Clusters: return kMasked ? "clustered.pbr_masked" : "clustered.pbr";
      default: return kMasked ? "forward.pbr_masked" : "forward.pbr";
    }
  }
  // The grid lookups add a view-depth transform and a header read to the forward shader.
  ShaderCost cost() const override { return {kSource == LightSource::DrawRange ? 120u : 132u, 5, kMeshVaryings, 60}; }
  bool may_discard() const override { return kMasked; }
  void run(FragmentQuad& q) const override {
    const MaterialUniforms& m = q.res->u<DrawUniforms>().material;
    SurfacePoint s[4];
    glm::vec3 emissive[4];
    float ao[4], alpha[4];
    evaluate_material(q, s, emissive, ao, alpha);
    const LightSet ls = light_set(*q.res);
    TexelSink* const bs = buffer_sink(q.sampling);
    for (int lane = 0; lane < 4; ++lane) {
      if (kMasked && alpha[lane] < m.alpha_cutoff) q.discarded |= 1u << lane;
      glm::vec3 c = glm::vec3(m.ambient) * s[lane].albedo * ao[lane] + emissive[lane];
      // Lighting needs no derivatives, so helper and discarded lanes skip it: their colour is dropped.
      if (((q.live & ~q.discarded) >> lane) & 1) {
        LightListRef r;
        const int x = q.x + (lane & 1), y = q.y + (lane >> 1);
        // The frame's screen-space AO darkens the ambient term alone (the material's AO map too).
        float occlusion = ao[lane];
        if (q.res->textures[kTexScreenAO]) {
          occlusion = ao[lane] * screen_ao(*q.res, x, y, *q.sampling);
          c = glm::vec3(m.ambient) * s[lane].albedo * occlusion + emissive[lane];
        }
        if (m.specular_occlusion) c += ambient_specular(s[lane], occlusion, glm::vec3(m.ambient));
        if constexpr (kSource == LightSource::DrawRange) {
          // The draw's list holds the lights reaching its world bounds; an MSAA edge pixel shades at its
          // centre, which may lie outside the triangle and the bounds: there, all lights.
          const ForwardDrawUniforms& fu = q.res->u<ForwardDrawUniforms>();
          const glm::vec3 pos = s[lane].position;
          const bool inside = glm::all(glm::greaterThanEqual(pos, glm::vec3(fu.bounds_min))) &&
                              glm::all(glm::lessThanEqual(pos, glm::vec3(fu.bounds_max)));
          if (m.light_offset == kListAllLights || !inside) {
            r = {nullptr, fu.light_count_all};
          } else {
            const Buffer* lb = q.res->buffers[kBufLightIndices];
            r = {reinterpret_cast<const uint32_t*>(lb->bytes.data()) + m.light_offset, m.light_count,
                 lb->base_address + 4ull * m.light_offset};
          }
          (void)x;
          (void)y;
        } else if constexpr (kSource == LightSource::Tiles) {
          r = tile_light_list(*q.res, q.res->u<GridDrawUniforms>().grid, x, y, s[lane].position, *q.counters, bs);
        } else {
          r = cluster_light_list(*q.res, q.res->u<GridDrawUniforms>().grid, x, y, s[lane].position, *q.counters, bs);
        }
        c += shade_lights(ls, r.list, r.n, s[lane], *q.counters, false, bs, r.address);
      }
      q.color[0][lane] = glm::vec4(c, alpha[lane]);
    }
  }
};

// Depth pre-pass of masked materials: the same alpha as evaluate_material (base colour texture x factor
// x vertex colour, sampled with the same quad derivatives), so the pre-pass keeps exactly the fragments
// the lit pass will keep.
class AlphaTestFS final : public FragmentShader {
 public:
  const char* name() const override { return "forward.alpha_test"; }
  ShaderCost cost() const override { return {6, 1, 6, 0}; }
  bool may_discard() const override { return true; }
  void run(FragmentQuad& q) const override {
    const MaterialUniforms& m = q.res->u<DrawUniforms>().material;
    glm::vec4 base[4];
    if (m.texture_mask & (1u << kTexBaseColor)) {
      const int set = (m.uv_set >> kTexBaseColor) & 1;
      glm::vec2 uv[4];
      for (int lane = 0; lane < 4; ++lane) uv[lane] = q.vary2(set ? kVarUv1 : kVarUv0, lane);
      q.sample(kTexBaseColor, uv, base);
    } else {
      for (glm::vec4& b : base) b = glm::vec4(1.0f);
    }
    const bool has_vertex_color = (m.texture_mask & (1u << 8)) != 0;
    for (int lane = 0; lane < 4; ++lane) {
      glm::vec4 c = base[lane] * m.base_color;
      if (has_vertex_color) c *= q.vary4(kVarColor, lane);
      if (c.a < m.alpha_cutoff) q.discarded |= 1u << lane;
    }
  }
};

// Depth/normal pre-pass: the material's shading normal (normal map included, as the lit pass sees it),
// octahedral in RGB10A2; masked materials discard as the alpha-test shader does.
// With kAlbedo it also writes albedo and metallic to its second target (gbuffer.albedo_metallic, for
// the screen-space lighting effects), as the G-buffer's RT0.
template <bool kMasked, bool kAlbedo = false>
class PrepassNormalsFS final : public FragmentShader {
 public:
  const char* name() const override {
    if (kAlbedo) return kMasked ? "forward.prepass_normals_albedo_masked" : "forward.prepass_normals_albedo";
    return kMasked ? "forward.prepass_normals_masked" : "forward.prepass_normals";
  }
  ShaderCost cost() const override { return {kAlbedo ? 44u : 40u, 5, kMeshVaryings, 0}; }
  bool may_discard() const override { return kMasked; }
  void run(FragmentQuad& q) const override {
    const MaterialUniforms& m = q.res->u<DrawUniforms>().material;
    SurfacePoint s[4];
    glm::vec3 emissive[4];
    float ao[4], alpha[4];
    evaluate_material(q, s, emissive, ao, alpha);
    for (int lane = 0; lane < 4; ++lane) {
      if (kMasked && alpha[lane] < m.alpha_cutoff) q.discarded |= 1u << lane;
      q.color[0][lane] = encode_rt1<kPrepassNormals>(s[lane].normal, s[lane].roughness);
      if (kAlbedo) q.color[1][lane] = glm::vec4(s[lane].albedo, s[lane].metallic);
    }
  }
};

template <LightSource kSource>
const FragmentShader* lit(bool masked) {
  static const LitFS<kSource, false> opaque;
  static const LitFS<kSource, true> masked_fs;
  static const bool r = (register_shader(&opaque), register_shader(&masked_fs), true);
  (void)r;
  return masked ? static_cast<const FragmentShader*>(&masked_fs) : &opaque;
}

// Registered at start-up, not on first use, so a replay finds them by name without running the workload.
const bool shaders_registered =
    (lit_fs(LightSource::DrawRange, false), lit_fs(LightSource::Tiles, false), lit_fs(LightSource::Clusters, false),
     alpha_test_fs(), prepass_normals_fs(false), prepass_normals_fs(false, true), true);

}  // namespace

const FragmentShader* lit_fs(LightSource source, bool masked) {
  switch (source) {
    case LightSource::Tiles: return lit<LightSource::Tiles>(masked);
    case LightSource::Clusters: return lit<LightSource::Clusters>(masked);
    default: return lit<LightSource::DrawRange>(masked);
  }
}

const FragmentShader* prepass_normals_fs(bool masked, bool albedo) {
  static const PrepassNormalsFS<false> opaque;
  static const PrepassNormalsFS<true> masked_fs;
  static const PrepassNormalsFS<false, true> opaque_albedo;
  static const PrepassNormalsFS<true, true> masked_albedo;
  static const bool r = (register_shader(&opaque), register_shader(&masked_fs), register_shader(&opaque_albedo),
                         register_shader(&masked_albedo), true);
  (void)r;
  if (albedo) return masked ? static_cast<const FragmentShader*>(&masked_albedo) : &opaque_albedo;
  return masked ? static_cast<const FragmentShader*>(&masked_fs) : &opaque;
}

const FragmentShader* alpha_test_fs() {
  static const AlphaTestFS fs;
  static const bool r = (register_shader(&fs), true);
  (void)r;
  return &fs;
}

ForwardDraws collect_draws(const Scene& scene, const FrameInput& in) {
  ForwardDraws out;
  for (const DrawItem& d : in.scene.draws) {
    const Primitive& p = scene.meshes[d.mesh].primitives[d.primitive];
    ForwardItem it;
    it.draw = &d;
    it.material = p.material >= 0 ? &scene.materials[p.material] : nullptr;
    it.distance = glm::length((d.world_min + d.world_max) * 0.5f - in.camera.eye);
    if (it.material && it.material->alpha_mode == AlphaMode::Blend) out.blended.push_back(it);
    else out.opaque.push_back(it);
  }
  std::stable_sort(out.blended.begin(), out.blended.end(),
                   [](const ForwardItem& a, const ForwardItem& b) { return a.distance > b.distance; });
  return out;
}

void ForwardDrawer::draw(Device& dev, const std::vector<ForwardItem>& items, DrawPhase phase) const {
  const CompareOp nearer_op = nearer(reversed_z);
  for (const ForwardItem& it : items) {
    const DrawItem& di = *it.draw;
    const Primitive& p = scene->meshes[di.mesh].primitives[di.primitive];
    DrawCommand cmd;
    bind_primitive(gpu->meshes[di.mesh][di.primitive], cmd);
    cmd.bindings.view = view;
    DrawUniforms u;
    u.mesh.model = di.world;
    u.mesh.normal_matrix = glm::transpose(glm::inverse(di.world));
    bind_material(it.material, *gpu, u.material, cmd.bindings);
    if (!p.colors.empty()) u.material.texture_mask |= 1u << 8;
    u.material.ambient = glm::vec4(glm::vec3(ambient), 0.0f);
    u.material.specular_occlusion = specular_occlusion ? 1u : 0u;
    u.material.light_offset = it.light_offset;
    u.material.light_count = it.light_count;
    cmd.pipeline.vs = mesh_vs();
    cmd.pipeline.raster.cull = (it.material && it.material->double_sided) ? CullMode::None : CullMode::Back;
    cmd.pipeline.depth_stencil.depth_compare = nearer_op;
    const bool blend = phase == DrawPhase::Blend;
    if (phase == DrawPhase::DepthOnly) {
      cmd.pipeline.fs = it.masked() ? alpha_test_fs() : nullptr;
      cmd.bindings.set_uniforms(u);
    } else if (phase == DrawPhase::DepthNormals || phase == DrawPhase::DepthNormalsAlbedo) {
      cmd.pipeline.fs = prepass_normals_fs(it.masked(), phase == DrawPhase::DepthNormalsAlbedo);
      cmd.bindings.set_uniforms(u);
    } else {
      cmd.pipeline.fs = lit_fs(source, it.masked());
      if (source == LightSource::DrawRange) {
        ForwardDrawUniforms fu;
        fu.draw = u;
        fu.bounds_min = glm::vec4(di.world_min, 0.0f);
        fu.bounds_max = glm::vec4(di.world_max, 0.0f);
        fu.light_count_all = lights->count;
        cmd.bindings.set_uniforms(fu);
      } else {
        GridDrawUniforms gu;
        gu.draw = u;
        gu.grid = *grid;
        gu.grid.blended = blend ? 1u : 0u;
        cmd.bindings.set_uniforms(gu);
      }
      lights->bind(cmd.bindings);
      cmd.bindings.buffers[kBufLightIndices] = light_indices;
      cmd.bindings.buffers[kBufLightGrid] = light_grid;
      // Blended draws are not in the depth buffer the AO was computed from: they keep their ambient.
      if (!blend) bind_screen_ao(cmd.bindings, ao);
    }
    if (phase == DrawPhase::ShadeEqual) {
      cmd.pipeline.depth_stencil.depth_compare = CompareOp::Equal;
      cmd.pipeline.depth_stencil.depth_write = false;
    }
    if (blend) {
      cmd.pipeline.depth_stencil.depth_write = false;
      BlendTarget& bt = cmd.pipeline.blend[0];
      bt.enable = true;
      bt.src_color = BlendFactor::SrcAlpha;
      bt.dst_color = BlendFactor::OneMinusSrcAlpha;
      bt.src_alpha = BlendFactor::One;
      bt.dst_alpha = BlendFactor::OneMinusSrcAlpha;
    }
    cmd.label = scene->meshes[di.mesh].name;
    dev.draw(cmd);
  }
}

std::vector<OptionSpec> lighting_common_options() {
  return {{"exposure", "1", {}, "linear exposure multiplier before tone mapping"},
          {"ambient", "0.03", {}, "ambient radiance (grey) added as ambient x albedo x AO"},
          {"specular_occlusion", "off", {"off", "on"},
           "on: also the ambient's specular reflection (Karis' analytic environment BRDF), occluded by the AO "
           "with Lagarde's specular occlusion"},
          {"depth", "standard", {"standard", "reversed"},
           "depth convention: standard (0 at near, 1 at far, LESS, cleared to 1) or reversed-Z (1 at near, 0 at far, "
           "GREATER, cleared to 0)"}};
}

std::vector<OptionSpec> forward_common_options() {
  std::vector<OptionSpec> o = lighting_common_options();
  o.insert(o.begin() + 2, {"msaa", "1", {"1", "2", "4"},
                           "samples per pixel of colour and depth; the HDR colour is resolved to one sample"});
  return o;
}

ForwardCommonConfig parse_forward_common(const std::map<std::string, std::string>& v) {
  ForwardCommonConfig c;
  c.exposure = parse_number(v.at("exposure"), "exposure");
  c.ambient = parse_number(v.at("ambient"), "ambient", true);
  if (v.count("msaa")) c.msaa = parse_count(v.at("msaa"), "msaa", 1, 4);
  c.reversed_z = v.at("depth") == "reversed";
  c.specular_occlusion = v.at("specular_occlusion") == "on";
  return c;
}

RenderGraph::Attachment ForwardTargets::color_attachment() const {
  RenderGraph::Attachment a;
  a.texture = color;
  a.load = LoadOp::Clear;
  if (color != hdr) a.resolve_to = hdr;
  return a;
}

RenderGraph::Attachment ForwardTargets::depth_attachment(LoadOp load) const {
  RenderGraph::Attachment a;
  a.texture = depth;
  a.load = load;
  a.clear_depth = far_depth(reversed_z);
  return a;
}

ResourceId recreate_buffer(Device& dev, ResourceId& slot, const std::string& name, size_t bytes) {
  if (slot != kNoResource) dev.destroy(slot);
  slot = dev.create_buffer(name, std::max<size_t>(bytes, 4));
  return slot;
}

void ForwardFamilyWorkload::begin_frame(Device& dev, const FrameInput& in, LightSource source) {
  frame_ = Frame{};
  frame_.lights = pack_lights(in.lights);
  frame_.draws = collect_draws(*scene_, in);
  upload_lights(dev, frame_.lights, light_buffers_);
  ForwardDrawer& d = frame_.drawer;
  d.scene = scene_;
  d.gpu = &gpu_;
  d.lights = &light_buffers_;
  d.reversed_z = common_.reversed_z;
  d.ambient = common_.ambient;
  d.specular_occlusion = common_.specular_occlusion;
  d.source = source;
  frame_.targets.samples = common_.msaa;
  frame_.targets.reversed_z = common_.reversed_z;
  lights_h_ = cull_h_ = indices_h_ = grid_h_ = lists_h_ = -1;
}

void ForwardFamilyWorkload::upload_draw_lights(Device& dev, std::vector<uint32_t> indices) {
  if (indices.empty()) indices.push_back(0);
  recreate_buffer(dev, index_buffer_, "light_indices", indices.size() * 4);
  dev.upload_buffer(index_buffer_, 0, indices.data(), indices.size() * 4);
  frame_.drawer.light_indices = index_buffer_;
}

void ForwardFamilyWorkload::import_light_buffers(FrameBuild& f) {
  if (lights_h_ >= 0) return;
  lights_h_ = f.graph.import_buffer("lights", light_buffers_.lights);
  cull_h_ = f.graph.import_buffer("light_cull", light_buffers_.cull);
  if (index_buffer_ != kNoResource) indices_h_ = f.graph.import_buffer("light_indices", index_buffer_);
  frame_.drawer.view = f.view_buffer;
}

void ForwardFamilyWorkload::make_targets(FrameBuild& f) {
  ForwardTargets& t = frame_.targets;
  if (t.hdr >= 0) return;
  t.hdr = f.graph.create_texture(f.texture("hdr", Format::RGBA16F));
  t.color = t.samples > 1 ? f.graph.create_texture(f.texture("hdr_msaa", Format::RGBA16F, t.samples)) : t.hdr;
  if (t.depth < 0) t.depth = f.graph.create_texture(f.texture("depth", Format::D32F, t.samples));
}

FrameNode ForwardFamilyWorkload::prepass_node(bool normals, bool albedo) {
  frame_.prepass = true;
  frame_.normals = normals || albedo;
  frame_.albedo = albedo;
  FrameNode node;
  node.name = "depth_prepass";
  node.stage = Stage::Geometry;
  node.writes = {"depth"};
  if (frame_.normals) node.writes.push_back("normals");
  if (albedo) node.writes.push_back("gbuffer.albedo_metallic");
  node.build = [this](FrameBuild& f) {
    import_light_buffers(f);
    ForwardTargets& t = frame_.targets;
    t.depth = f.graph.create_texture(f.texture("depth", Format::D32F, t.samples));
    if (frame_.normals) t.normals = f.graph.create_texture(f.texture("normals", rt1_format(kPrepassNormals), t.samples));
    const RenderGraph::Handle albedo =
        frame_.albedo ? f.graph.create_texture(f.texture("gbuffer.albedo_metallic", Format::RGBA8_SRGB, t.samples)) : -1;
    struct Data {
      ForwardDrawer drawer;
      const std::vector<ForwardItem>* items = nullptr;
      DrawPhase phase = DrawPhase::DepthOnly;
    };
    f.graph.add_pass<Data>(
        "depth_prepass", PassKind::Geometry,
        [&](RenderGraph::Builder& b, Data& d) {
          d.drawer = frame_.drawer;
          d.items = &frame_.draws.opaque;
          d.phase = frame_.albedo ? DrawPhase::DepthNormalsAlbedo : frame_.normals ? DrawPhase::DepthNormals : DrawPhase::DepthOnly;
          if (frame_.normals) {
            RenderGraph::Attachment n;
            n.texture = t.normals;
            b.attach(n);
          }
          if (albedo >= 0) {
            RenderGraph::Attachment a;
            a.texture = albedo;
            b.attach(a);
          }
          b.attach(t.depth_attachment(LoadOp::Clear));
        },
        [](const Data& d, Device& dev, const RenderGraph::Context&) { d.drawer.draw(dev, *d.items, d.phase); });
    f.board.put("depth", t.depth);
    if (frame_.normals) {
      f.board.put("normals", t.normals);
      f.board.normal_encoding = kPrepassNormals;
    }
    if (albedo >= 0) f.board.put("gbuffer.albedo_metallic", albedo);
  };
  return node;
}

FrameNode ForwardFamilyWorkload::lit_node(const std::string& name, std::function<void(FrameBuild&)> before_lit) {
  FrameNode node;
  node.name = name;
  node.stage = Stage::Lighting;
  if (frame_.prepass) node.reads = {"depth"};
  node.optional_reads = {"ao"};
  node.writes = {"hdr"};
  node.build = [this, name, before_lit](FrameBuild& f) {
    import_light_buffers(f);
    make_targets(f);
    if (before_lit) before_lit(f);
    const ForwardTargets& t = frame_.targets;
    struct Data {
      ForwardDrawer drawer;
      const ForwardDraws* draws = nullptr;
      DrawPhase opaque_phase = DrawPhase::Shade;
      RenderGraph::Handle grid = -1, lists = -1, ao = -1;
    };
    f.graph.add_pass<Data>(
        name, PassKind::Geometry,
        [&](RenderGraph::Builder& b, Data& d) {
          d.drawer = frame_.drawer;
          d.draws = &frame_.draws;
          d.opaque_phase = frame_.prepass ? DrawPhase::ShadeEqual : DrawPhase::Shade;
          d.grid = grid_h_;
          d.lists = lists_h_;
          d.ao = f.board.find("ao");
          for (RenderGraph::Handle h : {lights_h_, cull_h_, indices_h_, grid_h_, lists_h_, d.ao})
            if (h >= 0) b.read(h);
          b.attach(t.color_attachment());
          b.attach(t.depth_attachment(frame_.prepass ? LoadOp::Load : LoadOp::Clear));
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          ForwardDrawer drawer = d.drawer;
          if (d.grid >= 0) drawer.light_grid = ctx(d.grid);
          if (d.lists >= 0) drawer.light_indices = ctx(d.lists);
          if (d.ao >= 0) drawer.ao = ctx(d.ao);
          drawer.draw(dev, d.draws->opaque, d.opaque_phase);
          drawer.draw(dev, d.draws->blended, DrawPhase::Blend);
        });
    f.board.put("hdr", t.hdr);
  };
  return node;
}

LightGridParams LightGridWorkload::grid_params(const FrameInput& in, uint32_t light_count) const {
  LightGridParams p;
  p.view = in.view;
  p.proj = in.proj;
  p.width = in.width;
  p.height = in.height;
  p.light_count = light_count;
  p.capacity = std::min(p.light_count, capacity_);
  p.znear = in.camera.znear;
  p.zfar = in.camera.zfar;
  p.reversed_z = common_.reversed_z ? 1u : 0u;
  return p;
}

void LightGridWorkload::add_light_bounds_pass(FrameBuild& f, const std::string& grid_name, size_t grid_bytes,
                                              const std::string& lists_name, size_t lists_bytes) {
  spheres_h_ = f.graph.create_buffer("light_spheres", size_t(grid_.light_count) * 16);
  grid_h_ = f.graph.create_buffer(grid_name, grid_bytes);
  lists_h_ = f.graph.create_buffer(lists_name, lists_bytes);
  frame_.drawer.grid = &grid_;
  struct Data {
    const LightGridParams* grid = nullptr;
    LightBuffers lights;
    RenderGraph::Handle spheres = -1;
  };
  f.graph.add_pass<Data>(
      "light_bounds", PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.grid = &grid_;
        d.lights = light_buffers_;
        d.spheres = spheres_h_;
        b.read(lights_h_);
        b.read(cull_h_);
        b.write(spheres_h_);
      },
      [view = f.view_buffer](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = light_bounds_cs();
        cmd.groups = glm::uvec3(std::max(1u, (d.grid->light_count + 63) / 64), 1, 1);
        cmd.bindings.set_uniforms(*d.grid);
        cmd.bindings.view = view;
        d.lights.bind(cmd.bindings);
        cmd.rw_buffers[kBufLightSpheres] = ctx(d.spheres);
        dev.dispatch(cmd);
        dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
}

DispatchCommand LightGridWorkload::list_dispatch(const ComputeShader* cs, glm::uvec3 groups,
                                                 const RenderGraph::Context& ctx) const {
  DispatchCommand cmd;
  cmd.cs = cs;
  cmd.groups = groups;
  cmd.bindings.set_uniforms(grid_);
  cmd.bindings.view = frame_.drawer.view;
  cmd.bindings.buffers[kBufLightSpheres] = ctx(spheres_h_);
  cmd.rw_buffers[kBufLightGrid] = ctx(grid_h_);
  cmd.rw_buffers[kBufLightIndices] = ctx(lists_h_);
  return cmd;
}

void assign_draw_lights(std::vector<ForwardItem>& items, const std::vector<GpuLight>& lights,
                        std::vector<uint32_t>& indices) {
  for (ForwardItem& it : items) {
    const std::vector<uint32_t> touching =
        lights.empty() ? std::vector<uint32_t>{} : lights_touching(lights, it.draw->world_min, it.draw->world_max);
    it.light_offset = uint32_t(indices.size());
    it.light_count = uint32_t(touching.size());
    indices.insert(indices.end(), touching.begin(), touching.end());
  }
}

OptionSpec list_capacity_option(const std::string& per, const std::string& owner) {
  return {"list_capacity", "all", {},
          "light indices reserved per " + per + " ('all' = the light count); a " + owner +
              " with more lights reads all lights"};
}

uint32_t parse_list_capacity(const std::string& value) {
  return value == "all" ? 0xFFFFFFFFu : parse_count(value, "list_capacity", 1, 1u << 20);
}

}  // namespace tessera
