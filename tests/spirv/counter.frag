#version 450
// One atomicAdd per covered pixel on one counter, word 5 of the storage buffer (tests/test_spirv.cpp).
layout(location = 0) out vec4 o;
layout(std430, set = 0, binding = 0) buffer C { uint pad[5]; uint count; } c;
void main() {
  atomicAdd(c.count, 1u);
  o = vec4(1.0);
}
