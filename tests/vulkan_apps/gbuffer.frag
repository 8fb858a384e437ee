#version 450
// Subpass 0: albedo (a procedural checker) and the normal, packed to [0, 1], into two colour targets.
layout(location = 0) in vec3 normal;
layout(location = 1) in vec2 uv;
layout(location = 0) out vec4 albedo;
layout(location = 1) out vec4 packed_normal;
void main() {
  const vec2 c = floor(uv * 8.0);
  const float k = mod(c.x + c.y, 2.0);
  albedo = mix(vec4(0.8, 0.4, 0.2, 1.0), vec4(0.2, 0.6, 0.8, 1.0), k);  // whole 8-bit codes (204, 102, 51, 153)
  packed_normal = vec4(normalize(normal) * 0.5 + 0.5, 1.0);
}
