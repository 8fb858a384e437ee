#version 450
// tests/vulkan_apps/passes.cpp `state`: positions in pixels as R16G16_SSCALED, a colour as
// A2B10G10R10_UNORM_PACK32, a per-instance pixel offset as R8G8_USCALED; gl_InstanceIndex (which counts
// from the draw's first instance) moves each instance `step` px right. Every vertex invocation takes the
// atomic maximum of its vertex index + 16 x its instance index into the storage buffer.
layout(location = 0) in vec2 pos;
layout(location = 1) in vec4 color_in;
layout(location = 2) in vec2 offset;
layout(push_constant) uniform P { float depth; uint step; uint count; } pc;
layout(set = 0, binding = 0) buffer Stats { uint vmax; uint frags; uint pix[]; } stats;
layout(location = 0) out vec4 color;
void main() {
  const vec2 p = pos + offset + vec2(float(uint(gl_InstanceIndex) * pc.step), 0.0);
  gl_Position = vec4(p.x / 32.0 - 1.0, p.y / 24.0 - 1.0, pc.depth, 1.0);
  color = color_in;
  atomicMax(stats.vmax, uint(gl_VertexIndex) + 16u * uint(gl_InstanceIndex));
}
