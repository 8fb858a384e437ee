// Shading shared by the lighting workloads: the mesh vertex shader, the material model (glTF
// metallic-roughness: GGX + Smith height-correlated visibility + Schlick Fresnel, Lambert diffuse) and
// KHR_lights_punctual lights with a finite windowed falloff.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "scene_gpu.h"
#include "sim/pipeline.h"
#include "sim/scene.h"

namespace tessera {

// Varying layout of mesh.vs.
enum MeshVarying : int { kVarPos = 0, kVarNormal = 3, kVarUv0 = 6, kVarTangent = 8, kVarColor = 12, kVarUv1 = 16, kMeshVaryings = 18 };

// Texture bindings of material shaders; lighting shaders find the frame's screen-space ambient
// occlusion (the `ao` an effect published) at kTexScreenAO, unbound when the frame has none.
enum MaterialBinding : int {
  kTexBaseColor = 0, kTexMetalRough = 1, kTexNormal = 2, kTexOcclusion = 3, kTexEmissive = 4, kTexScreenAO = 5
};
// The screen-space AO at pixel (x, y) (1 = unoccluded; counted as one texel fetch), or 1 when none is bound.
float screen_ao(const ShaderResources& res, int x, int y, SampleContext& sampling);
// Binds the frame's AO (kNoResource: none) at kTexScreenAO with the point sampler its fetches assume.
void bind_screen_ao(Bindings& b, ResourceId ao);
// Buffer bindings of lighting shaders.
enum LightBinding : int { kBufLights = 0, kBufLightIndices = 1 };

// The view (camera) comes from the per-view block (Bindings::view), not from per-draw uniforms.
struct MeshUniforms {
  glm::mat4 model{1.0f};
  glm::mat4 normal_matrix{1.0f};  // inverse transpose of model
};

struct MaterialUniforms {
  glm::vec4 base_color{1.0f};
  glm::vec4 emissive{0.0f};        // rgb = factor x strength
  glm::vec4 ambient{0.0f};         // rgb ambient radiance
  float metallic = 1.0f, roughness = 1.0f, normal_scale = 1.0f, occlusion_strength = 1.0f;
  float alpha_cutoff = 0.5f;
  uint32_t alpha_mode = 0;         // AlphaMode
  uint32_t texture_mask = 0;       // bit per MaterialBinding: texture present
  uint32_t uv_set = 0;             // bit per MaterialBinding: 1 = TEXCOORD_1
  uint32_t light_offset = 0, light_count = 0;  // range in the light index buffer
  float emissive_encode_scale = 1.0f;  // G-buffer shaders store emissive x this in UNORM (deferred)
  uint32_t specular_occlusion = 0;     // 1: add the occluded ambient specular term (ambient_specular)
};

struct DrawUniforms {
  MeshUniforms mesh;
  MaterialUniforms material;
};

// Light as stored in the light buffer (64 bytes).
struct GpuLight {
  glm::vec4 position_range{0.0f};  // w = range, 0 = infinite
  glm::vec4 color_type{0.0f};      // rgb = colour x intensity, a = LightType
  glm::vec4 direction{0.0f};       // direction the light travels (node -Z)
  glm::vec4 cone{0.0f};            // x = angle scale, y = angle offset (KHR_lights_punctual spot)
};

std::vector<GpuLight> pack_lights(const std::vector<WorldLight>& lights);
// Lights whose range can reach the box (infinite-range and directional lights always).
std::vector<uint32_t> lights_touching(const std::vector<GpuLight>& lights, const glm::vec3& lo, const glm::vec3& hi);

struct SurfacePoint {
  glm::vec3 position, normal, view;  // view: unit vector towards the eye
  glm::vec3 albedo;
  float metallic, roughness;
};

// Outgoing radiance from one light; returns false when the light adds nothing (out of range, outside the
// cone, or behind the surface), so workloads can count false positives.
bool shade_light(const GpuLight& l, const SurfacePoint& s, glm::vec3& radiance);

// The ambient light's specular reflection, occluded (--set specular_occlusion=on): the uniform grey
// ambient radiance times the split-sum environment BRDF in Karis' analytic fit ("Physically Based Shading
// on Mobile", 2014), times Lagarde's specular occlusion from the ambient occlusion `ao` (Lagarde and de
// Rousiers 2014: saturate((N.V + ao)^exp2(-16 roughness - 1) - 1 + ao)). F0 = mix(0.04, albedo, metallic).
glm::vec3 ambient_specular(const SurfacePoint& s, float ao, const glm::vec3& ambient);

// Fills material uniforms and texture bindings of a glTF material (nullptr = default material).
void bind_material(const Material* m, const GpuScene& g, MaterialUniforms& u, Bindings& b);

class MeshVS final : public VertexShader {
 public:
  const char* name() const override { return "mesh.vs"; }
  int varying_count() const override { return kMeshVaryings; }
  ShaderCost cost() const override { return {80, 0, kMeshVaryings, 0}; }
  void run(const ShaderResources& res, const VertexInput& in, VertexOutput& out) const override;
};
const MeshVS* mesh_vs();

// The material's surface at each lane of a quad (textures sampled per quad, so LODs are right).
// Returns alpha per lane. Normal maps without tangents use a frame from the quad's derivatives.
void evaluate_material(const FragmentQuad& q, SurfacePoint s[4], glm::vec3 emissive[4], float ao[4], float alpha[4]);

}  // namespace tessera
