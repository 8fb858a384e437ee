#version 450
// Workgroup g adds 1 to word g of a storage buffer (tests/test_spirv.cpp): N groups, N distinct words.
layout(local_size_x = 1) in;
layout(std430, set = 0, binding = 0) buffer W { uint w[]; } s;
void main() {
  atomicAdd(s.w[gl_WorkGroupID.x], 1u);
}
