// Binary glTF export of a Scene, so other renderers (and load_gltf) see exactly the same content:
// one buffer, PNG images embedded in buffer views, TRS or matrix nodes, EXT_mesh_gpu_instancing,
// KHR_lights_punctual, KHR_materials_emissive_strength and TRS animations.
#include <tiny_gltf.h>

#include <cmath>
#include <limits>
#include <filesystem>
#include <fstream>
#include <glm/gtx/matrix_decompose.hpp>
#include <map>
#include <stb_image_write.h>
#include <tuple>

#include "sim/common.h"
#include "sim/scene.h"

namespace tessera {
namespace {

using tinygltf::Value;

class Exporter {
 public:
  explicit Exporter(const std::string& path) : path_(path) { m_.buffers.emplace_back(); }

  tinygltf::Model build(const Scene& s) {
    m_.asset.version = "2.0";
    m_.asset.generator = std::string("Tessera ") + kVersion;
    for (size_t i = 0; i < s.images.size(); ++i) add_image(s.images[i], i);
    for (const Material& mat : s.materials) add_material(mat);
    for (const Mesh& mesh : s.meshes) add_mesh(mesh);
    for (const Camera& c : s.cameras) add_camera(c);
    for (const Light& l : s.lights) add_light(l);
    // Fallback nodes for instances that are not TRS are appended after the scene's own nodes, so
    // the scene's node indices (animation targets, children) stay valid.
    m_.nodes.resize(s.nodes.size());
    for (size_t i = 0; i < s.nodes.size(); ++i) add_node(s, i);
    for (size_t i = 0; i < s.animations.size(); ++i) add_animation(s.animations[i]);
    tinygltf::Scene sc;
    sc.name = s.name;
    sc.nodes = s.roots;
    m_.scenes.push_back(sc);
    m_.defaultScene = 0;
    if (uses_instancing_) {
      m_.extensionsUsed.push_back("EXT_mesh_gpu_instancing");
      // Without it a viewer would draw one instance instead of all of them.
      m_.extensionsRequired.push_back("EXT_mesh_gpu_instancing");
    }
    if (uses_emissive_strength_) m_.extensionsUsed.push_back("KHR_materials_emissive_strength");
    m_.buffers[0].data = std::move(bin_);
    if (m_.buffers[0].data.empty()) m_.buffers.clear();
    return std::move(m_);
  }

 private:
  [[noreturn]] void fail(const std::string& problem) const { throw InputError(path_ + ": " + problem); }

  int add_view(const void* data, size_t bytes, int target) {
    while (bin_.size() % 4) bin_.push_back(0);  // glTF: accessor data 4-byte aligned
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = bin_.size();
    v.byteLength = bytes;
    v.target = target;
    const auto* p = static_cast<const uint8_t*>(data);
    bin_.insert(bin_.end(), p, p + bytes);
    m_.bufferViews.push_back(v);
    return int(m_.bufferViews.size()) - 1;
  }

  // Float accessor over `count` elements of `comps` floats each.
  int add_floats(const float* data, size_t count, int comps, int type, int target, bool min_max) {
    tinygltf::Accessor a;
    a.bufferView = add_view(data, count * size_t(comps) * sizeof(float), target);
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.count = count;
    a.type = type;
    if (min_max && count > 0) {
      a.minValues.assign(size_t(comps), std::numeric_limits<double>::max());
      a.maxValues.assign(size_t(comps), std::numeric_limits<double>::lowest());
      for (size_t i = 0; i < count; ++i)
        for (int c = 0; c < comps; ++c) {
          const double v = data[i * size_t(comps) + size_t(c)];
          a.minValues[size_t(c)] = std::min(a.minValues[size_t(c)], v);
          a.maxValues[size_t(c)] = std::max(a.maxValues[size_t(c)], v);
        }
    }
    m_.accessors.push_back(a);
    return int(m_.accessors.size()) - 1;
  }

  template <class V>
  int add_vecs(const std::vector<V>& v, int type, bool min_max = false, int target = TINYGLTF_TARGET_ARRAY_BUFFER) {
    return add_floats(&v[0][0], v.size(), V::length(), type, target, min_max);
  }

  void add_image(const Image& img, size_t index) {
    if (img.width == 0 || img.height == 0 || img.rgba8.size() != size_t(img.width) * img.height * 4)
      fail("image " + std::to_string(index) + " is empty or inconsistent, cannot export");
    std::vector<uint8_t> png;
    auto sink = [](void* ctx, void* data, int size) {
      auto* out = static_cast<std::vector<uint8_t>*>(ctx);
      out->insert(out->end(), static_cast<uint8_t*>(data), static_cast<uint8_t*>(data) + size);
    };
    if (!stbi_write_png_to_func(sink, &png, int(img.width), int(img.height), 4, img.rgba8.data(), int(img.width * 4)))
      fail("image " + std::to_string(index) + " could not be encoded as PNG");
    tinygltf::Image gi;
    gi.name = img.name;
    gi.mimeType = "image/png";
    gi.bufferView = add_view(png.data(), png.size(), 0);
    m_.images.push_back(gi);
  }

  int sampler_index(const SamplerDesc& d) {
    tinygltf::Sampler s;
    s.magFilter = d.mag == Filter::Nearest ? TINYGLTF_TEXTURE_FILTER_NEAREST : TINYGLTF_TEXTURE_FILTER_LINEAR;
    const bool lin = d.min == Filter::Linear;
    switch (d.mip) {
      case MipFilter::None: s.minFilter = lin ? TINYGLTF_TEXTURE_FILTER_LINEAR : TINYGLTF_TEXTURE_FILTER_NEAREST; break;
      case MipFilter::Nearest:
        s.minFilter = lin ? TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_NEAREST : TINYGLTF_TEXTURE_FILTER_NEAREST_MIPMAP_NEAREST;
        break;
      case MipFilter::Linear:
        s.minFilter = lin ? TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR : TINYGLTF_TEXTURE_FILTER_NEAREST_MIPMAP_LINEAR;
        break;
    }
    auto wrap = [](Wrap w) {
      switch (w) {
        case Wrap::ClampToEdge: return TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
        case Wrap::MirroredRepeat: return TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT;
        default: return TINYGLTF_TEXTURE_WRAP_REPEAT;
      }
    };
    s.wrapS = wrap(d.wrap_u);
    s.wrapT = wrap(d.wrap_v);
    const auto key = std::make_tuple(s.magFilter, s.minFilter, s.wrapS, s.wrapT);
    auto it = samplers_.find(key);
    if (it != samplers_.end()) return it->second;
    m_.samplers.push_back(s);
    return samplers_[key] = int(m_.samplers.size()) - 1;
  }

  // glTF texture for (image, sampler), shared by every material slot that uses the same pair.
  int texture_index(const TextureRef& r) {
    if (r.image < 0) return -1;
    if (size_t(r.image) >= m_.images.size()) fail("a material refers to missing image " + std::to_string(r.image));
    const int sampler = sampler_index(r.sampler);
    const auto key = std::make_pair(r.image, sampler);
    auto it = textures_.find(key);
    if (it != textures_.end()) return it->second;
    tinygltf::Texture t;
    t.source = r.image;
    t.sampler = sampler;
    m_.textures.push_back(t);
    return textures_[key] = int(m_.textures.size()) - 1;
  }

  void add_material(const Material& s) {
    tinygltf::Material g;
    g.name = s.name;
    auto& pbr = g.pbrMetallicRoughness;
    pbr.baseColorFactor.assign(&s.base_color_factor[0], &s.base_color_factor[0] + 4);
    pbr.metallicFactor = s.metallic_factor;
    pbr.roughnessFactor = s.roughness_factor;
    pbr.baseColorTexture.index = texture_index(s.base_color);
    pbr.baseColorTexture.texCoord = s.base_color.texcoord;
    pbr.metallicRoughnessTexture.index = texture_index(s.metallic_roughness);
    pbr.metallicRoughnessTexture.texCoord = s.metallic_roughness.texcoord;
    g.normalTexture.index = texture_index(s.normal);
    g.normalTexture.texCoord = s.normal.texcoord;
    g.normalTexture.scale = s.normal.scale;
    g.occlusionTexture.index = texture_index(s.occlusion);
    g.occlusionTexture.texCoord = s.occlusion.texcoord;
    g.occlusionTexture.strength = s.occlusion.scale;
    g.emissiveTexture.index = texture_index(s.emissive);
    g.emissiveTexture.texCoord = s.emissive.texcoord;
    g.emissiveFactor.assign(&s.emissive_factor[0], &s.emissive_factor[0] + 3);
    g.alphaMode = s.alpha_mode == AlphaMode::Blend ? "BLEND" : s.alpha_mode == AlphaMode::Mask ? "MASK" : "OPAQUE";
    g.alphaCutoff = s.alpha_cutoff;
    g.doubleSided = s.double_sided;
    if (s.emissive_strength != 1.0f) {
      Value::Object ext{{"emissiveStrength", Value(double(s.emissive_strength))}};
      g.extensions["KHR_materials_emissive_strength"] = Value(std::move(ext));
      uses_emissive_strength_ = true;
    }
    m_.materials.push_back(g);
  }

  void add_mesh(const Mesh& mesh) {
    tinygltf::Mesh g;
    g.name = mesh.name;
    for (const Primitive& p : mesh.primitives) {
      if (p.positions.empty()) continue;
      tinygltf::Primitive gp;
      gp.mode = TINYGLTF_MODE_TRIANGLES;
      gp.material = p.material;
      gp.attributes["POSITION"] = add_vecs(p.positions, TINYGLTF_TYPE_VEC3, true);  // min/max required
      if (!p.normals.empty()) gp.attributes["NORMAL"] = add_vecs(p.normals, TINYGLTF_TYPE_VEC3);
      if (!p.tangents.empty()) gp.attributes["TANGENT"] = add_vecs(p.tangents, TINYGLTF_TYPE_VEC4);
      if (!p.uv0.empty()) gp.attributes["TEXCOORD_0"] = add_vecs(p.uv0, TINYGLTF_TYPE_VEC2);
      if (!p.uv1.empty()) gp.attributes["TEXCOORD_1"] = add_vecs(p.uv1, TINYGLTF_TYPE_VEC2);
      if (!p.colors.empty()) gp.attributes["COLOR_0"] = add_vecs(p.colors, TINYGLTF_TYPE_VEC4);
      if (!p.indices.empty()) {
        tinygltf::Accessor a;
        a.bufferView = add_view(p.indices.data(), p.indices.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
        a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
        a.count = p.indices.size();
        a.type = TINYGLTF_TYPE_SCALAR;
        m_.accessors.push_back(a);
        gp.indices = int(m_.accessors.size()) - 1;
      }
      g.primitives.push_back(gp);
    }
    m_.meshes.push_back(g);
  }

  void add_camera(const Camera& c) {
    tinygltf::Camera g;
    g.name = c.name;
    g.type = "perspective";
    g.perspective.yfov = c.yfov_rad;
    g.perspective.aspectRatio = c.aspect;
    g.perspective.znear = c.znear;
    g.perspective.zfar = c.zfar;  // 0 = infinite, as in tinygltf
    m_.cameras.push_back(g);
  }

  void add_light(const Light& l) {
    tinygltf::Light g;
    g.name = l.name;
    g.type = l.type == LightType::Spot ? "spot" : l.type == LightType::Directional ? "directional" : "point";
    g.color = {l.color.x, l.color.y, l.color.z};
    g.intensity = l.intensity;
    g.range = l.range;
    g.spot.innerConeAngle = l.inner_cone_rad;
    g.spot.outerConeAngle = l.outer_cone_rad;
    m_.lights.push_back(g);
  }

  static std::vector<double> to_doubles(const float* p, int n) { return std::vector<double>(p, p + n); }

  // Instance matrix as TRS when it is one (decomposition recomposes to the same matrix).
  static bool as_trs(const glm::mat4& m, glm::vec3& t, glm::quat& r, glm::vec3& s) {
    glm::vec3 skew;
    glm::vec4 persp;
    if (!glm::decompose(m, s, r, t, skew, persp)) return false;
    r = glm::normalize(r);
    Node x;
    x.translation = t;
    x.rotation = r;
    x.scale = s;
    const glm::mat4 back = x.local();
    for (int c = 0; c < 4; ++c)
      for (int k = 0; k < 4; ++k)
        if (std::abs(back[c][k] - m[c][k]) > 1e-5f * (1.0f + std::abs(m[c][k]))) return false;
    return true;
  }

  void add_node(const Scene& s, size_t i) {
    const Node& n = s.nodes[i];
    tinygltf::Node g;
    g.name = n.name;
    g.camera = n.camera;
    g.children = n.children;
    if (n.has_matrix) {
      g.matrix = to_doubles(&n.matrix[0][0], 16);
    } else {
      if (n.translation != glm::vec3(0.0f)) g.translation = to_doubles(&n.translation[0], 3);
      if (n.rotation != glm::quat(1, 0, 0, 0)) g.rotation = {n.rotation.x, n.rotation.y, n.rotation.z, n.rotation.w};
      if (n.scale != glm::vec3(1.0f)) g.scale = to_doubles(&n.scale[0], 3);
    }
    if (n.light >= 0) g.extensions["KHR_lights_punctual"] = Value(Value::Object{{"light", Value(n.light)}});
    if (n.mesh >= 0 && !n.instances.empty()) {
      std::vector<glm::vec3> t(n.instances.size()), sc(n.instances.size());
      std::vector<glm::vec4> r(n.instances.size());
      bool trs = true;
      for (size_t k = 0; k < n.instances.size() && trs; ++k) {
        glm::quat q;
        trs = as_trs(n.instances[k], t[k], q, sc[k]);
        r[k] = glm::vec4(q.x, q.y, q.z, q.w);
      }
      if (trs) {
        Value::Object attrs{{"TRANSLATION", Value(add_vecs(t, TINYGLTF_TYPE_VEC3, false, 0))},
                            {"ROTATION", Value(add_vecs(r, TINYGLTF_TYPE_VEC4, false, 0))},
                            {"SCALE", Value(add_vecs(sc, TINYGLTF_TYPE_VEC3, false, 0))}};
        g.extensions["EXT_mesh_gpu_instancing"] = Value(Value::Object{{"attributes", Value(std::move(attrs))}});
        g.mesh = n.mesh;
        uses_instancing_ = true;
      } else {
        // Shear or projection in an instance: one child node per instance instead, drawn before the
        // node's own children as the instances would be.
        std::vector<int> kids;
        for (const glm::mat4& inst : n.instances) {
          tinygltf::Node c;
          c.name = n.name + "_instance" + std::to_string(kids.size());
          c.mesh = n.mesh;
          c.matrix = to_doubles(&inst[0][0], 16);
          m_.nodes.push_back(c);
          kids.push_back(int(m_.nodes.size()) - 1);
        }
        g.children.insert(g.children.begin(), kids.begin(), kids.end());
      }
    } else {
      g.mesh = n.mesh;
    }
    m_.nodes[i] = std::move(g);
  }

  void add_animation(const Animation& a) {
    tinygltf::Animation g;
    g.name = a.name;
    for (const AnimChannel& c : a.channels) {
      if (c.node < 0 || c.times.empty()) continue;
      tinygltf::AnimationSampler smp;
      smp.input = add_floats(c.times.data(), c.times.size(), 1, TINYGLTF_TYPE_SCALAR, 0, true);  // min/max required
      if (c.path == AnimPath::Rotation) {
        smp.output = add_vecs(c.values, TINYGLTF_TYPE_VEC4, false, 0);
      } else {
        std::vector<glm::vec3> v3(c.values.begin(), c.values.end());
        smp.output = add_vecs(v3, TINYGLTF_TYPE_VEC3, false, 0);
      }
      smp.interpolation = c.interp == AnimInterp::Step ? "STEP" : c.interp == AnimInterp::CubicSpline ? "CUBICSPLINE" : "LINEAR";
      g.samplers.push_back(smp);
      tinygltf::AnimationChannel ch;
      ch.sampler = int(g.samplers.size()) - 1;
      ch.target_node = c.node;
      ch.target_path = c.path == AnimPath::Rotation ? "rotation" : c.path == AnimPath::Scale ? "scale" : "translation";
      g.channels.push_back(ch);
    }
    m_.animations.push_back(g);
  }

  const std::string& path_;
  tinygltf::Model m_;
  std::vector<uint8_t> bin_;
  std::map<std::tuple<int, int, int, int>, int> samplers_;
  std::map<std::pair<int, int>, int> textures_;
  bool uses_instancing_ = false, uses_emissive_strength_ = false;
};

}  // namespace

void export_glb(const Scene& scene, const std::string& path) {
  tinygltf::Model model = Exporter(path).build(scene);
  // A temporary name in the same folder, renamed at the end, so readers never see a partial file.
  const std::string tmp = path + ".tmp";
  bool ok = false;
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw InputError(path + ": cannot write file (cannot create " + tmp + ")");
    tinygltf::TinyGLTF gltf;
    ok = gltf.WriteGltfSceneToStream(&model, f, false, true);
    f.flush();
    ok = ok && f.good();
  }
  std::error_code ec;
  if (!ok) {
    std::filesystem::remove(tmp, ec);
    throw InputError(path + ": cannot write file (write failed)");
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw InputError(path + ": cannot write file (" + ec.message() + ")");
  }
}

}  // namespace tessera
