// What compute passes cost, against closed forms computed here: texel reads through the texture cache
// and L2 (each line of a cold texture read once reaches DRAM once), buffer writes, storage texture
// writes as DRAM writes, shader busy cycles from each dispatch's own ShaderCost, a pass of two dispatches
// as the sum of its parts, determinism for 1, 2 and 4 threads, and forward-plus's light culling. Both
// fidelities, on an IMR and a TBR preset.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cstring>
#include <string>
#include <vector>

#include "analysis/report.h"
#include "arch/model.h"
#include "sim/common.h"
#include "sim/device.h"
#include "sim/scene.h"
#include "workloads/frame.h"
#include "workloads/frame/frame_renderer.h"
#include "workloads/workload.h"

using namespace tessera;

namespace {

constexpr uint32_t kReadAlu = 10, kStoreAlu = 50;

// Group g of 64 invocations reads texels 64g .. 64g+63 (row-major) of texture binding 0 once each, and
// writes 16 bytes at 16g of buffer 0. The uniform is the texture width.
class ReadOnceCS final : public ComputeShader {
 public:
  const char* name() const override { return "test_compute_cost.read_once"; }
  glm::uvec3 local_size() const override { return {64, 1, 1}; }
  ShaderCost cost() const override { return {kReadAlu, 0, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    const uint32_t width = ctx.res->u<uint32_t>();
    float sum = 0.0f;
    for (uint32_t i = ctx.group_id.x * 64; i < ctx.group_id.x * 64 + 64; ++i)
      sum += ctx.fetch(0, glm::ivec2(int(i % width), int(i / width))).x;
    const float out[4] = {sum, sum, sum, sum};
    std::memcpy(ctx.rw_buffers[0]->bytes.data() + size_t(ctx.group_id.x) * 16, out, 16);
    ctx.counters->buffer_bytes_written += 16;
  }
};

// Groups of 8 x 8 store one RGBA8 texel each at their pixels of storage texture 0.
class StoreCS final : public ComputeShader {
 public:
  const char* name() const override { return "test_compute_cost.store"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {kStoreAlu, 0, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    for (uint32_t y = 0; y < 8; ++y)
      for (uint32_t x = 0; x < 8; ++x)
        ctx.store(0, 0, 0, ctx.group_id.x * 8 + x, ctx.group_id.y * 8 + y, glm::vec4(x / 7.0f, y / 7.0f, 0.5f, 1.0f));
  }
};

// Each invocation reads a 3 x 3 neighbourhood of its pixel (clamped): lines are shared between groups,
// so the caches' state matters (for the thread-count test).
class BlurCS final : public ComputeShader {
 public:
  const char* name() const override { return "test_compute_cost.blur"; }
  glm::uvec3 local_size() const override { return {8, 8, 1}; }
  ShaderCost cost() const override { return {20, 9, 0, 0}; }
  void run_group(ComputeContext& ctx) const override {
    for (uint32_t y = 0; y < 8; ++y)
      for (uint32_t x = 0; x < 8; ++x) {
        glm::vec4 s(0.0f);
        const int px = int(ctx.group_id.x * 8 + x), py = int(ctx.group_id.y * 8 + y);
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) s += ctx.fetch(0, glm::ivec2(px + dx, py + dy));
        ctx.store(0, 0, 0, uint32_t(px), uint32_t(py), s / 9.0f);
      }
  }
};

const ReadOnceCS kReadOnce;
const StoreCS kStore;
const BlurCS kBlur;

ArchConfig arch(const std::string& base, const std::string& fidelity) {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n[model]\nfidelity = \"" + fidelity +
                            "\"\n",
                        "test.toml");
}

struct Rig {
  Device dev;
  std::unique_ptr<ArchModel> model;
  explicit Rig(const ArchConfig& cfg) : model(make_arch_model(cfg)) {
    model->attach_device(&dev);
    dev.set_observer(model.get());
    model->begin_frame(0);
  }
  ResourceId texture(Format f, uint32_t w, uint32_t h) {
    TextureDesc d;
    d.name = "t" + std::to_string(dev.resource_count());
    d.format = f;
    d.width = w;
    d.height = h;
    ResourceId t = dev.create_texture(d);
    std::vector<uint8_t> texels(dev.texture(t).size_bytes());
    for (size_t i = 0; i < texels.size(); ++i) texels[i] = uint8_t(i * 7 + 3);
    dev.upload_texture(t, 0, 0, texels.data(), texels.size());
    return t;
  }
};

DispatchCommand read_once(ResourceId tex, uint32_t width, uint32_t texels, ResourceId out) {
  DispatchCommand cmd;
  cmd.cs = &kReadOnce;
  cmd.groups = glm::uvec3(texels / 64, 1, 1);
  cmd.bindings.set_uniforms(width);
  cmd.bindings.textures[0] = tex;
  cmd.rw_buffers[0] = out;
  return cmd;
}

DispatchCommand store(ResourceId tex, uint32_t gx, uint32_t gy) {
  DispatchCommand cmd;
  cmd.cs = &kStore;
  cmd.groups = glm::uvec3(gx, gy, 1);
  cmd.rw_textures[0] = tex;
  return cmd;
}

uint64_t bytes(const PassCost& c, Traffic t) { return c.dram_bytes[int(t)]; }

double alu_rate(const ArchConfig& cfg) { return double(cfg.i("core.shader_cores")) * double(cfg.i("core.fp32_fma_per_clk")); }
double tex_rate(const ArchConfig& cfg) { return double(cfg.i("core.shader_cores")) * cfg.f("core.texels_per_clk"); }

const char* const kPresets[] = {"desktop-imr", "mali-g710-like"};
const char* const kFidelities[] = {"fast", "detailed"};

}  // namespace

TEST(ComputeCost, ReadingEveryTexelOnceCostsTheTextureOnceInDram) {
  // 1024 x 64 R32F: N = 65536 texels of 4 bytes, 256 KiB, a whole number of 64-byte lines from a
  // 4096-aligned base; more than any preset's texture cache, less than its L2. Cold: every line misses
  // once, nothing is read twice. 1024 groups write 16 bytes each.
  const uint32_t W = 1024, H = 64, N = W * H;
  const uint64_t texture_bytes = uint64_t(N) * 4, buffer_bytes = uint64_t(N / 64) * 16;
  for (const char* preset : kPresets)
    for (const char* fidelity : kFidelities) {
      const ArchConfig cfg = arch(preset, fidelity);
      Rig rig(cfg);
      ResourceId tex = rig.texture(Format::R32F, W, H);
      ResourceId out = rig.dev.create_buffer("out", buffer_bytes);
      rig.dev.dispatch("read_once", read_once(tex, W, N, out));
      const PassCost& c = rig.model->last_pass();
      const std::string where = std::string(preset) + " " + fidelity;
      // Both fidelities: the dispatch also fetches its uniforms (under 64 B) once, one fresh L2 line
      // (tests/test_arch_compute_buffers.cpp).
      const uint64_t uniform_bytes = 64;
      EXPECT_EQ(c.uniform_reads.dram_bytes, uniform_bytes) << where;
      EXPECT_EQ(bytes(c, Traffic::Texture), texture_bytes) << where;
      EXPECT_EQ(c.dram_read_bytes, texture_bytes + uniform_bytes) << where;
      EXPECT_EQ(bytes(c, Traffic::Buffer), buffer_bytes + uniform_bytes) << where;
      EXPECT_EQ(c.dram_write_bytes, buffer_bytes) << where;
      EXPECT_EQ(c.caches.at("texture").accesses, N) << where;
      EXPECT_EQ(c.caches.at("texture").hits, N - texture_bytes / 64) << where << ": 16 texels per line, one miss each";
      // Shader: invocations x ALU ops over the cores' FMA rate; texture unit: texels / 4 per sample.
      EXPECT_DOUBLE_EQ(c.units.at("shader").busy_cycles, double(N) * kReadAlu / alu_rate(cfg)) << where;
      EXPECT_DOUBLE_EQ(c.units.at("texture").busy_cycles, double(N) / 4.0 / tex_rate(cfg)) << where;
      EXPECT_EQ(rig.dev.passes().back().counters.texel_fetches, N);
    }
}

TEST(ComputeCost, StorageTextureWritesAreTextureDramWrites) {
  // 5 x 3 groups of 8 x 8 store K = 960 RGBA8 texels, once each: 4K bytes written, nothing read.
  const uint32_t K = 5 * 3 * 64;
  for (const char* preset : kPresets)
    for (const char* fidelity : kFidelities) {
      const ArchConfig cfg = arch(preset, fidelity);
      Rig rig(cfg);
      TextureDesc d;
      d.name = "storage";
      d.format = Format::RGBA8;
      d.width = 40;
      d.height = 24;
      ResourceId t = rig.dev.create_texture(d);
      rig.dev.dispatch("store", store(t, 5, 3));
      const PassCost& c = rig.model->last_pass();
      const std::string where = std::string(preset) + " " + fidelity;
      EXPECT_EQ(rig.dev.passes().back().counters.texture_bytes_written, 4u * K) << where;
      EXPECT_EQ(bytes(c, Traffic::Texture), 4u * K) << where;
      EXPECT_EQ(c.dram_write_bytes, 4u * K) << where;
      EXPECT_EQ(c.dram_read_bytes, 0u) << where;
      EXPECT_DOUBLE_EQ(c.units.at("shader").busy_cycles, double(K) * kStoreAlu / alu_rate(cfg)) << where;
    }
}

TEST(ComputeCost, APassOfTwoDispatchesCostsTheSumOfItsParts) {
  // Dispatch 1 reads a 512 x 32 R32F texture once and writes a buffer; dispatch 2 stores a 64 x 32 RGBA8
  // texture. As one pass and as two passes of one dispatch each: the same bytes by category and the same
  // unit work; one pass in the stats.
  const uint32_t W = 512, H = 32, N = W * H;
  for (const char* preset : kPresets)
    for (const char* fidelity : kFidelities) {
      const ArchConfig cfg = arch(preset, fidelity);
      auto run = [&](bool one_pass) {
        Rig rig(cfg);
        ResourceId src = rig.texture(Format::R32F, W, H);
        ResourceId out = rig.dev.create_buffer("out", N / 64 * 16);
        TextureDesc d;
        d.name = "storage";
        d.format = Format::RGBA8;
        d.width = 64;
        d.height = 32;
        ResourceId dst = rig.dev.create_texture(d);
        if (one_pass) {
          rig.dev.begin_compute_pass("both");
          rig.dev.dispatch(read_once(src, W, N, out));
          rig.dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
          rig.dev.dispatch(store(dst, 8, 4));
          rig.dev.end_compute_pass();
        } else {
          rig.dev.dispatch("read", read_once(src, W, N, out));
          rig.dev.dispatch("store", store(dst, 8, 4));
        }
        return std::make_pair(rig.model->pass_costs(), rig.dev.passes());
      };
      const auto [one, one_records] = run(true);
      const auto [two, two_records] = run(false);
      const std::string where = std::string(preset) + " " + fidelity;
      ASSERT_EQ(one.size(), 1u) << where;
      ASSERT_EQ(one_records.size(), 1u) << where;
      ASSERT_EQ(two.size(), 2u) << where;
      const nlohmann::json j = pass_json(one_records[0]);
      EXPECT_EQ(j["dispatches"], 2) << where;
      EXPECT_EQ(j["kind"], "compute") << where;
      EXPECT_EQ(j["texture_bytes_written"], 64 * 32 * 4) << where;
      for (int t = 0; t < kTrafficCount; ++t)
        EXPECT_EQ(one[0].dram_bytes[t], two[0].dram_bytes[t] + two[1].dram_bytes[t]) << where << " " << to_string(Traffic(t));
      EXPECT_EQ(bytes(one[0], Traffic::Texture), uint64_t(N) * 4 + 64 * 32 * 4) << where;
      for (const char* unit : {"shader", "texture"})
        EXPECT_DOUBLE_EQ(one[0].units.at(unit).busy_cycles, two[0].units.at(unit).busy_cycles + two[1].units.at(unit).busy_cycles)
            << where << " " << unit;
      EXPECT_DOUBLE_EQ(one[0].units.at("shader").busy_cycles, (double(N) * kReadAlu + 64.0 * 32 * kStoreAlu) / alu_rate(cfg)) << where;
      EXPECT_LE(one[0].cycles, two[0].cycles + two[1].cycles) << where << ": one pipeline fill, overlapped units";
      EXPECT_EQ(one_records[0].counters.workgroups, two_records[0].counters.workgroups + two_records[1].counters.workgroups);
    }
}

TEST(ComputeCost, DeterministicAcrossThreadCounts) {
  // A 3 x 3 blur over 192 x 136 RGBA8 (24 x 17 groups: 7 chunks of 64, the last partial), twice in one
  // pass: caches see reuse within and across chunks and dispatches.
  for (const char* preset : kPresets)
    for (const char* fidelity : kFidelities) {
      auto run = [&](int threads) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        Rig rig(arch(preset, fidelity));
        ResourceId src = rig.texture(Format::RGBA8, 192, 136), dst = rig.texture(Format::RGBA8, 192, 136);
        DispatchCommand cmd;
        cmd.cs = &kBlur;
        cmd.groups = glm::uvec3(24, 17, 1);
        cmd.bindings.textures[0] = src;
        cmd.rw_textures[0] = dst;
        rig.dev.begin_compute_pass("blur");
        rig.dev.dispatch(cmd);
        std::swap(cmd.bindings.textures[0], cmd.rw_textures[0]);
        rig.dev.dispatch(cmd);
        rig.dev.end_compute_pass();
        const Texture& t = rig.dev.texture(src);
        return std::make_pair(rig.model->last_pass().to_json().dump(), std::vector<uint8_t>(t.data(0), t.data(0) + t.size_bytes()));
      };
      const auto one = run(1);
      EXPECT_GT(nlohmann::json::parse(one.first)["dram_bytes"]["texture"].get<uint64_t>(), 0u);
      for (int threads : {2, 4}) {
        const auto other = run(threads);
        EXPECT_EQ(other.first, one.first) << preset << " " << fidelity << ", " << threads << " threads";
        EXPECT_TRUE(other.second == one.second) << "image, " << threads << " threads";
      }
    }
}

TEST(ComputeCost, DefaultAluOpsOnlyWithoutDispatchEvents) {
  // A compute pass the model learns of only from begin_pass / end_pass (no on_dispatch): its
  // invocations cost model.default_cs_alu_ops each.
  const ArchConfig cfg = arch("desktop-imr", "fast");
  std::unique_ptr<ArchModel> model = make_arch_model(cfg);
  model->begin_frame(0);
  RenderPassDesc d;
  d.name = "opaque";
  d.kind = PassKind::Compute;
  model->begin_pass(d);
  PassRecord r;
  r.name = "opaque";
  r.kind = PassKind::Compute;
  r.counters.invocations = 1000;
  model->end_pass(r);
  EXPECT_DOUBLE_EQ(model->last_pass().units.at("shader").busy_cycles,
                   1000.0 * double(cfg.i("model.default_cs_alu_ops")) / alu_rate(cfg));
}

TEST(ComputeCost, ForwardPlusLightCullingReadsTheDepthOnce) {
  // 320 x 180 with 16-pixel tiles: each workgroup reads its tile's D32F depth, 64 bytes (one line) per
  // row; no line is shared by two chunks, so the pass reads the whole depth surface from DRAM once.
  // Stored raw here (compression.depth = none): a depth the pre-pass stored compressed (desktop-imr's
  // plane compression) is read at its stored ratio, less than raw (checked at the end).
  const uint32_t W = 320, H = 180;
  const Scene scene = make_default_scene();
  ViewRequest v;
  v.width = W;
  v.height = H;
  v.generated_lights = 16;
  const FrameInput in = make_frame_input(scene, scene.evaluate(0.0f), v, 0, 0.0f);
  for (const char* preset : kPresets)
    for (const char* fidelity : kFidelities) {
      Rig rig(load_arch_text("[preset]\ninherits = \"" + std::string(preset) + "\"\ndescription = \"test\"\n[model]\nfidelity = \"" +
                                 fidelity + "\"\n[compression]\ndepth = \"none\"\n",
                             "test.toml"));
      auto w = make_workload("forward-plus");
      w->configure(resolve_options(*w, {}));
      FrameRenderer renderer(*w, make_effects(""));
      renderer.prepare(rig.dev, scene);
      rig.model->begin_frame(0);
      renderer.render(rig.dev, in);
      const auto& costs = rig.model->pass_costs();
      const auto& passes = rig.dev.passes();
      ASSERT_EQ(costs.size(), passes.size());
      bool found = false;
      for (size_t i = 0; i < passes.size(); ++i) {
        if (passes[i].name != "light_culling") continue;
        found = true;
        EXPECT_EQ(passes[i].counters.texel_fetches, uint64_t(W) * H);
        EXPECT_EQ(bytes(costs[i], Traffic::Texture), uint64_t(W) * H * 4) << preset << " " << fidelity;
      }
      EXPECT_TRUE(found);
    }
  // desktop-imr's own preset: the depth pre-pass stores plane-compressed depth, read back compressed.
  Rig rig(arch("desktop-imr", "fast"));
  auto w = make_workload("forward-plus");
  w->configure(resolve_options(*w, {}));
  FrameRenderer renderer(*w, make_effects(""));
  renderer.prepare(rig.dev, scene);
  rig.model->begin_frame(0);
  renderer.render(rig.dev, in);
  for (size_t i = 0; i < rig.dev.passes().size(); ++i)
    if (rig.dev.passes()[i].name == "light_culling") {
      EXPECT_GT(bytes(rig.model->pass_costs()[i], Traffic::Texture), 0u);
      EXPECT_LT(bytes(rig.model->pass_costs()[i], Traffic::Texture), uint64_t(W) * H * 4);
    }
}
