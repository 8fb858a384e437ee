// Binning per vendor against closed forms worked out by hand: Adreno's visibility stream (freedreno wiki
// "Visibility-Stream-Format", the sizes of Mesa fd6_vsc.cc) and its per-bin vertex re-shading, Mali IDVS
// with fp16 or fp32 varyings, the TBDR parameter buffer holding vertex data, the time a partial render
// costs, the post-transform vertex cache; and the metadata around tile stores: compressed LOADs,
// transaction-elimination signatures, the LRZ buffer.
#include <gtest/gtest.h>

#include <cmath>

#include "arch_test_support.h"
#include "arch/model.h"
#include "sim/common.h"
#include "sim/device.h"

using namespace tessera;

namespace {

// Positions from attribute 0, and `varyings` varying floats (their values do not matter to the costs).
class VaryingVS final : public VertexShader {
 public:
  explicit VaryingVS(int varyings) : varyings_(varyings) {}
  const char* name() const override { return "test_binning.vs"; }
  int varying_count() const override { return varyings_; }
  ShaderCost cost() const override { return {}; }
  void run(const ShaderResources&, const VertexInput& in, VertexOutput& out) const override {
    out.clip = in.attr[0];
    for (int i = 0; i < varyings_; ++i) out.varyings[i] = 0.5f;
  }

 private:
  int varyings_;
};

class WhiteFS final : public FragmentShader {
 public:
  const char* name() const override { return "test_binning.fs"; }
  ShaderCost cost() const override { return {}; }
  void run(FragmentQuad& q) const override {
    for (int lane = 0; lane < 4; ++lane) q.color[0][lane] = glm::vec4(1.0f);
  }
};

const VaryingVS kNoVaryings(0), kFourVaryings(4);
const WhiteFS kWhiteFS;

ArchConfig arch(const std::string& base, const std::string& overrides) {
  return load_arch_text("[preset]\ninherits = \"" + base + "\"\ndescription = \"test\"\n" + overrides, "test.toml");
}

glm::vec4 px(float x, float y, uint32_t W, uint32_t H) { return {x / W * 2.0f - 1.0f, 1.0f - y / H * 2.0f, 0.5f, 1.0f}; }
// Two triangles (six vertices, no index buffer) over [x0, x1) x [y0, y1).
std::vector<glm::vec4> rect(float x0, float y0, float x1, float y1, uint32_t W, uint32_t H) {
  const glm::vec4 a = px(x0, y0, W, H), b = px(x0, y1, W, H), c = px(x1, y1, W, H), d = px(x1, y0, W, H);
  return {a, b, c, a, c, d};
}

// One render pass with an RGBA8 target (CLEAR, STORE), optionally a D32F depth attachment (CLEAR,
// DONT_CARE, depth test and writes), and one draw per vertex list.
PassCost render(const ArchConfig& cfg, uint32_t W, uint32_t H, const std::vector<std::vector<glm::vec4>>& draws,
                const VertexShader& vs = kNoVaryings, bool with_depth = false) {
  test::ObservedModel om(cfg);
  Device& dev = om.dev;
  ArchModel* const model = om.model.get();
  RenderPassDesc rp = test::colour_pass(dev, W, H, StoreOp::Store);
  if (with_depth) test::add_depth(dev, rp, W, H);
  dev.begin_render_pass(rp);
  for (const std::vector<glm::vec4>& pos : draws) {
    const ResourceId b = dev.create_buffer("pos", pos.size() * 16);
    dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
    DrawCommand cmd = test::position_draw(b, uint32_t(pos.size()), with_depth, "test");
    cmd.pipeline.vs = &vs;
    dev.draw(cmd);
  }
  dev.end_render_pass();
  dev.set_observer(nullptr);
  return model->last_pass();
}

uint64_t bytes(const PassCost& c, Traffic t) { return c.dram_bytes[int(t)]; }

// A grid of C x R quads over the W x H target, (C + 1) x (R + 1) vertices row-major, two triangles per
// quad (v00, v10, v01), (v10, v11, v01), quads in row order: one indexed draw. Returns the pass's cost.
PassCost render_grid(const ArchConfig& cfg, uint32_t W, uint32_t H, uint32_t C, uint32_t R, int draws = 1) {
  Device dev;
  std::unique_ptr<ArchModel> model = make_arch_model(cfg);
  model->attach_device(&dev);
  dev.set_observer(model.get());
  model->begin_frame(0);
  TextureDesc td;
  td.name = "colour";
  td.format = Format::RGBA8;
  td.width = W;
  td.height = H;
  const ResourceId t = dev.create_texture(td);
  RenderPassDesc rp;
  rp.name = "pass";
  AttachmentDesc a;
  a.name = "colour";
  a.texture = t;
  a.load = LoadOp::Clear;
  a.store = StoreOp::Store;
  rp.attachments = {a};
  std::vector<glm::vec4> pos;
  for (uint32_t y = 0; y <= R; ++y)
    for (uint32_t x = 0; x <= C; ++x) pos.push_back(px(float(x) * W / C, float(y) * H / R, W, H));
  std::vector<uint32_t> idx;
  for (uint32_t y = 0; y < R; ++y)
    for (uint32_t x = 0; x < C; ++x) {
      const uint32_t v00 = y * (C + 1) + x, v10 = v00 + 1, v01 = v00 + C + 1, v11 = v01 + 1;
      for (uint32_t v : {v00, v10, v01, v10, v11, v01}) idx.push_back(v);
    }
  dev.begin_render_pass(rp);
  const ResourceId vb = dev.create_buffer("pos", pos.size() * 16), ib = dev.create_buffer("idx", idx.size() * 4);
  dev.upload_buffer(vb, 0, pos.data(), pos.size() * 16);
  dev.upload_buffer(ib, 0, idx.data(), idx.size() * 4);
  DrawCommand cmd;
  cmd.pipeline.vs = &kNoVaryings;
  cmd.pipeline.fs = &kWhiteFS;
  cmd.pipeline.raster.cull = CullMode::None;
  cmd.attributes[0] = {vb, 0, 16, AttribFormat::Float4, false};
  cmd.index_buffer = ib;
  cmd.count = uint32_t(idx.size());
  cmd.label = "grid";
  for (int k = 0; k < draws; ++k) dev.draw(cmd);
  dev.end_render_pass();
  dev.set_observer(nullptr);
  return model->last_pass();
}

// adreno-740-like on fixed 32x32 bins (no autotune, no compression) so a 64x64 target has 2x2 bins.
std::string adreno_fixed(int vsc_pipes) {
  return "[tile]\nsizing = \"fixed\"\nwidth_px = 32\nheight_px = 32\n[gmem]\nsysmem_autotune = false\nvsc_pipes = " +
         std::to_string(vsc_pipes) + "\n[compression]\ncolour = \"none\"\ndepth = \"none\"\n";
}

}  // namespace

// Two draws on a 64x64 target of 2x2 bins: a full-screen rect (2 triangles, all 4 bins) and a 16x16 rect
// in the top-left bin (2 triangles, 1 bin).
TEST(ArchBinning, AdrenoVisibilityStreamSizeIsTheWikiFormat) {
  const uint32_t W = 64, H = 64;
  const std::vector<std::vector<glm::vec4>> draws = {rect(0, 0, 64, 64, W, H), rect(0, 0, 16, 16, W, H)};
  {
    // One pipe of 2x2 bins (gmem.vsc_pipes = 1: pipe 0 grows to 1x2, then 2x2). Per draw, one run of 2
    // primitives with the same bitfield: (4 + 1) + number(2) = 3 + checksum 1 = 9 bits, padded to 32.
    // Draw stream: the final packet 1 + 4 + 17 + 1 = 23 -> 32 bits, plus per draw (4 + 1) + 1 +
    // number(1 dword) = 1 + 1 = 8 bits: 48 bits = 6 B. Written: 4 + 4 + 6 = 14 B.
    // Read: draw 1's stream by 4 bins (16 B), draw 2's by 1 bin (4 B), the draw stream by 4 bins (24 B).
    const PassCost c = render(arch("adreno-740-like", adreno_fixed(1)), W, H, draws);
    EXPECT_EQ(c.binning.visibility_stream_write_bytes, 14u) << c.to_json().dump();
    EXPECT_EQ(c.binning.visibility_stream_read_bytes, 44u);
    // (primitive, bin) pairs: 2 x 4 + 2 x 1.
    EXPECT_EQ(c.binning.primitive_tile_pairs, 10u);
    // Every bin shades again the vertices of its primitives: 3 unique vertices per triangle here (six
    // vertices, two triangles, no index reuse), 10 pairs x 3.
    EXPECT_DOUBLE_EQ(c.binning.vertices_reshaded, 30.0);
    // Varyings stay on chip; the stream (14 B) is written and read back from L2 (it fits).
    EXPECT_EQ(bytes(c, Traffic::Varyings), 0u);
    EXPECT_EQ(bytes(c, Traffic::ParameterBuffer), 14u);
  }
  {
    // Four pipes of one bin each. Pipe (0,0): both draws, each a run of 2 with a 1-bin bitfield:
    // 2 + 3 + 1 = 6 -> 32 bits each; draw stream 1 + 1 + 17 + 1 = 20 -> 32, plus 2 x (2 + 1 + 1 + 1) = 10:
    // 42 bits = 6 B; 4 + 4 + 6 = 14 B. The other pipes: draw 1 as above (4 B), draw 2 one run of 2
    // primitives with the empty bitfield (6 -> 32 bits: 4 B), draw stream 6 B: 14 B each. 56 B.
    const PassCost c = render(arch("adreno-740-like", adreno_fixed(32)), W, H, draws);
    EXPECT_EQ(c.binning.visibility_stream_write_bytes, 56u) << c.to_json().dump();
    // Read: each pipe's single bin reads its draw stream (6 B) and the draws touching it: pipe (0,0)
    // 8 B, the others 4 B.
    EXPECT_EQ(c.binning.visibility_stream_read_bytes, 4 * 6u + 8u + 3 * 4u);
  }
}

// Mali IDVS: positions (16 B, fp32) for every shaded vertex, varyings for the vertices of primitives that
// survive (here all): 4 floats at geometry.varying_bytes_per_component. Read back per binned primitive
// (3 vertices each) from L2, where 192 B fit: no DRAM reads.
TEST(ArchBinning, IdvsVaryingsAtTheirPrecision) {
  const uint32_t W = 64, H = 64;
  const std::string base = "[compression]\ncolour = \"none\"\ntransaction_elimination = false\n";
  for (int component : {4, 2}) {
    const PassCost c = render(arch("mali-g710-like", base + "[geometry]\nvarying_bytes_per_component = " + std::to_string(component) + "\n"),
                              W, H, {rect(0, 0, 64, 64, W, H)}, kFourVaryings);
    EXPECT_EQ(bytes(c, Traffic::Varyings), uint64_t(6 * 16 + 6 * 4 * component)) << component << ": " << c.to_json().dump();
  }
  EXPECT_THROW(arch("mali-g710-like", "[geometry]\nvarying_bytes_per_component = 3\n"), InputError);
}

// PowerVR/Apple keep the transformed vertices in the parameter buffer: 2048 small triangles, 6144
// vertices x (16 B position + 4 fp32 varyings) = 196608 B, and their polygon list (hierarchical: each
// inside one 16 px bin, listed there, 8 B; 64 B prologue + 8 B headers of 4x8 + 2x4 + 1x2 + 6 x 1 bins on
// 64x128 = 448 B; 16832 B) hold 213440 B: a 65536 B buffer overflows 3 times. The same scene as a TBR
// (vertex data in its own buffers) does not overflow. Each partial render costs a barrier: every tile
// once more (8 tiles of 32x32 x 64 cycles over the cores) and the store and reload of the target (2 x 64
// x 128 x 4 B) at the achievable bandwidth, after the fragments.
TEST(ArchBinning, TbdrParameterBufferHoldsVertexDataAndPartialRendersCostTime) {
  const uint32_t W = 64, H = 128;
  std::vector<glm::vec4> tris;
  for (int i = 0; i < 2048; ++i) {
    // Every other pixel, so a triangle (about one pixel, covering the centre of pixel (x, y)) never
    // reaches the next 16 px bin.
    const float x = float(2 * (i % 32)), y = float(2 * (i / 32));
    for (const glm::vec4& v : {px(x + 0.1f, y + 0.1f, W, H), px(x + 1.2f, y + 0.1f, W, H), px(x + 0.1f, y + 1.2f, W, H)})
      tris.push_back(v);
  }
  const std::string base = "[compression]\ncolour = \"none\"\ndepth = \"none\"\n[geometry]\nparameter_buffer_bytes = ";
  const ArchConfig small = arch("apple-like", base + "65536\n");
  const PassCost tbdr = render(small, W, H, {tris}, kFourVaryings);
  EXPECT_EQ(bytes(tbdr, Traffic::Varyings), 196608u) << tbdr.to_json().dump();
  EXPECT_EQ(tbdr.partial_renders, 3u);
  const PassCost big = render(arch("apple-like", base + "67108864\n"), W, H, {tris}, kFourVaryings);
  EXPECT_EQ(big.partial_renders, 0u);
  const PassCost tbr =
      render(arch("apple-like", base + "65536\n[model]\nkind = \"tbr\"\n[hsr]\nmode = \"none\"\n"), W, H, {tris}, kFourVaryings);
  EXPECT_EQ(tbr.partial_renders, 0u);
  EXPECT_EQ(tbr.onchip.tiles, 8u);
  const double cores = double(small.i("core.shader_cores"));
  const double bytes_per_clk = small.f("dram.bandwidth_gbps") * small.f("dram.efficiency") * 1e3 / small.f("core.clock_mhz");
  const double flush = 3 * (8 * small.f("tile.overhead_cycles") / cores) + 3 * 2 * 64 * 128 * 4 / bytes_per_clk;
  EXPECT_NEAR(tbdr.binning.flush_cycles, flush, 1e-9 * flush);
  EXPECT_NEAR(tbdr.cycles - big.cycles, flush, 1e-6 * flush);
  EXPECT_EQ(bytes(tbdr, Traffic::AttachmentLoad), 3u * 64 * 128 * 4);
}

// geometry.vertex_cache_entries is the post-transform FIFO the model runs on the index stream. A 4 x 4
// quad grid (25 vertices, 96 indices) in row order: with 4 entries each quad brings 2 new vertices and
// the first of a row 4, and nothing survives to the next row (by then 2 (C + 1) = 10 vertices came in):
// 2 x 5 per row, 40 in all. With 16 entries the next row's top vertices are still cached (at most
// 2C + 1 = 9 insertions after each was inserted): every vertex once, 25. Mali's binning writes each
// shaded vertex's 16-byte position (no varyings here): shaded x 16 B. The fetches of vertices the cache
// evicted come back to lines L2 still holds, so DRAM sees each line once whatever the cache: the 25 x
// 16 = 400 B of vertices in 7 lines of 64 B (448 B) and the 96 x 4 = 384 B of indices in 6.
TEST(ArchBinning, VertexCacheEntriesSetTheVertexShaderInvocations) {
  const uint32_t W = 64, H = 64;
  for (const char* preset : {"desktop-imr", "mali-g710-like"}) {
    for (const auto& [entries, shaded] : std::vector<std::pair<int, uint64_t>>{{4, 40}, {16, 25}, {32, 25}}) {
      const ArchConfig cfg = arch(preset, "[geometry]\nvertex_cache_entries = " + std::to_string(entries) + "\n");
      ASSERT_EQ(cfg.i("cache.l2_line_bytes"), 64);
      const PassCost c = render_grid(cfg, W, H, 4, 4);
      if (std::string(preset) == "mali-g710-like") {
        EXPECT_EQ(bytes(c, Traffic::Varyings), shaded * 16) << entries << ": " << c.to_json().dump();
      }
      EXPECT_EQ(bytes(c, Traffic::Vertex), 7u * 64) << preset << " " << entries;
      EXPECT_EQ(bytes(c, Traffic::Index), 6u * 64) << preset << " " << entries;
    }
  }
}

// The FIFO starts empty at every draw: the grid drawn three times in one pass shades 3 x 40 vertices
// with 4 entries and 3 x 25 with 32 (not 25 + 0 + 0: the second draw's vertices were in the first
// draw's cache, which the model keeps numbering across draws). Mali's binning writes 16 B per shaded
// vertex. The 6 index and 7 vertex lines each draw fetches are still in L2 when the next draw fetches
// them again: DRAM reads them once, 6 x 64 and 7 x 64 B (as for one draw, the test above).
TEST(ArchBinning, VertexCacheStartsEmptyAtEachDraw) {
  for (const auto& [entries, shaded] : std::vector<std::pair<int, uint64_t>>{{4, 3 * 40}, {32, 3 * 25}}) {
    const ArchConfig cfg = arch("mali-g710-like", "[geometry]\nvertex_cache_entries = " + std::to_string(entries) + "\n");
    const PassCost c = render_grid(cfg, 64, 64, 4, 4, 3);
    EXPECT_EQ(bytes(c, Traffic::Varyings), shaded * 16) << entries << ": " << c.to_json().dump();
    EXPECT_EQ(bytes(c, Traffic::Vertex), 7u * 64) << entries;
    EXPECT_EQ(bytes(c, Traffic::Index), 6u * 64) << entries;
  }
}

// Transaction elimination writes the signature of every 16x16 block and reads the previous one where it
// exists. 64x64 px = 16 blocks of 8 B (no colour compression, so no other metadata). A run's first frame
// has no previous signature: 16 x 8 = 128 B written, nothing read, no block skipped. The second frame,
// same pass and content: 128 B read, 128 B written, all 16 blocks skipped (0 B of attachment store, where
// the first frame stored 64 x 64 x 4 = 16384 B). A third frame at 32x32 px has 4 blocks, not the 16 of the
// signature before it: nothing to compare, 4 x 8 = 32 B written, none read, 32 x 32 x 4 = 4096 B stored.
TEST(ArchBinning, TransactionEliminationSignatureTraffic) {
  const uint32_t W = 64, H = 64;
  const PassCost c = render(arch("mali-g710-like", "[compression]\ncolour = \"none\"\n"), W, H, {rect(0, 0, 64, 64, W, H)});
  EXPECT_EQ(c.te_blocks, 16u);
  EXPECT_EQ(c.te_skipped_blocks, 0u);
  EXPECT_EQ(bytes(c, Traffic::AttachmentStore), 16384u);
  EXPECT_EQ(bytes(c, Traffic::CompressionMetadata), 16u * 8) << c.to_json().dump();
  const PassCost none = render(arch("mali-g710-like", "[compression]\ncolour = \"none\"\nte_signature_bytes = 0\n"), W, H,
                               {rect(0, 0, 64, 64, W, H)});
  EXPECT_EQ(bytes(none, Traffic::CompressionMetadata), 0u);

  // Three frames of one model: 64x64, 64x64, 32x32 (the same pass and attachment names).
  test::ObservedModel om(arch("mali-g710-like", "[compression]\ncolour = \"none\"\n"));
  const std::vector<glm::vec4> pos = rect(0, 0, 64, 64, W, H);
  const ResourceId b = om.dev.create_buffer("pos", pos.size() * 16);
  om.dev.upload_buffer(b, 0, pos.data(), pos.size() * 16);
  std::vector<PassCost> frames;
  for (uint32_t f = 0; f < 3; ++f) {
    const uint32_t side = f < 2 ? 64 : 32;
    if (f) om.model->begin_frame(f);
    om.dev.begin_render_pass(test::colour_pass(om.dev, side, side, StoreOp::Store));
    om.dev.draw(test::position_draw(b, uint32_t(pos.size()), false, "test"));
    om.dev.end_render_pass();
    frames.push_back(om.model->last_pass());
  }
  // Signatures read + written per frame, the stored bytes and the skipped blocks.
  const uint64_t metadata[3] = {128, 128 + 128, 32}, stored[3] = {16384, 0, 4096}, skipped[3] = {0, 16, 0};
  for (int f = 0; f < 3; ++f) {
    const PassCost& p = frames[f];
    EXPECT_EQ(bytes(p, Traffic::CompressionMetadata), metadata[f]) << f << p.to_json().dump();
    EXPECT_EQ(bytes(p, Traffic::AttachmentStore), stored[f]) << f;
    EXPECT_EQ(p.te_skipped_blocks, skipped[f]) << f;
  }
  // Frames 1 and 2 differ only by the signature read (the geometry's reads are the same): 128 B.
  EXPECT_EQ(frames[1].dram_read_bytes - frames[0].dram_read_bytes, 128u);
}

// Adreno's LRZ buffer: one Z16 per 8x8 block of the 64x64 depth attachment, 64 x 2 B, written by the
// binning pass (2x2 bins) and read back by the bins from L2 (it fits). Without a depth attachment: none.
TEST(ArchBinning, AdrenoLrzBufferTraffic) {
  const uint32_t W = 64, H = 64;
  const PassCost c = render(arch("adreno-740-like", adreno_fixed(32)), W, H, {rect(0, 0, 64, 64, W, H)}, kNoVaryings, true);
  EXPECT_EQ(bytes(c, Traffic::DepthMetadata), 128u) << c.to_json().dump();
  const PassCost no_depth = render(arch("adreno-740-like", adreno_fixed(32)), W, H, {rect(0, 0, 64, 64, W, H)});
  EXPECT_EQ(bytes(no_depth, Traffic::DepthMetadata), 0u);
}

// A LOAD reads a surface as a previous pass stored it: AFBC payload and headers, not W x H x 4 B. Pass 1
// clears and stores a constant target; pass 2 loads it and discards it: it reads what pass 1 wrote.
TEST(ArchBinning, LoadOfACompressedSurfaceReadsItCompressed) {
  const uint32_t W = 64, H = 64;
  Device dev;
  std::unique_ptr<ArchModel> model = make_arch_model(arch("mali-g710-like", "[compression]\ntransaction_elimination = false\n"));
  model->attach_device(&dev);
  dev.set_observer(model.get());
  model->begin_frame(0);
  TextureDesc td;
  td.name = "colour";
  td.format = Format::RGBA8;
  td.width = W;
  td.height = H;
  const ResourceId t = dev.create_texture(td);
  for (int p = 0; p < 2; ++p) {
    RenderPassDesc rp;
    rp.name = "pass" + std::to_string(p);
    AttachmentDesc a;
    a.name = "colour";
    a.texture = t;
    a.load = p == 0 ? LoadOp::Clear : LoadOp::Load;
    a.store = p == 0 ? StoreOp::Store : StoreOp::DontCare;
    rp.attachments = {a};
    dev.begin_render_pass(rp);
    dev.end_render_pass();
  }
  dev.set_observer(nullptr);
  const PassCost& store = model->pass_costs()[0];
  const PassCost& load = model->pass_costs()[1];
  // The cleared (constant) surface: AFBC bodies of 0 B and a 16 B header per 16x16 superblock, 16 of
  // them: 256 B stored, and read back by the LOAD instead of 64 x 64 x 4 = 16384 B.
  EXPECT_EQ(bytes(store, Traffic::AttachmentStore), 0u);
  EXPECT_EQ(bytes(store, Traffic::CompressionMetadata), 256u);
  EXPECT_EQ(bytes(load, Traffic::AttachmentLoad), 0u) << load.to_json().dump();
  EXPECT_EQ(bytes(load, Traffic::CompressionMetadata), 256u);
  EXPECT_EQ(load.dram_read_bytes, 256u);
}
