#version 450
// Invocation i stores i to word i of a storage buffer (tests/test_spirv.cpp): a stream of 4-B stores.
layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) buffer W { uint w[]; } s;
void main() {
  s.w[gl_GlobalInvocationID.x] = gl_GlobalInvocationID.x;
}
