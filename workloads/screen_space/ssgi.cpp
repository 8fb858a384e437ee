// Effect "ssgi": one bounce of diffuse indirect light from short screen-space rays. Per pixel with
// geometry, `rays` cosine-distributed directions around the normal (Malley's method on a hashed
// sample) are traced in screen space (ss_trace.h, Hi-Z by default) up to max_distance_m; a hit's
// radiance is the lit `hdr` at the hit pixel, a miss gives nothing (the lighting's ambient term stands
// for light from afar). With cosine-distributed rays the mean of the hit radiances is E / pi, E the
// irradiance, so the outgoing diffuse radiance is albedo x that mean. The raw mean (`indirect_raw`) is
// denoised by a depth-aware separable bilateral blur (`ssgi_denoise` -> `indirect`) and added to
// `hdr` weighted by albedo x (1 - metallic) in `ssgi_composite`.
//
// Reference (--reference): at each pixel's same surface point and normal, `reference_spp` (32)
// cosine-weighted rays (ray_traced_ao's stratified sequence) traced by Embree over the whole scene,
// unbounded; hit points are shaded as ssr's reference does (direct lights that reach them, unshadowed,
// emissive, ambient); misses add nothing. error_vs_reference (in ssgi_composite) compares `indirect`
// with it after the frame's tone map, with the relative MSE in linear HDR and `energy_recovered` (the
// share of the reference's albedo-weighted indirect luminance that SSGI's term carries).
#include <algorithm>
#include <cmath>

#include "analysis/ground_truth/rtao.h"
#include "analysis/ground_truth/surface_hits.h"
#include "sim/common.h"
#include "ss_lighting.h"
#include "workloads/shading.h"

namespace tessera {

namespace {

struct SsgiUniforms {
  SsFrame frame;
  uint32_t rays = 4;
  uint32_t pad[3] = {0, 0, 0};
};

// Cosine-distributed unit direction around n from two uniform numbers (Malley: a uniform disk point
// lifted to the hemisphere).
glm::vec3 cosine_dir(glm::vec3 n, float u1, float u2) {
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float c = n.x * n.y * a;
  const glm::vec3 t(1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x), b(c, sign + n.y * n.y * a, -n.y);
  const float r = std::sqrt(u1), phi = 6.28318530718f * u2;
  return glm::normalize(r * std::cos(phi) * t + r * std::sin(phi) * b + std::sqrt(std::max(0.0f, 1.0f - u1)) * n);
}

class SsgiCS final : public ComputeShader {
 public:
  const char* name() const override { return "ssgi.trace"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {80 + 4 * (40 + 24 * 32), 4, 0, 0}; }
  // A wave runs as long as its longest ray: the ALU of a ray is costed at its step cap.
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(SsgiUniforms)) return cost();
    SsgiUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    const uint32_t per_step = u.frame.tracer == uint32_t(Tracer::Hiz) ? 24 : 12;
    return {80 + u.rays * (40 + per_step * u.frame.trace.max_steps), 4, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const SsgiUniforms& u = ctx.res->u<SsgiUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
    const uint32_t sc = u.frame.scale;
    for (uint32_t y = y0; y < std::min(y0 + 8, u.frame.out_height); ++y)
      for (uint32_t x = x0; x < std::min(x0 + 8, u.frame.out_width); ++x) {
        SsSurface s;
        // At half resolution a traced pixel takes the surface (and rays) of its top-left pixel.
        if (!ss_surface(ctx, v, u.frame, int(x * sc), int(y * sc), s)) {
          ctx.store(kSsOut, 0, 0, x, y, glm::vec4(0.0f));
          continue;
        }
        const uint32_t pixel = y * sc * u.frame.width + x * sc;
        const glm::vec3 origin = s.pos + s.n * (0.002f * -s.pos.z);
        glm::vec3 sum(0.0f);
        uint32_t hits = 0;
        for (uint32_t i = 0; i < u.rays; ++i) {
          const glm::vec3 dir = cosine_dir(s.n, ss_hash01(pixel, i, 2), ss_hash01(pixel, i, 3));
          const TraceHit h = ss_trace(ctx, v, u.frame, origin, dir);
          if (!h.hit) continue;
          sum += glm::vec3(ctx.fetch(kSsHdr, h.pixel));
          ++hits;
        }
        ctx.store(kSsOut, 0, 0, x, y, glm::vec4(sum / float(u.rays), float(hits) / float(u.rays)));
      }
  }
};

const SsgiCS* ssgi_cs() {
  static const SsgiCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shader_registered = (ssgi_cs(), true);

class Ssgi final : public Effect {
 public:
  std::string name() const override { return "ssgi"; }
  std::string description() const override {
    return "screen-space one-bounce diffuse GI: cosine rays traced against the depth buffer (Hi-Z), denoised, "
           "added to hdr by albedo";
  }
  std::vector<OptionSpec> options() const override {
    std::vector<OptionSpec> o = ss_trace_options("hiz", "48", "0.3", "3");
    o.push_back({"rays", "4", {}, "cosine-distributed rays per pixel, 1..64"});
    o.push_back({"denoise_radius", "6", {}, "radius in pixels of the bilateral denoise, 0..16 (0: none)"});
    o.push_back({"denoise_sharpness", "16", {}, "depth sensitivity of the denoise (as the AO blur's sharpness)"});
    o.push_back({"reference_spp", "32", {}, "rays per pixel of the --reference one-bounce path tracing, 1..4096 (unbounded "
                                            "closest-hit rays with shading cost far more than AO's short occlusion rays, "
                                            "so reference.spp does not apply)"});
    return o;
  }
  void configure(const std::map<std::string, std::string>& v) override {
    parse_ss_trace(v, "ssgi", u_.frame);
    u_.rays = parse_count(v.at("rays"), "ssgi.rays", 1, 64);
    radius_ = parse_count(v.at("denoise_radius"), "ssgi.denoise_radius", 0, 16);
    sharpness_ = parse_number(v.at("denoise_sharpness"), "ssgi.denoise_sharpness", true);
    reference_spp_ = parse_count(v.at("reference_spp"), "ssgi.reference_spp", 1, 4096);
  }
  Stage stage() const override { return Stage::ScreenSpaceLighting; }
  std::vector<std::string> reads() const override { return {"depth", "normals", "gbuffer.albedo_metallic", "hdr"}; }
  std::vector<std::string> optional_reads() const override { return {"hiz"}; }
  std::vector<std::string> writes() const override { return {"hdr"}; }
  bool has_reference() const override { return true; }

  void build(FrameBuild& f) override {
    const bool hiz = u_.frame.tracer == uint32_t(Tracer::Hiz);
    const RenderGraph::Handle pyramid = hiz ? ensure_hiz(f) : -1;
    u_.frame = ss_frame(f, u_.frame, pyramid);
    raw_ = f.graph.create_texture(f.texture("indirect_raw", Format::RGBA16F));
    term_ = radius_ > 0 ? f.graph.create_texture(f.texture("indirect", Format::RGBA16F)) : raw_;
    const RenderGraph::Handle traced = add_trace_pass(f, "ssgi", "indirect_half", ssgi_cs(), u_.frame, uniform_bytes(u_), raw_, pyramid);
    if (traced != raw_) add_rgb_upsample_pass(f, "ssgi_upsample", traced, raw_, sharpness_ > 0.0f ? sharpness_ : 16.0f, u_.frame);
    if (radius_ > 0) add_rgb_blur_pass(f, "ssgi_denoise", raw_, term_, radius_, sharpness_, u_.frame);
    add_composite_pass(f, "ssgi_composite", term_, CompositeWeight::Diffuse, u_.frame);
  }

  std::optional<EffectReference> reference(const ReferenceContext& ctx, uint32_t) override {
    const uint32_t spp = reference_spp_;
    const ReferenceSurfaces rs = reference_surfaces(ctx);
    const uint32_t W = rs.width, H = rs.height;
    const size_t n = size_t(W) * H;
    RtaoOptions opt;
    const RayTracedScene rts(ctx.scene, ctx.in.scene, opt);
    const SceneSurfaces surfaces(ctx.scene, ctx.in.scene);
    const HitLights lights(ctx.in.lights, ctx.in.scene);
    std::vector<float> ref(3 * n, 0.0f);
    tbb_for_rows(H, [&](uint32_t y) {
      for (uint32_t x = 0; x < W; ++x) {
        const size_t i = size_t(y) * W + x;
        if (!rs.mask[i]) continue;
        const glm::vec3 nw = rs.n_world[i];
        const float offset = std::max(rts.origin_offset_m(rs.pos_world[i], opt), 2.0f * rs.min_offset_m[i]);
        const glm::vec3 origin = rs.pos_world[i] + nw * offset;
        glm::vec3 sum(0.0f);
        for (uint32_t j = 0; j < spp; ++j) {
          const glm::vec3 dir = rtao_direction(nw, 0, i, j);
          RtHit hit;
          if (rts.intersect(origin, dir, INFINITY, hit)) sum += shade_hit(surfaces.at(hit, dir), -dir, lights, ctx.ambient);
        }
        const glm::vec3 r = sum / float(spp);
        for (int c = 0; c < 3; ++c) ref[3 * i + size_t(c)] = r[c];
      }
    });
    const std::vector<float> test = read_rgb(ctx.dev.texture(ctx.graph.physical(term_)));
    EffectReference r;
    r.effect = "ssgi";
    r.pass = "ssgi_composite";
    r.width = W;
    r.height = H;
    r.channels = 3;
    r.image = ref;
    r.error = compare_rgb_display(test, ref, W, H, rs.mask, ctx.exposure);
    double e_ssgi = 0.0, e_ref = 0.0;
    auto luma = [](glm::vec3 c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; };
    for (size_t i = 0; i < n; ++i) {
      if (!rs.mask[i]) continue;
      const glm::vec3 w = ss_diffuse_weight(rs.view_space[i]);
      e_ssgi += luma(w * glm::vec3(test[3 * i], test[3 * i + 1], test[3 * i + 2]));
      e_ref += luma(w * glm::vec3(ref[3 * i], ref[3 * i + 1], ref[3 * i + 2]));
    }
    if (e_ref > 0.0) r.error["energy_recovered"] = e_ssgi / e_ref;
    else r.error["energy_recovered"] = nullptr;
    r.error["reference_spp"] = spp;
    return r;
  }

 private:
  SsgiUniforms u_;
  uint32_t radius_ = 6;
  float sharpness_ = 16.0f;
  uint32_t reference_spp_ = 32;
  RenderGraph::Handle raw_ = -1, term_ = -1;
};

const bool registered = (register_effect("ssgi", [] { return std::make_unique<Ssgi>(); }), true);

}  // namespace

}  // namespace tessera
