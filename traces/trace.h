// Trace files (.tstrace): the recorder that writes one while a run executes, the reader that streams
// one back, the validator and the replayer. The format is in docs/trace-format.md; every command's
// encoding, checks and replay follow from traces/commands.inc.
#pragma once
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <unordered_map>
#include <variant>
#include <vector>

#include "sim/common.h"
#include "traces/commands.h"

namespace tessera::trace {

// 2: compute passes of several dispatches (opcodes 18-20; 14 retired).
// 3: Vulkan captures: SPIR-V shader modules and presents (opcodes 22-23). Version 2 files still load.
inline constexpr uint32_t kFormatVersion = 4;
inline constexpr uint32_t kOldestFormatVersion = 2;

// Turns a trace's ShaderModule into registered shaders (set by the program that links the SPIR-V
// interpreter; without it a trace with shader modules is refused). Throws InputError on a bad module.
using ShaderModuleLoader = void (*)(const ShaderModuleCmd& cmd, const std::vector<uint8_t>& spirv);
void set_shader_module_loader(ShaderModuleLoader loader);

// A bad trace file: one line naming the file, the section and the offset. Exit code 2 like all bad input.
struct TraceError : InputError {
  using InputError::InputError;
};

// Any command of the list.
using Command = std::variant<
#define TESSERA_COMMAND(Name, opcode, fields) Name##Cmd,
#include "commands.inc"
#undef TESSERA_COMMAND
    std::monostate>;

// 64-bit content hash used to deduplicate blobs (documented in docs/trace-format.md).
uint64_t content_hash(const uint8_t* data, size_t bytes);

// Writes a trace while a run executes. Commands stream to the file in checksummed chunks; blobs are
// kept compressed in memory (each distinct content once) and written by finish().
class TraceRecorder final : public CommandRecorder {
 public:
  explicit TraceRecorder(const std::string& path);  // the file is created now; throws InputError
  ~TraceRecorder() override;                         // without finish(): the file is removed
#define TESSERA_COMMAND(Name, opcode, fields) void record(const Name##Cmd& c) override;
#include "commands.inc"
#undef TESSERA_COMMAND
  // Completes the file: blobs, blob table, metadata (`meta`, see the format page) and the header.
  void finish(const nlohmann::json& meta, uint32_t frame_count);
  uint64_t blob_raw_bytes() const { return blob_raw_bytes_; }

 private:
  struct BlobEntry {
    uint64_t hash, raw_bytes;
    std::vector<uint8_t> stored;
    uint8_t encoding;
    uint32_t crc;
  };
  uint32_t add_blob(const Blob& b);
  template <class C> void emit(Op op, const C& c);
  void flush_chunk();
  void write_bytes(const void* p, size_t n);

  std::string path_;
  std::FILE* file_ = nullptr;
  bool finished_ = false;
  std::vector<uint8_t> chunk_;
  uint64_t commands_bytes_ = 0;
  uint32_t commands_crc_ = 0;
  std::vector<BlobEntry> blobs_;
  std::unordered_map<uint64_t, uint32_t> blob_by_hash_;
  uint64_t blob_raw_bytes_ = 0;
};

struct SectionInfo {
  std::string name;
  uint64_t offset = 0, size_bytes = 0;
  uint32_t crc = 0;
};
struct BlobInfo {
  uint64_t hash = 0, offset = 0, stored_bytes = 0, raw_bytes = 0;
  uint32_t crc = 0;
  uint8_t encoding = 0;  // 0 raw, 1 zlib
};

// A command and where it came from.
struct CommandAt {
  Command cmd;
  uint8_t op = 0;
  uint64_t offset = 0;  // of its opcode byte, within the commands section
  uint64_t index = 0;   // 0-based position in the stream
};

// Reads a trace: the header, section table, metadata and blob table at open; commands one checksummed
// chunk at a time (the file is never loaded whole); blobs by offset when asked for.
class TraceReader {
 public:
  explicit TraceReader(const std::string& path);                    // throws TraceError
  TraceReader(std::FILE* file, const std::string& name, bool own);  // for in-memory input (fuzzing)
  ~TraceReader();
  TraceReader(const TraceReader&) = delete;
  TraceReader& operator=(const TraceReader&) = delete;

  uint32_t format_version() const { return version_; }
  const std::string& tool_version() const { return tool_version_; }
  uint32_t frame_count() const { return frames_; }
  uint64_t file_bytes() const { return file_bytes_; }
  const std::vector<SectionInfo>& sections() const { return sections_; }
  const std::vector<BlobInfo>& blobs() const { return blobs_; }
  const nlohmann::json& meta() const { return meta_; }

  // The next command; false at the end of the stream (whose checksum is then verified).
  bool next(CommandAt& out);
  // A blob's bytes, checksum-verified and inflated.
  std::vector<uint8_t> load_blob(uint32_t index);
  // Verifies a whole section's checksum (validate does it for every section).
  void verify_section(const std::string& name);
  [[noreturn]] void fail(const std::string& section, uint64_t offset, const std::string& what) const;

 private:
  void open();
  void open_or_close();
  void read_at(uint64_t offset, void* dst, size_t n, const std::string& section);
  const SectionInfo& section(const std::string& name) const;

  std::string name_;
  std::FILE* file_ = nullptr;
  bool own_ = true;
  uint64_t file_bytes_ = 0;
  uint32_t version_ = 0, frames_ = 0;
  std::string tool_version_;
  std::vector<SectionInfo> sections_;
  std::vector<BlobInfo> blobs_;
  nlohmann::json meta_;
  // Streaming state of the commands section.
  uint64_t next_chunk_ = 0;  // section-relative offset of the next chunk header
  std::vector<uint8_t> chunk_;
  uint64_t chunk_offset_ = 0;  // section-relative offset of chunk_[0]
  size_t chunk_pos_ = 0;
  uint64_t command_index_ = 0;
  uint32_t running_crc_ = 0;
};

// Checks every reference of a command stream: ids exist and are of the right kind when used, creations
// get the next id, blobs exist, passes and frames nest. Stateful: feed it the commands in order.
class Validator {
 public:
  Validator(const TraceReader& reader) : reader_(reader) {}
  void check(const CommandAt& c);
  void finish();  // the stream ended: no open pass or frame, frame count as in the header
  uint64_t frames() const { return frames_; }

  // Used by the generated per-field checks.
  void field(const char* cmd_field, const TextureId& r);
  void field(const char* cmd_field, const BufferId& r);
  void field(const char* cmd_field, const AnyId& r);
  void field(const char* cmd_field, const NewId& r);
  void field(const char* cmd_field, const Blob& b);
  void field(const char* cmd_field, const RenderPassDesc& d);
  void field(const char* cmd_field, const DrawCommand& d);
  void field(const char* cmd_field, const DispatchCommand& d);
  template <class T> void field(const char*, const T&) {}  // plain values refer to nothing

#define TESSERA_COMMAND(Name, opcode, fields) void check(const Name##Cmd& c);
#include "commands.inc"
#undef TESSERA_COMMAND

 private:
#define TESSERA_COMMAND(Name, opcode, fields) void effect(const Name##Cmd& c);
#include "commands.inc"
#undef TESSERA_COMMAND
  enum class Kind : uint8_t { Texture, Buffer, Destroyed };
  [[noreturn]] void fail(const std::string& what) const;
  void want(ResourceId id, Kind kind, const std::string& what);
  void bindings(const Bindings& b, const std::string& what);

  const TraceReader& reader_;
  const CommandAt* at_ = nullptr;
  std::vector<Kind> kinds_;
  bool in_pass_ = false, in_compute_ = false, in_frame_ = false;
  uint32_t subpasses_ = 0, subpass_ = 0;
  uint64_t frames_ = 0;
};

// Replays a trace on a device, validating each command before it runs. Frame boundaries go to the hooks
// (the run report); everything else to the device.
struct ReplayHooks {
  std::function<void(const FrameBeginCmd&)> frame_begin;
  std::function<void(const FrameEndCmd&)> frame_end;
  // After a Present has filled its hdr and display textures: the driver's own image (RGBA8).
  std::function<void(const PresentCmd&, const std::vector<uint8_t>& presented)> present;
};
void replay(TraceReader& reader, Device& dev, const ReplayHooks& hooks);

// Reads, checksums and validates the whole file; returns counts for `trace info`. Throws TraceError.
struct TraceSummary {
  uint64_t frames = 0, passes = 0, draws = 0, dispatches = 0, textures = 0, buffers = 0, commands = 0;
  uint64_t shader_modules = 0;
  std::vector<std::string> shader_names;  // "name (stage, bytes)" of each ShaderModule
  std::vector<std::string> pass_lines;    // per render pass: name, attachments with load/store ops, draws
  uint64_t blob_count = 0, blob_raw_bytes = 0, blob_stored_bytes = 0, upload_bytes = 0, uniform_bytes = 0;
};
TraceSummary validate(TraceReader& reader, bool load_blobs);

}  // namespace tessera::trace
