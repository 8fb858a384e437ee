#version 450
// Closed-form checks of the SPIR-V interpreter's vertex stage (tests/test_spirv.cpp).
layout(set = 0, binding = 0) uniform U { mat4 m; vec4 tint; } u;
layout(push_constant) uniform P { vec4 offset; } pc;
layout(location = 0) in vec4 pos;
layout(location = 0) out vec4 color;
layout(location = 1) out vec2 uv;
void main() {
  gl_Position = u.m * pos + pc.offset;
  color = u.tint * float(gl_VertexIndex);
  uv = pos.xy;
}
