// The SPIR-V interpreter on closed-form cases: GLSL compiled by glslang at build time (tests/spirv/),
// run through the VertexShader / FragmentShader interfaces the device uses.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "arch/config.h"
#include "arch_test_support.h"
#include "sim/counters.h"
#include "sim/pipeline.h"
#include "sim/texture.h"
#include "sim/observers.h"
#include "traces/events.h"
#include "traces/trace.h"
#ifdef TESSERA_HAVE_SPIRV
#include "spirv/module.h"
#endif

namespace tessera {
namespace {

#ifdef TESSERA_HAVE_SPIRV
std::vector<uint8_t> spv(const std::string& name) {
  std::ifstream f(std::string(TESSERA_SPIRV_TEST_DIR) + "/" + name + ".spv", std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(f), {});
}
#define NEED_SPV(bytes) \
  if ((bytes).empty()) GTEST_SKIP() << "compiled test shaders missing (glslangValidator not found at build time)"

// The capture layer's draw header: viewport, framebuffer size, buffer slot offsets (capture/translate.h).
std::vector<uint8_t> header(float w, float h) {
  std::vector<uint8_t> u(64, 0);
  const float v[8] = {0, 0, w, h, 0, 1, w, h};
  std::memcpy(u.data(), v, sizeof v);
  return u;
}

TEST(Spirv, VertexShaderMatrixUniformPushConstantsAndBuiltins) {
  const std::vector<uint8_t> code = spv("basic.vert");
  NEED_SPV(code);
  auto vs = spirv::make_vertex_shader("t.vs", "main", R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[[0,1,0]]})", code);
  EXPECT_EQ(vs->varying_count(), 8);  // locations 0 and 1, four floats each
  // std140: mat4 columns at 0, 16, 32, 48; tint at 64.
  const float ubo[20] = {2, 0, 0, 0, 0, 3, 0, 0, 0, 0, 1, 0, 1, 2, 0, 1, 1, 2, 3, 4};
  Buffer b;
  b.bytes.resize(sizeof ubo);
  std::memcpy(b.bytes.data(), ubo, sizeof ubo);
  std::vector<uint8_t> uniforms = header(64, 64);
  const float offset[4] = {0.5f, 0, 0, 0};
  uniforms.insert(uniforms.end(), reinterpret_cast<const uint8_t*>(offset), reinterpret_cast<const uint8_t*>(offset) + 16);
  ShaderResources res;
  res.uniforms = uniforms.data();
  res.uniform_bytes = uniforms.size();
  res.buffers[0] = &b;
  VertexInput in;
  in.attr[0] = glm::vec4(1, 2, 3, 1);
  in.vertex_index = 5;
  VertexOutput out;
  vs->run(res, in, out);
  // m * pos = (2*1 + 1, 3*2 + 2, 3, 1); + offset; Vulkan's y (down) becomes Tessera's y (up).
  EXPECT_EQ(out.clip, glm::vec4(3.5f, -8.0f, 3.0f, 1.0f));
  const float color[4] = {5, 10, 15, 20};  // tint * gl_VertexIndex
  for (int i = 0; i < 4; ++i) EXPECT_EQ(out.varyings[i], color[i]) << i;
  EXPECT_EQ(out.varyings[4], 1.0f);
  EXPECT_EQ(out.varyings[5], 2.0f);
}

TEST(Spirv, FragmentQuadDerivativesSampleLoopAndDiscard) {
  const std::vector<uint8_t> code = spv("quad.frag");
  NEED_SPV(code);
  auto fs = spirv::make_fragment_shader("t.fs", "main", R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[[0,1,0]]})", code);
  EXPECT_TRUE(fs->may_discard());
  TextureDesc d;
  d.format = Format::RGBA32F;
  d.width = d.height = 2;
  Texture tex(d);
  const float texels[16] = {10, 0, 0, 1, 20, 0, 0, 1, 30, 0, 0, 1, 40, 0, 0, 1};
  tex.upload(0, 0, texels, sizeof texels);
  SamplerDesc s;
  s.mag = s.min = Filter::Nearest;
  s.mip = MipFilter::None;
  std::vector<uint8_t> uniforms = header(8, 8);
  ShaderResources res;
  res.uniforms = uniforms.data();
  res.uniform_bytes = uniforms.size();
  res.textures[0] = &tex;
  res.samplers[0] = &s;
  SampleContext sc;
  FragmentQuad q;
  q.x = 2;
  q.y = 0;
  q.live = 0xF;
  q.res = &res;
  q.sampling = &sc;
  for (int l = 0; l < 4; ++l) {
    for (int v = 0; v < kMaxVaryings; ++v) q.varyings[v][l] = 0;
    q.varyings[1][l] = 3;                           // color.g: three loop iterations
    q.varyings[4][l] = 0.25f;                       // uv.x
    q.varyings[5][l] = (l >> 1) ? 0.75f : 0.25f;    // uv.y: rows 0 and 1 of the texture
    q.frag_z[l] = 0.5f;
  }
  fs->run(q);
  // Lanes 1 and 3 are at x = 3 (FragCoord.x = 3.5): discarded after their outputs were computed.
  EXPECT_EQ(q.discarded, 0b1010u);
  for (int l : {0, 2}) {
    EXPECT_EQ(q.color[0][l].x, 2.0f) << l;             // d(2 x)/dx across the quad
    EXPECT_EQ(q.color[0][l].y, 0.5f) << l;             // uv.y steps 0.25 -> 0.75 between the rows
    EXPECT_EQ(q.color[0][l].z, l ? 30.0f : 10.0f) << l;  // texel (0, row)
    EXPECT_EQ(q.color[0][l].w, 2.5f) << l;             // 3 * 0.5 + max(0, 1)
  }
  EXPECT_EQ(sc.texel_fetches, 4u);  // nearest: one texel per lane, helpers included
}

TEST(Spirv, UnsupportedInstructionIsNamedWithTheShader) {
  const std::vector<uint8_t> code = spv("gather.frag");
  NEED_SPV(code);
  try {
    spirv::make_fragment_shader("app.gather", "main", R"({"buffers":[],"textures":[[0,0,0]]})", code);
    FAIL() << "loaded a shader with OpImageGather";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("OpImageGather"), std::string::npos) << m;
    EXPECT_NE(m.find("app.gather"), std::string::npos) << m;
  }
}

TEST(Spirv, WrongStageAndMissingEntryAreErrors) {
  const std::vector<uint8_t> code = spv("basic.vert");
  NEED_SPV(code);
  EXPECT_THROW(spirv::make_fragment_shader("x", "main", R"({"buffers":[[0,0,0]],"textures":[]})", code), InputError);
  EXPECT_THROW(spirv::make_vertex_shader("x", "other", R"({"buffers":[[0,0,0]],"textures":[]})", code), InputError);
  EXPECT_THROW(spirv::make_vertex_shader("x", "main", R"({"buffers":[],"textures":[]})", code), InputError);  // set 0 binding 0 not in the layout
}
// A compute shader's workgroups run one at a time here, in the order the device's chunks run them
// (x fastest); 3 groups of 8 x 2 invocations.
TEST(Spirv, ComputeSharedMemoryBarrierAtomicsAndStorageImage) {
  const std::vector<uint8_t> code = spv("group.comp");
  NEED_SPV(code);
  auto cs = spirv::make_compute_shader("t.cs", "main", R"({"header_bytes":64,"buffers":[[0,0,0],[0,1,0]],"textures":[],"images":[[0,2,0]]})", code);
  EXPECT_EQ(cs->local_size(), glm::uvec3(8, 2, 1));
  Buffer ubo, ssbo;
  const uint32_t scale[4] = {3, 0, 0, 0};
  ubo.bytes.resize(16);
  std::memcpy(ubo.bytes.data(), scale, 16);
  ssbo.bytes.assign(8 + 48 * 4, 0);
  TextureDesc d;
  d.format = Format::RGBA32F;
  d.width = 24;
  d.height = 2;
  Texture img(d);
  std::vector<float> start(24 * 2 * 4, 0.5f);  // imageLoad reads these before the store
  img.upload(0, 0, start.data(), start.size() * 4);
  const std::vector<uint8_t> uniforms = header(0, 0);
  ShaderResources res;
  res.uniforms = uniforms.data();
  res.uniform_bytes = uniforms.size();
  res.buffers[0] = &ubo;
  SampleContext sampling;
  Counters counters;
  ComputeContext ctx;
  ctx.res = &res;
  ctx.rw_buffers[1] = &ssbo;
  ctx.rw_textures[0] = &img;
  ctx.sampling = &sampling;
  ctx.counters = &counters;
  ctx.group_count = glm::uvec3(3, 1, 1);
  for (uint32_t g = 0; g < 3; ++g) {
    ctx.group_id = glm::uvec3(g, 0, 0);
    cs->run_group(ctx);
  }
  uint32_t total = 0;
  int32_t lowest = 0;
  std::memcpy(&total, ssbo.bytes.data(), 4);
  std::memcpy(&lowest, ssbo.bytes.data() + 4, 4);
  // Sum over x = 0..23 (two rows) of x + 1 = 2 x 300; min over (y - group) = 0 - 2.
  EXPECT_EQ(total, 600u);
  EXPECT_EQ(lowest, -2);
  // Each invocation read its mirror's shared word after the barrier: order[16 g + l] = 3 (15 - l).
  for (uint32_t i = 0; i < 48; ++i) {
    uint32_t v = 0;
    std::memcpy(&v, ssbo.bytes.data() + 8 + 4 * i, 4);
    EXPECT_EQ(v, 3u * (15u - i % 16u)) << i;
  }
  for (uint32_t y = 0; y < 2; ++y)
    for (uint32_t x = 0; x < 24; ++x)
      EXPECT_EQ(img.load(0, 0, x, y, 0), glm::vec4(0.5f + float(x % 8), 0.5f + float(y), 0.5f + float(x / 8), 3.5f)) << x << "," << y;
  EXPECT_EQ(sampling.texel_fetches, 48u);                       // one imageLoad per invocation
  EXPECT_EQ(counters.texture_bytes_written, 48u * 16u);         // one RGBA32F imageStore each
}

// The same error from a trace: `tessera trace validate` and `replay` refuse it in one line, exit code 2,
// with no output folder left behind.
TEST(Spirv, TraceWithAnUnsupportedShaderIsBadInput) {
  const std::vector<uint8_t> code = spv("gather.frag");
  NEED_SPV(code);
  const std::string dir = std::string(TESSERA_TEST_TMP) + "/spirv_bad";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string path = dir + "/bad.tstrace";
  {
    trace::TraceRecorder rec(path);
    rec.record(trace::FrameBeginCmd{0, 0.0f, {}});
    rec.record(trace::ShaderModuleCmd{"app.gather", 1, "main", R"({"buffers":[],"textures":[[0,0,0]]})", trace::Blob{code.data(), code.size()}});
    const nlohmann::json meta = {{"scene", {{"name", "app"}, {"source", "test"}, {"triangles", 0}}},
                                 {"workload", {{"name", "vulkan-capture"}, {"options", nlohmann::json::object()}}},
                                 {"arch", "desktop-imr"},
                                 {"run", {{"width", 4}, {"height", 4}, {"frames", 1}, {"fps", 60.0}, {"lights", 0}}}};
    rec.finish(meta, 1);
  }
  for (const std::string& cmd : {std::string("trace validate ") + path, "replay " + path + " --out " + dir + "/out"}) {
    const std::string full = std::string(TESSERA_BINARY) + " " + cmd + " 2> " + dir + "/err.txt > /dev/null";
    const int st = std::system(full.c_str());
    EXPECT_EQ(WEXITSTATUS(st), 2) << cmd;
    std::ifstream ef(dir + "/err.txt");
    const std::string err((std::istreambuf_iterator<char>(ef)), {});
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("OpImageGather"), std::string::npos) << err;
    EXPECT_NE(err.find("app.gather"), std::string::npos) << err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/out"));
}

// SPIR-V atomics report their word's address (Buffer::base_address + descriptor offset + offset) to the
// quad's or the compute chunk's buffer sink, so the models cost them per access (detailed) and by lines
// (fast) instead of by the footprint rule (docs/arch-models.md, "Buffers"). Caches: 32 KiB L1, 64-B lines
// at both levels; no uniforms (a draw or dispatch without a uniform block fetches none).
ArchConfig atomics_arch(const std::string& base, const std::string& fidelity, const std::string& more_cache = "") {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n[model]\nfidelity = \"" + fidelity +
                            "\"\n[cache]\ntexture_bytes = 32768\ntexture_line_bytes = 64\nl2_line_bytes = 64\n" + more_cache,
                        "test.toml");
}

// A W x H pass of one triangle over the whole target, shaded by counter.frag with `counter` bound to
// slot 0, on `threads` threads: the pass's counters and cost.
struct CounterPass {
  Counters counters;
  PassCost cost;
  uint32_t count = 0;  // the counter's final value
};
CounterPass counter_pass(const ArchConfig& cfg, const FragmentShader* fs, uint32_t W, uint32_t H, int threads) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  test::ObservedModel om(cfg);
  const ResourceId counter = om.dev.create_buffer("counter", 4096);
  EXPECT_EQ(om.dev.buffer(counter).base_address % 64, 0u);
  const std::vector<glm::vec4> tri = {{-1, -1, 0.5f, 1}, {3, -1, 0.5f, 1}, {-1, 3, 0.5f, 1}};
  const ResourceId vb = om.dev.create_buffer("tri", tri.size() * 16);
  om.dev.upload_buffer(vb, 0, tri.data(), tri.size() * 16);
  om.dev.begin_render_pass(test::colour_pass(om.dev, W, H, StoreOp::DontCare));
  DrawCommand cmd = test::position_draw(vb, 3, false, "count");
  cmd.pipeline.fs = fs;
  cmd.bindings.buffers[0] = counter;
  om.dev.draw(cmd);
  om.dev.end_render_pass();
  CounterPass r{om.dev.passes().back().counters, om.model->last_pass(), 0};
  std::memcpy(&r.count, om.dev.buffer(counter).bytes.data() + 20, 4);
  return r;
}

// By hand: 256 x 128 pixels, every one covered once (the triangle's long edge is off screen): 32768
// fragments, each one atomicAdd on word 5 (byte 20, line 0 of the line-aligned buffer): 4 B read and 4 B
// written each, 131072 B of each. Every read is in that one 64-B line, so each cost tile's L1 misses it
// once and hits it after: desktop-imr's cost tiles are 32x32 work blocks, 8 x 4 = 32 of them, so 32 L2
// requests; L2 misses the line once (1 DRAM miss, 64 B read). The 32768 write halves all dirty that
// same L2 line, which the write-back L2 writes to DRAM once when the pass ends: 64 B written (session
// 10's per-byte write rule said 131072 B), so 64 + 64 = 128 B of buffer DRAM. Both fidelities alike
// (fast: by lines, one distinct line per tile; one distinct written line). Before the atomics reported addresses the pass kept the footprint rule, which `latency`
// shows: per cost tile 1024 x 4 = 4096 B to L2 (the bound 4096-B buffer is the footprint), 32 x 4096 =
// 131072 B = 2048 L2 requests, and 4096 B of DRAM (the whole buffer). Bit-identical on 1 and 2 threads
// (the 8 raster tiles run in parallel; each reports the same address whatever order the adds ran in).
TEST(SpirvAtomics, FragmentCounterIsOneLineTheL1HitsAfterTheFirstRead) {
  const std::vector<uint8_t> code = spv("counter.frag");
  NEED_SPV(code);
  auto fs = spirv::make_fragment_shader("t.counter", "main", R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[]})", code);
  for (const char* fidelity : {"detailed", "fast"}) {
    std::string first;
    for (int threads : {1, 2}) {
      const CounterPass r = counter_pass(atomics_arch("desktop-imr", fidelity), fs.get(), 256, 128, threads);
      const std::string at = std::string(fidelity) + " threads " + std::to_string(threads);
      ASSERT_EQ(r.count, 256u * 128u) << at;
      ASSERT_EQ(r.counters.buffer_bytes_read, 131072u) << at;
      ASSERT_EQ(r.counters.buffer_bytes_written, 131072u) << at;
      EXPECT_EQ(r.cost.latency.l2_requests, 32.0) << at;
      EXPECT_EQ(r.cost.latency.dram_misses, 1.0) << at;
      EXPECT_EQ(r.cost.dram_bytes[int(Traffic::Buffer)], 64u + 64u) << at;
      EXPECT_EQ(r.cost.uniform_reads.blocks, 0u) << at;
      const std::string j = r.cost.to_json().dump();
      if (first.empty()) first = j;
      else EXPECT_EQ(j, first) << at;
    }
  }
  // A tiler: the same one line from DRAM and back (its cost tiles differ; the DRAM figure does not depend on them).
  for (const char* fidelity : {"detailed", "fast"}) {
    const CounterPass r = counter_pass(atomics_arch("mali-g710-like", fidelity), fs.get(), 256, 128, 2);
    EXPECT_EQ(r.cost.latency.dram_misses, 1.0) << fidelity;
    EXPECT_EQ(r.cost.dram_bytes[int(Traffic::Buffer)], 64u + 64u) << fidelity;
  }
}

// By hand: load.frag, the counter pass's 256 x 128 pixels each loading word 5 (4 B) of the 4096-B buffer
// with a plain OpLoad: 32768 lanes (no helper lanes: every quad is covered whole), 131072 B read, none
// written; the same one line as the counter's atomics: each of desktop-imr's 32 cost tiles misses it once
// (32 L2 requests), L2 once (1 DRAM miss), 64 B of buffer DRAM, at both fidelities. Before session 11 plain
// loads counted nothing (0 B, 0 requests).
TEST(SpirvLoads, PlainStorageBufferLoadsAreCountedByTheirLines) {
  const std::vector<uint8_t> code = spv("load.frag");
  NEED_SPV(code);
  auto fs = spirv::make_fragment_shader("t.load", "main", R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[]})", code);
  for (const char* fidelity : {"detailed", "fast"}) {
    std::string first;
    for (int threads : {1, 2}) {
      const CounterPass r = counter_pass(atomics_arch("desktop-imr", fidelity), fs.get(), 256, 128, threads);
      const std::string at = std::string(fidelity) + " threads " + std::to_string(threads);
      ASSERT_EQ(r.counters.buffer_bytes_read, 131072u) << at;
      ASSERT_EQ(r.counters.buffer_bytes_written, 0u) << at;
      EXPECT_EQ(r.cost.latency.l2_requests, 32.0) << at;
      EXPECT_EQ(r.cost.latency.dram_misses, 1.0) << at;
      EXPECT_EQ(r.cost.dram_bytes[int(Traffic::Buffer)], 64u) << at;
      const std::string j = r.cost.to_json().dump();
      if (first.empty()) first = j;
      else EXPECT_EQ(j, first) << at;
    }
  }
}

// A dispatch of `groups` workgroups of words.comp on a buffer of `groups` words, on `threads` threads.
struct WordsDispatch {
  Counters counters;
  PassCost cost;
  std::vector<uint32_t> words;
};
WordsDispatch words_dispatch(const ArchConfig& cfg, const ComputeShader* cs, uint32_t groups, int threads) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  test::ObservedModel om(cfg);
  const ResourceId b = om.dev.create_buffer("words", 4 * groups);
  EXPECT_EQ(om.dev.buffer(b).base_address % 64, 0u);
  DispatchCommand cmd;
  cmd.cs = cs;
  cmd.groups = {groups, 1, 1};
  cmd.rw_buffers[0] = b;
  om.dev.dispatch("words", cmd);
  WordsDispatch r{om.dev.passes().back().counters, om.model->last_pass(), std::vector<uint32_t>(groups)};
  std::memcpy(r.words.data(), om.dev.buffer(b).bytes.data(), 4 * groups);
  return r;
}

// By hand: N = 100 workgroups, group g adds 1 to word g: 100 distinct words, 400 B read and 400 B
// written. Detailed: the chunks of 64 consecutive groups (Device::kComputeChunkGroups) each have a cold
// L1: chunk 0 touches words 0..63 = bytes 0..255 = lines 0..3, chunk 1 words 64..99 = bytes 256..399 =
// lines 4..6: 7 L2 requests = ceil(100 x 4 / 64), all missing L2: 7 x 64 = 448 B read. The writes dirty
// the same 7 lines, written back once each at the pass end: 448 B written (the per-byte rule said 400).
// Fast (session 12, compute_buffer_lines): each chunk's read lines fit its cold L1 (4 and 3 lines), so
// it misses its distinct lines: the same 7 requests, 7 new lines, 448 B read (the footprint rule before
// it charged each byte once, 400 B); writes by their distinct lines, 7 x 64 = 448 B, as at detailed. Before,
// the interpreter counted no compute atomics at all (0 B). Bit-identical on 1 and 2 threads (the two
// chunks run on two threads).
TEST(SpirvAtomics, ComputeAtomicsOverDistinctWordsFetchALineEach) {
  const std::vector<uint8_t> code = spv("words.comp");
  NEED_SPV(code);
  auto cs = spirv::make_compute_shader("t.words", "main", R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[]})", code);
  for (const char* preset : {"desktop-imr", "mali-g710-like"})
    for (const char* fidelity : {"detailed", "fast"}) {
      std::string first;
      for (int threads : {1, 2}) {
        const WordsDispatch r = words_dispatch(atomics_arch(preset, fidelity), cs.get(), 100, threads);
        const std::string at = std::string(preset) + " " + fidelity + " threads " + std::to_string(threads);
        for (uint32_t g = 0; g < 100; ++g) ASSERT_EQ(r.words[g], 1u) << at << " word " << g;
        ASSERT_EQ(r.counters.buffer_bytes_read, 400u) << at;
        ASSERT_EQ(r.counters.buffer_bytes_written, 400u) << at;
        EXPECT_EQ(r.cost.latency.l2_requests, 7.0) << at;
        EXPECT_EQ(r.cost.latency.dram_misses, 7.0) << at;
        EXPECT_EQ(r.cost.dram_bytes[int(Traffic::Buffer)], 448u + 448u) << at;
        const std::string j = r.cost.to_json().dump();
        if (first.empty()) first = j;
        else EXPECT_EQ(j, first) << at;
      }
    }
}

// By hand: 256 workgroups of 64 invocations, invocation i stores word i of a 65536-B buffer (16384 words,
// 4 B each: 65536 B written, nothing read) with a 16 KiB L2 (cache.l2_bytes = 16384: 256 lines of 64 B,
// the buffers' share at most that): the stream touches 65536 / 64 = 1024 distinct lines in order, each
// written by 16 consecutive stores. Detailed: a write allocates its line dirty without a fill; after
// the share's lines are all dirty, each new line evicts the least recently written one, which is written
// back; the rest are written back at the pass end: every line exactly once, 1024 x 64 = 65536 B, no read.
// Fast: the distinct written lines, 1024 x 64 = 65536 B. No L2 request (stores do not wait). The same
// JSON on 1 and 2 threads (4 chunks of 64 workgroups).
TEST(SpirvStores, AStoreStreamLargerThanTheL2WritesEveryLineBackOnce) {
  const std::vector<uint8_t> code = spv("stores.comp");
  NEED_SPV(code);
  auto cs = spirv::make_compute_shader("t.stores", "main", R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[]})", code);
  for (const char* preset : {"desktop-imr", "mali-g710-like"})
    for (const char* fidelity : {"detailed", "fast"}) {
      std::string first;
      for (int threads : {1, 2}) {
        const ArchConfig cfg = atomics_arch(preset, fidelity, "l2_bytes = 16384\n");
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        test::ObservedModel om(cfg);
        const ResourceId b = om.dev.create_buffer("stream", 65536);
        ASSERT_EQ(om.dev.buffer(b).base_address % 64, 0u);
        DispatchCommand cmd;
        cmd.cs = cs.get();
        cmd.groups = {256, 1, 1};
        cmd.rw_buffers[0] = b;
        om.dev.dispatch("stores", cmd);
        const Counters& c = om.dev.passes().back().counters;
        const PassCost& cost = om.model->last_pass();
        const std::string at = std::string(preset) + " " + fidelity + " threads " + std::to_string(threads);
        uint32_t w = 0;
        std::memcpy(&w, om.dev.buffer(b).bytes.data() + 4 * 12345, 4);
        ASSERT_EQ(w, 12345u) << at;
        ASSERT_EQ(c.buffer_bytes_written, 65536u) << at;
        ASSERT_EQ(c.buffer_bytes_read, 0u) << at;
        EXPECT_EQ(cost.dram_bytes[int(Traffic::Buffer)], 65536u) << at;
        EXPECT_EQ(cost.latency.l2_requests, 0.0) << at;
        const std::string j = cost.to_json().dump();
        if (first.empty()) first = j;
        else EXPECT_EQ(j, first) << at;
      }
    }
}

// A render pass of `vertices` vertices (vertices / 3 triangles, every position the origin: all degenerate,
// no fragment runs) shaded by `vs` with a storage buffer of `buffer_bytes` in slot 0, on `threads` threads.
struct VertexPass {
  Counters counters;
  PassCost cost;
  uint32_t word0 = 0;  // the buffer's word 0 after the pass
};
VertexPass vertex_pass(const ArchConfig& cfg, const VertexShader* vs, uint32_t vertices, uint32_t buffer_bytes, int threads) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  test::ObservedModel om(cfg);
  const ResourceId b = om.dev.create_buffer("words", buffer_bytes);
  EXPECT_EQ(om.dev.buffer(b).base_address % 64, 0u);
  const std::vector<glm::vec4> pos(vertices, glm::vec4(0, 0, 0, 1));
  const ResourceId vb = om.dev.create_buffer("pos", pos.size() * 16);
  om.dev.upload_buffer(vb, 0, pos.data(), pos.size() * 16);
  om.dev.begin_render_pass(test::colour_pass(om.dev, 64, 64, StoreOp::DontCare));
  DrawCommand cmd = test::position_draw(vb, vertices, false, "vertices");
  cmd.pipeline.vs = vs;
  cmd.bindings.buffers[0] = b;
  om.dev.draw(cmd);
  om.dev.end_render_pass();
  VertexPass r{om.dev.passes().back().counters, om.model->last_pass(), 0};
  std::memcpy(&r.word0, om.dev.buffer(b).bytes.data(), 4);
  return r;
}

// By hand: vload.vert, N = 4800 vertices, vertex v loads word v of a 4N = 19200-B line-aligned buffer:
// 4800 x 4 = 19200 B read, nothing written, no fragment (degenerate triangles). The vertex stage reports
// each word's address (session 12), so its lines are costed: the 4800 words are 19200 / 64 = 300 lines in
// order, each read by 16 consecutive vertices: the vertex stage's cold L1 misses each once (300 L2
// requests; no line comes back), L2 misses each once: 300 DRAM misses, 300 x 64 = 19200 B of buffer DRAM,
// at both fidelities (fast: 300 first-level misses, 300 distinct lines, none re-read). The same figures
// as session 11's footprint rule (19200 B read once each), which this stream cannot tell apart. Before
// session 11 the vertex stage counted nothing (0 B). Bit-identical on 1 and 2 threads (the vertex chunks
// differ with the threads; their lines, concatenated in vertex order, do not).
TEST(SpirvVertexStage, StorageBufferLoadsAreCountedInThePass) {
  const std::vector<uint8_t> code = spv("vload.vert");
  NEED_SPV(code);
  auto vs = spirv::make_vertex_shader("t.vload", "main", R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[]})", code);
  for (const char* preset : {"desktop-imr", "mali-g710-like"})
    for (const char* fidelity : {"detailed", "fast"}) {
      std::string first;
      for (int threads : {1, 2}) {
        const VertexPass r = vertex_pass(atomics_arch(preset, fidelity), vs.get(), 4800, 19200, threads);
        const std::string at = std::string(preset) + " " + fidelity + " threads " + std::to_string(threads);
        ASSERT_EQ(r.counters.buffer_bytes_read, 19200u) << at;
        ASSERT_EQ(r.counters.buffer_bytes_written, 0u) << at;
        ASSERT_EQ(r.counters.invocations, 0u) << at;
        EXPECT_EQ(r.cost.latency.l2_requests, 300.0) << at;
        EXPECT_EQ(r.cost.latency.dram_misses, 300.0) << at;
        EXPECT_EQ(r.cost.dram_bytes[int(Traffic::Buffer)], 19200u) << at;
        const std::string j = r.cost.to_json().dump();
        if (first.empty()) first = j;
        else EXPECT_EQ(j, first) << at;
      }
    }
}

// By hand: vcount.vert, N = 4800 vertices each atomicAdd(1) on word 0 of a 64-B buffer: the word ends at
// 4800 (on 2 threads too: the chunks' adds are atomic), 4 B read and 4 B written per vertex = 19200 B of
// each. With the addresses (session 12) every access is in line 0: the reads' lines are that one line
// (a line equal to the previous one is left out), so the vertex stage's L1 misses it once: 1 L2 request,
// 1 DRAM miss, 64 B read; the 4800 write halves dirty that one L2 line, written back once at the pass
// end: 64 B. Buffer DRAM 64 + 64 = 128 B at both fidelities (session 11, without addresses: 300 requests
// and 64 + 19200 = 19264 B, the per-byte write rule).
TEST(SpirvVertexStage, AtomicsOnOneCounterCountAReadAndAWriteEach) {
  const std::vector<uint8_t> code = spv("vcount.vert");
  NEED_SPV(code);
  auto vs = spirv::make_vertex_shader("t.vcount", "main", R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[]})", code);
  for (const char* preset : {"desktop-imr", "mali-g710-like"})
    for (const char* fidelity : {"detailed", "fast"}) {
      std::string first;
      for (int threads : {1, 2}) {
        const VertexPass r = vertex_pass(atomics_arch(preset, fidelity), vs.get(), 4800, 64, threads);
        const std::string at = std::string(preset) + " " + fidelity + " threads " + std::to_string(threads);
        ASSERT_EQ(r.word0, 4800u) << at;
        ASSERT_EQ(r.counters.buffer_bytes_read, 19200u) << at;
        ASSERT_EQ(r.counters.buffer_bytes_written, 19200u) << at;
        EXPECT_EQ(r.cost.latency.l2_requests, 1.0) << at;
        EXPECT_EQ(r.cost.latency.dram_misses, 1.0) << at;
        EXPECT_EQ(r.cost.dram_bytes[int(Traffic::Buffer)], 64u + 64u) << at;
        const std::string j = r.cost.to_json().dump();
        if (first.empty()) first = j;
        else EXPECT_EQ(j, first) << at;
      }
    }
}

// By hand: one 256 x 128 render pass of two draws, vload.vert over 4800 origin vertices (4800 words of a
// 19200-B buffer, no fragment) and counter.frag's full-screen triangle (32768 atomicAdds on word 5 of a
// 4096-B buffer). Read: 19200 + 131072 = 150272 B, written 131072 B; every byte with an address, so the
// whole pass is costed by lines (session 11 charged all of it by the footprint and per-byte rules, as a
// vertex-stage byte had none). Detailed, desktop-imr: the vertex stage's cold L1 misses the 300 lines of
// the loaded buffer once each, each of the 32 cost tiles misses the counter's line once: 300 + 32 = 332
// L2 requests; L2 misses the 301 distinct lines once each (19264 B, far inside the share): 301 DRAM
// misses, 301 x 64 = 19264 B read; the counter's one dirty line written back once: 64 B. Buffer DRAM
// 19264 + 64 = 19328 B. Fast: 300 vertex misses + 32 tile misses, 300 + 1 distinct lines, no re-read
// beyond the share: the same 332 requests, 301 misses and 19328 B. mali-g710-like (its own cost tiles):
// the same 19328 B. Bit-identical on 1 and 2 threads.
TEST(SpirvVertexStage, VertexLoadsAndFragmentAtomicsInOnePassAreCostedByLines) {
  const std::vector<uint8_t> vc = spv("vload.vert"), fc = spv("counter.frag");
  NEED_SPV(vc);
  NEED_SPV(fc);
  const char* layout = R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[]})";
  auto vs = spirv::make_vertex_shader("t.mixed.vload", "main", layout, vc);
  auto fs = spirv::make_fragment_shader("t.mixed.counter", "main", layout, fc);
  for (const char* preset : {"desktop-imr", "mali-g710-like"})
    for (const char* fidelity : {"detailed", "fast"}) {
      std::string first;
      for (int threads : {1, 2}) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        test::ObservedModel om(atomics_arch(preset, fidelity));
        const ResourceId loaded = om.dev.create_buffer("loaded", 19200), counter = om.dev.create_buffer("counter", 4096);
        const std::vector<glm::vec4> origin(4800, glm::vec4(0, 0, 0, 1));
        const std::vector<glm::vec4> tri = {{-1, -1, 0.5f, 1}, {3, -1, 0.5f, 1}, {-1, 3, 0.5f, 1}};
        const ResourceId ob = om.dev.create_buffer("origin", origin.size() * 16), tb = om.dev.create_buffer("tri", tri.size() * 16);
        om.dev.upload_buffer(ob, 0, origin.data(), origin.size() * 16);
        om.dev.upload_buffer(tb, 0, tri.data(), tri.size() * 16);
        om.dev.begin_render_pass(test::colour_pass(om.dev, 256, 128, StoreOp::DontCare));
        DrawCommand vd = test::position_draw(ob, 4800, false, "vload");
        vd.pipeline.vs = vs.get();
        vd.bindings.buffers[0] = loaded;
        om.dev.draw(vd);
        DrawCommand fd = test::position_draw(tb, 3, false, "count");
        fd.pipeline.fs = fs.get();
        fd.bindings.buffers[0] = counter;
        om.dev.draw(fd);
        om.dev.end_render_pass();
        const Counters& c = om.dev.passes().back().counters;
        const PassCost& cost = om.model->last_pass();
        const std::string at = std::string(preset) + " " + fidelity + " threads " + std::to_string(threads);
        ASSERT_EQ(c.buffer_bytes_read, 19200u + 131072u) << at;
        ASSERT_EQ(c.buffer_bytes_written, 131072u) << at;
        if (std::string(preset) == "desktop-imr") {
          EXPECT_EQ(cost.latency.l2_requests, 332.0) << at;
          EXPECT_EQ(cost.latency.dram_misses, 301.0) << at;
        }
        EXPECT_EQ(cost.dram_bytes[int(Traffic::Buffer)], 19264u + 64u) << at;
        const std::string j = cost.to_json().dump();
        if (first.empty()) first = j;
        else EXPECT_EQ(j, first) << at;
      }
    }
}

// One frame of the four SPIR-V passes above (the counter's atomics in a 128x64 render pass, 100 compute
// atomics on distinct words, 4096 stores, a render pass whose two draws' vertex shaders load 4800 words and
// add 4800 times to one), recorded to a .tsev by a run and re-costed from it: every
// pass's cost equals the run's exactly, at the detailed fidelity (the recorded read and write addresses
// replayed, the vertex stage's as sink index kVertexSinkIndex's ops), at the fast one from the recorded
// fast inputs (the written lines and the vertex-stage reads under their own keys), and at the fast one
// from the replayed tile ops (a recording with no fast inputs).
std::vector<std::string> spirv_frame_costs(const ArchConfig& cfg, const std::string& tsev, bool record, bool fast_inputs,
                                           const FragmentShader* fs, const ComputeShader* words, const ComputeShader* stores,
                                           const VertexShader* vload, const VertexShader* vcount) {
  std::vector<std::string> out;
  std::unique_ptr<ArchModel> model = make_arch_model(cfg);
  if (record) {
    Device dev;
    trace::EventRecorder rec(dev);
    model->attach_device(&dev);
    if (fast_inputs) model->attach_fast_inputs(&rec.fast_inputs());
    ObserverFanOut fan;
    fan.add(model.get());
    fan.add(&rec);
    dev.set_observer(&fan);
    rec.begin_frame(0);
    model->begin_frame(0);
    const ResourceId counter = dev.create_buffer("counter", 4096);
    const std::vector<glm::vec4> tri = {{-1, -1, 0.5f, 1}, {3, -1, 0.5f, 1}, {-1, 3, 0.5f, 1}};
    const ResourceId vb = dev.create_buffer("tri", tri.size() * 16);
    dev.upload_buffer(vb, 0, tri.data(), tri.size() * 16);
    dev.begin_render_pass(test::colour_pass(dev, 128, 64, StoreOp::DontCare));
    DrawCommand cmd = test::position_draw(vb, 3, false, "count");
    cmd.pipeline.fs = fs;
    cmd.bindings.buffers[0] = counter;
    dev.draw(cmd);
    dev.end_render_pass();
    const ResourceId w = dev.create_buffer("words", 400), st = dev.create_buffer("stream", 16384);
    DispatchCommand d;
    d.cs = words;
    d.groups = {100, 1, 1};
    d.rw_buffers[0] = w;
    dev.dispatch("words", d);
    d.cs = stores;
    d.groups = {64, 1, 1};
    d.rw_buffers[0] = st;
    dev.dispatch("stores", d);
    const std::vector<glm::vec4> origin(4800, glm::vec4(0, 0, 0, 1));
    const ResourceId ob = dev.create_buffer("origin", origin.size() * 16), lw = dev.create_buffer("loaded", 19200),
                     one = dev.create_buffer("one", 64);
    dev.upload_buffer(ob, 0, origin.data(), origin.size() * 16);
    dev.begin_render_pass(test::colour_pass(dev, 64, 64, StoreOp::DontCare));
    DrawCommand vd = test::position_draw(ob, 4800, false, "vload");
    vd.pipeline.vs = vload;
    vd.bindings.buffers[0] = lw;
    dev.draw(vd);
    vd.pipeline.vs = vcount;
    vd.bindings.buffers[0] = one;
    vd.label = "vcount";
    dev.draw(vd);
    dev.end_render_pass();
    rec.end_frame(0, nlohmann::json::object());
    rec.write(tsev, nlohmann::json::object());
    dev.set_observer(nullptr);
  } else {
    trace::EventReader reader(tsev);
    Device dev;
    model->attach_device(&dev);
    if (fast_inputs) model->attach_fast_inputs(reader.fast_inputs());
    trace::EventReader::Hooks hooks;
    hooks.begin_frame = [&](int f) { model->begin_frame(f); };
    hooks.end_frame = [](int, const nlohmann::json&) {};
    reader.replay(dev, *model, hooks, fast_inputs ? reader.fast_inputs() : nullptr);
    EXPECT_EQ(reader.passes_from_fast_inputs(), fast_inputs ? reader.passes_replayed() : 0u) << tsev;
  }
  for (const PassCost& p : model->pass_costs()) out.push_back(p.to_json().dump());
  return out;
}

TEST(SpirvRecost, AtomicsAndStoresReCostToTheRunsFigures) {
  const std::vector<uint8_t> fc = spv("counter.frag"), wc = spv("words.comp"), sc = spv("stores.comp"),
                             lc = spv("vload.vert"), cc = spv("vcount.vert");
  NEED_SPV(fc);
  NEED_SPV(wc);
  NEED_SPV(sc);
  NEED_SPV(lc);
  NEED_SPV(cc);
  const char* layout = R"({"header_bytes":64,"buffers":[[0,0,0]],"textures":[]})";
  // A re-cost finds the recorded draws' and dispatches' shaders by name: registered for the process (so
  // never freed), under names of this test's own.
  static const FragmentShader* fs = spirv::make_fragment_shader("t.recost.counter", "main", layout, fc).release();
  static const ComputeShader* words = spirv::make_compute_shader("t.recost.words", "main", layout, wc).release();
  static const ComputeShader* stores = spirv::make_compute_shader("t.recost.stores", "main", layout, sc).release();
  static const VertexShader* vload = spirv::make_vertex_shader("t.recost.vload", "main", layout, lc).release();
  static const VertexShader* vcount = spirv::make_vertex_shader("t.recost.vcount", "main", layout, cc).release();
  if (!find_vertex_shader(test::kPositionVS.name())) register_shader(&test::kPositionVS);
  if (!find_fragment_shader(test::kWhiteFS.name())) register_shader(&test::kWhiteFS);  // the vertex pass's draws
  if (!find_fragment_shader(fs->name()))
    register_shader(fs), register_shader(words), register_shader(stores), register_shader(vload), register_shader(vcount);
  const std::string dir = std::string(TESSERA_TEST_TMP) + "/spirv_recost";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  for (const char* preset : {"desktop-imr", "mali-g710-like"})
    for (const char* fidelity : {"detailed", "fast"}) {
      const ArchConfig cfg = atomics_arch(preset, fidelity);
      const std::string at = std::string(preset) + " " + fidelity;
      const std::string tsev = dir + "/" + preset + "_" + fidelity + ".tsev";
      const bool fast = std::string(fidelity) == "fast";
      const std::vector<std::string> live = spirv_frame_costs(cfg, tsev, true, fast, fs, words, stores, vload, vcount);
      ASSERT_EQ(live.size(), 4u) << at;
      // The stores' 16384 B are 256 distinct lines, written back once each (the L2 holds them all).
      EXPECT_EQ(nlohmann::json::parse(live[2])["dram_bytes"]["buffer"].get<uint64_t>(), 16384u) << at;
      // The vertex pass, by its lines (session 12): vload's 300 lines of the 19200-B buffer, then vcount's
      // one line of the 64-B one, each missing the vertex stage's cold L1 and L2 once: 301 x 64 = 19264 B
      // read; the 4800 atomics' write halves dirty that one line, written back once: 64 B. 19264 + 64 =
      // 19328 B of buffer DRAM (session 11, without addresses: 19264 + 19200 = 38464 B).
      EXPECT_EQ(nlohmann::json::parse(live[3])["dram_bytes"]["buffer"].get<uint64_t>(), 19328u) << at;
      EXPECT_EQ(spirv_frame_costs(cfg, tsev, false, fast, fs, words, stores, vload, vcount), live) << at;
      if (fast)
        EXPECT_EQ(spirv_frame_costs(cfg, tsev, false, false, fs, words, stores, vload, vcount), live) << at << " (tile ops)";
    }
}
#else
TEST(Spirv, Interpreter) { GTEST_SKIP() << "built without the SPIR-V headers (spirv-headers): no interpreter"; }
#endif

}  // namespace
}  // namespace tessera
