// A second Vulkan test application with no window (see offscreen.cpp): one frame offscreen, the image
// the driver produced written as RGBA8. Modes:
//   compute   a compute dispatch (4 workgroups of 64, shared memory, barriers, atomics) writes the
//             vertices of 4 quads into a storage buffer; a draw without vertex buffers pulls them from it.
//             64x48; quad g covers pixel rectangle [4.1 + 30 (g % 2), +24) x [4.3 + 20 (g / 2), +16):
//             24 x 16 = 384 pixel centres each, 1536 in all.
//   deferred  one render pass of two subpasses: a G-buffer (albedo RGBA8, normal RGBA16F, depth D32)
//             from an indexed grid mesh, then a full-target lighting triangle reading the G-buffer through
//             input attachments; optional size W H (default 64 48).
//   formats   64x48, five 16 x 16 quads from vertex formats other than 32-bit floats (R16G16_SNORM
//             positions, R8G8B8A8_UNORM colours, R32_UINT and R16G16_SINT codes): a triangle strip, a fan,
//             an indexed list drawn with first instance 1 (its per-instance offset moves it), and an
//             indexed strip of two quads cut by a primitive restart (0xFFFF).
//   dynamic   the `formats` frame through dynamic rendering (vkCmdBeginRendering, Vulkan 1.3) instead of
//             a VkRenderPass.
//   state     64x48 into a B8G8R8A8_UNORM target with a D16_UNORM depth buffer: a dynamic scissor
//             (vkCmdSetScissor) and a pipeline's static one with odd edges, two quads whose depths differ
//             by less than a 16-bit code, gl_InstanceIndex with a first instance, R16G16_SSCALED /
//             A2B10G10R10_UNORM_PACK32 / R8G8_USCALED attributes, per-instance data and a storage buffer
//             written by vkCmdFillBuffer / vkCmdUpdateBuffer / vkCmdCopyBuffer in the same submission,
//             vertex and fragment shaders that write the storage buffer (atomics and stores), and a second
//             render pass whose fragment shader shows what they wrote.
// Usage: tessera_vk_passes MODE SPIRV_DIR OUT.rgba [W H]
#include <vulkan/vulkan.h>

#include "vk_util.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

using namespace vkapp;  // dev, mem_props, CHECK and the helpers of vk_util.h

namespace {

uint32_t W = 64, H = 48;

VkPipelineShaderStageCreateInfo stage(VkShaderStageFlagBits s, VkShaderModule m) {
  VkPipelineShaderStageCreateInfo st{VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
  st.stage = s;
  st.module = m;
  st.pName = "main";
  return st;
}

// Fixed-function state shared by the graphics pipelines: full-target viewport, no culling.
struct Fixed {
  VkViewport viewport;
  VkRect2D scissor;
  VkPipelineViewportStateCreateInfo vps{VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO};
  VkPipelineRasterizationStateCreateInfo rs{VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO};
  VkPipelineMultisampleStateCreateInfo ms{VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO};
  VkPipelineInputAssemblyStateCreateInfo ia{VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO};
  VkPipelineDepthStencilStateCreateInfo ds{VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO};
  VkPipelineColorBlendAttachmentState cba[2]{};
  VkPipelineColorBlendStateCreateInfo cb{VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO};
  Fixed(uint32_t targets, bool depth) {
    viewport = {0, 0, float(W), float(H), 0, 1};
    scissor = {{0, 0}, {W, H}};
    vps.viewportCount = 1;
    vps.pViewports = &viewport;
    vps.scissorCount = 1;
    vps.pScissors = &scissor;
    rs.polygonMode = VK_POLYGON_MODE_FILL;
    rs.cullMode = VK_CULL_MODE_NONE;
    rs.lineWidth = 1.0f;
    ms.rasterizationSamples = VK_SAMPLE_COUNT_1_BIT;
    ia.topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
    ds.depthTestEnable = depth;
    ds.depthWriteEnable = depth;
    ds.depthCompareOp = VK_COMPARE_OP_LESS;
    cba[0].colorWriteMask = cba[1].colorWriteMask = 0xF;
    cb.attachmentCount = targets;
    cb.pAttachments = cba;
  }
  void into(VkGraphicsPipelineCreateInfo& g) {
    g.pViewportState = &vps;
    g.pRasterizationState = &rs;
    g.pMultisampleState = &ms;
    g.pInputAssemblyState = &ia;
    g.pDepthStencilState = &ds;
    g.pColorBlendState = &cb;
  }
};

VkDescriptorSet one_set(VkDescriptorSetLayout dsl, const std::vector<VkDescriptorPoolSize>& sizes) {
  VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  dpi.maxSets = 1;
  dpi.poolSizeCount = uint32_t(sizes.size());
  dpi.pPoolSizes = sizes.data();
  VkDescriptorPool pool;
  CHECK(vkCreateDescriptorPool(dev, &dpi, nullptr, &pool));
  VkDescriptorSetAllocateInfo dai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  dai.descriptorPool = pool;
  dai.descriptorSetCount = 1;
  dai.pSetLayouts = &dsl;
  VkDescriptorSet set;
  CHECK(vkAllocateDescriptorSets(dev, &dai, &set));
  return set;
}
VkDescriptorSetLayout set_layout(const std::vector<VkDescriptorSetLayoutBinding>& b) {
  VkDescriptorSetLayoutCreateInfo dli{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  dli.bindingCount = uint32_t(b.size());
  dli.pBindings = b.data();
  VkDescriptorSetLayout dsl;
  CHECK(vkCreateDescriptorSetLayout(dev, &dli, nullptr, &dsl));
  return dsl;
}
VkPipelineLayout pipeline_layout(VkDescriptorSetLayout dsl, uint32_t push_bytes, VkShaderStageFlags push_stages) {
  VkPushConstantRange pcr{push_stages, 0, push_bytes};
  VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  pli.setLayoutCount = 1;
  pli.pSetLayouts = &dsl;
  pli.pushConstantRangeCount = push_bytes ? 1 : 0;
  pli.pPushConstantRanges = &pcr;
  VkPipelineLayout pl;
  CHECK(vkCreatePipelineLayout(dev, &pli, nullptr, &pl));
  return pl;
}
VkAttachmentDescription attachment(VkFormat f, VkAttachmentStoreOp store, VkImageLayout final_layout) {
  VkAttachmentDescription a{};
  a.format = f;
  a.samples = VK_SAMPLE_COUNT_1_BIT;
  a.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
  a.storeOp = store;
  a.stencilLoadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
  a.stencilStoreOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
  a.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
  a.finalLayout = final_layout;
  return a;
}

}  // namespace

int main(int argc, char** argv) {
  vkapp::app_name = "passes";
  if (argc != 4 && argc != 6) {
    std::fprintf(stderr, "usage: %s compute|deferred|formats|dynamic|state SPIRV_DIR OUT.rgba [W H]\n", argv[0]);
    return 2;
  }
  const std::string mode = argv[1], spv = argv[2];
  const bool deferred = mode == "deferred", dynamic = mode == "dynamic", formats = mode == "formats" || dynamic;
  const bool state = mode == "state";
  if (!deferred && !formats && !state && mode != "compute") return 2;
  if (argc == 6) W = uint32_t(std::atoi(argv[4])), H = uint32_t(std::atoi(argv[5]));
  if (W == 0 || H == 0 || W > 8192 || H > 8192) return 2;

  VkPhysicalDeviceDynamicRenderingFeatures drf{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DYNAMIC_RENDERING_FEATURES};
  drf.dynamicRendering = VK_TRUE;
  // state: storage buffer writes from vertex and fragment shaders.
  VkPhysicalDeviceFeatures2 f2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2};
  f2.features.vertexPipelineStoresAndAtomics = VK_TRUE;
  f2.features.fragmentStoresAndAtomics = VK_TRUE;
  // dynamic: Vulkan 1.3 with dynamic rendering (create_device exits with 3 without it).
  const VkQueue q = create_device(deferred ? "tessera-passes-deferred" : dynamic ? "tessera-passes-dynamic" : formats ? "tessera-passes-formats" : state ? "tessera-passes-state" : "tessera-passes-compute",
                                  dynamic ? VK_API_VERSION_1_3 : VK_API_VERSION_1_1, dynamic ? static_cast<const void*>(&drf) : state ? &f2 : nullptr, dynamic);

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

  const VkFormat cf = state ? VK_FORMAT_B8G8R8A8_UNORM : VK_FORMAT_R8G8B8A8_UNORM, nf = VK_FORMAT_R16G16B16A16_SFLOAT, df = VK_FORMAT_D32_SFLOAT;
  VkImage out_image = make_image(cf, VK_SAMPLE_COUNT_1_BIT, VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT, W, H);
  VkImageView out_view = make_view(out_image, cf, VK_IMAGE_ASPECT_COLOR_BIT);
  Buf readback = make_buffer(VkDeviceSize(W) * H * 4, VK_BUFFER_USAGE_TRANSFER_DST_BIT, nullptr);
  VkClearValue clears[4];
  clears[0].color = {{0.0f, 0.0f, 0.0f, 1.0f}};
  clears[1] = clears[2] = clears[0];
  clears[3].depthStencil = {1.0f, 0};

  if (state) {
    W = 64, H = 48;
    const VkFormat zf = VK_FORMAT_D16_UNORM;
    VkImage zimg = make_image(zf, VK_SAMPLE_COUNT_1_BIT, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT, W, H);
    VkImageView views[2] = {out_view, make_view(zimg, zf, VK_IMAGE_ASPECT_DEPTH_BIT)};
    // Pass 1: colour (cleared, kept for pass 2) and D16 depth; pass 2: the colour loaded.
    VkAttachmentDescription a1[2] = {attachment(cf, VK_ATTACHMENT_STORE_OP_STORE, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL),
                                     attachment(zf, VK_ATTACHMENT_STORE_OP_DONT_CARE, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL)};
    VkAttachmentDescription a2 = attachment(cf, VK_ATTACHMENT_STORE_OP_STORE, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL);
    a2.loadOp = VK_ATTACHMENT_LOAD_OP_LOAD;
    a2.initialLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
    VkAttachmentReference cref{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL}, zref{1, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL};
    VkSubpassDescription sub{};
    sub.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
    sub.colorAttachmentCount = 1;
    sub.pColorAttachments = &cref;
    sub.pDepthStencilAttachment = &zref;
    VkRenderPassCreateInfo rpi{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
    rpi.attachmentCount = 2;
    rpi.pAttachments = a1;
    rpi.subpassCount = 1;
    rpi.pSubpasses = &sub;
    VkRenderPass rp1, rp2;
    CHECK(vkCreateRenderPass(dev, &rpi, nullptr, &rp1));
    VkSubpassDescription sub2 = sub;
    sub2.pDepthStencilAttachment = nullptr;
    rpi.attachmentCount = 1;
    rpi.pAttachments = &a2;
    rpi.pSubpasses = &sub2;
    CHECK(vkCreateRenderPass(dev, &rpi, nullptr, &rp2));
    VkFramebufferCreateInfo fbi{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
    fbi.renderPass = rp1;
    fbi.attachmentCount = 2;
    fbi.pAttachments = views;
    fbi.width = W;
    fbi.height = H;
    fbi.layers = 1;
    VkFramebuffer fb1, fb2;
    CHECK(vkCreateFramebuffer(dev, &fbi, nullptr, &fb1));
    fbi.renderPass = rp2;
    fbi.attachmentCount = 1;
    CHECK(vkCreateFramebuffer(dev, &fbi, nullptr, &fb2));

    // The storage buffer: vmax, frags, one word per pixel. The host leaves garbage (0xFF bytes) in it
    // and in the per-instance buffer; the command buffer's transfers set them.
    const VkDeviceSize stats_bytes = 8 + 64 * 48 * 4;
    std::vector<uint8_t> garbage(stats_bytes, 0xFF);
    Buf stats = make_buffer(stats_bytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT, garbage.data());
    const uint8_t inst_garbage[8] = {200, 200, 200, 200, 200, 200, 200, 200};
    Buf ibuf = make_buffer(8, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT, inst_garbage);
    Buf staging = make_buffer(8, VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT, inst_garbage);
    VkDescriptorSetLayout dsl = set_layout({{0, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, nullptr}});
    VkPipelineLayout pl = pipeline_layout(dsl, 12, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT);
    VkDescriptorSet set = one_set(dsl, {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1}});
    VkDescriptorBufferInfo dbi{stats.b, 0, VK_WHOLE_SIZE};
    VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    w.dstSet = set;
    w.descriptorCount = 1;
    w.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    w.pBufferInfo = &dbi;
    vkUpdateDescriptorSets(dev, 1, &w, 0, nullptr);

    VkPipelineShaderStageCreateInfo st[2] = {stage(VK_SHADER_STAGE_VERTEX_BIT, load_module(spv + "/state.vert.spv")),
                                             stage(VK_SHADER_STAGE_FRAGMENT_BIT, load_module(spv + "/state.frag.spv"))};
    VkVertexInputBindingDescription vb[2] = {{0, 8, VK_VERTEX_INPUT_RATE_VERTEX}, {1, 2, VK_VERTEX_INPUT_RATE_INSTANCE}};
    VkVertexInputAttributeDescription va[3] = {{0, 0, VK_FORMAT_R16G16_SSCALED, 0}, {1, 0, VK_FORMAT_A2B10G10R10_UNORM_PACK32, 4},
                                               {2, 1, VK_FORMAT_R8G8_USCALED, 0}};
    VkPipelineVertexInputStateCreateInfo vi{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
    vi.vertexBindingDescriptionCount = 2;
    vi.pVertexBindingDescriptions = vb;
    vi.vertexAttributeDescriptionCount = 3;
    vi.pVertexAttributeDescriptions = va;
    // Pipeline 0: dynamic scissor; pipeline 1: the static scissor [27, 34) x [3, 12).
    const VkDynamicState dyn_scissor = VK_DYNAMIC_STATE_SCISSOR;
    VkPipelineDynamicStateCreateInfo dsi{VK_STRUCTURE_TYPE_PIPELINE_DYNAMIC_STATE_CREATE_INFO};
    dsi.dynamicStateCount = 1;
    dsi.pDynamicStates = &dyn_scissor;
    VkPipeline pipes[2];
    for (int k = 0; k < 2; ++k) {
      Fixed fx(1, true);
      if (k == 1) fx.scissor = {{27, 3}, {7, 9}};
      VkGraphicsPipelineCreateInfo gpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
      gpi.stageCount = 2;
      gpi.pStages = st;
      gpi.pVertexInputState = &vi;
      fx.into(gpi);
      if (k == 0) gpi.pDynamicState = &dsi;
      gpi.layout = pl;
      gpi.renderPass = rp1;
      CHECK(vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &gpi, nullptr, &pipes[k]));
    }
    VkPipelineShaderStageCreateInfo sst[2] = {stage(VK_SHADER_STAGE_VERTEX_BIT, load_module(spv + "/show.vert.spv")),
                                              stage(VK_SHADER_STAGE_FRAGMENT_BIT, load_module(spv + "/show.frag.spv"))};
    VkPipelineVertexInputStateCreateInfo svi = vi;
    svi.vertexBindingDescriptionCount = 1;
    svi.vertexAttributeDescriptionCount = 1;
    VkPipeline show;
    {
      Fixed fx(1, false);
      VkGraphicsPipelineCreateInfo gpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
      gpi.stageCount = 2;
      gpi.pStages = sst;
      gpi.pVertexInputState = &svi;
      fx.into(gpi);
      gpi.layout = pl;
      gpi.renderPass = rp2;
      CHECK(vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &gpi, nullptr, &show));
    }

    // Vertices: R16G16_SSCALED pixel position, A2B10G10R10 colour; six per quad (a list).
    struct V {
      int16_t x, y;
      uint32_t c;
    };
    auto pack = [](uint32_t r, uint32_t g, uint32_t b) { return r | (g << 10) | (b << 20) | (3u << 30); };
    std::vector<V> verts;
    auto quad = [&](int16_t x0, int16_t y0, int16_t x1, int16_t y1, uint32_t c) {
      verts.insert(verts.end(), {V{x0, y0, c}, V{x1, y0, c}, V{x0, y1, c}, V{x0, y1, c}, V{x1, y0, c}, V{x1, y1, c}});
    };
    // 10-bit codes 0, 341, 682, 1023 are 8-bit 0, 85, 170, 255 exactly.
    quad(0, 0, 64, 48, pack(341, 682, 1023));   // 0: the whole target (scissored)
    quad(36, 2, 52, 14, pack(1023, 0, 0));      // 6: red, depth 30000.3 / 65535
    quad(44, 6, 60, 18, pack(0, 1023, 0));      // 12: green, depth 30000.1 / 65535: the same 16-bit code
    quad(40, 10, 48, 20, pack(0, 0, 1023));     // 18: blue, depth 29990 / 65535: in front
    quad(2, 24, 10, 32, pack(682, 341, 341));   // 24: instanced: moved 10 px right per gl_InstanceIndex
    verts.insert(verts.end(), {V{40, 26, pack(0, 341, 682)}, V{62, 26, pack(0, 341, 682)}, V{40, 46, pack(0, 341, 682)}});  // 30: counted
    quad(2, 36, 14, 46, 0);                     // 33: the second pass's quad
    Buf vbuf = make_buffer(verts.size() * sizeof(V), VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, verts.data());

    // Transfers: the storage buffer zeroed; the per-instance offsets (instances 0..3, R8G8) zeroed, then
    // instance 3's set to (0, 8) by a copy from a buffer written by vkCmdUpdateBuffer.
    vkCmdFillBuffer(cmd, stats.b, 0, VK_WHOLE_SIZE, 0);
    vkCmdFillBuffer(cmd, ibuf.b, 0, 8, 0);
    const uint8_t upd[8] = {0, 0, 0, 0, 0, 0, 0, 8};
    vkCmdUpdateBuffer(cmd, staging.b, 0, 8, upd);
    VkMemoryBarrier tb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    tb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    tb.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &tb, 0, nullptr, 0, nullptr);
    const VkBufferCopy bc{4, 4, 4};
    vkCmdCopyBuffer(cmd, staging.b, ibuf.b, 1, &bc);
    tb.dstAccessMask = VK_ACCESS_VERTEX_ATTRIBUTE_READ_BIT | VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_VERTEX_INPUT_BIT | VK_PIPELINE_STAGE_VERTEX_SHADER_BIT | VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT,
                         0, 1, &tb, 0, nullptr, 0, nullptr);

    VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
    rbi.renderPass = rp1;
    rbi.framebuffer = fb1;
    rbi.renderArea = {{0, 0}, {W, H}};
    VkClearValue cv[2];
    cv[0].color = {{0.0f, 0.0f, 0.0f, 1.0f}};
    cv[1].depthStencil = {1.0f, 0};
    rbi.clearValueCount = 2;
    rbi.pClearValues = cv;
    vkCmdBeginRenderPass(cmd, &rbi, VK_SUBPASS_CONTENTS_INLINE);
    VkBuffer bufs[2] = {vbuf.b, ibuf.b};
    VkDeviceSize offs[2] = {0, 0};
    vkCmdBindVertexBuffers(cmd, 0, 2, bufs, offs);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pl, 0, 1, &set, 0, nullptr);
    struct Push {
      float depth;
      uint32_t step, count;
    };
    auto push = [&](float depth, uint32_t step, uint32_t count) {
      const Push p{depth, step, count};
      vkCmdPushConstants(cmd, pl, VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof p, &p);
    };
    const VkRect2D full{{0, 0}, {W, H}}, cut{{5, 3}, {21, 17}};
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipes[0]);
    vkCmdSetScissor(cmd, 0, 1, &cut);
    push(0.99f, 0, 0);
    vkCmdDraw(cmd, 6, 1, 0, 0);               // the whole target, cut to [5, 26) x [3, 20)
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipes[1]);
    vkCmdDraw(cmd, 6, 1, 0, 0);               // the whole target, cut to the static [27, 34) x [3, 12)
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipes[0]);
    vkCmdSetScissor(cmd, 0, 1, &full);
    push(30000.3f / 65535.0f, 0, 0);
    vkCmdDraw(cmd, 6, 1, 6, 0);
    push(30000.1f / 65535.0f, 0, 0);
    vkCmdDraw(cmd, 6, 1, 12, 0);
    push(29990.0f / 65535.0f, 0, 0);
    vkCmdDraw(cmd, 6, 1, 18, 0);
    push(0.5f, 10, 0);
    vkCmdDraw(cmd, 6, 2, 24, 2);              // instances 2 and 3: 20 and 30 px right
    push(0.5f, 0, 1);
    vkCmdDraw(cmd, 3, 1, 30, 0);              // counted: 220 fragments
    vkCmdEndRenderPass(cmd);
    VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_VERTEX_SHADER_BIT | VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT, VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT, 0, 1, &mb, 0,
                         nullptr, 0, nullptr);
    rbi.renderPass = rp2;
    rbi.framebuffer = fb2;
    rbi.clearValueCount = 0;
    vkCmdBeginRenderPass(cmd, &rbi, VK_SUBPASS_CONTENTS_INLINE);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, show);
    vkCmdBindVertexBuffers(cmd, 0, 1, &vbuf.b, offs);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pl, 0, 1, &set, 0, nullptr);
    vkCmdDraw(cmd, 6, 1, 33, 0);
    vkCmdEndRenderPass(cmd);
  } else if (formats) {
    VkAttachmentDescription a = attachment(cf, VK_ATTACHMENT_STORE_OP_STORE, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL);
    VkAttachmentReference cref{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL};
    VkSubpassDescription sub{};
    sub.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
    sub.colorAttachmentCount = 1;
    sub.pColorAttachments = &cref;
    VkRenderPassCreateInfo rpi{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
    rpi.attachmentCount = 1;
    rpi.pAttachments = &a;
    rpi.subpassCount = 1;
    rpi.pSubpasses = &sub;
    VkRenderPass rp = VK_NULL_HANDLE;
    VkFramebuffer fb = VK_NULL_HANDLE;
    if (!dynamic) {
      CHECK(vkCreateRenderPass(dev, &rpi, nullptr, &rp));
      VkFramebufferCreateInfo fbi{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
      fbi.renderPass = rp;
      fbi.attachmentCount = 1;
      fbi.pAttachments = &out_view;
      fbi.width = W;
      fbi.height = H;
      fbi.layers = 1;
      CHECK(vkCreateFramebuffer(dev, &fbi, nullptr, &fb));
    }
    VkPipelineRenderingCreateInfo prci{VK_STRUCTURE_TYPE_PIPELINE_RENDERING_CREATE_INFO};
    prci.colorAttachmentCount = 1;
    prci.pColorAttachmentFormats = &cf;
    VkDescriptorSetLayout empty = set_layout({});
    VkPipelineLayout pl = pipeline_layout(empty, 4, VK_SHADER_STAGE_VERTEX_BIT);
    VkPipelineShaderStageCreateInfo st[2] = {stage(VK_SHADER_STAGE_VERTEX_BIT, load_module(spv + "/formats.vert.spv")),
                                             stage(VK_SHADER_STAGE_FRAGMENT_BIT, load_module(spv + "/pulled.frag.spv"))};
    VkVertexInputBindingDescription vb[2] = {{0, 16, VK_VERTEX_INPUT_RATE_VERTEX}, {1, 8, VK_VERTEX_INPUT_RATE_INSTANCE}};
    VkVertexInputAttributeDescription va[5] = {{0, 0, VK_FORMAT_R16G16_SNORM, 0}, {1, 0, VK_FORMAT_R8G8B8A8_UNORM, 4},
                                               {2, 0, VK_FORMAT_R32_UINT, 8}, {3, 0, VK_FORMAT_R16G16_SINT, 12},
                                               {4, 1, VK_FORMAT_R32G32_SFLOAT, 0}};
    VkPipelineVertexInputStateCreateInfo vi{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
    vi.vertexBindingDescriptionCount = 2;
    vi.pVertexBindingDescriptions = vb;
    vi.vertexAttributeDescriptionCount = 5;
    vi.pVertexAttributeDescriptions = va;
    // One pipeline per topology: strip, strip with primitive restart, fan, list.
    VkPipeline pipes[4];
    const VkPrimitiveTopology topo[4] = {VK_PRIMITIVE_TOPOLOGY_TRIANGLE_STRIP, VK_PRIMITIVE_TOPOLOGY_TRIANGLE_STRIP,
                                         VK_PRIMITIVE_TOPOLOGY_TRIANGLE_FAN, VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST};
    for (int k = 0; k < 4; ++k) {
      Fixed fx(1, false);
      fx.ia.topology = topo[k];
      fx.ia.primitiveRestartEnable = k == 1;
      VkGraphicsPipelineCreateInfo gpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
      gpi.stageCount = 2;
      gpi.pStages = st;
      gpi.pVertexInputState = &vi;
      fx.into(gpi);
      gpi.layout = pl;
      gpi.renderPass = rp;
      if (dynamic) gpi.pNext = &prci;
      CHECK(vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &gpi, nullptr, &pipes[k]));
    }
    // Vertices: 16 bytes each (snorm16 x2, unorm8 x4, uint32, sint16 x2). Quad q's corners in strip order.
    struct V {
      int16_t x, y;
      uint8_t c[4];
      uint32_t code;
      int16_t s[2];
    };
    auto snx = [](float px) { return int16_t(std::lround((2.0f * px / float(W) - 1.0f) * 32767.0f)); };
    auto sny = [](float px) { return int16_t(std::lround((2.0f * px / float(H) - 1.0f) * 32767.0f)); };
    std::vector<V> verts;
    auto quad = [&](float x0, float y0, bool fan, uint8_t r, uint8_t g, uint8_t b, uint32_t code, int16_t s0, int16_t s1) {
      const float xs[4] = {x0, x0 + 16, x0, x0 + 16}, ys[4] = {y0, y0, y0 + 16, y0 + 16};
      const int order_strip[4] = {0, 1, 2, 3}, order_fan[4] = {0, 1, 3, 2};
      for (int i = 0; i < 4; ++i) {
        const int k = fan ? order_fan[i] : order_strip[i];
        verts.push_back(V{snx(xs[k]), sny(ys[k]), {r, g, b, 255}, code, {s0, s1}});
      }
    };
    quad(4.1f, 4.3f, false, 200, 100, 50, 0, 0, 0);                 // 0-3: strip (mode 0); the list reuses them
    quad(24.1f, 4.3f, true, 0, 0, 0, 40 | (220u << 8), -90, 30);    // 4-7: fan (mode 1): 40, 220, 120
    quad(4.1f, 28.3f, false, 0, 0, 0, 10 | (20u << 8), -5, 25);     // 8-11: restart strip, first quad: 10, 20, 30
    quad(24.1f, 28.3f, false, 0, 0, 0, 250 | (5u << 8), -100, 100); // 12-15: second quad: 250, 5, 200
    // Per instance: instance 0 in place, instance 1 moved 40 px right (the list draws only instance 1).
    const float inst[4] = {0.0f, 0.0f, 2.0f * 40.0f / float(W), 0.0f};
    const uint16_t list_idx[6] = {0, 1, 2, 2, 1, 3};
    const uint16_t restart_idx[9] = {8, 9, 10, 11, 0xFFFF, 12, 13, 14, 15};
    Buf vbuf = make_buffer(verts.size() * sizeof(V), VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, verts.data());
    Buf ibuf = make_buffer(sizeof inst, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, inst);
    Buf lbuf = make_buffer(sizeof list_idx, VK_BUFFER_USAGE_INDEX_BUFFER_BIT, list_idx);
    Buf rbuf = make_buffer(sizeof restart_idx, VK_BUFFER_USAGE_INDEX_BUFFER_BIT, restart_idx);
    VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
    rbi.renderPass = rp;
    rbi.framebuffer = fb;
    rbi.renderArea = {{0, 0}, {W, H}};
    rbi.clearValueCount = 1;
    rbi.pClearValues = clears;
    VkRenderingAttachmentInfo rai{VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO};
    rai.imageView = out_view;
    rai.imageLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL;
    rai.loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
    rai.storeOp = VK_ATTACHMENT_STORE_OP_STORE;
    rai.clearValue = clears[0];
    VkRenderingInfo ri{VK_STRUCTURE_TYPE_RENDERING_INFO};
    ri.renderArea = {{0, 0}, {W, H}};
    ri.layerCount = 1;
    ri.colorAttachmentCount = 1;
    ri.pColorAttachments = &rai;
    if (dynamic) {
      barrier(cmd, out_image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL);
      vkCmdBeginRendering(cmd, &ri);
    } else {
      vkCmdBeginRenderPass(cmd, &rbi, VK_SUBPASS_CONTENTS_INLINE);
    }
    VkBuffer bufs[2] = {vbuf.b, ibuf.b};
    VkDeviceSize offs[2] = {0, 0};
    vkCmdBindVertexBuffers(cmd, 0, 2, bufs, offs);
    uint32_t m = 0;
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipes[0]);
    vkCmdPushConstants(cmd, pl, VK_SHADER_STAGE_VERTEX_BIT, 0, 4, &m);
    vkCmdDraw(cmd, 4, 1, 0, 0);
    m = 1;
    vkCmdPushConstants(cmd, pl, VK_SHADER_STAGE_VERTEX_BIT, 0, 4, &m);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipes[2]);
    vkCmdDraw(cmd, 4, 1, 4, 0);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipes[1]);
    vkCmdBindIndexBuffer(cmd, rbuf.b, 0, VK_INDEX_TYPE_UINT16);
    vkCmdDrawIndexed(cmd, 9, 1, 0, 0, 0);
    m = 0;
    vkCmdPushConstants(cmd, pl, VK_SHADER_STAGE_VERTEX_BIT, 0, 4, &m);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipes[3]);
    vkCmdBindIndexBuffer(cmd, lbuf.b, 0, VK_INDEX_TYPE_UINT16);
    vkCmdDrawIndexed(cmd, 6, 1, 0, 0, 1);
    if (dynamic) {
      vkCmdEndRendering(cmd);
      barrier(cmd, out_image, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL);
    } else {
      vkCmdEndRenderPass(cmd);
    }
  } else if (!deferred) {
    // Compute: the storage buffer holds a header (the atomic maximum) and 2 vec4 per vertex.
    const uint32_t groups = 4, verts = groups * 6;
    std::vector<uint8_t> zero(16 + verts * 32, 0);
    Buf ssbo = make_buffer(zero.size(), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, zero.data());
    VkDescriptorSetLayout dsl = set_layout({{0, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT | VK_SHADER_STAGE_VERTEX_BIT, nullptr}});
    VkPipelineLayout pl = pipeline_layout(dsl, 8, VK_SHADER_STAGE_COMPUTE_BIT);
    VkDescriptorSet set = one_set(dsl, {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1}});
    VkDescriptorBufferInfo dbi{ssbo.b, 0, VK_WHOLE_SIZE};
    VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
    w.dstSet = set;
    w.descriptorCount = 1;
    w.descriptorType = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    w.pBufferInfo = &dbi;
    vkUpdateDescriptorSets(dev, 1, &w, 0, nullptr);
    VkComputePipelineCreateInfo cpci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    cpci.stage = stage(VK_SHADER_STAGE_COMPUTE_BIT, load_module(spv + "/particles.comp.spv"));
    cpci.layout = pl;
    VkPipeline cpipe;
    CHECK(vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &cpci, nullptr, &cpipe));

    VkAttachmentDescription a = attachment(cf, VK_ATTACHMENT_STORE_OP_STORE, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL);
    VkAttachmentReference cref{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL};
    VkSubpassDescription sub{};
    sub.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
    sub.colorAttachmentCount = 1;
    sub.pColorAttachments = &cref;
    VkRenderPassCreateInfo rpi{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
    rpi.attachmentCount = 1;
    rpi.pAttachments = &a;
    rpi.subpassCount = 1;
    rpi.pSubpasses = &sub;
    VkRenderPass rp;
    CHECK(vkCreateRenderPass(dev, &rpi, nullptr, &rp));
    VkFramebufferCreateInfo fbi{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
    fbi.renderPass = rp;
    fbi.attachmentCount = 1;
    fbi.pAttachments = &out_view;
    fbi.width = W;
    fbi.height = H;
    fbi.layers = 1;
    VkFramebuffer fb;
    CHECK(vkCreateFramebuffer(dev, &fbi, nullptr, &fb));
    VkPipelineShaderStageCreateInfo st[2] = {stage(VK_SHADER_STAGE_VERTEX_BIT, load_module(spv + "/pulled.vert.spv")),
                                             stage(VK_SHADER_STAGE_FRAGMENT_BIT, load_module(spv + "/pulled.frag.spv"))};
    VkPipelineVertexInputStateCreateInfo vi{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
    Fixed fx(1, false);
    VkGraphicsPipelineCreateInfo gpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
    gpi.stageCount = 2;
    gpi.pStages = st;
    gpi.pVertexInputState = &vi;
    fx.into(gpi);
    gpi.layout = pl;
    gpi.renderPass = rp;
    VkPipeline gpipe;
    CHECK(vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &gpi, nullptr, &gpipe));

    const float size[2] = {float(W), float(H)};
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, cpipe);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pl, 0, 1, &set, 0, nullptr);
    vkCmdPushConstants(cmd, pl, VK_SHADER_STAGE_COMPUTE_BIT, 0, 8, size);
    vkCmdDispatch(cmd, groups, 1, 1);
    VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    mb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_VERTEX_SHADER_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
    VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
    rbi.renderPass = rp;
    rbi.framebuffer = fb;
    rbi.renderArea = {{0, 0}, {W, H}};
    rbi.clearValueCount = 1;
    rbi.pClearValues = clears;
    vkCmdBeginRenderPass(cmd, &rbi, VK_SUBPASS_CONTENTS_INLINE);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, gpipe);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pl, 0, 1, &set, 0, nullptr);
    vkCmdDraw(cmd, verts, 1, 0, 0);
    vkCmdEndRenderPass(cmd);
  } else {
    // Deferred: attachments 0 albedo, 1 normal (transient: only subpass 1 reads them), 2 output, 3 depth.
    const VkImageUsageFlags gb = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_INPUT_ATTACHMENT_BIT;
    VkImage albedo = make_image(cf, VK_SAMPLE_COUNT_1_BIT, gb, W, H), normal = make_image(nf, VK_SAMPLE_COUNT_1_BIT, gb, W, H);
    VkImage depth = make_image(df, VK_SAMPLE_COUNT_1_BIT, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT, W, H);
    VkImageView views[4] = {make_view(albedo, cf, VK_IMAGE_ASPECT_COLOR_BIT), make_view(normal, nf, VK_IMAGE_ASPECT_COLOR_BIT), out_view,
                            make_view(depth, df, VK_IMAGE_ASPECT_DEPTH_BIT)};
    VkAttachmentDescription att[4] = {
        attachment(cf, VK_ATTACHMENT_STORE_OP_DONT_CARE, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL),
        attachment(nf, VK_ATTACHMENT_STORE_OP_DONT_CARE, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL),
        attachment(cf, VK_ATTACHMENT_STORE_OP_STORE, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL),
        attachment(df, VK_ATTACHMENT_STORE_OP_DONT_CARE, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL)};
    VkAttachmentReference g_refs[2] = {{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL}, {1, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL}};
    VkAttachmentReference d_ref{3, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL};
    VkAttachmentReference in_refs[2] = {{0, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL}, {1, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL}};
    VkAttachmentReference o_ref{2, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL};
    VkSubpassDescription subs[2] = {};
    subs[0].pipelineBindPoint = subs[1].pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
    subs[0].colorAttachmentCount = 2;
    subs[0].pColorAttachments = g_refs;
    subs[0].pDepthStencilAttachment = &d_ref;
    subs[1].inputAttachmentCount = 2;
    subs[1].pInputAttachments = in_refs;
    subs[1].colorAttachmentCount = 1;
    subs[1].pColorAttachments = &o_ref;
    VkSubpassDependency dep{};
    dep.srcSubpass = 0;
    dep.dstSubpass = 1;
    dep.srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
    dep.dstStageMask = VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT;
    dep.srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
    dep.dstAccessMask = VK_ACCESS_INPUT_ATTACHMENT_READ_BIT;
    dep.dependencyFlags = VK_DEPENDENCY_BY_REGION_BIT;
    VkRenderPassCreateInfo rpi{VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO};
    rpi.attachmentCount = 4;
    rpi.pAttachments = att;
    rpi.subpassCount = 2;
    rpi.pSubpasses = subs;
    rpi.dependencyCount = 1;
    rpi.pDependencies = &dep;
    VkRenderPass rp;
    CHECK(vkCreateRenderPass(dev, &rpi, nullptr, &rp));
    VkFramebufferCreateInfo fbi{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
    fbi.renderPass = rp;
    fbi.attachmentCount = 4;
    fbi.pAttachments = views;
    fbi.width = W;
    fbi.height = H;
    fbi.layers = 1;
    VkFramebuffer fb;
    CHECK(vkCreateFramebuffer(dev, &fbi, nullptr, &fb));

    // Subpass 0's pipeline: position, normal, uv as 32-bit floats.
    VkDescriptorSetLayout empty = set_layout({});
    VkPipelineLayout gpl = pipeline_layout(empty, 0, 0);
    VkPipelineShaderStageCreateInfo gst[2] = {stage(VK_SHADER_STAGE_VERTEX_BIT, load_module(spv + "/gbuffer.vert.spv")),
                                              stage(VK_SHADER_STAGE_FRAGMENT_BIT, load_module(spv + "/gbuffer.frag.spv"))};
    VkVertexInputBindingDescription vb{0, 32, VK_VERTEX_INPUT_RATE_VERTEX};
    VkVertexInputAttributeDescription va[3] = {{0, 0, VK_FORMAT_R32G32B32_SFLOAT, 0}, {1, 0, VK_FORMAT_R32G32B32_SFLOAT, 12}, {2, 0, VK_FORMAT_R32G32_SFLOAT, 24}};
    VkPipelineVertexInputStateCreateInfo vi{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
    vi.vertexBindingDescriptionCount = 1;
    vi.pVertexBindingDescriptions = &vb;
    vi.vertexAttributeDescriptionCount = 3;
    vi.pVertexAttributeDescriptions = va;
    Fixed gfx(2, true);
    VkGraphicsPipelineCreateInfo gpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
    gpi.stageCount = 2;
    gpi.pStages = gst;
    gpi.pVertexInputState = &vi;
    gfx.into(gpi);
    gpi.layout = gpl;
    gpi.renderPass = rp;
    gpi.subpass = 0;
    VkPipeline gpipe;
    CHECK(vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &gpi, nullptr, &gpipe));

    // Subpass 1's pipeline: the two input attachments and the light's uniform block.
    VkDescriptorSetLayout ldsl = set_layout({{0, VK_DESCRIPTOR_TYPE_INPUT_ATTACHMENT, 1, VK_SHADER_STAGE_FRAGMENT_BIT, nullptr},
                                             {1, VK_DESCRIPTOR_TYPE_INPUT_ATTACHMENT, 1, VK_SHADER_STAGE_FRAGMENT_BIT, nullptr},
                                             {2, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1, VK_SHADER_STAGE_FRAGMENT_BIT, nullptr}});
    VkPipelineLayout lpl = pipeline_layout(ldsl, 0, 0);
    VkDescriptorSet lset = one_set(ldsl, {{VK_DESCRIPTOR_TYPE_INPUT_ATTACHMENT, 2}, {VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1}});
    const float light[8] = {0.4f, 0.5f, 0.75f, 0.0f, 0.85f, 0.8f, 0.7f, 1.0f};
    Buf lbuf = make_buffer(sizeof light, VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, light);
    VkDescriptorImageInfo ii[2] = {{VK_NULL_HANDLE, views[0], VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL},
                                   {VK_NULL_HANDLE, views[1], VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL}};
    VkDescriptorBufferInfo lbi{lbuf.b, 0, sizeof light};
    VkWriteDescriptorSet w[2] = {{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET}, {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET}};
    w[0].dstSet = lset;
    w[0].dstBinding = 0;
    w[0].descriptorCount = 2;
    w[0].descriptorType = VK_DESCRIPTOR_TYPE_INPUT_ATTACHMENT;
    w[0].pImageInfo = ii;
    w[1].dstSet = lset;
    w[1].dstBinding = 2;
    w[1].descriptorCount = 1;
    w[1].descriptorType = VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
    w[1].pBufferInfo = &lbi;
    vkUpdateDescriptorSets(dev, 2, w, 0, nullptr);
    VkPipelineShaderStageCreateInfo lst[2] = {stage(VK_SHADER_STAGE_VERTEX_BIT, load_module(spv + "/light.vert.spv")),
                                              stage(VK_SHADER_STAGE_FRAGMENT_BIT, load_module(spv + "/light.frag.spv"))};
    VkPipelineVertexInputStateCreateInfo lvi{VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO};
    Fixed lfx(1, false);
    VkGraphicsPipelineCreateInfo lpi{VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO};
    lpi.stageCount = 2;
    lpi.pStages = lst;
    lpi.pVertexInputState = &lvi;
    lfx.into(lpi);
    lpi.layout = lpl;
    lpi.renderPass = rp;
    lpi.subpass = 1;
    VkPipeline lpipe;
    CHECK(vkCreateGraphicsPipelines(dev, VK_NULL_HANDLE, 1, &lpi, nullptr, &lpipe));

    // The mesh: a (G+1) x (G+1) grid over the target whose depth and normals follow a smooth bump.
    const int G = 24;
    std::vector<float> verts;
    std::vector<uint16_t> idx;
    for (int j = 0; j <= G; ++j)
      for (int i = 0; i <= G; ++i) {
        const float u = float(i) / G, v = float(j) / G;
        const float x = -0.9f + 1.8f * u, y = -0.9f + 1.8f * v;
        const float h = 0.25f * std::sin(3.0f * x) * std::cos(2.0f * y);
        const float dx = 0.75f * std::cos(3.0f * x) * std::cos(2.0f * y), dy = -0.5f * std::sin(3.0f * x) * std::sin(2.0f * y);
        const float len = std::sqrt(dx * dx + dy * dy + 1.0f);
        verts.insert(verts.end(), {x, y, 0.5f + 0.4f * h, -dx / len, -dy / len, 1.0f / len, u, v});
      }
    for (int j = 0; j < G; ++j)
      for (int i = 0; i < G; ++i) {
        const uint16_t a = uint16_t(j * (G + 1) + i), b = uint16_t(a + 1), c = uint16_t(a + G + 1), d = uint16_t(c + 1);
        idx.insert(idx.end(), {a, b, d, a, d, c});
      }
    Buf vbuf = make_buffer(verts.size() * 4, VK_BUFFER_USAGE_VERTEX_BUFFER_BIT, verts.data());
    Buf ibuf = make_buffer(idx.size() * 2, VK_BUFFER_USAGE_INDEX_BUFFER_BIT, idx.data());

    VkRenderPassBeginInfo rbi{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
    rbi.renderPass = rp;
    rbi.framebuffer = fb;
    rbi.renderArea = {{0, 0}, {W, H}};
    rbi.clearValueCount = 4;
    rbi.pClearValues = clears;
    vkCmdBeginRenderPass(cmd, &rbi, VK_SUBPASS_CONTENTS_INLINE);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, gpipe);
    VkDeviceSize zero = 0;
    vkCmdBindVertexBuffers(cmd, 0, 1, &vbuf.b, &zero);
    vkCmdBindIndexBuffer(cmd, ibuf.b, 0, VK_INDEX_TYPE_UINT16);
    vkCmdDrawIndexed(cmd, uint32_t(idx.size()), 1, 0, 0, 0);
    vkCmdNextSubpass(cmd, VK_SUBPASS_CONTENTS_INLINE);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, lpipe);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, lpl, 0, 1, &lset, 0, nullptr);
    vkCmdDraw(cmd, 3, 1, 0, 0);
    vkCmdEndRenderPass(cmd);
  }
  VkBufferImageCopy out{};
  out.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
  out.imageExtent = {W, H, 1};
  vkCmdCopyImageToBuffer(cmd, out_image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, readback.b, 1, &out);
  CHECK(vkEndCommandBuffer(cmd));
  VkSubmitInfo sbi{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  sbi.commandBufferCount = 1;
  sbi.pCommandBuffers = &cmd;
  // The frame's time on the driver (submit to idle), for the speed comparison in docs/vulkan-capture.md:
  // submitted twice, since llvmpipe compiles shader variants at the first draw that needs them (the
  // second submission is the application's second frame: not captured with TESSERA_CAPTURE_FRAMES=1).
  double ms[2];
  for (double& t : ms) {
    const auto t0 = std::chrono::steady_clock::now();
    CHECK(vkQueueSubmit(q, 1, &sbi, VK_NULL_HANDLE));
    CHECK(vkQueueWaitIdle(q));
    t = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  std::printf("frame_ms first %.3f second %.3f\n", ms[0], ms[1]);
  std::ofstream f(argv[3], std::ios::binary);
  f.write(static_cast<const char*>(readback.p), std::streamsize(W) * H * 4);
  vkDestroyDevice(dev, nullptr);
  vkDestroyInstance(instance, nullptr);
  return f ? 0 : 1;
}
