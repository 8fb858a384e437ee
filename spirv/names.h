// Names of SPIR-V opcodes and capabilities for error messages (generated from the SPIR-V headers).
#pragma once
#include <cstdint>
#include <string>

namespace tessera::spirv {
std::string op_name(uint32_t opcode);          // "OpImageGather", or "opcode N" when unknown
std::string capability_name(uint32_t cap);     // "Geometry", or "capability N"
}  // namespace tessera::spirv
