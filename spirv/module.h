// SPIR-V shaders on Tessera's device: a module parsed once when a trace loads, run by an interpreter
// behind the VertexShader / FragmentShader interfaces (fragment quads run their four lanes in step at
// derivatives and implicit-LOD samples, so those see the quad's values). Every texel read goes through
// Tessera's sampler with the draw's sample context, so the architecture models cost it like any draw.
//
// Resources follow the capture layer's draw ABI (capture/translate.h): the draw's uniform block starts
// with a header (viewport, framebuffer size, byte offset of each buffer slot), then the push constants;
// `interface` (JSON) lists which descriptor (set, binding, element) each buffer and texture slot holds.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sim/common.h"
#include "sim/pipeline.h"

namespace tessera::spirv {

enum class Stage : uint32_t { Vertex = 0, Fragment = 1, Compute = 2 };

class Module;  // the parsed program (opaque)

// Parses and checks `words` for `stage`/`entry`; an unsupported instruction, capability or type is an
// InputError naming it and `name`. The shader objects are registered under `name` (version 1).
void register_module(const std::string& name, Stage stage, const std::string& entry, const std::string& interface,
                     const std::vector<uint8_t>& spirv);

// The same, returning the objects without registering them (tests).
std::unique_ptr<VertexShader> make_vertex_shader(const std::string& name, const std::string& entry,
                                                 const std::string& interface, const std::vector<uint8_t>& spirv);
std::unique_ptr<FragmentShader> make_fragment_shader(const std::string& name, const std::string& entry,
                                                     const std::string& interface, const std::vector<uint8_t>& spirv);
// Compute: storage buffers are the dispatch's rw_buffers (uniform buffers its bindings' buffers), storage
// images its rw_textures, numbered by the interface's "images" list; OpControlBarrier synchronises the
// workgroup; atomics on storage buffers are atomic across workgroups (threads).
std::unique_ptr<ComputeShader> make_compute_shader(const std::string& name, const std::string& entry,
                                                   const std::string& interface, const std::vector<uint8_t>& spirv);

}  // namespace tessera::spirv
