#include "forward_common.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "post.h"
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
    for (int lane = 0; lane < 4; ++lane) {
      if (kMasked && alpha[lane] < m.alpha_cutoff) q.discarded |= 1u << lane;
      glm::vec3 c = glm::vec3(m.ambient) * s[lane].albedo * ao[lane] + emissive[lane];
      // Lighting needs no derivatives, so helper and discarded lanes skip it: their colour is dropped.
      if (((q.live & ~q.discarded) >> lane) & 1) {
        LightListRef r;
        const int x = q.x + (lane & 1), y = q.y + (lane >> 1);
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
            r = {reinterpret_cast<const uint32_t*>(q.res->buffers[kBufLightIndices]->bytes.data()) + m.light_offset,
                 m.light_count};
          }
          (void)x;
          (void)y;
        } else if constexpr (kSource == LightSource::Tiles) {
          r = tile_light_list(*q.res, q.res->u<GridDrawUniforms>().grid, x, y, s[lane].position, *q.counters);
        } else {
          r = cluster_light_list(*q.res, q.res->u<GridDrawUniforms>().grid, x, y, s[lane].position, *q.counters);
        }
        c += shade_lights(ls, r.list, r.n, s[lane], *q.counters);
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
     alpha_test_fs(), true);

}  // namespace

const FragmentShader* lit_fs(LightSource source, bool masked) {
  switch (source) {
    case LightSource::Tiles: return lit<LightSource::Tiles>(masked);
    case LightSource::Clusters: return lit<LightSource::Clusters>(masked);
    default: return lit<LightSource::DrawRange>(masked);
  }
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
  for (const ForwardItem& it : items) {
    const DrawItem& di = *it.draw;
    const Primitive& p = scene->meshes[di.mesh].primitives[di.primitive];
    DrawCommand cmd;
    bind_primitive(gpu->meshes[di.mesh][di.primitive], cmd);
    DrawUniforms u;
    u.mesh.model = di.world;
    u.mesh.normal_matrix = glm::transpose(glm::inverse(di.world));
    u.mesh.view_proj = view_proj;
    bind_material(it.material, *gpu, u.material, cmd.bindings);
    if (!p.colors.empty()) u.material.texture_mask |= 1u << 8;
    u.material.camera_pos = glm::vec4(eye, 1.0f);
    u.material.ambient = glm::vec4(glm::vec3(ambient), 0.0f);
    u.material.light_offset = it.light_offset;
    u.material.light_count = it.light_count;
    cmd.pipeline.vs = mesh_vs();
    cmd.pipeline.raster.cull = (it.material && it.material->double_sided) ? CullMode::None : CullMode::Back;
    const bool blend = phase == DrawPhase::Blend;
    if (phase == DrawPhase::DepthOnly) {
      cmd.pipeline.fs = it.masked() ? alpha_test_fs() : nullptr;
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

std::vector<OptionSpec> forward_common_options() {
  return {{"exposure", "1", {}, "linear exposure multiplier before tone mapping"},
          {"ambient", "0.03", {}, "ambient radiance (grey) added as ambient x albedo x AO"},
          {"msaa", "1", {"1", "2", "4"}, "samples per pixel of colour and depth; the HDR colour is resolved to one sample"}};
}

float parse_number(const std::string& s, const std::string& key, bool allow_zero) {
  char* end = nullptr;
  float v = std::strtof(s.c_str(), &end);
  if (end == s.c_str() || *end != '\0' || !std::isfinite(v) || v < 0.0f || (!allow_zero && v == 0.0f))
    throw InputError("--set: bad value '" + s + "' for " + key + " (a " + (allow_zero ? "non-negative" : "positive") +
                     " number)");
  return v;
}

uint32_t parse_count(const std::string& s, const std::string& key, uint32_t lo, uint32_t hi) {
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (end == s.c_str() || *end != '\0' || v < long(lo) || v > long(hi))
    throw InputError("--set: bad value '" + s + "' for " + key + " (an integer in " + std::to_string(lo) + ".." +
                     std::to_string(hi) + ")");
  return uint32_t(v);
}

ForwardCommonConfig parse_forward_common(const std::map<std::string, std::string>& v) {
  ForwardCommonConfig c;
  c.exposure = parse_number(v.at("exposure"), "exposure");
  c.ambient = parse_number(v.at("ambient"), "ambient", true);
  c.msaa = parse_count(v.at("msaa"), "msaa", 1, 4);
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
  a.clear_depth = 1.0f;
  return a;
}

ForwardTargets make_forward_targets(RenderGraph& g, uint32_t width, uint32_t height, uint32_t samples) {
  ForwardTargets t;
  t.samples = samples;
  TextureDesc cd;
  cd.name = "hdr";
  cd.format = Format::RGBA16F;
  cd.width = width;
  cd.height = height;
  t.hdr = g.create_texture(cd);
  if (samples > 1) {
    TextureDesc md = cd;
    md.name = "hdr_msaa";
    md.samples = samples;
    t.color = g.create_texture(md);
  } else {
    t.color = t.hdr;
  }
  TextureDesc dd = cd;
  dd.name = "depth";
  dd.format = Format::D32F;
  dd.samples = samples;
  t.depth = g.create_texture(dd);
  TextureDesc od = cd;
  od.name = "display";
  od.format = Format::RGBA8_SRGB;
  t.display = g.create_texture(od);
  g.mark_output(t.hdr);
  g.mark_output(t.display);
  return t;
}

FrameOutput finish_forward_frame(RenderGraph& g, const ForwardTargets& t, float exposure) {
  add_tonemap_pass(g, t.hdr, t.display, exposure);
  g.compile();
  g.execute();
  FrameOutput out;
  out.hdr = g.physical(t.hdr);
  out.display = g.physical(t.display);
  out.culled = g.culled();
  return out;
}

ResourceId recreate_buffer(Device& dev, ResourceId& slot, const std::string& name, size_t bytes) {
  if (slot != kNoResource) dev.destroy(slot);
  slot = dev.create_buffer(name, std::max<size_t>(bytes, 4));
  return slot;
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
  return p;
}

void LightGridWorkload::recreate_grid_buffers(Device& dev, const LightGridParams& p, const std::string& grid_name,
                                              size_t grid_bytes, const std::string& lists_name, size_t lists_bytes) {
  recreate_buffer(dev, spheres_, "light_spheres", size_t(p.light_count) * 16);
  recreate_buffer(dev, grid_, grid_name, grid_bytes);
  recreate_buffer(dev, lists_, lists_name, lists_bytes);
}

void LightGridWorkload::add_light_bounds_pass(RenderGraph& g, const LightGridParams& p) {
  // The light buffers are not graph resources, so the list-building passes declare their writes as side
  // effects.
  g.add_pass(
      "light_bounds", PassKind::Compute, [](RenderGraph::Builder& b) { b.side_effect(); },
      [this, &p](Device& d, const RenderGraph::Context&) {
        DispatchCommand cmd;
        cmd.cs = light_bounds_cs();
        cmd.groups = glm::uvec3(std::max(1u, (p.light_count + 63) / 64), 1, 1);
        cmd.bindings.set_uniforms(p);
        light_buffers_.bind(cmd.bindings);
        cmd.rw_buffers[kBufLightSpheres] = spheres_;
        d.dispatch("light_bounds", cmd);
        d.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
}

DispatchCommand LightGridWorkload::list_dispatch(const ComputeShader* cs, glm::uvec3 groups,
                                                 const LightGridParams& p) const {
  DispatchCommand cmd;
  cmd.cs = cs;
  cmd.groups = groups;
  cmd.bindings.set_uniforms(p);
  cmd.bindings.buffers[kBufLightSpheres] = spheres_;
  cmd.rw_buffers[kBufLightGrid] = grid_;
  cmd.rw_buffers[kBufLightIndices] = lists_;
  return cmd;
}

void LightGridWorkload::bind_lists(ForwardDrawer& drawer, const LightGridParams& p) const {
  drawer.light_indices = lists_;
  drawer.light_grid = grid_;
  drawer.grid = &p;
}

ForwardDrawer make_drawer(const Scene& scene, const GpuScene& gpu, const LightBuffers& lights, const FrameInput& in,
                          float ambient, LightSource source) {
  ForwardDrawer d;
  d.scene = &scene;
  d.gpu = &gpu;
  d.lights = &lights;
  d.view_proj = in.proj * in.view;
  d.eye = in.camera.eye;
  d.ambient = ambient;
  d.source = source;
  return d;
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

void add_forward_pass(RenderGraph& g, const std::string& name, const ForwardTargets& t, const ForwardDrawer& drawer,
                      const ForwardDraws& draws, DrawPhase opaque_phase, LoadOp depth_load) {
  g.add_pass(
      name, PassKind::Geometry,
      [&t, depth_load](RenderGraph::Builder& b) {
        b.attach(t.color_attachment());
        b.attach(t.depth_attachment(depth_load));
      },
      [&drawer, &draws, opaque_phase](Device& d, const RenderGraph::Context&) {
        drawer.draw(d, draws.opaque, opaque_phase);
        drawer.draw(d, draws.blended, DrawPhase::Blend);
      });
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
