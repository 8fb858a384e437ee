// Effect "bloom": light bleeding around bright pixels. A bright pass (threshold with a soft knee, as
// Unity's and Bevy's bloom) and a progressive downsample into the mips of one half-resolution texture
// (`bloom`, levels 1/2 .. 1/2^levels of the frame), then either
//  - jimenez (Jimenez 2014, Call of Duty: Advanced Warfare): the 13-tap downsample (five overlapping 2x2
//    boxes, centre box 1/2, corner boxes 1/8 each) with a Karis average (each box weighted by
//    1/(1 + luma)) on the first level against fireflies, and a 3x3 tent (1 2 1)/16 upsample accumulated
//    level by level from the smallest; or
//  - gaussian (the seed's form): 2x2 box downsamples, a separable Gaussian per level (sigma 2 texels of
//    that level, 9 taps), and the levels summed at full resolution;
// and added to `hdr` in place: hdr += intensity x (sum of the levels / levels), so a uniform bright
// image gets exactly intensity x its thresholded colour back.
#include <algorithm>
#include <cmath>

#include "post_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

struct BloomUniforms {
  uint32_t src_w = 0, src_h = 0, dst_w = 0, dst_h = 0;
  uint32_t src_level = 0, dst_level = 0;
  uint32_t karis = 0, bright = 0;  // first level: Karis average, bright pass
  float threshold = 1.0f, knee = 0.5f, intensity = 0.1f;
  uint32_t levels = 6;
  int32_t dx = 1, dy = 0;  // blur direction
  uint32_t pad[2] = {0, 0};
};

enum : int { kSrc = 0, kBloom = 1 };  // sampled bindings
enum : int { kOut = 0 };             // storage

glm::vec3 bright_pass(glm::vec3 c, float threshold, float knee) {
  const float brightness = std::max(c.r, std::max(c.g, c.b));
  float soft = std::clamp(brightness - threshold + knee, 0.0f, 2.0f * knee);
  soft = soft * soft / (4.0f * knee + 1e-4f);
  const float contribution = std::max(soft, brightness - threshold) / std::max(brightness, 1e-4f);
  return c * contribution;
}

// Stores into RGBA16F stay finite: a sum of large sanitised values must not overflow to Inf.
glm::vec4 half_finite(glm::vec3 c, float a = 1.0f) { return glm::vec4(glm::min(c, glm::vec3(65504.0f)), a); }

glm::vec2 texel_centre(uint32_t x, uint32_t y, uint32_t w, uint32_t h) {
  return {(float(x) + 0.5f) / float(w), (float(y) + 0.5f) / float(h)};
}

glm::vec3 tap(const ComputeContext& ctx, int b, glm::vec2 uv, glm::vec2 texel, int ox, int oy, float lod) {
  return glm::vec3(ctx.sample_lod(b, uv + glm::vec2(float(ox), float(oy)) * texel, lod));
}

// 13-tap downsample of `kSrc` (level src_level) into kOut level dst_level.
class Downsample13CS final : public ComputeShader {
 public:
  const char* name() const override { return "bloom.downsample13"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {80, 13, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const BloomUniforms& u = ctx.res->u<BloomUniforms>();
    const glm::vec2 texel(1.0f / float(u.src_w), 1.0f / float(u.src_h));
    const float lod = float(u.src_level);
    for_post_pixels(ctx, u.dst_w, u.dst_h, [&](uint32_t x, uint32_t y) {
      const glm::vec2 uv = texel_centre(x, y, u.dst_w, u.dst_h);
      auto t = [&](int ox, int oy) { return tap(ctx, kSrc, uv, texel, ox, oy, lod); };
      const glm::vec3 a = t(-2, -2), b = t(0, -2), c = t(2, -2), d = t(-1, -1), e = t(1, -1), f = t(-2, 0), g = t(0, 0),
                      h = t(2, 0), i = t(-1, 1), j = t(1, 1), k = t(-2, 2), l = t(0, 2), m = t(2, 2);
      const glm::vec3 box[5] = {(d + e + i + j) * 0.25f, (a + b + f + g) * 0.25f, (b + c + g + h) * 0.25f,
                                (f + g + k + l) * 0.25f, (g + h + l + m) * 0.25f};
      const float weight[5] = {0.5f, 0.125f, 0.125f, 0.125f, 0.125f};
      glm::vec3 sum(0.0f);
      float wsum = 0.0f;
      for (int n = 0; n < 5; ++n) {
        const float w = u.karis ? weight[n] / (1.0f + luminance(box[n])) : weight[n];
        sum += box[n] * w;
        wsum += w;
      }
      glm::vec3 r = sum / wsum;
      if (u.bright) r = bright_pass(r, u.threshold, u.knee);
      ctx.store(kOut, u.dst_level, 0, x, y, half_finite(r));
    });
  }
};

// 2x2 box downsample (one bilinear tap at the shared corner of the four source texels).
class DownsampleBoxCS final : public ComputeShader {
 public:
  const char* name() const override { return "bloom.downsample_box"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {20, 1, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const BloomUniforms& u = ctx.res->u<BloomUniforms>();
    for_post_pixels(ctx, u.dst_w, u.dst_h, [&](uint32_t x, uint32_t y) {
      glm::vec3 r(ctx.sample_lod(kSrc, texel_centre(x, y, u.dst_w, u.dst_h), float(u.src_level)));
      if (u.bright) r = bright_pass(r, u.threshold, u.knee);
      ctx.store(kOut, u.dst_level, 0, x, y, half_finite(r));
    });
  }
};

// One direction of the per-level Gaussian (sigma 2 texels, taps -4..4), kSrc level dst_level -> kOut.
class GaussianCS final : public ComputeShader {
 public:
  const char* name() const override { return "bloom.gaussian"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {40, 9, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const BloomUniforms& u = ctx.res->u<BloomUniforms>();
    float w[5], wsum = 0.0f;
    for (int r = 0; r <= 4; ++r) wsum += (w[r] = std::exp(-float(r * r) / 8.0f)) * (r ? 2.0f : 1.0f);
    for_post_pixels(ctx, u.dst_w, u.dst_h, [&](uint32_t x, uint32_t y) {
      glm::vec3 sum(0.0f);
      for (int r = -4; r <= 4; ++r) {
        const int px = std::clamp(int(x) + r * u.dx, 0, int(u.dst_w) - 1), py = std::clamp(int(y) + r * u.dy, 0, int(u.dst_h) - 1);
        sum += glm::vec3(ctx.fetch(kSrc, glm::ivec2(px, py), u.dst_level)) * w[std::abs(r)];
      }
      ctx.store(kOut, u.dst_level, 0, x, y, half_finite(sum / wsum));
    });
  }
};

glm::vec3 tent(const ComputeContext& ctx, int b, glm::vec2 uv, glm::vec2 texel, float lod) {
  glm::vec3 s(0.0f);
  for (int j = -1; j <= 1; ++j)
    for (int i = -1; i <= 1; ++i)
      s += tap(ctx, b, uv, texel, i, j, lod) * float((2 - std::abs(i)) * (2 - std::abs(j)));
  return s / 16.0f;
}

// Level dst_level += tent(level dst_level + 1), in place (each texel reads and writes only its own).
class UpsampleTentCS final : public ComputeShader {
 public:
  const char* name() const override { return "bloom.upsample_tent"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {50, 10, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const BloomUniforms& u = ctx.res->u<BloomUniforms>();
    const glm::vec2 texel(1.0f / float(u.dst_w), 1.0f / float(u.dst_h));
    for_post_pixels(ctx, u.dst_w, u.dst_h, [&](uint32_t x, uint32_t y) {
      const glm::vec3 low = tent(ctx, kBloom, texel_centre(x, y, u.dst_w, u.dst_h), texel, float(u.dst_level + 1));
      const glm::vec3 own(ctx.load(kOut, u.dst_level, 0, x, y));
      ctx.store(kOut, u.dst_level, 0, x, y, half_finite(own + low));
    });
  }
};

// hdr (storage, in place) += intensity x bloom / levels: jimenez from the accumulated level 0 through
// the tent, gaussian from every level bilinearly.
class CompositeCS final : public ComputeShader {
 public:
  explicit CompositeCS(bool tent) : tent_(tent) {}
  const char* name() const override { return tent_ ? "bloom.composite_tent" : "bloom.composite_levels"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return tent_ ? ShaderCost{50, 9, 0, 0} : ShaderCost{30, 6, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (tent_ || uniforms.size() < sizeof(BloomUniforms)) return cost();
    BloomUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    return {10 + 4 * u.levels, u.levels, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const BloomUniforms& u = ctx.res->u<BloomUniforms>();
    const glm::vec2 texel(1.0f / float(u.src_w), 1.0f / float(u.src_h));  // of bloom level 0
    for_post_pixels(ctx, u.dst_w, u.dst_h, [&](uint32_t x, uint32_t y) {
      const glm::vec2 uv = texel_centre(x, y, u.dst_w, u.dst_h);
      glm::vec3 b(0.0f);
      if (tent_) {
        b = tent(ctx, kBloom, uv, texel, 0.0f);
      } else {
        for (uint32_t l = 0; l < u.levels; ++l) b += glm::vec3(ctx.sample_lod(kBloom, uv, float(l)));
      }
      const glm::vec4 c = ctx.load(kOut, 0, 0, x, y);
      ctx.store(kOut, 0, 0, x, y, half_finite(glm::vec3(c) + b * (u.intensity / float(u.levels)), c.a));
    });
  }

 private:
  bool tent_;
};

template <class T> const T* registered_shader(const T* s) {
  register_shader(s);
  return s;
}
const Downsample13CS* down13_cs() { static const Downsample13CS* s = registered_shader(new Downsample13CS()); return s; }
const DownsampleBoxCS* down_box_cs() { static const DownsampleBoxCS* s = registered_shader(new DownsampleBoxCS()); return s; }
const GaussianCS* gaussian_cs() { static const GaussianCS* s = registered_shader(new GaussianCS()); return s; }
const UpsampleTentCS* upsample_cs() { static const UpsampleTentCS* s = registered_shader(new UpsampleTentCS()); return s; }
const CompositeCS* composite_cs(bool t) {
  static const CompositeCS* a = registered_shader(new CompositeCS(true));
  static const CompositeCS* b = registered_shader(new CompositeCS(false));
  return t ? a : b;
}
const bool shaders_registered = (down13_cs(), down_box_cs(), gaussian_cs(), upsample_cs(), composite_cs(true), true);

class Bloom final : public Effect {
 public:
  std::string name() const override { return "bloom"; }
  std::string description() const override {
    return "bloom: soft-knee bright pass, mip-chain downsample (jimenez 13-tap + Karis, or gaussian per level), "
           "tent upsample, added to hdr";
  }
  std::vector<OptionSpec> options() const override {
    return {{"filter", "jimenez", {"jimenez", "gaussian"},
             "jimenez: 13-tap downsample, Karis average on the first level, 3x3 tent upsample (Jimenez 2014); gaussian: "
             "box downsample and a separable Gaussian per level"},
            {"levels", "6", {}, "mip levels of the bloom texture, 1..8: 1/2 .. 1/2^levels of the frame"},
            {"threshold", "1", {}, "linear brightness (max of R, G, B) where bloom starts (>= 0)"},
            {"knee", "0.5", {}, "half-width of the soft transition around the threshold (> 0)"},
            {"intensity", "0.15", {}, "bloom added to hdr: hdr + intensity x mean of the levels (>= 0)"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    jimenez_ = v.at("filter") == "jimenez";
    levels_ = parse_count(v.at("levels"), "bloom.levels", 1, 8);
    threshold_ = parse_number(v.at("threshold"), "bloom.threshold", true);
    knee_ = parse_number(v.at("knee"), "bloom.knee");
    intensity_ = parse_number(v.at("intensity"), "bloom.intensity", true);
  }
  Stage stage() const override { return Stage::Bloom; }
  std::vector<std::string> reads() const override { return {"hdr"}; }
  std::vector<std::string> writes() const override { return {"hdr"}; }
  void build(FrameBuild& f) override {
    sanitise_hdr(f);
    const RenderGraph::Handle hdr = f.board.get("hdr");
    const uint32_t W = f.graph.texture_desc(hdr).width, H = f.graph.texture_desc(hdr).height;
    const uint32_t w0 = std::max(1u, W / 2), h0 = std::max(1u, H / 2);
    const uint32_t levels = std::min(levels_, full_mip_count(w0, h0));
    TextureDesc d = f.texture("bloom", Format::RGBA16F);
    d.width = w0;
    d.height = h0;
    d.mip_levels = levels;
    const RenderGraph::Handle bloom = f.graph.create_texture(d);
    const RenderGraph::Handle tmp = jimenez_ ? -1 : [&] {
      TextureDesc t = d;
      t.name = "bloom.blur";
      return f.graph.create_texture(t);
    }();
    BloomUniforms base;
    base.threshold = threshold_;
    base.knee = knee_;
    base.intensity = intensity_;
    base.levels = levels;
    struct Data {
      RenderGraph::Handle hdr = -1, bloom = -1, tmp = -1;
      BloomUniforms u;
      uint32_t W = 0, H = 0, w0 = 0, h0 = 0;
      bool jimenez = true;
    };
    auto fill = [&](Data& dd) {
      dd.hdr = hdr;
      dd.bloom = bloom;
      dd.tmp = tmp;
      dd.u = base;
      dd.W = W, dd.H = H, dd.w0 = w0, dd.h0 = h0;
      dd.jimenez = jimenez_;
    };
    auto dispatch = [](Device& dev, const ComputeShader* cs, const BloomUniforms& u, ResourceId src, ResourceId bloom_tex,
                       ResourceId out, uint32_t w, uint32_t h) {
      DispatchCommand cmd;
      cmd.cs = cs;
      cmd.groups = post_groups(w, h);
      cmd.bindings.set_uniforms(u);
      if (src != kNoResource) {
        cmd.bindings.textures[kSrc] = src;
        cmd.bindings.samplers[kSrc] = linear_clamp_sampler(MipFilter::Nearest);
      }
      if (bloom_tex != kNoResource) {
        cmd.bindings.textures[kBloom] = bloom_tex;
        cmd.bindings.samplers[kBloom] = linear_clamp_sampler(MipFilter::Nearest);
      }
      cmd.rw_textures[kOut] = out;
      dev.dispatch(cmd);
      dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
    };
    // Downsample chain: hdr -> level 0 (bright pass) -> level 1 -> ...
    f.graph.add_pass<Data>(
        "bloom_downsample", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& dd) {
          fill(dd);
          b.read(hdr);
          for (uint32_t l = 0; l < levels; ++l) {
            if (l > 0) b.read(bloom, {l - 1, 0});
            b.write(bloom, {l, 0});
          }
        },
        [dispatch](const Data& dd, Device& dev, const RenderGraph::Context& ctx) {
          const uint32_t levels = dd.u.levels;
          for (uint32_t l = 0; l < levels; ++l) {
            BloomUniforms u = dd.u;
            u.src_w = l ? mip_size(dd.w0, l - 1) : dd.W;
            u.src_h = l ? mip_size(dd.h0, l - 1) : dd.H;
            u.dst_w = mip_size(dd.w0, l);
            u.dst_h = mip_size(dd.h0, l);
            u.src_level = l ? l - 1 : 0;
            u.dst_level = l;
            u.karis = dd.jimenez && l == 0;
            u.bright = l == 0;
            const ResourceId src = l ? ctx(dd.bloom) : ctx(dd.hdr);
            dispatch(dev, dd.jimenez ? static_cast<const ComputeShader*>(down13_cs()) : down_box_cs(), u, src, kNoResource,
                     ctx(dd.bloom), u.dst_w, u.dst_h);
          }
        });
    if (jimenez_) {
      if (levels > 1)
        f.graph.add_pass<Data>(
            "bloom_upsample", PassKind::Compute,
            [&](RenderGraph::Builder& b, Data& dd) {
              fill(dd);
              for (uint32_t l = levels - 1; l-- > 0;) {
                b.read(bloom, {l + 1, 0});
                b.read(bloom, {l, 0});
                b.write(bloom, {l, 0});
              }
            },
            [dispatch](const Data& dd, Device& dev, const RenderGraph::Context& ctx) {
              for (uint32_t l = dd.u.levels - 1; l-- > 0;) {
                BloomUniforms u = dd.u;
                u.dst_w = mip_size(dd.w0, l);
                u.dst_h = mip_size(dd.h0, l);
                u.dst_level = l;
                dispatch(dev, upsample_cs(), u, kNoResource, ctx(dd.bloom), ctx(dd.bloom), u.dst_w, u.dst_h);
              }
            });
    } else {
      f.graph.add_pass<Data>(
          "bloom_blur", PassKind::Compute,
          [&](RenderGraph::Builder& b, Data& dd) {
            fill(dd);
            for (uint32_t l = 0; l < levels; ++l) {
              b.read(bloom, {l, 0});
              b.write(tmp, {l, 0});
              b.read(tmp, {l, 0});
              b.write(bloom, {l, 0});
            }
          },
          [dispatch](const Data& dd, Device& dev, const RenderGraph::Context& ctx) {
            for (uint32_t l = 0; l < dd.u.levels; ++l) {
              BloomUniforms u = dd.u;
              u.dst_w = mip_size(dd.w0, l);
              u.dst_h = mip_size(dd.h0, l);
              u.dst_level = l;
              u.dx = 1, u.dy = 0;
              dispatch(dev, gaussian_cs(), u, ctx(dd.bloom), kNoResource, ctx(dd.tmp), u.dst_w, u.dst_h);
              u.dx = 0, u.dy = 1;
              dispatch(dev, gaussian_cs(), u, ctx(dd.tmp), kNoResource, ctx(dd.bloom), u.dst_w, u.dst_h);
            }
          });
    }
    f.graph.add_pass<Data>(
        "bloom_composite", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& dd) {
          fill(dd);
          for (uint32_t l = 0; l < (jimenez_ ? 1u : levels); ++l) b.read(bloom, {l, 0});
          b.read(hdr);
          b.write(hdr);
        },
        [dispatch](const Data& dd, Device& dev, const RenderGraph::Context& ctx) {
          BloomUniforms u = dd.u;
          u.src_w = dd.w0;
          u.src_h = dd.h0;
          u.dst_w = dd.W;
          u.dst_h = dd.H;
          dispatch(dev, composite_cs(dd.jimenez), u, kNoResource, ctx(dd.bloom), ctx(dd.hdr), dd.W, dd.H);
        });
    publish_sanitised_hdr(f, hdr);
  }

 private:
  bool jimenez_ = true;
  uint32_t levels_ = 6;
  float threshold_ = 1.0f, knee_ = 0.5f, intensity_ = 0.15f;
};

const bool registered = (register_effect("bloom", [] { return std::make_unique<Bloom>(); }), true);

}  // namespace

}  // namespace tessera
