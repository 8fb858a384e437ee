#version 450
// passes.cpp `state`, second render pass: positions in pixels (R16G16_SSCALED).
layout(location = 0) in vec2 pos;
void main() { gl_Position = vec4(pos.x / 32.0 - 1.0, pos.y / 24.0 - 1.0, 0.5, 1.0); }
