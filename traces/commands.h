// Command structs, the opcode enum and the recorder interface, all generated from commands.inc.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "sim/device.h"
#include "sim/graph.h"

namespace tessera::trace {

// Field types that say what a value refers to (see commands.inc).
struct NewId { ResourceId id = kNoResource; };
struct TextureId { ResourceId id = kNoResource; };
struct BufferId { ResourceId id = kNoResource; };
struct AnyId { ResourceId id = kNoResource; };
inline constexpr uint32_t kNoBlob = 0xFFFFFFFFu;
// Bytes of an upload. Recording: `data`/`size_bytes` point at the caller's bytes. Reading: `index` is the
// blob's entry in the blob table; the replayer loads it and points `data` at it.
struct Blob {
  const uint8_t* data = nullptr;
  uint64_t size_bytes = 0;
  uint32_t index = kNoBlob;
};
// The camera of a frame (workloads' CameraParams, which sim cannot see; converted by the run harness).
struct CameraFields {
  float eye[3] = {0, 0, 5}, target[3] = {0, 0, 0}, up[3] = {0, 1, 0};
  float fovy_deg = 60.0f, znear = 0.1f, zfar = 1000.0f;
};
using CulledList = std::vector<RenderGraph::Culled>;
using PassUsesList = std::vector<RenderGraph::PassUses>;  // the graph's resource versions per pass

#define TESSERA_FIELD(Type, name) Type name{};
#define TESSERA_COMMAND(Name, opcode, fields) struct Name##Cmd { fields };
#include "commands.inc"
#undef TESSERA_COMMAND
#undef TESSERA_FIELD

enum class Op : uint8_t {
#define TESSERA_COMMAND(Name, opcode, fields) Name = opcode,
#include "commands.inc"
#undef TESSERA_COMMAND
};
const char* op_name(uint8_t op);  // "?" when unknown

// Receives every command as the Device (or the run harness, for frame boundaries) issues it, before
// it executes.
class CommandRecorder {
 public:
  virtual ~CommandRecorder() = default;
#define TESSERA_COMMAND(Name, opcode, fields) virtual void record(const Name##Cmd& c) = 0;
#include "commands.inc"
#undef TESSERA_COMMAND
};

}  // namespace tessera::trace
