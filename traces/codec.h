// Field encoders and decoders of the trace format: little-endian, fixed width, strings and byte
// arrays length-prefixed (u32). One put/get pair per field type of commands.inc.
#pragma once
#include <cstring>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "traces/commands.h"

namespace tessera::trace {

// Blob interning is the recorder's business; encoders only ask for an index.
struct BlobSink {
  virtual ~BlobSink() = default;
  virtual uint32_t intern(const Blob& b) = 0;
};

struct Out {
  std::vector<uint8_t>& b;
  BlobSink* blobs = nullptr;
  void raw(const void* p, size_t n) {
    const uint8_t* s = static_cast<const uint8_t*>(p);
    b.insert(b.end(), s, s + n);
  }
  // Little-endian regardless of the host (the shifts say so; compilers turn them into a store on x86).
  void u8(uint8_t v) { b.push_back(v); }
  void u16(uint16_t v) { u8(uint8_t(v)); u8(uint8_t(v >> 8)); }
  void u32(uint32_t v) { for (int i = 0; i < 4; ++i) u8(uint8_t(v >> (8 * i))); }
  void u64(uint64_t v) { for (int i = 0; i < 8; ++i) u8(uint8_t(v >> (8 * i))); }
  void i32(int32_t v) { u32(uint32_t(v)); }
  void f32(float v) {
    uint32_t u;
    std::memcpy(&u, &v, 4);
    u32(u);
  }
  void str(const std::string& s) {
    u32(uint32_t(s.size()));
    raw(s.data(), s.size());
  }
};

// Decoding from a bounded buffer; every read is checked and a failure names the offset.
struct In {
  const uint8_t* p;
  const uint8_t* end;
  const uint8_t* start;
  uint64_t base;  // section-relative offset of `start`
  std::function<void(uint64_t, const std::string&)> on_error;  // must throw
  uint64_t offset() const { return base + uint64_t(p - start); }
  [[noreturn]] void fail(const std::string& what) const {
    on_error(offset(), what);
    throw std::logic_error("on_error returned");
  }
  void need(size_t n) const {
    if (size_t(end - p) < n) fail("truncated: needs " + std::to_string(n) + " more bytes, has " + std::to_string(end - p));
  }
  uint8_t u8() { need(1); return *p++; }
  uint16_t u16() { need(2); uint16_t v = uint16_t(p[0] | (p[1] << 8)); p += 2; return v; }
  uint32_t u32() {
    need(4);
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= uint32_t(p[i]) << (8 * i);
    p += 4;
    return v;
  }
  uint64_t u64() {
    need(8);
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= uint64_t(p[i]) << (8 * i);
    p += 8;
    return v;
  }
  int32_t i32() { return int32_t(u32()); }
  float f32() {
    uint32_t u = u32();
    float v;
    std::memcpy(&v, &u, 4);
    return v;
  }
  std::string str() {
    uint32_t n = u32();
    need(n);
    std::string s(reinterpret_cast<const char*>(p), n);
    p += n;
    return s;
  }
  // An enum stored as u8, range-checked so no table lookup downstream can go out of bounds.
  template <class E> E en(unsigned last, const char* what) {
    uint8_t v = u8();
    if (v > last) {
      --p;
      fail(std::string("bad ") + what + " value " + std::to_string(v));
    }
    return E(v);
  }
  bool flag() {
    uint8_t v = u8();
    if (v > 1) { --p; fail("bad boolean value " + std::to_string(v)); }
    return v != 0;
  }
};

// Rewinds over the count just read and fails: counts are bounded before anything is allocated.
[[noreturn]] void fail_count(In& i, uint64_t n, const char* what);

void put(Out& o, uint32_t v);
void put(Out& o, uint64_t v);
void put(Out& o, float v);
void put(Out& o, const std::string& v);
void put(Out& o, const NewId& v);
void put(Out& o, const TextureId& v);
void put(Out& o, const BufferId& v);
void put(Out& o, const AnyId& v);
void put(Out& o, const Blob& v);
void put(Out& o, const TextureDesc& v);
void put(Out& o, const RenderPassDesc& v);
void put(Out& o, const DrawCommand& v);
void put(Out& o, const DispatchCommand& v);
void put(Out& o, const CameraFields& v);
void put(Out& o, const CulledList& v);
void put(Out& o, const PassUsesList& v);

void get(In& i, uint32_t& v);
void get(In& i, uint64_t& v);
void get(In& i, float& v);
void get(In& i, std::string& v);
void get(In& i, NewId& v);
void get(In& i, TextureId& v);
void get(In& i, BufferId& v);
void get(In& i, AnyId& v);
void get(In& i, Blob& v);
void get(In& i, TextureDesc& v);
void get(In& i, RenderPassDesc& v);
void get(In& i, DrawCommand& v);
void get(In& i, DispatchCommand& v);
void get(In& i, CameraFields& v);
void get(In& i, CulledList& v);
void get(In& i, PassUsesList& v);

}  // namespace tessera::trace
