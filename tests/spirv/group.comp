#version 450
// A compute closed form (tests/test_spirv.cpp): shared memory through a barrier, the builtins, a uniform
// block, storage-buffer writes and atomics across workgroups, and a storage image.
layout(local_size_x = 8, local_size_y = 2) in;
layout(std140, set = 0, binding = 0) uniform U { uint scale; } u;
layout(std430, set = 0, binding = 1) buffer S { uint total; int lowest; uint order[]; } s;
layout(set = 0, binding = 2, rgba32f) uniform image2D img;
shared uint tile[16];
void main() {
  const uint l = gl_LocalInvocationIndex, g = gl_WorkGroupID.x;
  tile[l] = l * u.scale;
  barrier();
  s.order[g * 16u + l] = tile[15u - l];
  atomicAdd(s.total, gl_GlobalInvocationID.x + 1u);
  atomicMin(s.lowest, int(gl_GlobalInvocationID.y) - int(g));
  const vec4 before = imageLoad(img, ivec2(gl_GlobalInvocationID.xy));
  imageStore(img, ivec2(gl_GlobalInvocationID.xy),
             before + vec4(float(gl_LocalInvocationID.x), float(gl_LocalInvocationID.y), float(g), float(gl_NumWorkGroups.x)));
}
