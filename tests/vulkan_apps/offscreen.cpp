// A Vulkan test application with no window: renders one frame offscreen and writes the image the
// driver produced (RGBA8, tightly packed). Modes:
//   quad       two triangles (16-bit indices) covering the pixel rectangle [8.1, 40.1) x [4.3, 20.3) of a
//              64x48 target in a flat colour: 32 x 16 = 512 pixel centres inside
//   mesh-msaa  a textured, indexed diamond at 4x MSAA with a resolve, texture uploaded through a staging
//              buffer and vkCmdCopyBufferToImage
// Usage: tessera_vk_offscreen MODE SPIRV_DIR OUT.rgba
#include <vulkan/vulkan.h>

#include "vk_util.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

using namespace vkapp;  // dev, mem_props, CHECK and the helpers of vk_util.h

namespace {

constexpr uint32_t W = 64, H = 48;

}  // namespace

int main(int argc, char** argv) {
  vkapp::app_name = "offscreen";
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s quad|mesh-msaa SPIRV_DIR OUT.rgba\n", argv[0]);
    return 2;
  }
  const std::string mode = argv[1], spv = argv[2];
  const bool msaa = mode == "mesh-msaa";
  if (!msaa && mode != "quad") return 2;
  const VkSampleCountFlagBits samples = msaa ? VK_SAMPLE_COUNT_4_BIT : VK_SAMPLE_COUNT_1_BIT;

  const VkQueue q = create_device(msaa ? "tessera-offscreen-mesh-msaa" : "tessera-offscreen-quad", VK_API_VERSION_1_1, nullptr, false);

  const VkFormat cf = VK_FORMAT_R8G8B8A8_UNORM, df = VK_FORMAT_D32_SFLOAT;
  VkImage color = make_image(cf, samples, VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT, W, H);
  VkImage resolve = msaa ? make_image(cf, VK_SAMPLE_COUNT_1_BIT, VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT, W, H) : VK_NULL_HANDLE;
  VkImage depth = make_image(df, samples, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT, W, H);
  VkImage tex = make_image(cf, VK_SAMPLE_COUNT_1_BIT, VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT, 4, 4);
  std::vector<VkImageView> views = {make_view(color, cf, VK_IMAGE_ASPECT_COLOR_BIT)};
  if (msaa) views.push_back(make_view(resolve, cf, VK_IMAGE_ASPECT_COLOR_BIT));
  views.push_back(make_view(depth, df, VK_IMAGE_ASPECT_DEPTH_BIT));
  VkImageView tex_view = make_view(tex, cf, VK_IMAGE_ASPECT_COLOR_BIT);

  // Render pass: colour (cleared), its resolve (MSAA), depth (cleared, not stored).
  std::vector<VkAttachmentDescription> att;
  VkAttachmentDescription a{};
  a.format = cf;
  a.samples = samples;
  a.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
  a.storeOp = msaa ? VK_ATTACHMENT_STORE_OP_DONT_CARE : VK_ATTACHMENT_STORE_OP_STORE;
  a.stencilLoadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
  a.stencilStoreOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
  a.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
  a.finalLayout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
  att.push_back(a);
  if (msaa) {
    a.samples = VK_SAMPLE_COUNT_1_BIT;
    a.loadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
    a.storeOp = VK_ATTACHMENT_STORE_OP_STORE;
    att.push_back(a);
  }
  a.format = df;
  a.samples = samples;
  a.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
  a.storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
  a.finalLayout = VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL;
  att.push_back(a);
  VkAttachmentReference cref{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL}, rref{1, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL},
      dref{msaa ? 2u : 1u, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL};
  VkSubpassDescription sub{};
  sub.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
  sub.colorAttachmentCount = 1;
  sub.pColorAttachments = &cref;
  sub.pResolveAttachments = msaa ? &rref : nullptr;
  sub.pDepthStencilAttachment = &dref;
  VkRenderPassCreateInfo rpi{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
  rpi.attachmentCount = uint32_t(att.size());
  rpi.pAttachments = att.data();
  rpi.subpassCount = 1;
  rpi.pSubpasses = &sub;
  VkRenderPass rp;
  CHECK(vkCreateRenderPass(dev, &rpi, nullptr, &rp));
  VkFramebufferCreateInfo fbi{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
  fbi.renderPass = rp;
  fbi.attachmentCount = uint32_t(views.size());
  fbi.pAttachments = views.data();
  fbi.width = W;
  fbi.height = H;
  fbi.layers = 1;
  VkFramebuffer fb;
  CHECK(vkCreateFramebuffer(dev, &fbi, nullptr, &fb));

  // Descriptors: a uniform block (tint) and the texture.
  VkDescriptorSetLayoutBinding lb[2] = {{0, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1, VK_SHADER_STAGE_FRAGMENT_BIT, nullptr},
                                        {1, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1, VK_SHADER_STAGE_FRAGMENT_BIT, nullptr}};
  VkDescriptorSetLayoutCreateInfo dli{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  dli.bindingCount = 2;
  dli.pBindings = lb;
  VkDescriptorSetLayout dsl;
  CHECK(vkCreateDescriptorSetLayout(dev, &dli, nullptr, &dsl));
  VkPushConstantRange pcr{VK_SHADER_STAGE_FRAGMENT_BIT, 0, 4};
  VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  pli.setLayoutCount = 1;
  pli.pSetLayouts = &dsl;
  pli.pushConstantRangeCount = 1;
  pli.pPushConstantRanges = &pcr;
  VkPipelineLayout pl;
  CHECK(vkCreatePipelineLayout(dev, &pli, nullptr, &pl));

  VkPipelineShaderStageCreateInfo st[2] = {{VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO}, {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO}};
  st[0].stage = VK_SHADER_STAGE_VERTEX_BIT;
  st[0].module = load_module(spv + "/flat.vert.spv");
  st[0].pName = "main";
  st[1].stage = VK_SHADER_STAGE_FRAGMENT_BIT;
  st[1].module = load_module(spv + "/flat.frag.spv");
  st[1].pName = "main";
  VkVertexInputBindingDescription vb{0, 16, VK_VERTEX_INPUT_RATE_VERTEX};
  VkVertexInputAttributeDescription va[2] = {{0, 0, VK_FORMAT_R32G32_SFLOAT, 0}, {1, 0, VK_FORMAT_R32G32_SFLOAT, 8}};
  VkPipelineVertexInputStateCreateInfo vi{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
  vi.vertexBindingDescriptionCount = 1;
  vi.pVertexBindingDescriptions = &vb;
  vi.vertexAttributeDescriptionCount = 2;
  vi.pVertexAttributeDescriptions = va;
  VkPipelineInputAssemblyStateCreateInfo ia{VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO};
  ia.topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
  VkViewport viewport{0, 0, float(W), float(H), 0, 1};
  VkRect2D scissor{{0, 0}, {W, H}};
  VkPipelineViewportStateCreateInfo vps{VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO};
  vps.viewportCount = 1;
  vps.pViewports = &viewport;
  vps.scissorCount = 1;
  vps.pScissors = &scissor;
  VkPipelineRasterizationStateCreateInfo rs{VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO};
  rs.polygonMode = VK_POLYGON_MODE_FILL;
  rs.cullMode = VK_CULL_MODE_NONE;
  rs.lineWidth = 1.0f;
  VkPipelineMultisampleStateCreateInfo ms{VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO};
  ms.rasterizationSamples = samples;
  VkPipelineDepthStencilStateCreateInfo ds{VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO};
  ds.depthTestEnable = VK_TRUE;
  ds.depthWriteEnable = VK_TRUE;
  ds.depthCompareOp = VK_COMPARE_OP_LESS;
  VkPipelineColorBlendAttachmentState cba{};
  cba.colorWriteMask = 0xF;
  VkPipelineColorBlendStateCreateInfo cb{VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO};
  cb.attachmentCount = 1;
  cb.pAttachments = &cba;
  VkGraphicsPipelineCreateInfo gpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
  gpi.stageCount = 2;
  gpi.pStages = st;
  gpi.pVertexInputState = &vi;
  gpi.pInputAssemblyState = &ia;
  gpi.pViewportState = &vps;
  gpi.pRasterizationState = &rs;
  gpi.pMultisampleState = &ms;
  gpi.pDepthStencilState = &ds;
  gpi.pColorBlendState = &cb;
  gpi.layout = pl;
  gpi.renderPass = rp;
  VkPipeline pipe;
  CHECK(vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &gpi, nullptr, &pipe));

  // Geometry (pixel coordinates to NDC, Vulkan's y down) and 16-bit indices.
  auto nx = [](float x) { return 2.0f * x / float(W) - 1.0f; };
  auto ny = [](float y) { return 2.0f * y / float(H) - 1.0f; };
  std::vector<float> verts;
  if (msaa) {
    const float c[4][2] = {{32.3f, 3.7f}, {58.6f, 24.2f}, {32.3f, 44.9f}, {5.1f, 24.2f}};
    const float t[4][2] = {{0.5f, 0.0f}, {1.0f, 0.5f}, {0.5f, 1.0f}, {0.0f, 0.5f}};
    for (int i = 0; i < 4; ++i) verts.insert(verts.end(), {nx(c[i][0]), ny(c[i][1]), t[i][0], t[i][1]});
  } else {
    const float c[4][2] = {{8.1f, 4.3f}, {40.1f, 4.3f}, {40.1f, 20.3f}, {8.1f, 20.3f}};
    for (int i = 0; i < 4; ++i) verts.insert(verts.end(), {nx(c[i][0]), ny(c[i][1]), 0.0f, 0.0f});
  }
  const uint16_t idx[6] = {0, 1, 2, 0, 2, 3};
  Buf vbuf = make_buffer(verts.size() * 4, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, verts.data());
  Buf ibuf = make_buffer(sizeof idx, VK_BUFFER_USAGE_INDEX_BUFFER_BIT, idx);
  const float tint[4] = {0.2f, 0.4f, 0.6f, 1.0f};
  Buf ubuf = make_buffer(16, VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, tint);
  uint8_t texels[4 * 4 * 4];
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      const bool on = (x + y) & 1;
      const uint8_t v[4] = {uint8_t(on ? 255 : 40), uint8_t(on ? 255 : 120), uint8_t(on ? 255 : 200), 255};
      std::memcpy(texels + (y * 4 + x) * 4, v, 4);
    }
  Buf staging = make_buffer(sizeof texels, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, texels);
  Buf readback = make_buffer(W * H * 4, VK_BUFFER_USAGE_TRANSFER_DST_BIT, nullptr);

  VkSamplerCreateInfo si{VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO};
  si.magFilter = si.minFilter = VK_FILTER_LINEAR;
  si.addressModeU = si.addressModeV = si.addressModeW = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
  si.maxLod = 0.0f;
  VkSampler sampler;
  CHECK(vkCreateSampler(dev, &si, nullptr, &sampler));
  VkDescriptorPoolSize ps[2] = {{VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1}, {VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1}};
  VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  dpi.maxSets = 1;
  dpi.poolSizeCount = 2;
  dpi.pPoolSizes = ps;
  VkDescriptorPool pool;
  CHECK(vkCreateDescriptorPool(dev, &dpi, nullptr, &pool));
  VkDescriptorSetAllocateInfo dai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  dai.descriptorPool = pool;
  dai.descriptorSetCount = 1;
  dai.pSetLayouts = &dsl;
  VkDescriptorSet set;
  CHECK(vkAllocateDescriptorSets(dev, &dai, &set));
  VkDescriptorBufferInfo dbi{ubuf.b, 0, 16};
  VkDescriptorImageInfo dii{sampler, tex_view, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
  VkWriteDescriptorSet w[2] = {{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET}, {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET}};
  w[0].dstSet = set;
  w[0].dstBinding = 0;
  w[0].descriptorCount = 1;
  w[0].descriptorType = VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
  w[0].pBufferInfo = &dbi;
  w[1].dstSet = set;
  w[1].dstBinding = 1;
  w[1].descriptorCount = 1;
  w[1].descriptorType = VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER;
  w[1].pImageInfo = &dii;
  vkUpdateDescriptorSets(dev, 2, w, 0, nullptr);

  VkCommandPoolCreateInfo cpi{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
  cpi.queueFamilyIndex = 0;
  VkCommandPool cp;
  CHECK(vkCreateCommandPool(dev, &cpi, nullptr, &cp));
  VkCommandBufferAllocateInfo cai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  cai.commandPool = cp;
  cai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  cai.commandBufferCount = 1;
  VkCommandBuffer cmd;
  CHECK(vkAllocateCommandBuffers(dev, &cai, &cmd));
  VkCommandBufferBeginInfo bbi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  CHECK(vkBeginCommandBuffer(cmd, &bbi));
  barrier(cmd, tex, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL);
  VkBufferImageCopy bic{};
  bic.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
  bic.imageExtent = {4, 4, 1};
  vkCmdCopyBufferToImage(cmd, staging.b, tex, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &bic);
  barrier(cmd, tex, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL);
  VkClearValue clears[3];
  clears[0].color = {{0.0f, 0.0f, 0.0f, 1.0f}};
  clears[1] = clears[0];
  clears[msaa ? 2 : 1].depthStencil = {1.0f, 0};
  VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
  rbi.renderPass = rp;
  rbi.framebuffer = fb;
  rbi.renderArea = {{0, 0}, {W, H}};
  rbi.clearValueCount = msaa ? 3 : 2;
  rbi.pClearValues = clears;
  vkCmdBeginRenderPass(cmd, &rbi, VK_SUBPASS_CONTENTS_INLINE);
  vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipe);
  vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pl, 0, 1, &set, 0, nullptr);
  const float textured = msaa ? 1.0f : 0.0f;
  vkCmdPushConstants(cmd, pl, VK_SHADER_STAGE_FRAGMENT_BIT, 0, 4, &textured);
  VkDeviceSize zero = 0;
  vkCmdBindVertexBuffers(cmd, 0, 1, &vbuf.b, &zero);
  vkCmdBindIndexBuffer(cmd, ibuf.b, 0, VK_INDEX_TYPE_UINT16);
  vkCmdDrawIndexed(cmd, 6, 1, 0, 0, 0);
  vkCmdEndRenderPass(cmd);
  VkBufferImageCopy out{};
  out.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
  out.imageExtent = {W, H, 1};
  vkCmdCopyImageToBuffer(cmd, msaa ? resolve : color, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, readback.b, 1, &out);
  CHECK(vkEndCommandBuffer(cmd));
  VkSubmitInfo sbi{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  sbi.commandBufferCount = 1;
  sbi.pCommandBuffers = &cmd;
  CHECK(vkQueueSubmit(q, 1, &sbi, VK_NULL_HANDLE));
  CHECK(vkQueueWaitIdle(q));
  std::ofstream f(argv[3], std::ios::binary);
  f.write(static_cast<const char*>(readback.p), W * H * 4);
  vkDestroyDevice(dev, nullptr);
  vkDestroyInstance(instance, nullptr);
  return f ? 0 : 1;
}
