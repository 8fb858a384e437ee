// Effect "dof": depth of field from a thin lens (Potmesil & Chakravarty 1981). Circle of confusion on
// the sensor C = A f (z - S1) / (z (S1 - f)), A = f / N: signed (negative in front of the focus plane,
// the near field; positive behind it, the far field), in pixels through the sensor's 24 mm height
// (36 x 24 mm; the focal length follows the camera's vertical field of view, f = 12 mm / tan(fovy / 2),
// unless dof.focal_mm is given), clamped to dof.max_coc_px. z is the view distance from the depth in
// closed form (view_distance: exact for standard and reversed-Z). Passes:
//  - dof_coc: the CoC (px) and view distance per pixel (RG16F);
//  - gather (dof_gather): each pixel gathers dof.samples taps on a golden-angle spiral out to the
//    largest CoC; a tap contributes where its own disc covers the pixel (smoothstep(r - 0.5, r + 0.5,
//    |CoC|)), and a tap behind the pixel may not spread further than twice the pixel's own CoC, so a
//    sharp foreground is not covered by the blurred background while the blurred near field spreads
//    over what lies behind it (the scatter-as-gather rule);
//  - separable (dof_separable): the same rule along horizontal then vertical lines at half resolution,
//    then a full-resolution composite that mixes the sharp and blurred colour by the CoC (and the near
//    field's coverage);
//  - scatter (dof_scatter, a geometry pass): every half-resolution pixel whose |CoC| exceeds
//    dof.scatter_threshold_px is splatted as a disc-shaped (bokeh) quad of its CoC's size, additively with
//    its weight in alpha, into a half-resolution RGBA16F target; the remaining pixels keep the gather
//    result of small CoC (dof_scatter_resolve normalises and composites).
#include <algorithm>
#include <cmath>

#include "post_common.h"
#include "sim/common.h"
#include "workloads/post.h"

namespace tessera {

float thin_lens_coc_mm(float focal_mm, float fstop, float focus_mm, float z_mm) {
  const float A = focal_mm / fstop;
  return A * focal_mm * (z_mm - focus_mm) / (z_mm * (focus_mm - focal_mm));
}

namespace {

struct DofUniforms {
  uint32_t width = 0, height = 0, half_w = 0, half_h = 0;
  float focal_mm = 50.0f, fstop = 2.8f, focus_mm = 5000.0f, px_per_mm = 45.0f;
  float max_coc_px = 24.0f, scatter_threshold_px = 4.0f;
  uint32_t samples = 48;
  int32_t dx = 1, dy = 0;
  uint32_t pad[3] = {0, 0, 0};
};

enum : int { kColor = 0, kCoc = 1, kDepth = 2, kAux = 3 };
enum : int { kOut = 0, kOut2 = 1 };

float smoothstep01(float e0, float e1, float x) {
  const float t = std::clamp((x - e0) / (e1 - e0), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

class CocCS final : public ComputeShader {
 public:
  const char* name() const override { return "dof.coc"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {16, 1, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const DofUniforms& u = ctx.res->u<DofUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    for_post_pixels(ctx, u.width, u.height, [&](uint32_t x, uint32_t y) {
      const float depth = ctx.fetch(kDepth, glm::ivec2(x, y)).r;
      float z_m = is_background(v, depth) ? v.zfar : view_distance(v, depth);
      if (!(z_m > 1e-6f)) z_m = 1e-6f;  // at the eye: the near CoC tends to infinity, clamped below
      const float c = thin_lens_coc_mm(u.focal_mm, u.fstop, u.focus_mm, z_m * 1000.0f) * u.px_per_mm;
      ctx.store(kOut, 0, 0, x, y, glm::vec4(std::clamp(c, -u.max_coc_px, u.max_coc_px), z_m, 0.0f, 0.0f));
    });
  }
};

// The scatter-as-gather rule: how much a tap at distance r with CoC `coc_s` at distance z_s contributes
// to a pixel with CoC size `size0` at distance z0.
float tap_weight(float r, float coc_s, float z_s, float size0, float z0) {
  float size = std::abs(coc_s);
  if (z_s > z0) size = std::min(size, size0 * 2.0f);
  return smoothstep01(r - 0.5f, r + 0.5f, size);
}

class GatherCS final : public ComputeShader {
 public:
  const char* name() const override { return "dof.gather"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {20 + 14 * 48, 2 + 2 * 48, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(DofUniforms)) return cost();
    DofUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    return {20 + 14 * u.samples, 2 + 2 * u.samples, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const DofUniforms& u = ctx.res->u<DofUniforms>();
    constexpr float golden = 2.39996323f;
    for_post_pixels(ctx, u.width, u.height, [&](uint32_t x, uint32_t y) {
      const glm::vec4 c0 = ctx.fetch(kColor, glm::ivec2(x, y));
      const glm::vec4 cz0 = ctx.fetch(kCoc, glm::ivec2(x, y));
      const float size0 = std::abs(cz0.r), z0 = cz0.g;
      glm::vec3 sum(c0);
      float tot = 1.0f;
      for (uint32_t k = 1; k <= u.samples; ++k) {
        const float r = u.max_coc_px * std::sqrt(float(k) / float(u.samples));
        const float a = golden * float(k);
        const int sx = int(std::floor(float(x) + 0.5f + r * std::cos(a))), sy = int(std::floor(float(y) + 0.5f + r * std::sin(a)));
        const int cx = std::clamp(sx, 0, int(u.width) - 1), cy = std::clamp(sy, 0, int(u.height) - 1);
        const glm::vec4 cz = ctx.fetch(kCoc, glm::ivec2(cx, cy));
        const glm::vec3 c(ctx.fetch(kColor, glm::ivec2(cx, cy)));
        const float m = tap_weight(r, cz.r, cz.g, size0, z0);
        sum += glm::mix(sum / tot, c, m);
        tot += 1.0f;
      }
      ctx.store(kOut, 0, 0, x, y, glm::vec4(sum / tot, c0.a));
    });
  }
};

// Separable, step 1: half-resolution colour and CoC/distance (the top-left pixel's CoC of each 2x2,
// the box average of its colour).
class HalfCS final : public ComputeShader {
 public:
  const char* name() const override { return "dof.downsample"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {20, 5, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const DofUniforms& u = ctx.res->u<DofUniforms>();
    for_post_pixels(ctx, u.half_w, u.half_h, [&](uint32_t x, uint32_t y) {
      glm::vec3 c(0.0f);
      for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 2; ++i)
          c += glm::vec3(ctx.fetch(kColor, glm::ivec2(std::min(2 * x + i, u.width - 1), std::min(2 * y + j, u.height - 1))));
      ctx.store(kOut, 0, 0, x, y, glm::vec4(c * 0.25f, 1.0f));
      const glm::vec4 cz = ctx.fetch(kCoc, glm::ivec2(2 * x, 2 * y));
      ctx.store(kOut2, 0, 0, x, y, glm::vec4(cz.r * 0.5f, cz.g, 0.0f, 0.0f));  // CoC in half-resolution pixels
    });
  }
};

// Separable, steps 2 and 3: one direction of the gather rule at half resolution; alpha carries the
// near field's coverage (the largest weight of a tap in front of the pixel), for the composite.
class LineCS final : public ComputeShader {
 public:
  const char* name() const override { return "dof.line"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {20 + 12 * 25, 2 + 2 * 25, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(DofUniforms)) return cost();
    DofUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    const uint32_t taps = 2 * uint32_t(std::ceil(u.max_coc_px * 0.5f)) + 1;
    return {20 + 12 * taps, 2 + 2 * taps, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const DofUniforms& u = ctx.res->u<DofUniforms>();
    const int R = int(std::ceil(u.max_coc_px * 0.5f));
    for_post_pixels(ctx, u.half_w, u.half_h, [&](uint32_t x, uint32_t y) {
      const glm::vec4 c0 = ctx.fetch(kColor, glm::ivec2(x, y));
      const glm::vec4 cz0 = ctx.fetch(kCoc, glm::ivec2(x, y));
      glm::vec3 sum(0.0f);
      float wsum = 0.0f, near = u.dy ? c0.a : 0.0f;
      for (int r = -R; r <= R; ++r) {
        const int px = std::clamp(int(x) + r * u.dx, 0, int(u.half_w) - 1), py = std::clamp(int(y) + r * u.dy, 0, int(u.half_h) - 1);
        const glm::vec4 cz = ctx.fetch(kCoc, glm::ivec2(px, py));
        const glm::vec4 c = ctx.fetch(kColor, glm::ivec2(px, py));
        // A tap covers the pixel when its CoC reaches it; its weight spreads its colour over its disc's
        // width (1 / size), so a large disc does not outweigh a small one.
        const float w = r == 0 ? 1.0f : tap_weight(float(std::abs(r)), cz.r, cz.g, std::abs(cz0.r), cz0.g);
        const float area = 1.0f / std::max(1.0f, std::abs(cz.r));
        sum += glm::vec3(c) * (w * area);
        wsum += w * area;
        if (r != 0 && cz.g < cz0.g && cz.r < 0.0f) near = std::max(near, w);
      }
      ctx.store(kOut, 0, 0, x, y, glm::vec4(sum / wsum, near));
    });
  }
};

// Separable, step 4: full resolution, sharp colour mixed with the blurred half-resolution colour by
// the pixel's own CoC (fully blurred from 2 px) or the near field's coverage.
class CompositeCS final : public ComputeShader {
 public:
  const char* name() const override { return "dof.composite"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {24, 3, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const DofUniforms& u = ctx.res->u<DofUniforms>();
    for_post_pixels(ctx, u.width, u.height, [&](uint32_t x, uint32_t y) {
      const glm::vec4 sharp = ctx.fetch(kColor, glm::ivec2(x, y));
      const float coc = std::abs(ctx.fetch(kCoc, glm::ivec2(x, y)).r);
      const glm::vec2 uv((float(x) + 0.5f) / float(u.width), (float(y) + 0.5f) / float(u.height));
      const glm::vec4 blur = ctx.sample_lod(kAux, uv, 0.0f);
      const float t = std::max(smoothstep01(0.5f, 2.0f, coc), std::clamp(blur.a, 0.0f, 1.0f));
      ctx.store(kOut, 0, 0, x, y, glm::vec4(glm::mix(glm::vec3(sharp), glm::vec3(blur), t), sharp.a));
    });
  }
};

template <class T> const T* registered_shader(const T* s) {
  register_shader(s);
  return s;
}
const CocCS* coc_cs() { static const CocCS* s = registered_shader(new CocCS()); return s; }
const GatherCS* gather_cs() { static const GatherCS* s = registered_shader(new GatherCS()); return s; }
const HalfCS* half_cs() { static const HalfCS* s = registered_shader(new HalfCS()); return s; }
const LineCS* line_cs() { static const LineCS* s = registered_shader(new LineCS()); return s; }
const CompositeCS* composite_cs() { static const CompositeCS* s = registered_shader(new CompositeCS()); return s; }
const bool shaders_registered = (coc_cs(), gather_cs(), half_cs(), line_cs(), composite_cs(), true);

void run(Device& dev, const ComputeShader* cs, const DofUniforms& u, ResourceId view, std::initializer_list<std::pair<int, ResourceId>> tex,
         std::initializer_list<std::pair<int, ResourceId>> out, uint32_t w, uint32_t h, bool linear_aux = false) {
  DispatchCommand cmd;
  cmd.cs = cs;
  cmd.groups = post_groups(w, h);
  cmd.bindings.set_uniforms(u);
  cmd.bindings.view = view;
  for (const auto& [b, id] : tex) {
    cmd.bindings.textures[b] = id;
    cmd.bindings.samplers[b] = linear_aux && b == kAux ? linear_clamp_sampler(MipFilter::Nearest) : nearest_clamp_sampler();
  }
  for (const auto& [b, id] : out) cmd.rw_textures[b] = id;
  dev.dispatch(cmd);
  dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
}

class Dof final : public Effect {
 public:
  std::string name() const override { return "dof"; }
  std::string description() const override {
    return "depth of field: thin-lens CoC (f-stop, focus distance, focal length from fovy on 36x24 mm), gather, "
           "separable half-resolution or bokeh scatter; near and far fields";
  }
  std::vector<OptionSpec> options() const override {
    return {{"method", "gather", {"gather", "separable", "scatter"},
             "gather: golden-angle spiral of taps per pixel; separable: horizontal + vertical at half resolution; "
             "scatter: a bokeh quad per half-resolution pixel above scatter_threshold_px (geometry pass)"},
            {"fstop", "2.8", {}, "aperture f-number N (> 0)"},
            {"focus_m", "5", {}, "focus distance in metres (beyond the focal length)"},
            {"focal_mm", "auto", {}, "focal length in mm; auto: from the camera's vertical field of view on a 24 mm high sensor"},
            {"max_coc_px", "24", {}, "largest CoC radius in pixels, 1..64"},
            {"samples", "48", {}, "gather: taps per pixel, 8..256"},
            {"scatter_threshold_px", "4", {}, "scatter: pixels with a larger |CoC| are splatted"}};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    const std::string m = v.at("method");
    method_ = m == "gather" ? 0 : m == "separable" ? 1 : 2;
    u_.fstop = parse_number(v.at("fstop"), "dof.fstop");
    focus_m_ = parse_number(v.at("focus_m"), "dof.focus_m");
    focal_auto_ = v.at("focal_mm") == "auto";
    if (!focal_auto_) u_.focal_mm = parse_number(v.at("focal_mm"), "dof.focal_mm");
    u_.max_coc_px = float(parse_count(v.at("max_coc_px"), "dof.max_coc_px", 1, 64));
    u_.samples = parse_count(v.at("samples"), "dof.samples", 8, 256);
    u_.scatter_threshold_px = parse_number(v.at("scatter_threshold_px"), "dof.scatter_threshold_px", true);
  }
  Stage stage() const override { return Stage::DepthOfField; }
  std::vector<std::string> reads() const override { return {"hdr", "depth"}; }
  std::vector<std::string> writes() const override { return {"hdr"}; }
  void build(FrameBuild& f) override;

 private:
  int method_ = 0;
  float focus_m_ = 5.0f;
  bool focal_auto_ = true;
  DofUniforms u_;
};

}  // namespace

// The scatter method's passes (dof_scatter.cpp).
void add_dof_scatter(FrameBuild& f, RenderGraph::Handle hdr, RenderGraph::Handle coc, RenderGraph::Handle out,
                     const void* uniforms, size_t uniform_bytes);

namespace {

void Dof::build(FrameBuild& f) {
  sanitise_hdr(f);
  const RenderGraph::Handle hdr = f.board.get("hdr");
  const RenderGraph::Handle depth = f.board.get("depth");
  DofUniforms u = u_;
  u.width = f.in.width;
  u.height = f.in.height;
  u.half_w = std::max(1u, u.width / 2);
  u.half_h = std::max(1u, u.height / 2);
  const float tan_half = std::tan(glm::radians(f.in.camera.fovy_deg) * 0.5f);
  if (focal_auto_) u.focal_mm = 12.0f / tan_half;
  u.focus_mm = focus_m_ * 1000.0f;
  if (!(u.focus_mm > u.focal_mm))
    throw InputError("--set dof.focus_m: the focus distance (" + std::to_string(focus_m_) + " m) must exceed the focal length (" +
                     std::to_string(u.focal_mm) + " mm)");
  u.px_per_mm = float(u.height) / 24.0f;
  if (f.graph.texture_desc(depth).samples > 1) throw InputError("--effects dof: needs single-sampled depth (msaa=1)");

  const RenderGraph::Handle coc = f.graph.create_texture(f.texture("dof.coc", Format::RG16F));
  const RenderGraph::Handle out = f.graph.create_texture(f.texture("hdr", Format::RGBA16F));
  struct Data {
    RenderGraph::Handle hdr = -1, depth = -1, coc = -1, out = -1, half = -1, half_coc = -1, tmp = -1;
    DofUniforms u;
    ResourceId view = kNoResource;
  };
  f.graph.add_pass<Data>(
      "dof_coc", PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& d) {
        d.depth = depth;
        d.coc = coc;
        d.u = u;
        d.view = f.view_buffer;
        b.read(depth);
        b.write(coc);
      },
      [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
        run(dev, coc_cs(), d.u, d.view, {{kDepth, ctx(d.depth)}}, {{kOut, ctx(d.coc)}}, d.u.width, d.u.height);
      });
  if (method_ == 0) {
    f.graph.add_pass<Data>(
        "dof_gather", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& d) {
          d.hdr = hdr;
          d.coc = coc;
          d.out = out;
          d.u = u;
          b.read(hdr);
          b.read(coc);
          b.write(out);
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          run(dev, gather_cs(), d.u, kNoResource, {{kColor, ctx(d.hdr)}, {kCoc, ctx(d.coc)}}, {{kOut, ctx(d.out)}}, d.u.width,
              d.u.height);
        });
  } else if (method_ == 1) {
    auto half_tex = [&](const char* name, Format fmt) {
      TextureDesc t = f.texture(name, fmt);
      t.width = u.half_w;
      t.height = u.half_h;
      return f.graph.create_texture(t);
    };
    const RenderGraph::Handle half = half_tex("dof.half", Format::RGBA16F), half_coc = half_tex("dof.half_coc", Format::RG16F),
                              tmp = half_tex("dof.blur", Format::RGBA16F);
    f.graph.add_pass<Data>(
        "dof_separable", PassKind::Compute,
        [&](RenderGraph::Builder& b, Data& d) {
          d.hdr = hdr;
          d.coc = coc;
          d.out = out;
          d.half = half;
          d.half_coc = half_coc;
          d.tmp = tmp;
          d.u = u;
          b.read(hdr);
          b.read(coc);
          b.write(half);
          b.write(half_coc);
          b.read(half);
          b.read(half_coc);
          b.write(tmp);
          b.read(tmp);
          b.write(half);
          b.write(out);
        },
        [](const Data& d, Device& dev, const RenderGraph::Context& ctx) {
          DofUniforms u = d.u;
          run(dev, half_cs(), u, kNoResource, {{kColor, ctx(d.hdr)}, {kCoc, ctx(d.coc)}}, {{kOut, ctx(d.half)}, {kOut2, ctx(d.half_coc)}},
              u.half_w, u.half_h);
          u.dx = 1, u.dy = 0;
          run(dev, line_cs(), u, kNoResource, {{kColor, ctx(d.half)}, {kCoc, ctx(d.half_coc)}}, {{kOut, ctx(d.tmp)}}, u.half_w, u.half_h);
          u.dx = 0, u.dy = 1;
          run(dev, line_cs(), u, kNoResource, {{kColor, ctx(d.tmp)}, {kCoc, ctx(d.half_coc)}}, {{kOut, ctx(d.half)}}, u.half_w, u.half_h);
          run(dev, composite_cs(), u, kNoResource, {{kColor, ctx(d.hdr)}, {kCoc, ctx(d.coc)}, {kAux, ctx(d.half)}}, {{kOut, ctx(d.out)}},
              u.width, u.height, true);
        });
  } else {
    add_dof_scatter(f, hdr, coc, out, &u, sizeof u);
  }
  publish_sanitised_hdr(f, out);
}

const bool registered = (register_effect("dof", [] { return std::make_unique<Dof>(); }), true);

}  // namespace

}  // namespace tessera
