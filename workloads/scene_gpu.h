// A scene uploaded to the device once per run: vertex and index buffers per primitive, textures with
// full mip chains, and the per-draw uniforms every lighting workload shares.
#pragma once
#include <vector>

#include "sim/device.h"
#include "sim/scene.h"

namespace tessera {

// Vertex attribute slots used by every mesh shader.
enum MeshAttr : int { kAttrPosition = 0, kAttrNormal = 1, kAttrUv0 = 2, kAttrTangent = 3, kAttrColor = 4, kAttrUv1 = 5 };

struct GpuPrimitive {
  ResourceId buffers[6];            // per MeshAttr, kNoResource when absent
  ResourceId indices = kNoResource;
  uint32_t count = 0;               // indices, or vertices when non-indexed
  int material = -1;
  GpuPrimitive() { for (auto& b : buffers) b = kNoResource; }
};

struct GpuScene {
  std::vector<std::vector<GpuPrimitive>> meshes;  // [mesh][primitive]
  std::vector<ResourceId> images;                 // per Scene::images
  ResourceId white = kNoResource;                 // 1x1 fallbacks for absent material textures
  ResourceId flat_normal = kNoResource;
};

GpuScene upload_scene(Device& dev, const Scene& scene);

// Fills a draw's vertex attributes and index buffer from a primitive.
void bind_primitive(const GpuPrimitive& p, DrawCommand& cmd);

}  // namespace tessera
