#version 450
// Test application shaders (tests/vulkan_apps/offscreen.cpp): a position and uv from 32-bit float
// attributes, a tint from a uniform block.
layout(location = 0) in vec2 pos;
layout(location = 1) in vec2 uv_in;
layout(location = 0) out vec2 uv;
void main() {
  gl_Position = vec4(pos, 0.5, 1.0);
  uv = uv_in;
}
