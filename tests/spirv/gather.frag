#version 450
// Uses an instruction the interpreter does not run (OpImageGather): loading it must fail naming it.
layout(set = 0, binding = 0) uniform sampler2D tex;
layout(location = 0) out vec4 o;
void main() { o = textureGather(tex, vec2(0.5)); }
