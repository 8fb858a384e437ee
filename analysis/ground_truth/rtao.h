// Ray-traced ambient occlusion (Embree 3): the ground truth that screen-space AO effects (SSAO, GTAO,
// HBAO+) are measured against. Each effect hands over, per pixel, its own world-space point (reconstructed
// from depth), normal (from the G-buffer) and world-space radius; the reference traces AO at exactly those
// points and normals, so the error measured is the screen-space approximation alone. See docs/ground-truth.md.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <vector>

#include "sim/scene.h"

namespace tessera {

struct RtaoOptions {
  float radius_m = 1.0f;         // world-space ray length (the effect's radius after any multiplier)
  uint32_t spp = 256;            // rays per pixel
  uint32_t seed = 0;             // the rays of a pixel depend only on (seed, pixel index, sample index)
  bool include_blended = false;  // glTF BLEND materials are not in the depth buffer the effects see
                                 // (excluded by default); when included they occlude as opaque surfaces
  // Self-intersection guard: each ray starts this far from the point along its normal (tnear = 0).
  // Negative = automatic: 1e-5 x max(scene bounding-box diagonal, largest |component| of the point),
  // about 100 float ulps of the coordinates involved, so rounding in Embree's triangle test cannot hit
  // the point's own surface. Callers whose points come from a coarse depth buffer should pass at least
  // their depth reconstruction error, or points below the surface see it from behind (AO near 0).
  float origin_offset_m = -1.0f;
  // Rays per Embree call: 0 = the device's widest native packet (16 with AVX-512); 1, 4, 8 or 16 force
  // one. Only speed depends on it, except that Embree's kernels round barycentrics differently, so a ray
  // hitting a masked surface within rounding of a texel boundary can flip (tested: rare, one ray).
  uint32_t packet_width = 0;
};

// Counts of one ray_traced_ao call.
struct RtaoStats {
  uint64_t traced_pixels = 0;      // mask != 0 with a finite point and a usable normal
  uint64_t degenerate_pixels = 0;  // mask != 0 but a non-finite point, or a zero or non-finite normal: AO 1
  uint64_t rays = 0;               // traced_pixels x spp
};

// First hit of a ray (RayTracedScene::intersect), in world space.
struct RtHit {
  float t_m = 0.0f;                // distance along the (unit) direction
  glm::vec3 position{0.0f};
  glm::vec3 geometric_normal{0.0f};  // unit, the glTF front face's side (not faced toward the ray)
  uint32_t draw = 0;               // index into SceneInstant::draws
  uint32_t triangle = 0;           // triangle of that draw's primitive
};

// A BVH of a scene at one instant: every DrawItem's primitive transformed by its world matrix into its own
// Embree triangle geometry. Rays hit both faces of every triangle whatever the material's doubleSided
// (occlusion does not depend on winding). Alpha-MASK materials are respected by an Embree filter that
// rejects a hit where the base-colour alpha (texture x factor x COLOR_0 alpha) is below alphaCutoff; the
// texture is read at the nearest texel of LOD 0 with the glTF sampler's wrap modes (the rasterizer filters
// at the LOD it picks, so the edges of masked regions can differ by about a texel of that LOD). BLEND draws are
// left out unless options.include_blended. Holds no reference to the Scene after construction.
// Throws InternalError on an Embree failure that is Tessera's fault (invalid argument or operation, an
// Embree build without filter functions for a masked scene, or with back-face culling), InputError when
// the machine cannot serve the scene (out of memory, unsupported CPU); the message names the Embree call.
class RayTracedScene {
 public:
  RayTracedScene(const Scene& scene, const SceneInstant& instant, const RtaoOptions& options);
  ~RayTracedScene();
  RayTracedScene(const RayTracedScene&) = delete;
  RayTracedScene& operator=(const RayTracedScene&) = delete;

  // The guard ray_traced_ao uses for a point p (see RtaoOptions::origin_offset_m).
  float origin_offset_m(glm::vec3 p, const RtaoOptions& options) const;
  // Any hit in [0, tfar_m] along dir (unit) from origin, alpha mask respected. Thread-safe.
  bool occluded(glm::vec3 origin, glm::vec3 dir, float tfar_m) const;
  // The nearest hit in [0, tfar_m], alpha mask respected; false when none. Thread-safe.
  bool intersect(glm::vec3 origin, glm::vec3 dir, float tfar_m, RtHit& hit) const;

  bool include_blended() const;
  float scene_diagonal_m() const;     // of the draws in the BVH; 0 when empty
  size_t triangle_count() const;      // in the BVH
  size_t geometry_count() const;      // draws in the BVH
  size_t masked_geometry_count() const;
  size_t blended_draws_skipped() const;

  struct Impl;

 private:
  friend std::vector<float> ray_traced_ao(const RayTracedScene&, const std::vector<glm::vec3>&,
                                          const std::vector<glm::vec3>&, const std::vector<uint8_t>&,
                                          const RtaoOptions&, RtaoStats*, const std::vector<float>*);
  std::unique_ptr<Impl> impl_;
};

// For each pixel i with mask[i] != 0: options.spp cosine-weighted rays around normals_world[i] (normalised
// here) from positions_world[i] + offset x normal, of length options.radius_m; AO = the fraction that hit
// nothing (1 = unoccluded). Pixels with mask 0 get 1; degenerate pixels (see RtaoStats) get 1 and are counted.
// Samples: the first two Sobol dimensions (a (0,2)-sequence) by sample index, Cranley-Patterson rotated by
// a hash of (seed, pixel index), mapped to the disk by Shirley-Chiu's concentric map and lifted to the
// hemisphere (Malley's method) in Duff et al.'s branchless frame. Parallel over pixel blocks with TBB;
// results are bit-identical for any thread count (for a given packet width, see RtaoOptions). Throws
// InternalError when the arrays' sizes differ or options.include_blended differs from the scene's build,
// InputError on a non-positive or non-finite radius or offset, spp 0 or an unknown packet width.
// `min_offsets_m`, when given (one per pixel), raises pixel i's offset to at least min_offsets_m[i]: the
// error bound of a point reconstructed from a depth buffer, which grows with distance.
std::vector<float> ray_traced_ao(const RayTracedScene& scene, const std::vector<glm::vec3>& positions_world,
                                 const std::vector<glm::vec3>& normals_world, const std::vector<uint8_t>& mask,
                                 const RtaoOptions& options, RtaoStats* stats = nullptr,
                                 const std::vector<float>* min_offsets_m = nullptr);

// Monte Carlo standard error of an AO estimate from spp binary rays: sqrt(ao (1 - ao) / spp). The sample
// sequence is stratified, so the true error is usually smaller (a conservative bound for 3-sigma
// statements); it is 0 when ao is exactly 0 or 1, where a 95% bound on the true value is 3 / spp away.
float rtao_standard_error(float ao, uint32_t spp);
std::vector<float> rtao_standard_error(const std::vector<float>& ao, uint32_t spp);

// The unit cosine-weighted direction ray_traced_ao uses for sample `sample` of pixel `pixel` around the
// unit normal n; exposed so tests can check the distribution and the determinism.
glm::vec3 rtao_direction(glm::vec3 n, uint32_t seed, uint64_t pixel, uint32_t sample);

// Texel index of the nearest sample at LOD 0 along one axis of a texture `size` texels wide, with a glTF
// wrap mode on the integer index (the Vulkan spec's rules, which glTF samplers map to).
uint32_t wrap_texel(float coord, uint32_t size, Wrap wrap);

}  // namespace tessera
