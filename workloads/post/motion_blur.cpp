// Effect "motion-blur": blur along each pixel's screen-space motion during the exposure.
// Velocity (motion_blur_velocity): camera motion reconstructed from depth, the pixel's world position
// (inverse view-projection of its window position and depth) through the previous frame's
// view-projection (the view block's prev_view_proj): v = (p_now - p_prev) x shutter / 2, the half
// motion over the exposure in pixels (McGuire et al. 2012's V), clamped to motion-blur.max_px. A
// previous position behind the camera (w <= 0) gives zero velocity, as does the first frame (its previous
// view-projection is its own). Velocity of moving objects is not in it (no velocity target yet).
// Blur:
//  - simple (the seed's N-tap smear): the mean of motion-blur.samples taps along [-v, v];
//  - reconstruction (McGuire, Hennessy, Bukowski & Osman 2012, "A Reconstruction Filter for Plausible
//    Motion Blur"): tile max of the velocity over max_px x max_px tiles, neighbour max over 3x3 tiles,
//    then per pixel taps along the neighbourhood's dominant velocity, each weighted by the soft depth
//    compare and the cone / cylinder terms of the paper, the pixel itself by 1 / |v|.
#include <algorithm>
#include <cmath>

#include "post_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

struct MbUniforms {
  uint32_t width = 0, height = 0, tiles_x = 0, tiles_y = 0;
  uint32_t tile_px = 20, samples = 16, pad0 = 0, pad1 = 0;
  float shutter = 0.5f, max_px = 20.0f, soft_z_m = 0.05f, pad2 = 0.0f;
};

enum : int { kColor = 0, kVel = 1, kDepth = 2, kNeighbour = 3 };
enum : int { kOut = 0 };

class VelocityCS final : public ComputeShader {
 public:
  const char* name() const override { return "motion_blur.velocity"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {40, 1, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const MbUniforms& u = ctx.res->u<MbUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    for_post_pixels(ctx, u.width, u.height, [&](uint32_t x, uint32_t y) {
      const float depth = ctx.fetch(kDepth, glm::ivec2(x, y)).r;
      const glm::vec4 ndc(((float(x) + 0.5f) * v.viewport.z) * 2.0f - 1.0f, 1.0f - ((float(y) + 0.5f) * v.viewport.w) * 2.0f,
                          depth, 1.0f);
      glm::vec4 world = v.inv_view_proj * ndc;
      glm::vec2 vel(0.0f);
      const glm::vec4 prev = v.prev_view_proj * world;
      // A previous position behind the camera has no screen position: no velocity, not a wild one.
      if (world.w != 0.0f && prev.w * world.w > 0.0f) {
        const glm::vec2 p_prev((prev.x / prev.w * 0.5f + 0.5f) * v.viewport.x, (0.5f - prev.y / prev.w * 0.5f) * v.viewport.y);
        vel = (glm::vec2(float(x) + 0.5f, float(y) + 0.5f) - p_prev) * (u.shutter * 0.5f);
        const float len = glm::length(vel);
        if (!(len <= u.max_px)) vel = len > 0.0f && std::isfinite(len) ? vel * (u.max_px / len) : glm::vec2(0.0f);
        // The round trip through the inverse leaves ~1e-6 px where nothing moved: that is no motion.
        if (len < 1e-3f) vel = glm::vec2(0.0f);
      }
      const float z_m = is_background(v, depth) ? v.zfar : view_distance(v, depth);
      ctx.store(kOut, 0, 0, x, y, glm::vec4(vel, z_m, 0.0f));
    });
  }
};

// Tile max: the longest velocity of each tile_px x tile_px tile (one workgroup per tile).
class TileMaxCS final : public ComputeShader {
 public:
  const char* name() const override { return "motion_blur.tile_max"; }
  glm::uvec3 local_size() const override { return {20, 20, 1}; }
  ShaderCost cost() const override { return {6, 1, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const MbUniforms& u = ctx.res->u<MbUniforms>();
    const uint32_t x0 = ctx.group_id.x * u.tile_px, y0 = ctx.group_id.y * u.tile_px;
    glm::vec2 best(0.0f);
    float best_len = 0.0f;
    for (uint32_t y = y0; y < std::min(u.height, y0 + u.tile_px); ++y)
      for (uint32_t x = x0; x < std::min(u.width, x0 + u.tile_px); ++x) {
        const glm::vec2 vel(ctx.fetch(kVel, glm::ivec2(x, y)));
        const float l = glm::dot(vel, vel);
        if (l > best_len) best_len = l, best = vel;
      }
    ctx.store(kOut, 0, 0, ctx.group_id.x, ctx.group_id.y, glm::vec4(best, 0.0f, 0.0f));
  }
};

// Neighbour max: the longest tile-max velocity of the 3x3 tiles around each tile.
class NeighbourMaxCS final : public ComputeShader {
 public:
  const char* name() const override { return "motion_blur.neighbour_max"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {30, 9, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const MbUniforms& u = ctx.res->u<MbUniforms>();
    for_post_pixels(ctx, u.tiles_x, u.tiles_y, [&](uint32_t x, uint32_t y) {
      glm::vec2 best(0.0f);
      float best_len = 0.0f;
      for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i) {
          const int tx = int(x) + i, ty = int(y) + j;
          if (tx < 0 || ty < 0 || tx >= int(u.tiles_x) || ty >= int(u.tiles_y)) continue;
          const glm::vec2 vel(ctx.fetch(kVel, glm::ivec2(tx, ty)));
          const float l = glm::dot(vel, vel);
          if (l > best_len) best_len = l, best = vel;
        }
      ctx.store(kOut, 0, 0, x, y, glm::vec4(best, 0.0f, 0.0f));
    });
  }
};

glm::ivec2 clamp_px(glm::vec2 p, const MbUniforms& u) {
  return {std::clamp(int(std::floor(p.x)), 0, int(u.width) - 1), std::clamp(int(std::floor(p.y)), 0, int(u.height) - 1)};
}

class SimpleCS final : public ComputeShader {
 public:
  const char* name() const override { return "motion_blur.simple"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {8 + 6 * 16, 1 + 16, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(MbUniforms)) return cost();
    MbUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    return {8 + 6 * u.samples, 1 + u.samples, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const MbUniforms& u = ctx.res->u<MbUniforms>();
    for_post_pixels(ctx, u.width, u.height, [&](uint32_t x, uint32_t y) {
      const glm::vec2 vel(ctx.fetch(kVel, glm::ivec2(x, y)));
      const glm::vec4 c0 = ctx.fetch(kColor, glm::ivec2(x, y));
      if (glm::dot(vel, vel) < 0.25f) {  // under half a pixel: nothing to smear (and no 0/0)
        ctx.store(kOut, 0, 0, x, y, c0);
        return;
      }
      const glm::vec2 p(float(x) + 0.5f, float(y) + 0.5f);
      glm::vec3 sum(0.0f);
      for (uint32_t i = 0; i < u.samples; ++i) {
        const float t = (float(i) + 0.5f) / float(u.samples) * 2.0f - 1.0f;
        sum += glm::vec3(ctx.fetch(kColor, clamp_px(p + vel * t, u)));
      }
      ctx.store(kOut, 0, 0, x, y, glm::vec4(sum / float(u.samples), c0.a));
    });
  }
};

float cone(float dist, float vlen) { return std::clamp(1.0f - dist / std::max(vlen, 1e-6f), 0.0f, 1.0f); }
float cylinder(float dist, float vlen) {
  const float e0 = 0.95f * vlen, e1 = 1.05f * vlen;
  const float t = e1 > e0 ? std::clamp((dist - e0) / (e1 - e0), 0.0f, 1.0f) : (dist > vlen ? 1.0f : 0.0f);
  return 1.0f - t * t * (3.0f - 2.0f * t);
}
float soft_depth(float za, float zb, float extent) { return std::clamp(1.0f - (za - zb) / extent, 0.0f, 1.0f); }

class ReconstructCS final : public ComputeShader {
 public:
  const char* name() const override { return "motion_blur.reconstruct"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {20 + 30 * 16, 3 + 2 * 16, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(MbUniforms)) return cost();
    MbUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    return {20 + 30 * u.samples, 3 + 2 * u.samples, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const MbUniforms& u = ctx.res->u<MbUniforms>();
    for_post_pixels(ctx, u.width, u.height, [&](uint32_t x, uint32_t y) {
      const glm::vec4 c0 = ctx.fetch(kColor, glm::ivec2(x, y));
      const glm::vec2 vn(ctx.fetch(kNeighbour, glm::ivec2(int(x / u.tile_px), int(y / u.tile_px))));
      const float vn_len = glm::length(vn);
      if (vn_len <= 0.5f) {
        ctx.store(kOut, 0, 0, x, y, c0);
        return;
      }
      const glm::vec4 vx4 = ctx.fetch(kVel, glm::ivec2(x, y));
      const float vx_len = glm::length(glm::vec2(vx4)), zx = vx4.b;
      const glm::vec2 X(float(x) + 0.5f, float(y) + 0.5f);
      float weight = 1.0f / std::max(vx_len, 0.5f);
      glm::vec3 sum = glm::vec3(c0) * weight;
      // Per-pixel jitter of the tap positions in (-0.5, 0.5): interleaved gradient noise (Jimenez 2014).
      const float ign = std::fmod(52.9829189f * std::fmod(0.06711056f * float(x) + 0.00583715f * float(y), 1.0f), 1.0f);
      const float j = ign - 0.5f;
      for (uint32_t i = 0; i < u.samples; ++i) {
        const float t = -1.0f + 2.0f * (float(i) + j + 1.0f) / (float(u.samples) + 1.0f);
        const glm::ivec2 Yp = clamp_px(X + vn * t, u);
        const glm::vec2 Y(float(Yp.x) + 0.5f, float(Yp.y) + 0.5f);
        if (Yp.x == int(x) && Yp.y == int(y)) continue;
        const glm::vec4 vy4 = ctx.fetch(kVel, Yp);
        const float vy_len = glm::length(glm::vec2(vy4)), zy = vy4.b;
        const float dist = glm::length(Y - X);
        const float f = soft_depth(zx, zy, u.soft_z_m);  // Y in front of X
        const float b = soft_depth(zy, zx, u.soft_z_m);  // Y behind X
        const float a = f * cone(dist, vy_len) + b * cone(dist, vx_len) +
                        cylinder(dist, vy_len) * cylinder(dist, vx_len) * 2.0f;
        weight += a;
        sum += a * glm::vec3(ctx.fetch(kColor, Yp));
      }
      ctx.store(kOut, 0, 0, x, y, glm::vec4(sum / weight, c0.a));
    });
  }
};

template <class T> const T* registered_shader(const T* s) {
  register_shader(s);
  return s;
}
const VelocityCS* velocity_cs() { static const VelocityCS* s = registered_shader(new VelocityCS()); return s; }
const TileMaxCS* tile_max_cs() { static const TileMaxCS* s = registered_shader(new TileMaxCS()); return s; }
const NeighbourMaxCS* neighbour_cs() { static const NeighbourMaxCS* s = registered_shader(new NeighbourMaxCS()); return s; }
const SimpleCS* simple_cs() { static const SimpleCS* s = registered_shader(new SimpleCS()); return s; }
const ReconstructCS* reconstruct_cs() { static const ReconstructCS* s = registered_shader(new ReconstructCS()); return s; }
const bool shaders_registered = (velocity_cs(), tile_max_cs(), neighbour_cs(), simple_cs(), reconstruct_cs(), true);

void dispatch(Device& dev, const ComputeShader* cs, const MbUniforms& u, ResourceId view, glm::uvec3 groups,
              std::initializer_list<std::pair<int, ResourceId>> tex, ResourceId out) {
  DispatchCommand cmd;
  cmd.cs = cs;
  cmd.groups = groups;
  cmd.bindings.set_uniforms(u);
  cmd.bindings.view = view;
  for (const auto& [b, id] : tex) {
    cmd.bindings.textures[b] = id;
    cmd.bindings.samplers[b] = nearest_clamp_sampler();
  }
  cmd.rw_textures[kOut] = out;
  dev.dispatch(cmd);
  dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
}

class MotionBlur final : public Effect {
 public:
  std::string name() const override { return "motion-blur"; }
  std::string description() const override {
    return "camera motion blur: velocity from depth and the previous view-projection; simple N-tap smear or McGuire "
           "2012 reconstruction (tile max, neighbour max)";
  }
  std::vector<OptionSpec> options() const override {
    return {{"method", "reconstruction", {"simple", "reconstruction"},
             "simple: mean of taps along the pixel's motion; reconstruction: McGuire et al. 2012"},
            {"samples", "16", {}, "taps per pixel, 4..64"},
            {"shutter", "0.5", {}, "exposure as a fraction of the frame time (0..1; 0.5 = a 180-degree shutter)"},
            {"max_px", "20", {}, "longest half-motion in pixels (McGuire's k; also the tile size), 4..64"},
            {"soft_z_m", "0.05", {}, "reconstruction: depth difference over which the soft depth compare fades (m)"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    reconstruction_ = v.at("method") == "reconstruction";
    u_.samples = parse_count(v.at("samples"), "motion-blur.samples", 4, 64);
    u_.shutter = parse_number(v.at("shutter"), "motion-blur.shutter", true);
    if (u_.shutter > 1.0f) throw InputError("--set motion-blur.shutter: must be 0..1, got " + v.at("shutter"));
    u_.tile_px = parse_count(v.at("max_px"), "motion-blur.max_px", 4, 64);
    u_.max_px = float(u_.tile_px);
    u_.soft_z_m = parse_number(v.at("soft_z_m"), "motion-blur.soft_z_m");
  }
  Stage stage() const override { return Stage::MotionBlur; }
  std::vector<std::string> reads() const override { return {"hdr", "depth"}; }
  // `velocity`: RGBA16F, half motion over the exposure in pixels (x right, y down) and view distance (m).
  std::vector<std::string> writes() const override { return {"hdr", "velocity"}; }
  void build(FrameBuild& f) override {
    sanitise_hdr(f);
    const RenderGraph::Handle hdr = f.board.get("hdr"), depth = f.board.get("depth");
    if (f.graph.texture_desc(depth).samples > 1) throw InputError("--effects motion-blur: needs single-sampled depth (msaa=1)");
    MbUniforms u = u_;
    u.width = f.in.width;
    u.height = f.in.height;
    u.tiles_x = (u.width + u.tile_px - 1) / u.tile_px;
    u.tiles_y = (u.height + u.tile_px - 1) / u.tile_px;
    // Velocity (px) and view distance (m) per pixel: RGBA16F (half floats carry 1/1024 relative precision).
    const RenderGraph::Handle vel = f.graph.create_texture(f.texture("velocity", Format::RGBA16F));
    const RenderGraph::Handle out = f.graph.create_texture(f.texture("hdr", Format::RGBA16F));
    auto tiles_tex = [&](const char* n) {
      TextureDesc t = f.texture(n, Format::RG16F);
      t.width = u.tiles_x;
      t.height = u.tiles_y;
      return f.graph.create_texture(t);
    };
    const RenderGraph::Handle tile_max = reconstruction_ ? tiles_tex("motion_blur.tile_max") : -1;
    const RenderGraph::Handle neighbour = reconstruction_ ? tiles_tex("motion_blur.neighbour_max") : -1;
    struct Data {
      RenderGraph::Handle hdr = -1, depth = -1, vel = -1, out = -1, tile_max = -1, neighbour = -1;
      MbUniforms u;
      ResourceId view = kNoResource;
      bool reconstruction = true;
    };
    auto fill = [&](Data& d) {
      d.hdr = hdr, d.depth = depth, d.vel = vel, d.out = out, d.tile_max = tile_max, d.neighbour = neighbour;
      d.u = u;
      d.view = f.view_buffer;
      d.reconstruction = reconstruction_;
    };
    f.graph.add_pass<Data>(
        "motion_blur_velocity", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& d) {
          fill(d);
          b.read(depth);
          b.write(vel);
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          dispatch(dev, velocity_cs(), d.u, d.view, post_groups(d.u.width, d.u.height), {{kDepth, ctx(d.depth)}}, ctx(d.vel));
        });
    if (reconstruction_)
      f.graph.add_pass<Data>(
          "motion_blur_tiles", PassKind::Compute,
          [&](RenderGraph::Builder& b, Data& d) {
            fill(d);
            b.read(vel);
            b.write(tile_max);
            b.read(tile_max);
            b.write(neighbour);
          },
          [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
            dispatch(dev, tile_max_cs(), d.u, d.view, {d.u.tiles_x, d.u.tiles_y, 1}, {{kVel, ctx(d.vel)}}, ctx(d.tile_max));
            dispatch(dev, neighbour_cs(), d.u, d.view, post_groups(d.u.tiles_x, d.u.tiles_y), {{kVel, ctx(d.tile_max)}},
                     ctx(d.neighbour));
          });
    f.graph.add_pass<Data>(
        "motion_blur", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& d) {
          fill(d);
          b.read(hdr);
          b.read(vel);
          if (neighbour >= 0) b.read(neighbour);
          b.write(out);
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          if (d.reconstruction)
            dispatch(dev, reconstruct_cs(), d.u, d.view, post_groups(d.u.width, d.u.height),
                     {{kColor, ctx(d.hdr)}, {kVel, ctx(d.vel)}, {kNeighbour, ctx(d.neighbour)}}, ctx(d.out));
          else
            dispatch(dev, simple_cs(), d.u, d.view, post_groups(d.u.width, d.u.height), {{kColor, ctx(d.hdr)}, {kVel, ctx(d.vel)}},
                     ctx(d.out));
        });
    publish_sanitised_hdr(f, out);
    f.board.put("velocity", vel);
  }

 private:
  bool reconstruction_ = true;
  MbUniforms u_;
};

const bool registered = (register_effect("motion-blur", [] { return std::make_unique<MotionBlur>(); }), true);

}  // namespace

}  // namespace tessera
