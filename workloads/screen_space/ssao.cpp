// Effect "ssao": Crytek-style screen-space ambient occlusion (Mittring 2007) with the normal-oriented
// hemisphere kernel (Filion 2008; as in LearnOpenGL's SSAO chapter): N kernel points in the tangent
// hemisphere, scaled by lerp(0.1, 1, (i/N)^2) so they cluster near the surface, rotated per pixel by a
// 4x4 tile of random tangents. A kernel point occludes when the depth buffer's surface at its projection
// lies in front of it by more than `bias`, weighted by the range check smoothstep(0, 1, r / |z_p - z_s|).
// AO = 1 - occlusion / N, then the depth-aware bilateral blur (ao_common.h).
#include <cmath>
#include <cstring>

#include "ao_common.h"
#include "sim/common.h"

namespace tessera {

namespace {

constexpr uint32_t kMaxKernel = 64;

struct SsaoUniforms {
  AoFrame frame;
  glm::vec4 kernel[kMaxKernel];   // tangent space, z along the normal, length = scale
  glm::vec4 noise[16];            // 4x4 tile of rotation vectors in the tangent plane
  float radius = 0.5f, bias = 0.025f;
  uint32_t samples = 32, pad = 0;
};

class SsaoCS final : public ComputeShader {
 public:
  const char* name() const override { return "ssao.ao"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  // Surface reconstruction, normal decode and the TBN (~60 ops, 2 fetches); per kernel point its
  // rotation, projection, depth fetch, view z and range check (~40 ops, 1 fetch).
  ShaderCost cost() const override { return {60 + 40 * 32, 2 + 32, 0, 0}; }
  ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const override {
    if (uniforms.size() < sizeof(SsaoUniforms)) return cost();
    uint32_t n = 0;
    std::memcpy(&n, uniforms.data() + offsetof(SsaoUniforms, samples), 4);
    return {60 + 40 * n, 2 + n, 0, 0};
  }
  void run_group(ComputeContext& ctx) const override {
    const SsaoUniforms& u = ctx.res->u<SsaoUniforms>();
    const ViewUniforms& v = view_uniforms(*ctx.res);
    const AoFrame& f = u.frame;
    const uint32_t n = std::min(u.samples, kMaxKernel);
    for_group_pixels(ctx, f.out_width, f.out_height, [&](uint32_t x, uint32_t y) {
      glm::vec3 p, nrm;
      const int fx = int(x * f.scale), fy = int(y * f.scale);
      if (!ao_surface(ctx, v, f, fx, fy, p, nrm)) {
        ctx.store(kAoOut, 0, 0, x, y, glm::vec4(1.0f));
        return;
      }
      // Gram-Schmidt of the tile's random vector against the normal gives the tangent frame.
      const glm::vec3 rv(u.noise[(y % 4) * 4 + (x % 4)]);
      glm::vec3 t = rv - nrm * glm::dot(rv, nrm);
      const float tl = glm::length(t);
      t = tl > 1e-6f ? t / tl : (std::abs(nrm.x) < 0.9f ? glm::normalize(glm::cross(nrm, glm::vec3(1, 0, 0)))
                                                          : glm::normalize(glm::cross(nrm, glm::vec3(0, 1, 0))));
      const glm::vec3 b = glm::cross(nrm, t);
      float occlusion = 0.0f;
      for (uint32_t i = 0; i < n; ++i) {
        const glm::vec3 k(u.kernel[i]);
        const glm::vec3 s = p + (t * k.x + b * k.y + nrm * k.z) * u.radius;
        const glm::vec4 c = v.proj * glm::vec4(s, 1.0f);
        if (!(c.w > 0.0f)) continue;  // behind the camera: nothing on screen can occlude it
        const float sx = (c.x / c.w * 0.5f + 0.5f) * f.width, sy = (0.5f - c.y / c.w * 0.5f) * f.height;
        if (!(sx >= 0.0f && sy >= 0.0f && sx < float(f.width) && sy < float(f.height))) continue;
        const float zs = ao_view_z(ctx, v, int(sx), int(sy));
        if (std::isnan(zs)) continue;
        const float range = std::abs(p.z - zs) > 0.0f ? u.radius / std::abs(p.z - zs) : 1.0f;
        const float r = std::clamp(range, 0.0f, 1.0f);
        const float check = r * r * (3.0f - 2.0f * r);  // smoothstep(0, 1, range)
        if (zs >= s.z + u.bias) occlusion += check;
      }
      ctx.store(kAoOut, 0, 0, x, y, glm::vec4(1.0f - occlusion / float(n)));
    });
  }
};

const SsaoCS* ssao_cs() {
  static const SsaoCS cs;
  static const bool r = (register_shader(&cs), true);
  (void)r;
  return &cs;
}
const bool shaders_registered = (ssao_cs(), true);

class Ssao final : public AoEffect {
 public:
  std::string name() const override { return "ssao"; }
  std::string description() const override {
    return "screen-space AO: normal-oriented hemisphere kernel (Crytek/Filion), 4x4 rotation noise, range check, "
           "bilateral blur";
  }
  std::vector<OptionSpec> options() const override {
    return {{"samples", "32", {"16", "32", "64"}, "kernel points per pixel"},
            {"radius", "0.5", {}, "world-space radius of the hemisphere (m)"},
            {"bias", "0.025", {}, "depth a kernel point must be behind the surface to count as occluded (m)"},
            ao_resolution_option(), ao_blur_option("4"), ao_sharpness_option(), ao_format_option()};
  }
  void configure(const std::map<std::string, std::string>& v) override {
    common_ = parse_ao_common(v, "ssao");
    samples_ = uint32_t(std::stoul(v.at("samples")));
    radius_ = parse_number(v.at("radius"), "ssao.radius");
    bias_ = parse_number(v.at("bias"), "ssao.bias", true);
  }

 protected:
  const ComputeShader* shader() const override { return ssao_cs(); }
  float reference_radius_m() const override { return radius_; }
  std::vector<uint8_t> uniforms(const FrameBuild&, const AoFrame& frame) const override {
    SsaoUniforms u;
    u.frame = frame;
    u.radius = radius_;
    u.bias = bias_;
    u.samples = samples_;
    for (uint32_t i = 0; i < samples_; ++i) {
      // A point in the unit hemisphere (z >= 0.1 of its length, so none lies in the surface plane), then
      // scaled so most points lie near the centre.
      glm::vec3 k(ao_hash01(3 * i) * 2.0f - 1.0f, ao_hash01(3 * i + 1) * 2.0f - 1.0f, 0.1f + 0.9f * ao_hash01(3 * i + 2));
      k = glm::normalize(k) * ao_hash01(1000 + i);
      const float a = float(i) / float(samples_);
      k *= 0.1f + 0.9f * a * a;
      u.kernel[i] = glm::vec4(k, 0.0f);
    }
    for (uint32_t i = 0; i < 16; ++i)
      u.noise[i] = glm::vec4(ao_hash01(5000 + 2 * i) * 2.0f - 1.0f, ao_hash01(5001 + 2 * i) * 2.0f - 1.0f, 0.0f, 0.0f);
    return bytes_of(u);
  }

 private:
  uint32_t samples_ = 32;
  float radius_ = 0.5f, bias_ = 0.025f;
};

const bool registered = (register_effect("ssao", [] { return std::make_unique<Ssao>(); }), true);

}  // namespace

}  // namespace tessera
