#version 450
// Vertex pulling from the storage buffer particles.comp wrote (no vertex buffers).
layout(std430, set = 0, binding = 0) readonly buffer In { uint max_group; uint pad0, pad1, pad2; vec4 data[]; } v;
layout(location = 0) out vec4 color;
void main() {
  gl_Position = v.data[2 * gl_VertexIndex];
  color = v.data[2 * gl_VertexIndex + 1];
  color.b = float(v.max_group * 50u) / 255.0;
}
