// The capture layer's model of the application's Vulkan objects and its translation of submitted
// command buffers into Tessera device commands, written through the trace recorder.
#pragma once
#include <vulkan/vulkan.h>

#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <variant>
#include <vector>

#include "traces/trace.h"

namespace tessera::capture {

struct CaptureError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// How the translator reads the driver's copy of a resource (the layer implements it with copies on the
// submitting queue; its results are the contents before the pending submission runs).
struct DriverAccess {
  virtual ~DriverAccess() = default;
  virtual std::vector<uint8_t> buffer(VkBuffer b, uint64_t offset, uint64_t size) = 0;
  virtual std::vector<uint8_t> image(VkImage img, VkImageLayout layout, VkImageAspectFlags aspect, uint32_t level,
                                     uint32_t layer, uint32_t w, uint32_t h, uint32_t texel_bytes) = 0;
  virtual void wait_idle() = 0;
};

// Recorded commands of a command buffer.
struct OpBeginRenderPass {
  VkRenderPass pass;
  VkFramebuffer framebuffer;
  std::vector<VkClearValue> clears;
  VkRect2D area{};  // the render area: draws are clipped to it
};
struct OpBeginRendering {
  uint32_t width = 0, height = 0;
  VkRect2D area{};
  std::vector<VkRenderingAttachmentInfo> colors;
  VkRenderingAttachmentInfo depth{};
  bool has_depth = false;
};
struct OpNextSubpass {};
struct OpEndRenderPass {};
struct OpBindPipeline {
  VkPipelineBindPoint point;
  VkPipeline pipeline;
};
struct OpBindSets {
  VkPipelineBindPoint point;
  uint32_t first;
  std::vector<VkDescriptorSet> sets;
  std::vector<uint32_t> dynamic_offsets;
};
struct OpPushConstants {
  uint32_t offset;
  std::vector<uint8_t> bytes;
};
struct OpBindVertexBuffers {
  uint32_t first;
  std::vector<VkBuffer> buffers;
  std::vector<VkDeviceSize> offsets;
};
struct OpBindIndexBuffer {
  VkBuffer buffer;
  VkDeviceSize offset;
  VkIndexType type;
};
struct OpSetViewport {
  VkViewport viewport;
};
struct OpSetScissor {
  VkRect2D scissor;
};
// Transfer commands that write buffers, replayed in order (so what a dispatch or an earlier transfer
// wrote is what later commands read).
struct OpFillBuffer {
  VkBuffer dst;
  VkDeviceSize offset, size;  // size: VK_WHOLE_SIZE allowed
  uint32_t data;
};
struct OpUpdateBuffer {
  VkBuffer dst;
  VkDeviceSize offset;
  std::vector<uint8_t> bytes;
};
struct OpCopyBuffer {
  VkBuffer src, dst;
  std::vector<VkBufferCopy> regions;
};
struct OpDraw {
  bool indexed;
  uint32_t count, instances, first;
  int32_t vertex_offset;
  uint32_t first_instance;
  VkBuffer indirect;  // VK_NULL_HANDLE: direct
  VkDeviceSize indirect_offset;
  uint32_t draw_count, stride;
};
struct OpBarrier {
  std::vector<std::pair<VkImage, VkImageLayout>> layouts;
};
struct OpCopyBufferToImage {
  VkBuffer src;
  VkImage dst;
  std::vector<VkBufferImageCopy> regions;
};
// vkCmdCopyImage, and vkCmdBlitImage without scaling (GFXReconstruct's virtual swapchain copies its
// images into the real ones this way).
struct OpCopyImage {
  VkImage src, dst;
  uint32_t regions;
  VkExtent3D extent;  // of the first region
  VkOffset3D src_offset, dst_offset;
  uint32_t src_level, dst_level;
  const char* what;
};
// vkCmdDispatch, and vkCmdDispatchIndirect (its group counts read back at submit).
struct OpDispatch {
  uint32_t x, y, z;
  VkBuffer indirect;  // VK_NULL_HANDLE: direct
  VkDeviceSize indirect_offset;
};
struct OpUnsupported {
  const char* what;
};
using Op = std::variant<OpBeginRenderPass, OpBeginRendering, OpNextSubpass, OpEndRenderPass, OpBindPipeline, OpBindSets,
                        OpPushConstants, OpBindVertexBuffers, OpBindIndexBuffer, OpSetViewport, OpDraw, OpBarrier,
                        OpCopyBufferToImage, OpCopyImage, OpDispatch, OpUnsupported, OpSetScissor, OpFillBuffer,
                        OpUpdateBuffer, OpCopyBuffer>;

// Bytes at the start of a captured draw's uniform block, before its push constants: the viewport
// (x, y, width, height, min depth, max depth), the framebuffer size and the byte offset of each bound
// buffer slot (descriptor offset plus dynamic offset). The SPIR-V shaders read it (spirv/module.h).
inline constexpr uint32_t kDrawHeaderBytes = 64;
// The header of a draw whose vertex shader reads gl_InstanceIndex: u32 16 is the draw's first instance
// (words 17-19 reserved, zero), which the interpreter adds to Tessera's instance index.
inline constexpr uint32_t kInstanceHeaderBytes = 80;

class Translator {
 public:
  Translator(std::string app, std::string device);
  ~Translator();

  void buffer_created(VkBuffer b, const VkBufferCreateInfo& ci);
  void image_created(VkImage i, const VkImageCreateInfo& ci, bool swapchain);
  void view_created(VkImageView v, const VkImageViewCreateInfo& ci);
  void sampler_created(VkSampler s, const VkSamplerCreateInfo& ci);
  void module_created(VkShaderModule m, const VkShaderModuleCreateInfo& ci);
  void pipeline_created(VkPipeline p, const VkGraphicsPipelineCreateInfo& ci);
  void pipeline_created(VkPipeline p, const VkComputePipelineCreateInfo& ci);
  void pipeline_layout_created(VkPipelineLayout l, const VkPipelineLayoutCreateInfo& ci);
  void set_layout_created(VkDescriptorSetLayout l, const VkDescriptorSetLayoutCreateInfo& ci);
  void sets_allocated(const VkDescriptorSetAllocateInfo& ai, const VkDescriptorSet* sets);
  void sets_updated(uint32_t n, const VkWriteDescriptorSet* w);
  void render_pass_created(VkRenderPass p, const VkRenderPassCreateInfo& ci);
  void framebuffer_created(VkFramebuffer f, const VkFramebufferCreateInfo& ci);
  void swapchain_created(VkSwapchainKHR s, const VkSwapchainCreateInfoKHR& ci);
  void swapchain_images(VkSwapchainKHR s, uint32_t n, const VkImage* images);
  std::vector<Op>& cb(VkCommandBuffer c);  // its recorded commands

  bool capturing() const;             // the current frame is one of TESSERA_CAPTURE_FRAMES
  void track_layouts(VkCommandBuffer c);  // outside capture: only image layouts change
  void submit(VkCommandBuffer c, DriverAccess& driver);
  void present(VkSwapchainKHR s, uint32_t image_index, DriverAccess& driver);
  void frame_presented();             // counts frames; writes the trace after the last one
  // After a submission of an application that never made a swapchain: its frames are its submissions
  // (as GFXReconstruct counts them), and the image it "presents" is the colour target (or its resolve)
  // of its last render pass.
  void submission_done(DriverAccess& driver);
  void abandon();                     // an error: no trace is written
  void device_destroyed();            // an application that stops early: the trace is not written

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tessera::capture
