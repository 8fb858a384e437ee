// Effect "froxels": volumetric fog in a frustum-aligned voxel grid (Wronski 2014; Hillaire 2015), in
// three compute passes over 3D textures:
//  froxels_inject     per froxel: the media at its centre (jittered in depth every frame when temporal),
//                     the in-scattered light of the lights whose range reaches the froxel's bounding
//                     sphere (culled per froxel) with a shadow march toward each, as (S, sigma_t);
//                     with froxels.temporal=on blended with last frame's grid reprojected through the
//                     previous view-projection (a history 3D texture). Froxels outside every medium are
//                     written empty without evaluating anything (no march steps).
//  froxels_integrate  per froxel column, front to back with the energy-conserving step: (L, T) from the
//                     camera to each slice's far boundary.
//  froxels_apply      per pixel, the integrated grid at the pixel's view depth (trilinear), hdr T + L.
// Slices: boundary 0 at the camera, boundary k >= 1 at near_m (far_m / near_m)^((k-1)/(D-1)) (exponential
// in view depth). Surfaces beyond far_m and the background get the whole grid's (L, T).
#include <algorithm>
#include <cmath>
#include <cstring>

#include "raymarch.h"
#include "sim/common.h"
#include "sim/device.h"

namespace tessera {

namespace {

struct FroxelGrid {
  uint32_t w = 160, h = 90, d = 64, temporal = 1;
  float near_m = 1.0f, far_m = 64.0f, history_weight = 0.9f, jitter = 0.5f;
  uint32_t history_valid = 0, pad[3] = {0, 0, 0};
};

struct InjectUniforms {
  GpuMedia media;
  FroxelGrid grid;
  uint32_t shadow_steps = 4, light_count = 0, grid_bytes_lo = 0, grid_bytes_hi = 0;
  float ambient = 0.03f, far_light_m = 1000.0f, pad[2] = {0, 0};
};
struct GridUniforms {
  FroxelGrid grid;
  VolFrame frame;
  uint32_t grid_bytes_lo = 0, grid_bytes_hi = 0, pad[2] = {0, 0};
};

inline float slice_boundary(const FroxelGrid& g, float k) {
  if (k <= 0.0f) return 0.0f;
  if (k <= 1.0f) return g.near_m * k;  // (only the apply's inverse uses fractions below 1)
  return g.near_m * std::pow(g.far_m / g.near_m, (k - 1.0f) / float(g.d - 1));
}
// Continuous boundary coordinate of view depth z (inverse of slice_boundary).
inline float slice_coord(const FroxelGrid& g, float z) {
  if (z <= g.near_m) return std::max(z, 0.0f) / g.near_m;
  return 1.0f + float(g.d - 1) * std::log(z / g.near_m) / std::log(g.far_m / g.near_m);
}
// View-space direction through froxel column (x, y) scaled to unit view depth (-z = 1).
inline glm::vec3 column_dir(const ViewUniforms& v, const FroxelGrid& g, float x, float y) {
  const float px = x / float(g.w) * v.viewport.x, py = y / float(g.h) * v.viewport.y;
  const glm::vec3 p = view_position(v, px, py, v.reversed_z ? 0.5f : 0.5f);
  return p / -p.z;
}
inline uint64_t bytes64(uint32_t lo, uint32_t hi) { return uint64_t(lo) | (uint64_t(hi) << 32); }

inline bool sphere_touches_volume(const GpuVolume& vol, const glm::vec3& c, float r) {
  if (vol.a.w == 0.0f) {
    const glm::vec3 q = glm::clamp(c, glm::vec3(vol.a), glm::vec3(vol.b));
    return glm::dot(q - c, q - c) <= r * r;
  }
  const float rr = r + vol.b.w;
  const glm::vec3 d = c - glm::vec3(vol.a);
  return glm::dot(d, d) <= rr * rr;
}

class InjectCS final : public ComputeShader {
 public:
  const char* name() const override { return "froxels.inject"; }
  glm::uvec3 local_size() const override { return {4, 4, 4}; }
  ShaderCost cost() const override { return {400, 1, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(InjectUniforms)) return cost();
    InjectUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    // Froxel set-up and media (~80), the per-froxel light cull (8 a light), a few lit lights with their
    // shadow steps, the reprojection (~40 and one trilinear fetch).
    return {120 + 8 * u.light_count + 4 * (60 + 20 * u.shadow_steps), u.grid.temporal ? 1u : 0u, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const InjectUniforms& u = ctx.res->u<InjectUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const FroxelGrid& g = u.grid;
    uint32_t nl = 0;
    const GpuLight* lights = bound_lights(*ctx.res, nl);
    nl = std::min(nl, u.light_count);
    const GridSampler grids{&ctx, nullptr};
    if (ctx.group_id == glm::uvec3(0)) ctx.counters->froxel_grid_bytes += bytes64(u.grid_bytes_lo, u.grid_bytes_hi);
    thread_local std::vector<uint32_t> list;
    const glm::vec3 cam(v.camera_pos);
    const float tan_y = v.tan_half_fovy, tan_x = tan_y * v.viewport.x / v.viewport.y;
    for (uint32_t z = ctx.group_id.z * 4; z < std::min(ctx.group_id.z * 4 + 4, g.d); ++z)
      for (uint32_t y = ctx.group_id.y * 4; y < std::min(ctx.group_id.y * 4 + 4, g.h); ++y)
        for (uint32_t x = ctx.group_id.x * 4; x < std::min(ctx.group_id.x * 4 + 4, g.w); ++x) {
          const float z0 = slice_boundary(g, float(z)), z1 = slice_boundary(g, float(z + 1));
          const float zc = z0 + (z1 - z0) * g.jitter;
          const glm::vec3 dv = column_dir(v, g, float(x) + 0.5f, float(y) + 0.5f);
          const glm::vec3 pw = glm::vec3(v.inv_view * glm::vec4(dv * zc, 1.0f));
          // Bounding sphere of the froxel: half its diagonal at the far boundary.
          const float sx = 2.0f * tan_x * z1 / float(g.w), sy = 2.0f * tan_y * z1 / float(g.h);
          const float radius = 0.5f * std::sqrt(sx * sx + sy * sy + (z1 - z0) * (z1 - z0)) * glm::length(dv);
          bool any = u.media.fog_count > 0;
          for (uint32_t i = 0; i < u.media.volume_count && !any; ++i)
            any = sphere_touches_volume(u.media.volume[i], pw, radius);
          glm::vec4 cur(0.0f);
          if (any) {
            const MediumSample s = media_at(u.media, pw, grids);
            uint64_t shadow = 0;
            if (s.sigma_s > 0.0f) {
              list.clear();
              for (uint32_t i = 0; i < nl; ++i) {
                const GpuLight& l = lights[i];
                const float range = l.position_range.w;
                if (int(l.color_type.w) == int(LightType::Directional) || !(range > 0.0f)) {
                  list.push_back(i);
                  continue;
                }
                const glm::vec3 dl = glm::vec3(l.position_range) - pw;
                const float rr = range + radius;
                if (glm::dot(dl, dl) < rr * rr) list.push_back(i);
              }
            }
            const glm::vec3 dir = glm::normalize(pw - cam);
            const glm::vec3 S = inscatter(u.media, s, pw, dir, u.ambient, u.shadow_steps, u.far_light_m, lights, list.data(),
                                          s.sigma_s > 0.0f ? uint32_t(list.size()) : 0u, grids, shadow);
            ctx.counters->march_steps += 1 + shadow;
            cur = glm::vec4(S, s.sigma_t());
          }
          if (g.temporal && g.history_valid) {
            const glm::vec4 c = v.prev_view_proj * glm::vec4(pw, 1.0f);
            if (c.w > 0.0f) {
              const glm::vec2 uv(c.x / c.w * 0.5f + 0.5f, 0.5f - c.y / c.w * 0.5f);
              const float k = slice_coord(g, c.w);  // clip w = view depth of the previous frame
              // Texel k covers boundaries k..k+1: its centre is boundary coordinate k + 0.5.
              const float w = k / float(g.d);
              if (uv.x >= 0.0f && uv.y >= 0.0f && uv.x <= 1.0f && uv.y <= 1.0f && w >= 0.0f && w <= 1.0f) {
                const glm::vec4 h = sample_3d(*ctx.res->textures[kVolHistory], *ctx.res->samplers[kVolHistory],
                                              glm::vec3(uv, w), 0.0f, *ctx.sampling);
                cur = cur + (h - cur) * g.history_weight;
              }
            }
          }
          ctx.store(kVolOut, 0, z, x, y, cur);
        }
  }
};

class IntegrateCS final : public ComputeShader {
 public:
  const char* name() const override { return "froxels.integrate"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {64 * 20, 64, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(GridUniforms)) return cost();
    GridUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    return {20 + 20 * u.grid.d, u.grid.d, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const GridUniforms& u = ctx.res->u<GridUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const FroxelGrid& g = u.grid;
    if (ctx.group_id == glm::uvec3(0)) ctx.counters->froxel_grid_bytes += bytes64(u.grid_bytes_lo, u.grid_bytes_hi);
    for_vol_pixels(ctx, g.w, g.h, [&](uint32_t x, uint32_t y) {
      const float len_per_z = glm::length(column_dir(v, g, float(x) + 0.5f, float(y) + 0.5f));
      glm::vec3 L(0.0f);
      float T = 1.0f;
      for (uint32_t z = 0; z < g.d; ++z) {
        const glm::vec4 s = ctx.fetch(kVolInput, glm::ivec2(int(x), int(y)), 0, z);
        const float dt = (slice_boundary(g, float(z + 1)) - slice_boundary(g, float(z))) * len_per_z;
        integrate_step(L, T, glm::vec3(s), std::max(s.a, 0.0f), dt);
        ctx.store(kVolOut, 0, z, x, y, glm::vec4(L, T));
      }
    });
  }
};

class ApplyCS final : public ComputeShader {
 public:
  const char* name() const override { return "froxels.apply"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {60, 3, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const GridUniforms& u = ctx.res->u<GridUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const FroxelGrid& g = u.grid;
    if (ctx.group_id == glm::uvec3(0)) ctx.counters->froxel_grid_bytes += bytes64(u.grid_bytes_lo, u.grid_bytes_hi);
    const Texture& grid = *ctx.res->textures[kVolExtra];
    const SamplerDesc& smp = *ctx.res->samplers[kVolExtra];
    for_vol_pixels(ctx, u.frame.width, u.frame.height, [&](uint32_t x, uint32_t y) {
      const glm::vec4 hdr = ctx.fetch(kVolInput, glm::ivec2(int(x), int(y)));
      const float depth = ctx.fetch(kVolDepth, glm::ivec2(int(x), int(y))).r;
      const float z = is_background(v, depth) ? g.far_m : std::min(view_distance(v, depth), g.far_m);
      const float k = std::min(slice_coord(g, z), float(g.d));
      const glm::vec2 uv((float(x) + 0.5f) * v.viewport.z, (float(y) + 0.5f) * v.viewport.w);
      // Texel k holds (L, T) at boundary k + 1.
      glm::vec4 lt;
      if (k >= 1.0f) {
        lt = sample_3d(grid, smp, glm::vec3(uv, (k - 0.5f) / float(g.d)), 0.0f, *ctx.sampling);
      } else {
        const glm::vec4 first = sample_3d(grid, smp, glm::vec3(uv, 0.5f / float(g.d)), 0.0f, *ctx.sampling);
        lt = glm::vec4(0.0f, 0.0f, 0.0f, 1.0f) + (first - glm::vec4(0.0f, 0.0f, 0.0f, 1.0f)) * k;
      }
      ctx.store(kVolOut, 0, 0, x, y, glm::vec4(glm::vec3(hdr) * lt.a + glm::vec3(lt), hdr.a));
    });
  }
};

template <class CS> const CS* shader() {
  static const CS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shaders_registered = (shader<InjectCS>(), shader<IntegrateCS>(), shader<ApplyCS>(), true);

glm::uvec3 parse_grid(const std::string& s) {
  unsigned a = 0, b = 0, c = 0;
  char tail = 0;
  if (std::sscanf(s.c_str(), "%ux%ux%u%c", &a, &b, &c, &tail) != 3 || a < 1 || b < 1 || c < 2 || a > 1024 || b > 1024 ||
      c > 512)
    throw InputError("froxels.grid: expected WxHxD with W, H in 1..1024 and D in 2..512, got '" + s + "'");
  return {a, b, c};
}

class Froxels final : public VolumeEffect {
 public:
  std::string name() const override { return "froxels"; }
  std::string description() const override {
    return "froxel fog: media and culled lights injected into a frustum grid (3D textures, exponential slices), "
           "integrated front to back, applied per pixel; temporal reprojection";
  }
  std::vector<OptionSpec> options() const override {
    return {{"grid", "160x90x64", {}, "froxels WxHxD (Wronski's 160x90x64)"},
            {"near_m", "1", {}, "view depth of the first slice boundary after the camera (m)"},
            {"far_m", "64", {}, "view depth of the last slice boundary (m); farther surfaces get the whole grid"},
            {"temporal", "on", {"on", "off"}, "jitter the slices' samples every frame and blend with the reprojected history"},
            {"history_weight", "0.9", {}, "weight of the reprojected history, 0..0.99"},
            {"shadow_steps", "4", {}, "steps toward each light per bounded volume it crosses, 0..64"},
            {"ambient", "0.03", {}, "uniform ambient radiance scattered by the media"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    const glm::uvec3 g = parse_grid(v.at("grid"));
    grid_.w = g.x, grid_.h = g.y, grid_.d = g.z;
    grid_.near_m = parse_number(v.at("near_m"), "froxels.near_m");
    grid_.far_m = parse_number(v.at("far_m"), "froxels.far_m");
    if (!(grid_.far_m > grid_.near_m)) throw InputError("froxels.far_m: must be greater than froxels.near_m");
    grid_.temporal = v.at("temporal") == "on";
    grid_.history_weight = parse_number(v.at("history_weight"), "froxels.history_weight", true);
    if (grid_.history_weight > 0.99f) throw InputError("froxels.history_weight: must be 0..0.99, got " + v.at("history_weight"));
    shadow_steps_ = parse_count(v.at("shadow_steps"), "froxels.shadow_steps", 0, 64);
    ambient_ = parse_number(v.at("ambient"), "froxels.ambient", true);
  }
  std::vector<std::string> reads() const override { return {"depth", "hdr"}; }
  std::vector<std::string> writes() const override { return {"hdr"}; }

  void build(FrameBuild& f) override {
    if (skip(f, "froxels")) return;
    lights_.upload(f.dev, f.in.lights);
    FroxelGrid g = grid_;
    // Temporal: the sample's place in its slice follows a golden-ratio sequence over frames.
    g.jitter = g.temporal ? std::fmod(0.5f + 0.61803398875f * float(f.in.frame), 1.0f) : 0.5f;
    TextureDesc d;
    d.format = Format::RGBA16F;
    d.width = g.w;
    d.height = g.h;
    d.depth = g.d;
    const uint64_t grid_bytes = uint64_t(g.w) * g.h * g.d * 8;
    RenderGraph::Handle scatter, history = -1;
    if (g.temporal) {
      d.name = "froxels.scatter";
      const FrameBuild::History h = f.history("froxels.scatter", d);
      scatter = h.current;
      history = h.previous;
      g.history_valid = h.valid ? 1u : 0u;
    } else {
      d.name = "froxels.scatter";
      scatter = f.graph.create_texture(d);
    }
    d.name = "froxels.integrated";
    const RenderGraph::Handle integrated = f.graph.create_texture(d);
    const RenderGraph::Handle out = create_hdr_output(f);

    InjectUniforms iu;
    iu.media = pack_media(*media_);
    iu.grid = g;
    iu.shadow_steps = shadow_steps_;
    iu.light_count = lights_.count;
    const uint64_t inject_bytes = grid_bytes * (g.temporal ? 2 : 1);
    iu.grid_bytes_lo = uint32_t(inject_bytes), iu.grid_bytes_hi = uint32_t(inject_bytes >> 32);
    iu.ambient = ambient_;
    iu.far_light_m = f.view.zfar;
    GridUniforms gu;
    gu.grid = g;
    gu.frame = vol_frame(f, 1);
    gu.grid_bytes_lo = uint32_t(2 * grid_bytes), gu.grid_bytes_hi = uint32_t((2 * grid_bytes) >> 32);
    GridUniforms au = gu;
    au.grid_bytes_lo = uint32_t(grid_bytes), au.grid_bytes_hi = uint32_t(grid_bytes >> 32);

    struct InjectData {
      InjectUniforms u;
      RenderGraph::Handle scatter = -1, history = -1;
      ResourceId view = kNoResource;
      Bindings common;
    };
    f.graph.add_pass<InjectData>(
        "froxels_inject", PassKind::Compute,
        [&](RenderGraph::Builder& b, InjectData& dd) {
          dd.u = iu;
          dd.scatter = scatter;
          dd.history = history;
          dd.view = f.view_buffer;
          bind_common(dd.common);
          if (history >= 0) b.read(history);
          b.write(scatter);
        },
        [](const InjectData& dd, Device& dev, const RenderGraph::Context& ctx) {
          DispatchCommand cmd;
          cmd.cs = shader<InjectCS>();
          cmd.groups = {(dd.u.grid.w + 3) / 4, (dd.u.grid.h + 3) / 4, (dd.u.grid.d + 3) / 4};
          cmd.bindings = dd.common;
          cmd.bindings.set_uniforms(dd.u);
          cmd.bindings.view = dd.view;
          if (dd.history >= 0) {
            cmd.bindings.textures[kVolHistory] = ctx(dd.history);
            cmd.bindings.samplers[kVolHistory] = linear_clamp_sampler();
          }
          cmd.rw_textures[kVolOut] = ctx(dd.scatter);
          dev.dispatch(cmd);
          dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        });
    struct GridData {
      GridUniforms u;
      RenderGraph::Handle in = -1, out = -1;
      ResourceId view = kNoResource;
    };
    f.graph.add_pass<GridData>(
        "froxels_integrate", PassKind::Compute,
        [&](RenderGraph::Builder& b, GridData& dd) {
          dd.u = gu;
          dd.in = scatter;
          dd.out = integrated;
          dd.view = f.view_buffer;
          b.read(scatter);
          b.write(integrated);
        },
        [](const GridData& dd, Device& dev, const RenderGraph::Context& ctx) {
          DispatchCommand cmd;
          cmd.cs = shader<IntegrateCS>();
          cmd.groups = vol_groups(dd.u.grid.w, dd.u.grid.h);
          cmd.bindings.set_uniforms(dd.u);
          cmd.bindings.view = dd.view;
          cmd.bindings.textures[kVolInput] = ctx(dd.in);
          cmd.bindings.samplers[kVolInput] = nearest_clamp_sampler();
          cmd.rw_textures[kVolOut] = ctx(dd.out);
          dev.dispatch(cmd);
          dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        });
    std::vector<uint8_t> bytes(sizeof(au));
    std::memcpy(bytes.data(), &au, sizeof(au));
    add_hdr_apply_pass(f, "froxels_apply", shader<ApplyCS>(), std::move(bytes), au.frame.width, au.frame.height, integrated,
                       linear_clamp_sampler(), out);
  }

 protected:
  bool uses_media(std::string& reason) const override {
    if (media_ && media_->has_fog_or_volumes()) return true;
    reason = media_ && media_->clouds ? "the frame's media have no fog or volumes (froxels do not hold the cloud layer)"
                                      : "the frame has no participating media (--media none, or a scene without media)";
    return false;
  }

 private:
  FroxelGrid grid_;
  uint32_t shadow_steps_ = 4;
  float ambient_ = 0.03f;
};

const bool registered = (register_effect("froxels", [] { return std::make_unique<Froxels>(); }), true);

}  // namespace

}  // namespace tessera
