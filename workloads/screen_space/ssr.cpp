// Effect "ssr": screen-space reflections. Per pixel with geometry (depth, the published normals' RT1
// with roughness, gbuffer.albedo_metallic): below `roughness_cutoff` one mirror ray; above it, with
// `glossy=on`, `rays` GGX-importance-sampled directions (Walter et al. 2007, alpha = roughness^2, half
// vectors reflected about the view vector, weighted by N.L as Karis' prefiltering does), otherwise no
// reflection. Each ray is traced in screen space (ss_trace.h: `tracer=hiz|linear`) from the surface
// (offset along its normal by 0.2% of its distance, against depth rounding); a hit's radiance is the lit
// `hdr` at the hit pixel, faded towards `fallback` within `edge_fade` of the screen border; a miss (off
// screen, past max_steps or max_distance_m, a back face) gives the fallback (none: black; sky: the
// constant `sky_color`). The term (`reflection`, RGBA16F: rgb = reflected radiance, a = the share of
// ray weight that hit) is composited into `hdr` by the surface's split-sum specular weight F0 A + B
// (Karis' analytic fit, F0 = mix(0.04, albedo, metallic)) in pass `ssr_composite`.
//
// The Hi-Z pyramid: `hiz` when published, else built here (pass `hiz`). Counters of the `ssr` pass:
// rays, ray_steps, ray_hits.
//
// Reference (--reference): Embree traces each pixel's same rays (same directions and weights) from the
// same surface point over the whole scene, off-screen and occluded parts included, unbounded in length;
// hit points are shaded with the material model and the direct lights that reach them (unshadowed, as
// the rasterized frame), plus emissive and the ambient term; escaping rays get the same fallback.
// error_vs_reference (in ssr_composite) compares the reflected radiance after the frame's tone map over
// the pixels that cast rays, with the relative MSE in linear HDR and `energy_recovered`: the share of
// the reference's specular-weighted reflected luminance that SSR's term carries.
#include <algorithm>
#include <cmath>

#include "analysis/ground_truth/rtao.h"
#include "analysis/ground_truth/surface_hits.h"
#include "sim/common.h"
#include "ss_lighting.h"
#include "workloads/shading.h"

namespace tessera {

namespace {

struct SsrUniforms {
  SsFrame frame;
  float roughness_cutoff = 0.3f;
  uint32_t glossy = 0;
  uint32_t rays = 1;
  uint32_t sky = 0;            // fallback: 0 none, 1 sky
  glm::vec4 sky_color{0.0f};
  float edge_fade = 0.05f;     // fraction of min(W, H)
  float pad[3] = {0.0f, 0.0f, 0.0f};
};

struct SsrRay {
  glm::vec3 dir;  // view space, unit
  float weight;
};

// Duff et al. 2017's branchless orthonormal basis around a unit n.
void basis(glm::vec3 n, glm::vec3& t, glm::vec3& b) {
  const float sign = std::copysign(1.0f, n.z);
  const float a = -1.0f / (sign + n.z);
  const float c = n.x * n.y * a;
  t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x);
  b = glm::vec3(c, sign + n.y * n.y * a, -n.y);
}

// The rays of pixel `pixel` (the effect and its reference share them). Returns the count.
uint32_t ssr_rays(const SsrUniforms& u, const SsSurface& s, uint32_t pixel, SsrRay* out) {
  const glm::vec3 V = glm::normalize(-s.pos);
  if (s.roughness < u.roughness_cutoff) {
    const glm::vec3 R = glm::reflect(-V, s.n);
    if (glm::dot(R, s.n) <= 0.0f) return 0;
    out[0] = {glm::normalize(R), 1.0f};
    return 1;
  }
  if (!u.glossy) return 0;
  const float alpha = s.roughness * s.roughness;
  glm::vec3 t, b;
  basis(s.n, t, b);
  uint32_t n = 0;
  for (uint32_t i = 0; i < u.rays; ++i) {
    // GGX distribution of normals: cos^2 theta_h = (1 - u2) / (1 + (alpha^2 - 1) u2).
    const float u1 = ss_hash01(pixel, i, 0), u2 = ss_hash01(pixel, i, 1);
    const float phi = 6.28318530718f * u1;
    const float c2 = (1.0f - u2) / (1.0f + (alpha * alpha - 1.0f) * u2);
    const float ct = std::sqrt(std::max(0.0f, c2)), st = std::sqrt(std::max(0.0f, 1.0f - c2));
    const glm::vec3 H = glm::normalize(st * std::cos(phi) * t + st * std::sin(phi) * b + ct * s.n);
    const glm::vec3 L = glm::reflect(-V, H);
    const float nl = glm::dot(s.n, L);
    if (nl <= 0.0f) continue;  // below the surface: no contribution
    out[n++] = {glm::normalize(L), nl};
  }
  return n;
}

constexpr uint32_t kMaxRays = 64;

float edge_fade(const SsrUniforms& u, glm::ivec2 p) {
  if (u.edge_fade <= 0.0f) return 1.0f;
  const float W = float(u.frame.width), H = float(u.frame.height);
  const float e = std::min({float(p.x) + 0.5f, W - float(p.x) - 0.5f, float(p.y) + 0.5f, H - float(p.y) - 0.5f});
  return std::clamp(e / (u.edge_fade * std::min(W, H)), 0.0f, 1.0f);
}

class SsrCS final : public ComputeShader {
 public:
  const char* name() const override { return "ssr.trace"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {80 + 40 + 16 * 128, 4, 0, 0}; }
  // A wave runs as long as its longest ray: the ALU of a ray is costed at its step cap.
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(SsrUniforms)) return cost();
    SsrUniforms u;
    std::memcpy(&u, uniforms.data(), sizeof u);
    const uint32_t per_step = u.frame.tracer == uint32_t(Tracer::Hiz) ? 24 : 12;
    const uint32_t rays = u.glossy ? u.rays : 1;
    return {80 + rays * (40 + per_step * u.frame.trace.max_steps), 4, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const SsrUniforms& u = ctx.res->u<SsrUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const glm::vec3 fallback = u.sky ? glm::vec3(u.sky_color) : glm::vec3(0.0f);
    const uint32_t x0 = ctx.group_id.x * 8, y0 = ctx.group_id.y * 8;
    SsrRay rays[kMaxRays];
    const uint32_t sc = u.frame.scale;
    for (uint32_t y = y0; y < std::min(y0 + 8, u.frame.out_height); ++y)
      for (uint32_t x = x0; x < std::min(x0 + 8, u.frame.out_width); ++x) {
        SsSurface s;
        // At half resolution a traced pixel takes the surface (and rays) of its top-left pixel.
        if (!ss_surface(ctx, v, u.frame, int(x * sc), int(y * sc), s)) {
          ctx.store(kSsOut, 0, 0, x, y, glm::vec4(0.0f));
          continue;
        }
        const uint32_t n = ssr_rays(u, s, y * sc * u.frame.width + x * sc, rays);
        const glm::vec3 origin = s.pos + s.n * (0.002f * -s.pos.z);
        glm::vec3 sum(0.0f);
        float wsum = 0.0f, hit_w = 0.0f;
        for (uint32_t i = 0; i < n; ++i) {
          const TraceHit h = ss_trace(ctx, v, u.frame, origin, rays[i].dir);
          glm::vec3 L = fallback;
          if (h.hit) {
            const float fade = edge_fade(u, h.pixel);
            L = fade * glm::vec3(ctx.fetch(kSsHdr, h.pixel)) + (1.0f - fade) * fallback;
            hit_w += rays[i].weight * fade;
          }
          sum += rays[i].weight * L;
          wsum += rays[i].weight;
        }
        ctx.store(kSsOut, 0, 0, x, y, wsum > 0.0f ? glm::vec4(sum / wsum, hit_w / wsum) : glm::vec4(0.0f));
      }
  }
};

const SsrCS* ssr_cs() {
  static const SsrCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shader_registered = (ssr_cs(), true);

glm::vec3 parse_color(const std::string& s, const std::string& key) {
  std::vector<float> c;
  size_t start = 0;
  while (true) {
    const size_t comma = s.find(',', start);
    c.push_back(parse_number(s.substr(start, comma == std::string::npos ? std::string::npos : comma - start), key, true));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  for (float x : c)
    if (!std::isfinite(x)) throw InputError(key + ": components must be finite, got '" + s + "'");
  if (c.size() == 1) return glm::vec3(c[0]);
  if (c.size() == 3) return glm::vec3(c[0], c[1], c[2]);
  throw InputError(key + ": expected one value or R,G,B, got '" + s + "'");
}

class Ssr final : public Effect {
 public:
  std::string name() const override { return "ssr"; }
  std::string description() const override {
    return "screen-space reflections: mirror or GGX rays traced against the depth buffer (Hi-Z or linear), "
           "composited into hdr by the specular weight";
  }
  std::vector<OptionSpec> options() const override {
    std::vector<OptionSpec> o = ss_trace_options("hiz", "128", "0.1", "20");
    o.push_back({"roughness_cutoff", "0.3", {}, "below this roughness a surface reflects one mirror ray, 0..1"});
    o.push_back({"glossy", "off", {"off", "on"},
                 "on: surfaces at or above the cutoff reflect `rays` GGX-sampled directions; off: no reflection there"});
    o.push_back({"rays", "4", {}, "rays per glossy pixel, 1..64"});
    o.push_back({"fallback", "none", {"none", "sky"}, "radiance of a ray that misses: none = black, sky = sky_color"});
    o.push_back({"sky_color", "0.03", {}, "the sky's constant radiance for fallback=sky: one value or R,G,B"});
    o.push_back({"edge_fade", "0.05", {}, "hits within this fraction of the image's smaller side from the border fade to "
                                          "the fallback, 0..0.5 (0: no fade)"});
    return o;
  }
  void configure(const std::map<std::string, std::string>& v) override {
    parse_ss_trace(v, "ssr", u_.frame);
    u_.roughness_cutoff = parse_number(v.at("roughness_cutoff"), "ssr.roughness_cutoff", true);
    if (u_.roughness_cutoff > 1.0f) throw InputError("ssr.roughness_cutoff: must be in 0..1, got '" + v.at("roughness_cutoff") + "'");
    u_.glossy = v.at("glossy") == "on" ? 1 : 0;
    u_.rays = parse_count(v.at("rays"), "ssr.rays", 1, kMaxRays);
    u_.sky = v.at("fallback") == "sky" ? 1 : 0;
    u_.sky_color = glm::vec4(parse_color(v.at("sky_color"), "ssr.sky_color"), 0.0f);
    u_.edge_fade = parse_number(v.at("edge_fade"), "ssr.edge_fade", true);
    if (u_.edge_fade > 0.5f) throw InputError("ssr.edge_fade: must be in 0..0.5, got '" + v.at("edge_fade") + "'");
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
    term_ = f.graph.create_texture(f.texture("reflection", Format::RGBA16F));
    const RenderGraph::Handle traced = add_trace_pass(f, "ssr", "reflection_half", ssr_cs(), u_.frame, uniform_bytes(u_), term_, pyramid);
    if (traced != term_) add_rgb_upsample_pass(f, "ssr_upsample", traced, term_, 16.0f, u_.frame);
    add_composite_pass(f, "ssr_composite", term_, CompositeWeight::Specular, u_.frame);
  }

  std::optional<EffectReference> reference(const ReferenceContext& ctx, uint32_t spp) override {
    (void)spp;  // the same rays as the effect's distribution: its own count
    const ReferenceSurfaces rs = reference_surfaces(ctx);
    const uint32_t W = rs.width, H = rs.height;
    const size_t n = size_t(W) * H;
    RtaoOptions opt;
    const RayTracedScene rts(ctx.scene, ctx.in.scene, opt);
    const SceneSurfaces surfaces(ctx.scene, ctx.in.scene);
    const HitLights lights(ctx.in.lights, ctx.in.scene);
    const glm::vec3 fallback = u_.sky ? glm::vec3(u_.sky_color) : glm::vec3(0.0f);
    const glm::mat3 to_world(ctx.view.inv_view);
    std::vector<float> ref(3 * n, 0.0f);
    std::vector<uint8_t> mask(n, 0);
    std::vector<glm::vec3> weight(n, glm::vec3(0.0f));
    tbb_for_rows(H, [&](uint32_t y) {
      SsrRay rays[kMaxRays];
      for (uint32_t x = 0; x < W; ++x) {
        const size_t i = size_t(y) * W + x;
        if (!rs.mask[i]) continue;
        const SsSurface& s = rs.view_space[i];
        const uint32_t k = ssr_rays(u_, s, uint32_t(i), rays);
        if (k == 0) continue;
        mask[i] = 1;
        weight[i] = ss_specular_weight(s, glm::normalize(-s.pos));
        const float offset = std::max(rts.origin_offset_m(rs.pos_world[i], opt), 2.0f * rs.min_offset_m[i]);
        const glm::vec3 origin = rs.pos_world[i] + rs.n_world[i] * offset;
        glm::vec3 sum(0.0f);
        float wsum = 0.0f;
        for (uint32_t j = 0; j < k; ++j) {
          const glm::vec3 dir = glm::normalize(to_world * rays[j].dir);
          RtHit hit;
          glm::vec3 L = fallback;
          if (rts.intersect(origin, dir, INFINITY, hit)) L = shade_hit(surfaces.at(hit, dir), -dir, lights, ctx.ambient);
          sum += rays[j].weight * L;
          wsum += rays[j].weight;
        }
        const glm::vec3 r = sum / wsum;
        for (int c = 0; c < 3; ++c) ref[3 * i + size_t(c)] = r[c];
      }
    });
    const Texture& term = ctx.dev.texture(ctx.graph.physical(term_));
    const std::vector<float> test = read_rgb(term);
    EffectReference r;
    r.effect = "ssr";
    r.pass = "ssr_composite";
    r.width = W;
    r.height = H;
    r.channels = 3;
    r.image = ref;
    r.error = compare_rgb_display(test, ref, W, H, mask, ctx.exposure);
    double e_ssr = 0.0, e_ref = 0.0;
    auto luma = [](glm::vec3 c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; };
    for (size_t i = 0; i < n; ++i) {
      if (!mask[i]) continue;
      e_ssr += luma(weight[i] * glm::vec3(test[3 * i], test[3 * i + 1], test[3 * i + 2]));
      e_ref += luma(weight[i] * glm::vec3(ref[3 * i], ref[3 * i + 1], ref[3 * i + 2]));
    }
    if (e_ref > 0.0) r.error["energy_recovered"] = e_ssr / e_ref;
    else r.error["energy_recovered"] = nullptr;
    r.error["reference_spp"] = u_.glossy ? u_.rays : 1;
    return r;
  }

 private:
  SsrUniforms u_;
  RenderGraph::Handle term_ = -1;
};

const bool registered = (register_effect("ssr", [] { return std::make_unique<Ssr>(); }), true);

}  // namespace

}  // namespace tessera
