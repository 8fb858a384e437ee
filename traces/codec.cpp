#include "codec.h"

namespace tessera::trace {

// Highest valid value of each enum, for range checks on read.
namespace last {
constexpr unsigned kFormat = unsigned(Format::Count) - 1;
constexpr unsigned kLoad = 2, kStore = 1, kPassKind = 2;
constexpr unsigned kFilter = 1, kMipFilter = 2, kWrap = 2;
constexpr unsigned kCompare = 7, kStencilOp = 7, kBlendFactor = 14, kBlendOp = 4, kCull = 2, kFront = 1;
constexpr unsigned kAttribFormat = 3;
}  // namespace last

void put(Out& o, uint32_t v) { o.u32(v); }
void put(Out& o, uint64_t v) { o.u64(v); }
void put(Out& o, float v) { o.f32(v); }
void put(Out& o, const std::string& v) { o.str(v); }
void put(Out& o, const NewId& v) { o.u32(v.id); }
void put(Out& o, const TextureId& v) { o.u32(v.id); }
void put(Out& o, const BufferId& v) { o.u32(v.id); }
void put(Out& o, const AnyId& v) { o.u32(v.id); }
void put(Out& o, const Blob& v) { o.u32(o.blobs ? o.blobs->intern(v) : v.index); }

void get(In& i, uint32_t& v) { v = i.u32(); }
void get(In& i, uint64_t& v) { v = i.u64(); }
void get(In& i, float& v) { v = i.f32(); }
void get(In& i, std::string& v) { v = i.str(); }
void get(In& i, NewId& v) { v.id = i.u32(); }
void get(In& i, TextureId& v) { v.id = i.u32(); }
void get(In& i, BufferId& v) { v.id = i.u32(); }
void get(In& i, AnyId& v) { v.id = i.u32(); }
void get(In& i, Blob& v) { v.index = i.u32(); }

void put(Out& o, const TextureDesc& d) {
  o.str(d.name);
  o.u8(uint8_t(d.format));
  o.u32(d.width);
  o.u32(d.height);
  o.u32(d.mip_levels);
  o.u32(d.layers);
  o.u32(d.samples);
  o.u8(d.cube);
  o.u32(d.depth);
}
void get(In& i, TextureDesc& d) {
  d.name = i.str();
  d.format = i.en<Format>(last::kFormat, "texture format");
  d.width = i.u32();
  d.height = i.u32();
  d.mip_levels = i.u32();
  d.layers = i.u32();
  d.samples = i.u32();
  d.cube = i.flag();
  d.depth = i.u32();
}

namespace {

void put_vec4(Out& o, const glm::vec4& v) {
  for (int k = 0; k < 4; ++k) o.f32(v[k]);
}
glm::vec4 get_vec4(In& i) {
  glm::vec4 v;
  for (int k = 0; k < 4; ++k) v[k] = i.f32();
  return v;
}
void put_ints(Out& o, const std::vector<int>& v) {
  o.u32(uint32_t(v.size()));
  for (int x : v) o.i32(x);
}
std::vector<int> get_ints(In& i, uint32_t max_count, const char* what) {
  uint32_t n = i.u32();
  if (n > max_count) fail_count(i, n, what);
  std::vector<int> v(n);
  for (auto& x : v) x = i.i32();
  return v;
}

}  // namespace

void fail_count(In& i, uint64_t n, const char* what) {
  i.p -= 4;
  i.fail(std::string("implausible ") + what + " count " + std::to_string(n));
}

void put(Out& o, const RenderPassDesc& d) {
  o.str(d.name);
  o.u8(uint8_t(d.kind));
  o.u32(d.width);
  o.u32(d.height);
  o.u32(uint32_t(d.attachments.size()));
  for (const AttachmentDesc& a : d.attachments) {
    o.str(a.name);
    o.u32(a.texture);
    o.u8(uint8_t(a.load));
    o.u8(uint8_t(a.store));
    put_vec4(o, a.clear_color);
    o.f32(a.clear_depth);
    o.u8(a.clear_stencil);
    o.u8(a.transient);
    o.u32(a.resolve_to);
    o.u32(a.level);
    o.u32(a.layer);
  }
  o.u32(uint32_t(d.subpasses.size()));
  for (const SubpassDesc& s : d.subpasses) {
    put_ints(o, s.colors);
    o.i32(s.depth_stencil);
    put_ints(o, s.inputs);
  }
}
void get(In& i, RenderPassDesc& d) {
  d.name = i.str();
  d.kind = i.en<PassKind>(last::kPassKind, "pass kind");
  d.width = i.u32();
  d.height = i.u32();
  uint32_t n = i.u32();
  if (n > 64) fail_count(i, n, "attachment");
  d.attachments.resize(n);
  for (AttachmentDesc& a : d.attachments) {
    a.name = i.str();
    a.texture = i.u32();
    a.load = i.en<LoadOp>(last::kLoad, "load op");
    a.store = i.en<StoreOp>(last::kStore, "store op");
    a.clear_color = get_vec4(i);
    a.clear_depth = i.f32();
    a.clear_stencil = i.u8();
    a.transient = i.flag();
    a.resolve_to = i.u32();
    a.level = i.u32();
    a.layer = i.u32();
  }
  n = i.u32();
  if (n > 64) fail_count(i, n, "subpass");
  d.subpasses.resize(n);
  for (SubpassDesc& s : d.subpasses) {
    s.colors = get_ints(i, 64, "colour target");
    s.depth_stencil = i.i32();
    s.inputs = get_ints(i, 64, "input attachment");
  }
}

namespace {

void put(Out& o, const SamplerDesc& s) {
  o.u8(uint8_t(s.mag));
  o.u8(uint8_t(s.min));
  o.u8(uint8_t(s.mip));
  o.u8(uint8_t(s.wrap_u));
  o.u8(uint8_t(s.wrap_v));
  o.u8(uint8_t(s.wrap_w));
  o.f32(s.max_anisotropy);
  o.f32(s.lod_bias);
  o.f32(s.min_lod);
  o.f32(s.max_lod);
}
void get(In& i, SamplerDesc& s) {
  s.mag = i.en<Filter>(last::kFilter, "filter");
  s.min = i.en<Filter>(last::kFilter, "filter");
  s.mip = i.en<MipFilter>(last::kMipFilter, "mip filter");
  s.wrap_u = i.en<Wrap>(last::kWrap, "wrap mode");
  s.wrap_v = i.en<Wrap>(last::kWrap, "wrap mode");
  s.wrap_w = i.en<Wrap>(last::kWrap, "wrap mode");
  s.max_anisotropy = i.f32();
  s.lod_bias = i.f32();
  s.min_lod = i.f32();
  s.max_lod = i.f32();
}

// Bindings: uniform bytes inline; bound texture slots as a u16 mask then (id, sampler) per set bit;
// bound buffer slots as a u8 mask then ids. Unbound slots cost one bit.
void put(Out& o, const Bindings& b) {
  o.u32(uint32_t(b.uniforms.size()));
  o.raw(b.uniforms.data(), b.uniforms.size());
  uint16_t tmask = 0;
  for (int k = 0; k < kMaxTextureBindings; ++k)
    if (b.textures[k] != kNoResource) tmask |= uint16_t(1u << k);
  o.u16(tmask);
  for (int k = 0; k < kMaxTextureBindings; ++k)
    if (tmask >> k & 1) {
      o.u32(b.textures[k]);
      put(o, b.samplers[k]);
    }
  uint8_t bmask = 0;
  for (int k = 0; k < kMaxBufferBindings; ++k)
    if (b.buffers[k] != kNoResource) bmask |= uint8_t(1u << k);
  o.u8(bmask);
  for (int k = 0; k < kMaxBufferBindings; ++k)
    if (bmask >> k & 1) o.u32(b.buffers[k]);
  o.u32(b.view);
}
void get(In& i, Bindings& b) {
  uint32_t n = i.u32();
  if (n > (1u << 20)) fail_count(i, n, "uniform byte");
  i.need(n);
  b.uniforms.assign(i.p, i.p + n);
  i.p += n;
  const uint16_t tmask = i.u16();
  for (int k = 0; k < kMaxTextureBindings; ++k)
    if (tmask >> k & 1) {
      b.textures[k] = i.u32();
      get(i, b.samplers[k]);
    }
  const uint8_t bmask = i.u8();
  for (int k = 0; k < kMaxBufferBindings; ++k)
    if (bmask >> k & 1) b.buffers[k] = i.u32();
  b.view = i.u32();
}

// Shaders by stable name and version; an empty name is "none".
template <class S> void put_shader(Out& o, const S* s) {
  o.str(s ? s->name() : "");
  o.u32(s ? s->version() : 0);
}
template <class S> const S* get_shader(In& i, const S* (*find)(const std::string&), const char* kind) {
  const uint64_t at = i.offset();
  std::string name = i.str();
  uint32_t version = i.u32();
  if (name.empty()) return nullptr;
  const S* s = find(name);
  if (!s) {
    i.p = i.start + (at - i.base);
    i.fail(std::string("unknown ") + kind + " shader '" + name + "'");
  }
  if (s->version() != version) {
    i.p = i.start + (at - i.base);
    i.fail(std::string(kind) + " shader '" + name + "' is version " + std::to_string(s->version()) +
           ", the trace needs version " + std::to_string(version));
  }
  return s;
}

void put_stencil(Out& o, const StencilFace& f) {
  o.u8(uint8_t(f.fail));
  o.u8(uint8_t(f.pass));
  o.u8(uint8_t(f.depth_fail));
  o.u8(uint8_t(f.compare));
  o.u8(f.compare_mask);
  o.u8(f.write_mask);
  o.u8(f.reference);
}
void get_stencil(In& i, StencilFace& f) {
  f.fail = i.en<StencilOp>(last::kStencilOp, "stencil op");
  f.pass = i.en<StencilOp>(last::kStencilOp, "stencil op");
  f.depth_fail = i.en<StencilOp>(last::kStencilOp, "stencil op");
  f.compare = i.en<CompareOp>(last::kCompare, "compare op");
  f.compare_mask = i.u8();
  f.write_mask = i.u8();
  f.reference = i.u8();
}

void put(Out& o, const PipelineState& p) {
  put_shader(o, p.vs);
  put_shader(o, p.fs);
  o.u8(uint8_t(p.raster.cull));
  o.u8(uint8_t(p.raster.front_face));
  const DepthStencilState& ds = p.depth_stencil;
  o.u8(ds.depth_test);
  o.u8(ds.depth_write);
  o.u8(uint8_t(ds.depth_compare));
  o.u8(ds.stencil_test);
  put_stencil(o, ds.front);
  put_stencil(o, ds.back);
  for (const BlendTarget& b : p.blend) {
    o.u8(b.enable);
    o.u8(uint8_t(b.src_color));
    o.u8(uint8_t(b.dst_color));
    o.u8(uint8_t(b.color_op));
    o.u8(uint8_t(b.src_alpha));
    o.u8(uint8_t(b.dst_alpha));
    o.u8(uint8_t(b.alpha_op));
    o.u8(b.write_mask);
  }
  put_vec4(o, p.blend_constant);
}
void get(In& i, PipelineState& p) {
  p.vs = get_shader<VertexShader>(i, find_vertex_shader, "vertex");
  p.fs = get_shader<FragmentShader>(i, find_fragment_shader, "fragment");
  p.raster.cull = i.en<CullMode>(last::kCull, "cull mode");
  p.raster.front_face = i.en<FrontFace>(last::kFront, "front face");
  DepthStencilState& ds = p.depth_stencil;
  ds.depth_test = i.flag();
  ds.depth_write = i.flag();
  ds.depth_compare = i.en<CompareOp>(last::kCompare, "compare op");
  ds.stencil_test = i.flag();
  get_stencil(i, ds.front);
  get_stencil(i, ds.back);
  for (BlendTarget& b : p.blend) {
    b.enable = i.flag();
    b.src_color = i.en<BlendFactor>(last::kBlendFactor, "blend factor");
    b.dst_color = i.en<BlendFactor>(last::kBlendFactor, "blend factor");
    b.color_op = i.en<BlendOp>(last::kBlendOp, "blend op");
    b.src_alpha = i.en<BlendFactor>(last::kBlendFactor, "blend factor");
    b.dst_alpha = i.en<BlendFactor>(last::kBlendFactor, "blend factor");
    b.alpha_op = i.en<BlendOp>(last::kBlendOp, "blend op");
    b.write_mask = i.u8();
  }
  p.blend_constant = get_vec4(i);
}

}  // namespace

void put(Out& o, const DrawCommand& d) {
  put(o, d.pipeline);
  for (const VertexAttribute& a : d.attributes) {
    o.u32(a.buffer);
    o.u32(a.offset_bytes);
    o.u32(a.stride_bytes);
    o.u8(uint8_t(a.format));
    o.u8(a.per_instance);
  }
  o.u32(d.index_buffer);
  o.u32(d.first_index);
  o.u32(d.count);
  o.u32(d.instance_count);
  put(o, d.bindings);
  o.str(d.label);
}
void get(In& i, DrawCommand& d) {
  get(i, d.pipeline);
  for (VertexAttribute& a : d.attributes) {
    a.buffer = i.u32();
    a.offset_bytes = i.u32();
    a.stride_bytes = i.u32();
    a.format = i.en<AttribFormat>(last::kAttribFormat, "attribute format");
    a.per_instance = i.flag();
  }
  d.index_buffer = i.u32();
  d.first_index = i.u32();
  d.count = i.u32();
  d.instance_count = i.u32();
  get(i, d.bindings);
  d.label = i.str();
}

void put(Out& o, const DispatchCommand& d) {
  put_shader(o, d.cs);
  for (int k = 0; k < 3; ++k) o.u32(d.groups[k]);
  put(o, d.bindings);
  uint8_t bmask = 0;
  for (int k = 0; k < kMaxBufferBindings; ++k)
    if (d.rw_buffers[k] != kNoResource) bmask |= uint8_t(1u << k);
  o.u8(bmask);
  for (int k = 0; k < kMaxBufferBindings; ++k)
    if (bmask >> k & 1) o.u32(d.rw_buffers[k]);
  uint16_t tmask = 0;
  for (int k = 0; k < kMaxTextureBindings; ++k)
    if (d.rw_textures[k] != kNoResource) tmask |= uint16_t(1u << k);
  o.u16(tmask);
  for (int k = 0; k < kMaxTextureBindings; ++k)
    if (tmask >> k & 1) o.u32(d.rw_textures[k]);
}
void get(In& i, DispatchCommand& d) {
  d.cs = get_shader<ComputeShader>(i, find_compute_shader, "compute");
  for (int k = 0; k < 3; ++k) d.groups[k] = i.u32();
  get(i, d.bindings);
  const uint8_t bmask = i.u8();
  for (int k = 0; k < kMaxBufferBindings; ++k)
    if (bmask >> k & 1) d.rw_buffers[k] = i.u32();
  const uint16_t tmask = i.u16();
  for (int k = 0; k < kMaxTextureBindings; ++k)
    if (tmask >> k & 1) d.rw_textures[k] = i.u32();
}

void put(Out& o, const CameraFields& c) {
  for (float v : c.eye) o.f32(v);
  for (float v : c.target) o.f32(v);
  for (float v : c.up) o.f32(v);
  o.f32(c.fovy_deg);
  o.f32(c.znear);
  o.f32(c.zfar);
}
void get(In& i, CameraFields& c) {
  for (float& v : c.eye) v = i.f32();
  for (float& v : c.target) v = i.f32();
  for (float& v : c.up) v = i.f32();
  c.fovy_deg = i.f32();
  c.znear = i.f32();
  c.zfar = i.f32();
}

void put(Out& o, const CulledList& v) {
  o.u32(uint32_t(v.size()));
  for (const auto& c : v) {
    o.str(c.name);
    o.str(c.reason);
  }
}
void get(In& i, CulledList& v) {
  uint32_t n = i.u32();
  if (n > 4096) fail_count(i, n, "culled pass");
  v.resize(n);
  for (auto& c : v) {
    c.name = i.str();
    c.reason = i.str();
  }
}

void put(Out& o, const PassUsesList& v) {
  o.u32(uint32_t(v.size()));
  for (const auto& p : v) {
    o.str(p.pass);
    for (const auto* list : {&p.reads, &p.writes}) {
      o.u32(uint32_t(list->size()));
      for (const RenderGraph::Use& u : *list) {
        o.str(u.resource);
        o.u32(u.view.level);
        o.u32(u.view.layer);
        o.u32(u.version);
      }
    }
  }
}
void get(In& i, PassUsesList& v) {
  uint32_t n = i.u32();
  if (n > 4096) fail_count(i, n, "pass");
  v.resize(n);
  for (auto& p : v) {
    p.pass = i.str();
    for (auto* list : {&p.reads, &p.writes}) {
      const uint32_t m = i.u32();
      if (m > 4096) fail_count(i, m, "resource use");
      list->resize(m);
      for (RenderGraph::Use& u : *list) {
        u.resource = i.str();
        u.view.level = i.u32();
        u.view.layer = i.u32();
        u.version = i.u32();
      }
    }
  }
}

}  // namespace tessera::trace
