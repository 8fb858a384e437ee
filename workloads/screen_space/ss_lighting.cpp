#include "ss_lighting.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "analysis/metrics.h"
#include "sim/common.h"
#include "workloads/post.h"
#include "workloads/shading.h"

namespace tessera {

namespace {

void decode_normal_roughness(NormalEncoding e, const glm::vec4& t, glm::vec3& n, float& roughness) {
  switch (e) {
    case NormalEncoding::XyzRgb10a2: decode_rt1<NormalEncoding::XyzRgb10a2>(t, n, roughness); break;
    case NormalEncoding::OctRgb10a2: decode_rt1<NormalEncoding::OctRgb10a2>(t, n, roughness); break;
    case NormalEncoding::XyzRgba16f: decode_rt1<NormalEncoding::XyzRgba16f>(t, n, roughness); break;
  }
}

// --- Hi-Z pyramid -----------------------------------------------------------------------------------

struct HizUniforms {
  uint32_t level = 0;              // the level written
  uint32_t src_w = 0, src_h = 0;   // level - 1 (or the depth buffer for level 0)
  uint32_t dst_w = 0, dst_h = 0;
  uint32_t reversed_z = 0;
  uint32_t pad[2] = {0, 0};
};

// Level 0: the depth buffer (sample 0) as (nearest, farthest) = (d, d). Level l: each texel reduces the
// 2x2 texels of level l - 1 below it, plus the extra column (row) when level l - 1 is odd in width
// (height) and the texel is the last of its row (column), so no pixel is left out of the pyramid.
class HizCS final : public ComputeShader {
 public:
  const char* name() const override { return "hiz.reduce"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {24, 4, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const HizUniforms& u = ctx.res->u<HizUniforms>();
    const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
    for (uint32_t y = y0; y < std::min(y0 + 8, u.dst_h); ++y)
      for (uint32_t x = x0; x < std::min(x0 + 8, u.dst_w); ++x) {
        if (u.level == 0) {
          const float d = ctx.fetch(kSsDepth, glm::ivec2(int(x), int(y))).r;
          ctx.store(kSsOut, 0, 0, x, y, glm::vec4(d, d, 0.0f, 0.0f));
          continue;
        }
        const uint32_t nx = (x == u.dst_w - 1 && (u.src_w & 1u) && u.src_w > 1) ? 3 : std::min(2u, u.src_w);
        const uint32_t ny = (y == u.dst_h - 1 && (u.src_h & 1u) && u.src_h > 1) ? 3 : std::min(2u, u.src_h);
        float lo = INFINITY, hi = -INFINITY;
        for (uint32_t j = 0; j < ny; ++j)
          for (uint32_t i = 0; i < nx; ++i) {
            const glm::vec4 t = ctx.load(kSsOut, u.level - 1, 0, std::min(2 * x + i, u.src_w - 1), std::min(2 * y + j, u.src_h - 1));
            // r is the nearest and g the farthest: min and max raw depth, swapped under reversed-Z.
            lo = std::min(lo, u.reversed_z ? t.g : t.r);
            hi = std::max(hi, u.reversed_z ? t.r : t.g);
          }
        ctx.store(kSsOut, u.level, 0, x, y, u.reversed_z ? glm::vec4(hi, lo, 0.0f, 0.0f) : glm::vec4(lo, hi, 0.0f, 0.0f));
      }
  }
};

const HizCS* hiz_cs() {
  static const HizCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}

// --- Composite --------------------------------------------------------------------------------------

struct CompositeUniforms {
  SsFrame frame;
  uint32_t weight = 0;  // CompositeWeight
  uint32_t pad[3] = {0, 0, 0};
};

class CompositeCS final : public ComputeShader {
 public:
  const char* name() const override { return "ss.composite"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {60, 4, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const CompositeUniforms& u = ctx.res->u<CompositeUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
    for (uint32_t y = y0; y < std::min(y0 + 8, u.frame.height); ++y)
      for (uint32_t x = x0; x < std::min(x0 + 8, u.frame.width); ++x) {
        SsSurface s;
        if (!ss_surface(ctx, v, u.frame, int(x), int(y), s)) continue;
        const glm::vec3 term = glm::vec3(ctx.fetch(kSsTerm, glm::ivec2(int(x), int(y))));
        glm::vec3 w;
        if (u.weight == uint32_t(CompositeWeight::Specular)) {
          w = ss_specular_weight(s, glm::normalize(-s.pos));
        } else {
          w = ss_diffuse_weight(s);
        }
        glm::vec4 c = ctx.load(kSsOut, 0, 0, x, y);
        c += glm::vec4(w * term, 0.0f);
        ctx.store(kSsOut, 0, 0, x, y, c);
      }
  }
};

const CompositeCS* composite_cs() {
  static const CompositeCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}

// --- RGB bilateral blur -----------------------------------------------------------------------------

struct RgbBlurUniforms {
  SsFrame frame;
  int32_t dx = 1, dy = 0;
  uint32_t radius = 4;
  float sharpness = 16.0f;
};

class RgbBlurCS final : public ComputeShader {
 public:
  const char* name() const override { return "ss.blur_rgb"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {20 + 18 * 9, 1 + 2 * 9, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(RgbBlurUniforms)) return cost();
    RgbBlurUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    const uint32_t taps = 2 * u.radius + 1;
    return {20 + 18 * taps, 1 + 2 * taps, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const RgbBlurUniforms& u = ctx.res->u<RgbBlurUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const float sigma = (float(u.radius) + 1.0f) * 0.5f;
    const float inv_2s2 = 1.0f / (2.0f * sigma * sigma);
    auto view_z = [&](int x, int y) {
      const float d = ctx.fetch(kSsDepth, glm::ivec2(x, y)).r;
      return is_background(v, d) ? NAN : -view_distance(v, d);
    };
    const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
    const int W = int(u.frame.width), H = int(u.frame.height);
    for (uint32_t y = y0; y < std::min(y0 + 8, u.frame.height); ++y)
      for (uint32_t x = x0; x < std::min(x0 + 8, u.frame.width); ++x) {
        const float z0 = view_z(int(x), int(y));
        if (std::isnan(z0)) {
          ctx.store(kSsOut, 0, 0, x, y, glm::vec4(0.0f));
          continue;
        }
        glm::vec3 sum(0.0f);
        float wsum = 0.0f;
        for (int r = -int(u.radius); r <= int(u.radius); ++r) {
          const int px = int(x) + r * u.dx, py = int(y) + r * u.dy;
          if (px < 0 || py < 0 || px >= W || py >= H) continue;
          const float z = view_z(px, py);
          if (std::isnan(z)) continue;
          const float dz = (z - z0) / z0 * u.sharpness;
          const float w = std::exp2(-float(r * r) * inv_2s2 - dz * dz);
          sum += w * glm::vec3(ctx.fetch(kSsTerm, glm::ivec2(px, py)));
          wsum += w;
        }
        ctx.store(kSsOut, 0, 0, x, y, glm::vec4(wsum > 0.0f ? sum / wsum : glm::vec3(0.0f), 1.0f));
      }
  }
};

const RgbBlurCS* rgb_blur_cs() {
  static const RgbBlurCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}

// --- Half to full resolution ------------------------------------------------------------------------

struct UpsampleUniforms {
  SsFrame frame;
  float sharpness = 16.0f;
  uint32_t pad[3] = {0, 0, 0};
};

class RgbUpsampleCS final : public ComputeShader {
 public:
  const char* name() const override { return "ss.upsample_rgb"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {90, 9, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const UpsampleUniforms& u = ctx.res->u<UpsampleUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const SsFrame& f = u.frame;
    auto view_z = [&](int x, int y) {
      const float d = ctx.fetch(kSsDepth, glm::ivec2(x, y)).r;
      return is_background(v, d) ? NAN : -view_distance(v, d);
    };
    const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
    for (uint32_t y = y0; y < std::min(y0 + 8, f.height); ++y)
      for (uint32_t x = x0; x < std::min(x0 + 8, f.width); ++x) {
        const float z0 = view_z(int(x), int(y));
        if (std::isnan(z0)) {
          ctx.store(kSsOut, 0, 0, x, y, glm::vec4(0.0f));
          continue;
        }
        // Traced texel i covers full-resolution pixels 2i, 2i + 1 (centre at 2i + 1 in pixel units), so
        // full-resolution pixel x (centre x + 0.5) sits at (x - 0.5) / 2 in texel units.
        const float hx = (float(x) - 0.5f) * 0.5f, hy = (float(y) - 0.5f) * 0.5f;
        const int ix = int(std::floor(hx)), iy = int(std::floor(hy));
        const float fx = hx - float(ix), fy = hy - float(iy);
        const int w1 = int(f.out_width) - 1, h1 = int(f.out_height) - 1;
        glm::vec4 sum(0.0f), nearest(0.0f);
        float wsum = 0.0f, best = -1.0f;
        for (int j = 0; j < 2; ++j)
          for (int i = 0; i < 2; ++i) {
            const int tx = std::clamp(ix + i, 0, w1), ty = std::clamp(iy + j, 0, h1);
            const float z = view_z(tx * 2, ty * 2);
            if (std::isnan(z)) continue;
            const glm::vec4 c = ctx.fetch(kSsTerm, glm::ivec2(tx, ty));
            const float bil = (i ? fx : 1.0f - fx) * (j ? fy : 1.0f - fy);
            const float dz = (z - z0) / z0 * u.sharpness;
            const float w = bil * std::exp2(-dz * dz);
            if (w > best) best = w, nearest = c;
            sum += w * c;
            wsum += w;
          }
        ctx.store(kSsOut, 0, 0, x, y, wsum > 1e-6f ? sum / wsum : nearest);
      }
  }
};

const RgbUpsampleCS* rgb_upsample_cs() {
  static const RgbUpsampleCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}

// Registered at start-up so a replay finds them by name.
const bool shaders_registered = (hiz_cs(), composite_cs(), rgb_blur_cs(), rgb_upsample_cs(), true);

glm::uvec3 groups8(uint32_t w, uint32_t h) { return {(w + 7) / 8, (h + 7) / 8, 1}; }

}  // namespace

uint32_t hiz_levels(uint32_t w, uint32_t h) { return full_mip_count(w, h); }

RenderGraph::Handle add_hiz_pass(FrameBuild& f) {
  TextureDesc desc = f.texture("hiz", Format::RG32F);
  desc.mip_levels = hiz_levels(f.in.width, f.in.height);
  const RenderGraph::Handle hiz = f.graph.create_texture(desc);
  const RenderGraph::Handle depth = f.board.get("depth");
  struct Data {
    RenderGraph::Handle depth = -1, hiz = -1;
    uint32_t levels = 1, width = 0, height = 0, reversed = 0;
  };
  f.graph.add_pass<Data>(
      "hiz", PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.depth = depth;
        d.hiz = hiz;
        d.levels = desc.mip_levels;
        d.width = f.in.width;
        d.height = f.in.height;
        d.reversed = f.view.reversed_z;
        b.read(depth);
        for (uint32_t l = 0; l < d.levels; ++l) b.write(hiz, {l, 0});
        for (uint32_t l = 0; l + 1 < d.levels; ++l) b.read(hiz, {l, 0});
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        for (uint32_t l = 0; l < d.levels; ++l) {
          HizUniforms u;
          u.level = l;
          u.src_w = std::max(1u, d.width >> (l ? l - 1 : 0));
          u.src_h = std::max(1u, d.height >> (l ? l - 1 : 0));
          u.dst_w = std::max(1u, d.width >> l);
          u.dst_h = std::max(1u, d.height >> l);
          u.reversed_z = d.reversed;
          DispatchCommand cmd;
          cmd.cs = hiz_cs();
          cmd.groups = groups8(u.dst_w, u.dst_h);
          cmd.bindings.set_uniforms(u);
          cmd.bindings.textures[kSsDepth] = ctx(d.depth);
          cmd.bindings.samplers[kSsDepth] = nearest_clamp_sampler();
          cmd.rw_textures[kSsOut] = ctx(d.hiz);
          dev.dispatch(cmd);
          dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        }
      });
  f.board.put("hiz", hiz);
  return hiz;
}

RenderGraph::Handle ensure_hiz(FrameBuild& f) {
  const RenderGraph::Handle h = f.board.find("hiz");
  return h >= 0 ? h : add_hiz_pass(f);
}

bool ss_surface(const ComputeContext& ctx, const ViewUniforms& v, const SsFrame& f, int x, int y, SsSurface& s) {
  if (x < 0 || y < 0 || uint32_t(x) >= f.width || uint32_t(y) >= f.height) return false;
  const float depth = ctx.fetch(kSsDepth, glm::ivec2(x, y)).r;
  if (is_background(v, depth)) return false;
  s.pos = view_position(v, float(x) + 0.5f, float(y) + 0.5f, depth);
  glm::vec3 n_world;
  decode_normal_roughness(NormalEncoding(f.normal_encoding), ctx.fetch(kSsNormals, glm::ivec2(x, y)), n_world, s.roughness);
  const glm::vec3 n = glm::mat3(v.view) * n_world;
  const float l = glm::length(n);
  s.n = l > 0.0f ? n / l : glm::vec3(0.0f, 0.0f, 1.0f);
  const glm::vec4 a = ctx.fetch(kSsAlbedo, glm::ivec2(x, y));
  s.albedo = glm::vec3(a);
  s.metallic = a.a;
  return true;
}

TraceHit ss_trace(const ComputeContext& ctx, const ViewUniforms& v, const SsFrame& f, glm::vec3 p, glm::vec3 dir) {
  const ScreenRay r = make_screen_ray(v, p, dir, f.max_distance_m);
  TraceHit h;
  if (f.tracer == uint32_t(Tracer::Hiz))
    h = trace_hiz(v, r, f.trace, [&](int level, int x, int y) { return ctx.fetch(kSsHiz, glm::ivec2(x, y), uint32_t(level)).r; });
  else
    h = trace_linear(v, r, f.trace, [&](int x, int y) { return ctx.fetch(kSsDepth, glm::ivec2(x, y)).r; });
  if (h.hit) {
    // Back faces: the surface hit faces away from the ray's origin (seen from behind).
    glm::vec3 nw;
    float rough;
    decode_normal_roughness(NormalEncoding(f.normal_encoding), ctx.fetch(kSsNormals, h.pixel), nw, rough);
    if (glm::dot(glm::mat3(v.view) * nw, dir) > 0.0f) h.hit = false;
  }
  ctx.counters->rays += 1;
  ctx.counters->ray_steps += h.steps;
  ctx.counters->ray_hits += h.hit ? 1 : 0;
  return h;
}

std::vector<OptionSpec> ss_trace_options(const std::string& tracer, const std::string& steps, const std::string& thickness,
                                         const std::string& distance) {
  return {
      {"tracer", tracer, {"hiz", "linear"},
       "hiz: hierarchical traversal of the min/max depth pyramid (FidelityFX SSSR style); linear: screen-space DDA, "
       "one pixel per step (McGuire and Mara 2014)"},
      {"max_steps", steps, {}, "depth samples a ray may compare before it counts as a miss, 1..4096"},
      {"thickness_m", thickness, {}, "how far behind the depth buffer's surface a ray still hits it, metres"},
      {"max_distance_m", distance, {}, "length of a ray in view space, metres (clipped to the near plane)"},
      {"resolution", "full", {"full", "half"},
       "full: rays from every pixel; half: from every other pixel in x and y (the surface of the top-left pixel), "
       "then a depth-aware upsample"},
  };
}

void parse_ss_trace(const std::map<std::string, std::string>& v, const std::string& effect, SsFrame& f) {
  f.tracer = v.at("tracer") == "linear" ? uint32_t(Tracer::Linear) : uint32_t(Tracer::Hiz);
  f.trace.max_steps = parse_count(v.at("max_steps"), effect + ".max_steps", 1, 4096);
  f.trace.thickness_m = parse_number(v.at("thickness_m"), effect + ".thickness_m");
  f.max_distance_m = parse_number(v.at("max_distance_m"), effect + ".max_distance_m");
  f.scale = v.at("resolution") == "half" ? 2 : 1;
  if (!std::isfinite(f.trace.thickness_m)) throw InputError(effect + ".thickness_m: must be finite, got '" + v.at("thickness_m") + "'");
  if (!std::isfinite(f.max_distance_m)) throw InputError(effect + ".max_distance_m: must be finite, got '" + v.at("max_distance_m") + "'");
}

SsFrame ss_frame(const FrameBuild& f, const SsFrame& options, RenderGraph::Handle hiz) {
  SsFrame s = options;
  s.width = f.in.width;
  s.height = f.in.height;
  s.normal_encoding = uint32_t(f.board.normal_encoding);
  s.hiz_levels = hiz >= 0 ? f.graph.texture_desc(hiz).mip_levels : 0;
  s.trace.width = s.width;
  s.trace.height = s.height;
  s.trace.levels = std::max(1u, s.hiz_levels);
  s.out_width = (s.width + s.scale - 1) / s.scale;
  s.out_height = (s.height + s.scale - 1) / s.scale;
  return s;
}

glm::vec3 ss_specular_weight(const SsSurface& s, glm::vec3 to_eye) {
  SurfacePoint p;
  p.position = s.pos;
  p.normal = s.n;
  p.view = to_eye;
  p.albedo = s.albedo;
  p.metallic = s.metallic;
  p.roughness = s.roughness;
  return ambient_specular(p, 1.0f, glm::vec3(1.0f));  // ao = 1: no specular occlusion
}

RenderGraph::Handle add_trace_pass(FrameBuild& f, const std::string& name, const std::string& half_name, const ComputeShader* cs,
                                   const SsFrame& frame, std::vector<uint8_t> uniforms, RenderGraph::Handle full,
                                   RenderGraph::Handle pyramid) {
  RenderGraph::Handle traced = full;
  if (frame.scale > 1) {
    TextureDesc d = f.texture(half_name, Format::RGBA16F);
    d.width = frame.out_width;
    d.height = frame.out_height;
    traced = f.graph.create_texture(d);
  }
  struct Data {
    std::vector<uint8_t> uniforms;
    const ComputeShader* cs = nullptr;
    uint32_t width = 0, height = 0;
    RenderGraph::Handle depth = -1, normals = -1, albedo = -1, hdr = -1, hiz = -1, out = -1;
    ResourceId view = kNoResource;
  };
  f.graph.add_pass<Data>(
      name, PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.uniforms = std::move(uniforms);
        d.cs = cs;
        d.width = frame.out_width, d.height = frame.out_height;
        d.depth = f.board.get("depth");
        d.normals = f.board.get("normals");
        d.albedo = f.board.get("gbuffer.albedo_metallic");
        d.hdr = f.board.get("hdr");
        d.hiz = pyramid;
        d.out = traced;
        d.view = f.view_buffer;
        for (RenderGraph::Handle h : {d.depth, d.normals, d.albedo, d.hdr}) b.read(h);
        if (pyramid >= 0)
          for (uint32_t l = 0; l < frame.hiz_levels; ++l) b.read(pyramid, {l, 0});
        b.write(traced);
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = d.cs;
        cmd.groups = {(d.width + 7) / 8, (d.height + 7) / 8, 1};
        cmd.bindings.uniforms = d.uniforms;
        cmd.bindings.view = d.view;
        const std::pair<int, RenderGraph::Handle> in[] = {
            {kSsDepth, d.depth}, {kSsNormals, d.normals}, {kSsAlbedo, d.albedo}, {kSsHdr, d.hdr}, {kSsHiz, d.hiz}};
        for (const auto& [b, h] : in) {
          if (h < 0) continue;
          cmd.bindings.textures[b] = ctx(h);
          cmd.bindings.samplers[b] = nearest_clamp_sampler();
        }
        cmd.rw_textures[kSsOut] = ctx(d.out);
        dev.dispatch(cmd);
        dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
  return traced;
}

void add_composite_pass(FrameBuild& f, const std::string& name, RenderGraph::Handle term, CompositeWeight w,
                        const SsFrame& frame) {
  const RenderGraph::Handle hdr = f.board.get("hdr");
  struct Data {
    CompositeUniforms u;
    RenderGraph::Handle depth = -1, normals = -1, albedo = -1, term = -1, hdr = -1;
    ResourceId view = kNoResource;
  };
  f.graph.add_pass<Data>(
      name, PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.u.frame = frame;
        d.u.weight = uint32_t(w);
        d.depth = f.board.get("depth");
        d.normals = f.board.get("normals");
        d.albedo = f.board.get("gbuffer.albedo_metallic");
        d.term = term;
        d.hdr = hdr;
        d.view = f.view_buffer;
        b.read(d.depth);
        b.read(d.normals);
        b.read(d.albedo);
        b.read(term);
        b.read(hdr);
        b.write(hdr);
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = composite_cs();
        cmd.groups = groups8(d.u.frame.width, d.u.frame.height);
        cmd.bindings.set_uniforms(d.u);
        cmd.bindings.view = d.view;
        const std::pair<int, RenderGraph::Handle> in[] = {
            {kSsDepth, d.depth}, {kSsNormals, d.normals}, {kSsAlbedo, d.albedo}, {kSsTerm, d.term}};
        for (const auto& [b, h] : in) {
          cmd.bindings.textures[b] = ctx(h);
          cmd.bindings.samplers[b] = nearest_clamp_sampler();
        }
        cmd.rw_textures[kSsOut] = ctx(d.hdr);
        dev.dispatch(cmd);
        dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
  f.board.put("hdr", hdr);
}

void add_rgb_blur_pass(FrameBuild& f, const std::string& name, RenderGraph::Handle in, RenderGraph::Handle out,
                       uint32_t radius, float sharpness, const SsFrame& frame) {
  const RenderGraph::Handle tmp = f.graph.create_texture(f.texture(name + ".tmp", Format::RGBA16F));
  struct Data {
    RgbBlurUniforms u;
    RenderGraph::Handle depth = -1, in = -1, tmp = -1, out = -1;
    ResourceId view = kNoResource;
  };
  f.graph.add_pass<Data>(
      name, PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.u.frame = frame;
        d.u.radius = radius;
        d.u.sharpness = sharpness;
        d.depth = f.board.get("depth");
        d.in = in;
        d.tmp = tmp;
        d.out = out;
        d.view = f.view_buffer;
        b.read(d.depth);
        b.read(in);
        b.write(tmp);
        b.read(tmp);
        b.write(out);
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        auto run = [&](RgbBlurUniforms u, RenderGraph::Handle src, RenderGraph::Handle dst) {
          DispatchCommand cmd;
          cmd.cs = rgb_blur_cs();
          cmd.groups = groups8(u.frame.width, u.frame.height);
          cmd.bindings.set_uniforms(u);
          cmd.bindings.view = d.view;
          cmd.bindings.textures[kSsDepth] = ctx(d.depth);
          cmd.bindings.samplers[kSsDepth] = nearest_clamp_sampler();
          cmd.bindings.textures[kSsTerm] = ctx(src);
          cmd.bindings.samplers[kSsTerm] = nearest_clamp_sampler();
          cmd.rw_textures[kSsOut] = ctx(dst);
          dev.dispatch(cmd);
          dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        };
        RgbBlurUniforms u = d.u;
        u.dx = 1, u.dy = 0;
        run(u, d.in, d.tmp);
        u.dx = 0, u.dy = 1;
        run(u, d.tmp, d.out);
      });
}

void add_rgb_upsample_pass(FrameBuild& f, const std::string& name, RenderGraph::Handle in, RenderGraph::Handle out,
                           float sharpness, const SsFrame& frame) {
  struct Data {
    UpsampleUniforms u;
    RenderGraph::Handle depth = -1, in = -1, out = -1;
    ResourceId view = kNoResource;
  };
  f.graph.add_pass<Data>(
      name, PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.u.frame = frame;
        d.u.sharpness = sharpness;
        d.depth = f.board.get("depth");
        d.in = in;
        d.out = out;
        d.view = f.view_buffer;
        b.read(d.depth);
        b.read(in);
        b.write(out);
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = rgb_upsample_cs();
        cmd.groups = groups8(d.u.frame.width, d.u.frame.height);
        cmd.bindings.set_uniforms(d.u);
        cmd.bindings.view = d.view;
        cmd.bindings.textures[kSsDepth] = ctx(d.depth);
        cmd.bindings.samplers[kSsDepth] = nearest_clamp_sampler();
        cmd.bindings.textures[kSsTerm] = ctx(d.in);
        cmd.bindings.samplers[kSsTerm] = nearest_clamp_sampler();
        cmd.rw_textures[kSsOut] = ctx(d.out);
        dev.dispatch(cmd);
        dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
}

float ss_hash01(uint32_t pixel, uint32_t sample, uint32_t dim) {
  // lowbias32 of a combination of the three (a 32-bit integer finaliser), top 24 bits as a fraction.
  uint32_t i = pixel * 0x9E3779B1u ^ (sample * 0x85EBCA77u + 0x632BE5ABu) ^ (dim * 0xC2B2AE3Du + 0x27D4EB2Fu);
  i ^= i >> 16;
  i *= 0x7feb352du;
  i ^= i >> 15;
  i *= 0x846ca68bu;
  i ^= i >> 16;
  return float(i >> 8) * (1.0f / 16777216.0f);
}

ReferenceSurfaces reference_surfaces(const ReferenceContext& ctx) {
  const Texture& depth = ctx.dev.texture(ctx.graph.physical(ctx.board.get("depth")));
  const Texture& normals = ctx.dev.texture(ctx.graph.physical(ctx.board.get("normals")));
  const Texture& albedo = ctx.dev.texture(ctx.graph.physical(ctx.board.get("gbuffer.albedo_metallic")));
  ReferenceSurfaces r;
  const uint32_t W = ctx.in.width, H = ctx.in.height;
  r.width = W;
  r.height = H;
  const size_t n = size_t(W) * H;
  r.pos_world.assign(n, glm::vec3(0.0f));
  r.n_world.assign(n, glm::vec3(0.0f, 0.0f, 1.0f));
  r.view_space.assign(n, SsSurface{});
  r.mask.assign(n, 0);
  r.min_offset_m.assign(n, 0.0f);
  const ViewUniforms& v = ctx.view;
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x;
      const float d = depth.load_depth(x, y, 0);
      if (is_background(v, d)) continue;
      SsSurface& s = r.view_space[i];
      s.pos = view_position(v, float(x) + 0.5f, float(y) + 0.5f, d);
      glm::vec3 nw;
      decode_normal_roughness(ctx.board.normal_encoding, normals.load(0, 0, x, y, 0), nw, s.roughness);
      const glm::vec3 nv = glm::mat3(v.view) * nw;
      s.n = glm::length(nv) > 0.0f ? glm::normalize(nv) : glm::vec3(0.0f, 0.0f, 1.0f);
      const glm::vec4 a = albedo.load(0, 0, x, y, 0);
      s.albedo = glm::vec3(a);
      s.metallic = a.a;
      r.pos_world[i] = glm::vec3(v.inv_view * glm::vec4(s.pos, 1.0f));
      r.n_world[i] = glm::length(nw) > 0.0f ? glm::normalize(nw) : glm::vec3(0.0f, 0.0f, 1.0f);
      // The point can lie below its surface by the depth's rounding (as ao_reference guards it).
      const float ulp = depth.format() == Format::D24S8 ? 1.0f / 16777215.0f : std::nextafter(d, 2.0f) - d;
      const float slope = std::abs(v.proj[3][2] / ((d + v.proj[2][2]) * (d + v.proj[2][2])));
      r.min_offset_m[i] = ulp * slope * glm::length(s.pos) / std::max(-s.pos.z, 1e-6f);
      r.mask[i] = 1;
    }
  return r;
}

nlohmann::json compare_rgb_display(const std::vector<float>& test, const std::vector<float>& ref, uint32_t w,
                                   uint32_t h, const std::vector<uint8_t>& mask, float exposure) {
  const size_t n = size_t(w) * h;
  std::vector<float> lt(n), lr(n);
  double num = 0.0, den = 0.0;
  auto luma = [](glm::vec3 c) { return 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b; };
  for (size_t i = 0; i < n; ++i) {
    const glm::vec3 a(test[3 * i], test[3 * i + 1], test[3 * i + 2]), b(ref[3 * i], ref[3 * i + 1], ref[3 * i + 2]);
    lt[i] = luma(glm::clamp(tonemap_aces_hill(a * exposure), 0.0f, 1.0f));
    lr[i] = luma(glm::clamp(tonemap_aces_hill(b * exposure), 0.0f, 1.0f));
    if (!mask[i]) continue;
    const glm::vec3 dd = a - b;
    num += double(glm::dot(dd, dd));
    den += double(glm::dot(b, b));
  }
  nlohmann::json j;
  uint64_t pixels = 0;
  for (uint8_t m : mask) pixels += m ? 1 : 0;
  if (pixels == 0) {
    j["pixels"] = 0;
    return j;
  }
  const ImageErrors e = compare_images({w, h, lt.data()}, {w, h, lr.data()}, mask, 1.0);
  if (std::isfinite(e.psnr_db)) j["psnr_db"] = e.psnr_db;
  else j["psnr_db"] = nullptr;  // identical images: JSON has no infinity
  j["ssim"] = e.ssim;
  j["mean_abs"] = e.mean_abs;
  j["mean_signed"] = e.mean_signed;
  j["pixels"] = e.pixels;
  if (den > 0.0) j["relative_mse_hdr"] = num / den;
  else j["relative_mse_hdr"] = nullptr;
  return j;
}

HitLights::HitLights(const std::vector<WorldLight>& lights, const SceneInstant& scene) : lights_(pack_lights(lights)) {
  glm::vec3 lo(INFINITY), hi(-INFINITY);
  for (const DrawItem& d : scene.draws) {
    lo = glm::min(lo, d.world_min);
    hi = glm::max(hi, d.world_max);
  }
  if (!(lo.x <= hi.x)) lo = hi = glm::vec3(0.0f);
  n_ = 32;
  lo_ = lo;
  cell_ = glm::max((hi - lo) / float(n_), glm::vec3(1e-6f));
  cells_.assign(size_t(n_) * n_ * n_, {});
  for (uint32_t i = 0; i < lights_.size(); ++i) {
    const GpuLight& l = lights_[i];
    const float range = l.position_range.w;
    const bool everywhere = range <= 0.0f || LightType(int(l.color_type.a)) == LightType::Directional;
    const glm::vec3 c(l.position_range);
    if (everywhere || glm::any(glm::lessThan(c - range, lo)) || glm::any(glm::greaterThan(c + range, hi)))
      outside_.push_back(i);
    glm::ivec3 a(0), b(n_ - 1);
    if (!everywhere) {
      a = glm::clamp(glm::ivec3(glm::floor((c - range - lo) / cell_)), glm::ivec3(0), glm::ivec3(n_ - 1));
      b = glm::clamp(glm::ivec3(glm::floor((c + range - lo) / cell_)), glm::ivec3(0), glm::ivec3(n_ - 1));
    }
    for (int z = a.z; z <= b.z; ++z)
      for (int y = a.y; y <= b.y; ++y)
        for (int x = a.x; x <= b.x; ++x) {
          // The sphere against the cell's box (its nearest point).
          const glm::vec3 clo = lo + glm::vec3(x, y, z) * cell_, chi = clo + cell_;
          const glm::vec3 q = glm::clamp(c, clo, chi);
          if (everywhere || glm::dot(q - c, q - c) <= range * range) cells_[(size_t(z) * n_ + y) * n_ + x].push_back(i);
        }
  }
}

const std::vector<uint32_t>& HitLights::near(glm::vec3 p) const {
  glm::vec3 g = glm::floor((p - lo_) / cell_);
  // Points on the bounds' faces (within a hundredth of a cell) belong to the border cells.
  const glm::vec3 f = (p - lo_) / cell_;
  if (!(f.x >= -0.01f && f.y >= -0.01f && f.z >= -0.01f && f.x <= n_ + 0.01f && f.y <= n_ + 0.01f && f.z <= n_ + 0.01f))
    return outside_;
  g = glm::clamp(g, glm::vec3(0.0f), glm::vec3(float(n_ - 1)));
  return cells_[(size_t(g.z) * n_ + size_t(g.y)) * n_ + size_t(g.x)];
}

glm::vec3 shade_hit(const HitSurface& h, glm::vec3 to_origin, const HitLights& lights, float ambient) {
  SurfacePoint s;
  s.position = h.position;
  s.normal = h.normal;
  s.view = to_origin;
  s.albedo = h.albedo;
  s.metallic = h.metallic;
  s.roughness = h.roughness;
  glm::vec3 sum = h.emissive + glm::vec3(ambient) * h.albedo * h.occlusion;
  for (uint32_t i : lights.near(h.position)) {
    glm::vec3 r;
    if (shade_light(lights.lights()[i], s, r)) sum += r;
  }
  return sum;
}

void tbb_for_rows(uint32_t h, const std::function<void(uint32_t)>& body) {
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, h, 4), [&](const tbb::blocked_range<uint32_t>& r) {
    for (uint32_t y = r.begin(); y != r.end(); ++y) body(y);
  });
}

std::vector<float> read_rgb(const Texture& t) {
  const uint32_t W = t.width(), H = t.height();
  std::vector<float> out(size_t(W) * H * 3);
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      const glm::vec4 c = t.load(0, 0, x, y, 0);
      for (int k = 0; k < 3; ++k) out[(size_t(y) * W + x) * 3 + size_t(k)] = c[k];
    }
  return out;
}

}  // namespace tessera
