#include "image_input.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/matrix_transform.hpp>

#include "analysis/image_io.h"
#include "sim/common.h"

namespace tessera {

PostImage read_post_image(const std::string& path) {
  const ExrImage e = read_exr(path);
  auto plane = [&](const char* n) -> const std::vector<float>* {
    for (size_t i = 0; i < e.names.size(); ++i)
      if (e.names[i] == n) return &e.planes[i];
    return nullptr;
  };
  const std::vector<float>*r = plane("R"), *g = plane("G"), *b = plane("B"), *a = plane("A"), *z = plane("Z");
  if (!r || !g || !b) throw InputError(path + ": needs R, G and B channels (linear colour) for tessera post");
  if (e.width < 1 || e.height < 1 || e.width > 16384 || e.height > 16384)
    throw InputError(path + ": image size must be 1..16384 in each direction");
  PostImage img;
  img.path = path;
  img.width = e.width;
  img.height = e.height;
  const size_t n = size_t(e.width) * e.height;
  img.rgba.resize(n);
  for (size_t i = 0; i < n; ++i) img.rgba[i] = glm::vec4((*r)[i], (*g)[i], (*b)[i], a ? (*a)[i] : 1.0f);
  if (z) img.z = *z;
  return img;
}

FrameInput post_frame_input(const PostImage& img, float fovy_deg) {
  FrameInput in;
  in.width = img.width;
  in.height = img.height;
  in.camera.eye = glm::vec3(0.0f);
  in.camera.target = glm::vec3(0.0f, 0.0f, -1.0f);
  in.camera.fovy_deg = fovy_deg;
  in.camera.znear = 0.1f;
  float far = 1000.0f;
  for (float z : img.z)
    if (std::isfinite(z)) far = std::max(far, 2.0f * z);
  in.camera.zfar = far;
  in.view = glm::lookAt(in.camera.eye, in.camera.target, in.camera.up);
  in.proj = glm::perspectiveRH_ZO(glm::radians(fovy_deg), float(img.width) / float(img.height), in.camera.znear, far);
  return in;
}

void ImageInputWorkload::prepare(Device& dev, const Scene&) {
  TextureDesc d;
  d.name = "hdr";
  d.format = Format::RGBA16F;  // as a rendered frame's hdr: larger values become Inf and are sanitised
  d.width = img_.width;
  d.height = img_.height;
  hdr_ = dev.create_texture(d);
  if (!img_.z.empty()) {
    TextureDesc zd = d;
    zd.name = "depth";
    zd.format = Format::R32F;
    depth_ = dev.create_texture(zd);
  }
}

std::vector<FrameNode> ImageInputWorkload::frame_nodes(Device& dev, const FrameInput& in, const std::set<std::string>&) {
  // The image again every frame (effects may work on `hdr` in place).
  Texture& t = dev.texture(hdr_);
  for (uint32_t y = 0; y < img_.height; ++y)
    for (uint32_t x = 0; x < img_.width; ++x) t.store(0, 0, x, y, 0, img_.rgba[size_t(y) * img_.width + x]);
  if (depth_ != kNoResource) {
    // Window depth of each view distance through the frame's projection (depth = (A z + B) / -z at
    // view-space z = -Z); no finite distance (Inf, NaN, <= 0) is the background.
    Texture& zt = dev.texture(depth_);
    const float A = in.proj[2][2], B = in.proj[3][2];
    const float background = in.proj[2][2] < -0.5f ? 1.0f : 0.0f;  // standard projection: far = 1
    for (uint32_t y = 0; y < img_.height; ++y)
      for (uint32_t x = 0; x < img_.width; ++x) {
        const float Z = img_.z[size_t(y) * img_.width + x];
        const float depth = std::isfinite(Z) && Z > 0.0f ? std::min(1.0f, (A * -Z + B) / Z) : background;
        zt.store(0, 0, x, y, 0, glm::vec4(depth, 0.0f, 0.0f, 0.0f));
      }
  }
  FrameNode node;
  node.name = "image";
  node.stage = Stage::Geometry;
  node.writes = {"hdr"};
  if (depth_ != kNoResource) node.writes.push_back("depth");
  const ResourceId hdr = hdr_, depth = depth_;
  node.build = [hdr, depth](FrameBuild& f) {
    f.board.put("hdr", f.graph.import_texture("hdr", hdr));
    if (depth != kNoResource) f.board.put("depth", f.graph.import_texture("depth", depth));
  };
  return {node};
}

std::string ImageInputWorkload::why_missing(const std::string& name) const {
  if (name == "depth") return img_.path + " has no Z channel (view distance)";
  return "tessera post has only the image's colour" + std::string(img_.z.empty() ? "" : " and Z") + ", no '" + name + "'";
}

}  // namespace tessera
