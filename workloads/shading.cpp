#include "shading.h"

#include <algorithm>
#include <cmath>

#include "frame/view.h"

namespace tessera {

std::vector<GpuLight> pack_lights(const std::vector<WorldLight>& lights) {
  std::vector<GpuLight> out;
  for (const WorldLight& wl : lights) {
    const Light& l = wl.light;
    GpuLight g;
    g.position_range = glm::vec4(wl.position, l.type == LightType::Directional ? 0.0f : l.range);
    g.color_type = glm::vec4(l.color * l.intensity, float(int(l.type)));
    g.direction = glm::vec4(glm::normalize(wl.direction), 0.0f);
    float cos_outer = std::cos(l.outer_cone_rad), cos_inner = std::cos(l.inner_cone_rad);
    float scale = 1.0f / std::max(0.001f, cos_inner - cos_outer);
    g.cone = glm::vec4(scale, -cos_outer * scale, 0.0f, 0.0f);
    out.push_back(g);
  }
  return out;
}

std::vector<uint32_t> lights_touching(const std::vector<GpuLight>& lights, const glm::vec3& lo, const glm::vec3& hi) {
  std::vector<uint32_t> out;
  for (uint32_t i = 0; i < lights.size(); ++i) {
    const GpuLight& l = lights[i];
    float range = l.position_range.w;
    if (range <= 0.0f) {
      out.push_back(i);
      continue;
    }
    glm::vec3 p(l.position_range);
    glm::vec3 closest = glm::clamp(p, lo, hi);
    glm::vec3 d = p - closest;
    if (glm::dot(d, d) < range * range) out.push_back(i);
  }
  return out;
}

void bind_material(const Material* m, const GpuScene& g, MaterialUniforms& u, Bindings& b) {
  Material def;
  const Material& mat = m ? *m : def;
  u.base_color = mat.base_color_factor;
  u.emissive = glm::vec4(mat.emissive_factor * mat.emissive_strength, 0.0f);
  u.metallic = mat.metallic_factor;
  u.roughness = mat.roughness_factor;
  u.normal_scale = mat.normal.scale;
  u.occlusion_strength = mat.occlusion.scale;
  u.alpha_cutoff = mat.alpha_cutoff;
  u.alpha_mode = uint32_t(mat.alpha_mode);
  u.texture_mask = 0;
  u.uv_set = 0;
  const TextureRef* refs[5] = {&mat.base_color, &mat.metallic_roughness, &mat.normal, &mat.occlusion, &mat.emissive};
  for (int i = 0; i < 5; ++i) {
    const TextureRef& r = *refs[i];
    if (r.image >= 0 && size_t(r.image) < g.images.size()) {
      b.textures[i] = g.images[r.image];
      b.samplers[i] = r.sampler;
      u.texture_mask |= 1u << i;
      if (r.texcoord == 1) u.uv_set |= 1u << i;
    } else {
      b.textures[i] = i == kTexNormal ? g.flat_normal : g.white;
    }
  }
}

glm::vec3 ambient_specular(const SurfacePoint& s, float ao, const glm::vec3& ambient) {
  const float nv = std::clamp(glm::dot(s.normal, s.view), 0.0f, 1.0f);
  const glm::vec4 r = s.roughness * glm::vec4(-1.0f, -0.0275f, -0.572f, 0.022f) + glm::vec4(1.0f, 0.0425f, 1.04f, -0.04f);
  const float a004 = std::min(r.x * r.x, std::exp2(-9.28f * nv)) * r.x + r.y;
  const float a = -1.04f * a004 + r.z, b = 1.04f * a004 + r.w;
  const glm::vec3 f0 = glm::mix(glm::vec3(0.04f), s.albedo, s.metallic);
  const float so = std::clamp(std::pow(nv + ao, std::exp2(-16.0f * s.roughness - 1.0f)) - 1.0f + ao, 0.0f, 1.0f);
  return ambient * (f0 * a + b) * so;
}

float screen_ao(const ShaderResources& res, int x, int y, SampleContext& sampling) {
  const Texture* t = res.textures[kTexScreenAO];
  if (!t) return 1.0f;
  return fetch_texel(*t, glm::ivec2(x, y), 0, 0, 0, sampling).r;
}

void bind_screen_ao(Bindings& b, ResourceId ao) {
  if (ao == kNoResource) return;
  b.textures[kTexScreenAO] = ao;
  b.samplers[kTexScreenAO].mag = b.samplers[kTexScreenAO].min = Filter::Nearest;
  b.samplers[kTexScreenAO].mip = MipFilter::None;
}

void MeshVS::run(const ShaderResources& res, const VertexInput& in, VertexOutput& out) const {
  const MeshUniforms& u = res.u<DrawUniforms>().mesh;
  glm::vec4 world = u.model * glm::vec4(glm::vec3(in.attr[kAttrPosition]), 1.0f);
  out.clip = view_uniforms(res).view_proj * world;
  glm::vec3 n = glm::mat3(u.normal_matrix) * glm::vec3(in.attr[kAttrNormal]);
  glm::vec3 t = glm::mat3(u.model) * glm::vec3(in.attr[kAttrTangent]);
  float* v = out.varyings;
  v[kVarPos] = world.x; v[kVarPos + 1] = world.y; v[kVarPos + 2] = world.z;
  v[kVarNormal] = n.x; v[kVarNormal + 1] = n.y; v[kVarNormal + 2] = n.z;
  v[kVarUv0] = in.attr[kAttrUv0].x; v[kVarUv0 + 1] = in.attr[kAttrUv0].y;
  v[kVarTangent] = t.x; v[kVarTangent + 1] = t.y; v[kVarTangent + 2] = t.z; v[kVarTangent + 3] = in.attr[kAttrTangent].w;
  // Absent COLOR_0 reads (0,0,0,1); the material treats a zero colour stream as white via the binding.
  glm::vec4 c = in.attr[kAttrColor];
  v[kVarColor] = c.x; v[kVarColor + 1] = c.y; v[kVarColor + 2] = c.z; v[kVarColor + 3] = c.w;
  v[kVarUv1] = in.attr[kAttrUv1].x; v[kVarUv1 + 1] = in.attr[kAttrUv1].y;
}

const MeshVS* mesh_vs() {
  static const MeshVS vs;
  static const bool registered = (register_shader(&vs), true);
  (void)registered;
  return &vs;
}
namespace {
const bool mesh_vs_registered = (mesh_vs(), true);  // at start-up, so a replay finds it by name
}

void evaluate_material(const FragmentQuad& q, SurfacePoint s[4], glm::vec3 emissive[4], float ao[4], float alpha[4]) {
  const DrawUniforms& du = q.res->u<DrawUniforms>();
  const MaterialUniforms& m = du.material;
  const bool has_vertex_color = (m.texture_mask & (1u << 8)) != 0;
  glm::vec2 uv[2][4];
  for (int lane = 0; lane < 4; ++lane) {
    uv[0][lane] = q.vary2(kVarUv0, lane);
    uv[1][lane] = q.vary2(kVarUv1, lane);
  }
  auto tex = [&](int b, glm::vec4 out[4]) {
    if (m.texture_mask & (1u << b)) {
      q.sample(b, uv[(m.uv_set >> b) & 1], out);
    } else {
      for (int lane = 0; lane < 4; ++lane) out[lane] = glm::vec4(1.0f);
    }
  };
  glm::vec4 base[4], mr[4], nt[4], occ[4], emi[4];
  tex(kTexBaseColor, base);
  tex(kTexMetalRough, mr);
  tex(kTexOcclusion, occ);
  tex(kTexEmissive, emi);
  const bool normal_map = (m.texture_mask & (1u << kTexNormal)) != 0;
  if (normal_map) q.sample(kTexNormal, uv[(m.uv_set >> kTexNormal) & 1], nt);

  // Quad derivatives for a tangent frame when the mesh has no tangents (coarse, lanes 0-1 and 0-2).
  glm::vec3 p[4];
  for (int lane = 0; lane < 4; ++lane) p[lane] = q.vary3(kVarPos, lane);
  const glm::vec3 dpdx = p[1] - p[0], dpdy = p[2] - p[0];
  const glm::vec2* nuv = uv[(m.uv_set >> kTexNormal) & 1];
  const glm::vec2 duvdx = nuv[1] - nuv[0], duvdy = nuv[2] - nuv[0];

  const glm::vec3 eye(view_uniforms(*q.res).camera_pos);
  for (int lane = 0; lane < 4; ++lane) {
    glm::vec4 c = base[lane] * m.base_color;
    if (has_vertex_color) c *= q.vary4(kVarColor, lane);
    glm::vec3 n = q.vary3(kVarNormal, lane);
    float nl = glm::length(n);
    n = nl > 0.0f ? n / nl : glm::vec3(0.0f, 0.0f, 1.0f);
    if (!q.front_facing) n = -n;
    if (normal_map) {
      glm::vec3 tn = glm::vec3(nt[lane]) * 2.0f - 1.0f;
      tn.x *= m.normal_scale;
      tn.y *= m.normal_scale;
      glm::vec3 t = q.vary3(kVarTangent, lane);
      float sign = q.varyings[kVarTangent + 3][lane] < 0.0f ? -1.0f : 1.0f;
      glm::vec3 b;
      if (glm::dot(t, t) > 1e-12f) {
        t = glm::normalize(t - n * glm::dot(n, t));
        b = glm::cross(n, t) * sign;
      } else {
        // Tangent along +u from screen-space derivatives (a cotangent frame); the bitangent as glTF
        // defines it, cross(n, t), which runs along -dP/dv (texture v grows downwards) unless the
        // mapping is mirrored, where it flips.
        glm::vec3 dp2perp = glm::cross(dpdy, n), dp1perp = glm::cross(n, dpdx);
        t = dp2perp * duvdx.x + dp1perp * duvdy.x;
        glm::vec3 minus_dpdv = -(dp2perp * duvdx.y + dp1perp * duvdy.y);
        float tl = glm::length(t);
        t = tl > 0.0f ? t / tl : glm::vec3(0.0f);
        b = glm::cross(n, t);
        if (glm::dot(b, minus_dpdv) < 0.0f) b = -b;
      }
      glm::vec3 pn = t * tn.x + b * tn.y + n * tn.z;
      float pl = glm::length(pn);
      if (pl > 0.0f && std::isfinite(pl)) n = pn / pl;
    }
    SurfacePoint& sp = s[lane];
    sp.position = p[lane];
    sp.normal = n;
    glm::vec3 v = eye - p[lane];
    float vl = glm::length(v);
    sp.view = vl > 0.0f ? v / vl : n;
    sp.albedo = glm::vec3(c);
    sp.metallic = std::clamp(m.metallic * mr[lane].b, 0.0f, 1.0f);
    sp.roughness = std::clamp(m.roughness * mr[lane].g, 0.0f, 1.0f);
    emissive[lane] = glm::vec3(m.emissive) * glm::vec3(emi[lane]);
    ao[lane] = 1.0f + m.occlusion_strength * (occ[lane].r - 1.0f);
    alpha[lane] = m.alpha_mode == uint32_t(AlphaMode::Opaque) ? 1.0f : c.a;
  }
}

}  // namespace tessera
