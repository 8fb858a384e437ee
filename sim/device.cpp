// The functional GPU. A subpass collects its draws (vertex shading, clipping, culling and fixed-point
// setup run per draw, in parallel over primitive chunks), bins the set-up triangles into 64x64 screen
// tiles and rasterizes the tiles in parallel; inside a tile, triangles run in submission order, so
// images and counters are identical for any thread count.
#include "device.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <mutex>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include "common.h"
#include "raster.h"
#include "scene.h"
#include "traces/commands.h"
#include "vertex_stage.h"

namespace tessera {

const char* to_string(LoadOp op) {
  switch (op) {
    case LoadOp::Load: return "LOAD";
    case LoadOp::Clear: return "CLEAR";
    case LoadOp::DontCare: return "DONT_CARE";
  }
  return "?";
}
const char* to_string(StoreOp op) { return op == StoreOp::Store ? "STORE" : "DONT_CARE"; }
const char* to_string(PassKind k) {
  switch (k) {
    case PassKind::Geometry: return "geometry";
    case PassKind::Fullscreen: return "fullscreen";
    case PassKind::Compute: return "compute";
  }
  return "?";
}

namespace {

struct Resource {
  std::unique_ptr<Texture> texture;
  std::unique_ptr<Buffer> buffer;
};

constexpr uint64_t kAddressAlign = 4096;

}  // namespace

void flush_subpass(Device& dev);

namespace {
ScreenTile raster_tile(uint32_t ti, uint32_t width, uint32_t height) {
  const uint32_t T = Device::kTilePx, tiles_x = (width + T - 1) / T;
  ScreenTile t{(ti % tiles_x) * T, (ti / tiles_x) * T, 0, 0};
  t.x1 = std::min(t.x0 + T, width);
  t.y1 = std::min(t.y0 + T, height);
  return t;
}

// Zeroes the per-pixel counts of a raster tile no triangle of the pass reached.
void zero_pixel_tile(std::vector<uint8_t>& zeroed, PixelCounts& px, uint32_t ti, uint32_t width, uint32_t height) {
  if (zeroed[ti]) return;
  zeroed[ti] = 1;
  const ScreenTile t = raster_tile(ti, width, height);
  for (uint32_t y = t.y0; y < t.y1; ++y) {
    const size_t at = size_t(y) * width + t.x0, n = t.x1 - t.x0;
    std::memset(px.rasterized.data() + at, 0, n * 4);
    std::memset(px.depth_passed.data() + at, 0, n * 4);
    std::memset(px.shaded.data() + at, 0, n * 4);
  }
}

// Adds a rasterized tile's counts to the pass's planes and returns how many of its pixels were first
// covered now. A tile's first subpass stores them, with streaming stores where rows are aligned: the
// planes are far larger than the caches and are not read again this pass, so this saves reading them
// in first.
uint64_t store_pixel_tile(std::vector<uint8_t>& zeroed, PixelCounts& px, const TileCounts& local, uint32_t ti) {
  const ScreenTile t = raster_tile(ti, px.width, px.height);
  const bool first = !zeroed[ti];
  zeroed[ti] = 1;
  const uint32_t n = t.x1 - t.x0;
  uint64_t covered = 0;
  for (uint32_t y = t.y0; y < t.y1; ++y) {
    const uint32_t* src = local.rasterized + (y - t.y0) * TileCounts::kStride;
    const uint32_t* old = px.rasterized.data() + size_t(y) * px.width + t.x0;
    uint32_t in_row = 0;
    if (first) {
      for (uint32_t x = 0; x < n; ++x) in_row += src[x] != 0;
    } else {
      for (uint32_t x = 0; x < n; ++x) in_row += (old[x] == 0) & (src[x] != 0);
    }
    covered += in_row;
  }
  PixelCounts::Plane* planes[3] = {&px.rasterized, &px.depth_passed, &px.shaded};
  const uint32_t* sources[3] = {local.rasterized, local.depth_passed, local.shaded};
  for (int p = 0; p < 3; ++p) {
    for (uint32_t y = t.y0; y < t.y1; ++y) {
      uint32_t* dst = planes[p]->data() + size_t(y) * px.width + t.x0;
      const uint32_t* src = sources[p] + (y - t.y0) * TileCounts::kStride;
      if (!first) {
        for (uint32_t x = 0; x < n; ++x) dst[x] += src[x];
        continue;
      }
#if defined(__SSE2__)
      if (n % 4 == 0 && reinterpret_cast<uintptr_t>(dst) % 16 == 0) {
        for (uint32_t x = 0; x < n; x += 4)
          _mm_stream_si128(reinterpret_cast<__m128i*>(dst + x), _mm_load_si128(reinterpret_cast<const __m128i*>(src + x)));
        continue;
      }
#endif
      std::memcpy(dst, src, size_t(n) * 4);
    }
  }
#if defined(__SSE2__)
  _mm_sfence();  // streaming stores are weakly ordered: complete them before the tile is reported done
#endif
  return covered;
}
}  // namespace

struct Device::Impl {
  std::vector<Resource> resources;
  uint64_t next_address = 1ull << 32;  // virtual GPU addresses for cache models
  std::chrono::steady_clock::time_point pass_start;
  std::vector<std::unique_ptr<Texture>> texture_pool;        // destroyed textures, for reuse
  std::vector<std::shared_ptr<PixelCounts>> pixel_pool;      // per-pixel counters, reused once released

  // Current compute pass (its record is `record`; sink indices 0 .. compute_sinks-1 are taken).
  bool in_compute = false;
  uint32_t compute_sinks = 0;

  // Current render pass.
  bool in_pass = false;
  RenderPassDesc pass;
  uint32_t subpass = 0;
  uint32_t width = 0, height = 0;
  PassRecord record;
  std::deque<DrawState> draws;           // draws of the current subpass
  TriangleStore tris;                    // set-up triangles of the current subpass, in order
  std::deque<VertexArray> vertex_store;  // keeps vertex outputs alive until the flush
  std::deque<WindowArray> window_store;  // their window-space positions
  size_t vertex_used = 0;                              // of vertex_store, in the current pass
  std::deque<std::deque<VertexOutput>> clip_store;     // vertices made by clipping, likewise

  std::vector<uint8_t> pixel_tiles_zeroed;            // per raster tile of the pass: counts written yet
  tbb::enumerable_thread_specific<TileCounts> tile_counts;  // of the tile a thread rasterizes
  std::atomic<uint64_t> covered_pixels{0};            // distinct pixels rasterized in the pass so far

  uint64_t allocate_address(size_t bytes) {
    uint64_t a = next_address;
    next_address += (bytes + kAddressAlign - 1) / kAddressAlign * kAddressAlign + kAddressAlign;
    return a;
  }
};

Device::Device() : impl_(std::make_unique<Impl>()) {}
Device::~Device() = default;

namespace {
bool same_shape(const TextureDesc& a, const TextureDesc& b) {
  return a.format == b.format && a.width == b.width && a.height == b.height && a.mip_levels == b.mip_levels &&
         a.layers == b.layers && a.samples == b.samples && a.cube == b.cube;
}
}  // namespace

ResourceId Device::resource_count() const { return ResourceId(impl_->resources.size()); }

ResourceId Device::create_texture(const TextureDesc& desc) {
  if (recorder_) recorder_->record(trace::CreateTextureCmd{{resource_count()}, desc});
  Resource r;
  // Per-frame targets come and go with the same shapes: reuse destroyed storage rather than faulting in
  // fresh pages. Contents are whatever was left, as undefined as on a GPU (a CLEAR load clears them).
  auto& pool = impl_->texture_pool;
  for (auto it = pool.begin(); it != pool.end(); ++it) {
    if (!same_shape((*it)->desc(), desc) || desc.mip_levels == 0) continue;
    r.texture = std::move(*it);
    pool.erase(it);
    r.texture->set_name(desc.name);
    break;
  }
  if (!r.texture) {
    r.texture = std::make_unique<Texture>(desc);
    r.texture->set_base_address(impl_->allocate_address(r.texture->size_bytes()));
  }
  impl_->resources.push_back(std::move(r));
  return ResourceId(impl_->resources.size() - 1);
}

ResourceId Device::create_buffer(const std::string& name, size_t size_bytes) {
  if (recorder_) recorder_->record(trace::CreateBufferCmd{{resource_count()}, name, uint64_t(size_bytes)});
  Resource r;
  r.buffer = std::make_unique<Buffer>();
  r.buffer->name = name;
  r.buffer->bytes.resize(size_bytes);
  r.buffer->base_address = impl_->allocate_address(size_bytes);
  impl_->resources.push_back(std::move(r));
  return ResourceId(impl_->resources.size() - 1);
}

bool Device::is_texture(ResourceId id) const {
  return id < impl_->resources.size() && impl_->resources[id].texture != nullptr;
}

Texture& Device::texture(ResourceId id) {
  if (!is_texture(id)) throw InputError("texture reference " + std::to_string(id) + " is not a texture");
  return *impl_->resources[id].texture;
}
const Texture& Device::texture(ResourceId id) const {
  if (!is_texture(id)) throw InputError("texture reference " + std::to_string(id) + " is not a texture");
  return *impl_->resources[id].texture;
}
const Buffer& Device::view_block(ResourceId id, const std::string& what) {
  const Buffer& b = buffer(id);
  if (b.bytes.size() < kViewBlockBytes)
    throw InputError("'" + what + "' binds buffer '" + b.name + "' of " + std::to_string(b.bytes.size()) +
                     " bytes as its view block (at least " + std::to_string(kViewBlockBytes) + ")");
  return b;
}

Buffer& Device::buffer(ResourceId id) {
  if (id >= impl_->resources.size() || !impl_->resources[id].buffer)
    throw InputError("buffer reference " + std::to_string(id) + " is not a buffer");
  return *impl_->resources[id].buffer;
}

void Device::upload_texture(ResourceId t, uint32_t level, uint32_t layer, const void* data, size_t bytes) {
  if (recorder_)
    recorder_->record(trace::UploadTextureCmd{{t}, level, layer, {static_cast<const uint8_t*>(data), bytes}});
  texture(t).upload(level, layer, data, bytes);
}
void Device::upload_image(ResourceId t, const uint8_t* encoded, size_t bytes, const std::vector<uint8_t>* known_rgba8) {
  if (recorder_) recorder_->record(trace::UploadImageCmd{{t}, {encoded, bytes}});
  Texture& tex = texture(t);
  std::vector<uint8_t> decoded;
  uint32_t w = tex.width(), h = tex.height();
  if (!known_rgba8) {
    if (!decode_image_rgba8(encoded, bytes, w, h, decoded))
      throw InputError("image for texture '" + tex.desc().name + "' cannot be decoded");
    known_rgba8 = &decoded;
  }
  if (w != tex.width() || h != tex.height() || tex.texel_bytes() != 4 || is_depth_stencil(tex.format()))
    throw InputError("image of " + std::to_string(w) + "x" + std::to_string(h) + " does not fit texture '" +
                     tex.desc().name + "' (" + std::to_string(tex.width()) + "x" + std::to_string(tex.height()) + ", " +
                     format_info(tex.format()).name + ")");
  tex.upload(0, 0, known_rgba8->data(), known_rgba8->size());
}
void Device::generate_mips(ResourceId t) {
  if (recorder_) recorder_->record(trace::GenerateMipsCmd{{t}});
  texture(t).generate_mips();
}
void Device::upload_buffer(ResourceId b, size_t offset, const void* data, size_t bytes) {
  if (recorder_)
    recorder_->record(trace::UploadBufferCmd{{b}, uint64_t(offset), {static_cast<const uint8_t*>(data), bytes}});
  Buffer& buf = buffer(b);
  if (offset + bytes > buf.bytes.size())
    throw InputError("upload of " + std::to_string(bytes) + " bytes at " + std::to_string(offset) +
                     " overflows buffer '" + buf.name + "' of " + std::to_string(buf.bytes.size()) + " bytes");
  std::memcpy(buf.bytes.data() + offset, data, bytes);
}
void Device::destroy(ResourceId r) {
  if (recorder_) recorder_->record(trace::DestroyCmd{{r}});
  if (r >= impl_->resources.size()) return;
  Resource& res = impl_->resources[r];
  if (res.texture && impl_->texture_pool.size() < 16) impl_->texture_pool.push_back(std::move(res.texture));
  res = Resource{};
}

void Device::begin_render_pass(const RenderPassDesc& desc_in) {
  if (recorder_) recorder_->record(trace::BeginRenderPassCmd{desc_in});
  Impl& m = *impl_;
  TESSERA_CHECK(!m.in_pass, "begin_render_pass inside a render pass");
  TESSERA_CHECK(!m.in_compute, "begin_render_pass inside a compute pass");
  m.pass = desc_in;
  RenderPassDesc& d = m.pass;
  if (d.attachments.empty()) throw InputError("render pass '" + d.name + "' has no attachments");
  if (d.subpasses.empty()) {
    SubpassDesc s;
    for (size_t i = 0; i < d.attachments.size(); ++i) {
      if (is_depth_stencil(texture(d.attachments[i].texture).format())) s.depth_stencil = int(i);
      else s.colors.push_back(int(i));
    }
    d.subpasses.push_back(s);
  }
  const Texture& first = texture(d.attachments[0].texture);
  m.width = d.width ? d.width : first.width(d.attachments[0].level);
  m.height = d.height ? d.height : first.height(d.attachments[0].level);
  // Everything a draw will index is checked here, once: a command list (live or replayed) that gets
  // past this cannot make the rasterizer write out of bounds.
  const int count = int(d.attachments.size());
  auto where = [&](const std::string& what) { return "render pass '" + d.name + "': " + what; };
  for (size_t si = 0; si < d.subpasses.size(); ++si) {
    const SubpassDesc& sp = d.subpasses[si];
    const std::string sub = "subpass " + std::to_string(si);
    if (sp.colors.size() > size_t(kMaxColorTargets)) throw InputError(where(sub + " has more than 8 colour targets"));
    if (sp.inputs.size() > size_t(kMaxInputAttachments)) throw InputError(where(sub + " has more than 8 input attachments"));
    int samples = -1;
    auto check = [&](int index, bool depth) {
      if (index < 0 || index >= count) throw InputError(where(sub + " names attachment " + std::to_string(index) + ", out of range"));
      const Texture& t = texture(d.attachments[index].texture);
      if (is_depth_stencil(t.format()) != depth)
        throw InputError(where(sub + " uses '" + d.attachments[index].name + "' as a " + (depth ? "depth" : "colour") +
                               " attachment, but its format is " + format_info(t.format()).name));
      if (samples >= 0 && int(t.samples()) != samples)
        throw InputError(where(sub + " mixes sample counts (" + std::to_string(samples) + " and " +
                               std::to_string(t.samples()) + ")"));
      samples = int(t.samples());
    };
    for (int c : sp.colors) check(c, false);
    if (sp.depth_stencil >= 0) check(sp.depth_stencil, true);
    for (int in : sp.inputs)
      if (in < 0 || in >= count) throw InputError(where(sub + " names input attachment " + std::to_string(in) + ", out of range"));
  }
  for (auto& a : d.attachments) {
    Texture& t = texture(a.texture);
    if (a.level >= t.levels() || a.layer >= t.slices(a.level))
      throw InputError(where("attachment '" + a.name + "' names level " + std::to_string(a.level) + ", layer " +
                             std::to_string(a.layer) + " of a texture with " + std::to_string(t.levels()) + " levels"));
    // Depth clears and MSAA resolves work on whole resources: those attachments render to level 0, layer 0.
    if ((a.level || a.layer) && (is_depth_stencil(t.format()) || t.samples() > 1 || a.resolve_to != kNoResource))
      throw InputError(where("attachment '" + a.name + "': only single-sampled colour attachments may name a level or layer"));
    if (t.width(a.level) < m.width || t.height(a.level) < m.height)
      throw InputError("attachment '" + a.name + "' of pass '" + d.name + "' is smaller than the render area");
    if (a.resolve_to != kNoResource) {
      const Texture& r = texture(a.resolve_to);
      if (r.width() < m.width || r.height() < m.height || r.samples() != 1 || r.format() != t.format())
        throw InputError(where("resolve target of '" + a.name + "' must be single-sampled, of the same format and "
                               "at least the render area"));
    }
    if (a.load == LoadOp::Clear) {
      if (is_depth_stencil(t.format())) t.clear_depth_stencil(a.clear_depth, a.clear_stencil);
      else t.clear_color(a.clear_color, a.level, t.slices(a.level) > 1 ? int(a.layer) : -1);
    }
  }
  m.in_pass = true;
  m.subpass = 0;
  m.record = PassRecord{};
  m.pass_start = std::chrono::steady_clock::now();
  m.record.name = d.name;
  m.record.kind = d.kind;
  m.record.attachments = d.attachments;
  for (const auto& a : d.attachments) {
    PassRecord::AttachmentInfo info;
    info.format = texture(a.texture).format();
    info.samples = texture(a.texture).samples();
    if (a.resolve_to != kNoResource) info.resolve_name = texture(a.resolve_to).desc().name;
    m.record.attachment_info.push_back(info);
  }
  for (auto& p : m.pixel_pool)
    if (p.use_count() == 1) {  // no pass record holds it any more
      m.record.pixels = p;
      break;
    }
  if (!m.record.pixels) m.record.pixels = m.pixel_pool.emplace_back(std::make_shared<PixelCounts>());
  m.record.pixels->width = m.width;
  m.record.pixels->height = m.height;
  size_t px = size_t(m.width) * m.height;
  // Not zeroed here (PixelCounts::Plane grows without it): written per raster tile by the thread that
  // rasterizes it (or zeroed at the pass end if no triangle reaches it), in parallel.
  m.record.pixels->rasterized.resize(px);
  m.record.pixels->depth_passed.resize(px);
  m.record.pixels->shaded.resize(px);
  m.covered_pixels = 0;
  m.pixel_tiles_zeroed.assign(size_t((m.width + kTilePx - 1) / kTilePx) * ((m.height + kTilePx - 1) / kTilePx), 0);
  if (observer_) observer_->begin_pass(d);
}

void Device::draw(const DrawCommand& cmd) {
  if (recorder_) {
    const ScissorRect& r = cmd.scissor;
    if (r.unbounded()) recorder_->record(trace::DrawCmd{cmd});
    else recorder_->record(trace::DrawScissoredCmd{cmd, r.x0, r.y0, r.x1, r.y1});
  }
  Impl& m = *impl_;
  if (!m.in_pass) throw InputError("draw '" + cmd.label + "' outside a render pass");
  if (!cmd.pipeline.vs) throw InputError("draw '" + cmd.label + "' has no vertex shader");
  const SubpassDesc& sp = m.pass.subpasses[m.subpass];

  m.draws.emplace_back();  // a deque: the state's self-pointers stay valid as draws are added
  DrawState& ds = m.draws.back();
  ds.pipeline = cmd.pipeline;
  ds.bindings = cmd.bindings;
  ds.res.uniforms = ds.bindings.uniforms.data();
  ds.res.uniform_bytes = ds.bindings.uniforms.size();
  for (int i = 0; i < kMaxTextureBindings; ++i) {
    if (cmd.bindings.textures[i] == kNoResource) continue;
    ds.res.textures[i] = &texture(cmd.bindings.textures[i]);
    ds.res.samplers[i] = &ds.bindings.samplers[i];
  }
  for (int i = 0; i < kMaxBufferBindings; ++i)
    if (cmd.bindings.buffers[i] != kNoResource) ds.res.buffers[i] = &buffer(cmd.bindings.buffers[i]);
  if (cmd.bindings.view != kNoResource) ds.res.view = &view_block(cmd.bindings.view, cmd.label);
  for (size_t i = 0; i < sp.colors.size() && i < size_t(kMaxColorTargets); ++i) {
    const AttachmentDesc& a = m.pass.attachments[sp.colors[i]];
    ds.colors[i] = &texture(a.texture);
    ds.color_level[i] = a.level;
    ds.color_layer[i] = a.layer;
  }
  ds.color_count = uint32_t(std::min<size_t>(sp.colors.size(), kMaxColorTargets));
  if (sp.depth_stencil >= 0) ds.depth = &texture(m.pass.attachments[sp.depth_stencil].texture);
  for (size_t i = 0; i < sp.inputs.size() && i < size_t(kMaxInputAttachments); ++i)
    ds.inputs[i] = &texture(m.pass.attachments[sp.inputs[i]].texture);
  ds.samples = ds.depth ? ds.depth->samples() : (ds.color_count ? ds.colors[0]->samples() : 1);
  ds.width = m.width;
  ds.height = m.height;
  ds.scissor_x0 = int32_t(std::min(cmd.scissor.x0, m.width));
  ds.scissor_y0 = int32_t(std::min(cmd.scissor.y0, m.height));
  ds.scissor_x1 = int32_t(std::min(cmd.scissor.x1, m.width));
  ds.scissor_y1 = int32_t(std::min(cmd.scissor.y1, m.height));

  // Vertex fetch sources, bounds-checked once per draw.
  const uint32_t* indices = nullptr;
  if (cmd.index_buffer != kNoResource) {
    Buffer& ib = buffer(cmd.index_buffer);
    if ((uint64_t(cmd.first_index) + cmd.count) * 4 > ib.bytes.size())
      throw InputError("draw '" + cmd.label + "': index range exceeds index buffer '" + ib.name + "'");
    indices = reinterpret_cast<const uint32_t*>(ib.bytes.data()) + cmd.first_index;
  }
  FetchSource fetch[kMaxVertexAttributes];
  for (int a = 0; a < kMaxVertexAttributes; ++a) {
    const VertexAttribute& va = cmd.attributes[a];
    if (va.buffer == kNoResource) continue;
    Buffer& b = buffer(va.buffer);
    fetch[a].data = b.bytes.data() + va.offset_bytes;
    fetch[a].stride = va.stride_bytes;
    fetch[a].components = int(va.format) + 1;
    fetch[a].per_instance = va.per_instance;
    fetch[a].limit_bytes = va.offset_bytes <= b.bytes.size() ? b.bytes.size() - va.offset_bytes : 0;
  }

  uint32_t max_index = 0;
  if (indices) {
    for (uint32_t i = 0; i < cmd.count; ++i) max_index = std::max(max_index, indices[i]);
  } else if (cmd.count) {
    max_index = cmd.count - 1;
  }
  for (int a = 0; a < kMaxVertexAttributes; ++a) {
    if (!fetch[a].data) continue;
    uint64_t last = fetch[a].per_instance ? (cmd.instance_count ? cmd.instance_count - 1 : 0) : max_index;
    uint64_t need = last * fetch[a].stride + uint64_t(fetch[a].components) * 4;
    if (cmd.count && need > fetch[a].limit_bytes)
      throw InputError("draw '" + cmd.label + "': vertex attribute " + std::to_string(a) +
                       " reads past the end of its buffer");
  }

  const uint32_t draw_index = uint32_t(m.draws.size() - 1);
  DrawState& d = ds;
  ++m.record.draws;  // counted once the draw is known to be valid
  if (observer_) observer_->on_draw(cmd);
  if (progress_) progress_(m.pass.name, "draws", m.record.draws, 0);
  if (cmd.count < 3) return;

  // The post-transform cache's misses are the same for every instance, and the FIFO walk is serial:
  // it runs once, beside the first instance's vertex stage.
  uint64_t vertices_shaded = cmd.count;
  for (uint32_t inst = 0; inst < cmd.instance_count; ++inst) {
    Counters c;
    c.vertices_fetched = cmd.count;
    // Vertex stage: every vertex of the referenced range, once.
    // Vertex buffers are pooled across draws and passes: no fresh pages on every draw.
    if (m.vertex_used == m.vertex_store.size()) {
      m.vertex_store.emplace_back();
      m.window_store.emplace_back();
    }
    VertexArray& vout = m.vertex_store[m.vertex_used++];
    vout.resize(size_t(max_index) + 1);
    WindowArray& win = m.window_store[m.vertex_used - 1];
    // The vertex shaders' buffer bytes (SPIR-V loads, stores and atomics) count in the pass, and their
    // addresses go to the observer's vertex-stage sink in vertex order (docs/arch-models.md, "Buffers").
    Counters vs_buffers;
    VertexBufferLog vs_log;
    VertexBufferLog* log = observer_ ? &vs_log : nullptr;
    if (inst == 0 && indices)
      tbb::parallel_invoke([&] { vertices_shaded = count_vertex_cache_misses(indices, cmd.count, max_index + 1); },
                           [&] { vs_buffers = shade_vertices(d, fetch, inst, vout, win, log); });
    else
      vs_buffers = shade_vertices(d, fetch, inst, vout, win, log);
    if (!vs_log.empty())
      if (TexelSink* s = observer_->texel_sink(kVertexSinkIndex)) vs_log.replay(*s);
    c.buffer_bytes_read += vs_buffers.buffer_bytes_read;
    c.buffer_bytes_written += vs_buffers.buffer_bytes_written;
    c.vertices_shaded = vertices_shaded;
    // Assembly, clipping, culling and setup, in parallel over chunks, concatenated in order.
    setup_primitives(d, draw_index, inst, indices, cmd.count / 3, vout, win, m.clip_store, m.tris, c);
    m.record.counters += c;
  }
}

void Device::next_subpass() {
  if (recorder_) recorder_->record(trace::NextSubpassCmd{});
  Impl& m = *impl_;
  TESSERA_CHECK(m.in_pass, "next_subpass outside a render pass");
  if (m.subpass + 1 >= m.pass.subpasses.size())
    throw InputError("render pass '" + m.pass.name + "' has no subpass after " + std::to_string(m.subpass));
  flush_subpass(*this);
  ++m.subpass;
  if (observer_) observer_->on_next_subpass();
}

void Device::end_render_pass() {
  if (recorder_) recorder_->record(trace::EndRenderPassCmd{});
  Impl& m = *impl_;
  TESSERA_CHECK(m.in_pass, "end_render_pass outside a render pass");
  flush_subpass(*this);
  // MSAA resolves happen as the pass ends.
  for (auto& a : m.pass.attachments) {
    if (a.resolve_to == kNoResource) continue;
    resolve_msaa(texture(a.texture), texture(a.resolve_to), m.width, m.height);
  }
  PixelCounts& px = *m.record.pixels;
  // Tiles no triangle reached are zeroed now.
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, uint32_t(m.pixel_tiles_zeroed.size()), 8),
                    [&](const tbb::blocked_range<uint32_t>& r) {
                      for (uint32_t ti = r.begin(); ti != r.end(); ++ti)
                        zero_pixel_tile(m.pixel_tiles_zeroed, px, ti, m.width, m.height);
                    });
  m.record.counters.covered_pixels = m.covered_pixels;
  m.record.host_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - m.pass_start).count();
  m.in_pass = false;
  if (observer_) observer_->end_pass(m.record);
  passes_.push_back(std::move(m.record));
  m.draws.clear();
  m.tris.reset();
  m.vertex_used = 0;
  m.clip_store.clear();
}

void Device::begin_compute_pass(const std::string& name) {
  if (recorder_) recorder_->record(trace::BeginComputePassCmd{name});
  Impl& m = *impl_;
  TESSERA_CHECK(!m.in_pass, "begin_compute_pass inside a render pass");
  TESSERA_CHECK(!m.in_compute, "begin_compute_pass inside a compute pass");
  m.in_compute = true;
  m.compute_sinks = 0;
  m.record = PassRecord{};
  m.record.name = name;
  m.record.kind = PassKind::Compute;
  m.pass_start = std::chrono::steady_clock::now();
  if (observer_) {
    RenderPassDesc desc;
    desc.name = name;
    desc.kind = PassKind::Compute;
    observer_->begin_pass(desc);
  }
}

void Device::end_compute_pass() {
  if (recorder_) recorder_->record(trace::EndComputePassCmd{});
  Impl& m = *impl_;
  TESSERA_CHECK(m.in_compute, "end_compute_pass outside a compute pass");
  m.in_compute = false;
  m.record.host_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - m.pass_start).count();
  if (observer_) observer_->end_pass(m.record);
  passes_.push_back(std::move(m.record));
  m.record = PassRecord{};
}

void Device::dispatch(const std::string& pass_name, const DispatchCommand& cmd) {
  begin_compute_pass(pass_name);
  dispatch(cmd);
  end_compute_pass();
}

void Device::dispatch(const DispatchCommand& cmd) {
  if (recorder_) recorder_->record(trace::DispatchCmd{cmd});
  Impl& m = *impl_;
  TESSERA_CHECK(m.in_compute, "dispatch outside a compute pass");
  if (!cmd.cs) throw InputError("dispatch in compute pass '" + m.record.name + "' has no compute shader");

  ShaderResources res;
  Bindings bindings = cmd.bindings;
  res.uniforms = bindings.uniforms.data();
  res.uniform_bytes = bindings.uniforms.size();
  for (int i = 0; i < kMaxTextureBindings; ++i) {
    if (bindings.textures[i] == kNoResource) continue;
    res.textures[i] = &texture(bindings.textures[i]);
    res.samplers[i] = &bindings.samplers[i];
  }
  for (int i = 0; i < kMaxBufferBindings; ++i)
    if (bindings.buffers[i] != kNoResource) res.buffers[i] = &buffer(bindings.buffers[i]);
  if (bindings.view != kNoResource) res.view = &view_block(bindings.view, std::string("dispatch of ") + cmd.cs->name());
  Buffer* rw_buffers[kMaxBufferBindings] = {};
  Texture* rw_textures[kMaxTextureBindings] = {};
  for (int i = 0; i < kMaxBufferBindings; ++i)
    if (cmd.rw_buffers[i] != kNoResource) rw_buffers[i] = &buffer(cmd.rw_buffers[i]);
  for (int i = 0; i < kMaxTextureBindings; ++i)
    if (cmd.rw_textures[i] != kNoResource) rw_textures[i] = &texture(cmd.rw_textures[i]);
  ++m.record.dispatches;  // counted once the dispatch is known to be valid
  for (int i = 0; i < kMaxTextureBindings; ++i)
    if (cmd.rw_textures[i] != kNoResource &&
        std::find(m.record.storage_textures.begin(), m.record.storage_textures.end(), cmd.rw_textures[i]) ==
            m.record.storage_textures.end())
      m.record.storage_textures.push_back(cmd.rw_textures[i]);
  if (observer_) observer_->on_dispatch(cmd);

  const glm::uvec3 g = cmd.groups;
  const uint64_t total = uint64_t(g.x) * g.y * g.z;
  if (total == 0) return;
  const glm::uvec3 ls = cmd.cs->local_size();
  // Chunks of consecutive workgroups, each run by one thread in order with its own texel sink, so what a
  // sink sees depends only on the dispatch, never on the thread count. Consecutive, because GPUs launch
  // workgroups in linear order whatever the dispatch's shape. A dispatch too large for the sink indices
  // gets longer chunks; a pass that has used them all starts again from 0 (its dispatches run one after
  // another, so an index is still never shared by two threads at once).
  uint64_t per_chunk = kComputeChunkGroups;
  uint64_t chunks = (total + per_chunk - 1) / per_chunk;
  if (chunks > kMaxTexelSinks) {
    per_chunk = (total + kMaxTexelSinks - 1) / kMaxTexelSinks;
    chunks = (total + per_chunk - 1) / per_chunk;
  }
  if (m.compute_sinks + chunks > kMaxTexelSinks) m.compute_sinks = 0;
  const uint32_t first_sink = m.compute_sinks;
  m.compute_sinks += uint32_t(chunks);
  std::vector<Counters> chunk_counters(chunks);
  // Workgroups must not depend on each other's writes within one dispatch (as on a GPU).
  tbb::parallel_for(tbb::blocked_range<uint64_t>(0, chunks, 1), [&](const tbb::blocked_range<uint64_t>& r) {
    for (uint64_t c = r.begin(); c != r.end(); ++c) {
      Counters& local = chunk_counters[c];
      SampleContext sampling;
      sampling.sink = observer_ ? observer_->texel_sink(first_sink + uint32_t(c)) : nullptr;
      sampling.batched = true;
      ComputeContext ctx;
      ctx.group_count = g;
      ctx.res = &res;
      std::copy(std::begin(rw_buffers), std::end(rw_buffers), ctx.rw_buffers);
      std::copy(std::begin(rw_textures), std::end(rw_textures), ctx.rw_textures);
      ctx.sampling = &sampling;
      ctx.counters = &local;
      const uint64_t end = std::min(total, (c + 1) * per_chunk);
      for (uint64_t i = c * per_chunk; i != end; ++i) {
        ctx.group_id = glm::uvec3(uint32_t(i % g.x), uint32_t((i / g.x) % g.y), uint32_t(i / (uint64_t(g.x) * g.y)));
        cmd.cs->run_group(ctx);
      }
      local.workgroups += end - c * per_chunk;
      local.invocations += (end - c * per_chunk) * (uint64_t(ls.x) * ls.y * ls.z);
      sampling.flush();
      local.texel_fetches += sampling.texel_fetches;
    }
  });
  for (const Counters& c : chunk_counters) m.record.counters += c;
}

void Device::copy_texture(ResourceId src, ResourceId dst) {
  Impl& m = *impl_;
  if (m.in_pass) throw InputError("copy_texture inside render pass '" + m.pass.name + "'");
  if (m.in_compute) throw InputError("copy_texture inside compute pass '" + m.record.name + "'");
  const Texture& s = texture(src);
  Texture& d = texture(dst);
  const TextureDesc &a = s.desc(), &b = d.desc();
  if (a.format != b.format || a.width != b.width || a.height != b.height || a.mip_levels != b.mip_levels ||
      a.layers != b.layers || a.samples != b.samples)
    throw InputError("copy_texture: '" + a.name + "' and '" + b.name + "' differ in format or shape");
  if (recorder_) recorder_->record(trace::CopyTextureCmd{{src}, {dst}});  // once known to be valid
  std::memcpy(d.data(0), s.data(0), s.size_bytes());
}

void Device::copy_buffer(ResourceId src, ResourceId dst, size_t src_offset, size_t dst_offset, size_t bytes) {
  if (impl_->in_pass) throw InputError("copy_buffer inside render pass '" + impl_->pass.name + "'");
  if (impl_->in_compute) throw InputError("copy_buffer inside compute pass '" + impl_->record.name + "'");
  const Buffer& s = buffer(src);
  Buffer& d = buffer(dst);
  if (src_offset > s.bytes.size() || bytes > s.bytes.size() - src_offset || dst_offset > d.bytes.size() ||
      bytes > d.bytes.size() - dst_offset)
    throw InputError("copy_buffer: " + std::to_string(bytes) + " bytes from '" + s.name + "' at " + std::to_string(src_offset) +
                     " to '" + d.name + "' at " + std::to_string(dst_offset) + " overflow a buffer");
  if (recorder_) recorder_->record(trace::CopyBufferCmd{{src}, {dst}, uint64_t(src_offset), uint64_t(dst_offset), uint64_t(bytes)});
  std::memmove(d.bytes.data() + dst_offset, s.bytes.data() + src_offset, bytes);
}

void Device::clear_texture(ResourceId id, const glm::vec4& value) {
  Impl& m = *impl_;
  if (m.in_pass) throw InputError("clear_texture inside render pass '" + m.pass.name + "'");
  if (m.in_compute) throw InputError("clear_texture inside compute pass '" + m.record.name + "'");
  Texture& t = texture(id);
  if (recorder_) recorder_->record(trace::ClearTextureCmd{{id}, value.r, value.g, value.b, value.a});
  if (is_depth_stencil(t.format())) {
    t.clear_depth_stencil(value.r, 0);
    return;
  }
  for (uint32_t l = 0; l < t.levels(); ++l) t.clear_color(value, l);
}

void Device::barrier(uint32_t flags) {
  if (flags >= 32) throw InputError("barrier: unknown flag bits in " + std::to_string(flags));
  if (recorder_) recorder_->record(trace::BarrierCmd{flags});
}

// ---- subpass flush: binning and tile rasterization ----

void flush_subpass(Device& dev) {
  Device::Impl& m = *dev.impl_;
  const size_t tri_count = m.tris.size();
  if (tri_count == 0) {
    m.draws.clear();
    m.tris.reset();
    return;
  }
  const uint32_t T = Device::kTilePx;
  const uint32_t tiles_x = (m.width + T - 1) / T, tiles_y = (m.height + T - 1) / T;
  const uint32_t tiles = tiles_x * tiles_y;

  // Bin in submission order (CSR: counts, prefix sums, fill), so each tile lists its triangles in order.
  // Counting and filling run in parallel over fixed groups of the store's chunks (a 1M-triangle subpass
  // was two serial passes): each group counts its triangles per tile, and a tile's list takes the groups'
  // triangles in group order, so the lists do not depend on the thread count.
  const TriangleStore& store = m.tris;
  const size_t groups = std::min<size_t>(store.used, 64);
  auto group_chunks = [&](size_t g) { return std::pair(g * store.used / groups, (g + 1) * store.used / groups); };
  auto for_tiles = [&](const SetupTriangle& t, auto&& f) {
    const uint32_t tx0 = uint32_t(t.bx0) / T, tx1 = uint32_t(t.bx1) / T, ty0 = uint32_t(t.by0) / T, ty1 = uint32_t(t.by1) / T;
    for (uint32_t ty = ty0; ty <= ty1; ++ty)
      for (uint32_t tx = tx0; tx <= tx1; ++tx) f(ty * tiles_x + tx);
  };
  std::vector<uint32_t> group_at(groups * tiles, 0);  // [group][tile]: its count, then its first slot
  tbb::parallel_for(size_t(0), groups, [&](size_t g) {
    uint32_t* count = group_at.data() + g * tiles;
    const auto [c0, c1] = group_chunks(g);
    for (size_t c = c0; c < c1; ++c)
      for (const SetupTriangle& t : store.chunks[c]) for_tiles(t, [&](uint32_t ti) { ++count[ti]; });
  });
  std::vector<uint32_t> start(tiles + 1, 0);
  for (uint32_t ti = 0; ti < tiles; ++ti) {
    uint32_t at = start[ti];
    for (size_t g = 0; g < groups; ++g) {
      const uint32_t n = group_at[g * tiles + ti];
      group_at[g * tiles + ti] = at;
      at += n;
    }
    start[ti + 1] = at;
  }
  std::vector<const SetupTriangle*> list(start[tiles]);
  tbb::parallel_for(size_t(0), groups, [&](size_t g) {
    uint32_t* fill = group_at.data() + g * tiles;
    const auto [c0, c1] = group_chunks(g);
    for (size_t c = c0; c < c1; ++c)
      for (const SetupTriangle& t : store.chunks[c]) for_tiles(t, [&](uint32_t ti) { list[fill[ti]++] = &t; });
  });
  if (dev.observer_) {
    // The store's order, each chunk written at its prefix offset.
    std::vector<size_t> first(store.used + 1, 0);
    for (size_t c = 0; c < store.used; ++c) first[c + 1] = first[c] + store.chunks[c].size();
    std::vector<uint32_t> draw(tri_count), primitive(tri_count);
    std::vector<int16_t> bounds(tri_count * 4);
    tbb::parallel_for(size_t(0), store.used, [&](size_t c) {
      size_t i = first[c];
      for (const SetupTriangle& t : store.chunks[c]) {
        draw[i] = t.draw;
        // The index within the draw across its instances (what a tiler's per-bin fetch finds it by).
        primitive[i] = t.draw_primitive;
        int16_t* b = bounds.data() + 4 * i;
        b[0] = t.bx0, b[1] = t.by0, b[2] = t.bx1, b[3] = t.by1;
        ++i;
      }
    });
    dev.observer_->on_primitives(draw.data(), primitive.data(), bounds.data(), draw.size());
  }

  std::vector<Counters> tile_counters(tiles);
  std::atomic<size_t> done{0};
  std::mutex progress_mutex;
  PixelCounts& px = *m.record.pixels;
  tbb::parallel_for(tbb::blocked_range<uint32_t>(0, tiles, 1), [&](const tbb::blocked_range<uint32_t>& r) {
    for (uint32_t ti = r.begin(); ti != r.end(); ++ti) {
      const ScreenTile tile = raster_tile(ti, m.width, m.height);
      TileContext tc;
      tc.tile = tile;
      tc.counters = &tile_counters[ti];
      tc.sampling.sink = dev.observer_ ? dev.observer_->texel_sink(ti) : nullptr;
      if (start[ti] != start[ti + 1]) {  // tiles no triangle reaches keep their counts (or get zeroed at the end)
        TileCounts& local = m.tile_counts.local();
        std::memset(&local, 0, sizeof(local));
        tc.pixels = &local;
        rasterize_tile(list.data() + start[ti], start[ti + 1] - start[ti], m.draws, tc);
        m.covered_pixels += store_pixel_tile(m.pixel_tiles_zeroed, px, local, ti);
      }
      tc.counters->texel_fetches += tc.sampling.texel_fetches;
      if (dev.observer_) dev.observer_->on_tile(ti, tile, start[ti + 1] - start[ti], *tc.counters);
      size_t n = ++done;
      if (dev.progress_ && (n % 64 == 0 || n == tiles)) {
        std::unique_lock<std::mutex> lock(progress_mutex, std::try_to_lock);
        if (lock.owns_lock()) dev.progress_(m.pass.name, "tiles", n, tiles);
      }
    }
  });
  Counters sum;
  for (const Counters& c : tile_counters) sum += c;
  m.record.counters += sum;
  m.tris.reset();
  m.draws.clear();
}

}  // namespace tessera
