// Pipeline state and the shader interface of the functional pipeline. Shaders are C++ objects on GLM
// types, registered by a stable name and version (traces refer to them that way), each carrying a cost
// annotation that the architecture models read.
#pragma once
#include <cstdint>
#include <cstring>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "counters.h"
#include "sampler.h"
#include "texture.h"

namespace tessera {

inline constexpr int kMaxVaryings = 24;         // floats passed from vertex to fragment stage
inline constexpr int kMaxColorTargets = 8;
inline constexpr int kMaxVertexAttributes = 8;
inline constexpr int kMaxTextureBindings = 16;
inline constexpr int kMaxBufferBindings = 8;
inline constexpr int kMaxInputAttachments = 8;
inline constexpr size_t kViewBlockBytes = 1024;  // the per-view block's buffer holds at least this

using ResourceId = uint32_t;
inline constexpr ResourceId kNoResource = 0xFFFFFFFFu;

enum class CompareOp : uint8_t { Never, Less, Equal, LessOrEqual, Greater, NotEqual, GreaterOrEqual, Always };
enum class StencilOp : uint8_t { Keep, Zero, Replace, IncrementClamp, DecrementClamp, Invert, IncrementWrap, DecrementWrap };
enum class BlendFactor : uint8_t {
  Zero, One, SrcColor, OneMinusSrcColor, DstColor, OneMinusDstColor, SrcAlpha, OneMinusSrcAlpha,
  DstAlpha, OneMinusDstAlpha, ConstantColor, OneMinusConstantColor, ConstantAlpha, OneMinusConstantAlpha,
  SrcAlphaSaturate
};
enum class BlendOp : uint8_t { Add, Subtract, ReverseSubtract, Min, Max };
enum class CullMode : uint8_t { None, Back, Front };
enum class FrontFace : uint8_t { CounterClockwise, Clockwise };  // as seen with +Y up in NDC

struct StencilFace {
  StencilOp fail = StencilOp::Keep, pass = StencilOp::Keep, depth_fail = StencilOp::Keep;
  CompareOp compare = CompareOp::Always;
  uint8_t compare_mask = 0xFF, write_mask = 0xFF, reference = 0;
};

struct DepthStencilState {
  bool depth_test = true;
  bool depth_write = true;
  CompareOp depth_compare = CompareOp::Less;
  bool stencil_test = false;
  StencilFace front, back;
};

struct BlendTarget {
  bool enable = false;
  BlendFactor src_color = BlendFactor::One, dst_color = BlendFactor::Zero;
  BlendOp color_op = BlendOp::Add;
  BlendFactor src_alpha = BlendFactor::One, dst_alpha = BlendFactor::Zero;
  BlendOp alpha_op = BlendOp::Add;
  uint8_t write_mask = 0xF;  // bit 0 = R .. bit 3 = A
};

struct RasterState {
  CullMode cull = CullMode::Back;
  FrontFace front_face = FrontFace::CounterClockwise;
};

// Cost annotation of one shader invocation, read by the architecture models and visible to tests.
struct ShaderCost {
  uint32_t alu_ops = 0;          // scalar FP32 operations (FMA = 1)
  uint32_t texture_samples = 0;  // filtered samples issued
  uint32_t varyings = 0;         // interpolated floats read (fragment) or written (vertex)
  uint32_t per_light_alu_ops = 0;  // extra ALU per light evaluated (lighting shaders)
};

// Everything a draw or dispatch binds besides geometry: uniform bytes, textures with samplers, buffers,
// and the per-view uniform block (view and projection matrices of the frame's camera, shared by every
// draw and dispatch of a view; read from a constant cache, so architecture models do not cost it).
struct Bindings {
  std::vector<uint8_t> uniforms;                    // copied into the command: traces store them
  ResourceId textures[kMaxTextureBindings];
  SamplerDesc samplers[kMaxTextureBindings];
  ResourceId buffers[kMaxBufferBindings];
  ResourceId view = kNoResource;                    // a buffer holding the view block
  Bindings() {
    for (auto& t : textures) t = kNoResource;
    for (auto& b : buffers) b = kNoResource;
  }
  template <class T> void set_uniforms(const T& u) {
    uniforms.resize(sizeof(T));
    std::memcpy(uniforms.data(), &u, sizeof(T));
  }
};

// Resolved bindings as shaders see them (pointers valid for the duration of the draw).
struct ShaderResources {
  const uint8_t* uniforms = nullptr;
  size_t uniform_bytes = 0;
  const Texture* textures[kMaxTextureBindings] = {};
  const SamplerDesc* samplers[kMaxTextureBindings] = {};
  const Buffer* buffers[kMaxBufferBindings] = {};
  const Buffer* view = nullptr;
  template <class T> const T& u() const { return *reinterpret_cast<const T*>(uniforms); }
  // The per-view block as T (the caller's layout, at most kViewBlockBytes; the device checks the buffer
  // holds that many bytes, so no layout reads past it).
  template <class T> const T& view_block() const { return *reinterpret_cast<const T*>(view->bytes.data()); }
};

struct VertexInput {
  glm::vec4 attr[kMaxVertexAttributes];
  uint32_t vertex_index = 0, instance_index = 0;
};

struct VertexOutput {
  glm::vec4 clip{0.0f};
  float varyings[kMaxVaryings];
};

class VertexShader {
 public:
  virtual ~VertexShader() = default;
  virtual const char* name() const = 0;
  virtual uint32_t version() const { return 1; }
  virtual int varying_count() const = 0;
  virtual ShaderCost cost() const = 0;
  virtual void run(const ShaderResources& res, const VertexInput& in, VertexOutput& out) const = 0;
};

// A 2x2 quad of fragment shader invocations. Lanes: 0 = (x, y), 1 = (x+1, y), 2 = (x, y+1), 3 = (x+1, y+1).
// Lanes not in `live` are helpers: they run so derivatives exist, but their outputs are dropped.
struct FragmentQuad {
  int x = 0, y = 0;
  uint32_t live = 0;
  bool front_facing = true;
  uint32_t primitive_id = 0;
  float varyings[kMaxVaryings][4];
  float frag_z[4];                 // window depth at the pixel centre
  const ShaderResources* res = nullptr;
  SampleContext* sampling = nullptr;
  Counters* counters = nullptr;    // tile-local; lighting shaders add their light counts here
  const Texture* const* input_attachments = nullptr;  // subpass inputs, read at this quad's pixels
  // Outputs.
  glm::vec4 color[kMaxColorTargets][4];
  float depth_out[4];
  uint32_t discarded = 0;

  glm::vec2 vary2(int i, int lane) const { return {varyings[i][lane], varyings[i + 1][lane]}; }
  glm::vec3 vary3(int i, int lane) const { return {varyings[i][lane], varyings[i + 1][lane], varyings[i + 2][lane]}; }
  glm::vec4 vary4(int i, int lane) const {
    return {varyings[i][lane], varyings[i + 1][lane], varyings[i + 2][lane], varyings[i + 3][lane]};
  }
  // Filtered sample of texture binding `b` at the quad's four uv; LOD from their differences.
  void sample(int b, const glm::vec2 uv[4], glm::vec4 out[4]) const {
    sample_quad(*res->textures[b], *res->samplers[b], uv, out, 0, *sampling);
  }
  // Subpass input attachment `i` at lane's pixel (sample 0).
  glm::vec4 input(int i, int lane) const;
};

class FragmentShader {
 public:
  virtual ~FragmentShader() = default;
  virtual const char* name() const = 0;
  virtual uint32_t version() const { return 1; }
  virtual ShaderCost cost() const = 0;
  virtual bool may_discard() const { return false; }
  virtual bool writes_depth() const { return false; }
  virtual void run(FragmentQuad& q) const = 0;
};

// Compute: a workgroup runs as one call, so shared memory is the call's locals and a barrier is the
// boundary between two loops over the group's invocations.
// Texel reads through `sampling` (fetch, sample_lod, load, or sample_quad/fetch_texel with *sampling)
// are counted and reach the chunk's texel sink; storage writes through store() are counted in
// texture_bytes_written (writing rw_textures directly is not).
struct ComputeContext {
  glm::uvec3 group_id{0}, group_count{1};
  const ShaderResources* res = nullptr;
  Buffer* rw_buffers[kMaxBufferBindings] = {};
  Texture* rw_textures[kMaxTextureBindings] = {};
  SampleContext* sampling = nullptr;
  Counters* counters = nullptr;      // of the workgroup's chunk

  // texelFetch of sampled texture binding `b`; out of range reads return 0.
  glm::vec4 fetch(int b, glm::ivec2 p, uint32_t level = 0, uint32_t layer = 0, uint32_t sample = 0) const {
    return fetch_texel(*res->textures[b], p, level, layer, sample, *sampling);
  }
  // Filtered sample of sampled texture binding `b` at an explicit LOD (compute has no derivatives).
  glm::vec4 sample_lod(int b, glm::vec2 uv, float lod, uint32_t layer = 0) const {
    return ::tessera::sample_lod(*res->textures[b], *res->samplers[b], uv, lod, layer, *sampling);
  }
  // imageLoad of storage texture `binding`, sample 0: a texel read like fetch().
  glm::vec4 load(int binding, uint32_t level, uint32_t layer, uint32_t x, uint32_t y) const {
    return fetch_texel(*rw_textures[binding], glm::ivec2(int(x), int(y)), level, layer, 0, *sampling);
  }
  // imageStore to storage texture `binding`, sample 0: encoded through the texture's format (its
  // precision, as any texel write); adds the texel's bytes to texture_bytes_written. Writes out of range
  // are dropped (robust access).
  void store(int binding, uint32_t level, uint32_t layer, uint32_t x, uint32_t y, const glm::vec4& v) const {
    Texture* t = rw_textures[binding];
    if (!t || level >= t->levels() || layer >= t->slices(level) || x >= t->width(level) || y >= t->height(level)) return;
    t->store(level, layer, x, y, 0, v);
    counters->texture_bytes_written += t->texel_bytes();
  }
};

class ComputeShader {
 public:
  virtual ~ComputeShader() = default;
  virtual const char* name() const = 0;
  virtual uint32_t version() const { return 1; }
  virtual glm::uvec3 local_size() const = 0;
  virtual ShaderCost cost() const = 0;
  // The cost per invocation of a dispatch with these uniforms, for shaders whose loop counts are
  // uniforms (AO sample counts, blur radii), as specialisation constants would fix them.
  virtual ShaderCost dispatch_cost(const std::vector<uint8_t>& uniforms) const {
    (void)uniforms;
    return cost();
  }
  virtual void run_group(ComputeContext& ctx) const = 0;
};

// Shaders registered by name; a name resolves to the same object for the life of the process.
void register_shader(const VertexShader* s);
void register_shader(const FragmentShader* s);
void register_shader(const ComputeShader* s);
const VertexShader* find_vertex_shader(const std::string& name);     // nullptr if unknown
const FragmentShader* find_fragment_shader(const std::string& name);
const ComputeShader* find_compute_shader(const std::string& name);

enum class AttribFormat : uint8_t { Float1, Float2, Float3, Float4 };

struct VertexAttribute {
  ResourceId buffer = kNoResource;  // kNoResource: attribute reads (0,0,0,1)
  uint32_t offset_bytes = 0;
  uint32_t stride_bytes = 0;
  AttribFormat format = AttribFormat::Float3;
  bool per_instance = false;
};

struct PipelineState {
  const VertexShader* vs = nullptr;
  const FragmentShader* fs = nullptr;   // nullptr: depth-only
  RasterState raster;
  DepthStencilState depth_stencil;
  BlendTarget blend[kMaxColorTargets];
  glm::vec4 blend_constant{0.0f};
};

// A draw's scissor rectangle: pixels [x0, x1) x [y0, y1) of the render area (Vulkan's scissor test, with
// the render area folded in). The default bounds nothing.
struct ScissorRect {
  uint32_t x0 = 0, y0 = 0, x1 = 0xFFFFFFFFu, y1 = 0xFFFFFFFFu;
  bool unbounded() const { return x0 == 0 && y0 == 0 && x1 == 0xFFFFFFFFu && y1 == 0xFFFFFFFFu; }
};

struct DrawCommand {
  PipelineState pipeline;
  VertexAttribute attributes[kMaxVertexAttributes];
  ResourceId index_buffer = kNoResource;  // uint32 indices; kNoResource = non-indexed
  uint32_t first_index = 0;
  uint32_t count = 0;                     // indices (or vertices when non-indexed)
  uint32_t instance_count = 1;
  Bindings bindings;
  std::string label;                      // for progress and errors
  ScissorRect scissor;                    // traces: a bounded one makes the command DrawScissored
};

struct DispatchCommand {
  const ComputeShader* cs = nullptr;
  glm::uvec3 groups{1};
  Bindings bindings;
  ResourceId rw_buffers[kMaxBufferBindings];
  ResourceId rw_textures[kMaxTextureBindings];
  DispatchCommand() {
    for (auto& b : rw_buffers) b = kNoResource;
    for (auto& t : rw_textures) t = kNoResource;
  }
};

}  // namespace tessera
