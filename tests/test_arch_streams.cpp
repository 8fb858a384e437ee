// The architecture model's per-raster-tile quad streams (arch/fragments.h): texture lines stored 32 bits
// wide while they fit, 64 bits from the first line that does not, with repeats of one line collapsed.
#include <gtest/gtest.h>

#include <algorithm>

#include "arch/config.h"
#include "arch/buffer_lines.h"
#include "arch/fragments.h"
#include "arch_test_support.h"
#include "sim/observers.h"

using namespace tessera;
using namespace tessera::arch;

namespace {

QuadEvent quad_at(uint32_t x, uint32_t y) {
  QuadEvent e;
  e.x_px = x, e.y_px = y;
  e.covered = e.live = 0xF;
  e.flags = QuadEvent::kOpaque;
  return e;
}

CostGrid grid_64() {
  CostGrid g;
  g.width = g.height = 64;
  g.tile_w = g.tile_h = 16;
  g.block_px = 16;
  g.finish();
  return g;
}

}  // namespace

TEST(ArchStreams, QuadLinesAre32BitAndRepeatsCollapse) {
  const CostGrid g = grid_64();
  QuadStreamSink s;
  s.begin(g, 0, 0, 6, 0);  // 64-byte lines
  Counters c;
  s.on_quad(quad_at(0, 0), c);
  // Addresses from 2^32 (where the device's first resource starts): lines 2^26, 2^26, 2^26 + 1, again
  // 2^26 + 1, then 2^26: three stored, the two repeats collapsed.
  const uint64_t base = 1ull << 32;
  const uint64_t a[] = {base, base + 8, base + 64, base + 127, base};
  s.on_texels(a, 5, 4);
  s.end_subpass(c);
  EXPECT_FALSE(s.wide);
  ASSERT_EQ(s.line_count(), 3u);
  EXPECT_EQ(s.line(0), 1ull << 26);
  EXPECT_EQ(s.line(1), (1ull << 26) + 1);
  EXPECT_EQ(s.line(2), 1ull << 26);
  ASSERT_EQ(s.quads.size(), 1u);
  EXPECT_EQ(s.quads[0].line_begin, 0u);
  EXPECT_EQ(s.quads[0].line_end, 3u);
  EXPECT_EQ(s.quads[0].texels, 5u);
  EXPECT_EQ(s.quads[0].texel_bytes, 20u);
}

TEST(ArchStreams, LinesBeyond32BitsSwitchTheSinkToWideLines) {
  const CostGrid g = grid_64();
  QuadStreamSink s;
  s.begin(g, 0, 0, 6, 0);
  Counters c;
  s.on_quad(quad_at(0, 0), c);
  const uint64_t lo = 1ull << 32, hi = 1ull << 40;  // lines 2^26 and 2^34 (past 32 bits)
  const uint64_t a[] = {lo, lo + 64, hi, hi, hi + 64, lo};
  s.on_texels(a, 6, 4);
  s.on_quad(quad_at(2, 0), c);
  const uint64_t b[] = {lo + 128, hi + 128};
  s.on_texels(b, 2, 4);
  s.end_subpass(c);
  EXPECT_TRUE(s.wide);
  const uint64_t want[] = {1ull << 26, (1ull << 26) + 1, 1ull << 34, (1ull << 34) + 1, 1ull << 26,
                           (1ull << 26) + 2, (1ull << 34) + 2};
  ASSERT_EQ(s.line_count(), 7u);
  for (size_t i = 0; i < 7; ++i) EXPECT_EQ(s.line(i), want[i]) << i;
  ASSERT_EQ(s.quads.size(), 2u);
  EXPECT_EQ(s.quads[0].line_end, 5u);
  EXPECT_EQ(s.quads[1].line_begin, 5u);
  EXPECT_EQ(s.quads[1].line_end, 7u);
  // The next pass starts narrow again, its lines from the start of the (kept) buffer.
  s.begin(g, 0, 0, 6, 0);
  s.on_quad(quad_at(0, 0), c);
  const uint64_t d[] = {lo + 192};
  s.on_texels(d, 1, 4);
  EXPECT_FALSE(s.wide);
  ASSERT_EQ(s.line_count(), 1u);
  EXPECT_EQ(s.line(0), (1ull << 26) + 3);
}

// The end-of-pass texture L2 work runs in hash parts, one per worker: sampled fidelity (the fast estimate
// per cost tile, then the detailed L2 on the sampled tiles) gives the same JSON on 1 and 2 threads.
// (Fast and detailed fidelity: ArchModels.DeterministicAcrossThreadCounts.)
TEST(ArchStreams, SampledFidelityIsTheSameOnAnyThreadCount) {
  for (const char* preset : {"desktop-imr", "adreno-740-like"}) {
    const ArchConfig cfg = load_arch_text(std::string("[preset]\ninherits = \"") + preset +
                                              "\"\ndescription = \"test\"\n[model]\nfidelity = \"sampled\"\n",
                                          "test.toml");
    const nlohmann::json one = test::forward_default_scene_costs(cfg, 1, 320, 180);
    const nlohmann::json two = test::forward_default_scene_costs(cfg, 2, 320, 180);
    EXPECT_EQ(one.dump(), two.dump()) << preset;
    EXPECT_GT(one["frame"]["dram_read_bytes"].get<uint64_t>(), 0u) << preset;
  }
}

// Shader buffer reads (fast and detailed): each quad's distinct lines once, in first-read order; a quad
// whose lines equal the previous quad's shares that run's stored range.
TEST(ArchStreams, BufferLinesOncePerQuadAndRepeatedListsShareOneRange) {
  const CostGrid g = grid_64();
  QuadStreamSink s;
  s.wants_buffer_reads = true;
  s.begin(g, 0, 0, 6, 0);  // 64-byte lines
  Counters c;
  const uint64_t base = 1ull << 32, L = 1ull << 26;  // line L at base
  // Four lanes each gather four SoA arrays 1024 B apart (lines L, L+16, L+32, L+48, cycling), then read
  // two 64-B records spanning lines L+1..L+3 (the second lane one record fewer: a different call).
  const uint64_t gather[] = {base, base + 1024, base + 2048, base + 3072, base + 4, base + 1028, base + 2052, base + 3076};
  const uint64_t recs[] = {base + 64 + 32, base + 128 + 32};
  auto lanes = [&] {
    for (uint32_t lane = 0; lane < 4; ++lane) {
      s.on_buffer_reads(gather, 8, 4);
      s.on_buffer_reads(recs, lane == 1 ? 1 : 2, 64);
    }
  };
  s.on_quad(quad_at(0, 0), c);
  lanes();
  s.on_quad(quad_at(2, 0), c);  // the same list: shares quad 0's range
  lanes();
  s.on_quad(quad_at(4, 0), c);  // another list: records first, one new line
  s.on_buffer_reads(recs, 2, 64);
  const uint64_t other = base + 4096;
  s.on_buffer_reads(&other, 1, 4);
  s.on_buffer_reads(gather, 8, 4);
  s.end_subpass(c);
  const std::vector<uint64_t> first = {L, L + 16, L + 32, L + 48, L + 1, L + 2, L + 3};
  const std::vector<uint64_t> third = {L + 1, L + 2, L + 3, L + 64, L, L + 16, L + 32, L + 48};
  ASSERT_EQ(s.buffer_lines().buffer_runs.size(), 3u);
  EXPECT_EQ(s.buffer_lines().buffer_line.size(), first.size() + third.size());  // the second quad's lines not stored again
  EXPECT_EQ(s.buffer_lines().buffer_runs[1].begin, s.buffer_lines().buffer_runs[0].begin);
  EXPECT_EQ(s.buffer_lines().buffer_runs[1].end, s.buffer_lines().buffer_runs[0].end);
  std::vector<std::vector<uint64_t>> per_quad(3);
  s.buffer_lines().for_each_buffer_line([&](uint32_t q, uint64_t line) { per_quad.at(q).push_back(line); });
  EXPECT_EQ(per_quad[0], first);
  EXPECT_EQ(per_quad[1], first);
  EXPECT_EQ(per_quad[2], third);
  EXPECT_EQ(s.buffer_lines().buffer_addressed_bytes, 2 * (4 * 8 * 4 + 7 * 64) + 2 * 64 + 4 + 8 * 4);
  // The next pass starts empty.
  s.begin(g, 0, 0, 6, 0);
  EXPECT_TRUE(s.buffer_lines().buffer_runs.empty());
  EXPECT_TRUE(s.buffer_lines().buffer_line.empty());
}

// A quad whose calls (addresses, count, bytes) equal those of the quad that made the last run shares that
// run's range without its lines being looked at; a quad whose calls differ (a prefix, one more call, the
// same calls in another order) gets its lines as any other. Lines of 64 B: L = base's line.
TEST(ArchStreams, QuadsWithTheLastRunsCallsShareItsRange) {
  QuadBufferLines b;
  b.begin(6);
  const uint64_t base = 1ull << 32, L = 1ull << 26;
  const uint64_t A[] = {base, base + 64}, B[] = {base + 128}, C[] = {base + 192};  // lines L, L+1 | L+2 | L+3
  auto calls = [&](std::initializer_list<char> which) {
    for (char w : which) {
      if (w == 'A') b.on_buffer_reads(A, 2, 4);
      if (w == 'B') b.on_buffer_reads(B, 1, 4);
      if (w == 'C') b.on_buffer_reads(C, 1, 4);
    }
  };
  b.on_quad(0), calls({'A', 'B'});       // L, L+1, L+2
  b.on_quad(1), calls({'A', 'B'});       // the same calls: quad 0's range
  b.on_quad(2), calls({'A'});            // a prefix: L, L+1 stored anew
  b.on_quad(3), calls({'A', 'C'});       // one call more than quad 2: L, L+1, L+3
  b.on_quad(4), calls({'A', 'C', 'B'});  // L, L+1, L+3, L+2
  b.on_quad(5);                          // no reads: no run, quad 4's calls stay the last run's
  b.on_quad(-1);                         // rejected by early Z
  b.on_quad(6), calls({'A', 'C', 'B'});  // quad 4's range
  b.end_subpass();
  b.on_quad(7), calls({'A', 'C', 'B'});  // the next subpass: still quad 4's range
  b.on_quad(8), calls({'B', 'A'});       // another order: L+2, L, L+1
  b.end_subpass();
  const std::vector<std::vector<uint64_t>> want = {
      {L, L + 1, L + 2}, {L, L + 1, L + 2}, {L, L + 1}, {L, L + 1, L + 3}, {L, L + 1, L + 3, L + 2}, {},
      {L, L + 1, L + 3, L + 2}, {L, L + 1, L + 3, L + 2}, {L + 2, L, L + 1}};
  std::vector<std::vector<uint64_t>> got(want.size());
  b.for_each_buffer_line([&](uint32_t q, uint64_t line) { got.at(q).push_back(line); });
  EXPECT_EQ(got, want);
  ASSERT_EQ(b.buffer_runs.size(), 8u);  // quads 0-4 and 6-8
  EXPECT_EQ(b.buffer_line.size(), 3u + 2 + 3 + 4 + 3);  // quads 0, 2, 3, 4 and 8 stored
  EXPECT_EQ(b.buffer_runs[1].begin, b.buffer_runs[0].begin);
  EXPECT_EQ(b.buffer_runs[5].begin, b.buffer_runs[4].begin);  // quad 6 on quad 4's lines
  EXPECT_EQ(b.buffer_runs[6].begin, b.buffer_runs[4].begin);  // quad 7 too
  // Bytes with an address: A 2 x 4, B and C 4 each; quads 0, 1: 12; 2: 8; 3: 12; 4, 6, 7: 16; 8: 12.
  EXPECT_EQ(b.buffer_addressed_bytes, 104u);
}

// Against the definition on random quads of calls drawn from a few (so that quads repeat their
// neighbours' calls, whole or in part): each quad's distinct lines in first-read order, and a quad whose
// lines equal the previous run's shares its range.
TEST(ArchStreams, BufferLinesOfRandomQuadsAreTheirDistinctLinesInReadOrder) {
  const uint64_t base = 1ull << 32;
  std::vector<std::vector<uint64_t>> pool(6);
  uint64_t state = 12345;
  auto next = [&] { return state = state * 6364136223846793005ull + 1442695040888963407ull, state >> 33; };
  for (auto& c : pool)
    for (uint64_t k = 1 + next() % 12; k > 0; --k) c.push_back(base + 4 * (next() % 200));
  QuadBufferLines b;
  b.begin(6);
  std::vector<std::vector<uint64_t>> want;
  for (int32_t q = 0; q < 400; ++q) {
    b.on_quad(q);
    std::vector<uint64_t> lines;
    // Mostly the previous quad's calls again, sometimes one changed, added or dropped.
    const uint64_t n = q % 7 == 3 ? 0 : 1 + next() % 4;
    for (uint64_t i = 0; i < n; ++i) {
      const std::vector<uint64_t>& c = pool[next() % 3 == 0 ? next() % pool.size() : i % pool.size()];
      b.on_buffer_reads(c.data(), uint32_t(c.size()), 8);
      for (uint64_t a : c)
        for (uint64_t line = a >> 6; line <= (a + 7) >> 6; ++line)
          if (std::find(lines.begin(), lines.end(), line) == lines.end()) lines.push_back(line);
    }
    want.push_back(lines);
    if (q % 50 == 49) b.end_subpass();
  }
  b.end_subpass();
  std::vector<std::vector<uint64_t>> got(want.size());
  b.for_each_buffer_line([&](uint32_t q, uint64_t line) { got.at(q).push_back(line); });
  EXPECT_EQ(got, want);
  for (size_t r = 1; r < b.buffer_runs.size(); ++r) {
    const auto& [q0, q1] = std::pair(b.buffer_runs[r - 1].quad, b.buffer_runs[r].quad);
    EXPECT_EQ(want[q0] == want[q1], b.buffer_runs[r].begin == b.buffer_runs[r - 1].begin) << r;
  }
}

namespace {
// An observer whose raster tile 0 is one given sink (the fan-out's view of one model's sink).
struct OneSink final : PipelineObserver {
  TexelSink* sink = nullptr;
  TexelSink* texel_sink(uint32_t tile) override { return tile == 0 ? sink : nullptr; }
};
}  // namespace

// One list per (raster tile, line size) for every model of a run: the first sink of a pass to ask fills
// it, the others read it; a sink with another line size gets a list of its own. Through the fan-out, so
// only the filling sinks receive the reads.
TEST(ArchStreams, SinksWithOneLineSizeShareOneBufferLineList) {
  const CostGrid g = grid_64();
  BufferLineShare share;
  QuadStreamSink a, b, c;  // a, b: 64-byte lines; c: 128-byte lines
  OneSink oa, ob, oc;
  oa.sink = &a, ob.sink = &b, oc.sink = &c;
  ObserverFanOut fan;
  fan.add(&share), fan.add(&oa), fan.add(&ob), fan.add(&oc);
  auto begin_pass = [&](QuadStreamSink* first) {
    fan.begin_pass(RenderPassDesc{});
    // `first` asks first this pass, so it fills its line size's list.
    std::vector<QuadStreamSink*> order = {first};
    for (QuadStreamSink* s : {&a, &b, &c})
      if (s != first) order.push_back(s);
    for (QuadStreamSink* s : order) {
      const int shift = s == &c ? 7 : 6;
      s->begin(g, 0, 0, shift, 0);
      bool collect = false;
      QuadBufferLines* list = share.lines(0, shift, collect);
      s->use_buffer_lines(list, collect);
    }
  };
  const uint64_t base = 1ull << 32, L = base >> 6, M = base >> 7;
  // Quad 0 reads 4 bytes at offsets 0, 64, 100 and 200: 64-byte lines 0, 1, 1, 3 (L, L+1, L+3 kept);
  // 128-byte lines 0, 0, 0, 1 (M, M+1). Quad 1 reads offset 128: line L+2, and M+1.
  const uint64_t q0[] = {base, base + 64, base + 100, base + 200}, q1[] = {base + 128};
  auto frame = [&] {
    Counters cn;
    TexelSink* t = fan.texel_sink(0);
    ASSERT_NE(t, nullptr);
    EXPECT_TRUE(t->wants_buffer_reads);
    t->on_quad(quad_at(0, 0), cn);
    t->on_buffer_reads(q0, 4, 4);
    t->on_quad(quad_at(2, 0), cn);
    t->on_buffer_reads(q1, 1, 4);
    a.end_subpass(cn), b.end_subpass(cn), c.end_subpass(cn);
  };
  for (QuadStreamSink* first : {&a, &b}) {
    begin_pass(first);
    QuadStreamSink& other = first == &a ? b : a;
    EXPECT_TRUE(first->wants_buffer_reads);
    EXPECT_FALSE(other.wants_buffer_reads);  // reads the list, the fan-out sends it no reads
    EXPECT_TRUE(c.wants_buffer_reads);
    EXPECT_EQ(&a.buffer_lines(), &b.buffer_lines());
    EXPECT_NE(&a.buffer_lines(), &c.buffer_lines());
    frame();
    std::vector<std::vector<uint64_t>> at64(2), at128(2);
    a.buffer_lines().for_each_buffer_line([&](uint32_t q, uint64_t line) { at64.at(q).push_back(line); });
    c.buffer_lines().for_each_buffer_line([&](uint32_t q, uint64_t line) { at128.at(q).push_back(line); });
    EXPECT_EQ(at64[0], (std::vector<uint64_t>{L, L + 1, L + 3}));
    EXPECT_EQ(at64[1], (std::vector<uint64_t>{L + 2}));
    EXPECT_EQ(at128[0], (std::vector<uint64_t>{M, M + 1}));
    EXPECT_EQ(at128[1], (std::vector<uint64_t>{M + 1}));
    EXPECT_EQ(a.buffer_lines().buffer_addressed_bytes, 5u * 4u);  // five 4-byte reads, counted once
    EXPECT_EQ(c.buffer_lines().buffer_addressed_bytes, 5u * 4u);
  }
  // Without a share a sink keeps its own list.
  QuadStreamSink d;
  d.begin(g, 0, 0, 6, 0);
  d.use_buffer_lines(nullptr, true);
  EXPECT_TRUE(d.wants_buffer_reads);
  EXPECT_NE(&d.buffer_lines(), &a.buffer_lines());
}

// Models that share the lists cost the same as each model alone (desktop-imr and mali-g710-like at
// 64-byte lines, desktop-imr at 128-byte lines on a list of its own), fast and detailed fidelity.
TEST(ArchStreams, ModelsSharingBufferLinesCostAsEachAlone) {
  for (const char* fidelity : {"fast", "detailed"}) {
    std::vector<ArchConfig> cfgs;
    for (const char* preset : {"desktop-imr", "mali-g710-like", "desktop-imr"})
      cfgs.push_back(load_arch_text(std::string("[preset]\ninherits = \"") + preset + "\"\ndescription = \"test\"\n[model]\nfidelity = \"" +
                                        fidelity + "\"\n" + (cfgs.size() == 2 ? "[cache]\ntexture_line_bytes = 128\n" : ""),
                                    "test.toml"));
    static const Scene scene = make_default_scene();
    Device dev;
    BufferLineShare share;
    ObserverFanOut fan;
    fan.add(&share);
    std::vector<std::unique_ptr<ArchModel>> models;
    for (const ArchConfig& cfg : cfgs) {
      models.push_back(make_arch_model(cfg));
      models.back()->attach_device(&dev);
      models.back()->share_buffer_lines(&share);
      fan.add(models.back().get());
    }
    auto w = make_workload("forward");
    w->configure(resolve_options(*w, {}));
    FrameRenderer renderer(*w, make_effects(""));
    renderer.prepare(dev, scene);
    ViewRequest view;
    view.width = 320;
    view.height = 180;
    const FrameInput in = make_frame_input(scene, scene.evaluate(0.0f), view, 0, 0.0f);
    dev.set_observer(&fan);
    for (auto& m : models) m->begin_frame(0);
    renderer.render(dev, in);
    dev.set_observer(nullptr);
    for (size_t i = 0; i < cfgs.size(); ++i) {
      nlohmann::json j;
      for (const PassCost& p : models[i]->pass_costs()) j[p.name] = p.to_json();
      j["frame"] = models[i]->frame().to_json();
      EXPECT_EQ(j.dump(), test::forward_default_scene_costs(cfgs[i], 2, 320, 180).dump()) << fidelity << " " << i;
    }
  }
}
