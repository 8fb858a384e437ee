#version 450
// Vertex v loads word v of a read-only storage buffer (tests/test_spirv.cpp); every position is the
// origin, so every triangle is degenerate and no fragment runs.
layout(std430, set = 0, binding = 0) readonly buffer B { uint w[]; } b;
void main() {
  gl_Position = vec4(0.0, 0.0, 0.0, 1.0 + 0.0 * float(b.w[gl_VertexIndex]));
}
