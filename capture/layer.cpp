// VK_LAYER_TESSERA_capture: records chosen frames of any Vulkan application into a .tstrace that
// `tessera replay` renders (docs/vulkan-capture.md). The layer tracks every object and command buffer
// the application makes (command buffers are often recorded once and submitted every frame); during the
// captured frames each submission is translated into Tessera device commands, with the contents of the
// buffers and images it reads copied back from the driver at submit, before the submission runs.
#include <vulkan/vk_layer.h>
#include <vulkan/vulkan.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <variant>
#include <vector>

#include "capture/translate.h"

namespace tessera::capture {
namespace {

std::mutex g_mu;  // one lock for the layer's state: applications' threads meet here

template <class T> void* key(T h) { return *reinterpret_cast<void**>(h); }  // the loader's dispatch key

struct InstanceData {
  VkInstance instance = VK_NULL_HANDLE;
  PFN_vkGetInstanceProcAddr gipa = nullptr;
  PFN_vkDestroyInstance DestroyInstance = nullptr;
  PFN_vkCreateDevice CreateDevice = nullptr;
  PFN_vkGetPhysicalDeviceMemoryProperties GetPhysicalDeviceMemoryProperties = nullptr;
  PFN_vkGetPhysicalDeviceProperties GetPhysicalDeviceProperties = nullptr;
  std::string app_name;
};
std::unordered_map<void*, InstanceData> g_instances;
std::unordered_map<VkPhysicalDevice, void*> g_phys_instance;  // physical device -> instance key

struct DeviceData;
std::unordered_map<void*, std::unique_ptr<DeviceData>> g_devices;

#define TESSERA_DEVICE_FUNCS(X)                                                                             \
  X(DestroyDevice) X(GetDeviceQueue) X(CreateBuffer) X(DestroyBuffer) X(BindBufferMemory) X(AllocateMemory) \
  X(FreeMemory) X(MapMemory) X(UnmapMemory) X(CreateImage) X(DestroyImage) X(BindImageMemory)               \
  X(CreateImageView) X(CreateSampler) X(CreateShaderModule) X(CreateGraphicsPipelines)                      \
  X(CreatePipelineLayout) X(CreateDescriptorSetLayout) X(AllocateDescriptorSets) X(UpdateDescriptorSets)    \
  X(CreateRenderPass) X(CreateFramebuffer) X(CreateSwapchainKHR) X(GetSwapchainImagesKHR)                   \
  X(QueuePresentKHR) X(QueueSubmit) X(BeginCommandBuffer) X(ResetCommandBuffer) X(CmdBeginRenderPass)       \
  X(CmdNextSubpass) X(CmdEndRenderPass) X(CmdBindPipeline) X(CmdBindDescriptorSets) X(CmdPushConstants)     \
  X(CmdBindVertexBuffers) X(CmdBindIndexBuffer) X(CmdSetViewport) X(CmdSetScissor) X(CmdDraw)              \
  X(CmdDrawIndexed) X(CmdDrawIndirect) X(CmdDrawIndexedIndirect) X(CmdPipelineBarrier)                      \
  X(CmdCopyBufferToImage) X(CmdCopyImage) X(CmdBlitImage) X(CmdDispatch) X(CmdBeginRendering) X(CmdEndRendering) \
  X(CreateComputePipelines) X(CmdDispatchIndirect) X(CmdFillBuffer) X(CmdUpdateBuffer) X(CmdCopyBuffer)
#define TESSERA_HELPER_FUNCS(X)                                                                              \
  X(CreateCommandPool) X(DestroyCommandPool) X(AllocateCommandBuffers) X(EndCommandBuffer)                  \
  X(CmdCopyImageToBuffer) X(QueueWaitIdle) X(DeviceWaitIdle) X(GetBufferMemoryRequirements) \
  X(CreateFence) X(DestroyFence) X(WaitForFences) X(CreateSemaphore) X(DestroySemaphore)

struct DeviceData {
  VkDevice device = VK_NULL_HANDLE;
  PFN_vkGetDeviceProcAddr gdpa = nullptr;
  PFN_vkSetDeviceLoaderData set_loader_data = nullptr;
  VkPhysicalDeviceMemoryProperties mem{};
  std::string device_name;
#define X(f) PFN_vk##f f = nullptr;
  TESSERA_DEVICE_FUNCS(X) TESSERA_HELPER_FUNCS(X)
#undef X
  std::unordered_map<VkQueue, uint32_t> queue_family;
  std::unique_ptr<Translator> tr;
  std::string app_name;
};

DeviceData* dev_of(void* k) {
  auto it = g_devices.find(k);
  return it == g_devices.end() ? nullptr : it->second.get();
}

// ---- reading back what a submission reads (the driver's own copies, before the submission runs) ----

uint32_t host_memory_type(const DeviceData& d, uint32_t bits) {
  for (uint32_t i = 0; i < d.mem.memoryTypeCount; ++i)
    if ((bits >> i & 1) && (d.mem.memoryTypes[i].propertyFlags & (VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT)) ==
                               (VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT))
      return i;
  return UINT32_MAX;
}

class Readback final : public DriverAccess {
 public:
  Readback(DeviceData& d, VkQueue q) : d_(d), q_(q) {}
  // Copies of buffers and image subresources into host memory through one command buffer on `q`.
  std::vector<uint8_t> buffer(VkBuffer b, uint64_t offset, uint64_t size) override {
    return run(size, [&](VkCommandBuffer cb, VkBuffer dst) {
      VkBufferCopy c{offset, 0, size};
      d_.CmdCopyBuffer(cb, b, dst, 1, &c);
    });
  }
  std::vector<uint8_t> image(VkImage img, VkImageLayout layout, VkImageAspectFlags aspect, uint32_t level,
                             uint32_t layer, uint32_t w, uint32_t h, uint32_t texel_bytes) override {
    return run(uint64_t(w) * h * texel_bytes, [&](VkCommandBuffer cb, VkBuffer dst) {
      const bool keep = layout == VK_IMAGE_LAYOUT_GENERAL || layout == VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
      const VkImageLayout from = layout == VK_IMAGE_LAYOUT_UNDEFINED ? VK_IMAGE_LAYOUT_GENERAL : layout;
      VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
      b.srcAccessMask = VK_ACCESS_MEMORY_WRITE_BIT;
      b.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
      b.oldLayout = from;
      b.newLayout = keep ? from : VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
      b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
      b.image = img;
      b.subresourceRange = {aspect, level, 1, layer, 1};
      d_.CmdPipelineBarrier(cb, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr, 0, nullptr, 1, &b);
      VkBufferImageCopy c{};
      c.imageSubresource = {aspect, level, layer, 1};
      c.imageExtent = {w, h, 1};
      d_.CmdCopyImageToBuffer(cb, img, keep ? from : VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, dst, 1, &c);
      std::swap(b.oldLayout, b.newLayout);
      b.srcAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
      b.dstAccessMask = VK_ACCESS_MEMORY_READ_BIT;
      d_.CmdPipelineBarrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 0, nullptr, 0, nullptr, 1, &b);
    });
  }
  void wait_idle() override { d_.QueueWaitIdle(q_); }
  // Semaphores the next copy waits on (a present's), consumed once.
  std::vector<VkSemaphore> wait_semaphores;

 private:
  template <class F> std::vector<uint8_t> run(uint64_t size, F&& record) {
    std::vector<uint8_t> out(size);
    if (!size) return out;
    VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bi.size = size;
    bi.usage = VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    VkBuffer dst;
    if (d_.CreateBuffer(d_.device, &bi, nullptr, &dst) != VK_SUCCESS) throw CaptureError("readback buffer");
    VkMemoryRequirements req;
    d_.GetBufferMemoryRequirements(d_.device, dst, &req);
    VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    ai.allocationSize = req.size;
    ai.memoryTypeIndex = host_memory_type(d_, req.memoryTypeBits);
    VkDeviceMemory mem;
    if (ai.memoryTypeIndex == UINT32_MAX || d_.AllocateMemory(d_.device, &ai, nullptr, &mem) != VK_SUCCESS)
      throw CaptureError("no host-visible memory for a readback");
    d_.BindBufferMemory(d_.device, dst, mem, 0);
    VkCommandPoolCreateInfo pi{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
    pi.queueFamilyIndex = d_.queue_family[q_];
    VkCommandPool pool;
    d_.CreateCommandPool(d_.device, &pi, nullptr, &pool);
    VkCommandBufferAllocateInfo ci{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    ci.commandPool = pool;
    ci.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    ci.commandBufferCount = 1;
    VkCommandBuffer cb;
    d_.AllocateCommandBuffers(d_.device, &ci, &cb);
    if (d_.set_loader_data) d_.set_loader_data(d_.device, cb);  // our own dispatchable object
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    d_.BeginCommandBuffer(cb, &begin);
    record(cb, dst);
    d_.EndCommandBuffer(cb);
    VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
    si.commandBufferCount = 1;
    si.pCommandBuffers = &cb;
    std::vector<VkPipelineStageFlags> stages(wait_semaphores.size(), VK_PIPELINE_STAGE_ALL_COMMANDS_BIT);
    si.waitSemaphoreCount = uint32_t(wait_semaphores.size());
    si.pWaitSemaphores = wait_semaphores.data();
    si.pWaitDstStageMask = stages.data();
    d_.QueueSubmit(q_, 1, &si, VK_NULL_HANDLE);
    wait_semaphores.clear();
    d_.QueueWaitIdle(q_);
    void* p = nullptr;
    d_.MapMemory(d_.device, mem, 0, size, 0, &p);
    std::memcpy(out.data(), p, size);
    d_.UnmapMemory(d_.device, mem);
    d_.DestroyCommandPool(d_.device, pool, nullptr);
    d_.DestroyBuffer(d_.device, dst, nullptr);
    d_.FreeMemory(d_.device, mem, nullptr);
    return out;
  }
  DeviceData& d_;
  VkQueue q_;
};

// Errors of the layer go to stderr once; capturing stops, the application carries on.
void report(DeviceData& d, const std::exception& e) {
  std::fprintf(stderr, "VK_LAYER_TESSERA_capture: %s; capture abandoned\n", e.what());
  d.tr->abandon();
}

// ---- instance ----

VKAPI_ATTR VkResult VKAPI_CALL CreateInstance(const VkInstanceCreateInfo* ci, const VkAllocationCallbacks* a, VkInstance* out) {
  auto* link = static_cast<VkLayerInstanceCreateInfo*>(const_cast<void*>(ci->pNext));
  while (link && !(link->sType == VK_STRUCTURE_TYPE_LOADER_INSTANCE_CREATE_INFO && link->function == VK_LAYER_LINK_INFO))
    link = static_cast<VkLayerInstanceCreateInfo*>(const_cast<void*>(link->pNext));
  if (!link) return VK_ERROR_INITIALIZATION_FAILED;
  PFN_vkGetInstanceProcAddr gipa = link->u.pLayerInfo->pfnNextGetInstanceProcAddr;
  link->u.pLayerInfo = link->u.pLayerInfo->pNext;
  auto create = reinterpret_cast<PFN_vkCreateInstance>(gipa(VK_NULL_HANDLE, "vkCreateInstance"));
  VkResult r = create(ci, a, out);
  if (r != VK_SUCCESS) return r;
  std::lock_guard<std::mutex> lock(g_mu);
  InstanceData& d = g_instances[key(*out)];
  d.instance = *out;
  d.gipa = gipa;
  d.DestroyInstance = reinterpret_cast<PFN_vkDestroyInstance>(gipa(*out, "vkDestroyInstance"));
  d.CreateDevice = reinterpret_cast<PFN_vkCreateDevice>(gipa(*out, "vkCreateDevice"));
  d.GetPhysicalDeviceMemoryProperties =
      reinterpret_cast<PFN_vkGetPhysicalDeviceMemoryProperties>(gipa(*out, "vkGetPhysicalDeviceMemoryProperties"));
  d.GetPhysicalDeviceProperties = reinterpret_cast<PFN_vkGetPhysicalDeviceProperties>(gipa(*out, "vkGetPhysicalDeviceProperties"));
  if (ci->pApplicationInfo && ci->pApplicationInfo->pApplicationName) d.app_name = ci->pApplicationInfo->pApplicationName;
  auto enumerate = reinterpret_cast<PFN_vkEnumeratePhysicalDevices>(gipa(*out, "vkEnumeratePhysicalDevices"));
  uint32_t n = 0;
  enumerate(*out, &n, nullptr);
  std::vector<VkPhysicalDevice> pds(n);
  enumerate(*out, &n, pds.data());
  for (VkPhysicalDevice p : pds) g_phys_instance[p] = key(*out);
  return VK_SUCCESS;
}

VKAPI_ATTR void VKAPI_CALL DestroyInstance(VkInstance inst, const VkAllocationCallbacks* a) {
  PFN_vkDestroyInstance next;
  {
    std::lock_guard<std::mutex> lock(g_mu);
    next = g_instances[key(inst)].DestroyInstance;
    g_instances.erase(key(inst));
  }
  next(inst, a);
}

VKAPI_ATTR VkResult VKAPI_CALL CreateDevice(VkPhysicalDevice pd, const VkDeviceCreateInfo* ci, const VkAllocationCallbacks* a, VkDevice* out) {
  auto* link = static_cast<VkLayerDeviceCreateInfo*>(const_cast<void*>(ci->pNext));
  PFN_vkSetDeviceLoaderData set_data = nullptr;
  VkLayerDeviceCreateInfo* info = nullptr;
  for (auto* p = link; p; p = static_cast<VkLayerDeviceCreateInfo*>(const_cast<void*>(p->pNext))) {
    if (p->sType != VK_STRUCTURE_TYPE_LOADER_DEVICE_CREATE_INFO) continue;
    if (p->function == VK_LAYER_LINK_INFO && !info) info = p;
    if (p->function == VK_LOADER_DATA_CALLBACK) set_data = p->u.pfnSetDeviceLoaderData;
  }
  if (!info) return VK_ERROR_INITIALIZATION_FAILED;
  PFN_vkGetInstanceProcAddr gipa = info->u.pLayerInfo->pfnNextGetInstanceProcAddr;
  PFN_vkGetDeviceProcAddr gdpa = info->u.pLayerInfo->pfnNextGetDeviceProcAddr;
  info->u.pLayerInfo = info->u.pLayerInfo->pNext;
  InstanceData* inst;
  {
    std::lock_guard<std::mutex> lock(g_mu);
    inst = &g_instances[g_phys_instance[pd]];
  }
  auto create = reinterpret_cast<PFN_vkCreateDevice>(gipa(inst->instance, "vkCreateDevice"));
  VkResult r = create(pd, ci, a, out);
  if (r != VK_SUCCESS) return r;
  auto d = std::make_unique<DeviceData>();
  d->device = *out;
  d->gdpa = gdpa;
  d->set_loader_data = set_data;
  inst->GetPhysicalDeviceMemoryProperties(pd, &d->mem);
  VkPhysicalDeviceProperties props;
  inst->GetPhysicalDeviceProperties(pd, &props);
  d->device_name = props.deviceName;
  d->app_name = inst->app_name;
#define X(f) d->f = reinterpret_cast<PFN_vk##f>(gdpa(*out, "vk" #f));
  TESSERA_DEVICE_FUNCS(X) TESSERA_HELPER_FUNCS(X)
#undef X
  if (!d->CmdBeginRendering) d->CmdBeginRendering = reinterpret_cast<PFN_vkCmdBeginRendering>(gdpa(*out, "vkCmdBeginRenderingKHR"));
  if (!d->CmdEndRendering) d->CmdEndRendering = reinterpret_cast<PFN_vkCmdEndRendering>(gdpa(*out, "vkCmdEndRenderingKHR"));
  d->tr = std::make_unique<Translator>(d->app_name, d->device_name);
  std::lock_guard<std::mutex> lock(g_mu);
  g_devices[key(*out)] = std::move(d);
  return VK_SUCCESS;
}

// ---- device: object tracking ----

#define LOCKED_DEV(h)                             \
  std::lock_guard<std::mutex> lock(g_mu);         \
  DeviceData& d = *dev_of(key(h));                \
  Translator& T = *d.tr;                          \
  (void)T;

VKAPI_ATTR void VKAPI_CALL DestroyDevice(VkDevice dev, const VkAllocationCallbacks* a) {
  std::unique_ptr<DeviceData> d;
  {
    std::lock_guard<std::mutex> lock(g_mu);
    auto it = g_devices.find(key(dev));
    d = std::move(it->second);
    g_devices.erase(it);
  }
  d->tr->device_destroyed();
  d->DestroyDevice(dev, a);
}

VKAPI_ATTR void VKAPI_CALL GetDeviceQueue(VkDevice dev, uint32_t family, uint32_t index, VkQueue* q) {
  LOCKED_DEV(dev);
  d.GetDeviceQueue(dev, family, index, q);
  d.queue_family[*q] = family;
}

VKAPI_ATTR VkResult VKAPI_CALL CreateBuffer(VkDevice dev, const VkBufferCreateInfo* ci, const VkAllocationCallbacks* a, VkBuffer* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateBuffer(dev, ci, a, out);
  if (r == VK_SUCCESS) T.buffer_created(*out, *ci);
  return r;
}
VKAPI_ATTR void VKAPI_CALL DestroyBuffer(VkDevice dev, VkBuffer b, const VkAllocationCallbacks* a) {
  LOCKED_DEV(dev);
  d.DestroyBuffer(dev, b, a);
}
VKAPI_ATTR VkResult VKAPI_CALL BindBufferMemory(VkDevice dev, VkBuffer b, VkDeviceMemory m, VkDeviceSize off) {
  LOCKED_DEV(dev);
  return d.BindBufferMemory(dev, b, m, off);
}
VKAPI_ATTR VkResult VKAPI_CALL AllocateMemory(VkDevice dev, const VkMemoryAllocateInfo* ai, const VkAllocationCallbacks* a, VkDeviceMemory* m) {
  LOCKED_DEV(dev);
  return d.AllocateMemory(dev, ai, a, m);
}
VKAPI_ATTR void VKAPI_CALL FreeMemory(VkDevice dev, VkDeviceMemory m, const VkAllocationCallbacks* a) {
  LOCKED_DEV(dev);
  d.FreeMemory(dev, m, a);
}
VKAPI_ATTR VkResult VKAPI_CALL MapMemory(VkDevice dev, VkDeviceMemory m, VkDeviceSize o, VkDeviceSize s, VkMemoryMapFlags f, void** p) {
  LOCKED_DEV(dev);
  return d.MapMemory(dev, m, o, s, f, p);
}
VKAPI_ATTR void VKAPI_CALL UnmapMemory(VkDevice dev, VkDeviceMemory m) {
  LOCKED_DEV(dev);
  d.UnmapMemory(dev, m);
}
VKAPI_ATTR VkResult VKAPI_CALL CreateImage(VkDevice dev, const VkImageCreateInfo* ci, const VkAllocationCallbacks* a, VkImage* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateImage(dev, ci, a, out);
  if (r == VK_SUCCESS) T.image_created(*out, *ci, false);
  return r;
}
VKAPI_ATTR void VKAPI_CALL DestroyImage(VkDevice dev, VkImage i, const VkAllocationCallbacks* a) {
  LOCKED_DEV(dev);
  d.DestroyImage(dev, i, a);
}
VKAPI_ATTR VkResult VKAPI_CALL BindImageMemory(VkDevice dev, VkImage i, VkDeviceMemory m, VkDeviceSize off) {
  LOCKED_DEV(dev);
  return d.BindImageMemory(dev, i, m, off);
}
VKAPI_ATTR VkResult VKAPI_CALL CreateImageView(VkDevice dev, const VkImageViewCreateInfo* ci, const VkAllocationCallbacks* a, VkImageView* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateImageView(dev, ci, a, out);
  if (r == VK_SUCCESS) T.view_created(*out, *ci);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL CreateSampler(VkDevice dev, const VkSamplerCreateInfo* ci, const VkAllocationCallbacks* a, VkSampler* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateSampler(dev, ci, a, out);
  if (r == VK_SUCCESS) T.sampler_created(*out, *ci);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL CreateShaderModule(VkDevice dev, const VkShaderModuleCreateInfo* ci, const VkAllocationCallbacks* a, VkShaderModule* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateShaderModule(dev, ci, a, out);
  if (r == VK_SUCCESS) T.module_created(*out, *ci);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL CreateGraphicsPipelines(VkDevice dev, VkPipelineCache c, uint32_t n, const VkGraphicsPipelineCreateInfo* ci,
                                                       const VkAllocationCallbacks* a, VkPipeline* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateGraphicsPipelines(dev, c, n, ci, a, out);
  if (r == VK_SUCCESS)
    for (uint32_t i = 0; i < n; ++i) T.pipeline_created(out[i], ci[i]);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL CreateComputePipelines(VkDevice dev, VkPipelineCache c, uint32_t n, const VkComputePipelineCreateInfo* ci,
                                                      const VkAllocationCallbacks* a, VkPipeline* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateComputePipelines(dev, c, n, ci, a, out);
  if (r == VK_SUCCESS)
    for (uint32_t i = 0; i < n; ++i) T.pipeline_created(out[i], ci[i]);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL CreatePipelineLayout(VkDevice dev, const VkPipelineLayoutCreateInfo* ci, const VkAllocationCallbacks* a, VkPipelineLayout* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreatePipelineLayout(dev, ci, a, out);
  if (r == VK_SUCCESS) T.pipeline_layout_created(*out, *ci);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL CreateDescriptorSetLayout(VkDevice dev, const VkDescriptorSetLayoutCreateInfo* ci, const VkAllocationCallbacks* a,
                                                         VkDescriptorSetLayout* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateDescriptorSetLayout(dev, ci, a, out);
  if (r == VK_SUCCESS) T.set_layout_created(*out, *ci);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL AllocateDescriptorSets(VkDevice dev, const VkDescriptorSetAllocateInfo* ai, VkDescriptorSet* out) {
  LOCKED_DEV(dev);
  VkResult r = d.AllocateDescriptorSets(dev, ai, out);
  if (r == VK_SUCCESS) T.sets_allocated(*ai, out);
  return r;
}
VKAPI_ATTR void VKAPI_CALL UpdateDescriptorSets(VkDevice dev, uint32_t nw, const VkWriteDescriptorSet* w, uint32_t nc, const VkCopyDescriptorSet* c) {
  LOCKED_DEV(dev);
  d.UpdateDescriptorSets(dev, nw, w, nc, c);
  T.sets_updated(nw, w);
}
VKAPI_ATTR VkResult VKAPI_CALL CreateRenderPass(VkDevice dev, const VkRenderPassCreateInfo* ci, const VkAllocationCallbacks* a, VkRenderPass* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateRenderPass(dev, ci, a, out);
  if (r == VK_SUCCESS) T.render_pass_created(*out, *ci);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL CreateFramebuffer(VkDevice dev, const VkFramebufferCreateInfo* ci, const VkAllocationCallbacks* a, VkFramebuffer* out) {
  LOCKED_DEV(dev);
  VkResult r = d.CreateFramebuffer(dev, ci, a, out);
  if (r == VK_SUCCESS) T.framebuffer_created(*out, *ci);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL CreateSwapchainKHR(VkDevice dev, const VkSwapchainCreateInfoKHR* ci, const VkAllocationCallbacks* a, VkSwapchainKHR* out) {
  LOCKED_DEV(dev);
  VkSwapchainCreateInfoKHR c = *ci;
  c.imageUsage |= VK_IMAGE_USAGE_TRANSFER_SRC_BIT;  // so the layer can read the presented image back
  VkResult r = d.CreateSwapchainKHR(dev, &c, a, out);
  if (r != VK_SUCCESS) r = d.CreateSwapchainKHR(dev, ci, a, out);
  if (r == VK_SUCCESS) T.swapchain_created(*out, *ci);
  return r;
}
VKAPI_ATTR VkResult VKAPI_CALL GetSwapchainImagesKHR(VkDevice dev, VkSwapchainKHR s, uint32_t* n, VkImage* images) {
  LOCKED_DEV(dev);
  VkResult r = d.GetSwapchainImagesKHR(dev, s, n, images);
  if (images && (r == VK_SUCCESS || r == VK_INCOMPLETE)) T.swapchain_images(s, *n, images);
  return r;
}

// ---- command buffers: recorded always, translated when submitted inside the captured frames ----

VKAPI_ATTR VkResult VKAPI_CALL BeginCommandBuffer(VkCommandBuffer cb, const VkCommandBufferBeginInfo* bi) {
  LOCKED_DEV(cb);
  T.cb(cb).clear();
  return d.BeginCommandBuffer(cb, bi);
}
VKAPI_ATTR VkResult VKAPI_CALL ResetCommandBuffer(VkCommandBuffer cb, VkCommandBufferResetFlags f) {
  LOCKED_DEV(cb);
  T.cb(cb).clear();
  return d.ResetCommandBuffer(cb, f);
}
VKAPI_ATTR void VKAPI_CALL CmdBeginRenderPass(VkCommandBuffer cb, const VkRenderPassBeginInfo* bi, VkSubpassContents c) {
  LOCKED_DEV(cb);
  OpBeginRenderPass op{bi->renderPass, bi->framebuffer, {}, bi->renderArea};
  op.clears.assign(bi->pClearValues, bi->pClearValues + bi->clearValueCount);
  T.cb(cb).push_back(op);
  d.CmdBeginRenderPass(cb, bi, c);
}
VKAPI_ATTR void VKAPI_CALL CmdNextSubpass(VkCommandBuffer cb, VkSubpassContents c) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpNextSubpass{});
  d.CmdNextSubpass(cb, c);
}
VKAPI_ATTR void VKAPI_CALL CmdEndRenderPass(VkCommandBuffer cb) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpEndRenderPass{});
  d.CmdEndRenderPass(cb);
}
VKAPI_ATTR void VKAPI_CALL CmdBeginRendering(VkCommandBuffer cb, const VkRenderingInfo* ri) {
  LOCKED_DEV(cb);
  OpBeginRendering op;
  op.width = ri->renderArea.offset.x + ri->renderArea.extent.width;
  op.height = ri->renderArea.offset.y + ri->renderArea.extent.height;
  op.area = ri->renderArea;
  op.colors.assign(ri->pColorAttachments, ri->pColorAttachments + ri->colorAttachmentCount);
  if (ri->pDepthAttachment) op.depth = *ri->pDepthAttachment, op.has_depth = ri->pDepthAttachment->imageView != VK_NULL_HANDLE;
  T.cb(cb).push_back(op);
  d.CmdBeginRendering(cb, ri);
}
VKAPI_ATTR void VKAPI_CALL CmdEndRendering(VkCommandBuffer cb) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpEndRenderPass{});
  d.CmdEndRendering(cb);
}
VKAPI_ATTR void VKAPI_CALL CmdBindPipeline(VkCommandBuffer cb, VkPipelineBindPoint bp, VkPipeline p) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpBindPipeline{bp, p});
  d.CmdBindPipeline(cb, bp, p);
}
VKAPI_ATTR void VKAPI_CALL CmdBindDescriptorSets(VkCommandBuffer cb, VkPipelineBindPoint bp, VkPipelineLayout l, uint32_t first, uint32_t n,
                                                 const VkDescriptorSet* sets, uint32_t nd, const uint32_t* dyn) {
  LOCKED_DEV(cb);
  OpBindSets op{bp, first, std::vector<VkDescriptorSet>(sets, sets + n), std::vector<uint32_t>(dyn, dyn + nd)};
  T.cb(cb).push_back(op);
  d.CmdBindDescriptorSets(cb, bp, l, first, n, sets, nd, dyn);
}
VKAPI_ATTR void VKAPI_CALL CmdPushConstants(VkCommandBuffer cb, VkPipelineLayout l, VkShaderStageFlags s, uint32_t off, uint32_t size, const void* v) {
  LOCKED_DEV(cb);
  const uint8_t* p = static_cast<const uint8_t*>(v);
  T.cb(cb).push_back(OpPushConstants{off, std::vector<uint8_t>(p, p + size)});
  d.CmdPushConstants(cb, l, s, off, size, v);
}
VKAPI_ATTR void VKAPI_CALL CmdBindVertexBuffers(VkCommandBuffer cb, uint32_t first, uint32_t n, const VkBuffer* b, const VkDeviceSize* o) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpBindVertexBuffers{first, std::vector<VkBuffer>(b, b + n), std::vector<VkDeviceSize>(o, o + n)});
  d.CmdBindVertexBuffers(cb, first, n, b, o);
}
VKAPI_ATTR void VKAPI_CALL CmdBindIndexBuffer(VkCommandBuffer cb, VkBuffer b, VkDeviceSize o, VkIndexType t) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpBindIndexBuffer{b, o, t});
  d.CmdBindIndexBuffer(cb, b, o, t);
}
VKAPI_ATTR void VKAPI_CALL CmdSetViewport(VkCommandBuffer cb, uint32_t first, uint32_t n, const VkViewport* v) {
  LOCKED_DEV(cb);
  if (first == 0 && n) T.cb(cb).push_back(OpSetViewport{v[0]});
  d.CmdSetViewport(cb, first, n, v);
}
VKAPI_ATTR void VKAPI_CALL CmdSetScissor(VkCommandBuffer cb, uint32_t first, uint32_t n, const VkRect2D* s) {
  LOCKED_DEV(cb);
  if (first == 0 && n) T.cb(cb).push_back(OpSetScissor{s[0]});
  d.CmdSetScissor(cb, first, n, s);
}
VKAPI_ATTR void VKAPI_CALL CmdDraw(VkCommandBuffer cb, uint32_t vc, uint32_t ic, uint32_t fv, uint32_t fi) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpDraw{false, vc, ic, fv, 0, fi, VK_NULL_HANDLE, 0, 0, 0});
  d.CmdDraw(cb, vc, ic, fv, fi);
}
VKAPI_ATTR void VKAPI_CALL CmdDrawIndexed(VkCommandBuffer cb, uint32_t n, uint32_t ic, uint32_t first, int32_t vo, uint32_t fi) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpDraw{true, n, ic, first, vo, fi, VK_NULL_HANDLE, 0, 0, 0});
  d.CmdDrawIndexed(cb, n, ic, first, vo, fi);
}
VKAPI_ATTR void VKAPI_CALL CmdDrawIndirect(VkCommandBuffer cb, VkBuffer b, VkDeviceSize o, uint32_t n, uint32_t stride) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpDraw{false, 0, 0, 0, 0, 0, b, o, n, stride});
  d.CmdDrawIndirect(cb, b, o, n, stride);
}
VKAPI_ATTR void VKAPI_CALL CmdDrawIndexedIndirect(VkCommandBuffer cb, VkBuffer b, VkDeviceSize o, uint32_t n, uint32_t stride) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpDraw{true, 0, 0, 0, 0, 0, b, o, n, stride});
  d.CmdDrawIndexedIndirect(cb, b, o, n, stride);
}
VKAPI_ATTR void VKAPI_CALL CmdPipelineBarrier(VkCommandBuffer cb, VkPipelineStageFlags s, VkPipelineStageFlags ds, VkDependencyFlags f, uint32_t nm,
                                              const VkMemoryBarrier* m, uint32_t nb, const VkBufferMemoryBarrier* b, uint32_t ni,
                                              const VkImageMemoryBarrier* im) {
  LOCKED_DEV(cb);
  OpBarrier op;
  for (uint32_t i = 0; i < ni; ++i) op.layouts.push_back({im[i].image, im[i].newLayout});
  T.cb(cb).push_back(op);
  d.CmdPipelineBarrier(cb, s, ds, f, nm, m, nb, b, ni, im);
}
VKAPI_ATTR void VKAPI_CALL CmdCopyBufferToImage(VkCommandBuffer cb, VkBuffer src, VkImage dst, VkImageLayout l, uint32_t n, const VkBufferImageCopy* r) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpCopyBufferToImage{src, dst, std::vector<VkBufferImageCopy>(r, r + n)});
  d.CmdCopyBufferToImage(cb, src, dst, l, n, r);
}
VKAPI_ATTR void VKAPI_CALL CmdCopyImage(VkCommandBuffer cb, VkImage s, VkImageLayout sl, VkImage dst, VkImageLayout dl, uint32_t n, const VkImageCopy* r) {
  LOCKED_DEV(cb);
  if (n) T.cb(cb).push_back(OpCopyImage{s, dst, n, r[0].extent, r[0].srcOffset, r[0].dstOffset, r[0].srcSubresource.mipLevel, r[0].dstSubresource.mipLevel, "vkCmdCopyImage"});
  d.CmdCopyImage(cb, s, sl, dst, dl, n, r);
}
VKAPI_ATTR void VKAPI_CALL CmdBlitImage(VkCommandBuffer cb, VkImage s, VkImageLayout sl, VkImage dst, VkImageLayout dl, uint32_t n, const VkImageBlit* r,
                                        VkFilter f) {
  LOCKED_DEV(cb);
  if (n) {
    const VkExtent3D se{uint32_t(r[0].srcOffsets[1].x - r[0].srcOffsets[0].x), uint32_t(r[0].srcOffsets[1].y - r[0].srcOffsets[0].y), 1};
    const bool same = r[0].dstOffsets[1].x - r[0].dstOffsets[0].x == r[0].srcOffsets[1].x - r[0].srcOffsets[0].x &&
                      r[0].dstOffsets[1].y - r[0].dstOffsets[0].y == r[0].srcOffsets[1].y - r[0].srcOffsets[0].y;
    if (same) T.cb(cb).push_back(OpCopyImage{s, dst, n, se, r[0].srcOffsets[0], r[0].dstOffsets[0], r[0].srcSubresource.mipLevel, r[0].dstSubresource.mipLevel, "vkCmdBlitImage"});
    else T.cb(cb).push_back(OpUnsupported{"vkCmdBlitImage with scaling"});
  }
  d.CmdBlitImage(cb, s, sl, dst, dl, n, r, f);
}
VKAPI_ATTR void VKAPI_CALL CmdFillBuffer(VkCommandBuffer cb, VkBuffer b, VkDeviceSize o, VkDeviceSize size, uint32_t data) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpFillBuffer{b, o, size, data});
  d.CmdFillBuffer(cb, b, o, size, data);
}
VKAPI_ATTR void VKAPI_CALL CmdUpdateBuffer(VkCommandBuffer cb, VkBuffer b, VkDeviceSize o, VkDeviceSize size, const void* data) {
  LOCKED_DEV(cb);
  const uint8_t* p = static_cast<const uint8_t*>(data);
  T.cb(cb).push_back(OpUpdateBuffer{b, o, std::vector<uint8_t>(p, p + size)});  // copied now, as vkCmdUpdateBuffer does
  d.CmdUpdateBuffer(cb, b, o, size, data);
}
VKAPI_ATTR void VKAPI_CALL CmdCopyBuffer(VkCommandBuffer cb, VkBuffer src, VkBuffer dst, uint32_t n, const VkBufferCopy* r) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpCopyBuffer{src, dst, std::vector<VkBufferCopy>(r, r + n)});
  d.CmdCopyBuffer(cb, src, dst, n, r);
}
VKAPI_ATTR void VKAPI_CALL CmdDispatch(VkCommandBuffer cb, uint32_t x, uint32_t y, uint32_t z) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpDispatch{x, y, z, VK_NULL_HANDLE, 0});
  d.CmdDispatch(cb, x, y, z);
}
VKAPI_ATTR void VKAPI_CALL CmdDispatchIndirect(VkCommandBuffer cb, VkBuffer b, VkDeviceSize o) {
  LOCKED_DEV(cb);
  T.cb(cb).push_back(OpDispatch{0, 0, 0, b, o});
  d.CmdDispatchIndirect(cb, b, o);
}

// ---- submission and presentation: where frames are counted and captured ----

VKAPI_ATTR VkResult VKAPI_CALL QueueSubmit(VkQueue q, uint32_t n, const VkSubmitInfo* si, VkFence f) {
  {
    LOCKED_DEV(q);
    if (T.capturing()) {
      Readback rb(d, q);
      try {
        for (uint32_t i = 0; i < n; ++i)
          for (uint32_t k = 0; k < si[i].commandBufferCount; ++k) T.submit(si[i].pCommandBuffers[k], rb);
      } catch (const std::exception& e) {
        report(d, e);
      }
    } else {
      for (uint32_t i = 0; i < n; ++i)
        for (uint32_t k = 0; k < si[i].commandBufferCount; ++k) T.track_layouts(si[i].pCommandBuffers[k]);
    }
  }
  std::lock_guard<std::mutex> lock(g_mu);
  DeviceData& d = *dev_of(key(q));
  const VkResult r = d.QueueSubmit(q, n, si, f);
  Readback rb(d, q);
  d.tr->submission_done(rb);
  return r;
}

VKAPI_ATTR VkResult VKAPI_CALL QueuePresentKHR(VkQueue q, const VkPresentInfoKHR* pi) {
  std::lock_guard<std::mutex> lock(g_mu);
  DeviceData& d = *dev_of(key(q));
  VkPresentInfoKHR p = *pi;
  if (d.tr->capturing() && pi->swapchainCount >= 1) {
    Readback rb(d, q);
    rb.wait_semaphores.assign(pi->pWaitSemaphores, pi->pWaitSemaphores + pi->waitSemaphoreCount);
    try {
      d.tr->present(pi->pSwapchains[0], pi->pImageIndices[0], rb);
    } catch (const std::exception& e) {
      report(d, e);
    }
    // The readback waited on the application's semaphores (and finished), so the present waits on nothing.
    if (rb.wait_semaphores.empty()) p.waitSemaphoreCount = 0, p.pWaitSemaphores = nullptr;
  }
  d.tr->frame_presented();
  return d.QueuePresentKHR(q, &p);
}

// ---- dispatch ----

PFN_vkVoidFunction device_func(const char* name) {
#define X(f) if (!std::strcmp(name, "vk" #f)) return reinterpret_cast<PFN_vkVoidFunction>(&f);
  TESSERA_DEVICE_FUNCS(X)
#undef X
  if (!std::strcmp(name, "vkCmdBeginRenderingKHR")) return reinterpret_cast<PFN_vkVoidFunction>(&CmdBeginRendering);
  if (!std::strcmp(name, "vkCmdEndRenderingKHR")) return reinterpret_cast<PFN_vkVoidFunction>(&CmdEndRendering);
  return nullptr;
}

}  // namespace
}  // namespace tessera::capture

using namespace tessera::capture;

extern "C" {

VK_LAYER_EXPORT VKAPI_ATTR PFN_vkVoidFunction VKAPI_CALL tessera_capture_GetDeviceProcAddr(VkDevice dev, const char* name);

VK_LAYER_EXPORT VKAPI_ATTR PFN_vkVoidFunction VKAPI_CALL tessera_capture_GetInstanceProcAddr(VkInstance inst, const char* name) {
  if (!std::strcmp(name, "vkGetInstanceProcAddr")) return reinterpret_cast<PFN_vkVoidFunction>(&tessera_capture_GetInstanceProcAddr);
  if (!std::strcmp(name, "vkCreateInstance")) return reinterpret_cast<PFN_vkVoidFunction>(&CreateInstance);
  if (!std::strcmp(name, "vkDestroyInstance")) return reinterpret_cast<PFN_vkVoidFunction>(&DestroyInstance);
  if (!std::strcmp(name, "vkCreateDevice")) return reinterpret_cast<PFN_vkVoidFunction>(&CreateDevice);
  if (!std::strcmp(name, "vkGetDeviceProcAddr")) return reinterpret_cast<PFN_vkVoidFunction>(&tessera_capture_GetDeviceProcAddr);
  if (PFN_vkVoidFunction f = device_func(name)) return f;
  if (!inst) return nullptr;
  PFN_vkGetInstanceProcAddr next;
  {
    std::lock_guard<std::mutex> lock(g_mu);
    next = g_instances[key(inst)].gipa;
  }
  return next ? next(inst, name) : nullptr;
}

VK_LAYER_EXPORT VKAPI_ATTR PFN_vkVoidFunction VKAPI_CALL tessera_capture_GetDeviceProcAddr(VkDevice dev, const char* name) {
  if (!std::strcmp(name, "vkGetDeviceProcAddr")) return reinterpret_cast<PFN_vkVoidFunction>(&tessera_capture_GetDeviceProcAddr);
  PFN_vkGetDeviceProcAddr next;
  {
    std::lock_guard<std::mutex> lock(g_mu);
    DeviceData* d = dev_of(key(dev));
    if (!d) return nullptr;
    next = d->gdpa;
  }
  if (!next(dev, name)) return nullptr;  // not provided below (e.g. an extension not enabled)
  if (PFN_vkVoidFunction f = device_func(name)) return f;
  return next(dev, name);
}

VK_LAYER_EXPORT VKAPI_ATTR VkResult VKAPI_CALL vkNegotiateLoaderLayerInterfaceVersion(VkNegotiateLayerInterface* v) {
  if (v->loaderLayerInterfaceVersion < 2) return VK_ERROR_INITIALIZATION_FAILED;
  v->loaderLayerInterfaceVersion = 2;
  v->pfnGetInstanceProcAddr = &tessera_capture_GetInstanceProcAddr;
  v->pfnGetDeviceProcAddr = &tessera_capture_GetDeviceProcAddr;
  v->pfnGetPhysicalDeviceProcAddr = nullptr;
  return VK_SUCCESS;
}

}  // extern "C"
