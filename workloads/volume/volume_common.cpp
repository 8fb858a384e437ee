#include "volume_common.h"

#include <algorithm>

#include "sim/common.h"
#include "sim/device.h"

namespace tessera {

float vol_hash01(uint32_t i) {
  i ^= i >> 16;
  i *= 0x7feb352du;
  i ^= i >> 15;
  i *= 0x846ca68bu;
  i ^= i >> 16;
  return float(i >> 8) * (1.0f / 16777216.0f);
}

GpuMedia pack_media(const Media& m) {
  GpuMedia g;
  g.fog_count = uint32_t(std::min<size_t>(m.fog.size(), kMaxFogLayers));
  for (uint32_t i = 0; i < g.fog_count; ++i) {
    const FogLayer& f = m.fog[i];
    g.fog[i].coeff = {f.sigma_a, f.sigma_s, f.g, f.height_falloff};
    g.fog[i].emission = glm::vec4(f.emission, f.base_height_m);
  }
  g.volume_count = uint32_t(std::min<size_t>(m.volumes.size(), kMaxVolumes));
  uint32_t slot = 0;
  for (uint32_t i = 0; i < g.volume_count; ++i) {
    const DensityVolume& v = m.volumes[i];
    GpuVolume& o = g.volume[i];
    if (v.shape == VolumeShape::Box) {
      o.a = glm::vec4(v.min, 0.0f);
      o.b = glm::vec4(v.max, 0.0f);
    } else {
      o.a = glm::vec4(v.center, 1.0f);
      o.b = glm::vec4(0.0f, 0.0f, 0.0f, v.radius);
    }
    const float mode = v.grid ? 2.0f : v.noise ? 1.0f : 0.0f;
    o.coeff = {v.sigma_a * v.density, v.sigma_s * v.density, v.g, mode};
    o.emission = glm::vec4(v.emission * v.density, v.noise_frequency);
    o.noise = {v.noise_octaves, v.noise_seed, v.grid ? slot++ : 0u, 0u};
  }
  return g;
}

float GridSampler::operator()(uint32_t slot, const GpuVolume& v, const glm::vec3& p) const {
  const glm::vec3 lo(v.a), hi(v.b);
  const glm::vec3 uvw = (p - lo) / (hi - lo);
  if (ctx) {
    const int b = kVolGrid0 + int(slot);
    if (!ctx->res->textures[b]) return 0.0f;
    return sample_3d(*ctx->res->textures[b], *ctx->res->samplers[b], uvw, 0.0f, *ctx->sampling).r;
  }
  if (!host || slot >= host->size()) return 0.0f;
  // Trilinear over voxel centres, clamped to the edge (as the 3D texture's sampler).
  const DenseGrid& g = *(*host)[slot];
  if (g.values.empty()) return 0.0f;
  const glm::vec3 c = uvw * glm::vec3(g.dims) - 0.5f;
  const glm::vec3 f = glm::floor(c);
  const glm::vec3 t = c - f;
  auto at = [&](int x, int y, int z) {
    x = std::clamp(x, 0, int(g.dims.x) - 1);
    y = std::clamp(y, 0, int(g.dims.y) - 1);
    z = std::clamp(z, 0, int(g.dims.z) - 1);
    return g.values[(size_t(z) * g.dims.y + size_t(y)) * g.dims.x + size_t(x)];
  };
  const glm::ivec3 i(f);
  float r = 0.0f;
  for (int k = 0; k < 8; ++k) {
    const int dx = k & 1, dy = (k >> 1) & 1, dz = k >> 2;
    const float w = (dx ? t.x : 1 - t.x) * (dy ? t.y : 1 - t.y) * (dz ? t.z : 1 - t.z);
    r += w * at(i.x + dx, i.y + dy, i.z + dz);
  }
  return r;
}

namespace {
inline bool inside(const GpuVolume& v, const glm::vec3& p) {
  if (v.a.w == 0.0f) return p.x >= v.a.x && p.y >= v.a.y && p.z >= v.a.z && p.x <= v.b.x && p.y <= v.b.y && p.z <= v.b.z;
  const glm::vec3 d = p - glm::vec3(v.a);
  return glm::dot(d, d) <= v.b.w * v.b.w;
}
inline bool clip(const GpuVolume& v, const glm::vec3& o, const glm::vec3& d, float& t0, float& t1) {
  return v.a.w == 0.0f ? ray_box(o, d, glm::vec3(v.a), glm::vec3(v.b), t0, t1)
                       : ray_sphere(o, d, glm::vec3(v.a), v.b.w, t0, t1);
}
// Density multiplier of a volume at p (inside it): 1, its noise, or its grid.
inline float volume_density(const GpuVolume& v, const glm::vec3& p, const GridSampler& grids) {
  if (v.coeff.w == 1.0f) {
    const float n = value_noise_fbm(p * v.emission.w, v.noise.x, v.noise.y);
    // Remapped so the field has empty gaps and dense cores (still within 0..1).
    return std::clamp((n - 0.35f) * 2.0f, 0.0f, 1.0f);
  }
  if (v.coeff.w == 2.0f) return std::max(0.0f, grids(v.noise.z, v, p));
  return 1.0f;
}
}  // namespace

MediumSample media_at(const GpuMedia& m, const glm::vec3& p, const GridSampler& grids) {
  MediumSample s;
  float g_sum = 0.0f;
  for (uint32_t i = 0; i < m.fog_count; ++i) {
    const GpuFog& f = m.fog[i];
    const float dens = f.coeff.w > 0.0f ? std::exp(-f.coeff.w * (p.y - f.emission.w)) : 1.0f;
    s.sigma_a += f.coeff.x * dens;
    s.sigma_s += f.coeff.y * dens;
    s.emission += glm::vec3(f.emission) * dens;
    g_sum += f.coeff.y * dens * f.coeff.z;
  }
  for (uint32_t i = 0; i < m.volume_count; ++i) {
    const GpuVolume& v = m.volume[i];
    if (!inside(v, p)) continue;
    const float dens = volume_density(v, p, grids);
    s.sigma_a += v.coeff.x * dens;
    s.sigma_s += v.coeff.y * dens;
    s.emission += glm::vec3(v.emission) * dens;
    g_sum += v.coeff.y * dens * v.coeff.z;
  }
  s.g = s.sigma_s > 0.0f ? g_sum / s.sigma_s : 0.0f;
  return s;
}

uint32_t media_segments(const GpuMedia& m, const glm::vec3& o, const glm::vec3& d, float t_max, glm::vec2* out) {
  if (!(t_max > 0.0f)) return 0;
  if (m.fog_count > 0) {
    out[0] = {0.0f, t_max};
    return 1;
  }
  glm::vec2 seg[kMaxVolumes];
  uint32_t n = 0;
  for (uint32_t i = 0; i < m.volume_count; ++i) {
    float t0, t1;
    if (!clip(m.volume[i], o, d, t0, t1)) continue;
    t0 = std::max(t0, 0.0f);
    t1 = std::min(t1, t_max);
    if (t1 > t0) seg[n++] = {t0, t1};
  }
  for (uint32_t i = 1; i < n; ++i)  // insertion sort by start (at most kMaxVolumes)
    for (uint32_t j = i; j > 0 && seg[j].x < seg[j - 1].x; --j) std::swap(seg[j], seg[j - 1]);
  uint32_t k = 0;
  for (uint32_t i = 0; i < n; ++i) {
    if (k > 0 && seg[i].x <= out[k - 1].y) out[k - 1].y = std::max(out[k - 1].y, seg[i].y);
    else out[k++] = seg[i];
  }
  return k;
}

float shadow_transmittance(const GpuMedia& m, const glm::vec3& p, const glm::vec3& to_light, float dist, uint32_t steps,
                           const GridSampler& grids, uint64_t& steps_taken) {
  double tau = 0.0;
  for (uint32_t i = 0; i < m.fog_count; ++i) {
    FogLayer f;
    f.sigma_a = m.fog[i].coeff.x;
    f.sigma_s = m.fog[i].coeff.y;
    f.height_falloff = m.fog[i].coeff.w;
    f.base_height_m = m.fog[i].emission.w;
    tau += fog_optical_depth(f, p, to_light, dist);
  }
  if (steps > 0)
    for (uint32_t i = 0; i < m.volume_count; ++i) {
      const GpuVolume& v = m.volume[i];
      float t0, t1;
      if (!clip(v, p, to_light, t0, t1)) continue;
      t0 = std::max(t0, 0.0f);
      t1 = std::min(t1, dist);
      if (!(t1 > t0)) continue;
      const float dt = (t1 - t0) / float(steps);
      for (uint32_t s = 0; s < steps; ++s) {
        const glm::vec3 q = p + to_light * (t0 + (float(s) + 0.5f) * dt);
        const float dens = volume_density(v, q, grids);
        tau += double(v.coeff.x + v.coeff.y) * dens * dt;
      }
      steps_taken += steps;
      if (tau > 30.0) break;  // exp(-30) ~ 1e-13: nothing left to attenuate
    }
  return float(std::exp(-tau));
}

bool light_incident(const GpuLight& l, const glm::vec3& p, float far_m, glm::vec3& radiance, glm::vec3& to_light, float& dist) {
  const int type = int(l.color_type.w);
  if (type == int(LightType::Directional)) {
    to_light = -glm::vec3(l.direction);
    dist = far_m;
    radiance = glm::vec3(l.color_type);
    return radiance != glm::vec3(0.0f);
  }
  const glm::vec3 lv = glm::vec3(l.position_range) - p;
  const float d2 = glm::dot(lv, lv);
  const float range = l.position_range.w;
  if (range > 0.0f && d2 >= range * range) return false;
  dist = std::sqrt(d2);
  if (!(dist > 0.0f)) return false;
  to_light = lv / dist;
  // The point lights' 1/d^2 is capped at 1 cm, so a sample on a light stays finite.
  float atten = 1.0f / std::max(d2, 1e-4f);
  if (range > 0.0f) {
    const float r = dist / range, r2 = r * r;
    const float w = std::clamp(1.0f - r2 * r2, 0.0f, 1.0f);
    atten *= w * w;
  }
  if (type == int(LightType::Spot)) {
    const float cd = -glm::dot(glm::vec3(l.direction), to_light);
    const float cone = std::clamp(cd * l.cone.x + l.cone.y, 0.0f, 1.0f);
    atten *= cone * cone;
  }
  radiance = glm::vec3(l.color_type) * atten;
  return atten > 0.0f && radiance != glm::vec3(0.0f);
}

void VolumeLights::upload(Device& dev, const std::vector<WorldLight>& lights) {
  std::vector<GpuLight> packed = pack_lights(lights);
  count = uint32_t(packed.size());
  if (packed.empty()) packed.push_back(GpuLight{});  // a zero light: buffers are never empty
  const size_t bytes = packed.size() * sizeof(GpuLight);
  if (buffer != kNoResource && dev.buffer(buffer).bytes.size() != bytes) {
    dev.destroy(buffer);
    buffer = kNoResource;
  }
  if (buffer == kNoResource) buffer = dev.create_buffer("volume.lights", bytes);
  dev.upload_buffer(buffer, 0, packed.data(), bytes);
}

void VolumeEffect::prepare(Device& dev, const Scene& scene) {
  (void)scene;
  grid_textures_.clear();
  if (!media_) return;
  for (const DensityVolume& v : media_->volumes) {
    if (!v.grid) continue;
    const DenseGrid& g = *v.grid;
    TextureDesc d;
    d.name = name() + ".grid" + std::to_string(grid_textures_.size());
    d.format = Format::R16F;
    d.width = std::max(1u, g.dims.x);
    d.height = std::max(1u, g.dims.y);
    d.depth = std::max(2u, g.dims.z);  // depth 1 would be a 2D texture
    const ResourceId t = dev.create_texture(d);
    std::vector<uint16_t> half(size_t(d.width) * d.height);
    for (uint32_t z = 0; z < d.depth; ++z) {
      for (uint32_t y = 0; y < d.height; ++y)
        for (uint32_t x = 0; x < d.width; ++x) {
          const bool in = z < g.dims.z && !g.values.empty();
          const float val = in ? g.values[(size_t(z) * g.dims.y + y) * g.dims.x + x] : 0.0f;
          half[size_t(y) * d.width + x] = float_to_half(val);
        }
      dev.upload_texture(t, 0, z, half.data(), half.size() * sizeof(uint16_t));
    }
    grid_textures_.push_back(t);
  }
}

void VolumeEffect::bind_common(Bindings& b) const {
  for (size_t i = 0; i < grid_textures_.size(); ++i) {
    b.textures[kVolGrid0 + int(i)] = grid_textures_[i];
    SamplerDesc& s = b.samplers[kVolGrid0 + int(i)];
    s.mag = s.min = Filter::Linear;
    s.mip = MipFilter::None;
    s.wrap_u = s.wrap_v = s.wrap_w = Wrap::ClampToEdge;
  }
  b.buffers[kVolLights] = lights_.buffer;
}

bool VolumeEffect::skip(FrameBuild& f, const std::string& pass) {
  std::string reason;
  if (uses_media(reason)) return false;
  f.graph.skip_pass(pass, reason);
  return true;
}

bool set_frame_media(const std::vector<std::unique_ptr<Effect>>& effects, std::shared_ptr<const Media> media) {
  bool any = false;
  for (const auto& e : effects)
    if (auto* v = dynamic_cast<VolumeEffect*>(e.get())) {
      v->set_media(media);
      any = true;
    }
  return any;
}

}  // namespace tessera
