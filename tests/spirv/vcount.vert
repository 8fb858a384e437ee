#version 450
// Every vertex adds 1 to word 0 of a storage buffer (tests/test_spirv.cpp); degenerate triangles, so no
// fragment runs.
layout(std430, set = 0, binding = 0) buffer B { uint n; } b;
void main() {
  atomicAdd(b.n, 1u);
  gl_Position = vec4(0.0, 0.0, 0.0, 1.0);
}
