#version 450
layout(set = 0, binding = 0) uniform U { vec4 tint; } u;
layout(set = 0, binding = 1) uniform sampler2D tex;
layout(push_constant) uniform P { float textured; } pc;
layout(location = 0) in vec2 uv;
layout(location = 0) out vec4 o;
void main() {
  o = pc.textured > 0.5 ? texture(tex, uv) * u.tint : u.tint;
}
