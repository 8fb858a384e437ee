#version 450
// passes.cpp `state`, second render pass: the storage buffer the first pass's shaders wrote, as a colour:
// red the fragment count, green 100 x pix(40, 26) (covered) + 50 x pix(61, 26) (a helper lane), blue vmax.
layout(set = 0, binding = 0) buffer Stats { uint vmax; uint frags; uint pix[]; } stats;
layout(location = 0) out vec4 o;
void main() {
  const uint g = 100u * stats.pix[26u * 64u + 40u] + 50u * stats.pix[26u * 64u + 61u];
  o = vec4(float(stats.frags & 255u) / 255.0, float(g) / 255.0, float(stats.vmax & 255u) / 255.0, 1.0);
}
