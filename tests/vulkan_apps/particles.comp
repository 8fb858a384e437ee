#version 450
// Compute half of tests/vulkan_apps/passes.cpp `compute`: workgroup g writes the 6 vertices of quad g
// into a storage buffer that the draw then reads. Shared memory, a barrier and atomics feed the colour,
// so a broken one shows in the image: red = 51 exactly when the shared array round trip and the group's
// atomic sum (1 + ... + 64 = 2080) are right; blue = 50 x the largest group index + 1 (atomicMax across
// workgroups: 4 groups give 200).
layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) buffer Out { uint max_group; uint pad0, pad1, pad2; vec4 data[]; } o;
layout(push_constant) uniform P { vec2 size_px; } pc;
shared uint tile[64];
shared uint sum;
void main() {
  const uint l = gl_LocalInvocationID.x, g = gl_WorkGroupID.x;
  if (l == 0) sum = 0;
  tile[l] = l * 2u;
  barrier();
  atomicAdd(sum, l + 1u);
  atomicMax(o.max_group, g + 1u);
  barrier();
  if (l < 6u) {
    const vec2 c[6] = vec2[](vec2(0, 0), vec2(1, 0), vec2(1, 1), vec2(0, 0), vec2(1, 1), vec2(0, 1));
    const vec2 p0 = vec2(4.1 + float(g % 2u) * 30.0, 4.3 + float(g / 2u) * 20.0);
    const vec2 p = p0 + c[l] * vec2(24.0, 16.0);
    const float red = float(51u + tile[63u - l] - (63u - l) * 2u + sum - 2080u) / 255.0;
    o.data[2u * (g * 6u + l)] = vec4(2.0 * p / pc.size_px - 1.0, 0.5, 1.0);
    o.data[2u * (g * 6u + l) + 1u] = vec4(red, float(g * 60u + 30u) / 255.0, 0.0, 1.0);
  }
}
