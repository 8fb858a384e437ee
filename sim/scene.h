// Scenes as Tessera sees them: decoded glTF 2.0 content (or the embedded default scene), independent of
// how a workload draws them. Loading validates everything it reads, so the pipeline never sees bad data.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <string>
#include <vector>

#include "sampler.h"

namespace tessera {

enum class AlphaMode : uint8_t { Opaque, Mask, Blend };

struct TextureRef {
  int image = -1;        // index into Scene::images, -1 = none
  int texcoord = 0;      // TEXCOORD_n set
  SamplerDesc sampler;   // from the glTF sampler (defaults: repeat, linear-mipmap-linear)
  float scale = 1.0f;    // normalTexture.scale / occlusionTexture.strength
};

struct Material {
  std::string name;
  glm::vec4 base_color_factor{1.0f};
  TextureRef base_color;           // sRGB image
  float metallic_factor = 1.0f, roughness_factor = 1.0f;
  TextureRef metallic_roughness;   // linear; B = metallic, G = roughness
  TextureRef normal;               // linear, tangent space
  TextureRef occlusion;            // linear, R
  TextureRef emissive;             // sRGB image
  glm::vec3 emissive_factor{0.0f};
  float emissive_strength = 1.0f;  // KHR_materials_emissive_strength
  AlphaMode alpha_mode = AlphaMode::Opaque;
  float alpha_cutoff = 0.5f;
  bool double_sided = false;
};

// Decoded image, 8-bit RGBA, row 0 at the top; `srgb` tells how materials use it.
struct Image {
  std::string name;
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> rgba8;
  bool srgb = false;
  // The file's encoded bytes (PNG/JPEG as stored in the glTF), empty for procedural images. Traces store
  // these rather than the pixels; decode_image_rgba8 of them gives exactly rgba8.
  std::vector<uint8_t> encoded;
  std::string mime_type;  // e.g. "image/png"; empty when unknown or not encoded
};

// Decodes a PNG/JPEG (stb_image) to 8-bit RGBA, row 0 at the top, exactly as the glTF loader does
// (16-bit channels rounded to 8 bits). False when the bytes cannot be decoded.
bool decode_image_rgba8(const uint8_t* encoded, size_t bytes, uint32_t& width, uint32_t& height,
                        std::vector<uint8_t>& rgba8);

// One glTF mesh primitive, always triangles (strips and fans are converted), attributes de-interleaved.
struct Primitive {
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;    // empty = flat normals are computed by the loader
  std::vector<glm::vec4> tangents;   // empty = none (shaders derive a frame from derivatives)
  std::vector<glm::vec2> uv0, uv1;
  std::vector<glm::vec4> colors;     // COLOR_0, empty = white
  std::vector<uint32_t> indices;     // empty = non-indexed (vertices in order)
  int material = -1;                 // -1 = glTF default material
  glm::vec3 bounds_min{0.0f}, bounds_max{0.0f};  // object space
  uint32_t vertex_count() const { return uint32_t(positions.size()); }
  uint32_t index_count() const { return indices.empty() ? uint32_t(positions.size()) : uint32_t(indices.size()); }
};

struct Mesh {
  std::string name;
  std::vector<Primitive> primitives;
};

enum class LightType : uint8_t { Point, Spot, Directional };

struct Light {  // KHR_lights_punctual
  std::string name;
  LightType type = LightType::Point;
  glm::vec3 color{1.0f};
  float intensity = 1.0f;      // candela (point/spot), lux (directional)
  float range = 0.0f;          // 0 = infinite; otherwise the windowed falloff reaches 0 at range
  float inner_cone_rad = 0.0f, outer_cone_rad = 0.7853982f;
};

struct Camera {  // perspective only; orthographic cameras are rejected at load
  std::string name;
  float yfov_rad = 0.8f;
  float aspect = 0.0f;   // 0 = from the viewport
  float znear = 0.1f;
  float zfar = 0.0f;     // 0 = infinite
};

struct Node {
  std::string name;
  int parent = -1;
  std::vector<int> children;
  int mesh = -1, camera = -1, light = -1;
  glm::vec3 translation{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};  // w, x, y, z
  glm::vec3 scale{1.0f};
  bool has_matrix = false;
  glm::mat4 matrix{1.0f};                      // used when has_matrix
  std::vector<glm::mat4> instances;            // EXT_mesh_gpu_instancing local transforms (empty = one)
  glm::mat4 local() const;
};

enum class AnimPath : uint8_t { Translation, Rotation, Scale };
enum class AnimInterp : uint8_t { Linear, Step, CubicSpline };

struct AnimChannel {
  int node = -1;
  AnimPath path = AnimPath::Translation;
  AnimInterp interp = AnimInterp::Linear;
  std::vector<float> times;          // seconds, increasing
  std::vector<glm::vec4> values;     // xyz or quaternion xyzw; CUBICSPLINE: in-tangent, value, out-tangent
};

struct Animation {
  std::string name;
  std::vector<AnimChannel> channels;
  float duration_s() const;
};

// A mesh primitive placed in the world, in glTF draw order (node tree depth first, then instances).
struct DrawItem {
  int mesh = -1, primitive = -1, node = -1;
  glm::mat4 world{1.0f};
  glm::vec3 world_min{0.0f}, world_max{0.0f};   // world-space bounds of the primitive
};

struct WorldLight {
  Light light;
  glm::vec3 position{0.0f};
  glm::vec3 direction{0.0f, 0.0f, -1.0f};  // light's -Z in world space
};

struct WorldCamera {
  Camera camera;
  glm::mat4 world{1.0f};
};

// The scene at one instant: every transform and animation resolved.
struct SceneInstant {
  std::vector<DrawItem> draws;
  std::vector<WorldLight> lights;
  std::vector<WorldCamera> cameras;
  glm::vec3 bounds_min{0.0f}, bounds_max{0.0f};  // of all draws
};

struct Scene {
  std::string name;      // file stem, or "default"
  std::string source;    // path, or "embedded"
  std::vector<Mesh> meshes;
  std::vector<Material> materials;
  std::vector<Image> images;
  std::vector<Light> lights;
  std::vector<Camera> cameras;
  std::vector<Node> nodes;
  std::vector<int> roots;          // nodes of the displayed glTF scene
  std::vector<Animation> animations;

  // Resolve the node tree at time t (seconds): animations sampled (looping each animation), node order kept.
  SceneInstant evaluate(float time_s) const;
  size_t triangle_count() const;   // drawn triangles at t = 0, instances included
};

// glTF 2.0 (.gltf or .glb). Throws InputError with "<file>: <problem>" on anything malformed,
// truncated or unsupported; never crashes on bad input.
Scene load_gltf(const std::string& path);
// Buffers and images whose URI is absolute or climbs out of the glTF's folder (`..`) are bad input unless
// allow_outside_files (the CLI's --allow-outside-files), as is a lookup relative to the current directory.
struct GltfOptions {
  bool allow_outside_files = false;
};
Scene load_gltf(const std::string& path, const GltfOptions& options);
// Embedded deterministic default scene: a courtyard with columns and arches, glossy floor, hundreds
// of point and spot lights, emissive objects, a glass pane and an animated object.
Scene make_default_scene();
// Write a scene as binary glTF so other tools can render exactly the same content. Throws InputError
// when the file cannot be written.
void export_glb(const Scene& scene, const std::string& path);

}  // namespace tessera
