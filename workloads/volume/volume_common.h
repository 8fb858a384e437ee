// What the volumetric effects (raymarch, froxels, clouds) share: the media as a uniform block the
// shaders read (GpuMedia), the media's coefficients at a point, the lights' in-scattering with a
// secondary march toward each light, the run's media (--media or the default scene's) and the skip
// when a frame has none.
#pragma once
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "media.h"
#include "sim/pipeline.h"
#include "workloads/frame/feature.h"
#include "workloads/shading.h"

namespace tessera {

struct GpuFog {
  glm::vec4 coeff{0.0f};     // sigma_a, sigma_s, g, height_falloff
  glm::vec4 emission{0.0f};  // rgb, w = base_height_m
};
struct GpuVolume {
  glm::vec4 a{0.0f};         // box: min, sphere: centre; w = shape (0 box, 1 sphere)
  glm::vec4 b{0.0f};         // box: max, sphere: w = radius
  glm::vec4 coeff{0.0f};     // sigma_a x density, sigma_s x density, g, density mode (0 constant, 1 noise, 2 grid)
  glm::vec4 emission{0.0f};  // rgb x density, w = noise frequency
  glm::uvec4 noise{0u};      // octaves, seed, grid slot (texture binding kVolGrid0 + slot), 0
};
struct GpuMedia {
  uint32_t fog_count = 0, volume_count = 0, pad0 = 0, pad1 = 0;
  GpuFog fog[kMaxFogLayers];
  GpuVolume volume[kMaxVolumes];
};
GpuMedia pack_media(const Media& m);

// Texture and buffer bindings of the volumetric shaders.
enum VolBinding : int { kVolDepth = 0, kVolInput = 1, kVolExtra = 2, kVolHistory = 3, kVolGrid0 = 8 };
enum VolBuffer : int { kVolLights = 0 };

// Samples OpenVDB grid `slot` at world point p (trilinear within the volume's box): the shader's texture
// read, or a host array in tests.
struct GridSampler {
  const ComputeContext* ctx = nullptr;
  const std::vector<const DenseGrid*>* host = nullptr;
  float operator()(uint32_t slot, const GpuVolume& v, const glm::vec3& p) const;
};

// Every medium's coefficients at p (fog, volumes; not the cloud layer).
MediumSample media_at(const GpuMedia& m, const glm::vec3& p, const GridSampler& grids);

// The ray's parameter ranges [t0, t1] inside some medium within [0, t_max], merged and sorted: fog covers
// the whole range, volumes their intersections. Returns the count (at most 1 + kMaxVolumes).
uint32_t media_segments(const GpuMedia& m, const glm::vec3& o, const glm::vec3& d, float t_max, glm::vec2* out);

// Transmittance from p toward a light at distance `dist` (infinite lights: the frame's far distance):
// the fog in closed form, each bounded volume the ray crosses by a midpoint march of `steps` steps over
// its intersection; segments outside every volume cost nothing. Adds the steps to `steps_taken`.
float shadow_transmittance(const GpuMedia& m, const glm::vec3& p, const glm::vec3& to_light, float dist, uint32_t steps,
                           const GridSampler& grids, uint64_t& steps_taken);

// Radiance arriving at p from light l without media (KHR_lights_punctual windowed inverse square and spot
// cone, as the surface lighting), its direction toward the light and distance (far for directional).
// False when the light cannot reach p.
bool light_incident(const GpuLight& l, const glm::vec3& p, float far_m, glm::vec3& radiance, glm::vec3& to_light, float& dist);

// Per-frame lights of a volumetric effect: the frame's light set (scene and generated lights), packed as
// the lighting workloads pack them.
struct VolumeLights {
  ResourceId buffer = kNoResource;
  uint32_t count = 0;
  void upload(Device& dev, const std::vector<WorldLight>& lights);
};
inline const GpuLight* bound_lights(const ShaderResources& res, uint32_t& n) {
  const Buffer* b = res.buffers[kVolLights];
  n = b ? uint32_t(b->bytes.size() / sizeof(GpuLight)) : 0;
  return b ? reinterpret_cast<const GpuLight*>(b->bytes.data()) : nullptr;
}

// A 32-bit hash to [0, 1) (jitter; no RNG state, the same on every thread count).
float vol_hash01(uint32_t i);

// Base of the volumetric effects: the run's media (set by `tessera run`), the OpenVDB grids as 3D
// textures (uploaded once in prepare) and the skip: a frame whose media the effect does not use adds
// no pass; `culled_passes` lists the effect's pass with the reason.
class VolumeEffect : public Effect {
 public:
  Stage stage() const override { return Stage::Volumetrics; }
  void set_media(std::shared_ptr<const Media> m) { media_ = std::move(m); }
  const Media* media() const { return media_.get(); }
  void prepare(Device& dev, const Scene& scene) override;

 protected:
  // Whether this effect has media to render; otherwise `reason`.
  virtual bool uses_media(std::string& reason) const = 0;
  // Records the skip in the graph and passes `hdr` through; true when the effect has nothing to do.
  bool skip(FrameBuild& f, const std::string& pass);
  // Binds the media's grids (kVolGrid0 + slot) and the frame's lights.
  void bind_common(Bindings& b) const;
  std::shared_ptr<const Media> media_;
  std::vector<ResourceId> grid_textures_;
  VolumeLights lights_;
};

// Sets the run's media on every volumetric effect of the list; returns whether there was one.
bool set_frame_media(const std::vector<std::unique_ptr<Effect>>& effects, std::shared_ptr<const Media> media);

template <class U> std::vector<uint8_t> vol_bytes(const U& u) {
  std::vector<uint8_t> b(sizeof(U));
  std::memcpy(b.data(), &u, sizeof(U));
  return b;
}

}  // namespace tessera
