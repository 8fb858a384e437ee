// Effect "raymarch": per-pixel marching from the camera to the depth buffer through every medium of
// the frame (fog layers and density volumes), with Hillaire's energy-conserving step (media.h), the
// Henyey-Greenstein phase, the frame's lights (culled per pixel against the ray segment: a light whose
// range misses the segment is never evaluated), a secondary march toward each light that reaches the
// sample (raymarch.shadow_steps per bounded volume crossed; the fog's optical depth in closed form),
// a per-pixel jittered start that changes every frame, and early exit once the transmittance falls
// below 1e-4. Ray segments outside every medium take no steps. At half or quarter resolution the result
// (RGB in-scattered radiance, A transmittance) is upsampled depth-aware; the composite writes
// hdr' = hdr T + L.
#include <algorithm>
#include <cmath>

#include "raymarch.h"
#include "sim/common.h"
#include "sim/device.h"

namespace tessera {

namespace {

struct RaymarchUniforms {
  GpuMedia media;
  VolFrame frame;
  uint32_t steps = 32, shadow_steps = 8, light_count = 0, pad = 0;
  float ambient = 0.0f, far_m = 1000.0f, epsilon = 1e-4f, jitter = 1.0f;
};

class RaymarchCS final : public ComputeShader {
 public:
  const char* name() const override { return "raymarch.march"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {100 + 32 * 120, 1, 0, 0}; }
  // An estimate per invocation: the ray set-up and per-pixel light cull (10 ops a light), then per step
  // the medium (~40), phase and in-scattering of a few lights (~60) and their shadow steps (~20 each).
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(RaymarchUniforms)) return cost();
    RaymarchUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    return {100 + 10 * u.light_count + u.steps * (100 + 20 * u.shadow_steps), 1, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const RaymarchUniforms& u = ctx.res->u<RaymarchUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    uint32_t nl = 0;
    const GpuLight* lights = bound_lights(*ctx.res, nl);
    nl = std::min(nl, u.light_count);
    const GridSampler grids{&ctx, nullptr};
    for_vol_pixels(ctx, u.frame.out_width, u.frame.out_height, [&](uint32_t x, uint32_t y) {
      const uint32_t fx = std::min(x * u.frame.scale, u.frame.width - 1), fy = std::min(y * u.frame.scale, u.frame.height - 1);
      const float depth = ctx.fetch(kVolDepth, glm::ivec2(int(fx), int(fy))).r;
      VolRay r = vol_ray(v, float(fx) + 0.5f, float(fy) + 0.5f, depth, u.far_m);
      const float jitter = u.jitter * vol_hash01(fy * 7919u + fx * 104729u + u.frame.frame_index * 2654435761u);
      glm::vec3 L(0.0f);
      float T = 1.0f;
      march_media(u.media, r, u.steps, u.shadow_steps, jitter, u.ambient, u.epsilon, u.far_m, lights, nl, grids,
                  *ctx.counters, L, T);
      ctx.store(kVolOut, 0, 0, x, y, glm::vec4(L, T));
    });
  }
};

const RaymarchCS* raymarch_cs() {
  static const RaymarchCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shaders_registered = (raymarch_cs(), true);

class Raymarch final : public VolumeEffect {
 public:
  std::string name() const override { return "raymarch"; }
  std::string description() const override {
    return "per-pixel ray marching of fog and density volumes to the depth buffer: energy-conserving steps, HG "
           "phase, lights with a shadow march, jitter, early exit, depth-aware upsample";
  }
  std::vector<OptionSpec> options() const override {
    return {{"steps", "32", {}, "steps per ray segment inside a medium, 1..1024"},
            {"shadow_steps", "8", {}, "steps of the march toward each light per bounded volume it crosses, 0..256 (0: fog only)"},
            {"resolution", "half", {"full", "half", "quarter"}, "march at every pixel, every 2nd or every 4th (depth-aware upsample)"},
            {"ambient", "0.03", {}, "uniform ambient radiance scattered by the media (the lighting's ambient)"},
            {"jitter", "on", {"on", "off"}, "per-pixel jittered start, different every frame"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    steps_ = parse_count(v.at("steps"), "raymarch.steps", 1, 1024);
    shadow_steps_ = parse_count(v.at("shadow_steps"), "raymarch.shadow_steps", 0, 256);
    const std::string& res = v.at("resolution");
    scale_ = res == "full" ? 1 : res == "half" ? 2 : 4;
    ambient_ = parse_number(v.at("ambient"), "raymarch.ambient", true);
    jitter_ = v.at("jitter") == "on";
  }
  std::vector<std::string> reads() const override { return {"depth", "hdr"}; }
  std::vector<std::string> writes() const override { return {"hdr"}; }

  void build(FrameBuild& f) override {
    if (skip(f, "raymarch")) return;
    lights_.upload(f.dev, f.in.lights);
    RaymarchUniforms u;
    u.media = pack_media(*media_);
    u.frame = vol_frame(f, scale_);
    u.steps = steps_;
    u.shadow_steps = shadow_steps_;
    u.light_count = lights_.count;
    u.ambient = ambient_;
    u.far_m = f.view.zfar;
    u.jitter = jitter_ ? 1.0f : 0.5f;  // off: every sample at its step's midpoint
    const RenderGraph::Handle depth = f.board.get("depth");
    TextureDesc d = f.texture("raymarch.scatter", Format::RGBA16F);
    d.width = u.frame.out_width;
    d.height = u.frame.out_height;
    const RenderGraph::Handle scatter = f.graph.create_texture(d);
    struct Data {
      RaymarchUniforms u;
      RenderGraph::Handle depth = -1, scatter = -1;
      ResourceId view = kNoResource;
      Bindings common;
    };
    f.graph.add_pass<Data>(
        "raymarch", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& dd) {
          dd.u = u;
          dd.depth = depth;
          dd.scatter = scatter;
          dd.view = f.view_buffer;
          bind_common(dd.common);
          b.read(depth);
          b.write(scatter);
        },
        [](const Data& dd, Device& dev, const RenderGraph::Context& ctx) {
          DispatchCommand cmd;
          cmd.cs = raymarch_cs();
          cmd.groups = vol_groups(dd.u.frame.out_width, dd.u.frame.out_height);
          cmd.bindings = dd.common;
          cmd.bindings.set_uniforms(dd.u);
          cmd.bindings.view = dd.view;
          cmd.bindings.textures[kVolDepth] = ctx(dd.depth);
          cmd.bindings.samplers[kVolDepth] = nearest_clamp_sampler();
          cmd.rw_textures[kVolOut] = ctx(dd.scatter);
          dev.dispatch(cmd);
          dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        });
    add_scatter_composite(f, "raymarch_composite", scatter, u.frame);
  }

 protected:
  bool uses_media(std::string& reason) const override {
    if (media_ && media_->has_fog_or_volumes()) return true;
    reason = media_ && media_->clouds ? "the frame's media have no fog or volumes (raymarch does not render the cloud layer)"
                                      : "the frame has no participating media (--media none, or a scene without media)";
    return false;
  }

 private:
  uint32_t steps_ = 32, shadow_steps_ = 8, scale_ = 2;
  float ambient_ = 0.03f;
  bool jitter_ = true;
};

const bool registered = (register_effect("raymarch", [] { return std::make_unique<Raymarch>(); }), true);

}  // namespace

}  // namespace tessera
