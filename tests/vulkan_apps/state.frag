#version 450
// passes.cpp `state`: with `count` set, every fragment adds 1 to `frags` and stores 1 at its pixel
// (helper invocations must do neither).
layout(location = 0) in vec4 color;
layout(location = 0) out vec4 o;
layout(push_constant) uniform P { float depth; uint step; uint count; } pc;
layout(set = 0, binding = 0) buffer Stats { uint vmax; uint frags; uint pix[]; } stats;
void main() {
  if (pc.count != 0u) {
    atomicAdd(stats.frags, 1u);
    stats.pix[uint(gl_FragCoord.y) * 64u + uint(gl_FragCoord.x)] = 1u;
  }
  o = color;
}
