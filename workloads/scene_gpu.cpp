#include "scene_gpu.h"

namespace tessera {

namespace {
template <class T>
ResourceId upload(Device& dev, const std::string& name, const std::vector<T>& v) {
  if (v.empty()) return kNoResource;
  ResourceId id = dev.create_buffer(name, v.size() * sizeof(T));
  dev.upload_buffer(id, 0, v.data(), v.size() * sizeof(T));
  return id;
}
ResourceId solid_texture(Device& dev, const std::string& name, const uint8_t rgba[4]) {
  TextureDesc d;
  d.name = name;
  d.format = Format::RGBA8;
  ResourceId id = dev.create_texture(d);
  dev.upload_texture(id, 0, 0, rgba, 4);
  return id;
}
}  // namespace

GpuScene upload_scene(Device& dev, const Scene& scene) {
  GpuScene g;
  for (size_t m = 0; m < scene.meshes.size(); ++m) {
    std::vector<GpuPrimitive> prims;
    for (size_t p = 0; p < scene.meshes[m].primitives.size(); ++p) {
      const Primitive& src = scene.meshes[m].primitives[p];
      const std::string base = "mesh" + std::to_string(m) + "." + std::to_string(p);
      GpuPrimitive gp;
      gp.buffers[kAttrPosition] = upload(dev, base + ".position", src.positions);
      gp.buffers[kAttrNormal] = upload(dev, base + ".normal", src.normals);
      gp.buffers[kAttrUv0] = upload(dev, base + ".uv0", src.uv0);
      gp.buffers[kAttrTangent] = upload(dev, base + ".tangent", src.tangents);
      gp.buffers[kAttrColor] = upload(dev, base + ".color", src.colors);
      gp.buffers[kAttrUv1] = upload(dev, base + ".uv1", src.uv1);
      gp.indices = upload(dev, base + ".index", src.indices);
      gp.count = src.index_count();
      gp.material = src.material;
      prims.push_back(gp);
    }
    g.meshes.push_back(std::move(prims));
  }
  for (size_t i = 0; i < scene.images.size(); ++i) {
    const Image& img = scene.images[i];
    TextureDesc d;
    d.name = img.name.empty() ? "image" + std::to_string(i) : img.name;
    d.format = img.srgb ? Format::RGBA8_SRGB : Format::RGBA8;
    d.width = img.width;
    d.height = img.height;
    d.mip_levels = 0;
    ResourceId id = dev.create_texture(d);
    // The encoded form keeps traces small; the loader's pixels spare the device a second decode.
    if (!img.encoded.empty()) dev.upload_image(id, img.encoded.data(), img.encoded.size(), &img.rgba8);
    else dev.upload_texture(id, 0, 0, img.rgba8.data(), img.rgba8.size());
    dev.generate_mips(id);
    g.images.push_back(id);
  }
  const uint8_t white[4] = {255, 255, 255, 255};
  const uint8_t flat[4] = {128, 128, 255, 255};
  g.white = solid_texture(dev, "white", white);
  g.flat_normal = solid_texture(dev, "flat_normal", flat);
  return g;
}

void bind_primitive(const GpuPrimitive& p, DrawCommand& cmd) {
  static const AttribFormat formats[6] = {AttribFormat::Float3, AttribFormat::Float3, AttribFormat::Float2,
                                          AttribFormat::Float4, AttribFormat::Float4, AttribFormat::Float2};
  static const uint32_t strides[6] = {12, 12, 8, 16, 16, 8};
  for (int a = 0; a < 6; ++a) {
    cmd.attributes[a].buffer = p.buffers[a];
    cmd.attributes[a].format = formats[a];
    cmd.attributes[a].stride_bytes = strides[a];
    cmd.attributes[a].offset_bytes = 0;
  }
  cmd.index_buffer = p.indices;
  cmd.first_index = 0;
  cmd.count = p.count;
}

}  // namespace tessera
