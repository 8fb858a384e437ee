// Post-processing passes shared by workloads: the full-screen triangle and tone mapping to the display.
#pragma once
#include <glm/glm.hpp>

#include "sim/graph.h"

namespace tessera {

// ACES filmic fit by Stephen Hill (as in three.js): input scaled by 1/0.6, RRT+ODT fit between the
// input and output matrices, then clamped to [0,1]. Linear in, linear display-referred out.
glm::vec3 tonemap_aces_hill(glm::vec3 x);

// Vertex shader of the full-screen triangle (3 vertices from the vertex index, varyings uv).
const VertexShader* fullscreen_vs();

// Draws the full-screen triangle of a pass with the given fragment shader and uniforms.
void draw_fullscreen(Device& dev, const FragmentShader* fs, const Bindings& b, const std::string& label);

// The tone map's fragment shader: texture 0 (one texel per pixel) x exposure, Inf -> 1e4 and NaN -> 0,
// ACES (Hill), written to an sRGB target. Uniforms: TonemapUniforms.
struct TonemapUniforms {
  float exposure = 1.0f;
};
const FragmentShader* tonemap_aces_hill_fs();

}  // namespace tessera
