#include "trace.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <filesystem>

#include "codec.h"

namespace tessera::trace {

namespace {

constexpr char kMagic[8] = {'T', 'S', 'T', 'R', 'A', 'C', 'E', '\x1a'};
constexpr size_t kToolVersionBytes = 16;
constexpr size_t kSectionEntryBytes = 32;
constexpr uint32_t kSectionCount = 4;
constexpr size_t kHeaderFixedBytes = 40;
constexpr size_t kHeaderBytes = kHeaderFixedBytes + kSectionCount * kSectionEntryBytes + 4;  // + header crc
constexpr size_t kChunkTargetBytes = 256 * 1024;
constexpr uint64_t kChunkMaxBytes = 256ull << 20;  // a reader refuses larger chunks
constexpr size_t kBlobEntryBytes = 40;
// Sections in file order.
const char* const kSectionNames[kSectionCount] = {"commands", "blobs", "blobtab", "meta"};

// The fuzz build (TESSERA_FUZZ) accepts wrong checksums, so mutated inputs reach the decoders behind them;
// checksums are otherwise always checked.
#ifdef TESSERA_FUZZ_SKIP_CHECKSUMS
constexpr bool kCheckCrc = false;
#else
constexpr bool kCheckCrc = true;
#endif
bool crc_differs(uint32_t a, uint32_t b) { return kCheckCrc && a != b; }

uint32_t crc_of(const uint8_t* p, size_t n, uint32_t crc = 0) {
  // zlib's crc32 takes a uInt length: feed large buffers in pieces.
  while (n) {
    const uInt piece = uInt(std::min<size_t>(n, 1u << 30));
    crc = uint32_t(crc32(crc, p, piece));
    p += piece;
    n -= piece;
  }
  return crc;
}

}  // namespace

const char* op_name(uint8_t op) {
  switch (op) {
#define TESSERA_COMMAND(Name, opcode, fields) \
  case opcode: return #Name;
#include "commands.inc"
#undef TESSERA_COMMAND
  }
  return "?";
}

// 64 bits at a time through a multiply-rotate mix, then the tail bytes, then a final avalanche (the
// constants are the 64-bit primes of xxHash; the construction is simpler and not xxHash-compatible).
uint64_t content_hash(const uint8_t* data, size_t bytes) {
  constexpr uint64_t P1 = 0x9E3779B185EBCA87ull, P2 = 0xC2B2AE3D27D4EB4Full, P3 = 0x165667B19E3779F9ull;
  auto rotl = [](uint64_t x, int r) { return (x << r) | (x >> (64 - r)); };
  uint64_t h = P3 ^ (uint64_t(bytes) * P1);
  size_t i = 0;
  for (; i + 8 <= bytes; i += 8) {
    uint64_t w;
    std::memcpy(&w, data + i, 8);  // little-endian hosts only (as is all of Tessera)
    h = rotl(h ^ (w * P2), 31) * P1;
  }
  for (; i < bytes; ++i) h = rotl(h ^ (uint64_t(data[i]) * P3), 11) * P1;
  h ^= h >> 33;
  h *= P2;
  h ^= h >> 29;
  h *= P3;
  h ^= h >> 32;
  return h;
}

// ---- recorder ----

namespace {
struct RecorderBlobs final : BlobSink {
  std::function<uint32_t(const Blob&)> fn;
  uint32_t intern(const Blob& b) override { return fn(b); }
};
}  // namespace

TraceRecorder::TraceRecorder(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "wb");
  if (!file_) throw InputError("--record: cannot create '" + path + "': " + std::strerror(errno));
  std::vector<uint8_t> zeros(kHeaderBytes, 0);  // the header is written last, when sizes are known
  write_bytes(zeros.data(), zeros.size());
}

TraceRecorder::~TraceRecorder() {
  if (file_) std::fclose(file_);
  if (!finished_) {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
}

void TraceRecorder::write_bytes(const void* p, size_t n) {
  if (n && std::fwrite(p, 1, n, file_) != n) throw InputError("--record: cannot write '" + path_ + "'");
}

uint32_t TraceRecorder::add_blob(const Blob& b) {
  const uint64_t h = content_hash(b.data, b.size_bytes);
  auto it = blob_by_hash_.find(h);
  if (it != blob_by_hash_.end() && blobs_[it->second].raw_bytes == b.size_bytes) return it->second;
  BlobEntry e;
  e.hash = h;
  e.raw_bytes = b.size_bytes;
  e.encoding = 0;
  // zlib when it saves at least 1/16 (encoded PNG/JPEG images do not compress: stored as they are).
  uLongf bound = compressBound(uLong(b.size_bytes));
  e.stored.resize(bound);
  if (b.size_bytes > 64 && compress2(e.stored.data(), &bound, b.data, uLong(b.size_bytes), 6) == Z_OK &&
      bound < b.size_bytes - b.size_bytes / 16) {
    e.stored.resize(bound);
    e.encoding = 1;
  } else {
    e.stored.assign(b.data, b.data + b.size_bytes);
  }
  e.crc = crc_of(e.stored.data(), e.stored.size());
  blob_raw_bytes_ += b.size_bytes;
  blobs_.push_back(std::move(e));
  const uint32_t index = uint32_t(blobs_.size() - 1);
  blob_by_hash_.emplace(h, index);
  return index;
}

template <class C> void TraceRecorder::emit(Op op, const C& c) {
  RecorderBlobs sink;
  sink.fn = [this](const Blob& b) { return add_blob(b); };
  std::vector<uint8_t> body;
  Out o{body, &sink};
  // Generated: each field in list order.
  put_fields(o, c);
  Out head{chunk_};
  head.u8(uint8_t(op));
  head.u32(uint32_t(body.size()));
  chunk_.insert(chunk_.end(), body.begin(), body.end());
  if (chunk_.size() >= kChunkTargetBytes) flush_chunk();
}

void TraceRecorder::flush_chunk() {
  if (chunk_.empty()) return;
  std::vector<uint8_t> head;
  Out o{head};
  o.u32(uint32_t(chunk_.size()));
  o.u32(crc_of(chunk_.data(), chunk_.size()));
  write_bytes(head.data(), head.size());
  write_bytes(chunk_.data(), chunk_.size());
  commands_crc_ = crc_of(head.data(), head.size(), commands_crc_);
  commands_crc_ = crc_of(chunk_.data(), chunk_.size(), commands_crc_);
  commands_bytes_ += head.size() + chunk_.size();
  chunk_.clear();
}

// Per-command field encoders, generated from the list.
#define TESSERA_FIELD(Type, name) put(o, c.name);
#define TESSERA_COMMAND(Name, opcode, fields)                       \
  [[maybe_unused]] static void put_fields(Out& o, const Name##Cmd& c) { \
    (void)o;                                                        \
    (void)c;                                                        \
    fields                                                          \
  }
#include "commands.inc"
#undef TESSERA_COMMAND
#undef TESSERA_FIELD

#define TESSERA_COMMAND(Name, opcode, fields) \
  void TraceRecorder::record(const Name##Cmd& c) { emit(Op::Name, c); }
#include "commands.inc"
#undef TESSERA_COMMAND

void TraceRecorder::finish(const nlohmann::json& meta, uint32_t frame_count) {
  flush_chunk();
  SectionInfo s[kSectionCount];
  uint64_t at = kHeaderBytes;
  s[0] = {kSectionNames[0], at, commands_bytes_, commands_crc_};
  at += commands_bytes_;
  // Blobs, then their table.
  std::vector<uint8_t> table;
  Out t{table};
  t.u32(uint32_t(blobs_.size()));
  uint64_t blob_at = 0;
  uint32_t blob_crc = 0;
  for (const BlobEntry& e : blobs_) {
    write_bytes(e.stored.data(), e.stored.size());
    blob_crc = crc_of(e.stored.data(), e.stored.size(), blob_crc);
    t.u64(e.hash);
    t.u64(blob_at);
    t.u64(e.stored.size());
    t.u64(e.raw_bytes);
    t.u32(e.crc);
    t.u8(e.encoding);
    t.u8(0);
    t.u8(0);
    t.u8(0);
    blob_at += e.stored.size();
  }
  s[1] = {kSectionNames[1], at, blob_at, blob_crc};
  at += blob_at;
  write_bytes(table.data(), table.size());
  s[2] = {kSectionNames[2], at, table.size(), crc_of(table.data(), table.size())};
  at += table.size();
  const std::string text = meta.dump();
  write_bytes(text.data(), text.size());
  s[3] = {kSectionNames[3], at, text.size(), crc_of(reinterpret_cast<const uint8_t*>(text.data()), text.size())};

  std::vector<uint8_t> header;
  Out h{header};
  h.raw(kMagic, 8);
  h.u32(kFormatVersion);
  h.u32(uint32_t(kHeaderBytes));
  char tool[kToolVersionBytes] = {};
  std::strncpy(tool, kVersion, kToolVersionBytes - 1);
  h.raw(tool, kToolVersionBytes);
  h.u32(frame_count);
  h.u32(kSectionCount);
  for (const SectionInfo& e : s) {
    char name[8] = {};
    std::memcpy(name, e.name.data(), std::min<size_t>(8, e.name.size()));
    h.raw(name, 8);
    h.u64(e.offset);
    h.u64(e.size_bytes);
    h.u32(e.crc);
    h.u32(0);
  }
  h.u32(crc_of(header.data(), header.size()));
  TESSERA_CHECK(header.size() == kHeaderBytes, "trace header size");
  if (std::fseek(file_, 0, SEEK_SET) != 0) throw InputError("--record: cannot write '" + path_ + "'");
  write_bytes(header.data(), header.size());
  if (std::fclose(file_) != 0) {
    file_ = nullptr;
    throw InputError("--record: cannot write '" + path_ + "'");
  }
  file_ = nullptr;
  finished_ = true;
}

// ---- reader ----

TraceReader::TraceReader(const std::string& path) : name_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (!file_) throw TraceError(path + ": cannot open: " + std::strerror(errno));
  open_or_close();
}

TraceReader::TraceReader(std::FILE* file, const std::string& name, bool own) : name_(name), file_(file), own_(own) {
  open_or_close();
}

// A constructor that throws runs no destructor: close the file here (the fuzzer found this leak).
void TraceReader::open_or_close() {
  try {
    open();
  } catch (...) {
    if (own_) std::fclose(file_);
    file_ = nullptr;
    throw;
  }
}

TraceReader::~TraceReader() {
  if (file_ && own_) std::fclose(file_);
}

void TraceReader::fail(const std::string& section, uint64_t offset, const std::string& what) const {
  std::string where = name_ + ": section '" + section + "', offset " + std::to_string(offset);
  for (const SectionInfo& s : sections_)
    if (s.name == section) where += " (file offset " + std::to_string(s.offset + offset) + ")";
  throw TraceError(where + ": " + what);
}

void TraceReader::read_at(uint64_t offset, void* dst, size_t n, const std::string& section) {
  const SectionInfo* s = nullptr;
  for (const SectionInfo& e : sections_)
    if (e.name == section) s = &e;
  const uint64_t base = s ? s->offset : 0;
  if (base + offset + n > file_bytes_)
    fail(section, offset, "truncated file: needs " + std::to_string(n) + " bytes, the file ends at " +
                              std::to_string(file_bytes_));
  if (std::fseek(file_, long(base + offset), SEEK_SET) != 0 || std::fread(dst, 1, n, file_) != n)
    fail(section, offset, "read error");
}

const SectionInfo& TraceReader::section(const std::string& name) const {
  for (const SectionInfo& s : sections_)
    if (s.name == name) return s;
  fail("header", 0, "no section '" + name + "'");
}

void TraceReader::open() {
  if (std::fseek(file_, 0, SEEK_END) != 0) fail("header", 0, "cannot seek");
  long end = std::ftell(file_);
  if (end < 0) fail("header", 0, "cannot tell the file size");
  file_bytes_ = uint64_t(end);
  if (file_bytes_ < kHeaderFixedBytes)
    fail("header", 0, "truncated file of " + std::to_string(file_bytes_) + " bytes (a header is " +
                          std::to_string(kHeaderBytes) + ")");
  std::vector<uint8_t> fixed(kHeaderFixedBytes);
  read_at(0, fixed.data(), fixed.size(), "header");
  if (std::memcmp(fixed.data(), kMagic, 8) != 0) fail("header", 0, "not a Tessera trace (bad magic)");
  auto on_header_error = [this](uint64_t off, const std::string& what) { fail("header", off, what); };
  In in{fixed.data() + 8, fixed.data() + fixed.size(), fixed.data(), 0, on_header_error};
  version_ = in.u32();
  if (version_ < kOldestFormatVersion || version_ > kFormatVersion)
    fail("header", 8, "unsupported format version " + std::to_string(version_) + " (this Tessera reads versions " +
                          std::to_string(kOldestFormatVersion) + " to " + std::to_string(kFormatVersion) + ")");
  const uint32_t header_bytes = in.u32();
  char tool[kToolVersionBytes + 1] = {};
  std::memcpy(tool, in.p, kToolVersionBytes);
  in.p += kToolVersionBytes;
  tool_version_ = tool;
  frames_ = in.u32();
  const uint32_t count = in.u32();
  if (count != kSectionCount || header_bytes != kHeaderBytes)
    fail("header", 12, "bad section count " + std::to_string(count) + " or header size " + std::to_string(header_bytes));
  std::vector<uint8_t> header(kHeaderBytes);
  read_at(0, header.data(), header.size(), "header");
  In h{header.data() + kHeaderFixedBytes, header.data() + header.size(), header.data(), 0, on_header_error};
  for (uint32_t k = 0; k < count; ++k) {
    const uint64_t entry_at = h.offset();
    char name[9] = {};
    std::memcpy(name, h.p, 8);
    h.p += 8;
    SectionInfo s;
    s.name = name;
    s.offset = h.u64();
    s.size_bytes = h.u64();
    s.crc = h.u32();
    h.u32();
    if (s.name != kSectionNames[k]) fail("header", entry_at, "section " + std::to_string(k) + " should be '" +
                                                             kSectionNames[k] + "', is '" + s.name + "'");
    sections_.push_back(s);
  }
  const uint32_t stored_crc = h.u32();
  if (crc_differs(crc_of(header.data(), kHeaderBytes - 4), stored_crc)) {
    sections_.clear();
    fail("header", kHeaderBytes - 4, "header checksum mismatch");
  }
  // Sections are contiguous, in order, and within the file.
  uint64_t at = kHeaderBytes;
  for (const SectionInfo& s : sections_) {
    if (s.offset != at) fail("header", 0, "section '" + s.name + "' does not start where the previous one ends");
    if (s.size_bytes > file_bytes_ || s.offset + s.size_bytes > file_bytes_)
      fail(s.name, 0, "truncated file: the section needs " + std::to_string(s.size_bytes) + " bytes at file offset " +
                          std::to_string(s.offset) + ", the file has " + std::to_string(file_bytes_));
    at += s.size_bytes;
  }
  if (at != file_bytes_) fail("meta", section("meta").size_bytes, "trailing bytes after the last section");

  // Metadata.
  const SectionInfo& m = section("meta");
  if (m.size_bytes > (64u << 20)) fail("meta", 0, "implausible size");
  std::string text(m.size_bytes, '\0');
  read_at(0, text.data(), text.size(), "meta");
  if (crc_differs(crc_of(reinterpret_cast<const uint8_t*>(text.data()), text.size()), m.crc)) fail("meta", 0, "checksum mismatch");
  try {
    meta_ = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    fail("meta", 0, "not valid JSON");
  }
  if (!meta_.is_object()) fail("meta", 0, "not a JSON object");

  // Blob table.
  const SectionInfo& t = section("blobtab");
  if (t.size_bytes < 4 || t.size_bytes > (1ull << 32)) fail("blobtab", 0, "bad size " + std::to_string(t.size_bytes));
  std::vector<uint8_t> table(t.size_bytes);
  read_at(0, table.data(), table.size(), "blobtab");
  if (crc_differs(crc_of(table.data(), table.size()), t.crc)) fail("blobtab", 0, "checksum mismatch");
  auto on_table_error = [this](uint64_t off, const std::string& what) { fail("blobtab", off, what); };
  In b{table.data(), table.data() + table.size(), table.data(), 0, on_table_error};
  const uint32_t n = b.u32();
  if (uint64_t(n) * kBlobEntryBytes + 4 != table.size()) fail("blobtab", 0, "blob count " + std::to_string(n) + " does not match the table size");
  const uint64_t blob_section = section("blobs").size_bytes;
  uint64_t expect = 0;
  blobs_.resize(n);
  for (BlobInfo& e : blobs_) {
    const uint64_t entry_at = b.offset();
    e.hash = b.u64();
    e.offset = b.u64();
    e.stored_bytes = b.u64();
    e.raw_bytes = b.u64();
    e.crc = b.u32();
    e.encoding = b.u8();
    b.p += 3;
    if (e.offset != expect || e.stored_bytes > blob_section || e.offset + e.stored_bytes > blob_section)
      fail("blobtab", entry_at, "blob outside the blob section");
    if (e.encoding > 1) fail("blobtab", entry_at + 36, "unknown blob encoding " + std::to_string(e.encoding));
    if (e.encoding == 0 && e.raw_bytes != e.stored_bytes) fail("blobtab", entry_at, "raw blob with two sizes");
    // zlib cannot inflate more than ~1032:1, so a corrupt size cannot make a reader allocate gigabytes.
    if (e.raw_bytes > (8ull << 30) || (e.encoding == 1 && e.raw_bytes > e.stored_bytes * 1032 + 1024))
      fail("blobtab", entry_at + 24, "implausible raw size " + std::to_string(e.raw_bytes) + " for " +
                                         std::to_string(e.stored_bytes) + " stored bytes");
    expect += e.stored_bytes;
  }
  if (expect != blob_section) fail("blobtab", 0, "blobs do not cover the blob section");
}

void TraceReader::verify_section(const std::string& name) {
  const SectionInfo& s = section(name);
  std::vector<uint8_t> buf(size_t(std::min<uint64_t>(s.size_bytes, 1 << 20)));
  uint32_t crc = 0;
  for (uint64_t at = 0; at < s.size_bytes;) {
    const size_t n = size_t(std::min<uint64_t>(buf.size(), s.size_bytes - at));
    read_at(at, buf.data(), n, name);
    crc = crc_of(buf.data(), n, crc);
    at += n;
  }
  if (crc_differs(crc, s.crc)) fail(name, 0, "section checksum mismatch");
}

std::vector<uint8_t> TraceReader::load_blob(uint32_t index) {
  if (index >= blobs_.size()) fail("blobtab", 0, "no blob " + std::to_string(index));
  const BlobInfo& e = blobs_[index];
  std::vector<uint8_t> stored(e.stored_bytes);
  read_at(e.offset, stored.data(), stored.size(), "blobs");
  if (crc_differs(crc_of(stored.data(), stored.size()), e.crc))
    fail("blobs", e.offset, "checksum mismatch in blob " + std::to_string(index));
  if (e.encoding == 0) return stored;
  std::vector<uint8_t> raw(e.raw_bytes);
  uLongf raw_bytes = uLongf(e.raw_bytes);
  if (uncompress(raw.data(), &raw_bytes, stored.data(), uLong(stored.size())) != Z_OK || raw_bytes != e.raw_bytes)
    fail("blobs", e.offset, "blob " + std::to_string(index) + " does not inflate to its " + std::to_string(e.raw_bytes) + " bytes");
  return raw;
}

// Per-command field decoders, generated from the list.
#define TESSERA_FIELD(Type, name) get(in, c.name);
#define TESSERA_COMMAND(Name, opcode, fields)                 \
  [[maybe_unused]] static void get_fields(In& in, Name##Cmd& c) { \
    (void)in;                                                 \
    (void)c;                                                  \
    fields                                                    \
  }
#include "commands.inc"
#undef TESSERA_COMMAND
#undef TESSERA_FIELD

bool TraceReader::next(CommandAt& out) {
  const SectionInfo& s = section("commands");
  if (chunk_pos_ >= chunk_.size()) {
    if (next_chunk_ >= s.size_bytes) {
      if (crc_differs(running_crc_, s.crc)) fail("commands", 0, "section checksum mismatch");
      return false;
    }
    if (s.size_bytes - next_chunk_ < 8) fail("commands", next_chunk_, "truncated chunk header");
    uint8_t head[8];
    read_at(next_chunk_, head, 8, "commands");
    running_crc_ = crc_of(head, 8, running_crc_);
    In h{head, head + 8, head, next_chunk_, [this](uint64_t off, const std::string& w) { fail("commands", off, w); }};
    const uint32_t bytes = h.u32(), crc = h.u32();
    if (bytes == 0 || bytes > kChunkMaxBytes || bytes > s.size_bytes - next_chunk_ - 8)
      fail("commands", next_chunk_, "bad chunk size " + std::to_string(bytes));
    chunk_.resize(bytes);
    read_at(next_chunk_ + 8, chunk_.data(), bytes, "commands");
    if (crc_differs(crc_of(chunk_.data(), bytes), crc)) fail("commands", next_chunk_, "chunk checksum mismatch");
    running_crc_ = crc_of(chunk_.data(), bytes, running_crc_);
    chunk_offset_ = next_chunk_ + 8;
    next_chunk_ += 8 + bytes;
    chunk_pos_ = 0;
  }
  auto on_error = [this](uint64_t off, const std::string& w) { fail("commands", off, w); };
  In in{chunk_.data() + chunk_pos_, chunk_.data() + chunk_.size(), chunk_.data() + chunk_pos_,
        chunk_offset_ + chunk_pos_, on_error};
  out.offset = in.offset();
  out.index = command_index_++;
  out.op = in.u8();
  const uint32_t body = in.u32();
  in.need(body);
  In b{in.p, in.p + body, in.p, in.offset(), on_error};
  switch (out.op) {
#define TESSERA_COMMAND(Name, opcode, fields) \
  case opcode: {                              \
    Name##Cmd c;                              \
    get_fields(b, c);                         \
    out.cmd = std::move(c);                   \
    break;                                    \
  }
#include "commands.inc"
#undef TESSERA_COMMAND
    default:
      fail("commands", out.offset, "unknown command opcode " + std::to_string(out.op));
  }
  if (b.p != b.end)
    fail("commands", b.offset(), std::string(op_name(out.op)) + " has " + std::to_string(b.end - b.p) +
                                     " bytes more than its fields");
  chunk_pos_ += 5 + body;
  return true;
}

// ---- validator ----

void Validator::fail(const std::string& what) const {
  reader_.fail("commands", at_ ? at_->offset : 0,
               (at_ ? "command " + std::to_string(at_->index) + " " + op_name(at_->op) + ": " : std::string()) + what);
}

void Validator::want(ResourceId id, Kind kind, const std::string& what) {
  const char* name = kind == Kind::Texture ? "texture" : "buffer";
  if (id >= kinds_.size())
    fail(what + " refers to resource " + std::to_string(id) + ", out of range (" + std::to_string(kinds_.size()) +
         " created so far)");
  if (kinds_[id] == Kind::Destroyed) fail(what + " refers to resource " + std::to_string(id) + ", already destroyed");
  if (kinds_[id] != kind) fail(what + " refers to resource " + std::to_string(id) + ", which is not a " + name);
}

void Validator::field(const char* f, const TextureId& r) { want(r.id, Kind::Texture, f); }
void Validator::field(const char* f, const BufferId& r) { want(r.id, Kind::Buffer, f); }
void Validator::field(const char* f, const AnyId& r) {
  // Destroying twice is harmless on the device (the run harness and the workload may both release).
  if (r.id >= kinds_.size())
    fail(std::string(f) + " refers to resource " + std::to_string(r.id) + ", out of range (" +
         std::to_string(kinds_.size()) + " created so far)");
}
void Validator::field(const char* f, const NewId& r) {
  if (r.id != kinds_.size())
    fail(std::string(f) + " is " + std::to_string(r.id) + ", but the device's next id is " + std::to_string(kinds_.size()));
}
void Validator::field(const char* f, const Blob& b) {
  if (b.index >= reader_.blobs().size())
    fail(std::string(f) + " refers to blob " + std::to_string(b.index) + ", out of range (" +
         std::to_string(reader_.blobs().size()) + " blobs)");
}
void Validator::bindings(const Bindings& b, const std::string& what) {
  for (int k = 0; k < kMaxTextureBindings; ++k)
    if (b.textures[k] != kNoResource) want(b.textures[k], Kind::Texture, what + " texture binding " + std::to_string(k));
  for (int k = 0; k < kMaxBufferBindings; ++k)
    if (b.buffers[k] != kNoResource) want(b.buffers[k], Kind::Buffer, what + " buffer binding " + std::to_string(k));
  if (b.view != kNoResource) want(b.view, Kind::Buffer, what + " view block");
}
void Validator::field(const char*, const RenderPassDesc& d) {
  for (size_t k = 0; k < d.attachments.size(); ++k) {
    want(d.attachments[k].texture, Kind::Texture, "attachment " + std::to_string(k));
    if (d.attachments[k].resolve_to != kNoResource)
      want(d.attachments[k].resolve_to, Kind::Texture, "resolve target of attachment " + std::to_string(k));
  }
  const int count = int(d.attachments.size());
  for (size_t s = 0; s < d.subpasses.size(); ++s) {
    auto in_range = [&](int a) {
      if (a < -1 || a >= count)
        fail("subpass " + std::to_string(s) + " names attachment " + std::to_string(a) + ", out of range");
    };
    for (int a : d.subpasses[s].colors) in_range(a < 0 ? count : a);
    for (int a : d.subpasses[s].inputs) in_range(a < 0 ? count : a);
    in_range(d.subpasses[s].depth_stencil);
  }
}
void Validator::field(const char*, const DrawCommand& d) {
  for (int k = 0; k < kMaxVertexAttributes; ++k)
    if (d.attributes[k].buffer != kNoResource) want(d.attributes[k].buffer, Kind::Buffer, "vertex attribute " + std::to_string(k));
  if (d.index_buffer != kNoResource) want(d.index_buffer, Kind::Buffer, "index buffer");
  if (!d.pipeline.vs) fail("draw has no vertex shader");
  bindings(d.bindings, "draw");
}
void Validator::field(const char*, const DispatchCommand& d) {
  if (!d.cs) fail("dispatch has no compute shader");
  bindings(d.bindings, "dispatch");
  for (int k = 0; k < kMaxBufferBindings; ++k)
    if (d.rw_buffers[k] != kNoResource) want(d.rw_buffers[k], Kind::Buffer, "storage buffer " + std::to_string(k));
  for (int k = 0; k < kMaxTextureBindings; ++k)
    if (d.rw_textures[k] != kNoResource) want(d.rw_textures[k], Kind::Texture, "storage texture " + std::to_string(k));
}

// Per-command checks, generated: every field through field(), then the command's effect on the state.
#define TESSERA_FIELD(Type, name) field(#name, c.name);
#define TESSERA_COMMAND(Name, opcode, fields) \
  void Validator::check(const Name##Cmd& c) { \
    fields                                    \
    effect(c);                                \
  }
#include "commands.inc"
#undef TESSERA_FIELD
#undef TESSERA_COMMAND

void Validator::check(const CommandAt& c) {
  at_ = &c;
  std::visit(
      [&](const auto& cmd) {
        using T = std::decay_t<decltype(cmd)>;
        if constexpr (!std::is_same_v<T, std::monostate>) check(cmd);
      },
      c.cmd);
}

// What each command does to the state the checks see: resources, passes, frames.
void Validator::effect(const FrameBeginCmd& c) {
  if (in_frame_) fail("frame begins inside frame " + std::to_string(frames_));
  if (c.frame != frames_) fail("frame " + std::to_string(c.frame) + " where frame " + std::to_string(frames_) + " is due");
  in_frame_ = true;
}
void Validator::effect(const FrameEndCmd& c) {
  if (!in_frame_ || c.frame != frames_) fail("frame end without its frame begin");
  if (in_pass_) fail("frame ends inside a render pass");
  if (in_compute_) fail("frame ends inside a compute pass");
  in_frame_ = false;
  ++frames_;
}
void Validator::effect(const CreateTextureCmd&) { kinds_.push_back(Kind::Texture); }
void Validator::effect(const CreateBufferCmd&) { kinds_.push_back(Kind::Buffer); }
void Validator::effect(const UploadTextureCmd&) {}
void Validator::effect(const UploadImageCmd&) {}
void Validator::effect(const GenerateMipsCmd&) {}
void Validator::effect(const UploadBufferCmd&) {}
void Validator::effect(const DestroyCmd& c) { kinds_[c.resource.id] = Kind::Destroyed; }
void Validator::effect(const BeginRenderPassCmd& c) {
  if (in_pass_) fail("render pass begins inside a render pass");
  if (in_compute_) fail("render pass begins inside a compute pass");
  in_pass_ = true;
  subpasses_ = uint32_t(std::max<size_t>(1, c.desc.subpasses.size()));
  subpass_ = 0;
}
void Validator::effect(const NextSubpassCmd&) {
  if (!in_pass_) fail("next subpass outside a render pass");
  if (++subpass_ >= subpasses_) fail("the render pass has no subpass " + std::to_string(subpass_));
}
void Validator::effect(const DrawCmd&) {
  if (!in_pass_) fail("draw outside a render pass");
}
void Validator::effect(const DrawScissoredCmd& c) {
  if (!in_pass_) fail("draw outside a render pass");
  if (c.x0 > c.x1 || c.y0 > c.y1) fail("draw scissor [" + std::to_string(c.x0) + ", " + std::to_string(c.x1) + ") x [" +
                                       std::to_string(c.y0) + ", " + std::to_string(c.y1) + ") is inverted");
}
void Validator::effect(const EndRenderPassCmd&) {
  if (!in_pass_) fail("end of a render pass that did not begin");
  in_pass_ = false;
}
void Validator::effect(const BeginComputePassCmd&) {
  if (in_pass_) fail("compute pass begins inside a render pass");
  if (in_compute_) fail("compute pass begins inside a compute pass");
  in_compute_ = true;
}
void Validator::effect(const DispatchCmd&) {
  if (!in_compute_) fail("dispatch outside a compute pass");
}
void Validator::effect(const EndComputePassCmd&) {
  if (!in_compute_) fail("end of a compute pass that did not begin");
  in_compute_ = false;
}
void Validator::effect(const CopyTextureCmd&) {
  if (in_pass_) fail("texture copy inside a render pass");
  if (in_compute_) fail("texture copy inside a compute pass");
}
void Validator::effect(const CopyBufferCmd&) {
  if (in_pass_) fail("buffer copy inside a render pass");
  if (in_compute_) fail("buffer copy inside a compute pass");
}
void Validator::effect(const ClearTextureCmd&) {
  if (in_pass_) fail("texture clear inside a render pass");
  if (in_compute_) fail("texture clear inside a compute pass");
}
void Validator::effect(const BarrierCmd& c) {
  if (c.flags >= 32) fail("barrier with unknown flag bits " + std::to_string(c.flags));
}

void Validator::finish() {
  at_ = nullptr;
  if (in_pass_) fail("the stream ends inside a render pass");
  if (in_compute_) fail("the stream ends inside a compute pass");
  if (in_frame_) fail("the stream ends inside frame " + std::to_string(frames_));
  if (frames_ != reader_.frame_count())
    reader_.fail("header", 32, "frame count " + std::to_string(reader_.frame_count()) + " but the stream has " +
                                   std::to_string(frames_) + " frames");
}

namespace {
ShaderModuleLoader g_shader_loader = nullptr;
}
void set_shader_module_loader(ShaderModuleLoader loader) { g_shader_loader = loader; }

void Validator::effect(const ShaderModuleCmd& c) {
  if (c.stage > 2) fail("shader module '" + c.name + "' has stage " + std::to_string(c.stage) + " (0-2)");
  if (!g_shader_loader) fail("shader module '" + c.name + "': this program cannot run SPIR-V");
  // Registered here, before any draw that names it is decoded; a name already known is the same module.
  if (c.stage == 0 && find_vertex_shader(c.name)) return;
  if (c.stage == 1 && find_fragment_shader(c.name)) return;
  if (c.stage == 2 && find_compute_shader(c.name)) return;
  try {
    g_shader_loader(c, const_cast<TraceReader&>(reader_).load_blob(c.spirv.index));
  } catch (const TraceError&) {
    throw;
  } catch (const InputError& e) {
    fail(e.what());
  }
}
void Validator::effect(const PresentCmd& c) {
  if (!in_frame_) fail("present outside a frame");
  if (uint64_t(c.width) * c.height * 4 != reader_.blobs()[c.presented.index].raw_bytes)
    fail("present of " + std::to_string(c.width) + "x" + std::to_string(c.height) + " whose image is not that many RGBA8 texels");
}

// ---- replay ----

namespace {

struct Replayer {
  TraceReader& reader;
  Device& dev;
  const ReplayHooks& hooks;
  const CommandAt* at = nullptr;

  std::vector<uint8_t> blob(const Blob& b) { return reader.load_blob(b.index); }
  void expect_id(ResourceId got, const NewId& want) {
    if (got != want.id)
      reader.fail("commands", at->offset, "the device gave id " + std::to_string(got) + ", the trace says " + std::to_string(want.id));
  }

  void apply(const FrameBeginCmd& c) { if (hooks.frame_begin) hooks.frame_begin(c); }
  void apply(const FrameEndCmd& c) { if (hooks.frame_end) hooks.frame_end(c); }
  void apply(const CreateTextureCmd& c) { expect_id(dev.create_texture(c.desc), c.id); }
  void apply(const CreateBufferCmd& c) {
    if (c.size_bytes > (16ull << 30)) reader.fail("commands", at->offset, "implausible buffer size");
    expect_id(dev.create_buffer(c.name, size_t(c.size_bytes)), c.id);
  }
  void apply(const UploadTextureCmd& c) {
    std::vector<uint8_t> b = blob(c.texels);
    dev.upload_texture(c.texture.id, c.level, c.layer, b.data(), b.size());
  }
  void apply(const UploadImageCmd& c) {
    std::vector<uint8_t> b = blob(c.encoded);
    dev.upload_image(c.texture.id, b.data(), b.size());
  }
  void apply(const GenerateMipsCmd& c) { dev.generate_mips(c.texture.id); }
  void apply(const UploadBufferCmd& c) {
    std::vector<uint8_t> b = blob(c.data);
    dev.upload_buffer(c.buffer.id, size_t(c.offset_bytes), b.data(), b.size());
  }
  void apply(const DestroyCmd& c) { dev.destroy(c.resource.id); }
  void apply(const BeginRenderPassCmd& c) { dev.begin_render_pass(c.desc); }
  void apply(const NextSubpassCmd&) { dev.next_subpass(); }
  void apply(const DrawCmd& c) { dev.draw(c.draw); }
  void apply(const DrawScissoredCmd& c) {
    DrawCommand d = c.draw;
    d.scissor = {c.x0, c.y0, c.x1, c.y1};
    dev.draw(d);
  }
  void apply(const EndRenderPassCmd&) { dev.end_render_pass(); }
  void apply(const BeginComputePassCmd& c) { dev.begin_compute_pass(c.name); }
  void apply(const DispatchCmd& c) { dev.dispatch(c.dispatch); }
  void apply(const EndComputePassCmd&) { dev.end_compute_pass(); }
  void apply(const CopyTextureCmd& c) { dev.copy_texture(c.src.id, c.dst.id); }
  void apply(const CopyBufferCmd& c) {
    dev.copy_buffer(c.src.id, c.dst.id, size_t(c.src_offset_bytes), size_t(c.dst_offset_bytes), size_t(c.size_bytes));
  }
  void apply(const BarrierCmd& c) { dev.barrier(c.flags); }
  void apply(const ClearTextureCmd& c) { dev.clear_texture(c.texture.id, glm::vec4(c.r, c.g, c.b, c.a)); }
  void apply(const ShaderModuleCmd&) {}  // registered by the validator
  void apply(const PresentCmd& c) {
    // The functional result of presenting: the swapchain image's colour into the frame's outputs.
    const Texture& src = dev.texture(c.image.id);
    Texture& hdr = dev.texture(c.hdr.id);
    Texture& disp = dev.texture(c.display.id);
    if (src.width() != c.width || src.height() != c.height || hdr.width() != c.width || hdr.height() != c.height ||
        disp.width() != c.width || disp.height() != c.height || hdr.format() != Format::RGBA32F ||
        disp.format() != Format::RGBA8_SRGB || is_depth_stencil(src.format()))
      reader.fail("commands", at->offset, "present: image, hdr and display disagree in size or format");
    for (uint32_t y = 0; y < c.height; ++y)
      for (uint32_t x = 0; x < c.width; ++x) {
        glm::vec4 v = src.load(0, 0, x, y);
        // A UNORM swapchain holds display-encoded values: its linear colour is their sRGB decode.
        if (!format_info(src.format()).is_srgb)
          v = glm::vec4(srgb_decode(std::clamp(v.r, 0.f, 1.f)), srgb_decode(std::clamp(v.g, 0.f, 1.f)),
                        srgb_decode(std::clamp(v.b, 0.f, 1.f)), v.a);
        hdr.store(0, 0, x, y, 0, v);
        const uint8_t* sp = src.data(src.offset(0, 0, x, y));
        uint8_t* dp = disp.data(disp.offset(0, 0, x, y));
        if (src.format() == Format::RGBA8) {
          std::memcpy(dp, sp, 4);
        } else if (src.format() == Format::BGRA8) {  // the same display bytes, red and blue swapped back
          const uint8_t rgba[4] = {sp[2], sp[1], sp[0], sp[3]};
          std::memcpy(dp, rgba, 4);
        } else {
          disp.store(0, 0, x, y, 0, v);
        }
      }
    if (hooks.present) hooks.present(c, blob(c.presented));
  }
  void apply(const std::monostate&) {}
};

}  // namespace

void replay(TraceReader& reader, Device& dev, const ReplayHooks& hooks) {
  Validator v(reader);
  Replayer r{reader, dev, hooks};
  CommandAt c;
  while (reader.next(c)) {
    v.check(c);
    r.at = &c;
    try {
      std::visit([&](const auto& cmd) { r.apply(cmd); }, c.cmd);
    } catch (const TraceError&) {
      throw;
    } catch (const InputError& e) {
      // The device refused a command that passed the reference checks (e.g. an upload of the wrong size).
      reader.fail("commands", c.offset, "command " + std::to_string(c.index) + " " + op_name(c.op) + ": " + e.what());
    }
  }
  v.finish();
}

TraceSummary validate(TraceReader& reader, bool load_blobs) {
  for (const SectionInfo& s : reader.sections()) reader.verify_section(s.name);
  TraceSummary sum;
  uint64_t pass_draws = 0;
  Validator v(reader);
  CommandAt c;
  while (reader.next(c)) {
    v.check(c);
    ++sum.commands;
    std::visit(
        [&](const auto& cmd) {
          using T = std::decay_t<decltype(cmd)>;
          if constexpr (std::is_same_v<T, BeginRenderPassCmd> || std::is_same_v<T, BeginComputePassCmd>) ++sum.passes;
          if constexpr (std::is_same_v<T, BeginRenderPassCmd>) {
            std::string line = cmd.desc.name + ":";
            for (const AttachmentDesc& a : cmd.desc.attachments)
              line += std::string(" ") + a.name + "(" + to_string(a.load) + "/" + to_string(a.store) +
                      (a.resolve_to != kNoResource ? ", resolve" : "") + ")";
            line += ", " + std::to_string(std::max<size_t>(1, cmd.desc.subpasses.size())) + " subpass(es)";
            sum.pass_lines.push_back(line);
            pass_draws = 0;
          }
          if constexpr (std::is_same_v<T, EndRenderPassCmd>) {
            if (!sum.pass_lines.empty()) sum.pass_lines.back() += ", " + std::to_string(pass_draws) + " draw(s)";
          }
          if constexpr (std::is_same_v<T, BeginComputePassCmd>) {
            sum.pass_lines.push_back(cmd.name + ": compute");
            pass_draws = 0;
          }
          if constexpr (std::is_same_v<T, EndComputePassCmd>) {
            if (!sum.pass_lines.empty()) sum.pass_lines.back() += ", " + std::to_string(pass_draws) + " dispatch(es)";
          }
          if constexpr (std::is_same_v<T, DispatchCmd>) {
            ++pass_draws;  // dispatches of the open compute pass
            ++sum.dispatches;
            sum.uniform_bytes += cmd.dispatch.bindings.uniforms.size();
          }
          if constexpr (std::is_same_v<T, DrawCmd> || std::is_same_v<T, DrawScissoredCmd>) {
            ++sum.draws;
            ++pass_draws;
            sum.uniform_bytes += cmd.draw.bindings.uniforms.size();
          }
          if constexpr (std::is_same_v<T, CreateTextureCmd>) ++sum.textures;
          if constexpr (std::is_same_v<T, ShaderModuleCmd>) {
            ++sum.shader_modules;
            static const char* const kStage[3] = {"vertex", "fragment", "compute"};
            sum.shader_names.push_back(cmd.name + " (" + kStage[cmd.stage] + ", entry " + cmd.entry + ", " +
                                       std::to_string(reader.blobs()[cmd.spirv.index].raw_bytes) + " bytes)");
          }
          if constexpr (std::is_same_v<T, CreateBufferCmd>) ++sum.buffers;
          if constexpr (std::is_same_v<T, UploadTextureCmd>) sum.upload_bytes += reader.blobs()[cmd.texels.index].raw_bytes;
          if constexpr (std::is_same_v<T, UploadImageCmd>) sum.upload_bytes += reader.blobs()[cmd.encoded.index].raw_bytes;
          if constexpr (std::is_same_v<T, UploadBufferCmd>) sum.upload_bytes += reader.blobs()[cmd.data.index].raw_bytes;
        },
        c.cmd);
  }
  v.finish();
  sum.frames = v.frames();
  sum.blob_count = reader.blobs().size();
  for (uint32_t i = 0; i < reader.blobs().size(); ++i) {
    sum.blob_raw_bytes += reader.blobs()[i].raw_bytes;
    sum.blob_stored_bytes += reader.blobs()[i].stored_bytes;
    if (load_blobs) reader.load_blob(i);
  }
  return sum;
}

}  // namespace tessera::trace
