#include "surface_hits.h"

#include <algorithm>
#include <cmath>

#include "sim/common.h"
#include "sim/format.h"

namespace tessera {

SceneSurfaces::SceneSurfaces(const Scene& scene, const SceneInstant& instant) : scene_(scene), instant_(instant) {
  normal_matrix_.reserve(instant.draws.size());
  for (const DrawItem& d : instant.draws) normal_matrix_.push_back(glm::transpose(glm::inverse(glm::mat3(d.world))));
}

namespace {

// The texel of a texture reference nearest to uv at LOD 0, as linear RGBA (sRGB images decoded).
glm::vec4 texel(const Scene& s, const TextureRef& t, glm::vec2 uv, bool srgb) {
  const Image& im = s.images[size_t(t.image)];
  if (im.width == 0 || im.height == 0 || im.rgba8.size() < size_t(im.width) * im.height * 4) return glm::vec4(1.0f);
  const uint32_t x = wrap_texel(uv.x, im.width, t.sampler.wrap_u), y = wrap_texel(uv.y, im.height, t.sampler.wrap_v);
  const uint8_t* p = &im.rgba8[(size_t(y) * im.width + x) * 4];
  glm::vec4 c(p[0], p[1], p[2], p[3]);
  c *= 1.0f / 255.0f;
  if (srgb)
    for (int k = 0; k < 3; ++k) c[k] = srgb_decode(c[k]);
  return c;
}

}  // namespace

HitSurface SceneSurfaces::at(const RtHit& hit, glm::vec3 dir) const {
  HitSurface h;
  h.position = hit.position;
  const DrawItem& d = instant_.draws[hit.draw];
  const Primitive& p = scene_.meshes[size_t(d.mesh)].primitives[size_t(d.primitive)];
  uint32_t idx[3];
  for (int k = 0; k < 3; ++k) idx[k] = p.indices.empty() ? 3 * hit.triangle + k : p.indices[3 * size_t(hit.triangle) + k];
  glm::vec3 w[3];
  for (int k = 0; k < 3; ++k) w[k] = glm::vec3(d.world * glm::vec4(p.positions[idx[k]], 1.0f));
  // Barycentrics of the hit point in its triangle (areas of the sub-triangles over the whole).
  const glm::vec3 e1 = w[1] - w[0], e2 = w[2] - w[0], q = hit.position - w[0];
  const float d11 = glm::dot(e1, e1), d12 = glm::dot(e1, e2), d22 = glm::dot(e2, e2);
  const float q1 = glm::dot(q, e1), q2 = glm::dot(q, e2);
  const float den = d11 * d22 - d12 * d12;
  float b1 = den != 0.0f ? (d22 * q1 - d12 * q2) / den : 0.0f, b2 = den != 0.0f ? (d11 * q2 - d12 * q1) / den : 0.0f;
  b1 = std::clamp(b1, 0.0f, 1.0f);
  b2 = std::clamp(b2, 0.0f, 1.0f - b1);
  const float b0 = 1.0f - b1 - b2;
  auto lerp3 = [&](const auto& a) { return b0 * a[idx[0]] + b1 * a[idx[1]] + b2 * a[idx[2]]; };

  glm::vec3 n = hit.geometric_normal;
  if (!p.normals.empty()) {
    const glm::vec3 ni = normal_matrix_[hit.draw] * lerp3(p.normals);
    if (glm::dot(ni, ni) > 0.0f) n = glm::normalize(ni);
  }
  h.back_face = glm::dot(hit.geometric_normal, dir) > 0.0f;
  if (glm::dot(n, dir) > 0.0f) n = -n;  // shade the side the ray sees, as a double-sided draw would
  h.normal = n;

  static const Material kDefault;
  const Material& m = p.material >= 0 ? scene_.materials[size_t(p.material)] : kDefault;
  auto uv_of = [&](const TextureRef& t) {
    const std::vector<glm::vec2>& uv = t.texcoord == 1 ? p.uv1 : p.uv0;
    return uv.empty() ? glm::vec2(0.0f) : glm::vec2(lerp3(uv));
  };
  glm::vec4 base = m.base_color_factor;
  if (m.base_color.image >= 0) base *= texel(scene_, m.base_color, uv_of(m.base_color), true);
  if (!p.colors.empty()) base *= lerp3(p.colors);
  h.albedo = glm::vec3(base);
  h.metallic = m.metallic_factor;
  h.roughness = m.roughness_factor;
  if (m.metallic_roughness.image >= 0) {
    const glm::vec4 mr = texel(scene_, m.metallic_roughness, uv_of(m.metallic_roughness), false);
    h.roughness *= mr.g;
    h.metallic *= mr.b;
  }
  h.emissive = m.emissive_factor * m.emissive_strength;
  if (m.emissive.image >= 0) h.emissive *= glm::vec3(texel(scene_, m.emissive, uv_of(m.emissive), true));
  if (m.occlusion.image >= 0)
    h.occlusion = 1.0f + m.occlusion.scale * (texel(scene_, m.occlusion, uv_of(m.occlusion), false).r - 1.0f);
  return h;
}

}  // namespace tessera
