// What the Vulkan test applications (offscreen.cpp, passes.cpp) share: one device with its memory
// properties, host-visible buffers, single-level 2D images and views, SPIR-V modules read from files and
// a full image barrier. An application sets vkapp::app_name (the prefix of its error lines) and calls
// create_device before the other helpers; any failure prints one line and exits with 1.
#pragma once

#include <vulkan/vulkan.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace vkapp {

inline const char* app_name = "vkapp";
inline VkInstance instance = VK_NULL_HANDLE;
inline VkDevice dev = VK_NULL_HANDLE;
inline VkPhysicalDeviceMemoryProperties mem_props{};

}  // namespace vkapp

#define CHECK(x)                                                                    \
  do {                                                                              \
    VkResult r_ = (x);                                                              \
    if (r_ != VK_SUCCESS) {                                                         \
      std::fprintf(stderr, "%s: %s failed (%d)\n", vkapp::app_name, #x, int(r_));   \
      std::exit(1);                                                                 \
    }                                                                               \
  } while (0)

namespace vkapp {

// The instance, the first physical device, its memory properties and a device with one queue of family 0
// (lavapipe has one); `device_next` is chained into VkDeviceCreateInfo (features). Returns the queue.
// Exits with 1 without a device, and with 3 when `require_api` and the device is below `api_version`.
inline VkQueue create_device(const char* application, uint32_t api_version, const void* device_next, bool require_api) {
  VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
  app.pApplicationName = application;
  app.apiVersion = api_version;
  VkInstanceCreateInfo ici{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
  ici.pApplicationInfo = &app;
  CHECK(vkCreateInstance(&ici, nullptr, &instance));
  uint32_t n = 1;
  VkPhysicalDevice pd;
  const VkResult er = vkEnumeratePhysicalDevices(instance, &n, &pd);
  if ((er != VK_SUCCESS && er != VK_INCOMPLETE) || n == 0) std::exit(1);
  vkGetPhysicalDeviceMemoryProperties(pd, &mem_props);
  if (require_api) {
    VkPhysicalDeviceProperties props;
    vkGetPhysicalDeviceProperties(pd, &props);
    if (props.apiVersion < api_version) {
      std::fprintf(stderr, "%s: the device's Vulkan version is below the one asked for\n", app_name);
      std::exit(3);
    }
  }
  float prio = 1.0f;
  VkDeviceQueueCreateInfo qi{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
  qi.queueFamilyIndex = 0;
  qi.queueCount = 1;
  qi.pQueuePriorities = &prio;
  VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
  dci.pNext = device_next;
  dci.queueCreateInfoCount = 1;
  dci.pQueueCreateInfos = &qi;
  CHECK(vkCreateDevice(pd, &dci, nullptr, &dev));
  VkQueue q;
  vkGetDeviceQueue(dev, 0, 0, &q);
  return q;
}

inline uint32_t memory_type(uint32_t bits, VkMemoryPropertyFlags want) {
  for (uint32_t i = 0; i < mem_props.memoryTypeCount; ++i)
    if ((bits >> i & 1) && (mem_props.memoryTypes[i].propertyFlags & want) == want) return i;
  std::fprintf(stderr, "%s: no memory type\n", app_name);
  std::exit(1);
}

struct Buf {
  VkBuffer b;
  VkDeviceMemory m;
  void* p;
};

// A host-visible, coherent, mapped buffer, filled from `data` when it is not null.
inline Buf make_buffer(VkDeviceSize size, VkBufferUsageFlags usage, const void* data) {
  Buf r{};
  VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  bi.size = size;
  bi.usage = usage;
  CHECK(vkCreateBuffer(dev, &bi, nullptr, &r.b));
  VkMemoryRequirements req;
  vkGetBufferMemoryRequirements(dev, r.b, &req);
  VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  ai.allocationSize = req.size;
  ai.memoryTypeIndex = memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT);
  CHECK(vkAllocateMemory(dev, &ai, nullptr, &r.m));
  CHECK(vkBindBufferMemory(dev, r.b, r.m, 0));
  CHECK(vkMapMemory(dev, r.m, 0, size, 0, &r.p));
  if (data) std::memcpy(r.p, data, size);
  return r;
}

inline VkImage make_image(VkFormat f, VkSampleCountFlagBits samples, VkImageUsageFlags usage, uint32_t w, uint32_t h) {
  VkImageCreateInfo ci{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
  ci.imageType = VK_IMAGE_TYPE_2D;
  ci.format = f;
  ci.extent = {w, h, 1};
  ci.mipLevels = 1;
  ci.arrayLayers = 1;
  ci.samples = samples;
  ci.tiling = VK_IMAGE_TILING_OPTIMAL;
  ci.usage = usage;
  VkImage img;
  CHECK(vkCreateImage(dev, &ci, nullptr, &img));
  VkMemoryRequirements req;
  vkGetImageMemoryRequirements(dev, img, &req);
  VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
  ai.allocationSize = req.size;
  ai.memoryTypeIndex = memory_type(req.memoryTypeBits, 0);
  VkDeviceMemory m;
  CHECK(vkAllocateMemory(dev, &ai, nullptr, &m));
  CHECK(vkBindImageMemory(dev, img, m, 0));
  return img;
}

inline VkImageView make_view(VkImage img, VkFormat f, VkImageAspectFlags aspect) {
  VkImageViewCreateInfo vi{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
  vi.image = img;
  vi.viewType = VK_IMAGE_VIEW_TYPE_2D;
  vi.format = f;
  vi.subresourceRange = {aspect, 0, 1, 0, 1};
  VkImageView v;
  CHECK(vkCreateImageView(dev, &vi, nullptr, &v));
  return v;
}

inline VkShaderModule load_module(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::vector<char> code((std::istreambuf_iterator<char>(f)), {});
  if (code.empty()) {
    std::fprintf(stderr, "%s: cannot read %s\n", app_name, path.c_str());
    std::exit(1);
  }
  VkShaderModuleCreateInfo ci{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
  ci.codeSize = code.size();
  ci.pCode = reinterpret_cast<const uint32_t*>(code.data());
  VkShaderModule m;
  CHECK(vkCreateShaderModule(dev, &ci, nullptr, &m));
  return m;
}

// Every earlier command's writes before every later command's accesses, with a layout transition.
inline void barrier(VkCommandBuffer cb, VkImage img, VkImageLayout from, VkImageLayout to) {
  VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
  b.srcAccessMask = VK_ACCESS_MEMORY_WRITE_BIT;
  b.dstAccessMask = VK_ACCESS_MEMORY_READ_BIT | VK_ACCESS_MEMORY_WRITE_BIT;
  b.oldLayout = from;
  b.newLayout = to;
  b.srcQueueFamilyIndex = b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
  b.image = img;
  b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
  vkCmdPipelineBarrier(cb, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 0, nullptr, 0, nullptr, 1, &b);
}

}  // namespace vkapp
