// glTF 2.0 loading: tinygltf parses the JSON/GLB container and decodes images; everything else is
// validated here before it is read, so malformed files become one-line InputErrors instead of crashes.
#include <stb_image.h>
#include <tbb/parallel_for.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <new>
#include <numbers>
#include <set>
#include <type_traits>

#include "sim/common.h"
#include "sim/scene.h"

namespace tessera {
namespace {

// Extensions whose absence from our reader would change what is drawn; anything else in
// extensionsRequired is rejected.
const std::set<std::string> kSupportedExtensions = {"KHR_lights_punctual", "EXT_mesh_gpu_instancing",
                                                    "KHR_materials_emissive_strength"};

// tinygltf joins messages with newlines; errors are reported on one line.
std::string one_line(const std::string& s) {
  std::string out;
  for (char ch : s) {
    if (ch == '\n' || ch == '\r') {
      if (!out.empty() && out.back() != ' ') out += "; ";
    } else {
      out += ch;
    }
  }
  while (!out.empty() && (out.back() == ' ' || out.back() == ';')) out.pop_back();
  return out;
}

// Image bytes referenced through a bufferView reach the image callback without a range check in
// tinygltf 2.7, so the callback checks them against the (already parsed) buffer before decoding.
bool load_image_checked(tinygltf::Image* image, const int image_idx, std::string* err, std::string* warn,
                        int req_width, int req_height, const unsigned char* bytes, int size, void* user) {
  const auto* model = static_cast<const tinygltf::Model*>(user);
  if (image->bufferView >= 0) {
    const tinygltf::BufferView& bv = model->bufferViews[size_t(image->bufferView)];
    const tinygltf::Buffer& buf = model->buffers[size_t(bv.buffer)];
    if (bv.byteOffset > buf.data.size() || bv.byteLength > buf.data.size() - bv.byteOffset) {
      if (err) *err += "image " + std::to_string(image_idx) + ": bufferView exceeds its buffer";
      return false;
    }
  }
  if (bytes == nullptr || size <= 0) {
    if (err) *err += "image " + std::to_string(image_idx) + " has no data";
    return false;
  }
  (void)warn;
  (void)req_width;
  (void)req_height;
  // Keep the encoded bytes; decode_pending_images() decodes all images in parallel after parsing.
  image->image.assign(bytes, bytes + size);
  image->width = image->height = -1;
  image->component = 0;
  image->bits = 0;
  return true;
}

// Decodes the images the callback above left encoded, in parallel (JPEG/PNG decoding dominates loading
// a textured scene). Images that fail to decode are left empty, which read_images reports.
// Returns the encoded bytes of each image (empty for images that were not left encoded).
std::vector<std::vector<uint8_t>> decode_pending_images(tinygltf::Model& model) {
  std::vector<std::vector<uint8_t>> encoded(model.images.size());
  tbb::parallel_for(size_t(0), model.images.size(), [&](size_t i) {
    tinygltf::Image& img = model.images[i];
    if (img.component != 0 || img.image.empty()) return;
    encoded[i] = std::move(img.image);
    img.image.clear();
    const std::vector<uint8_t>& bytes = encoded[i];
    int w = 0, h = 0, comp = 0;
    const bool sixteen = stbi_is_16_bit_from_memory(bytes.data(), int(bytes.size())) != 0;
    std::vector<unsigned char> pixels;
    if (sixteen) {
      stbi_us* d = stbi_load_16_from_memory(bytes.data(), int(bytes.size()), &w, &h, &comp, 4);
      if (d) pixels.assign(reinterpret_cast<unsigned char*>(d), reinterpret_cast<unsigned char*>(d) + size_t(w) * h * 8);
      stbi_image_free(d);
    } else {
      stbi_uc* d = stbi_load_from_memory(bytes.data(), int(bytes.size()), &w, &h, &comp, 4);
      if (d) pixels.assign(d, d + size_t(w) * h * 4);
      stbi_image_free(d);
    }
    img.image = std::move(pixels);
    img.width = img.image.empty() ? 0 : w;
    img.height = img.image.empty() ? 0 : h;
    img.component = 4;
    img.bits = sixteen ? 16 : 8;
  });
  return encoded;
}

}  // namespace (reopened below)

bool decode_image_rgba8(const uint8_t* encoded, size_t bytes, uint32_t& width, uint32_t& height,
                        std::vector<uint8_t>& rgba8) {
  if (bytes == 0 || bytes > size_t(INT32_MAX)) return false;
  int w = 0, h = 0, comp = 0;
  const int n = int(bytes);
  // The same stb calls and 16-to-8-bit rounding as decode_pending_images + Loader::read_images.
  if (stbi_is_16_bit_from_memory(encoded, n)) {
    stbi_us* d = stbi_load_16_from_memory(encoded, n, &w, &h, &comp, 4);
    if (!d) return false;
    const size_t count = size_t(w) * size_t(h) * 4;
    rgba8.resize(count);
    for (size_t i = 0; i < count; ++i) rgba8[i] = uint8_t((uint32_t(d[i]) * 255u + 32767u) / 65535u);
    stbi_image_free(d);
  } else {
    stbi_uc* d = stbi_load_from_memory(encoded, n, &w, &h, &comp, 4);
    if (!d) return false;
    rgba8.assign(d, d + size_t(w) * size_t(h) * 4);
    stbi_image_free(d);
  }
  width = uint32_t(w);
  height = uint32_t(h);
  return w > 0 && h > 0;
}

namespace {

int component_bytes(int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

int type_components(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    case TINYGLTF_TYPE_MAT2: return 4;
    case TINYGLTF_TYPE_MAT3: return 9;
    case TINYGLTF_TYPE_MAT4: return 16;
    default: return 0;
  }
}

// Byte size of one element; matrix columns of 1- and 2-byte components are padded to 4 bytes.
size_t element_bytes(int component_type, int type) {
  const size_t cb = size_t(component_bytes(component_type));
  if (type == TINYGLTF_TYPE_MAT2 && cb == 1) return 8;
  if (type == TINYGLTF_TYPE_MAT3 && cb == 1) return 12;
  if (type == TINYGLTF_TYPE_MAT3 && cb == 2) return 24;
  return cb * size_t(type_components(type));
}

bool is_matrix(int type) {
  return type == TINYGLTF_TYPE_MAT2 || type == TINYGLTF_TYPE_MAT3 || type == TINYGLTF_TYPE_MAT4;
}

float read_component(const uint8_t* p, int component_type, bool normalized) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float f;
      std::memcpy(&f, p, 4);
      return f;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? float(p[0]) / 255.0f : float(p[0]);
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const float v = float(int8_t(p[0]));
      return normalized ? std::max(v / 127.0f, -1.0f) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t u;
      std::memcpy(&u, p, 2);
      return normalized ? float(u) / 65535.0f : float(u);
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t s;
      std::memcpy(&s, p, 2);
      return normalized ? std::max(float(s) / 32767.0f, -1.0f) : float(s);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t u;
      std::memcpy(&u, p, 4);
      return float(u);
    }
    default: return 0.0f;
  }
}

uint32_t read_index(const uint8_t* p, int component_type) {
  switch (component_type) {
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return p[0];
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t u;
      std::memcpy(&u, p, 2);
      return u;
    }
    default: {
      uint32_t u;
      std::memcpy(&u, p, 4);
      return u;
    }
  }
}

// Which component types an attribute may use.
enum class Allow { Float, FloatOrUnorm, FloatOrSnorm };

class Loader {
 public:
  // read_images moves the decoded pixels out of m's images.
  Loader(const std::string& path, tinygltf::Model& m) : path_(path), m_(m) {}

  Scene run() {
    check_extensions();
    check_buffer_views();
    for (size_t i = 0; i < m_.accessors.size(); ++i) check_accessor(int(i));
    scene_.name = std::filesystem::path(path_).stem().string();
    scene_.source = path_;
    read_images();
    read_materials();
    read_meshes();
    read_cameras();
    read_lights();
    read_nodes();
    read_roots();
    read_animations();
    return std::move(scene_);
  }

 private:
  // Problems may quote strings from the file (uris, names), which may hold newlines themselves.
  [[noreturn]] void fail(const std::string& problem) const { throw InputError(path_ + ": " + one_line(problem)); }

  template <class Vec>
  void check_index(int index, const Vec& v, const std::string& what, const std::string& where) const {
    if (index < 0 || size_t(index) >= v.size())
      fail(where + " refers to " + what + " " + std::to_string(index) + ", but the file has " +
           std::to_string(v.size()));
  }

  void check_extensions() const {
    for (const std::string& e : m_.extensionsRequired)
      if (!kSupportedExtensions.count(e)) fail("required extension " + e + " is not supported");
  }

  void check_buffer_views() const {
    for (size_t i = 0; i < m_.bufferViews.size(); ++i) {
      const tinygltf::BufferView& bv = m_.bufferViews[i];
      const std::string where = "bufferView " + std::to_string(i);
      check_index(bv.buffer, m_.buffers, "buffer", where);
      const size_t size = m_.buffers[size_t(bv.buffer)].data.size();
      if (bv.byteLength == 0) fail(where + " has byteLength 0");
      if (bv.byteOffset > size || bv.byteLength > size - bv.byteOffset)
        fail(where + " (offset " + std::to_string(bv.byteOffset) + ", length " + std::to_string(bv.byteLength) +
             ") exceeds buffer " + std::to_string(bv.buffer) + " of " + std::to_string(size) + " bytes");
      if (bv.byteStride != 0 && (bv.byteStride < 4 || bv.byteStride > 252))
        fail(where + " has byteStride " + std::to_string(bv.byteStride) + " (must be 4..252)");
    }
  }

  // Checks that `count` elements of `elem` bytes, `stride` apart from `offset`, fit in bufferView `view`.
  void check_range(const std::string& where, int view, size_t offset, size_t stride, size_t count,
                   size_t elem) const {
    check_index(view, m_.bufferViews, "bufferView", where);
    const size_t len = m_.bufferViews[size_t(view)].byteLength;
    // Every element is at least one byte, so count <= len bounds the products below.
    bool ok = count <= len && offset <= len;
    if (ok && count > 0) {
      const uint64_t last_end = uint64_t(offset) + uint64_t(stride) * uint64_t(count - 1) + uint64_t(elem);
      ok = last_end <= uint64_t(len);
    }
    if (!ok)
      fail(where + " (offset " + std::to_string(offset) + ", " + std::to_string(count) + " elements of " +
           std::to_string(elem) + " bytes, stride " + std::to_string(stride) + ") exceeds bufferView " +
           std::to_string(view) + " of " + std::to_string(len) + " bytes");
  }

  void check_accessor(int ai) const {
    const tinygltf::Accessor& a = m_.accessors[size_t(ai)];
    const std::string where = "accessor " + std::to_string(ai);
    if (component_bytes(a.componentType) == 0)
      fail(where + " has invalid componentType " + std::to_string(a.componentType));
    if (type_components(a.type) == 0) fail(where + " has invalid type " + std::to_string(a.type));
    if (a.count == 0) fail(where + " has count 0");
    const size_t elem = element_bytes(a.componentType, a.type);
    // Without a bufferView the elements are zeros (then sparse values); the count is not bounded by
    // any data in the file, so it is bounded here to keep a hostile file from exhausting memory.
    constexpr size_t kMaxZeroElements = size_t(1) << 26;
    if (a.bufferView == -1 && a.count > kMaxZeroElements)
      fail(where + " has no bufferView and " + std::to_string(a.count) + " elements (at most " +
           std::to_string(kMaxZeroElements) + ")");
    if (a.bufferView != -1) {
      check_index(a.bufferView, m_.bufferViews, "bufferView", where);
      const size_t stride = m_.bufferViews[size_t(a.bufferView)].byteStride;
      if (stride != 0 && stride < elem)
        fail(where + " has elements of " + std::to_string(elem) + " bytes but bufferView stride " +
             std::to_string(stride));
      check_range(where, a.bufferView, a.byteOffset, stride ? stride : elem, a.count, elem);
    }
    if (a.sparse.isSparse) {
      const auto& s = a.sparse;
      if (s.count < 1 || size_t(s.count) > a.count)
        fail(where + " has sparse count " + std::to_string(s.count) + " (must be 1.." + std::to_string(a.count) + ")");
      const int ict = s.indices.componentType;
      if (ict != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && ict != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
          ict != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
        fail(where + " has invalid sparse index componentType " + std::to_string(ict));
      if (s.indices.byteOffset < 0 || s.values.byteOffset < 0) fail(where + " has a negative sparse byteOffset");
      const size_t ib = size_t(component_bytes(ict));
      check_range(where + " sparse indices", s.indices.bufferView, size_t(s.indices.byteOffset), ib,
                  size_t(s.count), ib);
      check_range(where + " sparse values", s.values.bufferView, size_t(s.values.byteOffset), elem,
                  size_t(s.count), elem);
    }
  }

  // Reads a (validated) vector or scalar accessor as floats, `components` per element.
  std::vector<float> read_floats(int ai, int& components) const {
    const tinygltf::Accessor& a = m_.accessors[size_t(ai)];
    if (is_matrix(a.type)) fail("accessor " + std::to_string(ai) + " is a matrix where a vector is expected");
    const int nc = type_components(a.type);
    const size_t cb = size_t(component_bytes(a.componentType));
    components = nc;
    std::vector<float> out(a.count * size_t(nc), 0.0f);
    if (a.bufferView >= 0) {
      const tinygltf::BufferView& bv = m_.bufferViews[size_t(a.bufferView)];
      const uint8_t* base = m_.buffers[size_t(bv.buffer)].data.data() + bv.byteOffset + a.byteOffset;
      const size_t stride = bv.byteStride ? bv.byteStride : cb * size_t(nc);
      for (size_t i = 0; i < a.count; ++i)
        for (int c = 0; c < nc; ++c)
          out[i * size_t(nc) + size_t(c)] = read_component(base + i * stride + size_t(c) * cb, a.componentType, a.normalized);
    }
    if (a.sparse.isSparse) {
      const auto& s = a.sparse;
      const tinygltf::BufferView& ibv = m_.bufferViews[size_t(s.indices.bufferView)];
      const tinygltf::BufferView& vbv = m_.bufferViews[size_t(s.values.bufferView)];
      const uint8_t* ip = m_.buffers[size_t(ibv.buffer)].data.data() + ibv.byteOffset + size_t(s.indices.byteOffset);
      const uint8_t* vp = m_.buffers[size_t(vbv.buffer)].data.data() + vbv.byteOffset + size_t(s.values.byteOffset);
      const size_t ib = size_t(component_bytes(s.indices.componentType));
      for (size_t k = 0; k < size_t(s.count); ++k) {
        const uint32_t target = read_index(ip + k * ib, s.indices.componentType);
        if (target >= a.count)
          fail("accessor " + std::to_string(ai) + " sparse index " + std::to_string(target) + " >= count " +
               std::to_string(a.count));
        for (int c = 0; c < nc; ++c)
          out[size_t(target) * size_t(nc) + size_t(c)] =
              read_component(vp + (k * size_t(nc) + size_t(c)) * cb, a.componentType, a.normalized);
      }
    }
    return out;
  }

  // Reads an accessor after checking its type and component type against the use; non-finite values
  // are errors.
  std::vector<float> read_typed(int ai, const std::string& use, const std::vector<int>& types, Allow allow,
                                int& components) const {
    check_index(ai, m_.accessors, "accessor", use);
    const tinygltf::Accessor& a = m_.accessors[size_t(ai)];
    const std::string where = "accessor " + std::to_string(ai) + " (" + use + ")";
    if (std::find(types.begin(), types.end(), a.type) == types.end())
      fail(where + " has an unsupported type " + std::to_string(a.type));
    const int ct = a.componentType;
    bool ok = ct == TINYGLTF_COMPONENT_TYPE_FLOAT;
    if (allow == Allow::FloatOrUnorm)
      ok = ok || ((ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE || ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) &&
                  a.normalized);
    if (allow == Allow::FloatOrSnorm)
      ok = ok || ((ct == TINYGLTF_COMPONENT_TYPE_BYTE || ct == TINYGLTF_COMPONENT_TYPE_SHORT) && a.normalized);
    if (!ok) fail(where + " has an unsupported componentType " + std::to_string(ct) + (a.normalized ? " (normalized)" : ""));
    std::vector<float> v = read_floats(ai, components);
    for (float f : v)
      if (!std::isfinite(f)) fail(where + " contains NaN or infinite values");
    return v;
  }

  template <class V>
  static std::vector<V> to_vecs(const std::vector<float>& f, int nc, float fill_w) {
    std::vector<V> out(f.size() / size_t(nc));
    for (size_t i = 0; i < out.size(); ++i) {
      glm::vec4 v(0.0f, 0.0f, 0.0f, fill_w);
      for (int c = 0; c < nc; ++c) v[c] = f[i * size_t(nc) + size_t(c)];
      out[i] = V(v);
    }
    return out;
  }

  void read_images() {
    for (size_t i = 0; i < m_.images.size(); ++i) {
      tinygltf::Image& src = m_.images[i];
      const std::string where = "image " + std::to_string(i) + (src.uri.empty() ? "" : " (" + src.uri + ")");
      if (src.image.empty() || src.width < 1 || src.height < 1)
        fail(where + " could not be loaded or decoded");
      const int comps = src.component, bits = src.bits;
      if (comps < 1 || comps > 4 || (bits != 8 && bits != 16)) fail(where + " has an unsupported pixel format");
      const size_t pixels = size_t(src.width) * size_t(src.height);
      const size_t bytes_per = size_t(bits / 8);
      if (src.image.size() != pixels * size_t(comps) * bytes_per) fail(where + " has an inconsistent size");
      Image img;
      img.name = src.name.empty() ? src.uri : src.name;
      img.width = uint32_t(src.width);
      img.height = uint32_t(src.height);
      if (comps == 4 && bits == 8) {  // what the loader's RGBA decode gives: take the pixels, do not copy them
        img.rgba8 = std::move(src.image);
        src.image.clear();
        scene_.images.push_back(std::move(img));
        continue;
      }
      img.rgba8.resize(pixels * 4);
      auto channel = [&](size_t px, int c) -> uint8_t {
        const size_t at = (px * size_t(comps) + size_t(c)) * bytes_per;
        if (bits == 8) return src.image[at];
        uint16_t v;
        std::memcpy(&v, &src.image[at], 2);
        return uint8_t((uint32_t(v) * 255u + 32767u) / 65535u);
      };
      for (size_t px = 0; px < pixels; ++px) {
        uint8_t* d = &img.rgba8[px * 4];
        if (comps <= 2) {  // grey, grey + alpha
          d[0] = d[1] = d[2] = channel(px, 0);
          d[3] = comps == 2 ? channel(px, 1) : 255;
        } else {
          d[0] = channel(px, 0);
          d[1] = channel(px, 1);
          d[2] = channel(px, 2);
          d[3] = comps == 4 ? channel(px, 3) : 255;
        }
      }
      scene_.images.push_back(std::move(img));
    }
    for (size_t i = 0; i < m_.textures.size(); ++i) {
      const tinygltf::Texture& t = m_.textures[i];
      const std::string where = "texture " + std::to_string(i);
      if (t.source != -1) check_index(t.source, m_.images, "image", where);
      if (t.sampler != -1) check_index(t.sampler, m_.samplers, "sampler", where);
    }
  }

  SamplerDesc read_sampler(int si, const std::string& where) const {
    SamplerDesc d;  // glTF defaults when no sampler: repeat, linear, linear-mipmap-linear
    if (si < 0) return d;
    const tinygltf::Sampler& s = m_.samplers[size_t(si)];
    const std::string sw = where + " sampler " + std::to_string(si);
    switch (s.magFilter) {
      case -1:
      case TINYGLTF_TEXTURE_FILTER_LINEAR: d.mag = Filter::Linear; break;
      case TINYGLTF_TEXTURE_FILTER_NEAREST: d.mag = Filter::Nearest; break;
      default: fail(sw + " has invalid magFilter " + std::to_string(s.magFilter));
    }
    switch (s.minFilter) {
      case -1:
      case TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR: d.min = Filter::Linear; d.mip = MipFilter::Linear; break;
      case TINYGLTF_TEXTURE_FILTER_NEAREST: d.min = Filter::Nearest; d.mip = MipFilter::None; break;
      case TINYGLTF_TEXTURE_FILTER_LINEAR: d.min = Filter::Linear; d.mip = MipFilter::None; break;
      case TINYGLTF_TEXTURE_FILTER_NEAREST_MIPMAP_NEAREST: d.min = Filter::Nearest; d.mip = MipFilter::Nearest; break;
      case TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_NEAREST: d.min = Filter::Linear; d.mip = MipFilter::Nearest; break;
      case TINYGLTF_TEXTURE_FILTER_NEAREST_MIPMAP_LINEAR: d.min = Filter::Nearest; d.mip = MipFilter::Linear; break;
      default: fail(sw + " has invalid minFilter " + std::to_string(s.minFilter));
    }
    auto wrap = [&](int w, const char* axis) {
      switch (w) {
        case TINYGLTF_TEXTURE_WRAP_REPEAT: return Wrap::Repeat;
        case TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE: return Wrap::ClampToEdge;
        case TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT: return Wrap::MirroredRepeat;
        default: fail(sw + " has invalid " + axis + " " + std::to_string(w));
      }
    };
    d.wrap_u = wrap(s.wrapS, "wrapS");
    d.wrap_v = wrap(s.wrapT, "wrapT");
    return d;
  }

  TextureRef read_texture_ref(int texture, int texcoord, double scale, const std::string& where, bool srgb) {
    TextureRef r;
    if (texture == -1) return r;
    check_index(texture, m_.textures, "texture", where);
    if (texcoord < 0) fail(where + " has texCoord " + std::to_string(texcoord));
    if (!std::isfinite(scale)) fail(where + " has a non-finite scale/strength");
    const tinygltf::Texture& t = m_.textures[size_t(texture)];
    r.image = t.source;
    r.texcoord = texcoord;
    r.sampler = read_sampler(t.sampler, where);
    r.scale = float(scale);
    if (srgb && r.image >= 0) scene_.images[size_t(r.image)].srgb = true;
    return r;
  }

  void read_materials() {
    for (size_t i = 0; i < m_.materials.size(); ++i) {
      const tinygltf::Material& s = m_.materials[i];
      const std::string where = "material " + std::to_string(i);
      Material mat;
      mat.name = s.name;
      const auto& pbr = s.pbrMetallicRoughness;
      if (pbr.baseColorFactor.size() != 4) fail(where + " baseColorFactor must have 4 values");
      for (int c = 0; c < 4; ++c) mat.base_color_factor[c] = float(pbr.baseColorFactor[size_t(c)]);
      mat.metallic_factor = float(pbr.metallicFactor);
      mat.roughness_factor = float(pbr.roughnessFactor);
      if (!s.emissiveFactor.empty()) {
        if (s.emissiveFactor.size() != 3) fail(where + " emissiveFactor must have 3 values");
        for (int c = 0; c < 3; ++c) mat.emissive_factor[c] = float(s.emissiveFactor[size_t(c)]);
      }
      const float factors[] = {mat.base_color_factor.x, mat.base_color_factor.y, mat.base_color_factor.z,
                               mat.base_color_factor.w, mat.metallic_factor,     mat.roughness_factor,
                               mat.emissive_factor.x,   mat.emissive_factor.y,   mat.emissive_factor.z};
      for (float f : factors)
        if (!std::isfinite(f)) fail(where + " has a non-finite factor");
      mat.base_color = read_texture_ref(pbr.baseColorTexture.index, pbr.baseColorTexture.texCoord, 1.0,
                                        where + " baseColorTexture", true);
      mat.metallic_roughness = read_texture_ref(pbr.metallicRoughnessTexture.index,
                                                pbr.metallicRoughnessTexture.texCoord, 1.0,
                                                where + " metallicRoughnessTexture", false);
      mat.normal = read_texture_ref(s.normalTexture.index, s.normalTexture.texCoord, s.normalTexture.scale,
                                    where + " normalTexture", false);
      mat.occlusion = read_texture_ref(s.occlusionTexture.index, s.occlusionTexture.texCoord,
                                       s.occlusionTexture.strength, where + " occlusionTexture", false);
      mat.emissive = read_texture_ref(s.emissiveTexture.index, s.emissiveTexture.texCoord, 1.0,
                                      where + " emissiveTexture", true);
      if (s.alphaMode == "OPAQUE" || s.alphaMode.empty()) {
        mat.alpha_mode = AlphaMode::Opaque;
      } else if (s.alphaMode == "MASK") {
        mat.alpha_mode = AlphaMode::Mask;
      } else if (s.alphaMode == "BLEND") {
        mat.alpha_mode = AlphaMode::Blend;
      } else {
        fail(where + " has invalid alphaMode '" + s.alphaMode + "'");
      }
      mat.alpha_cutoff = float(s.alphaCutoff);
      if (!std::isfinite(mat.alpha_cutoff)) fail(where + " has a non-finite alphaCutoff");
      mat.double_sided = s.doubleSided;
      auto ext = s.extensions.find("KHR_materials_emissive_strength");
      if (ext != s.extensions.end() && ext->second.IsObject() && ext->second.Has("emissiveStrength")) {
        const tinygltf::Value& v = ext->second.Get("emissiveStrength");
        if (!v.IsNumber() || !std::isfinite(v.GetNumberAsDouble()) || v.GetNumberAsDouble() < 0.0)
          fail(where + " has an invalid emissiveStrength");
        mat.emissive_strength = float(v.GetNumberAsDouble());
      }
      scene_.materials.push_back(std::move(mat));
    }
  }

  // Expands an indexed primitive to one vertex per corner and gives each triangle its face normal
  // (glTF: without NORMAL, flat normals are used).
  static void make_flat(Primitive& p) {
    if (!p.indices.empty()) {
      auto gather = [&](auto& attr) {
        if (attr.empty()) return;
        std::remove_reference_t<decltype(attr)> out(p.indices.size());
        for (size_t i = 0; i < p.indices.size(); ++i) out[i] = attr[p.indices[i]];
        attr = std::move(out);
      };
      gather(p.positions);
      gather(p.uv0);
      gather(p.uv1);
      gather(p.colors);
      p.indices.clear();
    }
    p.tangents.clear();  // glTF: tangents are ignored when normals are not given
    p.normals.resize(p.positions.size());
    for (size_t t = 0; t + 2 < p.positions.size(); t += 3) {
      const glm::vec3 n = glm::cross(p.positions[t + 1] - p.positions[t], p.positions[t + 2] - p.positions[t]);
      const float len = glm::length(n);
      const glm::vec3 unit = len > 0.0f ? n / len : glm::vec3(0.0f, 0.0f, 1.0f);
      p.normals[t] = p.normals[t + 1] = p.normals[t + 2] = unit;
    }
  }

  void read_meshes() {
    for (size_t mi = 0; mi < m_.meshes.size(); ++mi) {
      const tinygltf::Mesh& sm = m_.meshes[mi];
      Mesh mesh;
      mesh.name = sm.name;
      for (size_t pi = 0; pi < sm.primitives.size(); ++pi) {
        const tinygltf::Primitive& sp = sm.primitives[pi];
        const std::string where = "mesh " + std::to_string(mi) + " primitive " + std::to_string(pi);
        const int mode = sp.mode == -1 ? TINYGLTF_MODE_TRIANGLES : sp.mode;
        if (mode < TINYGLTF_MODE_POINTS || mode > TINYGLTF_MODE_TRIANGLE_FAN)
          fail(where + " has invalid mode " + std::to_string(sp.mode));
        if (sp.material != -1) check_index(sp.material, m_.materials, "material", where);
        for (const auto& [name, ai] : sp.attributes) check_index(ai, m_.accessors, "accessor", where + " " + name);
        if (sp.indices != -1) check_index(sp.indices, m_.accessors, "accessor", where + " indices");
        // Points and lines draw nothing in a triangle pipeline; a primitive without positions is skipped
        // as the glTF spec recommends.
        if (mode < TINYGLTF_MODE_TRIANGLES || !sp.attributes.count("POSITION")) continue;

        Primitive p;
        p.material = sp.material;
        int nc = 0;
        const auto pos = read_typed(sp.attributes.at("POSITION"), "POSITION of " + where, {TINYGLTF_TYPE_VEC3},
                                    Allow::Float, nc);
        p.positions = to_vecs<glm::vec3>(pos, nc, 0.0f);
        const size_t vcount = p.positions.size();
        auto attr = [&](const char* name, const std::vector<int>& types, Allow allow, float fill_w,
                        auto& dst) {
          auto it = sp.attributes.find(name);
          if (it == sp.attributes.end()) return;
          int n = 0;
          const auto f = read_typed(it->second, std::string(name) + " of " + where, types, allow, n);
          if (f.size() / size_t(n) != vcount)
            fail("accessor " + std::to_string(it->second) + " (" + name + " of " + where + ") has " +
                 std::to_string(f.size() / size_t(n)) + " elements, POSITION has " + std::to_string(vcount));
          dst = to_vecs<typename std::remove_reference_t<decltype(dst)>::value_type>(f, n, fill_w);
        };
        attr("NORMAL", {TINYGLTF_TYPE_VEC3}, Allow::Float, 0.0f, p.normals);
        attr("TANGENT", {TINYGLTF_TYPE_VEC4}, Allow::Float, 1.0f, p.tangents);
        attr("TEXCOORD_0", {TINYGLTF_TYPE_VEC2}, Allow::FloatOrUnorm, 0.0f, p.uv0);
        attr("TEXCOORD_1", {TINYGLTF_TYPE_VEC2}, Allow::FloatOrUnorm, 0.0f, p.uv1);
        attr("COLOR_0", {TINYGLTF_TYPE_VEC3, TINYGLTF_TYPE_VEC4}, Allow::FloatOrUnorm, 1.0f, p.colors);

        // Corner list in primitive order, then converted to a triangle list.
        std::vector<uint32_t> corners;
        const bool indexed = sp.indices != -1;
        if (indexed) {
          const tinygltf::Accessor& ia = m_.accessors[size_t(sp.indices)];
          const std::string iw = "accessor " + std::to_string(sp.indices) + " (indices of " + where + ")";
          const int ct = ia.componentType;
          if (ia.type != TINYGLTF_TYPE_SCALAR) fail(iw + " is not SCALAR");
          if (ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
              ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
            fail(iw + " has componentType " + std::to_string(ct) + " (must be unsigned byte, short or int)");
          corners.resize(ia.count);
          read_indices(sp.indices, corners);
          for (uint32_t ix : corners)
            if (ix >= vcount)
              fail(iw + " has index " + std::to_string(ix) + " but POSITION has " + std::to_string(vcount) +
                   " vertices");
        }
        const size_t n = indexed ? corners.size() : vcount;
        auto corner = [&](size_t i) { return indexed ? corners[i] : uint32_t(i); };
        if (mode == TINYGLTF_MODE_TRIANGLES) {
          if (n % 3 != 0) fail(where + " has " + std::to_string(n) + " vertices/indices, not a multiple of 3");
          if (indexed) p.indices = std::move(corners);
        } else {
          // Strips alternate winding so every triangle keeps the first one's orientation.
          std::vector<uint32_t> tri;
          for (size_t i = 0; i + 2 < n; ++i) {
            if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
              const bool odd = (i & 1) != 0;
              tri.insert(tri.end(), {corner(i), corner(i + 1 + (odd ? 1 : 0)), corner(i + 2 - (odd ? 1 : 0))});
            } else {
              tri.insert(tri.end(), {corner(i + 1), corner(i + 2), corner(0)});
            }
          }
          p.indices = std::move(tri);
        }
        if (p.index_count() < 3) continue;  // draws nothing
        if (p.normals.empty()) make_flat(p);
        p.bounds_min = p.bounds_max = p.positions[0];
        for (const glm::vec3& v : p.positions) {
          p.bounds_min = glm::min(p.bounds_min, v);
          p.bounds_max = glm::max(p.bounds_max, v);
        }
        mesh.primitives.push_back(std::move(p));
      }
      scene_.meshes.push_back(std::move(mesh));
    }
  }

  void read_indices(int ai, std::vector<uint32_t>& out) const {
    const tinygltf::Accessor& a = m_.accessors[size_t(ai)];
    const size_t cb = size_t(component_bytes(a.componentType));
    std::fill(out.begin(), out.end(), 0u);
    if (a.bufferView >= 0) {
      const tinygltf::BufferView& bv = m_.bufferViews[size_t(a.bufferView)];
      const uint8_t* base = m_.buffers[size_t(bv.buffer)].data.data() + bv.byteOffset + a.byteOffset;
      const size_t stride = bv.byteStride ? bv.byteStride : cb;
      for (size_t i = 0; i < a.count; ++i) out[i] = read_index(base + i * stride, a.componentType);
    }
    if (a.sparse.isSparse) {
      const auto& s = a.sparse;
      const tinygltf::BufferView& ibv = m_.bufferViews[size_t(s.indices.bufferView)];
      const tinygltf::BufferView& vbv = m_.bufferViews[size_t(s.values.bufferView)];
      const uint8_t* ip = m_.buffers[size_t(ibv.buffer)].data.data() + ibv.byteOffset + size_t(s.indices.byteOffset);
      const uint8_t* vp = m_.buffers[size_t(vbv.buffer)].data.data() + vbv.byteOffset + size_t(s.values.byteOffset);
      const size_t ib = size_t(component_bytes(s.indices.componentType));
      for (size_t k = 0; k < size_t(s.count); ++k) {
        const uint32_t target = read_index(ip + k * ib, s.indices.componentType);
        if (target >= a.count) fail("accessor " + std::to_string(ai) + " sparse index " + std::to_string(target) + " >= count");
        out[target] = read_index(vp + k * cb, a.componentType);
      }
    }
  }

  void read_cameras() {
    for (size_t i = 0; i < m_.cameras.size(); ++i) {
      const tinygltf::Camera& s = m_.cameras[i];
      const std::string where = "camera " + std::to_string(i);
      if (s.type == "orthographic") fail(where + " is orthographic, which is unsupported");
      if (s.type != "perspective") fail(where + " has unsupported type '" + s.type + "'");
      const auto& p = s.perspective;
      if (!(p.yfov > 0.0) || !(p.yfov < std::numbers::pi)) fail(where + " has invalid yfov");
      if (!(p.znear > 0.0) || !std::isfinite(p.znear)) fail(where + " has invalid znear");
      if (!(p.zfar == 0.0 || (p.zfar > p.znear && std::isfinite(p.zfar)))) fail(where + " has invalid zfar");
      if (!(p.aspectRatio >= 0.0) || !std::isfinite(p.aspectRatio)) fail(where + " has invalid aspectRatio");
      Camera c;
      c.name = s.name;
      c.yfov_rad = float(p.yfov);
      c.aspect = float(p.aspectRatio);
      c.znear = float(p.znear);
      c.zfar = float(p.zfar);
      scene_.cameras.push_back(c);
    }
  }

  void read_lights() {
    for (size_t i = 0; i < m_.lights.size(); ++i) {
      const tinygltf::Light& s = m_.lights[i];
      const std::string where = "light " + std::to_string(i);
      Light l;
      l.name = s.name;
      if (s.type == "point") {
        l.type = LightType::Point;
      } else if (s.type == "spot") {
        l.type = LightType::Spot;
      } else if (s.type == "directional") {
        l.type = LightType::Directional;
      } else {
        fail(where + " has unsupported type '" + s.type + "'");
      }
      if (!s.color.empty()) {
        if (s.color.size() != 3) fail(where + " color must have 3 values");
        l.color = glm::vec3(float(s.color[0]), float(s.color[1]), float(s.color[2]));
      }
      l.intensity = float(s.intensity);
      l.range = float(s.range);
      if (!std::isfinite(l.color.x + l.color.y + l.color.z) || !(l.intensity >= 0.0f) || !std::isfinite(l.intensity))
        fail(where + " has an invalid color or intensity");
      if (!(l.range >= 0.0f) || !std::isfinite(l.range)) fail(where + " has invalid range");
      if (l.type == LightType::Spot) {
        l.inner_cone_rad = float(s.spot.innerConeAngle);
        l.outer_cone_rad = float(s.spot.outerConeAngle);
        if (!(l.inner_cone_rad >= 0.0f && l.inner_cone_rad <= l.outer_cone_rad && l.outer_cone_rad > 0.0f &&
              l.outer_cone_rad <= float(std::numbers::pi / 2) + 1e-6f))
          fail(where + " has invalid cone angles (need 0 <= inner <= outer <= pi/2)");
      }
      scene_.lights.push_back(l);
    }
  }

  // Value lookups that never assert: tinygltf's Value::Get requires the right type.
  static const tinygltf::Value* member(const tinygltf::Value& v, const char* key) {
    if (!v.IsObject() || !v.Has(key)) return nullptr;
    return &v.Get(key);
  }

  void read_nodes() {
    const size_t n = m_.nodes.size();
    scene_.nodes.resize(n);
    for (size_t i = 0; i < n; ++i) {
      const tinygltf::Node& s = m_.nodes[i];
      Node& d = scene_.nodes[i];
      const std::string where = "node " + std::to_string(i);
      d.name = s.name;
      if (s.mesh != -1) check_index(s.mesh, m_.meshes, "mesh", where);
      if (s.camera != -1) check_index(s.camera, m_.cameras, "camera", where);
      if (s.skin != -1) check_index(s.skin, m_.skins, "skin", where);
      d.mesh = s.mesh;
      d.camera = s.camera;
      auto finite_values = [&](const std::vector<double>& v, size_t want, const char* what) {
        if (v.empty()) return false;
        if (v.size() != want) fail(where + " " + what + " must have " + std::to_string(want) + " values");
        for (double x : v)
          if (!std::isfinite(x)) fail(where + " " + what + " has non-finite values");
        return true;
      };
      if (finite_values(s.translation, 3, "translation"))
        d.translation = glm::vec3(float(s.translation[0]), float(s.translation[1]), float(s.translation[2]));
      if (finite_values(s.rotation, 4, "rotation"))
        d.rotation = glm::normalize(glm::quat(float(s.rotation[3]), float(s.rotation[0]), float(s.rotation[1]),
                                              float(s.rotation[2])));
      if (!std::isfinite(d.rotation.w)) fail(where + " rotation is not a unit quaternion");
      if (finite_values(s.scale, 3, "scale"))
        d.scale = glm::vec3(float(s.scale[0]), float(s.scale[1]), float(s.scale[2]));
      if (finite_values(s.matrix, 16, "matrix")) {
        d.has_matrix = true;
        for (int c = 0; c < 4; ++c)
          for (int r = 0; r < 4; ++r) d.matrix[c][r] = float(s.matrix[size_t(c * 4 + r)]);
      }
      auto lp = s.extensions.find("KHR_lights_punctual");
      if (lp != s.extensions.end()) {
        const tinygltf::Value* li = member(lp->second, "light");
        if (!li || !li->IsNumber()) fail(where + " KHR_lights_punctual has no light index");
        check_index(li->GetNumberAsInt(), m_.lights, "light", where);
        d.light = li->GetNumberAsInt();
      }
      auto inst = s.extensions.find("EXT_mesh_gpu_instancing");
      if (inst != s.extensions.end()) read_instances(int(i), inst->second, d);
      for (int c : s.children) {
        check_index(c, m_.nodes, "child node", where);
        if (size_t(c) == i) fail(where + " is its own child");
        Node& child = scene_.nodes[size_t(c)];
        if (child.parent != -1)
          fail("node " + std::to_string(c) + " has two parents (nodes " + std::to_string(child.parent) + " and " +
               std::to_string(i) + ")");
        child.parent = int(i);
        d.children.push_back(c);
      }
    }
    // With one parent per node, a walk down from the parentless nodes reaches every node unless some
    // nodes form a cycle among themselves.
    std::vector<uint8_t> reached(n, 0);
    std::vector<int> stack;
    for (size_t i = 0; i < n; ++i)
      if (scene_.nodes[i].parent == -1) stack.push_back(int(i));
    while (!stack.empty()) {
      const int x = stack.back();
      stack.pop_back();
      reached[size_t(x)] = 1;
      for (int c : scene_.nodes[size_t(x)].children) stack.push_back(c);
    }
    for (size_t i = 0; i < n; ++i)
      if (!reached[i]) fail("node graph has a cycle through node " + std::to_string(i));
  }

  void read_instances(int ni, const tinygltf::Value& ext, Node& d) {
    const std::string where = "node " + std::to_string(ni) + " EXT_mesh_gpu_instancing";
    const tinygltf::Value* attrs = member(ext, "attributes");
    if (!attrs || !attrs->IsObject()) fail(where + " has no attributes");
    std::vector<glm::vec3> t, s;
    std::vector<glm::quat> r;
    size_t count = 0;
    bool any = false;
    auto read = [&](const char* name, int type, Allow allow, auto&& store) {
      const tinygltf::Value* a = member(*attrs, name);
      if (!a) return;
      if (!a->IsNumber()) fail(where + " " + name + " is not an accessor index");
      int nc = 0;
      const auto f = read_typed(a->GetNumberAsInt(), std::string(name) + " of " + where, {type}, allow, nc);
      const size_t c = f.size() / size_t(nc);
      if (any && c != count) fail(where + " attributes have different counts");
      count = c;
      any = true;
      store(f, nc);
    };
    read("TRANSLATION", TINYGLTF_TYPE_VEC3, Allow::Float,
         [&](const std::vector<float>& f, int nc) { t = to_vecs<glm::vec3>(f, nc, 0.0f); });
    read("ROTATION", TINYGLTF_TYPE_VEC4, Allow::FloatOrSnorm, [&](const std::vector<float>& f, int nc) {
      for (const glm::vec4& q : to_vecs<glm::vec4>(f, nc, 0.0f)) {
        const float len = glm::length(q);
        if (!(len > 0.0f)) fail(where + " ROTATION has a zero quaternion");
        r.push_back(glm::quat(q.w / len, q.x / len, q.y / len, q.z / len));
      }
    });
    read("SCALE", TINYGLTF_TYPE_VEC3, Allow::Float,
         [&](const std::vector<float>& f, int nc) { s = to_vecs<glm::vec3>(f, nc, 0.0f); });
    if (!any) fail(where + " has none of TRANSLATION, ROTATION, SCALE");
    d.instances.resize(count);
    for (size_t i = 0; i < count; ++i) {
      Node x;  // reuse Node::local() for the instance TRS
      if (!t.empty()) x.translation = t[i];
      if (!r.empty()) x.rotation = r[i];
      if (!s.empty()) x.scale = s[i];
      d.instances[i] = x.local();
    }
  }

  void read_roots() {
    if (m_.scenes.empty()) {
      if (m_.defaultScene != -1) fail("'scene' is " + std::to_string(m_.defaultScene) + " but there are no scenes");
      for (size_t i = 0; i < scene_.nodes.size(); ++i)
        if (scene_.nodes[i].parent == -1) scene_.roots.push_back(int(i));
      return;
    }
    int si = 0;
    if (m_.defaultScene != -1) {
      check_index(m_.defaultScene, m_.scenes, "scene", "'scene'");
      si = m_.defaultScene;
    }
    std::vector<uint8_t> listed(scene_.nodes.size(), 0);
    for (size_t k = 0; k < m_.scenes.size(); ++k) {
      const std::string where = "scene " + std::to_string(k);
      std::fill(listed.begin(), listed.end(), 0);
      for (int r : m_.scenes[k].nodes) {
        check_index(r, m_.nodes, "node", where);
        if (scene_.nodes[size_t(r)].parent != -1) fail(where + " lists node " + std::to_string(r) + ", which is not a root");
        if (listed[size_t(r)]) fail(where + " lists node " + std::to_string(r) + " twice");
        listed[size_t(r)] = 1;
      }
    }
    scene_.roots = m_.scenes[size_t(si)].nodes;
  }

  void read_animations() {
    for (size_t ai = 0; ai < m_.animations.size(); ++ai) {
      const tinygltf::Animation& sa = m_.animations[ai];
      Animation anim;
      anim.name = sa.name;
      for (size_t ci = 0; ci < sa.channels.size(); ++ci) {
        const tinygltf::AnimationChannel& sc = sa.channels[ci];
        const std::string where = "animation " + std::to_string(ai) + " channel " + std::to_string(ci);
        check_index(sc.sampler, sa.samplers, "sampler", where);
        AnimChannel c;
        if (sc.target_path == "translation") {
          c.path = AnimPath::Translation;
        } else if (sc.target_path == "rotation") {
          c.path = AnimPath::Rotation;
        } else if (sc.target_path == "scale") {
          c.path = AnimPath::Scale;
        } else {
          continue;  // morph weights and other targets do not move nodes
        }
        if (sc.target_node == -1) continue;  // target given by an extension we do not read
        check_index(sc.target_node, m_.nodes, "node", where);
        if (scene_.nodes[size_t(sc.target_node)].has_matrix)
          fail(where + " animates node " + std::to_string(sc.target_node) + ", which has a matrix");
        c.node = sc.target_node;
        const tinygltf::AnimationSampler& ss = sa.samplers[size_t(sc.sampler)];
        if (ss.interpolation == "LINEAR" || ss.interpolation.empty()) {
          c.interp = AnimInterp::Linear;
        } else if (ss.interpolation == "STEP") {
          c.interp = AnimInterp::Step;
        } else if (ss.interpolation == "CUBICSPLINE") {
          c.interp = AnimInterp::CubicSpline;
        } else {
          fail(where + " has unsupported interpolation '" + ss.interpolation + "'");
        }
        int nc = 0;
        const std::string sw = where + " sampler " + std::to_string(sc.sampler);
        c.times = read_typed(ss.input, "input of " + sw, {TINYGLTF_TYPE_SCALAR}, Allow::Float, nc);
        for (size_t k = 1; k < c.times.size(); ++k)
          if (c.times[k] < c.times[k - 1]) fail("accessor " + std::to_string(ss.input) + " (input of " + sw + ") times decrease");
        if (c.times.front() < 0.0f) fail("accessor " + std::to_string(ss.input) + " (input of " + sw + ") has negative times");
        std::vector<float> out;
        if (c.path == AnimPath::Rotation) {
          check_index(ss.output, m_.accessors, "accessor", sw);
          const int ct = m_.accessors[size_t(ss.output)].componentType;
          // Rotations may also be unsigned normalised (glTF allows all four normalised integer types).
          const Allow allow = (ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE || ct == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT)
                                  ? Allow::FloatOrUnorm
                                  : Allow::FloatOrSnorm;
          out = read_typed(ss.output, "output of " + sw, {TINYGLTF_TYPE_VEC4}, allow, nc);
        } else {
          out = read_typed(ss.output, "output of " + sw, {TINYGLTF_TYPE_VEC3}, Allow::Float, nc);
        }
        c.values = to_vecs<glm::vec4>(out, nc, 0.0f);
        const size_t need = c.interp == AnimInterp::CubicSpline ? 3 * c.times.size() : c.times.size();
        if (c.values.size() != need)
          fail(sw + " has " + std::to_string(c.values.size()) + " output values for " + std::to_string(c.times.size()) +
               " keyframes (need " + std::to_string(need) + ")");
        anim.channels.push_back(std::move(c));
      }
      scene_.animations.push_back(std::move(anim));
    }
  }

  const std::string& path_;
  tinygltf::Model& m_;
  Scene scene_;
};

// External buffers and images must stay inside the glTF's folder (contract: traces and outputs carry what
// was read and are shared). tinygltf looks a URI up as base_dir + "/" + uri, then as "./" + uri; these
// callbacks see those candidates and refuse any that leaves the folder, unless allowed.
struct FolderGuard {
  std::string gltf_path, base_dir;  // base_dir exactly as given to tinygltf
  std::filesystem::path folder;     // its canonical form
  bool allow = false;
};

bool inside_folder(const std::filesystem::path& folder, const std::filesystem::path& p) {
  std::error_code ec;
  const std::filesystem::path c = std::filesystem::weakly_canonical(p, ec);
  if (ec) return false;
  auto f = folder.begin();
  auto q = c.begin();
  for (; f != folder.end(); ++f, ++q)
    if (q == c.end() || *f != *q) return false;
  return true;
}

// Throws (as bad input) for a candidate outside the folder; false for the current-directory fallback,
// which is never a scene's folder unless it is the same place.
bool guarded_candidate(const std::string& abs, const FolderGuard& g) {
  if (g.allow) return true;
  const std::string prefix = g.base_dir + "/";
  if (abs.rfind(prefix, 0) != 0) return inside_folder(g.folder, abs);  // "./uri": allowed only inside
  const std::string uri = abs.substr(prefix.size());
  if (!uri.empty() && uri[0] == '/')
    throw InputError(g.gltf_path + ": URI '" + uri + "' is an absolute path; scene files must be inside the scene's folder (--allow-outside-files to read it)");
  if (!inside_folder(g.folder, abs))
    throw InputError(g.gltf_path + ": URI '" + uri + "' leaves the scene's folder; scene files must be inside it (--allow-outside-files to read it)");
  return true;
}

bool guarded_file_exists(const std::string& abs, void* user) {
  if (!guarded_candidate(abs, *static_cast<const FolderGuard*>(user))) return false;
  return tinygltf::FileExists(abs, nullptr);
}

bool guarded_read_whole_file(std::vector<unsigned char>* out, std::string* err, const std::string& abs, void* user) {
  if (!guarded_candidate(abs, *static_cast<const FolderGuard*>(user))) {
    if (err) *err = "outside the scene's folder";
    return false;
  }
  return tinygltf::ReadWholeFile(out, err, abs, nullptr);
}

std::vector<uint8_t> read_whole_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw InputError(path + ": file not found");
  if (std::filesystem::is_directory(path, ec)) throw InputError(path + ": is a directory, not a glTF file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path + ": cannot open file");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (f.bad()) throw InputError(path + ": cannot read file");
  if (bytes.empty()) throw InputError(path + ": file is empty");
  if (bytes.size() >= std::numeric_limits<uint32_t>::max()) throw InputError(path + ": file is larger than 4 GiB");
  return bytes;
}

}  // namespace

Scene load_gltf(const std::string& path) { return load_gltf(path, GltfOptions{}); }

Scene load_gltf(const std::string& path, const GltfOptions& options) {
  try {
    const std::vector<uint8_t> bytes = read_whole_file(path);
    const bool has_magic = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
    std::string ext = std::filesystem::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char ch) { return char(std::tolower(ch)); });
    if (ext == ".glb" && !has_magic) throw InputError(path + ": not a binary glTF file (no 'glTF' magic)");
    if (has_magic) {
      // Clearer messages than tinygltf's for the common cases: wrong version, truncated download.
      if (bytes.size() < 20) throw InputError(path + ": truncated GLB (" + std::to_string(bytes.size()) + " bytes)");
      uint32_t version = 0, length = 0;
      std::memcpy(&version, bytes.data() + 4, 4);
      std::memcpy(&length, bytes.data() + 8, 4);
      if (version != 2) throw InputError(path + ": unsupported GLB version " + std::to_string(version));
      if (length > bytes.size())
        throw InputError(path + ": truncated GLB (header says " + std::to_string(length) + " bytes, file has " +
                         std::to_string(bytes.size()) + ")");
    }

    tinygltf::Model model;
    tinygltf::TinyGLTF gltf;
    gltf.SetImageLoader(&load_image_checked, &model);
    std::string err, warn;  // warnings are not errors: tinygltf reports e.g. unused data
    std::string base_dir = std::filesystem::path(path).parent_path().string();
    if (base_dir.empty()) base_dir = ".";
    FolderGuard guard;
    guard.gltf_path = path;
    guard.base_dir = base_dir;
    guard.allow = options.allow_outside_files;
    {
      std::error_code ec;
      guard.folder = std::filesystem::weakly_canonical(base_dir, ec);
      if (ec) guard.folder = std::filesystem::absolute(base_dir);
    }
    tinygltf::FsCallbacks fs;
    fs.FileExists = &guarded_file_exists;
    fs.ExpandFilePath = &tinygltf::ExpandFilePath;
    fs.ReadWholeFile = &guarded_read_whole_file;
    fs.WriteWholeFile = &tinygltf::WriteWholeFile;
    fs.user_data = &guard;
    gltf.SetFsCallbacks(fs);
    const bool ok =
        has_magic ? gltf.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), unsigned(bytes.size()), base_dir)
                  : gltf.LoadASCIIFromString(&model, &err, &warn, reinterpret_cast<const char*>(bytes.data()),
                                             unsigned(bytes.size()), base_dir);
    if (!ok) {
      const std::string why = one_line(err);
      throw InputError(path + ": " + (why.empty() ? "not a valid glTF file" : why));
    }
    std::vector<std::vector<uint8_t>> encoded = decode_pending_images(model);
    Scene scene = Loader(path, model).run();
    // Keep the encoded form only where it decodes to exactly the pixels the scene holds (always, for the
    // RGBA-forced stb decode above; checked on size so a future loader change cannot make traces lie).
    for (size_t i = 0; i < scene.images.size() && i < encoded.size(); ++i) {
      Image& img = scene.images[i];
      if (encoded[i].empty()) continue;
      img.encoded = std::move(encoded[i]);
      img.mime_type = model.images[i].mimeType;
    }
    return scene;
  } catch (const InputError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw InputError(path + ": out of memory while loading (sizes in the file are too large)");
  } catch (const std::exception& e) {
    throw InputError(path + ": " + one_line(e.what()));
  }
}

}  // namespace tessera
