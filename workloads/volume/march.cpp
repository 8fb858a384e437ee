#include <algorithm>
#include <cmath>
#include <cstring>

#include "raymarch.h"
#include "sim/common.h"
#include "sim/device.h"

namespace tessera {

VolFrame vol_frame(const FrameBuild& f, uint32_t scale) {
  VolFrame fr;
  fr.width = f.in.width;
  fr.height = f.in.height;
  fr.scale = scale;
  fr.out_width = (f.in.width + scale - 1) / scale;
  fr.out_height = (f.in.height + scale - 1) / scale;
  fr.frame_index = uint32_t(f.in.frame);
  return fr;
}

VolRay vol_ray(const ViewUniforms& v, float x_px, float y_px, float depth, float far_m) {
  VolRay r;
  r.o = glm::vec3(v.camera_pos);
  r.background = is_background(v, depth);
  // A point on the pixel's ray: the surface, or (background) the far plane's depth.
  const float d = r.background ? far_depth(v.reversed_z != 0) : depth;
  const glm::vec3 pv = view_position(v, x_px, y_px, r.background ? (v.reversed_z ? 1e-7f : 0.9999999f) : d);
  const glm::vec3 pw = glm::vec3(v.inv_view * glm::vec4(pv, 1.0f));
  const glm::vec3 dv = pw - r.o;
  const float len = glm::length(dv);
  r.d = len > 0.0f ? dv / len : glm::vec3(0.0f, 0.0f, -1.0f);
  r.t_end = r.background ? far_m : len;
  return r;
}

glm::vec3 inscatter(const GpuMedia& m, const MediumSample& s, const glm::vec3& p, const glm::vec3& d, float ambient,
                    uint32_t shadow_steps, float far_m, const GpuLight* lights, const uint32_t* list, uint32_t n,
                    const GridSampler& grids, uint64_t& shadow_steps_taken) {
  glm::vec3 S = s.emission;
  if (!(s.sigma_s > 0.0f)) return S;
  // The uniform ambient: the phase integrates to 1 over the sphere.
  glm::vec3 in(ambient);
  for (uint32_t k = 0; k < n; ++k) {
    const GpuLight& l = lights[list ? list[k] : k];
    glm::vec3 Li, wl;
    float dist;
    if (!light_incident(l, p, far_m, Li, wl, dist)) continue;
    // Light travels along -wl, scatters toward the eye along -d: cos = dot(wl, d).
    const float ph = hg_phase(glm::dot(wl, d), s.g);
    const float Tl = shadow_transmittance(m, p, wl, dist, shadow_steps, grids, shadow_steps_taken);
    in += Li * (ph * Tl);
  }
  return S + s.sigma_s * in;
}

void march_media(const GpuMedia& m, const VolRay& r, uint32_t steps, uint32_t shadow_steps, float jitter, float ambient,
                 float epsilon, float far_m, const GpuLight* lights, uint32_t light_count, const GridSampler& grids,
                 Counters& c, glm::vec3& L, float& T) {
  glm::vec2 seg[1 + kMaxVolumes];
  const uint32_t nseg = media_segments(m, r.o, r.d, r.t_end, seg);
  if (nseg == 0 || steps == 0) return;
  // The lights whose range reaches the marched part of the ray (infinite and directional always).
  thread_local std::vector<uint32_t> list;
  list.clear();
  const float t_lo = seg[0].x, t_hi = seg[nseg - 1].y;
  for (uint32_t i = 0; i < light_count; ++i) {
    const GpuLight& l = lights[i];
    const float range = l.position_range.w;
    if (int(l.color_type.w) == int(LightType::Directional) || !(range > 0.0f)) {
      list.push_back(i);
      continue;
    }
    float a, b;
    if (ray_sphere(r.o, r.d, glm::vec3(l.position_range), range, a, b) && b >= t_lo && a <= t_hi) list.push_back(i);
  }
  uint64_t shadow = 0, primary = 0;
  bool exited = false;
  for (uint32_t sgi = 0; sgi < nseg && !exited; ++sgi) {
    const float t0 = seg[sgi].x, len = seg[sgi].y - seg[sgi].x;
    const float dt = len / float(steps);
    if (!(dt > 0.0f)) continue;
    for (uint32_t i = 0; i < steps; ++i) {
      const float t = t0 + (float(i) + jitter) * dt;
      const glm::vec3 p = r.o + r.d * t;
      const MediumSample s = media_at(m, p, grids);
      ++primary;
      const float st = s.sigma_t();
      if (!(st > 0.0f) && s.emission == glm::vec3(0.0f)) continue;
      const glm::vec3 S = inscatter(m, s, p, r.d, ambient, shadow_steps, far_m, lights, list.data(), uint32_t(list.size()),
                                    grids, shadow);
      integrate_step(L, T, S, st, dt);
      if (T < epsilon) {
        exited = true;
        ++c.early_exits;
        break;
      }
    }
  }
  c.march_steps += primary + shadow;
}

namespace {

struct CompositeUniforms {
  VolFrame frame;
};

// hdr' = hdr T + L with (L, T) from the scatter image: the same pixel at full resolution, otherwise the
// four nearest reduced-resolution texels weighted bilinearly and by depth similarity (their depths are
// those of their top-left full-resolution pixels, where the march ran).
class ScatterCompositeCS final : public ComputeShader {
 public:
  const char* name() const override { return "volume.composite"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {80, 10, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const CompositeUniforms& u = ctx.res->u<CompositeUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const VolFrame& f = u.frame;
    const int s = int(f.scale);
    auto dist = [&](int x, int y) {
      const float d = ctx.fetch(kVolDepth, glm::ivec2(x, y)).r;
      return is_background(v, d) ? v.zfar : view_distance(v, d);
    };
    for_vol_pixels(ctx, f.width, f.height, [&](uint32_t x, uint32_t y) {
      const glm::vec4 hdr = ctx.fetch(kVolInput, glm::ivec2(int(x), int(y)));
      glm::vec4 lt;
      if (s == 1) {
        lt = ctx.fetch(kVolExtra, glm::ivec2(int(x), int(y)));
      } else {
        const float z0 = dist(int(x), int(y));
        const float hx = (float(x) + 0.5f) / float(s) - 0.5f, hy = (float(y) + 0.5f) / float(s) - 0.5f;
        const int ix = int(std::floor(hx)), iy = int(std::floor(hy));
        const float fx = hx - float(ix), fy = hy - float(iy);
        const int w1 = int(f.out_width) - 1, h1 = int(f.out_height) - 1;
        glm::vec4 sum(0.0f), nearest(0.0f, 0.0f, 0.0f, 1.0f);
        float wsum = 0.0f, best = -1.0f;
        for (int j = 0; j < 2; ++j)
          for (int i = 0; i < 2; ++i) {
            const int tx = std::clamp(ix + i, 0, w1), ty = std::clamp(iy + j, 0, h1);
            const float z = dist(std::min(tx * s, int(f.width) - 1), std::min(ty * s, int(f.height) - 1));
            const glm::vec4 a = ctx.fetch(kVolExtra, glm::ivec2(tx, ty));
            const float bil = (i ? fx : 1.0f - fx) * (j ? fy : 1.0f - fy);
            const float dz = (z - z0) / std::max(z0, 1e-6f) * 16.0f;
            const float w = bil * std::exp2(-dz * dz);
            if (w > best) best = w, nearest = a;
            sum += w * a;
            wsum += w;
          }
        lt = wsum > 1e-6f ? sum / wsum : nearest;
      }
      const glm::vec3 out = glm::vec3(hdr) * lt.a + glm::vec3(lt);
      ctx.store(kVolOut, 0, 0, x, y, glm::vec4(out, hdr.a));
    });
  }
};

const ScatterCompositeCS* composite_cs() {
  static const ScatterCompositeCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shaders_registered = (composite_cs(), true);

}  // namespace

RenderGraph::Handle create_hdr_output(FrameBuild& f) {
  TextureDesc d = f.graph.texture_desc(f.board.get("hdr"));
  d.name = "hdr";
  d.samples = 1;
  return f.graph.create_texture(d);
}

void add_hdr_apply_pass(FrameBuild& f, const std::string& name, const ComputeShader* cs, std::vector<uint8_t> uniforms,
                        uint32_t width, uint32_t height, RenderGraph::Handle extra, const SamplerDesc& extra_sampler,
                        RenderGraph::Handle out) {
  const RenderGraph::Handle hdr = f.board.get("hdr"), depth = f.board.get("depth");
  struct Data {
    std::vector<uint8_t> uniforms;
    const ComputeShader* cs = nullptr;
    uint32_t width = 0, height = 0;
    SamplerDesc extra_sampler;
    RenderGraph::Handle hdr = -1, depth = -1, extra = -1, out = -1;
    ResourceId view = kNoResource;
  };
  f.graph.add_pass<Data>(
      name, PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& dd) {
        dd.uniforms = std::move(uniforms);
        dd.cs = cs;
        dd.width = width, dd.height = height;
        dd.extra_sampler = extra_sampler;
        dd.hdr = hdr, dd.depth = depth, dd.extra = extra, dd.out = out;
        dd.view = f.view_buffer;
        b.read(hdr);
        b.read(depth);
        b.read(extra);
        b.write(out);
      },
      [](const Data& dd, Device& dev, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = dd.cs;
        cmd.groups = vol_groups(dd.width, dd.height);
        cmd.bindings.uniforms = dd.uniforms;
        cmd.bindings.view = dd.view;
        cmd.bindings.textures[kVolDepth] = ctx(dd.depth);
        cmd.bindings.samplers[kVolDepth] = nearest_clamp_sampler();
        cmd.bindings.textures[kVolInput] = ctx(dd.hdr);
        cmd.bindings.samplers[kVolInput] = nearest_clamp_sampler();
        cmd.bindings.textures[kVolExtra] = ctx(dd.extra);
        cmd.bindings.samplers[kVolExtra] = dd.extra_sampler;
        cmd.rw_textures[kVolOut] = ctx(dd.out);
        dev.dispatch(cmd);
        dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
  f.board.put("hdr", out);
}

void add_scatter_composite(FrameBuild& f, const std::string& name, RenderGraph::Handle scatter, const VolFrame& frame) {
  const RenderGraph::Handle out = create_hdr_output(f);
  CompositeUniforms u;
  u.frame = frame;
  std::vector<uint8_t> bytes(sizeof(u));
  std::memcpy(bytes.data(), &u, sizeof(u));
  add_hdr_apply_pass(f, name, composite_cs(), std::move(bytes), frame.width, frame.height, scatter, nearest_clamp_sampler(), out);
}

}  // namespace tessera
