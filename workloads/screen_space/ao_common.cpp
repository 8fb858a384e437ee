#include "ao_common.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "analysis/ground_truth/rtao.h"
#include "analysis/metrics.h"
#include "sim/common.h"

namespace tessera {

float ao_hash01(uint32_t i) {
  // A 32-bit integer finaliser (lowbias32), top 24 bits as a fraction.
  i ^= i >> 16;
  i *= 0x7feb352du;
  i ^= i >> 15;
  i *= 0x846ca68bu;
  i ^= i >> 16;
  return float(i >> 8) * (1.0f / 16777216.0f);
}

float ao_view_z(const ComputeContext& ctx, const ViewUniforms& v, int x, int y) {
  const float depth = ctx.fetch(kAoDepth, glm::ivec2(x, y)).r;
  if (is_background(v, depth)) return NAN;
  return -view_distance(v, depth);
}

bool ao_surface(const ComputeContext& ctx, const ViewUniforms& v, const AoFrame& f, int x, int y, glm::vec3& pos,
                glm::vec3& normal) {
  if (x < 0 || y < 0 || uint32_t(x) >= f.width || uint32_t(y) >= f.height) return false;
  const float depth = ctx.fetch(kAoDepth, glm::ivec2(x, y)).r;
  if (is_background(v, depth)) return false;
  pos = view_position(v, float(x) + 0.5f, float(y) + 0.5f, depth);
  const glm::vec3 n_world = decode_normal(NormalEncoding(f.normal_encoding), ctx.fetch(kAoNormals, glm::ivec2(x, y)));
  const glm::vec3 n = glm::mat3(v.view) * n_world;
  const float l = glm::length(n);
  normal = l > 0.0f ? n / l : glm::vec3(0.0f, 0.0f, 1.0f);
  return true;
}

OptionSpec ao_resolution_option() {
  return {"resolution", "full", {"full", "half"},
          "full: AO at every pixel; half: at every other pixel in x and y (depth and normal of the top-left pixel), "
          "then a depth-aware upsample"};
}
OptionSpec ao_format_option() {
  return {"format", "r8", {"r8", "r16f"}, "format of the published ao target"};
}
OptionSpec ao_blur_option(const std::string& default_radius) {
  return {"blur_radius", default_radius, {}, "radius in pixels (of the AO's resolution) of the bilateral blur, 0..16; 0: none"};
}
OptionSpec ao_sharpness_option() {
  return {"blur_sharpness", "16", {}, "depth sensitivity of the blur: a neighbour whose view depth differs by 1/sharpness "
                                      "of the centre's has its weight halved"};
}

AoCommon parse_ao_common(const std::map<std::string, std::string>& v, const std::string& effect) {
  AoCommon c;
  c.scale = v.at("resolution") == "half" ? 2 : 1;
  c.format = v.at("format") == "r16f" ? Format::R16F : Format::R8;
  c.blur_radius = parse_count(v.at("blur_radius"), effect + ".blur_radius", 0, 16);
  c.sharpness = parse_number(v.at("blur_sharpness"), effect + ".blur_sharpness", true);
  return c;
}

AoTargets make_ao_targets(FrameBuild& f, const std::string& effect, const AoCommon& c) {
  AoTargets t;
  t.depth = f.board.get("depth");
  t.normals = f.board.get("normals");
  t.frame.width = f.in.width;
  t.frame.height = f.in.height;
  t.frame.scale = c.scale;
  t.frame.out_width = (f.in.width + c.scale - 1) / c.scale;
  t.frame.out_height = (f.in.height + c.scale - 1) / c.scale;
  t.frame.normal_encoding = uint32_t(f.board.normal_encoding);
  t.ao = f.graph.create_texture(f.texture("ao", c.format));
  if (c.scale == 1 && c.blur_radius == 0) {
    t.raw = t.ao;  // the AO pass writes the result directly
  } else {
    TextureDesc d = f.texture(effect + ".raw", Format::R16F);
    d.width = t.frame.out_width;
    d.height = t.frame.out_height;
    t.raw = f.graph.create_texture(d);
  }
  return t;
}

namespace {

struct BlurUniforms {
  AoFrame frame;          // out_width/out_height: the blurred image's resolution
  int32_t dx = 1, dy = 0; // blur direction
  uint32_t radius = 4;
  float sharpness = 16.0f;
};

// One direction of the separable bilateral blur at the AO's resolution: texture kAoInput -> kAoOut.
class AoBlurCS final : public ComputeShader {
 public:
  const char* name() const override { return "ao.blur"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  // Per tap: a depth and an AO fetch, the view z, the weight (two squares, an exp2) and the sums.
  ShaderCost cost() const override { return {20 + 14 * 9, 1 + 2 * 9, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(BlurUniforms)) return cost();
    BlurUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    const uint32_t taps = 2 * u.radius + 1;
    return {20 + 14 * taps, 1 + 2 * taps, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const BlurUniforms& u = ctx.res->u<BlurUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const int s = int(u.frame.scale);
    const float sigma = (float(u.radius) + 1.0f) * 0.5f;
    const float inv_2s2 = 1.0f / (2.0f * sigma * sigma);
    for_group_pixels(ctx, u.frame.out_width, u.frame.out_height, [&](uint32_t x, uint32_t y) {
      const float z0 = ao_view_z(ctx, v, int(x) * s, int(y) * s);
      if (std::isnan(z0)) {
        ctx.store(kAoOut, 0, 0, x, y, glm::vec4(1.0f));
        return;
      }
      float sum = 0.0f, wsum = 0.0f;
      for (int r = -int(u.radius); r <= int(u.radius); ++r) {
        const int px = int(x) + r * u.dx, py = int(y) + r * u.dy;
        if (px < 0 || py < 0 || uint32_t(px) >= u.frame.out_width || uint32_t(py) >= u.frame.out_height) continue;
        const float z = ao_view_z(ctx, v, px * s, py * s);
        if (std::isnan(z)) continue;
        const float dz = (z - z0) / z0 * u.sharpness;
        const float w = std::exp2(-float(r * r) * inv_2s2 - dz * dz);
        sum += w * ctx.fetch(kAoInput, glm::ivec2(px, py)).r;
        wsum += w;
      }
      ctx.store(kAoOut, 0, 0, x, y, glm::vec4(wsum > 0.0f ? sum / wsum : 1.0f));
    });
  }
};

// Half to full resolution: each full-resolution pixel from the four nearest half-resolution texels,
// bilinear weights times depth similarity (the texels' surfaces are those of their top-left pixels).
class AoUpsampleCS final : public ComputeShader {
 public:
  const char* name() const override { return "ao.upsample"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {70, 9, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const BlurUniforms& u = ctx.res->u<BlurUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const AoFrame& f = u.frame;
    for_group_pixels(ctx, f.width, f.height, [&](uint32_t x, uint32_t y) {
      const float z0 = ao_view_z(ctx, v, int(x), int(y));
      if (std::isnan(z0)) {
        ctx.store(kAoOut, 0, 0, x, y, glm::vec4(1.0f));
        return;
      }
      // Half-resolution texel i covers full-resolution pixels 2i, 2i + 1; its centre is at 2i + 0.5.
      const float hx = (float(x) - 0.5f) * 0.5f, hy = (float(y) - 0.5f) * 0.5f;
      const int ix = int(std::floor(hx)), iy = int(std::floor(hy));
      const float fx = hx - float(ix), fy = hy - float(iy);
      const int w1 = int((f.width + 1) / 2) - 1, h1 = int((f.height + 1) / 2) - 1;
      float sum = 0.0f, wsum = 0.0f, nearest = 1.0f, best = -1.0f;
      for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 2; ++i) {
          const int tx = std::clamp(ix + i, 0, w1), ty = std::clamp(iy + j, 0, h1);
          const float z = ao_view_z(ctx, v, tx * 2, ty * 2);
          if (std::isnan(z)) continue;
          const float a = ctx.fetch(kAoInput, glm::ivec2(tx, ty)).r;
          const float bil = (i ? fx : 1.0f - fx) * (j ? fy : 1.0f - fy);
          const float dz = (z - z0) / z0 * u.sharpness;
          const float w = bil * std::exp2(-dz * dz);
          if (w > best) best = w, nearest = a;
          sum += w * a;
          wsum += w;
        }
      ctx.store(kAoOut, 0, 0, x, y, glm::vec4(wsum > 1e-6f ? sum / wsum : nearest));
    });
  }
};

const AoBlurCS* blur_cs() {
  static const AoBlurCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const AoUpsampleCS* upsample_cs() {
  static const AoUpsampleCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shaders_registered = (blur_cs(), upsample_cs(), true);

}  // namespace

void add_ao_blur_pass(FrameBuild& f, const std::string& name, const AoTargets& t, const AoCommon& c) {
  if (t.raw == t.ao) return;
  const bool blur = c.blur_radius > 0;
  const RenderGraph::Handle tmp = blur ? [&] {
    TextureDesc d = f.texture(name + ".tmp", Format::R16F);
    d.width = t.frame.out_width;
    d.height = t.frame.out_height;
    return f.graph.create_texture(d);
  }() : -1;
  struct Data {
    AoTargets t;
    RenderGraph::Handle tmp = -1;
    AoCommon c;
    ResourceId view = kNoResource;
  };
  f.graph.add_pass<Data>(
      name, PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.t = t;
        d.tmp = tmp;
        d.c = c;
        d.view = f.view_buffer;
        b.read(t.depth);
        b.read(t.raw);
        if (tmp >= 0) {
          b.write(tmp);
          b.read(tmp);
        }
        if (t.frame.scale > 1 && blur) b.write(t.raw);
        b.write(t.ao);
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        auto run = [&](const ComputeShader* cs, const BlurUniforms& u, RenderGraph::Handle in, RenderGraph::Handle out,
                       uint32_t w, uint32_t h) {
          DispatchCommand cmd;
          cmd.cs = cs;
          cmd.groups = ao_groups(w, h);
          cmd.bindings.set_uniforms(u);
          cmd.bindings.view = d.view;
          cmd.bindings.textures[kAoDepth] = ctx(d.t.depth);
          cmd.bindings.samplers[kAoDepth] = nearest_clamp_sampler();
          cmd.bindings.textures[kAoInput] = ctx(in);
          cmd.bindings.samplers[kAoInput] = nearest_clamp_sampler();
          cmd.rw_textures[kAoOut] = ctx(out);
          dev.dispatch(cmd);
          dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
        };
        BlurUniforms u;
        u.frame = d.t.frame;
        u.radius = d.c.blur_radius;
        u.sharpness = d.c.sharpness;
        const uint32_t w = d.t.frame.out_width, h = d.t.frame.out_height;
        const bool half = d.t.frame.scale > 1;
        RenderGraph::Handle src = d.t.raw;
        if (d.tmp >= 0) {
          u.dx = 1, u.dy = 0;
          run(blur_cs(), u, d.t.raw, d.tmp, w, h);
          u.dx = 0, u.dy = 1;
          run(blur_cs(), u, d.tmp, half ? d.t.raw : d.t.ao, w, h);
          src = d.t.raw;
        }
        if (half) run(upsample_cs(), u, src, d.t.ao, d.t.frame.width, d.t.frame.height);
      });
}

void AoEffect::build(FrameBuild& f) {
  targets_ = make_ao_targets(f, name(), common_);
  struct Data {
    const ComputeShader* cs = nullptr;
    std::vector<uint8_t> uniforms;
    AoTargets t;
    std::vector<std::pair<int, RenderGraph::Handle>> inputs;  // extra textures by binding
    ResourceId view = kNoResource;
  };
  f.graph.add_pass<Data>(
      name(), PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.cs = shader();
        d.uniforms = uniforms(f, targets_.frame);
        d.t = targets_;
        d.view = f.view_buffer;
        for (const auto& [binding, board_name] : optional_inputs()) {
          const RenderGraph::Handle h = f.board.find(board_name);
          if (h < 0) continue;
          d.inputs.push_back({binding, h});
          b.read(h);
        }
        b.read(targets_.depth);
        b.read(targets_.normals);
        b.write(targets_.raw);
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = d.cs;
        cmd.groups = ao_groups(d.t.frame.out_width, d.t.frame.out_height);
        cmd.bindings.uniforms = d.uniforms;
        cmd.bindings.view = d.view;
        auto bind = [&](int binding, RenderGraph::Handle h) {
          cmd.bindings.textures[binding] = ctx(h);
          cmd.bindings.samplers[binding] = nearest_clamp_sampler();
        };
        bind(kAoDepth, d.t.depth);
        bind(kAoNormals, d.t.normals);
        for (const auto& [binding, h] : d.inputs) bind(binding, h);
        cmd.rw_textures[kAoOut] = ctx(d.t.raw);
        dev.dispatch(cmd);
        dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
  final_pass_ = targets_.raw == targets_.ao ? name() : blur_pass();
  add_ao_blur_pass(f, blur_pass(), targets_, common_);
  f.board.put("ao", targets_.ao);
}

std::optional<EffectReference> ao_reference(const ReferenceContext& ctx, const std::string& effect, const std::string& pass,
                                            RenderGraph::Handle ao_h, float radius_m, uint32_t spp) {
  const Texture& depth = ctx.dev.texture(ctx.graph.physical(ctx.board.get("depth")));
  const Texture& normals = ctx.dev.texture(ctx.graph.physical(ctx.board.get("normals")));
  const Texture& ao = ctx.dev.texture(ctx.graph.physical(ao_h));
  const uint32_t W = ctx.in.width, H = ctx.in.height;
  const size_t n = size_t(W) * H;
  std::vector<glm::vec3> positions(n), world_normals(n);
  std::vector<float> min_offsets(n, 0.0f);
  std::vector<uint8_t> mask(n, 0);
  std::vector<float> result(n);
  const ViewUniforms& v = ctx.view;
  // The same surface the effect saw: depth through the inverse projection, the published normal.
  for (uint32_t y = 0; y < H; ++y)
    for (uint32_t x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x;
      result[i] = ao.load(0, 0, x, y).r;
      const float d = depth.load_depth(x, y, 0);
      if (is_background(v, d)) continue;
      const glm::vec3 pv = view_position(v, float(x) + 0.5f, float(y) + 0.5f, d);
      positions[i] = glm::vec3(v.inv_view * glm::vec4(pv, 1.0f));
      // The point can lie below its surface by the depth's rounding: half an ulp of the stored depth
      // through d(view distance)/d(depth) = B / (depth + A)^2, along the ray (|p| / distance). Twice that
      // keeps the reference's rays from starting inside the surface, however far it is.
      const float ulp = depth.format() == Format::D24S8 ? 1.0f / 16777215.0f : std::nextafter(d, 2.0f) - d;
      const float slope = std::abs(v.proj[3][2] / ((d + v.proj[2][2]) * (d + v.proj[2][2])));
      const float dist = std::max(-pv.z, 1e-6f);
      min_offsets[i] = 2.0f * 0.5f * ulp * slope * glm::length(pv) / dist;
      world_normals[i] = decode_normal(ctx.board.normal_encoding, normals.load(0, 0, x, y, 0));
      mask[i] = 1;
    }
  RtaoOptions opt;
  opt.radius_m = radius_m;
  opt.spp = spp;
  const RayTracedScene rts(ctx.scene, ctx.in.scene, opt);
  EffectReference r;
  r.effect = effect;
  r.pass = pass;
  r.width = W;
  r.height = H;
  r.image = ray_traced_ao(rts, positions, world_normals, mask, opt, nullptr, &min_offsets);
  r.error = {{"reference_spp", spp}, {"radius_m", radius_m}};
  if (std::count(mask.begin(), mask.end(), 1) == 0) {
    r.error["pixels"] = 0;
    return r;
  }
  const ImageErrors e = compare_images({W, H, result.data()}, {W, H, r.image.data()}, mask, 1.0);
  // PSNR is infinite for identical images: JSON has no infinity, so it is null then.
  if (std::isfinite(e.psnr_db)) r.error["psnr_db"] = e.psnr_db;
  else r.error["psnr_db"] = nullptr;
  r.error["ssim"] = e.ssim;
  r.error["mean_abs"] = e.mean_abs;
  r.error["mean_signed"] = e.mean_signed;
  r.error["pixels"] = e.pixels;
  return r;
}

}  // namespace tessera
