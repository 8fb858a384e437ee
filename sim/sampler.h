// Texture sampling: nearest, bilinear, trilinear and anisotropic filtering, wrap modes, LOD from quad
// derivatives, sRGB decode through the format. Every texel read is counted and, when a sink is attached,
// reported with its address so cache models can replay the access stream.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>

#include "counters.h"
#include "texture.h"

namespace tessera {

enum class Filter : uint8_t { Nearest, Linear };
enum class MipFilter : uint8_t { None, Nearest, Linear };
enum class Wrap : uint8_t { Repeat, ClampToEdge, MirroredRepeat };

struct SamplerDesc {
  Filter mag = Filter::Linear;
  Filter min = Filter::Linear;
  MipFilter mip = MipFilter::Linear;
  Wrap wrap_u = Wrap::Repeat, wrap_v = Wrap::Repeat, wrap_w = Wrap::Repeat;
  float max_anisotropy = 1.0f;  // 1 = isotropic
  float lod_bias = 0.0f;
  float min_lod = 0.0f, max_lod = 1000.0f;
};

// Receives texel reads (address, size) when attached; per-thread, so no locking in the hot path. The
// reads are one stream in read order: how it is cut into calls carries no meaning.
// A fragment quad about to be shaded in a render pass (compute passes send none). Architecture models use
// it to place the reads that follow on the screen (which architecture tile and core they serve) and to
// derive hidden-surface removal from submission order.
struct QuadEvent {
  static constexpr uint32_t kOpaque = 1;        // no blending, no discard, no shader depth: a later quad covering it hides it
  static constexpr uint32_t kDepthOrdered = 2;  // depth test LESS/LEQUAL/GREATER/GEQUAL with writes (LRZ/Hi-Z can bound it)
  uint32_t x_px = 0, y_px = 0;  // top-left pixel of the quad (even)
  uint32_t covered = 0;         // lanes the primitive covers, bit 2*dy + dx
  uint32_t live = 0;            // of those, the lanes that reach shading (0: early Z rejected the quad)
  uint32_t flags = 0;
  // The covered lanes' nearest and farthest depth in the test's order (depth for LESS/LEQUAL, 1 - depth
  // for GREATER/GEQUAL), before the shader runs; only meaningful with kDepthOrdered.
  float nearest = 0.0f, farthest = 0.0f;
};

struct TexelSink {
  virtual ~TexelSink() = default;
  virtual void on_texels(const uint64_t* addresses, uint32_t count, uint32_t texel_bytes) = 0;
  // Before each shaded quad of a render pass, with the tile's counters so far (so a model can attribute
  // what the previous quad added: lights, blends, buffer reads). The reads after it are the quad's.
  // Single-sample passes also report the quads early Z rejects whole (live = 0), for depth bounds.
  virtual void on_quad(const QuadEvent& q, const Counters& tile_so_far) { (void)q; (void)tile_so_far; }
  // Shader buffer reads: the virtual address (Buffer::base_address + offset) of each of `count` reads of
  // `bytes` bytes, in read order (their bytes are in Counters::buffer_bytes_read either way). Read sites
  // report only to a sink that sets wants_buffer_reads, so one that does not ask costs a branch per site.
  bool wants_buffer_reads = false;
  virtual void on_buffer_reads(const uint64_t* addresses, uint32_t count, uint32_t bytes) {
    (void)addresses, (void)count, (void)bytes;
  }
  // Shader buffer writes (stores, and the write half of atomics), likewise: the address of each of `count`
  // writes of `bytes` bytes (their bytes are in Counters::buffer_bytes_written), only to a sink that sets
  // wants_buffer_writes. A write site that reports none leaves its pass on the per-byte write rule.
  bool wants_buffer_writes = false;
  virtual void on_buffer_writes(const uint64_t* addresses, uint32_t count, uint32_t bytes) {
    (void)addresses, (void)count, (void)bytes;
  }
};

struct SampleContext {
  uint64_t texel_fetches = 0;   // texels read (a bilinear tap reads 4, trilinear 8)
  TexelSink* sink = nullptr;
  // Opt-in batching of single-texel reads (fetch_texel): their addresses wait here and reach the sink
  // when the batch fills, the texel size changes or flush() is called (compute chunks enable it and
  // flush at their end). The stream the sink sees is the same; only the cuts differ.
  bool batched = false;
  static constexpr uint32_t kBatch = 64;
  uint32_t batch_n = 0, batch_texel_bytes = 0;
  uint64_t batch[kBatch];
  void report(uint64_t address, uint32_t texel_bytes) {
    if (!batched) {
      sink->on_texels(&address, 1, texel_bytes);
      return;
    }
    if (batch_n == kBatch || (batch_n && texel_bytes != batch_texel_bytes)) flush();
    batch_texel_bytes = texel_bytes;
    batch[batch_n++] = address;
  }
  void flush() {
    if (batch_n && sink) sink->on_texels(batch, batch_n, batch_texel_bytes);
    batch_n = 0;
  }
};

// The sink a buffer read site reports to, or null when there is none or it does not ask.
inline TexelSink* buffer_sink(const SampleContext* ctx) {
  return ctx && ctx->sink && ctx->sink->wants_buffer_reads ? ctx->sink : nullptr;
}
// The sink a buffer write site reports to, or null.
inline TexelSink* buffer_write_sink(const SampleContext* ctx) {
  return ctx && ctx->sink && ctx->sink->wants_buffer_writes ? ctx->sink : nullptr;
}

// The samplers compute passes read screen-sized inputs and small 3D textures with: no mip filtering unless
// asked, clamped to the edge in every dimension.
inline SamplerDesc nearest_clamp_sampler() {
  SamplerDesc s;
  s.mag = s.min = Filter::Nearest;
  s.mip = MipFilter::None;
  s.wrap_u = s.wrap_v = s.wrap_w = Wrap::ClampToEdge;
  return s;
}
inline SamplerDesc linear_clamp_sampler(MipFilter mip = MipFilter::None) {
  SamplerDesc s;
  s.mag = s.min = Filter::Linear;
  s.mip = mip;
  s.wrap_u = s.wrap_v = s.wrap_w = Wrap::ClampToEdge;
  return s;
}

// One sample at an explicit LOD (level of detail, in mip levels).
glm::vec4 sample_lod(const Texture& t, const SamplerDesc& s, glm::vec2 uv, float lod, uint32_t layer,
                     SampleContext& ctx);
// A 2x2 quad of samples; lanes are (0,0), (1,0), (0,1), (1,1) in pixels. The LOD comes from the
// uv differences across the quad (coarse derivatives), as GPUs do. Helper lanes sample too.
void sample_quad(const Texture& t, const SamplerDesc& s, const glm::vec2 uv[4], glm::vec4 out[4],
                 uint32_t layer, SampleContext& ctx);
// sample_quad with every lane through the per-lane code, never the vectorised quad path: the reference
// the vector path must match bit for bit (results, texel counts, reported addresses). For tests.
void sample_quad_reference(const Texture& t, const SamplerDesc& s, const glm::vec2 uv[4], glm::vec4 out[4],
                           uint32_t layer, SampleContext& ctx);
// Cube map sample by direction (face selection as in the Vulkan spec), explicit LOD.
glm::vec4 sample_cube(const Texture& t, const SamplerDesc& s, glm::vec3 dir, float lod, SampleContext& ctx);
// A 3D texture sampled at normalized uvw, explicit LOD: nearest or trilinear within a level (8 texels),
// mip levels per the sampler's mip filter (the LOD counts the largest of the three axes, as Vulkan's).
glm::vec4 sample_3d(const Texture& t, const SamplerDesc& s, glm::vec3 uvw, float lod, SampleContext& ctx);
// Direct texel read (texelFetch): no filtering, counted as one texel; `layer` is a 3D texture's slice.
glm::vec4 fetch_texel(const Texture& t, glm::ivec2 p, uint32_t level, uint32_t layer, uint32_t sample,
                      SampleContext& ctx);

// `count` consecutive texels of `t` from byte offset `offset` (e.g. one row of a block, every sample),
// read by the caller straight from storage: counted as `count` texel fetches and reported to the sink in
// batches, so a shader that decodes texels itself still shows its reads.
void report_texel_run(const Texture& t, size_t offset, uint32_t count, SampleContext& ctx);

// LOD for a quad from its uv derivatives (in texels of level 0), per the Vulkan spec's isotropic formula:
// lambda = log2(max(|du/dx, dv/dx|, |du/dy, dv/dy|)) scaled by the texture size.
float compute_lod(const Texture& t, glm::vec2 duv_dx, glm::vec2 duv_dy);

}  // namespace tessera
