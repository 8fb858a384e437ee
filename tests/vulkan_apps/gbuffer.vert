#version 450
// Deferred test (tests/vulkan_apps/passes.cpp `deferred`), subpass 0: a heightfield-like grid whose
// normals vary per vertex, attributes as 32-bit floats.
layout(location = 0) in vec3 pos;
layout(location = 1) in vec3 normal_in;
layout(location = 2) in vec2 uv_in;
layout(location = 0) out vec3 normal;
layout(location = 1) out vec2 uv;
void main() {
  gl_Position = vec4(pos, 1.0);
  normal = normal_in;
  uv = uv_in;
}
