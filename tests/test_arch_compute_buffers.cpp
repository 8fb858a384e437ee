// Compute passes' buffer reads per access and uniform-block fetches (detailed fidelity, issue 14), against
// closed forms worked out by hand. Caches: 64-B texture (L1) and L2 lines, a 32 KiB L1.
//
// Compute: a dispatch of 256 workgroups of one invocation runs in 4 chunks of 64 consecutive groups
// (Device::kComputeChunkGroups), each chunk with a cold L1. Workgroup g reads `read` bytes at
// base + stride x g of a line-aligned storage buffer and reports the address.
// - stride 0, 256 B: every group reads the same 4 lines. Each chunk's L1 misses them once: 4 x 4 = 16 L2
//   requests; L2 misses them once: 256 B of buffer DRAM, 4 DRAM misses. The dispatch's own 16 B of
//   uniforms are one fresh L2 line: 64 B more (uniform_reads {1 block, 64 B to L2, 64 B from DRAM}).
//   The fast fidelity (compute_buffer_lines) sees the same: each chunk's 4 distinct lines fit its cold
//   L1 (4 lines in 128 sets x 4 ways), so 4 misses a chunk, 16 L2 requests; in the stream of the chunks'
//   distinct lines the 12 re-references are at stack distance 3, far below what the share holds: the 4
//   new lines miss, 256 B.
// - stride 64, 4 B: 256 distinct lines = 16384 B (+ 64 B of uniforms), one line a group, 256 L2 requests.
//   Fast: each chunk's 64 lines (consecutive, so in 64 distinct sets of the L1) miss once each, none is
//   read again: 256 requests and 256 new lines, 16384 B (the footprint rule it replaced saw the 1024 B
//   read and charged those). Both fidelities fetch the same 64 B of uniforms.
// - stride 0, 1088 B, in a 1 KiB L1 of 16 ways (one set, 16 lines): every group reads the same 17 lines
//   in order, a cycle one line longer than the L1, so an LRU misses every read: 64 x 17 = 1088 misses a
//   chunk, 4352 L2 requests. Fast: the set holds 17 > 16 distinct lines, so each re-read goes by the
//   set-conflict term at its stack distance 16, which draws the 16 other lines, all in the one set: it
//   misses with probability 1; the same 4352. L2 holds the 17 lines: 1088 B of buffer DRAM, 17 DRAM misses.
// Uniforms in a render pass, both fidelities: 3 draws, each with 16 B of uniforms and the same 1024-B view
// block bound. Each draw fetches its view block (16 lines) and its own block (1 fresh line): 6 blocks,
// 3 x (1024 + 64) = 3264 B asked of L2; the view block misses on the first draw only (L2 holds it):
// 1024 + 3 x 64 = 1216 B. Fast, by stack distance: a view line is fetched again after the view block's 15
// other lines and the draw's own line, 16 distinct lines, while the buffers' share holds far more.
// Fast with a view block of 16384 B (256 lines) in a 16 KiB L2 of 16 ways (16 sets x 16 ways = 256 lines,
// the most any share of it holds): a view line comes back after 255 other view lines and 1 own line, 256
// distinct lines, which no share of 256 lines keeps: every fetch misses, 3 x (16384 + 64) = 49344 B.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "arch/model.h"
#include "sim/common.h"
#include "sim/device.h"
#include "arch_test_support.h"

using namespace tessera;

namespace {

// Workgroup g reads uniforms.y bytes of rw buffer 0 at uniforms.x x g, counted and reported.
class StridedReadCS final : public ComputeShader {
 public:
  const char* name() const override { return "test.strided_read_cs"; }
  glm::uvec3 local_size() const override { return {1, 1, 1}; }
  ShaderCost cost() const override { return {}; }
  void run_group(ComputeContext& ctx) const override {
    const glm::uvec4 u = ctx.res->u<glm::uvec4>();
    ctx.counters->buffer_bytes_read += u.y;
    const uint64_t at = ctx.rw_buffers[0]->base_address + uint64_t(u.x) * ctx.group_id.x;
    if (TexelSink* sink = buffer_sink(ctx.sampling)) sink->on_buffer_reads(&at, 1, u.y);
  }
};
const StridedReadCS kStridedReadCS;
const bool registered = (register_shader(&kStridedReadCS), true);

ArchConfig arch(const std::string& base, const std::string& fidelity) {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n[model]\nfidelity = \"" + fidelity +
                            "\"\n[cache]\ntexture_bytes = 32768\ntexture_line_bytes = 64\nl2_line_bytes = 64\n",
                        "test.toml");
}

// The shaders here write no buffer: the category's bytes are reads.
uint64_t buffer_reads(const PassCost& p) { return p.dram_bytes[int(Traffic::Buffer)]; }

// As arch(), with a 1 KiB texture (L1) cache of 16 ways: one set of 16 lines.
ArchConfig one_set_l1(const std::string& base, const std::string& fidelity) {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n[model]\nfidelity = \"" + fidelity +
                            "\"\n[cache]\ntexture_bytes = 1024\ntexture_ways = 16\ntexture_line_bytes = 64\nl2_line_bytes = 64\n",
                        "test.toml");
}

PassCost strided_dispatch(const ArchConfig& cfg, uint32_t stride, uint32_t read) {
  test::ObservedModel om(cfg);
  const ResourceId b = om.dev.create_buffer("storage", 256 * 64);
  EXPECT_EQ(om.dev.buffer(b).base_address % 64, 0u);
  DispatchCommand cmd;
  cmd.cs = &kStridedReadCS;
  cmd.groups = {256, 1, 1};
  cmd.rw_buffers[0] = b;
  cmd.bindings.set_uniforms(glm::uvec4(stride, read, 0, 0));
  om.dev.dispatch("strided", cmd);
  EXPECT_EQ(om.dev.passes().back().counters.buffer_bytes_read, 256u * read);
  return om.model->last_pass();
}

// One 64x64 pass of three one-triangle draws, each with its own uniform block and the same bound view
// block of view_bytes (a 64-B aligned buffer): the uniform-read tests' pass.
const PassCost& three_draws_with_view_block(test::ObservedModel& om, uint64_t view_bytes) {
  const ResourceId view = om.dev.create_buffer("view", view_bytes);
  EXPECT_EQ(om.dev.buffer(view).base_address % 64, 0u);
  const std::vector<glm::vec4> tri = {{-1, -1, 0.5f, 1}, {1, -1, 0.5f, 1}, {-1, 1, 0.5f, 1}};
  const ResourceId vb = om.dev.create_buffer("tri", tri.size() * 16);
  om.dev.upload_buffer(vb, 0, tri.data(), tri.size() * 16);
  om.dev.begin_render_pass(test::colour_pass(om.dev, 64, 64, StoreOp::DontCare));
  for (int k = 0; k < 3; ++k) {
    DrawCommand cmd = test::position_draw(vb, 3, false, "tri");
    cmd.bindings.set_uniforms(glm::vec4(float(k)));
    cmd.bindings.view = view;
    om.dev.draw(cmd);
  }
  om.dev.end_render_pass();
  return om.model->last_pass();
}

}  // namespace

TEST(ArchComputeBufferReads, EachChunksColdL1MissesTheSharedBlockOnceAndL2Once) {
  for (const char* preset : {"desktop-imr", "mali-g710-like", "adreno-740-like"}) {
    for (const char* fidelity : {"detailed", "fast"}) {
      const PassCost p = strided_dispatch(arch(preset, fidelity), 0, 256);
      EXPECT_EQ(buffer_reads(p), 256u + 64u) << preset << " " << fidelity;
      EXPECT_EQ(p.latency.l2_requests, 16.0) << preset << " " << fidelity;
      EXPECT_EQ(p.latency.dram_misses, 4.0) << preset << " " << fidelity;
      EXPECT_EQ(p.uniform_reads.blocks, 1u) << preset << " " << fidelity;
      EXPECT_EQ(p.uniform_reads.l2_bytes, 64u) << preset << " " << fidelity;
      EXPECT_EQ(p.uniform_reads.dram_bytes, 64u) << preset << " " << fidelity;
    }
  }
}

TEST(ArchComputeBufferReads, StridedReadsFetchALineEachAtBothFidelities) {
  for (const char* preset : {"desktop-imr", "adreno-740-like"}) {
    for (const char* fidelity : {"detailed", "fast"}) {
      const PassCost p = strided_dispatch(arch(preset, fidelity), 64, 4);
      EXPECT_EQ(buffer_reads(p), 16384u + 64u) << preset << " " << fidelity;
      EXPECT_EQ(p.latency.l2_requests, 256.0) << preset << " " << fidelity;
      EXPECT_EQ(p.latency.dram_misses, 256.0) << preset << " " << fidelity;
      EXPECT_EQ(p.uniform_reads.blocks, 1u) << preset << " " << fidelity;
      EXPECT_EQ(p.uniform_reads.l2_bytes, 64u) << preset << " " << fidelity;
      EXPECT_EQ(p.to_json()["uniform_reads"]["dram_bytes"], 64u) << preset << " " << fidelity;
    }
  }
}

TEST(ArchComputeBufferReads, ACycleOneLineLongerThanTheL1MissesEveryReadAtBothFidelities) {
  for (const char* preset : {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"}) {
    for (const char* fidelity : {"detailed", "fast"}) {
      const PassCost p = strided_dispatch(one_set_l1(preset, fidelity), 0, 1088);
      EXPECT_EQ(p.latency.l2_requests, 4352.0) << preset << " " << fidelity;
      EXPECT_EQ(buffer_reads(p), 1088u + 64u) << preset << " " << fidelity;
      EXPECT_EQ(p.latency.dram_misses, 17.0) << preset << " " << fidelity;
    }
  }
}

TEST(ArchUniformReads, EachDrawFetchesItsOwnBlockAndTheSharedViewBlockHitsAfterTheFirst) {
  for (const char* preset : {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"}) {
    for (const char* fidelity : {"detailed", "fast"}) {
      test::ObservedModel om(arch(preset, fidelity));
      const PassCost& p = three_draws_with_view_block(om, kViewBlockBytes);
      EXPECT_EQ(p.uniform_reads.blocks, 6u) << preset << " " << fidelity;
      EXPECT_EQ(p.uniform_reads.l2_bytes, 3u * (1024 + 64)) << preset << " " << fidelity;
      EXPECT_EQ(p.uniform_reads.dram_bytes, 1024u + 3 * 64) << preset << " " << fidelity;
      EXPECT_EQ(buffer_reads(p), 1024u + 3 * 64) << preset << " " << fidelity;
      EXPECT_EQ(p.to_json()["uniform_reads"]["dram_bytes"], 1216u) << preset << " " << fidelity;
    }
  }
}

TEST(ArchUniformReads, FastViewBlockLargerThanTheL2MissesOnEveryDraw) {
  for (const char* preset : {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"}) {
    ArchConfig cfg = load_arch_text("[preset]\ninherits = \"" + std::string(preset) +
                                        "\"\ndescription = \"test\"\n[model]\nfidelity = \"fast\"\n[cache]\ntexture_bytes = 32768\n"
                                        "texture_line_bytes = 64\nl2_line_bytes = 64\nl2_bytes = 16384\nl2_ways = 16\n",
                                    "test.toml");
    test::ObservedModel om(cfg);
    const PassCost& p = three_draws_with_view_block(om, 16384);
    EXPECT_EQ(p.uniform_reads.blocks, 6u) << preset;
    EXPECT_EQ(p.uniform_reads.l2_bytes, 3u * (16384 + 64)) << preset;
    EXPECT_EQ(p.uniform_reads.dram_bytes, 3u * (16384 + 64)) << preset;
    EXPECT_EQ(buffer_reads(p), 49344u) << preset;
  }
}
