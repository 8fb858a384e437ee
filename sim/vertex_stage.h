#pragma once
// The vertex stage's buffer counters and addresses. VertexShader::run has no counters argument (changing
// it would touch every shader), so shade_vertices points this thread's pointers at its chunk's Counters and
// VertexBufferLog while the chunk runs and clears them after; a SPIR-V vertex shader counts its uniform-/
// storage-buffer bytes there and reports each word's address to the log. nullptr outside shade_vertices
// (a shader run directly counts nothing).
#include <algorithm>
#include <cstdint>
#include <vector>

#include "counters.h"
#include "device.h"
#include "sampler.h"

namespace tessera {

Counters*& vertex_stage_counters();
TexelSink*& vertex_stage_sink();

// The texel sink index through which Device::draw hands a render pass's vertex-stage buffer accesses to
// the observer: one past the raster tiles' and compute chunks' (a 16384 x 16384 target's raster tiles
// use all of 0 .. kMaxTexelSinks - 1). Called from draw, serially, after each instance's vertex stage,
// with that instance's reads and writes in vertex order; never from a compute pass.
inline constexpr uint32_t kVertexSinkIndex = Device::kMaxTexelSinks;
inline constexpr uint32_t kTexelSinkSlots = kVertexSinkIndex + 1;  // sink indices, the vertex one included

// The buffer reads and writes of vertex-stage invocations in report order, as runs of accesses of one
// kind and size. A chunk's log is appended to the draw's in vertex order, so the draw's stream is the
// serial one whatever the chunks were and wherever they ran.
struct VertexBufferLog final : TexelSink {
  struct Run {
    bool write = false;
    uint32_t bytes = 0;
    uint64_t count = 0;
  };
  std::vector<Run> runs;
  std::vector<uint64_t> addresses;
  VertexBufferLog() { wants_buffer_reads = wants_buffer_writes = true; }
  void on_texels(const uint64_t*, uint32_t, uint32_t) override {}
  void on_buffer_reads(const uint64_t* a, uint32_t count, uint32_t bytes) override { add(false, bytes, a, count); }
  void on_buffer_writes(const uint64_t* a, uint32_t count, uint32_t bytes) override { add(true, bytes, a, count); }
  bool empty() const { return runs.empty(); }
  void append(const VertexBufferLog& o) {
    size_t at = 0;
    for (const Run& r : o.runs) add(r.write, r.bytes, o.addresses.data() + at, r.count), at += r.count;
  }
  // The stream to `sink`, the kinds it asks for, in calls of at most 2^20 accesses.
  void replay(TexelSink& sink) const {
    size_t at = 0;
    for (const Run& r : runs) {
      for (uint64_t k = 0; k < r.count;) {
        const uint32_t n = uint32_t(std::min<uint64_t>(r.count - k, uint64_t(1) << 20));
        if (r.write && sink.wants_buffer_writes) sink.on_buffer_writes(addresses.data() + at + k, n, r.bytes);
        if (!r.write && sink.wants_buffer_reads) sink.on_buffer_reads(addresses.data() + at + k, n, r.bytes);
        k += n;
      }
      at += r.count;
    }
  }

 private:
  void add(bool write, uint32_t bytes, const uint64_t* a, uint64_t count) {
    if (!count) return;
    if (!runs.empty() && runs.back().write == write && runs.back().bytes == bytes) runs.back().count += count;
    else runs.push_back({write, bytes, count});
    addresses.insert(addresses.end(), a, a + count);
  }
};

}  // namespace tessera
