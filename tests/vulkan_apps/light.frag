#version 450
// Subpass 1: the G-buffer read back through input attachments at this pixel, lit by one directional
// light from a uniform block plus an ambient term.
layout(input_attachment_index = 0, set = 0, binding = 0) uniform subpassInput albedo;
layout(input_attachment_index = 1, set = 0, binding = 1) uniform subpassInput packed_normal;
layout(set = 0, binding = 2) uniform Light { vec4 dir; vec4 color; } light;
layout(location = 0) out vec4 o;
void main() {
  const vec4 a = subpassLoad(albedo);
  const vec3 n = normalize(subpassLoad(packed_normal).xyz * 2.0 - 1.0);
  const float d = max(dot(n, normalize(light.dir.xyz)), 0.0);
  o = vec4(a.rgb * (0.15 + d * light.color.rgb), 1.0);
}
