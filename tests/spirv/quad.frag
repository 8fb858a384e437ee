#version 450
// Closed-form checks of the fragment stage: quad derivatives, an implicit-LOD sample, discard.
layout(set = 0, binding = 1) uniform sampler2D tex;
layout(location = 0) in vec4 color;
layout(location = 1) in vec2 uv;
layout(location = 0) out vec4 o;
void main() {
  float dx = dFdx(gl_FragCoord.x * 2.0);
  float dy = dFdy(uv.y);
  vec4 t = texture(tex, uv);
  float loop = 0.0;
  for (int i = 0; i < int(color.g); ++i) loop += 0.5;
  o = vec4(dx, dy, t.r, loop + max(color.a, 1.0));
  if (gl_FragCoord.x > 3.0 && gl_FragCoord.x < 4.0) discard;
}
