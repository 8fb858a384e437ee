#version 450
// tests/vulkan_apps/passes.cpp `formats`: positions as R16G16_SNORM, a colour as R8G8B8A8_UNORM, a code
// as R32_UINT, a pair as R16G16_SINT (per vertex) and an offset per instance (32-bit floats).
layout(location = 0) in vec2 pos;
layout(location = 1) in vec4 color_in;
layout(location = 2) in uint code;
layout(location = 3) in ivec2 pair;
layout(location = 4) in vec2 offset;
layout(push_constant) uniform P { uint mode; } pc;
layout(location = 0) out vec4 color;
void main() {
  gl_Position = vec4(pos + offset, 0.5, 1.0);
  color = pc.mode == 0u ? color_in
                        : vec4(float(code & 255u) / 255.0, float(code >> 8u) / 255.0, float(-pair.x + pair.y) / 255.0, 1.0);
}
