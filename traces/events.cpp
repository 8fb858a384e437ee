#include "traces/events.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <tbb/parallel_for.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "sim/common.h"
#include "sim/crc32c.h"
#include "sim/varint.h"
#include "sim/sampler.h"
#include "sim/vertex_stage.h"
#include "traces/codec.h"

namespace tessera::trace {

namespace {

constexpr uint8_t kMagic[8] = {'T', 'S', 'E', 'V', 'E', 'N', 'T', 0x1A};
// Version 3: meta (JSON text), resources, events (deflate), tiles (deflate), views (deflate: pixel planes
// and stored texels of each pass end), fast inputs (deflate); version 2 had the first three, with the
// tile ops inside the events. Version 5: CRC-32C checksums, and the events and fast inputs stored as they
// are (a fast re-cost reads both whole: inflating them cost more than their bytes, docs/trace-format.md).
constexpr size_t kSections = 6;
constexpr size_t kSectionsV2 = 3;
constexpr size_t header_bytes(size_t sections) { return 8 + 4 + 4 + sections * (8 + 8 + 8 + 4) + 4; }
constexpr size_t kHeaderBytes = header_bytes(kSections);
constexpr size_t kCounterWords = sizeof(Counters) / sizeof(uint64_t);
static_assert(sizeof(Counters) % sizeof(uint64_t) == 0 && kCounterWords <= 64, "Counters is a bitmask-able array of u64");

// Serial events in the main stream; per-index ops inside a Tiles batch.
enum : uint8_t {
  kBeginFrame = 1, kBeginPass, kPrimitives, kDraw, kNextSubpass, kDispatch, kEndPass, kTiles, kEndFrame, kEnd,
};
// kOpBuffers: shader buffer reads (session 7); kOpBufferWrites: shader buffer writes (version 6, session 11).
enum : uint8_t { kOpSink = 1, kOpQuad, kOpTexels, kOpTile, kOpBuffers, kOpBufferWrites };


uint64_t get_varint(In& in) {
  uint64_t v = 0;
  for (int shift = 0; shift < 64; shift += 7) {
    const uint8_t c = in.u8();
    v |= uint64_t(c & 0x7F) << shift;
    if (!(c & 0x80)) return v;
  }
  in.fail("varint longer than 10 bytes");
}
uint32_t get_u32v(In& in, const char* what) {
  const uint64_t v = get_varint(in);
  if (v > 0xFFFFFFFFull) in.fail(std::string(what) + " out of range");
  return uint32_t(v);
}

void counters_words(const Counters& c, uint64_t* w) { std::memcpy(w, &c, sizeof(Counters)); }

// Counters as a bitmask of the words that changed since `prev` and their zigzag deltas.
void put_counters(std::vector<uint8_t>& b, const Counters& c, uint64_t* prev) {
  uint64_t w[kCounterWords];
  counters_words(c, w);
  uint64_t mask = 0;
  for (size_t k = 0; k < kCounterWords; ++k)
    if (w[k] != prev[k]) mask |= 1ull << k;
  varint(b, mask);
  for (size_t k = 0; k < kCounterWords; ++k)
    if (mask >> k & 1) varint(b, zigzag(int64_t(w[k] - prev[k]))), prev[k] = w[k];
}
Counters get_counters(In& in, uint64_t* prev) {
  const uint64_t mask = get_varint(in);
  if (kCounterWords < 64 && (mask >> kCounterWords)) in.fail("counter mask names unknown counters");
  for (size_t k = 0; k < kCounterWords; ++k)
    if (mask >> k & 1) prev[k] += uint64_t(unzigzag(get_varint(in)));
  Counters c;
  std::memcpy(static_cast<void*>(&c), prev, sizeof(Counters));
  return c;
}

// Checksums: zlib's CRC-32 up to version 4, CRC-32C from version 5 (the CPU's instruction: sim/crc32c.h).
uint32_t crc(uint32_t version, const uint8_t* p, size_t n) {
  if (version >= 5) return crc32c(p, n);
  return uint32_t(crc32_z(crc32(0L, Z_NULL, 0), p, z_size_t(n)));  // any size
}
// Whether section k of a file of `version` is deflated (meta and resources never are).
bool deflated(uint32_t version, size_t k) {
  if (k < 2) return false;
  return version < 5 || k == 3 || k == 4;  // version 5: only the tile ops and the views
}

}  // namespace

// ---- recording ----

// One sink index's records between two serial events (filled by the one thread working that index).
struct EventRecorder::Slot final : TexelSink {
  EventRecorder* owner = nullptr;
  uint32_t index = 0;
  bool dirty = false;
  std::vector<uint8_t> bytes;
  uint64_t prev_addr = 0, prev_buffer_addr = 0, prev_write_addr = 0;
  uint64_t prev_counters[kCounterWords] = {};
  void touch() {
    if (dirty) return;
    dirty = true;
    std::lock_guard<std::mutex> lock(owner->dirty_mutex_);
    owner->dirty_.push_back(index);
  }
  void on_texels(const uint64_t* a, uint32_t count, uint32_t texel_bytes) override {
    put_addresses(kOpTexels, a, count, texel_bytes, prev_addr);
  }
  void on_buffer_reads(const uint64_t* a, uint32_t count, uint32_t read_bytes) override {
    put_addresses(kOpBuffers, a, count, read_bytes, prev_buffer_addr);
  }
  void on_buffer_writes(const uint64_t* a, uint32_t count, uint32_t write_bytes) override {
    put_addresses(kOpBufferWrites, a, count, write_bytes, prev_write_addr);
  }
  // op, count, bytes per access, then each address as a zigzag delta from the previous one of its kind.
  void put_addresses(uint8_t op, const uint64_t* a, uint32_t count, uint32_t access_bytes, uint64_t& prev) {
    touch();
    bytes.push_back(op);
    varint(bytes, count);
    varint(bytes, access_bytes);
    for (uint32_t k = 0; k < count; ++k) {
      varint(bytes, zigzag(int64_t(a[k] - prev)));
      prev = a[k];
    }
  }
  void on_quad(const QuadEvent& q, const Counters& c) override {
    touch();
    bytes.push_back(kOpQuad);
    varint(bytes, q.x_px);
    varint(bytes, q.y_px);
    uint32_t u[2];
    std::memcpy(&u[0], &q.nearest, 4);
    std::memcpy(&u[1], &q.farthest, 4);
    const bool depth = u[0] != 0 || u[1] != 0;  // bit patterns: exact
    varint(bytes, uint64_t(q.covered & 0xF) | uint64_t(q.live & 0xF) << 4 | uint64_t(depth) << 8 | uint64_t(q.flags) << 9);
    if (depth) {
      for (uint32_t v : u)
        for (int i = 0; i < 4; ++i) bytes.push_back(uint8_t(v >> (8 * i)));
    }
    put_counters(bytes, c, prev_counters);
  }
};

struct EventRecorder::Stream {
  z_stream z{};
  bool deflating = true;         // false: the bytes are stored as they are
  std::vector<uint8_t> out;      // compressed so far
  std::vector<uint8_t> pending;  // raw, not yet given to deflate
  explicit Stream(bool deflate = true) : deflating(deflate) {
    if (deflating && deflateInit(&z, 6) != Z_OK) throw InternalError("deflateInit failed");
  }
  ~Stream() {
    if (deflating) deflateEnd(&z);
  }
  void push(bool finish) {
    if (!deflating) return;
    z.next_in = pending.data();
    z.avail_in = uInt(pending.size());
    int rc;
    do {
      uint8_t buf[1 << 16];
      z.next_out = buf;
      z.avail_out = sizeof buf;
      rc = deflate(&z, finish ? Z_FINISH : Z_NO_FLUSH);
      TESSERA_CHECK(rc != Z_STREAM_ERROR, "deflate of model events");
      out.insert(out.end(), buf, buf + (sizeof buf - z.avail_out));
    } while (z.avail_out == 0 || (finish && rc != Z_STREAM_END));
    pending.clear();
  }
  void append(const uint8_t* p, size_t n) {
    if (!deflating) {
      out.insert(out.end(), p, p + n);
      return;
    }
    pending.insert(pending.end(), p, p + n);
    if (pending.size() >= (4u << 20)) push(false);
  }
};

EventRecorder::EventRecorder(const Device& dev)
    : dev_(dev), stream_(std::make_unique<Stream>(deflated(kEventsFormatVersion, 2))), tiles_(std::make_unique<Stream>()), views_(std::make_unique<Stream>()), slots_(kTexelSinkSlots) {}
EventRecorder::~EventRecorder() = default;

void EventRecorder::serial(const std::vector<uint8_t>& b) {
  stream_->append(b.data(), b.size());
  raw_total_ += b.size();
}

void EventRecorder::flush_tiles() {
  if (dirty_.empty()) return;
  std::sort(dirty_.begin(), dirty_.end());  // index order: the file does not depend on the threads
  // The batch's directory in the events (index count, offset in the inflated tile ops, then index and length of each
  // index's ops); the ops themselves in the tiles section, so a fast re-cost can step over them.
  std::vector<uint8_t> b;
  b.push_back(kTiles);
  varint(b, dirty_.size());
  varint(b, tiles_raw_);
  for (uint32_t i : dirty_) {
    Slot& s = *slots_[i];
    varint(b, i);
    varint(b, s.bytes.size());
    tiles_->append(s.bytes.data(), s.bytes.size());
    tiles_raw_ += s.bytes.size();
    s.bytes.clear();
    s.dirty = false;
    s.prev_addr = 0;
    s.prev_buffer_addr = 0;
    s.prev_write_addr = 0;
    std::fill(std::begin(s.prev_counters), std::end(s.prev_counters), 0);
  }
  serial(b);
  dirty_.clear();
}

void EventRecorder::note_texture(ResourceId id) {
  if (id == kNoResource || !dev_.is_texture(id)) return;
  if (known_.size() <= id) known_.resize(size_t(id) + 1, 0);
  if (known_[id]) return;
  known_[id] = 1;
  Res r;
  r.texture = true;
  r.desc = dev_.texture(id).desc();
  r.address = dev_.texture(id).base_address();
  resources_.push_back({id, r});
}

void EventRecorder::note_buffer(ResourceId id) {
  if (id == kNoResource || id >= dev_.resource_count() || dev_.is_texture(id)) return;
  if (known_.size() <= id) known_.resize(size_t(id) + 1, 0);
  if (known_[id]) return;
  known_[id] = 1;
  Res r;
  // Device::buffer has no const overload; the size is only read.
  r.buffer_bytes = const_cast<Device&>(dev_).buffer(id).bytes.size();
  r.address = const_cast<Device&>(dev_).buffer(id).base_address;
  resources_.push_back({id, r});
}

void EventRecorder::note_bindings(const Bindings& b) {
  for (ResourceId id : b.buffers) note_buffer(id);
  note_buffer(b.view);
}

void EventRecorder::begin_frame(int frame) {
  flush_tiles();
  spans_.push_back({raw_total_, 0, 0});
  std::vector<uint8_t> b{kBeginFrame};
  varint(b, uint64_t(frame));
  serial(b);
}

void EventRecorder::end_frame(int frame, const nlohmann::json& functional) {
  flush_tiles();
  if (!spans_.empty()) spans_.back()[1] = raw_total_;
  std::vector<uint8_t> b{kEndFrame};
  varint(b, uint64_t(frame));
  Out o{b};
  o.str(functional.dump());
  serial(b);
  if (!spans_.empty()) spans_.back()[2] = raw_total_;
}

void EventRecorder::begin_pass(const RenderPassDesc& d) {
  flush_tiles();
  for (const AttachmentDesc& a : d.attachments) note_texture(a.texture), note_texture(a.resolve_to);
  std::vector<uint8_t> b{kBeginPass};
  Out o{b};
  put(o, d);
  serial(b);
}

void EventRecorder::on_primitives(const uint32_t* draw, const uint32_t* primitive, const int16_t* bounds, size_t count) {
  flush_tiles();
  std::vector<uint8_t> b{kPrimitives};
  b.reserve(count * 7 + 16);
  varint(b, count);
  // Version 4: the primitive's index within its draw after its draw index (a delta from the previous
  // primitive's: consecutive within a draw, so mostly one byte). A source without them records 0s.
  int64_t prev_draw = 0, prev_primitive = 0, prev[4] = {0, 0, 0, 0};
  for (size_t k = 0; k < count; ++k) {
    varint(b, zigzag(int64_t(draw[k]) - prev_draw));
    prev_draw = draw[k];
    const int64_t prim = primitive ? int64_t(primitive[k]) : 0;
    varint(b, zigzag(prim - prev_primitive));
    prev_primitive = prim;
    for (int j = 0; j < 4; ++j) {
      varint(b, zigzag(int64_t(bounds[4 * k + size_t(j)]) - prev[j]));
      prev[j] = bounds[4 * k + size_t(j)];
    }
  }
  serial(b);
}

TexelSink* EventRecorder::texel_sink(uint32_t tile_index) {
  if (tile_index >= slots_.size()) return nullptr;
  auto& s = slots_[tile_index];  // one thread per index at a time; the vector never grows
  if (!s) {
    s = std::make_unique<Slot>();
    s->owner = this;
    s->index = tile_index;
    s->wants_buffer_reads = s->wants_buffer_writes = buffer_reads_;
  }
  s->touch();
  s->bytes.push_back(kOpSink);
  return s.get();
}

void EventRecorder::on_tile(uint32_t tile_index, const ScreenTile& t, uint32_t primitives, const Counters& c) {
  if (tile_index >= slots_.size()) return;
  auto& s = slots_[tile_index];
  if (!s) {
    s = std::make_unique<Slot>();
    s->owner = this;
    s->index = tile_index;
    s->wants_buffer_reads = s->wants_buffer_writes = buffer_reads_;
  }
  s->touch();
  auto& b = s->bytes;
  b.push_back(kOpTile);
  varint(b, t.x0), varint(b, t.y0), varint(b, t.x1), varint(b, t.y1);
  varint(b, primitives);
  put_counters(b, c, s->prev_counters);
}

void EventRecorder::on_draw(const DrawCommand& cmd) {
  flush_tiles();
  for (const VertexAttribute& a : cmd.attributes) note_buffer(a.buffer);
  note_buffer(cmd.index_buffer);
  note_bindings(cmd.bindings);
  std::vector<uint8_t> b{kDraw};
  Out o{b};
  put(o, cmd);
  // The indices the draw reads: the models run their own post-transform vertex cache on them
  // (geometry.vertex_cache_entries), so a re-cost needs the stream, not only the buffer's size.
  // Delta-coded varints: meshes' index streams are mostly small steps.
  std::vector<uint8_t> idx_bytes;
  uint64_t n = 0;
  if (cmd.index_buffer != kNoResource && cmd.index_buffer < dev_.resource_count() && !dev_.is_texture(cmd.index_buffer)) {
    const std::vector<uint8_t>& bytes = const_cast<Device&>(dev_).buffer(cmd.index_buffer).bytes;
    const uint64_t first = cmd.first_index, count = cmd.count;
    if ((first + count) * 4 <= bytes.size()) {
      n = count;
      int64_t prev = 0;
      for (uint64_t i = 0; i < count; ++i) {
        uint32_t v;
        std::memcpy(&v, bytes.data() + (first + i) * 4, 4);
        varint(idx_bytes, zigzag(int64_t(v) - prev));
        prev = int64_t(v);
      }
    }
  }
  varint(b, n);
  b.insert(b.end(), idx_bytes.begin(), idx_bytes.end());
  serial(b);
}

void EventRecorder::on_next_subpass() {
  flush_tiles();
  serial({kNextSubpass});
}

void EventRecorder::on_dispatch(const DispatchCommand& cmd) {
  flush_tiles();
  note_bindings(cmd.bindings);
  for (ResourceId id : cmd.rw_buffers) note_buffer(id);
  std::vector<uint8_t> b{kDispatch};
  Out o{b};
  put(o, cmd);
  serial(b);
}

void EventRecorder::end_pass(const PassRecord& r) {
  flush_tiles();
  std::vector<uint8_t> b{kEndPass};
  Out o{b};
  o.str(r.name);
  o.u8(uint8_t(r.kind));
  RenderPassDesc atts;
  atts.attachments = r.attachments;
  put(o, atts);
  varint(b, r.attachment_info.size());
  for (const auto& ai : r.attachment_info) {
    o.u8(uint8_t(ai.format));
    varint(b, ai.samples);
    o.str(ai.resolve_name);
  }
  varint(b, r.draws);
  varint(b, r.dispatches);
  varint(b, r.storage_textures.size());
  for (ResourceId id : r.storage_textures) varint(b, id);
  uint64_t zero[kCounterWords] = {};
  put_counters(b, r.counters, zero);
  uint64_t host;
  std::memcpy(&host, &r.host_ms, 8);
  o.u64(host);
  // The pixel planes and stored views in the views section (a fast re-cost from fast inputs reads
  // neither); here their offset and length in it.
  std::vector<uint8_t> vb;
  Out ov{vb};
  ov.u8(r.pixels ? 1 : 0);
  if (r.pixels) {
    varint(vb, r.pixels->width);
    varint(vb, r.pixels->height);
    for (const PixelCounts::Plane* p : {&r.pixels->rasterized, &r.pixels->depth_passed, &r.pixels->shaded}) {
      varint(vb, p->size());
      for (uint32_t v : *p) varint(vb, v);
    }
  }
  // The views the pass stored, as the models read them at this point (compression, TE signatures).
  struct View {
    ResourceId id;
    uint32_t level, layer;
  };
  std::vector<View> views;
  for (const AttachmentDesc& a : r.attachments) {
    if (a.texture != kNoResource && dev_.is_texture(a.texture)) views.push_back({a.texture, a.level, a.layer});
    if (a.resolve_to != kNoResource && dev_.is_texture(a.resolve_to)) views.push_back({a.resolve_to, 0, 0});
  }
  varint(vb, views.size());
  for (const View& v : views) {
    const Texture& t = dev_.texture(v.id);
    const size_t off = t.offset(v.level, v.layer, 0, 0);
    const size_t n = size_t(t.width(v.level)) * t.height(v.level) * t.samples() * t.texel_bytes();
    varint(vb, v.id), varint(vb, v.level), varint(vb, v.layer), varint(vb, n);
    ov.raw(t.data(off), n);
  }
  varint(b, views_raw_);
  varint(b, vb.size());
  views_->append(vb.data(), vb.size());
  views_raw_ += vb.size();
  serial(b);
}

void EventRecorder::write(const std::string& path, const nlohmann::json& meta) {
  flush_tiles();
  serial({kEnd});
  stream_->push(true);
  tiles_->push(true);
  views_->push(true);
  // Fast inputs: varint count, then per item varint pass, key (varint length, text), blob (the same).
  std::vector<uint8_t> fast_raw;
  varint(fast_raw, fast_.items().size());
  for (const auto& [k, blob] : fast_.items()) {
    varint(fast_raw, k.first);
    varint(fast_raw, k.second.size());
    fast_raw.insert(fast_raw.end(), k.second.begin(), k.second.end());
    varint(fast_raw, blob.size());
    fast_raw.insert(fast_raw.end(), blob.begin(), blob.end());
  }
  const bool fast_deflated = deflated(kEventsFormatVersion, 5);
  Stream fast_z(fast_deflated);
  if (fast_deflated) fast_z.append(fast_raw.data(), fast_raw.size()), fast_z.push(true);
  const std::vector<uint8_t>& fast_out = fast_deflated ? fast_z.out : fast_raw;
  nlohmann::json m = meta;
  m["frame_spans"] = spans_;
  m["buffer_reads"] = buffer_reads_;
  const std::string meta_text = m.dump();
  std::vector<uint8_t> res;
  {
    Out o{res};
    o.u32(uint32_t(resources_.size()));
    std::sort(resources_.begin(), resources_.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [id, r] : resources_) {
      o.u32(id);
      o.u8(r.texture);
      if (r.texture) put(o, r.desc);
      else o.u64(r.buffer_bytes);
      o.u64(r.address);
    }
  }
  struct Sec {
    const uint8_t* p;
    uint64_t n, raw;
  } secs[kSections] = {{reinterpret_cast<const uint8_t*>(meta_text.data()), meta_text.size(), meta_text.size()},
                       {res.data(), res.size(), res.size()},
                       {stream_->out.data(), stream_->out.size(), raw_total_},
                       {tiles_->out.data(), tiles_->out.size(), tiles_raw_},
                       {views_->out.data(), views_->out.size(), views_raw_},
                       {fast_out.data(), fast_out.size(), fast_raw.size()}};
  std::vector<uint8_t> head;
  Out o{head};
  o.raw(kMagic, 8);
  o.u32(kEventsFormatVersion);
  o.u32(uint32_t(kSections));
  uint64_t offset = kHeaderBytes;
  for (const Sec& s : secs) {
    o.u64(offset);
    o.u64(s.n);
    o.u64(s.raw);
    o.u32(crc(kEventsFormatVersion, s.p, s.n));
    offset += s.n;
  }
  o.u32(crc(kEventsFormatVersion, head.data(), head.size()));
  TESSERA_CHECK(head.size() == kHeaderBytes, "tsev header size");
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw InputError("--record-events: cannot write '" + path + "'");
    f.write(reinterpret_cast<const char*>(head.data()), std::streamsize(head.size()));
    for (const Sec& s : secs) f.write(reinterpret_cast<const char*>(s.p), std::streamsize(s.n));
    if (!f) {
      f.close();
      std::filesystem::remove(tmp);
      throw InputError("--record-events: cannot write '" + path + "'");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw InputError("--record-events: cannot rename to '" + path + "'");
  }
}

// ---- reading ----

void EventReader::fail(const std::string& what) const { throw InputError(path_ + ": " + what); }

EventReader::EventReader(const std::string& path) : path_(path), fast_(FastInputs::Mode::Replay, path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail("cannot open model event file");
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    fail("cannot read model event file");
  }
  const size_t size = size_t(st.st_size);
  if (size > 0) {
    // Every page mapped at once (MAP_POPULATE, which reads the file in if it is not cached): the
    // checksums walk the whole file anyway, and one populate cost less than a fault per 16 pages (the
    // gtao job's 19 MB file: 40 against 45 ms, interleaved perf stat, load 7-8).
    int flags = MAP_PRIVATE;
#ifdef MAP_POPULATE
    flags |= MAP_POPULATE;
#endif
    void* p = ::mmap(nullptr, size, PROT_READ, flags, fd, 0);
    if (p == MAP_FAILED) {
      ::close(fd);
      fail("cannot read model event file");
    }
    map_.p = static_cast<const uint8_t*>(p), map_.n = size;
  }
  ::close(fd);
  const std::span<const uint8_t> file(map_.p, map_.n);
  file_bytes_ = file.size();
  if (file.size() < 8 || std::memcmp(file.data(), kMagic, 8) != 0) fail("not a Tessera model event file (.tsev): bad magic");
  if (file.size() < 12) fail("truncated: " + std::to_string(file.size()) + " bytes, shorter than the header");
  uint32_t version;
  std::memcpy(&version, file.data() + 8, 4);
  if (version < 2 || version > kEventsFormatVersion)
    fail("format version " + std::to_string(version) + ", this build reads versions 2 to " + std::to_string(kEventsFormatVersion));
  version_ = version;
  const size_t nsec = version == 2 ? kSectionsV2 : kSections;
  const size_t head_n = header_bytes(nsec);
  if (file.size() < head_n) fail("truncated: " + std::to_string(file.size()) + " bytes, shorter than the header");
  In h{file.data(), file.data() + head_n, file.data(), 0,
       [this](uint64_t off, const std::string& w) { fail("header offset " + std::to_string(off) + ": " + w); }};
  h.p += 12;
  if (h.u32() != nsec) fail("bad section count");
  struct Sec {
    uint64_t off, n, raw;
    uint32_t crc;
  } secs[kSections];
  for (size_t k = 0; k < nsec; ++k) secs[k].off = h.u64(), secs[k].n = h.u64(), secs[k].raw = h.u64(), secs[k].crc = h.u32();
  const uint32_t head_crc = h.u32();
  if (head_crc != crc(version, file.data(), head_n - 4)) fail("header checksum mismatch (damaged file)");
  const char* names[kSections] = {"meta", "resources", "events", "tiles", "views", "fast inputs"};
  uint64_t expect = head_n;
  for (size_t k = 0; k < nsec; ++k) {
    const Sec& s = secs[k];
    if (s.off != expect || s.n > file.size() || s.off > file.size() - s.n)
      fail(std::string("truncated or damaged: section ") + names[k] + " out of the file's " + std::to_string(file.size()) + " bytes");
    if (crc(version, file.data() + s.off, s.n) != s.crc) fail(std::string("section ") + names[k] + " checksum mismatch (damaged file)");
    expect = s.off + s.n;
  }
  if (expect != file.size()) fail("trailing bytes after the last section (" + std::to_string(file.size() - expect) + ")");
  try {
    meta_ = nlohmann::json::parse(file.data() + secs[0].off, file.data() + secs[0].off + secs[0].n);
  } catch (const nlohmann::json::exception&) {
    fail("meta section is not JSON");
  }
  if (meta_.is_object() && meta_.contains("buffer_reads")) {
    if (!meta_["buffer_reads"].is_boolean()) fail("meta: buffer_reads is not true or false");
    buffer_reads_recorded_ = meta_["buffer_reads"].get<bool>();
  }
  resources_ = file.subspan(size_t(secs[1].off), size_t(secs[1].n));
  auto inflate_into = [&](const Sec& s, uint8_t* out, size_t n, const char* name) {
    uLongf out_n = uLongf(n);
    const int rc = uncompress(out, &out_n, file.data() + s.off, uLong(s.n));
    if (rc != Z_OK || out_n != n) fail(std::string(name) + " section does not inflate to its recorded size (damaged file)");
  };
  for (size_t k = 2; k < nsec; ++k) {
    if (secs[k].raw > (uint64_t(1) << 40)) fail(std::string(names[k]) + " section claims an impossible size");
    if (!deflated(version, k) && secs[k].raw != secs[k].n) fail(std::string(names[k]) + " section's raw size is not its stored size (damaged file)");
  }
  // A section stored as it is is read in place, from the mapping.
  auto section = [&](size_t k, std::vector<uint8_t, BigAllocatorNoInit<uint8_t>>& owned) -> std::span<const uint8_t> {
    if (!deflated(version, k)) return file.subspan(size_t(secs[k].off), size_t(secs[k].n));
    owned.resize(size_t(secs[k].raw));  // uninitialised: inflate writes every byte
    inflate_into(secs[k], owned.data(), owned.size(), names[k]);
    return {owned.data(), owned.size()};
  };
  events_ = section(2, events_owned_);
  if (version == 2) return;
  // The tile ops stay deflated until a pass needs them (a fast re-cost from fast inputs never does).
  tiles_z_ = {file.data() + secs[3].off, size_t(secs[3].n)};
  tiles_raw_n_ = secs[3].raw;
  views_z_ = {file.data() + secs[4].off, size_t(secs[4].n)};
  views_raw_n_ = secs[4].raw;
  const std::span<const uint8_t> fast_raw = section(5, fast_owned_);
  In in{fast_raw.data(), fast_raw.data() + fast_raw.size(), fast_raw.data(), 0, on_error("fast inputs")};
  const uint64_t n = get_varint(in);
  if (n > fast_raw.size()) in.fail("item count larger than the section");
  for (uint64_t k = 0; k < n; ++k) {
    const uint64_t pass = get_varint(in);
    const uint64_t kn = get_varint(in);
    in.need(size_t(std::min<uint64_t>(kn, uint64_t(1) << 40)));
    std::string key(reinterpret_cast<const char*>(in.p), size_t(kn));
    in.p += kn;
    const uint64_t bn = get_varint(in);
    in.need(size_t(std::min<uint64_t>(bn, uint64_t(1) << 40)));
    fast_.add_loaded(pass, std::move(key), {in.p, size_t(bn)});  // in place: the section outlives fast_
    in.p += bn;
  }
  if (in.p != in.end) in.fail("bytes after the last item");
}

EventReader::Mapping::~Mapping() {
  if (p) ::munmap(const_cast<uint8_t*>(p), n);
}

const uint8_t* EventReader::view_data(uint64_t offset, uint64_t n) const {
  if (!views_ready_ && views_raw_n_ == 0) views_ready_ = true;
  if (!views_ready_) {
    views_.resize(size_t(views_raw_n_));
    uLongf out_n = uLongf(views_.size());
    const int rc = uncompress(views_.data(), &out_n, views_z_.data(), uLong(views_z_.size()));
    if (rc != Z_OK || out_n != views_.size()) fail("views section does not inflate to its recorded size (damaged file)");
    views_ready_ = true;
  }
  if (offset > views_.size() || n > views_.size() - offset) fail("a pass end's views outside the views section");
  return views_.data() + offset;
}

const uint8_t* EventReader::tile_data(uint64_t offset, uint64_t n) const {
  if (!tiles_ready_ && tiles_raw_n_ == 0) tiles_ready_ = true;  // nothing to inflate
  if (!tiles_ready_) {
    tiles_.resize(size_t(tiles_raw_n_));
    uLongf out_n = uLongf(tiles_.size());
    const int rc = uncompress(tiles_.data(), &out_n, tiles_z_.data(), uLong(tiles_z_.size()));
    if (rc != Z_OK || out_n != tiles_.size()) fail("tiles section does not inflate to its recorded size (damaged file)");
    tiles_ready_ = true;
  }
  if (offset > tiles_.size() || n > tiles_.size() - offset) fail("a tile batch outside the tiles section");
  return tiles_.data() + offset;
}

std::function<void(uint64_t, const std::string&)> EventReader::on_error(const char* sec) const {
  return [this, sec](uint64_t off, const std::string& w) { fail(std::string(sec) + " offset " + std::to_string(off) + ": " + w); };
}

void EventReader::replay(Device& dev, PipelineObserver& obs, const Hooks& hooks, const FastInputs* fast) const {
  create_resources(dev);
  replay_span(dev, obs, hooks, 0, events_.size(), fast);
}

std::vector<std::array<uint64_t, 3>> EventReader::frame_spans() const {
  std::vector<std::array<uint64_t, 3>> out;
  try {
    out = meta_.at("frame_spans").get<std::vector<std::array<uint64_t, 3>>>();
  } catch (const nlohmann::json::exception&) {
    fail("meta: frame_spans missing or mistyped");
  }
  uint64_t prev = 0;
  for (const auto& s : out) {
    if (!(s[0] >= prev && s[0] < s[1] && s[1] < s[2] && s[2] <= events_.size())) fail("meta: frame_spans out of order or range");
    if (events_[s[0]] != kBeginFrame || events_[s[1]] != kEndFrame) fail("meta: a frame span does not start at its frame's records");
    prev = s[2];
  }
  return out;
}

nlohmann::json EventReader::frame_stats(const std::array<uint64_t, 3>& span) const {
  In in{events_.data() + span[1], events_.data() + span[2], events_.data(), 0, on_error("events")};
  in.p = events_.data() + span[1];
  in.start = events_.data();
  if (in.u8() != kEndFrame) in.fail("not a frame end");
  get_u32v(in, "frame");
  try {
    return nlohmann::json::parse(in.str());
  } catch (const nlohmann::json::exception&) {
    in.fail("frame stats are not JSON");
  }
}

void EventReader::create_resources(Device& dev) const {
  // Resources at their recorded ids; ids the models never read get an empty placeholder buffer.
  {
    In in{resources_.data(), resources_.data() + resources_.size(), resources_.data(), 0, on_error("resources")};
    const uint32_t n = in.u32();
    if (dev.resource_count() != 0) throw InternalError("recost needs a fresh device");
    for (uint32_t k = 0; k < n; ++k) {
      const uint32_t id = in.u32();
      if (id == kNoResource || id < dev.resource_count() || id > (1u << 24)) in.fail("resource id out of order or range");
      while (dev.resource_count() < id) dev.create_buffer("", 0);
      // At the run's virtual addresses: the models match texel addresses against surfaces' ranges
      // (compressed render targets read later), and placeholders shift the allocator otherwise.
      if (in.flag()) {
        TextureDesc d;
        get(in, d);
        const ResourceId t = dev.create_texture(d);
        dev.texture(t).set_base_address(in.u64());
      } else {
        const uint64_t bytes = in.u64();
        if (bytes > (uint64_t(1) << 34)) in.fail("buffer size out of range");
        const ResourceId b = dev.create_buffer("recorded", size_t(bytes));
        dev.buffer(b).base_address = in.u64();
      }
    }
  }
}

void EventReader::replay_span(Device& dev, PipelineObserver& obs, const Hooks& hooks, uint64_t from, uint64_t to,
                              const FastInputs* fast) const {
  if (from > to || to > events_.size()) throw InternalError("event span out of range");
  // Pass ordinals count BeginPass records from the start, as the recording models counted begin_pass.
  if (fast && from != 0) throw InternalError("fast inputs need a replay from the first event");
  uint64_t passes = 0;
  bool skip_tiles = false;  // this pass is costed from fast inputs: its tile ops are stepped over
  In in{events_.data() + from, events_.data() + to, events_.data(), 0, on_error("events")};
  const bool whole = from == 0 && to == events_.size();
  bool ended = false;
  // A Primitives record's arrays, kept from record to record and not zero-filled first (each fresh
  // zero-filled array faulted its pages in again).
  std::vector<uint32_t, BigAllocatorNoInit<uint32_t>> draw, primitive;
  std::vector<int16_t, BigAllocatorNoInit<int16_t>> bounds;
  while (whole ? !ended : in.p < in.end) {
    const uint8_t op = in.u8();
    switch (op) {
      case kBeginFrame: {
        // The frame number is read whether or not a hook wants it (fuzzing found the stream misread
        // without a begin_frame hook).
        const int frame = int(get_u32v(in, "frame"));
        if (hooks.begin_frame) hooks.begin_frame(frame);
        break;
      }
      case kEndFrame: {
        const int frame = int(get_u32v(in, "frame"));
        nlohmann::json j;
        try {
          j = nlohmann::json::parse(in.str());
        } catch (const nlohmann::json::exception&) {
          in.fail("frame stats are not JSON");
        }
        if (hooks.end_frame) hooks.end_frame(frame, j);
        break;
      }
      case kBeginPass: {
        RenderPassDesc d;
        get(in, d);
        const uint64_t ordinal = passes++;
        obs.begin_pass(d);
        skip_tiles = fast && version_ >= 3 && !fast->streams_needed(ordinal);
        ++passes_replayed_;
        passes_fast_ += skip_tiles;
        break;
      }
      case kPrimitives: {
        const uint64_t n = get_varint(in);
        if (n > uint64_t(in.end - in.p)) in.fail("primitive count larger than the stream");
        const bool indexed = version_ >= 4;  // each primitive's index within its draw
        draw.resize(n), primitive.resize(indexed ? n : 0), bounds.resize(4 * n);  // every element written below
        int64_t pd = 0, pp = 0, pb[4] = {0, 0, 0, 0};
        for (size_t k = 0; k < n; ++k) {
          pd += unzigzag(get_varint(in));
          draw[k] = uint32_t(pd);
          if (indexed) {
            pp += unzigzag(get_varint(in));
            if (pp < 0 || pp > int64_t(UINT32_MAX)) in.fail("primitive index out of range");
            primitive[k] = uint32_t(pp);
          }
          for (int j = 0; j < 4; ++j) pb[j] += unzigzag(get_varint(in)), bounds[4 * k + size_t(j)] = int16_t(pb[j]);
        }
        obs.on_primitives(draw.data(), indexed ? primitive.data() : nullptr, bounds.data(), n);
        break;
      }
      case kDraw: {
        DrawCommand c;
        get(in, c);
        const uint64_t n = get_varint(in);
        if (n != 0) {
          if (c.index_buffer == kNoResource || c.index_buffer >= dev.resource_count() || dev.is_texture(c.index_buffer))
            in.fail("a draw's indices name no recorded buffer");
          std::vector<uint8_t>& bytes = dev.buffer(c.index_buffer).bytes;
          if (n != c.count || (uint64_t(c.first_index) + n) * 4 > bytes.size()) in.fail("a draw's indices overrun its index buffer");
          int64_t prev = 0;
          for (uint64_t i = 0; i < n; ++i) {
            prev += unzigzag(get_varint(in));
            if (prev < 0 || prev > int64_t(UINT32_MAX)) in.fail("index out of range");
            const uint32_t v = uint32_t(prev);
            std::memcpy(bytes.data() + (uint64_t(c.first_index) + i) * 4, &v, 4);
          }
        }
        obs.on_draw(c);
        break;
      }
      case kNextSubpass:
        obs.on_next_subpass();
        break;
      case kDispatch: {
        DispatchCommand c;
        get(in, c);
        obs.on_dispatch(c);
        break;
      }
      case kTiles: {
        const uint64_t n = get_varint(in);
        if (n > kTexelSinkSlots) in.fail("too many sink indices in a batch");
        struct Part {
          uint32_t index;
          const uint8_t* p;
          size_t n;
          uint64_t base;
        };
        std::vector<Part> parts(n);
        if (version_ == 2) {  // the ops inline, after each index and length
          for (Part& part : parts) {
            part.index = get_u32v(in, "sink index");
            if (part.index >= kTexelSinkSlots) in.fail("sink index out of range");
            const uint64_t len = get_varint(in);
            in.need(size_t(std::min<uint64_t>(len, uint64_t(1) << 40)));
            part.base = in.offset();
            part.p = in.p;
            part.n = size_t(len);
            in.p += len;
          }
        } else {  // a directory: the ops are at `offset` in the tiles section, one index after another
          uint64_t at = get_varint(in);
          const uint64_t first = at;
          for (Part& part : parts) {
            part.index = get_u32v(in, "sink index");
            if (part.index >= kTexelSinkSlots) in.fail("sink index out of range");
            const uint64_t len = get_varint(in);
            if (at > tiles_raw_n_ || len > tiles_raw_n_ - at) in.fail("tile ops outside the tiles section");
            part.base = at;
            part.n = size_t(len);
            at += len;
          }
          if (skip_tiles) break;
          const uint8_t* base = tile_data(first, at - first);
          for (Part& part : parts) part.p = base + (part.base - first);
        }
        // Each index as the pipeline's one thread fed it; indices in parallel (the models are
        // independent of the order across indices).
        tbb::parallel_for(size_t(0), parts.size(), [&](size_t k) {
          const Part& part = parts[k];
          In t{part.p, part.p + part.n, part.p, part.base, on_error(version_ == 2 ? "events" : "tiles")};
          TexelSink* sink = nullptr;
          uint64_t prev_addr = 0, prev_buffer_addr = 0, prev_write_addr = 0, prev[kCounterWords] = {};
          std::vector<uint64_t> addr;
          while (t.p < t.end) {
            const uint8_t o = t.u8();
            if (o == kOpSink) {
              sink = obs.texel_sink(part.index);
              // A model that costs buffer reads per access cannot be fed by a file without them.
              if (sink && sink->wants_buffer_reads && !buffer_reads_recorded())
                t.fail("recorded without shader buffer reads (meta buffer_reads false), which this pass's model needs");
            } else if (o == kOpQuad) {
              QuadEvent q;
              q.x_px = get_u32v(t, "quad x");
              q.y_px = get_u32v(t, "quad y");
              const uint64_t bits = get_varint(t);
              q.covered = uint32_t(bits & 0xF);
              q.live = uint32_t(bits >> 4 & 0xF);
              q.flags = uint32_t(bits >> 9);
              if (bits >> 8 & 1) {
                q.nearest = t.f32();
                q.farthest = t.f32();
              }
              const Counters c = get_counters(t, prev);
              if (sink) sink->on_quad(q, c);
            } else if (o == kOpTexels) {
              const uint32_t count = get_u32v(t, "texel count");
              const uint32_t bytes = get_u32v(t, "texel bytes");
              if (count > size_t(t.end - t.p)) t.fail("texel count larger than the stream");
              addr.resize(count);
              for (uint32_t i = 0; i < count; ++i) prev_addr += uint64_t(unzigzag(get_varint(t))), addr[i] = prev_addr;
              if (sink) sink->on_texels(addr.data(), count, bytes);
            } else if (o == kOpBuffers) {
              const uint32_t count = get_u32v(t, "buffer read count");
              const uint32_t bytes = get_u32v(t, "buffer read bytes");
              if (count > size_t(t.end - t.p)) t.fail("buffer read count larger than the stream");
              if (bytes == 0) t.fail("buffer read of 0 bytes");
              addr.resize(count);
              for (uint32_t i = 0; i < count; ++i)
                prev_buffer_addr += uint64_t(unzigzag(get_varint(t))), addr[i] = prev_buffer_addr;
              if (sink && sink->wants_buffer_reads) sink->on_buffer_reads(addr.data(), count, bytes);
            } else if (o == kOpBufferWrites && version_ >= 6) {
              const uint32_t count = get_u32v(t, "buffer write count");
              const uint32_t bytes = get_u32v(t, "buffer write bytes");
              if (count > size_t(t.end - t.p)) t.fail("buffer write count larger than the stream");
              if (bytes == 0) t.fail("buffer write of 0 bytes");
              addr.resize(count);
              for (uint32_t i = 0; i < count; ++i)
                prev_write_addr += uint64_t(unzigzag(get_varint(t))), addr[i] = prev_write_addr;
              if (sink && sink->wants_buffer_writes) sink->on_buffer_writes(addr.data(), count, bytes);
            } else if (o == kOpTile) {
              ScreenTile st;
              st.x0 = get_u32v(t, "tile"), st.y0 = get_u32v(t, "tile"), st.x1 = get_u32v(t, "tile"), st.y1 = get_u32v(t, "tile");
              const uint32_t prims = get_u32v(t, "primitives");
              const Counters c = get_counters(t, prev);
              obs.on_tile(part.index, st, prims, c);
            } else {
              --t.p;
              t.fail("unknown sink op " + std::to_string(o));
            }
          }
        });
        break;
      }
      case kEndPass: {
        PassRecord r;
        r.name = in.str();
        r.kind = in.en<PassKind>(uint8_t(PassKind::Compute), "pass kind");
        RenderPassDesc atts;
        get(in, atts);
        r.attachments = std::move(atts.attachments);
        const uint64_t ni = get_varint(in);
        if (ni > 64) in.fail("attachment count out of range");
        r.attachment_info.resize(ni);
        for (auto& ai : r.attachment_info) {
          ai.format = in.en<Format>(unsigned(Format::Count) - 1, "attachment format");
          ai.samples = get_u32v(in, "samples");
          ai.resolve_name = in.str();
        }
        r.draws = get_u32v(in, "draws");
        r.dispatches = get_u32v(in, "dispatches");
        const uint64_t ns = get_varint(in);
        if (ns > 4096) in.fail("storage texture count out of range");
        for (uint64_t k = 0; k < ns; ++k) r.storage_textures.push_back(get_u32v(in, "storage texture"));
        uint64_t zero[kCounterWords] = {};
        r.counters = get_counters(in, zero);
        const uint64_t host = in.u64();
        std::memcpy(&r.host_ms, &host, 8);
        // Pixel planes and stored views: inline (version 2), or at an offset of the views section, not
        // read at all for a pass costed from fast inputs.
        auto views = [&](In& v) {
          if (v.flag()) {
            auto px = std::make_shared<PixelCounts>();
            px->width = get_u32v(v, "width");
            px->height = get_u32v(v, "height");
            for (PixelCounts::Plane* p : {&px->rasterized, &px->depth_passed, &px->shaded}) {
              const uint64_t m = get_varint(v);
              if (m > uint64_t(v.end - v.p)) v.fail("pixel plane larger than the stream");
              p->resize(m);
              for (auto& c : *p) c = get_u32v(v, "pixel count");
            }
            r.pixels = std::move(px);
          }
          const uint64_t nv = get_varint(v);
          if (nv > 128) v.fail("stored view count out of range");
          for (uint64_t k = 0; k < nv; ++k) {
            const uint32_t id = get_u32v(v, "texture id");
            const uint32_t level = get_u32v(v, "level"), layer = get_u32v(v, "layer");
            const uint64_t n = get_varint(v);
            if (!dev.is_texture(id)) v.fail("stored view of texture " + std::to_string(id) + ", not in the resource table");
            Texture& t = dev.texture(id);
            if (level >= t.levels() || layer >= t.slices(level) ||
                n != uint64_t(t.width(level)) * t.height(level) * t.samples() * t.texel_bytes())
              v.fail("stored view does not match texture " + std::to_string(id));
            v.need(size_t(n));
            std::memcpy(t.data(t.offset(level, layer, 0, 0)), v.p, size_t(n));
            v.p += n;
          }
        };
        if (version_ == 2) {
          views(in);
        } else {
          const uint64_t at = get_varint(in), len = get_varint(in);
          if (at > views_raw_n_ || len > views_raw_n_ - at) in.fail("a pass end's views outside the views section");
          if (!skip_tiles) {
            const uint8_t* p = view_data(at, len);
            In v{p, p + len, p, at, on_error("views")};
            views(v);
            if (v.p != v.end) v.fail("bytes after a pass end's views");
          }
        }
        obs.end_pass(r);
        skip_tiles = false;
        break;
      }
      case kEnd:
        ended = true;
        break;
      default:
        --in.p;
        in.fail("unknown event " + std::to_string(op));
    }
  }
  if (in.p != in.end) in.fail("bytes after the end event");
}

}  // namespace tessera::trace
