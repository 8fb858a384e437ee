// The material at a ray's hit point, for references that shade what a ray sees (reflections, one-bounce
// diffuse): the hit triangle's barycentrics from its world-space vertices, the interpolated vertex normal
// (faced towards the ray's origin), and the glTF metallic-roughness material with its textures read at
// the nearest texel of LOD 0 (base colour and emissive sRGB-decoded, COLOR_0 multiplied in). Normal maps
// are not applied: the reference shades with the geometric shading normal (a documented difference from
// the rasterized frame, which perturbs normals per texel). Holds no reference to the Scene's draws after
// construction beyond the Scene itself, which must outlive it.
#pragma once
#include <glm/glm.hpp>

#include "rtao.h"
#include "sim/scene.h"

namespace tessera {

struct HitSurface {
  glm::vec3 position{0.0f};
  glm::vec3 normal{0.0f, 0.0f, 1.0f};  // unit shading normal, on the side the ray came from
  glm::vec3 albedo{1.0f};               // base colour (linear) x factor x COLOR_0
  float metallic = 1.0f, roughness = 1.0f;
  glm::vec3 emissive{0.0f};             // factor x strength x texture
  float occlusion = 1.0f;               // 1 + strength (texture - 1)
  bool back_face = false;               // the ray hit the glTF back face
};

class SceneSurfaces {
 public:
  SceneSurfaces(const Scene& scene, const SceneInstant& instant);
  // The surface at a hit of RayTracedScene::intersect along unit direction `dir`.
  HitSurface at(const RtHit& hit, glm::vec3 dir) const;

 private:
  const Scene& scene_;
  const SceneInstant& instant_;
  std::vector<glm::mat3> normal_matrix_;  // per draw
};

}  // namespace tessera
