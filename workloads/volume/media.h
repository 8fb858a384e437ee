// Participating media of a frame (--media FILE.toml, keys in ../shared/contract.md): global height fog
// layers, bounded density volumes (box or sphere; constant, procedural noise or an OpenVDB grid) and a
// cloud layer. SI units: metres, coefficients in 1/m, emission in radiance per metre.
//
// The functions below are what every volumetric shader evaluates (raymarch, froxels, clouds) and what
// the tests check against closed forms: the Henyey-Greenstein phase, the energy-conserving step of
// Hillaire 2015, the fog's optical depth in closed form, and the media's coefficients at a point.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace tessera {

struct FogLayer {
  float sigma_a = 0.01f, sigma_s = 0.02f, g = 0.3f;
  glm::vec3 emission{0.0f};
  float height_falloff = 0.0f;  // 1/m; density = exp(-falloff (y - base_height_m))
  float base_height_m = 0.0f;
};

// A dense copy of an OpenVDB float grid over its active voxels' bounding box, [z][y][x].
struct DenseGrid {
  glm::uvec3 dims{0};
  glm::vec3 world_min{0.0f}, world_max{0.0f};  // the voxels' outer faces in world space
  std::vector<float> values;
  std::string source;                          // file:grid
};

enum class VolumeShape : uint32_t { Box = 0, Sphere = 1 };
struct DensityVolume {
  VolumeShape shape = VolumeShape::Box;
  glm::vec3 min{-1.0f, 0.0f, -1.0f}, max{1.0f, 3.0f, 1.0f};  // box
  glm::vec3 center{0.0f};                                     // sphere
  float radius = 1.0f;
  float density = 1.0f;  // scales sigma_a, sigma_s and emission
  float sigma_a = 0.5f, sigma_s = 2.0f, g = 0.0f;
  glm::vec3 emission{0.0f};
  bool noise = false;    // procedural density in 0..1 (fBm of value noise)
  float noise_frequency = 1.5f;  // 1/m
  uint32_t noise_octaves = 4, noise_seed = 1;
  std::shared_ptr<const DenseGrid> grid;  // OpenVDB density (multiplies density), null: none
};

struct CloudLayer {
  float bottom_m = 1500.0f, top_m = 4000.0f;
  float coverage = 0.5f, type = 0.5f;
  float sigma_s = 0.05f, sigma_a = 0.0f;
  glm::vec3 wind{10.0f, 0.0f, 0.0f};  // m/s
};

struct Media {
  std::vector<FogLayer> fog;
  std::vector<DensityVolume> volumes;
  std::optional<CloudLayer> clouds;
  std::string source;  // file, "default" or "none"
  bool empty() const { return fog.empty() && volumes.empty() && !clouds; }
  bool has_fog_or_volumes() const { return !fog.empty() || !volumes.empty(); }
};

// Limits of the shaders' uniform block.
inline constexpr uint32_t kMaxFogLayers = 4, kMaxVolumes = 8, kMaxGrids = 4;

// Parses a media file strictly: unknown keys, wrong types, impossible values (negative coefficients
// or density, |g| > 1, empty boxes, top <= bottom, ...) and unreadable OpenVDB files are InputError
// "FILE:LINE: ...". OpenVDB paths are relative to the media file.
Media load_media_file(const std::string& path);
Media parse_media_text(const std::string& text, const std::string& source_name, const std::string& base_dir);
// The default scene's media: light height fog over the courtyard, a smoke column and a cloud layer.
Media default_media();
// An OpenVDB float grid as a dense array (InputError naming the file when it cannot be read, the grid
// is missing or not a float grid, or its transform is not axis-aligned). Without OpenVDB in the build:
// InputError saying so.
std::shared_ptr<const DenseGrid> load_vdb_grid(const std::string& path, const std::string& grid);
bool have_openvdb();

// ---- What the shaders evaluate ----

// The medium at a point: coefficients summed over every medium there; g is the sigma_s-weighted mean
// of the media's g (overlapping media with different g: one lobe of their mean; exact for one medium).
struct MediumSample {
  float sigma_s = 0.0f, sigma_a = 0.0f;
  glm::vec3 emission{0.0f};
  float g = 0.0f;
  float sigma_t() const { return sigma_s + sigma_a; }
};

// Henyey-Greenstein phase, cos_theta between the light's travel direction and the scattered direction.
// g is clamped to +-0.999 (g = +-1 is a delta: the formula is 0/0 at cos = +-1); finite for every input.
inline float hg_phase(float cos_theta, float g) {
  g = std::clamp(g, -0.999f, 0.999f);
  // 1 + g^2 - 2 g cos written as (1 - g)^2 + 2 g (1 - cos): no cancellation near the peak.
  const float one_minus_g = 1.0f - g;
  const float denom = std::max(one_minus_g * one_minus_g + 2.0f * g * (1.0f - std::clamp(cos_theta, -1.0f, 1.0f)), 1e-12f);
  return (1.0f - g * g) / (4.0f * 3.14159265358979f * denom * std::sqrt(denom));
}

// One energy-conserving step (Hillaire 2015): the source S (radiance per metre: sigma_s x in-scattered
// light + emission) integrated analytically over dt against the step's own extinction,
// Sint = S (1 - exp(-sigma_t dt)) / sigma_t, so with albedo 1 and a unit ambient L + T stays 1 for any
// dt. sigma_t -> 0 takes the limit S dt through expm1 (no 0/0).
inline void integrate_step(glm::vec3& L, float& T, const glm::vec3& S, float sigma_t, float dt) {
  const float tau = sigma_t * dt;
  // (1 - exp(-tau)) / sigma_t = dt (1 - exp(-tau)) / tau; the ratio -> 1 as tau -> 0.
  const float ratio = tau > 1e-7f ? float(-std::expm1(-double(tau)) / double(tau)) : 1.0f - 0.5f * tau;
  L += T * S * (dt * ratio);
  T *= std::exp(-tau);
}

// Optical depth of one fog layer along the segment p + s d, s in [0, len] (d unit), in closed form:
// sigma_t exp(-k (y0 - b)) (1 - exp(-k dy len)) / (k dy), with the limit len as k dy len -> 0.
inline double fog_optical_depth(const FogLayer& f, const glm::vec3& p, const glm::vec3& d, double len) {
  const double st = double(f.sigma_a) + double(f.sigma_s);
  if (!(len > 0.0) || st == 0.0) return 0.0;
  const double k = f.height_falloff;
  const double x = k * double(d.y) * len;
  const double base = std::exp(-k * (double(p.y) - double(f.base_height_m)));
  const double ratio = std::abs(x) > 1e-9 ? -std::expm1(-x) / x : 1.0 - 0.5 * x;
  return st * base * len * ratio;
}

// Ray [t0, t1] inside a box or sphere (false when it misses). Works with zero direction components.
bool ray_box(const glm::vec3& o, const glm::vec3& d, const glm::vec3& lo, const glm::vec3& hi, float& t0, float& t1);
bool ray_sphere(const glm::vec3& o, const glm::vec3& d, const glm::vec3& c, float r, float& t0, float& t1);

// fBm of 3D value noise in 0..1 (deterministic hash lattice, smoothstep interpolation).
float value_noise_fbm(const glm::vec3& p, uint32_t octaves, uint32_t seed);

}  // namespace tessera
