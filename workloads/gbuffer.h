// G-buffer encodings of the deferred workload, shared with its tests.
#pragma once
#include <cmath>
#include <cstdint>
#include <glm/glm.hpp>

#include "sim/format.h"

namespace tessera {

enum class NormalEncoding : uint32_t { XyzRgb10a2 = 0, OctRgb10a2 = 1, XyzRgba16f = 2 };
inline constexpr const char* kEncodingNames[] = {"xyz-rgb10a2", "oct-rgb10a2", "xyz-rgba16f"};

// Octahedral normal encoding (Cigolle et al. 2014) with signNotZero in the fold, into [-1, 1]^2.
inline float sign_not_zero(float v) { return v >= 0.0f ? 1.0f : -1.0f; }
inline glm::vec2 oct_encode(glm::vec3 n) {
  n /= std::abs(n.x) + std::abs(n.y) + std::abs(n.z);
  glm::vec2 e(n.x, n.y);
  if (n.z < 0.0f) e = glm::vec2((1.0f - std::abs(n.y)) * sign_not_zero(n.x), (1.0f - std::abs(n.x)) * sign_not_zero(n.y));
  return e;
}
inline glm::vec3 oct_decode(glm::vec2 e) {
  glm::vec3 n(e.x, e.y, 1.0f - std::abs(e.x) - std::abs(e.y));
  if (n.z < 0.0f) {
    const float x = n.x;
    n.x = (1.0f - std::abs(n.y)) * sign_not_zero(x);
    n.y = (1.0f - std::abs(x)) * sign_not_zero(n.y);
  }
  return glm::normalize(n);
}

// RT1 per encoding. xyz-rgb10a2 keeps the seed's layout: roughness gets the 2-bit alpha (4 levels);
// oct-rgb10a2 frees the 10-bit blue channel for it.
template <NormalEncoding E> glm::vec4 encode_rt1(const glm::vec3& n, float roughness) {
  if constexpr (E == NormalEncoding::XyzRgb10a2) return glm::vec4(n * 0.5f + 0.5f, roughness);
  if constexpr (E == NormalEncoding::OctRgb10a2) {
    const glm::vec2 o = oct_encode(n) * 0.5f + 0.5f;
    return glm::vec4(o, roughness, 0.0f);
  }
  return glm::vec4(n, roughness);
}
template <NormalEncoding E> void decode_rt1(const glm::vec4& t, glm::vec3& n, float& roughness) {
  if constexpr (E == NormalEncoding::OctRgb10a2) {
    n = oct_decode(glm::vec2(t) * 2.0f - 1.0f);
    roughness = t.b;
    return;
  }
  glm::vec3 v = E == NormalEncoding::XyzRgb10a2 ? glm::vec3(t) * 2.0f - 1.0f : glm::vec3(t);
  const float l = glm::length(v);
  n = l > 0.0f ? v / l : glm::vec3(0.0f, 0.0f, 1.0f);
  roughness = t.a;
}
// The normal of an RT1 texel in any encoding (screen-space effects read the published normals).
inline glm::vec3 decode_normal(NormalEncoding e, const glm::vec4& t) {
  glm::vec3 n;
  float roughness = 0.0f;
  switch (e) {
    case NormalEncoding::XyzRgb10a2: decode_rt1<NormalEncoding::XyzRgb10a2>(t, n, roughness); break;
    case NormalEncoding::OctRgb10a2: decode_rt1<NormalEncoding::OctRgb10a2>(t, n, roughness); break;
    case NormalEncoding::XyzRgba16f: decode_rt1<NormalEncoding::XyzRgba16f>(t, n, roughness); break;
  }
  return n;
}
inline Format rt1_format(NormalEncoding e) { return e == NormalEncoding::XyzRgba16f ? Format::RGBA16F : Format::RGB10A2; }

}  // namespace tessera
