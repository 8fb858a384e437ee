#version 450
// Every covered pixel loads word 5 of a read-only storage buffer (tests/test_spirv.cpp): a plain load.
layout(location = 0) out vec4 o;
layout(std430, set = 0, binding = 0) readonly buffer B { uint pad[5]; uint v; } b;
void main() {
  o = vec4(float(b.v));
}
