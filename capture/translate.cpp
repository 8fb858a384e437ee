#include "capture/translate.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <set>
#include <unistd.h>

namespace tessera::capture {

namespace {

// Tessera's format for a Vulkan one and its bytes per texel. `bgra`: red and blue are swapped in memory
// (the presented reference is stored as RGBA8 bytes). D32_SFLOAT_S8_UINT keeps its depth only.
struct FormatMap {
  Format format;
  uint32_t vk_bytes;
  bool bgra;
};
bool map_format(VkFormat f, FormatMap& m) {
  switch (f) {
    case VK_FORMAT_R8G8B8A8_UNORM: m = {Format::RGBA8, 4, false}; return true;
    case VK_FORMAT_R8G8B8A8_SRGB: m = {Format::RGBA8_SRGB, 4, false}; return true;
    case VK_FORMAT_B8G8R8A8_UNORM: m = {Format::BGRA8, 4, true}; return true;
    case VK_FORMAT_B8G8R8A8_SRGB: m = {Format::BGRA8_SRGB, 4, true}; return true;
    case VK_FORMAT_R8_UNORM: m = {Format::R8, 1, false}; return true;
    case VK_FORMAT_R8G8_UNORM: m = {Format::RG8, 2, false}; return true;
    case VK_FORMAT_A2B10G10R10_UNORM_PACK32: m = {Format::RGB10A2, 4, false}; return true;
    case VK_FORMAT_B10G11R11_UFLOAT_PACK32: m = {Format::R11G11B10F, 4, false}; return true;
    case VK_FORMAT_R16_SFLOAT: m = {Format::R16F, 2, false}; return true;
    case VK_FORMAT_R16G16_SFLOAT: m = {Format::RG16F, 4, false}; return true;
    case VK_FORMAT_R16G16B16A16_SFLOAT: m = {Format::RGBA16F, 8, false}; return true;
    case VK_FORMAT_R32_SFLOAT: m = {Format::R32F, 4, false}; return true;
    case VK_FORMAT_R32G32_SFLOAT: m = {Format::RG32F, 8, false}; return true;
    case VK_FORMAT_R32G32B32A32_SFLOAT: m = {Format::RGBA32F, 16, false}; return true;
    case VK_FORMAT_D32_SFLOAT: m = {Format::D32F, 4, false}; return true;
    case VK_FORMAT_D16_UNORM: m = {Format::D16, 2, false}; return true;
    case VK_FORMAT_X8_D24_UNORM_PACK32:
    case VK_FORMAT_D24_UNORM_S8_UINT: m = {Format::D24S8, 4, false}; return true;
    case VK_FORMAT_D32_SFLOAT_S8_UINT: m = {Format::D32F, 4, false}; return true;
    default: return false;
  }
}

// A vertex attribute format: its components, bytes per component and how a component becomes a float.
struct VertexFormat {
  enum Kind { Float, Unorm, Snorm, Uint, Sint } kind = Float;  // USCALED / SSCALED read as Uint / Sint
  uint32_t comps = 0, bytes = 4;
  // Packed 32-bit formats: A2B10G10R10 (R in bits 0-9, G 10-19, B 20-29, A 30-31) or, with `bgr`,
  // A2R10G10B10 (B in bits 0-9, R in 20-29). `bytes` is then the whole attribute's 4.
  bool packed = false, bgr = false;
  uint32_t attribute_bytes() const { return packed ? 4 : comps * bytes; }
  // Component k of the attribute at p.
  float component(const uint8_t* p, uint32_t k) const {
    if (!packed) return to_float(p + k * bytes);
    uint32_t u;
    std::memcpy(&u, p, 4);
    const uint32_t at = k == 3 ? 30 : bgr ? 20 - 10 * k : 10 * k, bits = k == 3 ? 2 : 10;
    const uint32_t code = (u >> at) & ((1u << bits) - 1);
    const int64_t sv = int64_t(code ^ (1u << (bits - 1))) - (int64_t(1) << (bits - 1));
    switch (kind) {
      case Unorm: return float(double(code) / double((1u << bits) - 1));
      case Snorm: return std::max(-1.0f, float(double(sv) / double((int64_t(1) << (bits - 1)) - 1)));
      case Uint: return float(code);
      default: return float(sv);
    }
  }
  float to_float(const uint8_t* p) const {
    uint32_t u = 0;
    std::memcpy(&u, p, bytes);
    const uint32_t bits = bytes * 8;
    const int64_t s = bits == 32 ? int64_t(int32_t(u)) : (int64_t(u) ^ (int64_t(1) << (bits - 1))) - (int64_t(1) << (bits - 1));
    switch (kind) {
      case Float: return std::bit_cast<float>(u);
      case Unorm: return float(double(u) / double((uint64_t(1) << bits) - 1));
      case Snorm: return std::max(-1.0f, float(double(s) / double((int64_t(1) << (bits - 1)) - 1)));  // Vulkan: -2^(b-1) clamps to -1
      case Uint: return float(u);
      default: return float(s);
    }
  }
};
bool vertex_format(VkFormat f, VertexFormat& v) {
  switch (f) {
    case VK_FORMAT_R32_SFLOAT: v = {VertexFormat::Float, 1, 4}; return true;
    case VK_FORMAT_R32G32_SFLOAT: v = {VertexFormat::Float, 2, 4}; return true;
    case VK_FORMAT_R32G32B32_SFLOAT: v = {VertexFormat::Float, 3, 4}; return true;
    case VK_FORMAT_R32G32B32A32_SFLOAT: v = {VertexFormat::Float, 4, 4}; return true;
    default: break;
  }
  // The 8/16/32-bit integer and normalised families: each component count has UNORM, SNORM, USCALED,
  // SSCALED, UINT, SINT, then SRGB (8-bit) or SFLOAT (16-bit), in that order (vulkan_core.h).
  auto family = [&](int first, int per, uint32_t bytes, uint32_t comps) {
    const int o = int(f) - first;
    if (o < 0 || o >= per) return false;
    const int c = int(comps) - 1;
    static const VertexFormat::Kind kinds[6] = {VertexFormat::Unorm, VertexFormat::Snorm, VertexFormat::Uint, VertexFormat::Sint,
                                                VertexFormat::Uint, VertexFormat::Sint};
    if (o >= 6) return false;  // SRGB / SFLOAT: not here
    v = {kinds[o], uint32_t(c + 1), bytes};
    return true;
  };
  // 8-bit: R8 (9), R8G8 (16), R8G8B8 (23), R8G8B8A8 (37; B8G8R8 sits between); 16-bit: 70 + 7 per count.
  const int base8[4] = {VK_FORMAT_R8_UNORM, VK_FORMAT_R8G8_UNORM, VK_FORMAT_R8G8B8_UNORM, VK_FORMAT_R8G8B8A8_UNORM};
  for (uint32_t c = 0; c < 4; ++c)
    if (family(base8[c], 7, 1, c + 1) || family(VK_FORMAT_R16_UNORM + 7 * int(c), 7, 2, c + 1)) return true;
  // A8B8G8R8 packed (51-56) is R8G8B8A8's bytes on a little-endian host.
  if (f >= VK_FORMAT_A8B8G8R8_UNORM_PACK32 && f <= VK_FORMAT_A8B8G8R8_SINT_PACK32)
    return vertex_format(VkFormat(int(VK_FORMAT_R8G8B8A8_UNORM) + (int(f) - int(VK_FORMAT_A8B8G8R8_UNORM_PACK32))), v);
  // Packed: A2R10G10B10 (58-63) and A2B10G10R10 (64-69), each UNORM, SNORM, USCALED, SSCALED, UINT, SINT.
  if (f >= VK_FORMAT_A2R10G10B10_UNORM_PACK32 && f <= VK_FORMAT_A2B10G10R10_SINT_PACK32) {
    static const VertexFormat::Kind kinds[6] = {VertexFormat::Unorm, VertexFormat::Snorm, VertexFormat::Uint, VertexFormat::Sint,
                                                VertexFormat::Uint, VertexFormat::Sint};
    const int o = int(f) - int(VK_FORMAT_A2R10G10B10_UNORM_PACK32);
    v = {kinds[o % 6], 4, 4, true, o < 6};
    return true;
  }
  // 32-bit: UINT, SINT, SFLOAT per component count.
  const int k = int(f) - int(VK_FORMAT_R32_UINT);
  if (k >= 0 && k < 12 && k % 3 != 2) {
    v = {k % 3 == 0 ? VertexFormat::Uint : VertexFormat::Sint, uint32_t(k / 3 + 1), 4};
    return true;
  }
  return false;
}

SamplerDesc to_sampler(const VkSamplerCreateInfo& s) {
  SamplerDesc d;
  d.mag = s.magFilter == VK_FILTER_NEAREST ? Filter::Nearest : Filter::Linear;
  d.min = s.minFilter == VK_FILTER_NEAREST ? Filter::Nearest : Filter::Linear;
  d.mip = s.mipmapMode == VK_SAMPLER_MIPMAP_MODE_NEAREST ? MipFilter::Nearest : MipFilter::Linear;
  auto wrap = [](VkSamplerAddressMode m) {
    // Clamp-to-border has no Tessera equivalent yet; edge clamping is the closest.
    if (m == VK_SAMPLER_ADDRESS_MODE_REPEAT) return Wrap::Repeat;
    if (m == VK_SAMPLER_ADDRESS_MODE_MIRRORED_REPEAT) return Wrap::MirroredRepeat;
    return Wrap::ClampToEdge;
  };
  d.wrap_u = wrap(s.addressModeU);
  d.wrap_v = wrap(s.addressModeV);
  d.wrap_w = wrap(s.addressModeW);
  d.max_anisotropy = s.anisotropyEnable ? std::max(1.0f, s.maxAnisotropy) : 1.0f;
  d.lod_bias = s.mipLodBias;
  d.min_lod = s.minLod;
  d.max_lod = s.maxLod;
  return d;
}

std::string hex64(uint64_t v) {
  char s[20];
  std::snprintf(s, sizeof s, "%016llx", (unsigned long long)v);
  return s;
}

// Shader objects that only carry a name into the trace (the replay runs the registered SPIR-V ones).
struct NamedVS final : VertexShader {
  std::string n;
  const char* name() const override { return n.c_str(); }
  int varying_count() const override { return 0; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput&, VertexOutput&) const override {}
};
struct NamedCS final : ComputeShader {
  std::string n;
  const char* name() const override { return n.c_str(); }
  glm::uvec3 local_size() const override { return {1, 1, 1}; }
  ShaderCost cost() const override { return {}; }
  void run_group(ComputeContext&) const override {}
};
struct NamedFS final : FragmentShader {
  std::string n;
  const char* name() const override { return n.c_str(); }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad&) const override {}
};

struct ImageInfo {
  VkImageCreateInfo ci{};
  bool swapchain = false;
  uint32_t serial = 0;
  VkImageLayout layout = VK_IMAGE_LAYOUT_UNDEFINED;
};
struct ViewInfo {
  VkImage image;
  uint32_t level, layer;
};
struct Descriptor {
  VkDescriptorType type{};
  VkBuffer buffer = VK_NULL_HANDLE;
  VkDeviceSize offset = 0, range = 0;
  VkImageView view = VK_NULL_HANDLE;
  VkSampler sampler = VK_NULL_HANDLE;
  VkImageLayout layout = VK_IMAGE_LAYOUT_UNDEFINED;
};
struct SetLayout {
  std::vector<VkDescriptorSetLayoutBinding> bindings;  // sorted by binding
  std::map<uint32_t, std::vector<VkSampler>> immutable;
};
struct SetInfo {
  VkDescriptorSetLayout layout;
  std::map<uint32_t, std::vector<Descriptor>> bindings;
};
struct PipelineLayout {
  std::vector<VkDescriptorSetLayout> sets;
  uint32_t push_bytes = 0;
};
// A Tessera binding slot of a pipeline: which descriptor fills it.
struct Slot {
  uint32_t set, binding, element;
  bool dynamic;
  bool storage = false;  // a storage buffer (compute: written through the dispatch's rw_buffers)
};
struct Stage {
  uint32_t stage;  // 0 vertex, 1 fragment, 2 compute
  std::string name, entry, interface;
  std::vector<uint8_t> spirv;
};
struct Pipeline {
  std::vector<Stage> stages;
  std::vector<VkVertexInputBindingDescription> vbindings;
  std::vector<VkVertexInputAttributeDescription> vattributes;
  VkPrimitiveTopology topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
  bool primitive_restart = false;
  PipelineState state;  // shaders filled at draw time
  bool dynamic_viewport = false;
  VkViewport viewport{};
  bool dynamic_scissor = false, has_scissor = false;  // has_scissor: the viewport state's static scissor
  VkRect2D scissor{};
  VkPipelineLayout layout = VK_NULL_HANDLE;
  std::vector<Slot> buffer_slots, texture_slots, image_slots;  // image_slots: storage images
  bool compute = false;
  uint32_t header_bytes = kDrawHeaderBytes;  // kInstanceHeaderBytes when the vertex shader reads gl_InstanceIndex
};

// Whether a SPIR-V module decorates a variable BuiltIn InstanceIndex (OpDecorate id BuiltIn 43).
bool uses_instance_index(const std::vector<uint8_t>& spirv) {
  const size_t n = spirv.size() / 4;
  auto word = [&](size_t i) {
    uint32_t w;
    std::memcpy(&w, spirv.data() + 4 * i, 4);
    return w;
  };
  for (size_t i = 5; i < n;) {
    const uint32_t w = word(i), count = w >> 16;
    if (count == 0) break;
    if ((w & 0xFFFFu) == 71 && count == 4 && i + 3 < n && word(i + 2) == 11 && word(i + 3) == 43) return true;
    i += count;
  }
  return false;
}
struct RenderPass {
  std::vector<VkAttachmentDescription> attachments;
  struct Sub {
    std::vector<VkAttachmentReference> colors, resolves, inputs;
    int depth = -1;
  };
  std::vector<Sub> subpasses;
};
struct Framebuffer {
  std::vector<VkImageView> views;
  uint32_t width, height;
};
struct Swapchain {
  VkSwapchainCreateInfoKHR ci{};
  std::vector<VkImage> images;
};

// The draw state a command buffer walk carries.
struct WalkState {
  VkPipeline pipeline = VK_NULL_HANDLE;
  std::map<uint32_t, VkDescriptorSet> sets;
  std::map<uint32_t, std::vector<uint32_t>> dynamic_offsets;
  std::vector<uint8_t> push = std::vector<uint8_t>(256, 0);
  std::map<uint32_t, std::pair<VkBuffer, VkDeviceSize>> vertex_buffers;
  OpBindIndexBuffer index{VK_NULL_HANDLE, 0, VK_INDEX_TYPE_UINT32};
  bool have_viewport = false;
  VkViewport viewport{};
  bool have_scissor = false;
  VkRect2D scissor{};
  bool in_pass = false, in_compute = false;
  uint32_t pass_w = 0, pass_h = 0;
  VkRect2D area{};  // the render area
  // The compute bind point's state (vkCmdBindPipeline / vkCmdBindDescriptorSets with COMPUTE).
  VkPipeline compute_pipeline = VK_NULL_HANDLE;
  std::map<uint32_t, VkDescriptorSet> compute_sets;
  std::map<uint32_t, std::vector<uint32_t>> compute_dynamic_offsets;
  // Images whose layout the end of the pass sets.
  std::vector<std::pair<VkImage, VkImageLayout>> final_layouts;
};

}  // namespace

struct Translator::Impl {
  std::string app, device;
  // The capture request.
  bool enabled = false;
  uint32_t first = 0, last = 0;
  std::string out_path;
  uint32_t frame = 1;  // the application's current frame, counted from 1 by presents
  bool abandoned = false;

  // Application objects.
  std::unordered_map<VkBuffer, VkBufferCreateInfo> buffers;
  std::unordered_map<VkImage, ImageInfo> images;
  std::unordered_map<VkImageView, ViewInfo> views;
  std::unordered_map<VkSampler, VkSamplerCreateInfo> samplers;
  std::unordered_map<VkShaderModule, std::vector<uint8_t>> modules;
  std::unordered_map<VkPipeline, Pipeline> pipelines;
  std::unordered_map<VkPipelineLayout, PipelineLayout> pipeline_layouts;
  std::unordered_map<VkDescriptorSetLayout, SetLayout> set_layouts;
  std::unordered_map<VkDescriptorSet, SetInfo> sets;
  std::unordered_map<VkRenderPass, RenderPass> passes;
  std::unordered_map<VkFramebuffer, Framebuffer> framebuffers;
  std::unordered_map<VkSwapchainKHR, Swapchain> swapchains;
  std::unordered_map<VkCommandBuffer, std::vector<Op>> cbs;
  uint32_t image_serial = 0;

  // The trace being written and what it holds so far.
  std::unique_ptr<trace::TraceRecorder> rec;
  std::string tmp_path;
  ResourceId next_id = 0;
  uint32_t trace_frame = 0;
  bool frame_open = false;
  uint32_t width = 0, height = 0, pass_serial = 0, draw_serial = 0;
  std::unordered_map<VkImage, ResourceId> tex_ids;
  std::unordered_map<VkBuffer, ResourceId> buf_ids;
  std::set<VkImage> defined;  // contents known to the trace (uploaded or rendered)
  std::unordered_map<VkBuffer, uint64_t> uploaded_hash;
  std::unordered_map<VkBuffer, std::vector<uint8_t>> contents;  // as last read this submit
  std::set<VkBuffer> read_this_submit;
  // Buffers a replayed command wrote (a dispatch's storage buffer, a transfer's destination): the trace
  // holds their contents from then on, so later submissions do not read them back from the driver.
  std::set<VkBuffer> written_by_trace;
  bool waited = false;
  bool have_swapchain = false;
  VkImage last_color = VK_NULL_HANDLE;  // the last render pass's first colour target (its resolve if any)
  std::set<std::string> modules_written;
  std::map<std::string, std::unique_ptr<NamedVS>> named_vs;
  std::map<std::string, std::unique_ptr<NamedFS>> named_fs;
  std::map<std::string, std::unique_ptr<NamedCS>> named_cs;

  // The binding slots of a pipeline layout (uniform/storage buffers, sampled images, storage images,
  // each numbered in (set, binding, element) order) and the interface JSON the SPIR-V modules get.
  std::string layout_slots(VkPipelineLayout layout, Pipeline& P) {
    const uint32_t header_bytes = P.header_bytes;
    std::string buffers_json = "[", textures_json = "[", images_json = "[";
    auto li = pipeline_layouts.find(layout);
    if (li != pipeline_layouts.end())
      for (uint32_t set = 0; set < li->second.sets.size(); ++set) {
        const SetLayout& L = set_layouts[li->second.sets[set]];
        for (const auto& b : L.bindings)
          for (uint32_t e = 0; e < b.descriptorCount; ++e) {
            const std::string entry = "[" + std::to_string(set) + "," + std::to_string(b.binding) + "," + std::to_string(e) + "]";
            switch (b.descriptorType) {
              case VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER:
              case VK_DESCRIPTOR_TYPE_STORAGE_BUFFER:
              case VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER_DYNAMIC:
              case VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC:
                P.buffer_slots.push_back({set, b.binding, e, b.descriptorType == VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER_DYNAMIC || b.descriptorType == VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC,
                                          b.descriptorType == VK_DESCRIPTOR_TYPE_STORAGE_BUFFER || b.descriptorType == VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC});
                buffers_json += (buffers_json.size() > 1 ? "," : "") + entry;
                break;
              case VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER:
              case VK_DESCRIPTOR_TYPE_SAMPLED_IMAGE:
                P.texture_slots.push_back({set, b.binding, e, false});
                textures_json += (textures_json.size() > 1 ? "," : "") + entry;
                break;
              case VK_DESCRIPTOR_TYPE_STORAGE_IMAGE:
                P.image_slots.push_back({set, b.binding, e, false});
                images_json += (images_json.size() > 1 ? "," : "") + entry;
                break;
              default: break;
            }
          }
      }
    // "images" only when there are some, so the names of earlier captures' shaders stay the same.
    return "{\"header_bytes\":" + std::to_string(header_bytes) + ",\"buffers\":" + buffers_json + "],\"textures\":" + textures_json + "]" +
           (P.image_slots.empty() ? std::string() : ",\"images\":" + images_json + "]") + "}";
  }
  Stage make_stage(uint32_t stage, const char* entry, const std::string& interface, VkShaderModule module) {
    Stage st;
    st.stage = stage;
    st.entry = entry;
    st.interface = interface;
    auto m = modules.find(module);
    if (m != modules.end()) st.spirv = m->second;
    std::vector<uint8_t> k = st.spirv;
    const std::string extra = st.entry + "|" + st.interface + "|" + std::to_string(st.stage);
    k.insert(k.end(), extra.begin(), extra.end());
    st.name = "spirv." + hex64(trace::content_hash(k.data(), k.size()));
    return st;
  }

  bool capturing() const { return enabled && !abandoned && frame >= first && frame <= last; }

  void begin_trace() {
    if (rec) return;
    tmp_path = out_path + ".tmp-" + std::to_string(::getpid());
    rec = std::make_unique<trace::TraceRecorder>(tmp_path);
  }
  void open_frame() {
    begin_trace();
    if (frame_open) return;
    rec->record(trace::FrameBeginCmd{trace_frame, float(trace_frame) / 60.0f, {}});
    frame_open = true;
  }

  ResourceId tex_id(VkImage img) {
    auto it = tex_ids.find(img);
    if (it != tex_ids.end()) return it->second;
    auto ii = images.find(img);
    if (ii == images.end()) throw CaptureError("an image the layer never saw created");
    const VkImageCreateInfo& ci = ii->second.ci;
    FormatMap fm;
    if (!map_format(ci.format, fm)) throw CaptureError("image format " + std::to_string(int(ci.format)) + " is not supported yet");
    TextureDesc d;
    d.name = (ii->second.swapchain ? "swapchain" : "image") + std::to_string(ii->second.serial);
    d.format = fm.format;
    d.width = ci.extent.width;
    d.height = ci.extent.height;
    d.mip_levels = ci.mipLevels;
    d.layers = ci.arrayLayers;
    d.samples = uint32_t(ci.samples);
    d.cube = (ci.flags & VK_IMAGE_CREATE_CUBE_COMPATIBLE_BIT) && ci.arrayLayers % 6 == 0;
    d.depth = ci.imageType == VK_IMAGE_TYPE_3D ? ci.extent.depth : 1;
    const ResourceId id = next_id++;
    rec->record(trace::CreateTextureCmd{{id}, d});
    tex_ids[img] = id;
    return id;
  }
  ResourceId new_texture(const std::string& name, Format f, uint32_t w, uint32_t h) {
    TextureDesc d;
    d.name = name;
    d.format = f;
    d.width = w;
    d.height = h;
    const ResourceId id = next_id++;
    rec->record(trace::CreateTextureCmd{{id}, d});
    return id;
  }
  ResourceId new_buffer(const std::string& name, const std::vector<uint8_t>& bytes) {
    const ResourceId id = next_id++;
    rec->record(trace::CreateBufferCmd{{id}, name, bytes.size()});
    rec->record(trace::UploadBufferCmd{{id}, 0, trace::Blob{bytes.data(), bytes.size()}});
    return id;
  }

  void wait(DriverAccess& drv) {
    if (!waited) drv.wait_idle();
    waited = true;
  }

  // The image's contents go into the trace the first time a captured command reads them.
  void ensure_image(VkImage img, VkImageLayout layout, DriverAccess& drv) {
    const ResourceId id = tex_id(img);
    if (defined.count(img)) return;
    defined.insert(img);
    ImageInfo& ii = images[img];
    FormatMap fm;
    map_format(ii.ci.format, fm);
    if (is_depth_stencil(fm.format) || ii.ci.samples != VK_SAMPLE_COUNT_1_BIT) return;  // starts cleared
    if (ii.layout != VK_IMAGE_LAYOUT_UNDEFINED) layout = ii.layout;
    if (layout == VK_IMAGE_LAYOUT_UNDEFINED) return;  // no contents to read
    wait(drv);
    const uint32_t depth = ii.ci.imageType == VK_IMAGE_TYPE_3D ? ii.ci.extent.depth : 1;
    if (depth > 1) throw CaptureError("3D image contents are not captured yet");
    for (uint32_t level = 0; level < ii.ci.mipLevels; ++level)
      for (uint32_t layer = 0; layer < ii.ci.arrayLayers; ++layer) {
        const uint32_t w = std::max(1u, ii.ci.extent.width >> level), h = std::max(1u, ii.ci.extent.height >> level);
        std::vector<uint8_t> px = drv.image(img, layout, VK_IMAGE_ASPECT_COLOR_BIT, level, layer, w, h, fm.vk_bytes);
        rec->record(trace::UploadTextureCmd{{id}, level, layer, trace::Blob{px.data(), px.size()}});
      }
  }

  // A buffer's contents as the submission will read them; uploaded again when the host changed them.
  ResourceId ensure_buffer(VkBuffer b, DriverAccess& drv) {
    auto bi = buffers.find(b);
    if (bi == buffers.end()) throw CaptureError("a buffer the layer never saw created");
    ResourceId id;
    auto it = buf_ids.find(b);
    if (it == buf_ids.end()) {
      id = next_id++;
      rec->record(trace::CreateBufferCmd{{id}, "buffer" + std::to_string(buf_ids.size()), bi->second.size});
      buf_ids[b] = id;
    } else {
      id = it->second;
    }
    if (read_this_submit.insert(b).second && !written_by_trace.count(b)) {
      wait(drv);
      std::vector<uint8_t>& c = contents[b];
      c = drv.buffer(b, 0, bi->second.size);
      const uint64_t h = trace::content_hash(c.data(), c.size());
      auto u = uploaded_hash.find(b);
      if (u == uploaded_hash.end() || u->second != h) {
        rec->record(trace::UploadBufferCmd{{id}, 0, trace::Blob{c.data(), c.size()}});
        uploaded_hash[b] = h;
      }
    }
    return id;
  }

  const VertexShader* vs_named(const std::string& n) {
    auto& p = named_vs[n];
    if (!p) p = std::make_unique<NamedVS>(), p->n = n;
    return p.get();
  }
  const FragmentShader* fs_named(const std::string& n) {
    auto& p = named_fs[n];
    if (!p) p = std::make_unique<NamedFS>(), p->n = n;
    return p.get();
  }

  void begin_pass(const OpBeginRenderPass& op, WalkState& st, DriverAccess& drv) {
    auto pi = passes.find(op.pass);
    auto fi = framebuffers.find(op.framebuffer);
    if (pi == passes.end() || fi == framebuffers.end()) throw CaptureError("render pass or framebuffer unknown to the layer");
    const RenderPass& rp = pi->second;
    const Framebuffer& fb = fi->second;
    std::vector<bool> is_resolve(rp.attachments.size(), false);
    for (const auto& s : rp.subpasses)
      for (const auto& r : s.resolves)
        if (r.attachment != VK_ATTACHMENT_UNUSED) is_resolve[r.attachment] = true;
    RenderPassDesc d;
    d.name = "vk_pass" + std::to_string(pass_serial++);
    std::vector<int> index(rp.attachments.size(), -1);
    for (size_t a = 0; a < rp.attachments.size(); ++a) {
      if (is_resolve[a]) continue;
      const VkAttachmentDescription& ad = rp.attachments[a];
      const ViewInfo& v = views.at(fb.views[a]);
      AttachmentDesc at;
      FormatMap fm;
      if (!map_format(ad.format, fm)) throw CaptureError("attachment format " + std::to_string(int(ad.format)) + " is not supported yet");
      const bool depth = is_depth_stencil(fm.format);
      at.name = (depth ? "depth" : "color") + std::to_string(a);
      at.texture = tex_id(v.image);
      at.level = v.level;
      at.layer = v.layer;
      at.load = ad.loadOp == VK_ATTACHMENT_LOAD_OP_CLEAR ? LoadOp::Clear
                : ad.loadOp == VK_ATTACHMENT_LOAD_OP_DONT_CARE ? LoadOp::DontCare : LoadOp::Load;
      at.store = ad.storeOp == VK_ATTACHMENT_STORE_OP_STORE ? StoreOp::Store : StoreOp::DontCare;
      if (a < op.clears.size()) {
        const VkClearValue& c = op.clears[a];
        if (depth) at.clear_depth = c.depthStencil.depth, at.clear_stencil = uint8_t(c.depthStencil.stencil);
        else at.clear_color = glm::vec4(c.color.float32[0], c.color.float32[1], c.color.float32[2], c.color.float32[3]);
      }
      at.transient = images[v.image].ci.usage & VK_IMAGE_USAGE_TRANSIENT_ATTACHMENT_BIT;
      if (at.load == LoadOp::Load) ensure_image(v.image, ad.initialLayout, drv);
      defined.insert(v.image);
      st.final_layouts.push_back({v.image, ad.finalLayout});
      index[a] = int(d.attachments.size());
      d.attachments.push_back(at);
    }
    for (const auto& s : rp.subpasses) {
      SubpassDesc sd;
      for (size_t c = 0; c < s.colors.size(); ++c) {
        if (s.colors[c].attachment == VK_ATTACHMENT_UNUSED) continue;
        sd.colors.push_back(index[s.colors[c].attachment]);
        if (c < s.resolves.size() && s.resolves[c].attachment != VK_ATTACHMENT_UNUSED) {
          const VkImage r = views.at(fb.views[s.resolves[c].attachment]).image;
          d.attachments[size_t(index[s.colors[c].attachment])].resolve_to = tex_id(r);
          defined.insert(r);
          st.final_layouts.push_back({r, rp.attachments[s.resolves[c].attachment].finalLayout});
        }
      }
      if (!sd.colors.empty()) {
        const AttachmentDesc& c0 = d.attachments[size_t(sd.colors[0])];
        last_color = views.at(fb.views[s.colors[0].attachment]).image;
        if (c0.resolve_to != kNoResource && !s.resolves.empty() && s.resolves[0].attachment != VK_ATTACHMENT_UNUSED)
          last_color = views.at(fb.views[s.resolves[0].attachment]).image;
      }
      if (s.depth >= 0) sd.depth_stencil = index[size_t(s.depth)];
      for (const auto& in : s.inputs)
        if (in.attachment != VK_ATTACHMENT_UNUSED) sd.inputs.push_back(index[in.attachment]);
      d.subpasses.push_back(sd);
    }
    d.width = fb.width;
    d.height = fb.height;
    st.in_pass = true;
    st.pass_w = fb.width;
    st.pass_h = fb.height;
    st.area = op.area;
    rec->record(trace::BeginRenderPassCmd{d});
  }

  void begin_rendering(const OpBeginRendering& op, WalkState& st, DriverAccess& drv) {
    RenderPassDesc d;
    d.name = "vk_pass" + std::to_string(pass_serial++);
    SubpassDesc sd;
    auto add = [&](const VkRenderingAttachmentInfo& r, bool depth, int n) {
      const ViewInfo& v = views.at(r.imageView);
      AttachmentDesc at;
      at.name = (depth ? "depth" : "color") + std::to_string(n);
      at.texture = tex_id(v.image);
      at.level = v.level;
      at.layer = v.layer;
      at.load = r.loadOp == VK_ATTACHMENT_LOAD_OP_CLEAR ? LoadOp::Clear
                : r.loadOp == VK_ATTACHMENT_LOAD_OP_DONT_CARE ? LoadOp::DontCare : LoadOp::Load;
      at.store = r.storeOp == VK_ATTACHMENT_STORE_OP_STORE ? StoreOp::Store : StoreOp::DontCare;
      if (depth) at.clear_depth = r.clearValue.depthStencil.depth;
      else at.clear_color = glm::vec4(r.clearValue.color.float32[0], r.clearValue.color.float32[1], r.clearValue.color.float32[2], r.clearValue.color.float32[3]);
      if (at.load == LoadOp::Load) ensure_image(v.image, r.imageLayout, drv);
      defined.insert(v.image);
      if (r.resolveImageView != VK_NULL_HANDLE) {
        const VkImage ri = views.at(r.resolveImageView).image;
        at.resolve_to = tex_id(ri);
        defined.insert(ri);
      }
      d.attachments.push_back(at);
      return int(d.attachments.size() - 1);
    };
    for (size_t c = 0; c < op.colors.size(); ++c)
      if (op.colors[c].imageView != VK_NULL_HANDLE) sd.colors.push_back(add(op.colors[c], false, int(c)));
    if (!op.colors.empty() && op.colors[0].imageView != VK_NULL_HANDLE)
      last_color = views.at(op.colors[0].resolveImageView != VK_NULL_HANDLE ? op.colors[0].resolveImageView : op.colors[0].imageView).image;
    if (op.has_depth) sd.depth_stencil = add(op.depth, true, 0);
    d.subpasses.push_back(sd);
    d.width = op.width;
    d.height = op.height;
    st.in_pass = true;
    st.pass_w = op.width;
    st.pass_h = op.height;
    st.area = op.area;
    rec->record(trace::BeginRenderPassCmd{d});
  }

  const Descriptor& descriptor(const WalkState& st, const Slot& s) {
    auto si = st.sets.find(s.set);
    if (si == st.sets.end()) throw CaptureError("draw without descriptor set " + std::to_string(s.set));
    const SetInfo& set = sets.at(si->second);
    auto bi = set.bindings.find(s.binding);
    if (bi == set.bindings.end() || s.element >= bi->second.size())
      throw CaptureError("descriptor set " + std::to_string(s.set) + " binding " + std::to_string(s.binding) + " never written");
    return bi->second[s.element];
  }

  void draw(const OpDraw& op, WalkState& st, DriverAccess& drv) {
    auto pit = pipelines.find(st.pipeline);
    if (pit == pipelines.end()) throw CaptureError("draw without a graphics pipeline");
    const Pipeline& P = pit->second;
    const bool strip = P.topology == VK_PRIMITIVE_TOPOLOGY_TRIANGLE_STRIP, fan = P.topology == VK_PRIMITIVE_TOPOLOGY_TRIANGLE_FAN;
    if (P.topology != VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST && !strip && !fan)
      throw CaptureError("primitive topology " + std::to_string(int(P.topology)) + " is not supported yet (triangle lists, strips and fans)");
    // Indirect draws: their arguments as the driver holds them at submit.
    std::vector<OpDraw> draws;
    if (op.indirect != VK_NULL_HANDLE) {
      wait(drv);
      for (uint32_t i = 0; i < op.draw_count; ++i) {
        std::vector<uint8_t> a = drv.buffer(op.indirect, op.indirect_offset + uint64_t(i) * op.stride, op.indexed ? 20 : 16);
        uint32_t w[5] = {};
        std::memcpy(w, a.data(), a.size());
        OpDraw d = op;
        d.indirect = VK_NULL_HANDLE;
        d.count = w[0];
        d.instances = w[1];
        d.first = w[2];
        d.vertex_offset = op.indexed ? int32_t(w[3]) : 0;
        d.first_instance = op.indexed ? w[4] : w[3];
        draws.push_back(d);
      }
    } else {
      draws.push_back(op);
    }
    for (const OpDraw& dr : draws) {
      DrawCommand dc;
      dc.pipeline = P.state;
      for (const Stage& s : P.stages) {
        if (modules_written.insert(s.name).second)
          rec->record(trace::ShaderModuleCmd{s.name, s.stage, s.entry, s.interface, trace::Blob{s.spirv.data(), s.spirv.size()}});
        if (s.stage == 0) dc.pipeline.vs = vs_named(s.name);
        if (s.stage == 1) dc.pipeline.fs = fs_named(s.name);
      }
      if (!dc.pipeline.vs) throw CaptureError("pipeline without a vertex shader");
      // The draw header, then the push constants.
      std::vector<uint8_t> u(P.header_bytes, 0);
      if (P.header_bytes >= kInstanceHeaderBytes) std::memcpy(u.data() + 64, &dr.first_instance, 4);
      const VkViewport vp = P.dynamic_viewport ? st.viewport : P.viewport;
      float hf[8] = {vp.x, vp.y, vp.width, vp.height, vp.minDepth, vp.maxDepth, float(st.pass_w), float(st.pass_h)};
      std::memcpy(u.data(), hf, sizeof hf);
      uint32_t offsets[kMaxBufferBindings] = {};
      if (P.buffer_slots.size() > size_t(kMaxBufferBindings)) throw CaptureError("more than 8 buffer descriptors in a pipeline");
      if (P.texture_slots.size() > size_t(kMaxTextureBindings)) throw CaptureError("more than 16 texture descriptors in a pipeline");
      for (size_t k = 0; k < P.buffer_slots.size(); ++k) {
        const Slot& s = P.buffer_slots[k];
        const Descriptor& d = descriptor(st, s);
        dc.bindings.buffers[k] = ensure_buffer(d.buffer, drv);
        uint64_t off = d.offset;
        if (s.dynamic) {
          // Dynamic offsets apply in binding order of the set's dynamic descriptors.
          const SetLayout& L = set_layouts.at(sets.at(st.sets.at(s.set)).layout);
          uint32_t n = 0;
          for (const auto& b : L.bindings) {
            if (b.descriptorType != VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER_DYNAMIC && b.descriptorType != VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC) continue;
            if (b.binding == s.binding) {
              n += s.element;
              break;
            }
            n += b.descriptorCount;
          }
          const auto& dyn = st.dynamic_offsets[s.set];
          if (n < dyn.size()) off += dyn[n];
        }
        offsets[k] = uint32_t(off);
      }
      std::memcpy(u.data() + 32, offsets, sizeof offsets);
      const PipelineLayout& PL = pipeline_layouts.at(P.layout);
      u.insert(u.end(), st.push.begin(), st.push.begin() + std::min<size_t>(PL.push_bytes, st.push.size()));
      dc.bindings.uniforms = std::move(u);
      for (size_t k = 0; k < P.texture_slots.size(); ++k) {
        const Slot& s = P.texture_slots[k];
        const Descriptor& d = descriptor(st, s);
        const ViewInfo& v = views.at(d.view);
        ensure_image(v.image, d.layout, drv);
        dc.bindings.textures[k] = tex_id(v.image);
        VkSampler smp = d.sampler;
        const SetLayout& L = set_layouts.at(sets.at(st.sets.at(s.set)).layout);
        auto im = L.immutable.find(s.binding);
        if (im != L.immutable.end() && s.element < im->second.size()) smp = im->second[s.element];
        if (samplers.count(smp)) dc.bindings.samplers[k] = to_sampler(samplers.at(smp));
      }
      // Vertex attributes: Tessera fetches 32-bit floats. Other formats (normalised and integer 8/16/32-bit)
      // are converted once here into a float buffer of the draw's own (`drawN.attrL`, built below when the
      // vertex range is known); an integer shader input reads the float back as its integer (exact below 2^24).
      struct Converted {
        uint32_t location;
        VertexFormat f;
        VkBuffer buffer;
        uint64_t offset;
        uint32_t stride;
        bool per_instance;
      };
      std::vector<Converted> converted;
      for (const auto& a : P.vattributes) {
        if (a.location >= uint32_t(kMaxVertexAttributes)) throw CaptureError("vertex attribute location " + std::to_string(a.location) + " above 7");
        VertexFormat vf;
        if (!vertex_format(a.format, vf)) throw CaptureError("vertex attribute format " + std::to_string(int(a.format)) + " is not supported yet");
        const int comps = int(vf.comps);
        auto vb = st.vertex_buffers.find(a.binding);
        if (vb == st.vertex_buffers.end()) throw CaptureError("vertex buffer binding " + std::to_string(a.binding) + " not bound");
        const VkVertexInputBindingDescription* bd = nullptr;
        for (const auto& b : P.vbindings)
          if (b.binding == a.binding) bd = &b;
        if (!bd) throw CaptureError("vertex binding description missing");
        VertexAttribute& va = dc.attributes[a.location];
        va.buffer = ensure_buffer(vb->second.first, drv);
        va.offset_bytes = uint32_t(vb->second.second + a.offset);
        va.stride_bytes = bd->stride;
        va.format = AttribFormat(comps - 1);
        va.per_instance = bd->inputRate == VK_VERTEX_INPUT_RATE_INSTANCE;
        // Per-instance data starts at the draw's first instance (Tessera counts instances from 0).
        if (va.per_instance) va.offset_bytes += dr.first_instance * bd->stride;
        if (vf.kind != VertexFormat::Float) converted.push_back({a.location, vf, vb->second.first, vb->second.second + a.offset, bd->stride, va.per_instance});
      }
      // Indices: Tessera reads 32-bit indices from index 0 with no base vertex, so each indexed draw (and
      // each non-indexed draw that does not start at vertex 0) gets its own index buffer with the
      // draw's indices plus its vertex offset: gl_VertexIndex is then as Vulkan defines it.
      // Strips and fans become the triangle list Vulkan defines for them (triangle i of a strip is
      // i, i + 1 + i % 2, i + 2 - i % 2; of a fan i + 1, i + 2, 0, each run cut at a primitive restart), so
      // the draw's primitives are the list's: vertex references count three per triangle.
      constexpr uint32_t kRestart = 0xFFFFFFFFu;
      uint32_t count = dr.count;
      uint64_t vertex_end = dr.indexed ? 0 : uint64_t(dr.first) + dr.count;  // vertices the draw reads: [0, end)
      if (dr.indexed || dr.first != 0 || strip || fan) {
        std::vector<uint32_t> idx(dr.count);
        if (dr.indexed) {
          if (st.index.buffer == VK_NULL_HANDLE) throw CaptureError("indexed draw without an index buffer");
          ensure_buffer(st.index.buffer, drv);
          const std::vector<uint8_t>& c = contents[st.index.buffer];
          const uint32_t isz = st.index.type == VK_INDEX_TYPE_UINT16 ? 2 : st.index.type == VK_INDEX_TYPE_UINT8_EXT ? 1 : 4;
          for (uint32_t i = 0; i < dr.count; ++i) {
            const uint64_t at = st.index.offset + uint64_t(dr.first + i) * isz;
            if (at + isz > c.size()) throw CaptureError("index read past the index buffer");
            uint32_t v = 0;
            std::memcpy(&v, c.data() + at, isz);
            const uint32_t restart_value = isz == 2 ? 0xFFFFu : isz == 1 ? 0xFFu : 0xFFFFFFFFu;
            idx[i] = P.primitive_restart && v == restart_value ? kRestart : uint32_t(int64_t(v) + dr.vertex_offset);
          }
        } else {
          for (uint32_t i = 0; i < dr.count; ++i) idx[i] = dr.first + i;
        }
        if (strip || fan) {
          std::vector<uint32_t> list;
          for (size_t a = 0; a < idx.size();) {
            size_t b = a;
            while (b < idx.size() && idx[b] != kRestart) ++b;
            const uint32_t* r = idx.data() + a;
            for (size_t t = 0; b - a >= 3 && t + 2 < b - a; ++t) {
              if (strip) list.insert(list.end(), {r[t], r[t + 1 + t % 2], r[t + 2 - t % 2]});
              else list.insert(list.end(), {r[t + 1], r[t + 2], r[0]});
            }
            a = b + 1;
          }
          idx = std::move(list);
        } else if (std::find(idx.begin(), idx.end(), kRestart) != idx.end()) {
          throw CaptureError("primitive restart in a triangle list");
        }
        count = uint32_t(idx.size());
        for (uint32_t v : idx) vertex_end = std::max<uint64_t>(vertex_end, uint64_t(v) + 1);
        std::vector<uint8_t> bytes(idx.size() * 4);
        std::memcpy(bytes.data(), idx.data(), bytes.size());
        dc.index_buffer = new_buffer("draw" + std::to_string(draw_serial) + ".indices", bytes);
      }
      for (const Converted& c : converted) {
        const uint64_t n = c.per_instance ? dr.instances : vertex_end;
        const uint64_t first = c.per_instance ? dr.first_instance : 0;
        const std::vector<uint8_t>& src = contents[c.buffer];
        std::vector<float> out(size_t(n) * c.f.comps, 0.0f);
        for (uint64_t i = 0; i < n; ++i)
          for (uint32_t k = 0; k < c.f.comps; ++k) {
            const uint64_t at = c.offset + (first + i) * c.stride;
            if (at + c.f.attribute_bytes() > src.size()) throw CaptureError("vertex attribute read past its buffer");
            out[size_t(i) * c.f.comps + k] = c.f.component(src.data() + at, k);
          }
        std::vector<uint8_t> bytes(out.size() * 4);
        std::memcpy(bytes.data(), out.data(), bytes.size());
        VertexAttribute& va = dc.attributes[c.location];
        va.buffer = new_buffer("draw" + std::to_string(draw_serial) + ".attr" + std::to_string(c.location), bytes);
        va.offset_bytes = 0;
        va.stride_bytes = c.f.comps * 4;
      }
      dc.count = count;
      dc.instance_count = dr.instances;
      dc.label = "vk_draw" + std::to_string(draw_serial++);
      if (!st.in_pass) throw CaptureError("draw outside a render pass");
      // Fragments are kept inside the scissor, the render area and the viewport's rectangle (Vulkan clips
      // primitives to the viewport; Tessera's clip volume is the whole target once the viewport is
      // folded into the position). Only a rectangle smaller than the target makes a DrawScissored.
      int64_t r[4] = {0, 0, st.pass_w, st.pass_h};
      auto clip = [&](int64_t x0, int64_t y0, int64_t x1, int64_t y1) {
        r[0] = std::max(r[0], x0), r[1] = std::max(r[1], y0), r[2] = std::min(r[2], x1), r[3] = std::min(r[3], y1);
      };
      auto clip_rect = [&](const VkRect2D& k) { clip(k.offset.x, k.offset.y, int64_t(k.offset.x) + k.extent.width, int64_t(k.offset.y) + k.extent.height); };
      clip_rect(st.area);
      if (P.dynamic_scissor ? st.have_scissor : P.has_scissor) clip_rect(P.dynamic_scissor ? st.scissor : P.scissor);
      const float vy0 = std::min(vp.y, vp.y + vp.height), vy1 = std::max(vp.y, vp.y + vp.height);
      clip(int64_t(std::floor(vp.x)), int64_t(std::floor(vy0)), int64_t(std::ceil(vp.x + vp.width)), int64_t(std::ceil(vy1)));
      if (r[2] < r[0]) r[2] = r[0];
      if (r[3] < r[1]) r[3] = r[1];
      if (r[0] == 0 && r[1] == 0 && r[2] == st.pass_w && r[3] == st.pass_h) {
        rec->record(trace::DrawCmd{dc});
      } else {
        dc.scissor = {uint32_t(r[0]), uint32_t(r[1]), uint32_t(r[2]), uint32_t(r[3])};
        rec->record(trace::DrawScissoredCmd{dc, dc.scissor.x0, dc.scissor.y0, dc.scissor.x1, dc.scissor.y1});
      }
    }
  }

  const ComputeShader* cs_named(const std::string& n) {
    auto& p = named_cs[n];
    if (!p) p = std::make_unique<NamedCS>(), p->n = n;
    return p.get();
  }

  // A dispatch: consecutive dispatches (with barriers and binds between them) share one Tessera compute
  // pass, named like render passes; anything else ends it. Storage buffers are the dispatch's rw_buffers,
  // uniform buffers its bindings; storage images its rw_textures.
  void dispatch(const OpDispatch& op, WalkState& st, DriverAccess& drv) {
    auto pit = pipelines.find(st.compute_pipeline);
    if (pit == pipelines.end() || !pit->second.compute) throw CaptureError("dispatch without a compute pipeline");
    const Pipeline& P = pit->second;
    uint32_t g[3] = {op.x, op.y, op.z};
    if (op.indirect != VK_NULL_HANDLE) {
      wait(drv);
      const std::vector<uint8_t> a = drv.buffer(op.indirect, op.indirect_offset, 12);
      std::memcpy(g, a.data(), std::min<size_t>(12, a.size()));
    }
    const Stage& s = P.stages.at(0);
    if (modules_written.insert(s.name).second)
      rec->record(trace::ShaderModuleCmd{s.name, s.stage, s.entry, s.interface, trace::Blob{s.spirv.data(), s.spirv.size()}});
    DispatchCommand dc;
    dc.cs = cs_named(s.name);
    dc.groups = glm::uvec3(g[0], g[1], g[2]);
    // The same header as a draw's (no viewport), then the push constants.
    WalkState cst;
    cst.sets = st.compute_sets;
    cst.dynamic_offsets = st.compute_dynamic_offsets;
    std::vector<uint8_t> u(kDrawHeaderBytes, 0);
    uint32_t offsets[kMaxBufferBindings] = {};
    if (P.buffer_slots.size() > size_t(kMaxBufferBindings)) throw CaptureError("more than 8 buffer descriptors in a pipeline");
    if (P.texture_slots.size() > size_t(kMaxTextureBindings)) throw CaptureError("more than 16 texture descriptors in a pipeline");
    if (P.image_slots.size() > size_t(kMaxTextureBindings)) throw CaptureError("more than 16 storage image descriptors in a pipeline");
    for (size_t k = 0; k < P.buffer_slots.size(); ++k) {
      const Slot& sl = P.buffer_slots[k];
      const Descriptor& d = descriptor(cst, sl);
      const ResourceId id = ensure_buffer(d.buffer, drv);
      if (sl.storage) dc.rw_buffers[k] = id, written_by_trace.insert(d.buffer);
      else dc.bindings.buffers[k] = id;
      offsets[k] = uint32_t(d.offset + dynamic_offset(cst, sl));
    }
    std::memcpy(u.data() + 32, offsets, sizeof offsets);
    const PipelineLayout& PL = pipeline_layouts.at(P.layout);
    u.insert(u.end(), st.push.begin(), st.push.begin() + std::min<size_t>(PL.push_bytes, st.push.size()));
    dc.bindings.uniforms = std::move(u);
    for (size_t k = 0; k < P.texture_slots.size(); ++k) {
      const Descriptor& d = descriptor(cst, P.texture_slots[k]);
      const ViewInfo& v = views.at(d.view);
      ensure_image(v.image, d.layout, drv);
      dc.bindings.textures[k] = tex_id(v.image);
      if (samplers.count(d.sampler)) dc.bindings.samplers[k] = to_sampler(samplers.at(d.sampler));
    }
    for (size_t k = 0; k < P.image_slots.size(); ++k) {
      const Descriptor& d = descriptor(cst, P.image_slots[k]);
      const ViewInfo& v = views.at(d.view);
      ensure_image(v.image, d.layout, drv);  // its contents before the dispatch (imageLoad may read them)
      dc.rw_textures[k] = tex_id(v.image);
      defined.insert(v.image);
    }
    if (!st.in_compute) {
      rec->record(trace::BeginComputePassCmd{"vk_pass" + std::to_string(pass_serial++)});
      st.in_compute = true;
    }
    rec->record(trace::DispatchCmd{dc});
  }
  void end_compute(WalkState& st) {
    if (st.in_compute) rec->record(trace::EndComputePassCmd{});
    st.in_compute = false;
  }

  // The dynamic offset of a dynamic buffer slot: they apply in binding order of the set's dynamic descriptors.
  uint64_t dynamic_offset(const WalkState& st, const Slot& s) {
    if (!s.dynamic) return 0;
    const SetLayout& L = set_layouts.at(sets.at(st.sets.at(s.set)).layout);
    uint32_t n = 0;
    for (const auto& b : L.bindings) {
      if (b.descriptorType != VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER_DYNAMIC && b.descriptorType != VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC) continue;
      if (b.binding == s.binding) {
        n += s.element;
        break;
      }
      n += b.descriptorCount;
    }
    auto it = st.dynamic_offsets.find(s.set);
    return it != st.dynamic_offsets.end() && n < it->second.size() ? it->second[n] : 0;
  }

  void copy_buffer_to_image(const OpCopyBufferToImage& op, DriverAccess& drv) {
    ensure_buffer(op.src, drv);
    const ResourceId id = tex_id(op.dst);
    const ImageInfo& ii = images[op.dst];
    FormatMap fm;
    map_format(ii.ci.format, fm);
    const std::vector<uint8_t>& c = contents[op.src];
    for (const VkBufferImageCopy& r : op.regions) {
      const uint32_t level = r.imageSubresource.mipLevel;
      const uint32_t w = std::max(1u, ii.ci.extent.width >> level), h = std::max(1u, ii.ci.extent.height >> level);
      if (r.imageOffset.x || r.imageOffset.y || r.imageExtent.width != w || r.imageExtent.height != h)
        throw CaptureError("a buffer-to-image copy of part of a level is not captured yet");
      const uint32_t row = r.bufferRowLength ? r.bufferRowLength : w, rows = r.bufferImageHeight ? r.bufferImageHeight : h;
      for (uint32_t l = 0; l < r.imageSubresource.layerCount; ++l) {
        std::vector<uint8_t> px(size_t(w) * h * fm.vk_bytes);
        for (uint32_t y = 0; y < h; ++y) {
          const uint64_t at = r.bufferOffset + (uint64_t(l) * rows * row + uint64_t(y) * row) * fm.vk_bytes;
          if (at + uint64_t(w) * fm.vk_bytes > c.size()) throw CaptureError("buffer-to-image copy past the buffer");
          std::memcpy(px.data() + size_t(y) * w * fm.vk_bytes, c.data() + at, size_t(w) * fm.vk_bytes);
        }
        rec->record(trace::UploadTextureCmd{{id}, level, r.imageSubresource.baseArrayLayer + l, trace::Blob{px.data(), px.size()}});
      }
    }
    defined.insert(op.dst);
  }

  // Whole-image copies between images of the same shape (Tessera's copy_texture); anything else is
  // refused rather than replayed wrong.
  void copy_image(const OpCopyImage& op, DriverAccess& drv) {
    const ImageInfo& s = images.at(op.src);
    const ImageInfo& d = images.at(op.dst);
    FormatMap fs, fd;
    if (!map_format(s.ci.format, fs) || !map_format(d.ci.format, fd)) throw CaptureError(std::string(op.what) + " of an unsupported format");
    const bool whole = op.regions == 1 && op.src_level == 0 && op.dst_level == 0 && !op.src_offset.x && !op.src_offset.y &&
                       !op.dst_offset.x && !op.dst_offset.y && op.extent.width == s.ci.extent.width &&
                       op.extent.height == s.ci.extent.height && s.ci.extent.width == d.ci.extent.width &&
                       s.ci.extent.height == d.ci.extent.height && s.ci.mipLevels == 1 && d.ci.mipLevels == 1 &&
                       s.ci.arrayLayers == d.ci.arrayLayers && s.ci.samples == d.ci.samples;
    if (!whole) throw CaptureError(std::string(op.what) + " of part of an image is not captured yet");
    ensure_image(op.src, s.layout, drv);
    const ResourceId src = tex_id(op.src), dst = tex_id(op.dst);
    if (fs.format != fd.format) throw CaptureError(std::string(op.what) + " between formats Tessera stores differently");
    rec->record(trace::CopyTextureCmd{{src}, {dst}});
    defined.insert(op.dst);
  }

  // Transfers that write buffers: replayed as uploads and copies, and applied to the layer's copy of the
  // contents (index buffers and converted vertex attributes are read from it).
  uint64_t buffer_size(VkBuffer b) {
    auto bi = buffers.find(b);
    if (bi == buffers.end()) throw CaptureError("a buffer the layer never saw created");
    return bi->second.size;
  }
  void write_buffer(VkBuffer b, uint64_t offset, const std::vector<uint8_t>& bytes, DriverAccess& drv) {
    const ResourceId id = ensure_buffer(b, drv);
    if (offset + bytes.size() > buffer_size(b)) throw CaptureError("a buffer update past the end of its buffer");
    rec->record(trace::UploadBufferCmd{{id}, offset, trace::Blob{bytes.data(), bytes.size()}});
    std::vector<uint8_t>& c = contents[b];
    if (c.size() >= offset + bytes.size()) std::memcpy(c.data() + offset, bytes.data(), bytes.size());
    written_by_trace.insert(b);
  }
  void fill_buffer(const OpFillBuffer& op, DriverAccess& drv) {
    const uint64_t total = buffer_size(op.dst);
    // VK_WHOLE_SIZE fills to the end of the buffer, rounded down to whole words.
    const uint64_t size = op.size == VK_WHOLE_SIZE ? (op.offset <= total ? (total - op.offset) / 4 * 4 : 0) : op.size;
    std::vector<uint8_t> bytes(static_cast<size_t>(size));
    for (size_t i = 0; i + 4 <= bytes.size(); i += 4) std::memcpy(bytes.data() + i, &op.data, 4);
    write_buffer(op.dst, op.offset, bytes, drv);
  }
  void copy_buffer(const OpCopyBuffer& op, DriverAccess& drv) {
    const ResourceId src = ensure_buffer(op.src, drv), dst = ensure_buffer(op.dst, drv);
    const uint64_t ss = buffer_size(op.src), ds = buffer_size(op.dst);
    std::vector<uint8_t>& sc = contents[op.src];
    std::vector<uint8_t>& dc = contents[op.dst];
    for (const VkBufferCopy& r : op.regions) {
      if (r.srcOffset + r.size > ss || r.dstOffset + r.size > ds) throw CaptureError("vkCmdCopyBuffer past the end of a buffer");
      rec->record(trace::CopyBufferCmd{{src}, {dst}, r.srcOffset, r.dstOffset, r.size});
      if (sc.size() >= r.srcOffset + r.size && dc.size() >= r.dstOffset + r.size)
        std::memmove(dc.data() + r.dstOffset, sc.data() + r.srcOffset, size_t(r.size));
    }
    written_by_trace.insert(op.dst);
  }

  void walk(VkCommandBuffer cb, DriverAccess* drv) {
    auto it = cbs.find(cb);
    if (it == cbs.end()) return;
    WalkState st;
    for (const Op& op : it->second) {
      if (!drv) {  // outside the captured frames only layouts matter
        if (auto* b = std::get_if<OpBarrier>(&op))
          for (const auto& [img, l] : b->layouts) images[img].layout = l;
        if (auto* b = std::get_if<OpBeginRenderPass>(&op)) {
          auto pi = passes.find(b->pass);
          auto fi = framebuffers.find(b->framebuffer);
          if (pi != passes.end() && fi != framebuffers.end())
            for (size_t a = 0; a < pi->second.attachments.size() && a < fi->second.views.size(); ++a)
              if (views.count(fi->second.views[a])) images[views[fi->second.views[a]].image].layout = pi->second.attachments[a].finalLayout;
        }
        continue;
      }
      std::visit(
          [&](const auto& o) {
            using T = std::decay_t<decltype(o)>;
            // A compute pass runs on through dispatches, barriers and state changes; anything else ends it.
            if constexpr (!std::is_same_v<T, OpDispatch> && !std::is_same_v<T, OpBarrier> && !std::is_same_v<T, OpBindPipeline> &&
                          !std::is_same_v<T, OpBindSets> && !std::is_same_v<T, OpPushConstants> &&
                          !std::is_same_v<T, OpBindVertexBuffers> && !std::is_same_v<T, OpBindIndexBuffer> &&
                          !std::is_same_v<T, OpSetViewport> && !std::is_same_v<T, OpSetScissor>)
              end_compute(st);
            if constexpr (std::is_same_v<T, OpDispatch>) {
              if (st.in_pass) throw CaptureError("a dispatch inside a render pass");
              dispatch(o, st, *drv);
            }
            if constexpr (std::is_same_v<T, OpBeginRenderPass>) begin_pass(o, st, *drv);
            if constexpr (std::is_same_v<T, OpBeginRendering>) begin_rendering(o, st, *drv);
            if constexpr (std::is_same_v<T, OpNextSubpass>) rec->record(trace::NextSubpassCmd{});
            if constexpr (std::is_same_v<T, OpEndRenderPass>) {
              rec->record(trace::EndRenderPassCmd{});
              st.in_pass = false;
              for (const auto& [img, l] : st.final_layouts) images[img].layout = l;
              st.final_layouts.clear();
            }
            if constexpr (std::is_same_v<T, OpBindPipeline>) {
              if (o.point == VK_PIPELINE_BIND_POINT_GRAPHICS) st.pipeline = o.pipeline;
              if (o.point == VK_PIPELINE_BIND_POINT_COMPUTE) st.compute_pipeline = o.pipeline;
            }
            if constexpr (std::is_same_v<T, OpBindSets>) {
              if (o.point == VK_PIPELINE_BIND_POINT_GRAPHICS || o.point == VK_PIPELINE_BIND_POINT_COMPUTE) {
                const bool gfx = o.point == VK_PIPELINE_BIND_POINT_GRAPHICS;
                size_t used = 0;
                for (size_t i = 0; i < o.sets.size(); ++i) {
                  (gfx ? st.sets : st.compute_sets)[o.first + uint32_t(i)] = o.sets[i];
                  uint32_t n = 0;
                  auto si = sets.find(o.sets[i]);
                  if (si != sets.end())
                    for (const auto& b : set_layouts[si->second.layout].bindings)
                      if (b.descriptorType == VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER_DYNAMIC || b.descriptorType == VK_DESCRIPTOR_TYPE_STORAGE_BUFFER_DYNAMIC)
                        n += b.descriptorCount;
                  std::vector<uint32_t>& d = (gfx ? st.dynamic_offsets : st.compute_dynamic_offsets)[o.first + uint32_t(i)];
                  d.assign(o.dynamic_offsets.begin() + std::min(used, o.dynamic_offsets.size()),
                           o.dynamic_offsets.begin() + std::min(used + n, o.dynamic_offsets.size()));
                  used += n;
                }
              }
            }
            if constexpr (std::is_same_v<T, OpPushConstants>) {
              if (o.offset + o.bytes.size() > st.push.size()) st.push.resize(o.offset + o.bytes.size());
              std::memcpy(st.push.data() + o.offset, o.bytes.data(), o.bytes.size());
            }
            if constexpr (std::is_same_v<T, OpBindVertexBuffers>) {
              for (size_t i = 0; i < o.buffers.size(); ++i) st.vertex_buffers[o.first + uint32_t(i)] = {o.buffers[i], o.offsets[i]};
            }
            if constexpr (std::is_same_v<T, OpBindIndexBuffer>) st.index = o;
            if constexpr (std::is_same_v<T, OpSetViewport>) st.viewport = o.viewport, st.have_viewport = true;
            if constexpr (std::is_same_v<T, OpSetScissor>) st.scissor = o.scissor, st.have_scissor = true;
            if constexpr (std::is_same_v<T, OpFillBuffer>) fill_buffer(o, *drv);
            if constexpr (std::is_same_v<T, OpUpdateBuffer>) write_buffer(o.dst, o.offset, o.bytes, *drv);
            if constexpr (std::is_same_v<T, OpCopyBuffer>) copy_buffer(o, *drv);
            if constexpr (std::is_same_v<T, OpDraw>) draw(o, st, *drv);
            if constexpr (std::is_same_v<T, OpBarrier>) {
              for (const auto& [img, l] : o.layouts) images[img].layout = l;
              if (!st.in_pass) rec->record(trace::BarrierCmd{kBarrierShaderRead | kBarrierColor | kBarrierDepth});
            }
            if constexpr (std::is_same_v<T, OpCopyBufferToImage>) copy_buffer_to_image(o, *drv);
            if constexpr (std::is_same_v<T, OpCopyImage>) copy_image(o, *drv);
            if constexpr (std::is_same_v<T, OpUnsupported>) throw CaptureError(std::string(o.what) + " is not captured yet");
          },
          op);
    }
    if (drv) end_compute(st);
  }

  void present_image(VkImage img, VkImageLayout layout, DriverAccess& driver);

  void finish() {
    if (!rec) return;
    if (frame_open) throw CaptureError("the last captured frame did not end");
    nlohmann::json meta = {
        {"tool", std::string("tessera ") + kVersion},
        {"scene", {{"name", app.empty() ? std::string("vulkan application") : app}, {"source", "Vulkan capture (VK_LAYER_TESSERA_capture)"}, {"triangles", 0}}},
        {"workload", {{"name", "vulkan-capture"}, {"options", nlohmann::json::object()}}},
        {"effects", nlohmann::json::array()},
        {"arch", "desktop-imr"},
        {"run", {{"width", width}, {"height", height}, {"frames", trace_frame}, {"fps", 60.0}, {"lights", 0}}},
        {"capture", {{"application", app}, {"device", device}, {"first_frame", first}, {"last_frame", last}}}};
    rec->finish(meta, trace_frame);
    rec.reset();
    std::error_code ec;
    std::filesystem::rename(tmp_path, out_path, ec);
    if (ec) throw CaptureError("cannot rename '" + tmp_path + "' to '" + out_path + "': " + ec.message());
    std::fprintf(stderr, "VK_LAYER_TESSERA_capture: wrote %s (%u frame(s), application frames %u-%u)\n", out_path.c_str(), trace_frame, first, last);
  }
};

Translator::Translator(std::string app, std::string device) : impl_(std::make_unique<Impl>()) {
  Impl& I = *impl_;
  I.app = std::move(app);
  I.device = std::move(device);
  const char* frames = std::getenv("TESSERA_CAPTURE_FRAMES");
  const char* out = std::getenv("TESSERA_CAPTURE_OUT");
  if (!frames || !*frames) return;
  unsigned a = 0, b = 0;
  char tail = 0;
  const int n = std::sscanf(frames, "%u-%u%c", &a, &b, &tail);
  if (n == 1) b = a;
  if ((n != 1 && n != 2) || a < 1 || b < a) {
    std::fprintf(stderr, "VK_LAYER_TESSERA_capture: TESSERA_CAPTURE_FRAMES='%s' is not N or N-M with 1 <= N <= M; nothing captured\n", frames);
    return;
  }
  I.enabled = true;
  I.first = a;
  I.last = b;
  I.out_path = out && *out ? out : "capture.tstrace";
}
Translator::~Translator() = default;

void Translator::buffer_created(VkBuffer b, const VkBufferCreateInfo& ci) {
  impl_->buffers[b] = ci;
  impl_->buffers[b].pNext = nullptr;
  impl_->buffers[b].pQueueFamilyIndices = nullptr;
}
void Translator::image_created(VkImage i, const VkImageCreateInfo& ci, bool swapchain) {
  ImageInfo& ii = impl_->images[i];
  ii.ci = ci;
  ii.ci.pNext = nullptr;
  ii.ci.pQueueFamilyIndices = nullptr;
  ii.swapchain = swapchain;
  ii.serial = impl_->image_serial++;
  ii.layout = ci.initialLayout;
}
void Translator::view_created(VkImageView v, const VkImageViewCreateInfo& ci) {
  impl_->views[v] = {ci.image, ci.subresourceRange.baseMipLevel, ci.subresourceRange.baseArrayLayer};
}
void Translator::sampler_created(VkSampler s, const VkSamplerCreateInfo& ci) { impl_->samplers[s] = ci; }
void Translator::module_created(VkShaderModule m, const VkShaderModuleCreateInfo& ci) {
  const uint8_t* p = reinterpret_cast<const uint8_t*>(ci.pCode);
  impl_->modules[m].assign(p, p + ci.codeSize);
}
void Translator::pipeline_layout_created(VkPipelineLayout l, const VkPipelineLayoutCreateInfo& ci) {
  PipelineLayout& L = impl_->pipeline_layouts[l];
  L.sets.assign(ci.pSetLayouts, ci.pSetLayouts + ci.setLayoutCount);
  for (uint32_t i = 0; i < ci.pushConstantRangeCount; ++i)
    L.push_bytes = std::max(L.push_bytes, ci.pPushConstantRanges[i].offset + ci.pPushConstantRanges[i].size);
}
void Translator::set_layout_created(VkDescriptorSetLayout l, const VkDescriptorSetLayoutCreateInfo& ci) {
  SetLayout& L = impl_->set_layouts[l];
  for (uint32_t i = 0; i < ci.bindingCount; ++i) {
    VkDescriptorSetLayoutBinding b = ci.pBindings[i];
    if (b.pImmutableSamplers) L.immutable[b.binding].assign(b.pImmutableSamplers, b.pImmutableSamplers + b.descriptorCount);
    b.pImmutableSamplers = nullptr;
    L.bindings.push_back(b);
  }
  std::sort(L.bindings.begin(), L.bindings.end(), [](const auto& x, const auto& y) { return x.binding < y.binding; });
}
void Translator::sets_allocated(const VkDescriptorSetAllocateInfo& ai, const VkDescriptorSet* s) {
  for (uint32_t i = 0; i < ai.descriptorSetCount; ++i) impl_->sets[s[i]] = {ai.pSetLayouts[i], {}};
}
void Translator::sets_updated(uint32_t n, const VkWriteDescriptorSet* w) {
  for (uint32_t i = 0; i < n; ++i) {
    SetInfo& s = impl_->sets[w[i].dstSet];
    std::vector<Descriptor>& v = s.bindings[w[i].dstBinding];
    for (uint32_t k = 0; k < w[i].descriptorCount; ++k) {
      const uint32_t e = w[i].dstArrayElement + k;
      if (v.size() <= e) v.resize(e + 1);
      Descriptor& d = v[e];
      d.type = w[i].descriptorType;
      if (w[i].pBufferInfo) d.buffer = w[i].pBufferInfo[k].buffer, d.offset = w[i].pBufferInfo[k].offset, d.range = w[i].pBufferInfo[k].range;
      if (w[i].pImageInfo) d.view = w[i].pImageInfo[k].imageView, d.sampler = w[i].pImageInfo[k].sampler, d.layout = w[i].pImageInfo[k].imageLayout;
    }
  }
}
void Translator::render_pass_created(VkRenderPass p, const VkRenderPassCreateInfo& ci) {
  RenderPass& R = impl_->passes[p];
  R.attachments.assign(ci.pAttachments, ci.pAttachments + ci.attachmentCount);
  for (uint32_t s = 0; s < ci.subpassCount; ++s) {
    const VkSubpassDescription& sd = ci.pSubpasses[s];
    RenderPass::Sub sub;
    sub.colors.assign(sd.pColorAttachments, sd.pColorAttachments + sd.colorAttachmentCount);
    if (sd.pResolveAttachments) sub.resolves.assign(sd.pResolveAttachments, sd.pResolveAttachments + sd.colorAttachmentCount);
    sub.inputs.assign(sd.pInputAttachments, sd.pInputAttachments + sd.inputAttachmentCount);
    if (sd.pDepthStencilAttachment && sd.pDepthStencilAttachment->attachment != VK_ATTACHMENT_UNUSED)
      sub.depth = int(sd.pDepthStencilAttachment->attachment);
    R.subpasses.push_back(sub);
  }
}
void Translator::framebuffer_created(VkFramebuffer f, const VkFramebufferCreateInfo& ci) {
  impl_->framebuffers[f] = {std::vector<VkImageView>(ci.pAttachments, ci.pAttachments + ci.attachmentCount), ci.width, ci.height};
}
void Translator::swapchain_created(VkSwapchainKHR s, const VkSwapchainCreateInfoKHR& ci) {
  impl_->have_swapchain = true;
  impl_->swapchains[s].ci = ci;
  impl_->width = ci.imageExtent.width;
  impl_->height = ci.imageExtent.height;
}
void Translator::swapchain_images(VkSwapchainKHR s, uint32_t n, const VkImage* images) {
  Swapchain& sc = impl_->swapchains[s];
  sc.images.assign(images, images + n);
  for (uint32_t i = 0; i < n; ++i) {
    if (impl_->images.count(images[i])) continue;
    VkImageCreateInfo ci{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
    ci.imageType = VK_IMAGE_TYPE_2D;
    ci.format = sc.ci.imageFormat;
    ci.extent = {sc.ci.imageExtent.width, sc.ci.imageExtent.height, 1};
    ci.mipLevels = 1;
    ci.arrayLayers = 1;
    ci.samples = VK_SAMPLE_COUNT_1_BIT;
    ci.usage = sc.ci.imageUsage;
    image_created(images[i], ci, true);
  }
}

void Translator::pipeline_created(VkPipeline p, const VkGraphicsPipelineCreateInfo& ci) {
  Impl& I = *impl_;
  Pipeline P;
  P.layout = ci.layout;
  // A vertex shader that reads gl_InstanceIndex gets the draw's first instance in the header (Vulkan's
  // InstanceIndex counts from it); other pipelines keep the 64-byte header, and their shaders' names.
  for (uint32_t s = 0; s < ci.stageCount; ++s)
    if (ci.pStages[s].stage == VK_SHADER_STAGE_VERTEX_BIT) {
      auto m = I.modules.find(ci.pStages[s].module);
      if (m != I.modules.end() && uses_instance_index(m->second)) P.header_bytes = kInstanceHeaderBytes;
    }
  const std::string interface = I.layout_slots(ci.layout, P);
  for (uint32_t s = 0; s < ci.stageCount; ++s) {
    const VkPipelineShaderStageCreateInfo& sc = ci.pStages[s];
    const uint32_t stage = sc.stage == VK_SHADER_STAGE_VERTEX_BIT ? 0 : sc.stage == VK_SHADER_STAGE_FRAGMENT_BIT ? 1 : 9;
    if (stage == 9) continue;  // geometry and tessellation stages are refused at draw time
    P.stages.push_back(I.make_stage(stage, sc.pName, interface, sc.module));
  }
  if (ci.pVertexInputState) {
    const auto& v = *ci.pVertexInputState;
    P.vbindings.assign(v.pVertexBindingDescriptions, v.pVertexBindingDescriptions + v.vertexBindingDescriptionCount);
    P.vattributes.assign(v.pVertexAttributeDescriptions, v.pVertexAttributeDescriptions + v.vertexAttributeDescriptionCount);
  }
  if (ci.pInputAssemblyState) P.topology = ci.pInputAssemblyState->topology, P.primitive_restart = ci.pInputAssemblyState->primitiveRestartEnable;
  PipelineState& S = P.state;
  if (ci.pRasterizationState) {
    const auto& r = *ci.pRasterizationState;
    S.raster.cull = r.cullMode == VK_CULL_MODE_NONE ? CullMode::None : r.cullMode == VK_CULL_MODE_FRONT_BIT ? CullMode::Front : CullMode::Back;
    S.raster.front_face = r.frontFace == VK_FRONT_FACE_CLOCKWISE ? FrontFace::Clockwise : FrontFace::CounterClockwise;
  }
  if (ci.pDepthStencilState) {
    const auto& d = *ci.pDepthStencilState;
    S.depth_stencil.depth_test = d.depthTestEnable;
    S.depth_stencil.depth_write = d.depthTestEnable && d.depthWriteEnable;
    S.depth_stencil.depth_compare = CompareOp(d.depthCompareOp);  // same order as Vulkan's
  } else {
    S.depth_stencil.depth_test = S.depth_stencil.depth_write = false;
  }
  if (ci.pColorBlendState) {
    const auto& b = *ci.pColorBlendState;
    for (uint32_t i = 0; i < b.attachmentCount && i < uint32_t(kMaxColorTargets); ++i) {
      const auto& a = b.pAttachments[i];
      BlendTarget& t = S.blend[i];
      t.enable = a.blendEnable;
      t.src_color = BlendFactor(a.srcColorBlendFactor);  // Vulkan's order
      t.dst_color = BlendFactor(a.dstColorBlendFactor);
      t.color_op = BlendOp(a.colorBlendOp);
      t.src_alpha = BlendFactor(a.srcAlphaBlendFactor);
      t.dst_alpha = BlendFactor(a.dstAlphaBlendFactor);
      t.alpha_op = BlendOp(a.alphaBlendOp);
      t.write_mask = uint8_t(a.colorWriteMask & 0xF);
    }
    S.blend_constant = glm::vec4(b.blendConstants[0], b.blendConstants[1], b.blendConstants[2], b.blendConstants[3]);
  }
  if (ci.pDynamicState) {
    for (uint32_t i = 0; i < ci.pDynamicState->dynamicStateCount; ++i) {
      if (ci.pDynamicState->pDynamicStates[i] == VK_DYNAMIC_STATE_VIEWPORT) P.dynamic_viewport = true;
      else if (ci.pDynamicState->pDynamicStates[i] == VK_DYNAMIC_STATE_SCISSOR) P.dynamic_scissor = true;
    }
  }
  if (ci.pViewportState && ci.pViewportState->pViewports && ci.pViewportState->viewportCount) P.viewport = ci.pViewportState->pViewports[0];
  if (ci.pViewportState && ci.pViewportState->pScissors && ci.pViewportState->scissorCount)
    P.scissor = ci.pViewportState->pScissors[0], P.has_scissor = true;
  I.pipelines[p] = std::move(P);
}

void Translator::pipeline_created(VkPipeline p, const VkComputePipelineCreateInfo& ci) {
  Impl& I = *impl_;
  Pipeline P;
  P.layout = ci.layout;
  P.compute = true;
  const std::string interface = I.layout_slots(ci.layout, P);
  P.stages.push_back(I.make_stage(2, ci.stage.pName, interface, ci.stage.module));
  I.pipelines[p] = std::move(P);
}

std::vector<Op>& Translator::cb(VkCommandBuffer c) { return impl_->cbs[c]; }
bool Translator::capturing() const { return impl_->capturing(); }
void Translator::track_layouts(VkCommandBuffer c) { impl_->walk(c, nullptr); }

void Translator::submit(VkCommandBuffer c, DriverAccess& driver) {
  Impl& I = *impl_;
  I.open_frame();
  I.waited = false;
  I.read_this_submit.clear();
  I.walk(c, &driver);
}

void Translator::present(VkSwapchainKHR s, uint32_t image_index, DriverAccess& driver) {
  const Swapchain& sc = impl_->swapchains.at(s);
  impl_->present_image(sc.images.at(image_index), VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, driver);
}

void Translator::submission_done(DriverAccess& driver) {
  Impl& I = *impl_;
  if (I.have_swapchain) return;
  if (I.capturing()) {
    try {
      if (I.last_color == VK_NULL_HANDLE) throw CaptureError("a captured submission without a render pass: no image to compare");
      driver.wait_idle();
      I.present_image(I.last_color, I.images.at(I.last_color).layout, driver);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "VK_LAYER_TESSERA_capture: %s; capture abandoned\n", e.what());
      abandon();
    }
  }
  frame_presented();
}

void Translator::Impl::present_image(VkImage img, VkImageLayout layout, DriverAccess& driver) {
  Impl& I = *this;
  I.open_frame();
  const ImageInfo& ii = I.images.at(img);
  const uint32_t w = ii.ci.extent.width, h = ii.ci.extent.height;
  const ResourceId tex = I.tex_id(img);
  const ResourceId hdr = I.new_texture("frame" + std::to_string(I.trace_frame) + ".hdr", Format::RGBA32F, w, h);
  const ResourceId disp = I.new_texture("frame" + std::to_string(I.trace_frame) + ".display", Format::RGBA8_SRGB, w, h);
  FormatMap fm;
  if (!map_format(ii.ci.format, fm) || fm.vk_bytes != 4 || is_depth_stencil(fm.format) || ii.ci.samples != VK_SAMPLE_COUNT_1_BIT)
    throw CaptureError("presented image format " + std::to_string(int(ii.ci.format)) + " is not supported yet");
  std::vector<uint8_t> px = driver.image(img, layout, VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, w, h, 4);
  if (fm.bgra)
    for (size_t i = 0; i + 3 < px.size(); i += 4) std::swap(px[i], px[i + 2]);
  I.rec->record(trace::PresentCmd{I.trace_frame, {tex}, {hdr}, {disp}, w, h, trace::Blob{px.data(), px.size()}});
  I.rec->record(trace::FrameEndCmd{I.trace_frame, {hdr}, {disp}, {}, {}});
  I.frame_open = false;
  ++I.trace_frame;
  I.width = w;
  I.height = h;
}

void Translator::frame_presented() {
  Impl& I = *impl_;
  if (I.capturing() && I.frame == I.last) {
    try {
      I.finish();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "VK_LAYER_TESSERA_capture: %s; capture abandoned\n", e.what());
      abandon();
    }
  }
  ++I.frame;
}

void Translator::abandon() {
  impl_->abandoned = true;
  impl_->rec.reset();  // removes the unfinished file
}

void Translator::device_destroyed() {
  if (impl_->rec && !impl_->abandoned)
    std::fprintf(stderr, "VK_LAYER_TESSERA_capture: the application ended before frame %u; no trace written\n", impl_->last);
  impl_->rec.reset();
}

}  // namespace tessera::capture
