// dof.method=scatter: one instanced draw of a 6-vertex quad per half-resolution pixel (instance =
// pixel). The vertex shader reads the pixel's CoC; a pixel whose |CoC| is at most
// dof.scatter_threshold_px collapses to a zero-area triangle pair (culled at setup), the others become
// a quad of the CoC's radius (in half-resolution pixels) carrying the 2x2 box colour and the weight
// 1 / (pi r^2), so each splat adds its colour once over its disc. The fragment shader cuts the disc
// (the bokeh's shape: a round aperture) and blending adds (colour x weight, weight) into a
// half-resolution RGBA16F target. dof_scatter_resolve mixes the splats with the pixels that were not
// splatted (weight 1 each): (sum + c0 w0) / (sum_w + w0). The splats are not depth-sorted: a far splat
// bleeds over a sharp foreground, the classic artefact of plain scatter.
#include <algorithm>
#include <cmath>

#include "post_common.h"
#include "sim/common.h"
#include "workloads/post.h"

namespace tessera {

namespace {

struct ScatterUniforms {
  uint32_t width = 0, height = 0, half_w = 0, half_h = 0;
  float threshold_px = 4.0f;
  uint32_t pad[3] = {0, 0, 0};
};

class BokehVS final : public VertexShader {
 public:
  const char* name() const override { return "dof.bokeh_vs"; }
  int varying_count() const override { return 6; }
  ShaderCost cost() const override { return {40, 5, 6, 0}; }
  void run(const ShaderResources& res, const VertexInput& in, VertexOutput& out) const override {
    const ScatterUniforms& u = res.u<ScatterUniforms>();
    const uint32_t sx = in.instance_index % u.half_w, sy = in.instance_index / u.half_w;
    const Texture& coc_t = *res.textures[1];
    const Texture& hdr = *res.textures[0];
    const float coc = coc_t.load(0, 0, std::min(2 * sx, u.width - 1), std::min(2 * sy, u.height - 1)).r;
    const float r = std::abs(coc) * 0.5f;  // half-resolution pixels
    for (int i = 0; i < kMaxVaryings; ++i) out.varyings[i] = 0.0f;
    if (!(std::abs(coc) > u.threshold_px)) {
      out.clip = glm::vec4(-2.0f, -2.0f, 0.0f, 1.0f);  // every vertex the same point: zero area, culled
      return;
    }
    glm::vec3 c(0.0f);
    for (uint32_t j = 0; j < 2; ++j)
      for (uint32_t i = 0; i < 2; ++i) c += glm::vec3(hdr.load(0, 0, std::min(2 * sx + i, u.width - 1), std::min(2 * sy + j, u.height - 1)));
    c *= 0.25f;
    // Two triangles (0,1,2), (2,1,3) of the corners (-1,-1), (1,-1), (-1,1), (1,1).
    static const int corner[6] = {0, 1, 2, 2, 1, 3};
    const int k = corner[in.vertex_index % 6];
    const float ex = (k & 1) ? 1.0f : -1.0f, ey = (k & 2) ? 1.0f : -1.0f;
    const float extent = r + 0.5f;  // covers every pixel centre the disc reaches
    const float px = float(sx) + 0.5f + ex * extent, py = float(sy) + 0.5f + ey * extent;
    out.clip = glm::vec4(px / float(u.half_w) * 2.0f - 1.0f, 1.0f - py / float(u.half_h) * 2.0f, 0.0f, 1.0f);
    const float w = 1.0f / (3.14159265f * std::max(r, 0.5f) * std::max(r, 0.5f));
    out.varyings[0] = c.r * w;
    out.varyings[1] = c.g * w;
    out.varyings[2] = c.b * w;
    out.varyings[3] = w;
    out.varyings[4] = ex * extent / std::max(r, 0.5f);  // disc coordinates: |(u, v)| <= 1 inside
    out.varyings[5] = ey * extent / std::max(r, 0.5f);
  }
};

class BokehFS final : public FragmentShader {
 public:
  const char* name() const override { return "dof.bokeh_fs"; }
  ShaderCost cost() const override { return {8, 0, 6, 0}; }
  bool may_discard() const override { return true; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) {
      const glm::vec2 d = q.vary2(4, lane);
      if (glm::dot(d, d) > 1.0f) q.discarded |= 1u << lane;
      q.color[0][lane] = q.vary4(0, lane);
    }
  }
};

struct ResolveUniforms {
  ScatterUniforms s;
};

class ResolveCS final : public ComputeShader {
 public:
  const char* name() const override { return "dof.scatter_resolve"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {20, 3, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const ScatterUniforms& u = ctx.res->u<ScatterUniforms>();
    for_post_pixels(ctx, u.width, u.height, [&](uint32_t x, uint32_t y) {
      const glm::vec4 c0 = ctx.fetch(0, glm::ivec2(x, y));
      const float coc = std::abs(ctx.fetch(1, glm::ivec2(int(x) & ~1, int(y) & ~1)).r);
      const glm::vec2 uv((float(x) + 0.5f) / float(u.width), (float(y) + 0.5f) / float(u.height));
      const glm::vec4 s = ctx.sample_lod(2, uv, 0.0f);
      const float w0 = coc > u.threshold_px ? 0.0f : 1.0f;
      const float wsum = s.a + w0;
      const glm::vec3 r = wsum > 1e-6f ? (glm::vec3(s) + glm::vec3(c0) * w0) / wsum : glm::vec3(c0);
      ctx.store(0, 0, 0, x, y, glm::vec4(r, c0.a));
    });
  }
};

template <class T> const T* registered_shader(const T* s) {
  register_shader(s);
  return s;
}
const BokehVS* bokeh_vs() { static const BokehVS* s = registered_shader(new BokehVS()); return s; }
const BokehFS* bokeh_fs() { static const BokehFS* s = registered_shader(new BokehFS()); return s; }
const ResolveCS* resolve_cs() { static const ResolveCS* s = registered_shader(new ResolveCS()); return s; }
const bool shaders_registered = (bokeh_vs(), bokeh_fs(), resolve_cs(), true);

}  // namespace

// `uniforms` is the DofUniforms of dof.cpp: width, height, half_w, half_h lead it; the threshold is
// read by name below.
void add_dof_scatter(FrameBuild& f, RenderGraph::Handle hdr, RenderGraph::Handle coc, RenderGraph::Handle out,
                     const void* uniforms, size_t uniform_bytes) {
  (void)uniform_bytes;
  struct Lead {
    uint32_t width, height, half_w, half_h;
    float focal_mm, fstop, focus_mm, px_per_mm, max_coc_px, scatter_threshold_px;
  };
  Lead l;
  std::memcpy(&l, uniforms, sizeof l);
  ScatterUniforms u;
  u.width = l.width;
  u.height = l.height;
  u.half_w = l.half_w;
  u.half_h = l.half_h;
  u.threshold_px = l.scatter_threshold_px;
  TextureDesc d = f.texture("dof.scatter", Format::RGBA16F);
  d.width = u.half_w;
  d.height = u.half_h;
  const RenderGraph::Handle splats = f.graph.create_texture(d);
  struct Data {
    RenderGraph::Handle hdr = -1, coc = -1, out = -1, splats = -1;
    ScatterUniforms u;
  };
  f.graph.add_pass<Data>(
      "dof_scatter", PassKind::Geometry,
      [&](RenderGraph::Builder& b, Data& dd) {
        dd.hdr = hdr;
        dd.coc = coc;
        dd.u = u;
        b.read(hdr);
        b.read(coc);
        RenderGraph::Attachment a;
        a.texture = splats;
        a.load = LoadOp::Clear;
        a.clear_color = glm::vec4(0.0f);
        b.attach(a);
      },
      [](const Data& dd, Device& dev, const RenderGraph::Context& ctx) {
        DrawCommand cmd;
        cmd.pipeline.vs = bokeh_vs();
        cmd.pipeline.fs = bokeh_fs();
        cmd.pipeline.raster.cull = CullMode::None;
        cmd.pipeline.depth_stencil.depth_test = false;
        cmd.pipeline.depth_stencil.depth_write = false;
        BlendTarget& bt = cmd.pipeline.blend[0];
        bt.enable = true;
        bt.src_color = bt.dst_color = bt.src_alpha = bt.dst_alpha = BlendFactor::One;
        cmd.count = 6;
        cmd.instance_count = dd.u.half_w * dd.u.half_h;
        cmd.bindings.set_uniforms(dd.u);
        cmd.bindings.textures[0] = ctx(dd.hdr);
        cmd.bindings.samplers[0] = nearest_clamp_sampler();
        cmd.bindings.textures[1] = ctx(dd.coc);
        cmd.bindings.samplers[1] = nearest_clamp_sampler();
        cmd.label = "dof_scatter";
        dev.draw(cmd);
      });
  f.graph.add_pass<Data>(
      "dof_scatter_resolve", PassKind::Compute,
      [&](RenderGraph::Builder& b, Data& dd) {
        dd.hdr = hdr;
        dd.coc = coc;
        dd.out = out;
        dd.splats = splats;
        dd.u = u;
        b.read(hdr);
        b.read(coc);
        b.read(splats);
        b.write(out);
      },
      [](const Data& dd, Device& dev, const RenderGraph::Context& ctx) {
        DispatchCommand cmd;
        cmd.cs = resolve_cs();
        cmd.groups = post_groups(dd.u.width, dd.u.height);
        cmd.bindings.set_uniforms(dd.u);
        cmd.bindings.textures[0] = ctx(dd.hdr);
        cmd.bindings.samplers[0] = nearest_clamp_sampler();
        cmd.bindings.textures[1] = ctx(dd.coc);
        cmd.bindings.samplers[1] = nearest_clamp_sampler();
        cmd.bindings.textures[2] = ctx(dd.splats);
        cmd.bindings.samplers[2] = linear_clamp_sampler(MipFilter::Nearest);
        cmd.rw_textures[0] = ctx(dd.out);
        dev.dispatch(cmd);
        dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
      });
}

}  // namespace tessera
