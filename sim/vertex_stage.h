#pragma once
// The vertex stage's buffer counters. VertexShader::run has no counters argument (changing it would touch
// every shader), so shade_vertices points this thread's pointer at its chunk's Counters while the chunk
// runs and clears it after; a SPIR-V vertex shader counts its uniform-/storage-buffer bytes there.
// nullptr outside shade_vertices (a shader run directly counts nothing).
#include "counters.h"

namespace tessera {

Counters*& vertex_stage_counters();

}  // namespace tessera
