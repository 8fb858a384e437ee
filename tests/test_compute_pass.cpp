// Compute passes on the device: several dispatches in one pass (one PassRecord, observer events in
// order), the nesting rules, texel sinks per chunk of consecutive workgroups (numbered across the pass,
// bounded, identical for any thread count) and counted storage-texture writes.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cstring>
#include <map>
#include <memory>
#include <mutex>
#include <vector>

#include "sim/common.h"
#include "sim/device.h"

using namespace tessera;

namespace {

// Group i (linear) reads the 4 texels 4i .. 4i+3 of row 0 of texture binding 0 (R32F) and writes their
// sum at buffer element i.
class ReadRowCS final : public ComputeShader {
 public:
  const char* name() const override { return "test_compute_pass.read_row"; }
  glm::uvec3 local_size() const override { return {4, 1, 1}; }
  ShaderCost cost() const override { return {}; }
  void run_group(ComputeContext& ctx) const override {
    const uint32_t i = ctx.group_id.x + ctx.group_count.x * (ctx.group_id.y + ctx.group_count.y * ctx.group_id.z);
    float sum = 0.0f;
    for (int k = 0; k < 4; ++k) sum += fetch_texel(*ctx.res->textures[0], glm::ivec2(int(4 * i) + k, 0), 0, 0, 0, *ctx.sampling).x;
    std::memcpy(ctx.rw_buffers[0]->bytes.data() + size_t(i) * 4, &sum, 4);
  }
};

// Nothing but the launch.
class NopCS final : public ComputeShader {
 public:
  const char* name() const override { return "test_compute_pass.nop"; }
  glm::uvec3 local_size() const override { return {1, 1, 1}; }
  ShaderCost cost() const override { return {}; }
  void run_group(ComputeContext&) const override {}
};

// Group (x, y) of 8x8 invocations stores (x, y, 0.5, 1) / 255 at each of its pixels of storage texture 0,
// level `level` from the uniforms; one store per invocation, plus one out of range that must be dropped.
class StoreCS final : public ComputeShader {
 public:
  const char* name() const override { return "test_compute_pass.store"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {}; }
  void run_group(ComputeContext& ctx) const override {
    const uint32_t level = ctx.res->u<uint32_t>();
    for (uint32_t y = 0; y < 8; ++y)
      for (uint32_t x = 0; x < 8; ++x) {
        const uint32_t px = ctx.group_id.x * 8 + x, py = ctx.group_id.y * 8 + y;
        ctx.store(0, level, 0, px, py, glm::vec4(float(px), float(py), 127.5f, 255.0f) / 255.0f);
      }
    ctx.store(0, level, 0, 1u << 20, 0, glm::vec4(1.0f));  // out of range: dropped, not counted
  }
};

const ReadRowCS kReadRow;
const NopCS kNop;
const StoreCS kStore;

struct RecordingSink final : TexelSink {
  std::vector<uint64_t> addresses;
  std::vector<uint32_t> batches;  // calls, to see that reads come in batches
  void on_texels(const uint64_t* a, uint32_t count, uint32_t) override {
    addresses.insert(addresses.end(), a, a + count);
    batches.push_back(count);
  }
};

// Records every event and, per sink index, the texel addresses it received.
class Recorder final : public PipelineObserver {
 public:
  bool keep_addresses = true;
  std::vector<std::string> events;
  std::map<uint32_t, std::unique_ptr<RecordingSink>> sinks;
  std::vector<PassRecord> ended;
  void begin_pass(const RenderPassDesc& d) override {
    events.push_back(std::string("begin ") + d.name + " " + to_string(d.kind));
  }
  void on_dispatch(const DispatchCommand& cmd) override { events.push_back(std::string("dispatch ") + cmd.cs->name()); }
  void end_pass(const PassRecord& r) override {
    events.push_back("end " + r.name);
    ended.push_back(r);
  }
  TexelSink* texel_sink(uint32_t index) override {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& s = sinks[index];
    if (!s) s = std::make_unique<RecordingSink>();
    return keep_addresses ? s.get() : nullptr;
  }

 private:
  std::mutex mutex_;
};

TextureDesc row_texture(uint32_t width) {
  TextureDesc d;
  d.name = "row";
  d.format = Format::R32F;
  d.width = width;
  d.height = 1;
  return d;
}

DispatchCommand read_row(ResourceId tex, ResourceId out, uint32_t groups) {
  DispatchCommand cmd;
  cmd.cs = &kReadRow;
  cmd.groups = glm::uvec3(groups, 1, 1);
  cmd.bindings.textures[0] = tex;
  cmd.bindings.samplers[0].mag = cmd.bindings.samplers[0].min = Filter::Nearest;
  cmd.rw_buffers[0] = out;
  return cmd;
}

}  // namespace

TEST(ComputePass, SeveralDispatchesAreOnePass) {
  Device dev;
  Recorder rec;
  dev.set_observer(&rec);
  const uint32_t W = 1024;
  ResourceId tex = dev.create_texture(row_texture(W));
  std::vector<float> texels(W);
  for (uint32_t x = 0; x < W; ++x) texels[x] = float(x);
  dev.upload_texture(tex, 0, 0, texels.data(), texels.size() * 4);
  ResourceId a = dev.create_buffer("a", 256 * 4), b = dev.create_buffer("b", 256 * 4);
  dev.begin_compute_pass("chain");
  dev.dispatch(read_row(tex, a, 150));
  dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);  // allowed between dispatches of a pass
  dev.dispatch(read_row(tex, b, 10));
  dev.end_compute_pass();
  dev.dispatch("single", read_row(tex, b, 3));  // the one-dispatch form: a pass of its own

  ASSERT_EQ(dev.passes().size(), 2u);
  const PassRecord& p = dev.passes()[0];
  EXPECT_EQ(p.name, "chain");
  EXPECT_EQ(p.kind, PassKind::Compute);
  EXPECT_EQ(p.dispatches, 2u);
  EXPECT_EQ(p.draws, 0u);
  EXPECT_EQ(p.counters.workgroups, 160u);
  EXPECT_EQ(p.counters.invocations, 160u * 4);
  EXPECT_EQ(p.counters.texel_fetches, 160u * 4);
  EXPECT_GE(p.host_ms, 0.0);
  EXPECT_EQ(dev.passes()[1].dispatches, 1u);
  EXPECT_EQ(dev.passes()[1].counters.workgroups, 3u);
  const std::vector<std::string> want = {"begin chain compute", "dispatch test_compute_pass.read_row",
                                         "dispatch test_compute_pass.read_row", "end chain",
                                         "begin single compute", "dispatch test_compute_pass.read_row", "end single"};
  EXPECT_EQ(rec.events, want);
  ASSERT_EQ(rec.ended.size(), 2u);
  EXPECT_EQ(rec.ended[0].dispatches, 2u);
  float sum;
  std::memcpy(&sum, dev.buffer(a).bytes.data() + 149 * 4, 4);
  EXPECT_EQ(sum, float(596 + 597 + 598 + 599));
}

TEST(ComputePass, NestingErrors) {
  Device dev;
  ResourceId tex = dev.create_texture(row_texture(64));
  ResourceId out = dev.create_buffer("out", 64 * 4), other = dev.create_buffer("other", 64 * 4);
  const DispatchCommand cmd = read_row(tex, out, 4);
  EXPECT_THROW(dev.dispatch(cmd), InternalError) << "dispatch outside a compute pass";
  EXPECT_THROW(dev.end_compute_pass(), InternalError) << "end without begin";
  dev.begin_compute_pass("outer");
  EXPECT_THROW(dev.begin_compute_pass("inner"), InternalError) << "nested compute pass";
  EXPECT_THROW(dev.dispatch("inner", cmd), InternalError) << "the one-dispatch form nests a pass too";
  RenderPassDesc rp;
  rp.name = "render";
  TextureDesc cd;
  cd.name = "colour";
  ResourceId colour = dev.create_texture(cd);
  AttachmentDesc att;
  att.name = "colour";
  att.texture = colour;
  rp.attachments = {att};
  EXPECT_THROW(dev.begin_render_pass(rp), InternalError) << "render pass inside a compute pass";
  EXPECT_THROW(dev.copy_buffer(out, other, 0, 0, 4), InputError) << "copies are outside passes";
  EXPECT_THROW(dev.copy_texture(colour, colour), InputError);
  DispatchCommand none = cmd;
  none.cs = nullptr;
  EXPECT_THROW(dev.dispatch(none), InputError) << "no compute shader";
  dev.dispatch(cmd);  // the pass still works
  dev.end_compute_pass();
  ASSERT_EQ(dev.passes().size(), 1u);
  EXPECT_EQ(dev.passes()[0].dispatches, 1u) << "only the valid dispatch counts";
  dev.begin_render_pass(rp);
  EXPECT_THROW(dev.begin_compute_pass("in render"), InternalError) << "compute pass inside a render pass";
  dev.end_render_pass();
}

TEST(ComputePass, TexelSinksPerChunkOfConsecutiveWorkgroups) {
  // Pass "chain": 150 groups (chunks 0, 1, 2 of 64, 64 and 22 groups), then 10 groups (chunk 3): every
  // sink sees exactly its groups' texels, in group order, whatever the thread count.
  const uint32_t W = 1024;
  auto run = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    Device dev;
    Recorder rec;
    dev.set_observer(&rec);
    ResourceId tex = dev.create_texture(row_texture(W));
    ResourceId out = dev.create_buffer("out", 256 * 4);
    dev.begin_compute_pass("chain");
    dev.dispatch(read_row(tex, out, 150));
    dev.dispatch(read_row(tex, out, 10));
    dev.end_compute_pass();
    std::map<uint32_t, std::vector<uint64_t>> seen;
    for (const auto& [i, s] : rec.sinks) {
      seen[i] = s->addresses;
      // Compute chunks batch single-texel reads: calls of up to SampleContext::kBatch texels.
      for (uint32_t n : s->batches) EXPECT_LE(n, SampleContext::kBatch);
    }
    return std::make_pair(seen, dev.texture(tex).base_address());
  };
  const auto [one, base] = run(1);
  ASSERT_EQ(one.size(), 4u);
  auto texels_of_groups = [&](uint32_t first, uint32_t last) {
    std::vector<uint64_t> a;
    for (uint32_t g = first; g < last; ++g)
      for (uint32_t k = 0; k < 4; ++k) a.push_back(base + (4 * g + k) * 4);
    return a;
  };
  EXPECT_EQ(one.at(0), texels_of_groups(0, 64));
  EXPECT_EQ(one.at(1), texels_of_groups(64, 128));
  EXPECT_EQ(one.at(2), texels_of_groups(128, 150));
  EXPECT_EQ(one.at(3), texels_of_groups(0, 10)) << "the second dispatch continues the pass's numbering";
  for (int threads : {2, 4}) {
    const auto [other, other_base] = run(threads);
    EXPECT_EQ(other_base, base);
    EXPECT_TRUE(other == one) << threads << " threads";
  }
}

TEST(ComputePass, HugeDispatchesStayBelowTheSinkBound) {
  // More chunks of 64 than sink indices: chunks grow to ceil(groups / kMaxTexelSinks) groups. A later
  // dispatch that does not fit in the indices left starts again at index 0.
  const uint64_t K = Device::kMaxTexelSinks;
  const uint32_t groups = uint32_t(K * Device::kComputeChunkGroups + 1);
  const uint64_t per_chunk = (groups + K - 1) / K;             // 65
  const uint64_t chunks = (groups + per_chunk - 1) / per_chunk;  // 64529
  ASSERT_EQ(per_chunk, Device::kComputeChunkGroups + 1u);
  Device dev;
  Recorder rec;
  rec.keep_addresses = false;
  dev.set_observer(&rec);
  DispatchCommand cmd;
  cmd.cs = &kNop;
  cmd.groups = glm::uvec3(groups, 1, 1);
  dev.begin_compute_pass("huge");
  dev.dispatch(cmd);
  ASSERT_EQ(rec.sinks.size(), chunks);
  EXPECT_EQ(rec.sinks.rbegin()->first, chunks - 1);
  rec.sinks.clear();
  cmd.groups = glm::uvec3(2000 * Device::kComputeChunkGroups, 1, 1);  // 2000 chunks: past the bound
  dev.dispatch(cmd);
  ASSERT_EQ(rec.sinks.size(), 2000u);
  EXPECT_EQ(rec.sinks.begin()->first, 0u);
  EXPECT_EQ(rec.sinks.rbegin()->first, 1999u);
  dev.end_compute_pass();
  EXPECT_EQ(dev.passes().back().counters.workgroups, uint64_t(groups) + 2000 * Device::kComputeChunkGroups);
}

TEST(ComputePass, StorageTextureWritesAreCountedAndEncoded) {
  // 3 x 2 groups of 8 x 8 store every pixel of a 24 x 16 RGBA8 level once: 24 * 16 * 4 bytes.
  Device dev;
  TextureDesc d;
  d.name = "storage";
  d.format = Format::RGBA8;
  d.width = 48;
  d.height = 32;
  d.mip_levels = 2;
  ResourceId t = dev.create_texture(d);
  DispatchCommand cmd;
  cmd.cs = &kStore;
  cmd.groups = glm::uvec3(3, 2, 1);
  cmd.bindings.set_uniforms(uint32_t(1));  // level 1: 24 x 16
  cmd.rw_textures[0] = t;
  dev.dispatch("store", cmd);
  const PassRecord& p = dev.passes().back();
  EXPECT_EQ(p.counters.texture_bytes_written, 24u * 16 * 4);
  EXPECT_EQ(p.counters.buffer_bytes_written, 0u);
  const Texture& tex = dev.texture(t);
  const uint8_t* texel = tex.data(tex.offset(1, 0, 23, 15));
  EXPECT_EQ(texel[0], 23);
  EXPECT_EQ(texel[1], 15);
  EXPECT_EQ(texel[2], 128) << "127.5 / 255 rounds to nearest even through the format";
  EXPECT_EQ(texel[3], 255);
}
