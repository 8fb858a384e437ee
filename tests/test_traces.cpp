// Traces end to end through the command line: record a run, replay it, compare every output byte for
// byte (stats.json without host_* timings); bad files exit 2 with one line naming section and offset.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_support.h"

namespace fs = std::filesystem;
using tessera::test::scene_path;
using tessera::test::tmp_dir;

namespace {

struct Result {
  int code;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

Result tessera(const std::string& args, const std::string& dir) {
  const std::string out = dir + "/stdout.txt", err = dir + "/stderr.txt";
  const std::string cmd = std::string(TESSERA_BINARY) + " " + args + " > " + out + " 2> " + err;
  int rc = std::system(cmd.c_str());
  Result r{WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out), slurp(err)};
  if (r.code != 0) std::fprintf(stderr, "[command] %s\n[stderr] %s", cmd.c_str(), r.err.c_str());
  return r;
}

nlohmann::json strip_host(const nlohmann::json& j) {
  if (j.is_object()) {
    nlohmann::json o = nlohmann::json::object();
    for (auto it = j.begin(); it != j.end(); ++it)
      if (it.key().rfind("host_", 0) != 0) o[it.key()] = strip_host(it.value());
    return o;
  }
  if (j.is_array()) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& x : j) a.push_back(strip_host(x));
    return a;
  }
  return j;
}

// Every image of the live run exists in the replay, byte for byte; stats equal without timings.
void expect_same_outputs(const fs::path& live, const fs::path& replay) {
  size_t images = 0;
  for (const auto& e : fs::recursive_directory_iterator(live)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), live);
    const std::string ext = rel.extension().string();
    if (ext != ".png" && ext != ".exr") continue;
    ASSERT_TRUE(fs::exists(replay / rel)) << rel;
    EXPECT_TRUE(slurp(e.path()) == slurp(replay / rel)) << "differs: " << rel;
    ++images;
  }
  EXPECT_GE(images, 4u);
  const auto a = strip_host(nlohmann::json::parse(slurp(live / "stats.json")));
  const auto b = strip_host(nlohmann::json::parse(slurp(replay / "stats.json")));
  EXPECT_EQ(a, b);
}

// Records `run_args`, replays, compares. Returns the trace path.
std::string record_and_replay(const std::string& name, const std::string& run_args) {
  const std::string d = tmp_dir("traces/" + name);
  fs::remove_all(d + "/live");
  fs::remove_all(d + "/replay");
  const std::string trace = d + "/run.tstrace";
  Result r = tessera("run " + run_args + " --out " + d + "/live --record " + trace, d);
  EXPECT_EQ(r.code, 0);
  Result p = tessera("replay " + trace + " --out " + d + "/replay", d);
  EXPECT_EQ(p.code, 0);
  if (r.code == 0 && p.code == 0) expect_same_outputs(d + "/live", d + "/replay");
  return trace;
}

const std::string kHelmet = "DamagedHelmet/glTF-Binary/DamagedHelmet.glb";
const std::string kDuck = "Duck/glTF-Binary/Duck.glb";

TEST(Traces, DefaultSceneSingleFrame) { record_and_replay("default1", "--width 320 --height 180"); }
TEST(Traces, EffectsRecordAndReplay) {
  // A frame composed with an AO effect: compute passes of several dispatches, storage textures and the
  // per-view block replay into the same images and stats, with and without a depth pre-pass.
  record_and_replay("ssao_deferred", "--camera 0 --width 160 --height 90 --workload deferred --effects ssao");
  record_and_replay("ssao_forward_half",
                    "--camera 0 --width 160 --height 90 --workload forward --effects ssao --set ssao.resolution=half "
                    "--set depth=reversed");
}
// Every workload and the features its passes use, recorded and replayed into the same images and stats:
// subpasses with input attachments (deferred merge=subpass), stencil (light volumes on D24S8), MSAA with
// resolves (deferred and forward), compute dispatches and storage buffers (forward-plus, clustered).
TEST(Traces, EveryWorkloadRecordsAndReplays) {
  const char* kArgs = "--camera 0 --width 96 --height 54 --lights 16 ";
  record_and_replay("w_forward", std::string(kArgs) + "--workload forward");
  record_and_replay("w_forward_msaa", std::string(kArgs) + "--workload forward --set msaa=4");
  record_and_replay("w_deferred_subpass", std::string(kArgs) + "--workload deferred --set merge=subpass");
  record_and_replay("w_deferred_volumes", std::string(kArgs) + "--workload deferred --set lighting=volumes");
  record_and_replay("w_deferred_msaa", std::string(kArgs) + "--workload deferred --set msaa=4");
  record_and_replay("w_forward_plus", std::string(kArgs) + "--workload forward-plus");
  record_and_replay("w_clustered", std::string(kArgs) + "--workload clustered");
}
TEST(Traces, DefaultSceneThreeFrames) { record_and_replay("default3", "--width 320 --height 180 --frames 3 --lights 8"); }
TEST(Traces, HelmetSingleFrame) {
  TESSERA_REQUIRE_SCENE(scene_path(kHelmet));
  record_and_replay("helmet1", "--scene " + scene_path(kHelmet) + " --width 480 --height 270");
}
TEST(Traces, HelmetThreeFrames) {
  TESSERA_REQUIRE_SCENE(scene_path(kHelmet));
  record_and_replay("helmet3", "--scene " + scene_path(kHelmet) + " --width 320 --height 180 --frames 3 --lights 4");
}
TEST(Traces, DuckSingleAndThreeFrames) {
  TESSERA_REQUIRE_SCENE(scene_path(kDuck));
  record_and_replay("duck1", "--scene " + scene_path(kDuck) + " --width 320 --height 240");
  record_and_replay("duck3", "--scene " + scene_path(kDuck) + " --width 320 --height 240 --frames 3");
}

TEST(Traces, ReplayOnAnotherArchitectureEqualsALiveRunThere) {
  // Recorded on the default desktop-imr, replayed on two tilers: the images and functional counters are
  // the recording's, the costs those of a live run on each tiler.
  const std::string d = tmp_dir("traces/otherarch");
  for (const char* sub : {"/imr", "/live", "/replay"}) fs::remove_all(d + sub);
  const std::string trace = d + "/imr.tstrace";
  const std::string args = " --width 256 --height 144 --frames 2";
  ASSERT_EQ(tessera("run" + args + " --out " + d + "/imr --record " + trace, d).code, 0);
  ASSERT_EQ(tessera("run" + args + " --arch mali-g710-like,apple-like --out " + d + "/live", d).code, 0);
  ASSERT_EQ(tessera("replay " + trace + " --arch mali-g710-like,apple-like --out " + d + "/replay", d).code, 0);
  for (const char* arch : {"mali-g710-like", "apple-like"}) {
    const auto live = strip_host(nlohmann::json::parse(slurp(d + "/live/" + arch + "/stats.json")));
    const auto rep = strip_host(nlohmann::json::parse(slurp(d + "/replay/" + arch + "/stats.json")));
    EXPECT_EQ(live, rep) << arch;
    EXPECT_EQ(rep["arch"], arch);
    EXPECT_GT(rep["frame"]["cycles"].get<double>(), 0.0);
  }
  const auto imr = strip_host(nlohmann::json::parse(slurp(d + "/imr/stats.json")));
  const auto mali = strip_host(nlohmann::json::parse(slurp(d + "/replay/mali-g710-like/stats.json")));
  EXPECT_EQ(imr["passes"][0]["fragments_shaded"], mali["passes"][0]["fragments_shaded"]) << "functional counters";
  EXPECT_NE(imr["passes"][0]["dram_bytes"], mali["passes"][0]["dram_bytes"]) << "costs differ";
  EXPECT_TRUE(slurp(d + "/imr/frame.png") == slurp(d + "/replay/frame.png")) << "images do not depend on the architecture";
}

TEST(Traces, ReplaysWithoutTheSceneFile) {
  TESSERA_REQUIRE_SCENE(scene_path(kDuck));
  const std::string d = tmp_dir("traces/noscene");
  fs::remove_all(d + "/live");
  fs::remove_all(d + "/replay");
  const std::string copy = d + "/Duck.glb";
  fs::copy_file(scene_path(kDuck), copy, fs::copy_options::overwrite_existing);
  ASSERT_EQ(tessera("run --scene " + copy + " --width 200 --height 150 --out " + d + "/live --record " + d + "/t.tstrace", d).code, 0);
  fs::remove(copy);
  ASSERT_EQ(tessera("replay " + d + "/t.tstrace --out " + d + "/replay", d).code, 0);
  expect_same_outputs(d + "/live", d + "/replay");
}

TEST(Traces, InfoAndValidate) {
  const std::string d = tmp_dir("traces/info");
  fs::remove_all(d + "/live");
  ASSERT_EQ(tessera("run --width 64 --height 64 --frames 2 --out " + d + "/live --record " + d + "/t.tstrace", d).code, 0);
  Result info = tessera("trace info " + d + "/t.tstrace", d);
  ASSERT_EQ(info.code, 0);
  for (const char* key : {"frames:     2", "passes:", "draws:", "dispatches: 0", "resources:", "textures", "buffers",
                          "uploads:", "section:    commands", "section:    blobs", "section:    meta"})
    EXPECT_NE(info.out.find(key), std::string::npos) << key << "\n" << info.out;
  Result v = tessera("trace validate " + d + "/t.tstrace", d);
  ASSERT_EQ(v.code, 0);
  EXPECT_NE(v.out.find("valid"), std::string::npos) << v.out;
}

TEST(Traces, FailedRecordingLeavesNothing) {
  const std::string d = tmp_dir("traces/failrec");
  fs::remove_all(d + "/live");
  Result r = tessera("run --width 64 --height 64 --out " + d + "/live --record " + d + "/no/such/dir/t.tstrace", d);
  EXPECT_EQ(r.code, 2);
  EXPECT_FALSE(fs::exists(d + "/no"));
}

// ---- bad files ----

uint32_t crc32_of(const std::string& s, size_t at, size_t n, uint32_t crc = 0) {
  crc = ~crc;
  for (size_t i = at; i < at + n; ++i) {
    crc ^= uint8_t(s[i]);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}
uint32_t rd32(const std::string& s, size_t at) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= uint32_t(uint8_t(s[at + i])) << (8 * i);
  return v;
}
uint64_t rd64(const std::string& s, size_t at) { return uint64_t(rd32(s, at)) | uint64_t(rd32(s, at + 4)) << 32; }
void wr32(std::string& s, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) s[at + i] = char(v >> (8 * i));
}
struct Section {
  uint64_t offset, size;
};
// Section table entries start at byte 40, 32 bytes each: name[8], offset, size, crc, reserved.
Section section(const std::string& s, int k) { return {rd64(s, 40 + 32 * k + 8), rd64(s, 40 + 32 * k + 16)}; }

class BadTraces : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // ctest runs each test of this suite in its own process, possibly at the same time: one folder each.
    dir_ = tmp_dir("traces/bad_" + std::to_string(::getpid()));
    fs::remove_all(dir_ + "/live");
    ASSERT_EQ(tessera("run --width 64 --height 64 --frames 2 --out " + dir_ + "/live --record " + dir_ + "/good.tstrace", dir_).code, 0);
    good_ = slurp(dir_ + "/good.tstrace");
  }
  // Replay and validate of `bytes` both exit 2 with one line naming `section` and an offset; no output.
  void expect_rejected(const std::string& bytes, const std::string& section_name, const std::string& what = "") {
    const std::string file = dir_ + "/bad.tstrace", out = dir_ + "/out";
    {
      std::ofstream f(file, std::ios::binary);
      f << bytes;
    }
    for (const std::string& cmd : {"replay " + file + " --out " + out, "trace validate " + file, "trace info " + file}) {
      fs::remove_all(out);
      Result r = tessera(cmd, dir_);
      EXPECT_EQ(r.code, 2) << cmd;
      EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
      EXPECT_NE(r.err.find("section '" + section_name + "', offset "), std::string::npos) << cmd << ": " << r.err;
      EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
      if (fs::exists(out)) {
        EXPECT_TRUE(fs::is_empty(out)) << "replay left files in " << out;
      }
    }
  }
  static std::string dir_, good_;
};
std::string BadTraces::dir_, BadTraces::good_;

TEST_F(BadTraces, Truncated) {
  const char* names[4] = {"commands", "blobs", "blobtab", "meta"};
  const size_t cut = good_.size() / 2;
  std::string in;
  for (int k = 0; k < 4; ++k)
    if (section(good_, k).offset <= cut && cut < section(good_, k).offset + section(good_, k).size) in = names[k];
  expect_rejected(good_.substr(0, cut), in, "truncated");
  expect_rejected(good_.substr(0, 20), "header", "truncated");
  expect_rejected(good_.substr(0, good_.size() - 1), "meta", "truncated");
}

TEST_F(BadTraces, FlippedByteInEachSection) {
  const char* names[4] = {"commands", "blobs", "blobtab", "meta"};
  for (int k = 0; k < 4; ++k) {
    const Section s = section(good_, k);
    std::string bad = good_;
    bad[s.offset + s.size / 2] ^= 0x10;
    expect_rejected(bad, names[k], "checksum");
  }
  std::string bad = good_;
  bad[20] ^= 0x01;  // inside the tool version string
  expect_rejected(bad, "header", "checksum");
}

TEST_F(BadTraces, WrongVersion) {
  std::string bad = good_;
  wr32(bad, 8, 99);
  expect_rejected(bad, "header", "unsupported format version 99");
  wr32(bad, 8, 1);  // version 1 (compute passes of one Dispatch, opcode 14) is not read any more
  expect_rejected(bad, "header", "unsupported format version 1 (this Tessera reads versions 2 to 4)");
  // Version 2 (before the Vulkan capture commands) encodes its commands as version 3 does: a trace of
  // only those commands, relabelled version 2 with its header checksum fixed, still loads and replays.
  std::string v2 = good_;
  wr32(v2, 8, 2);
  const size_t header_bytes = rd32(v2, 12);
  wr32(v2, header_bytes - 4, crc32_of(v2, 0, header_bytes - 4));
  {
    std::ofstream f(dir_ + "/v2.tstrace", std::ios::binary);
    f << v2;
  }
  Result r = tessera("trace info " + dir_ + "/v2.tstrace", dir_);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("format version 2"), std::string::npos) << r.out;
  // Version 3 (before DrawScissored and the D16 / BGRA8 formats) likewise.
  std::string v3 = good_;
  wr32(v3, 8, 3);
  wr32(v3, header_bytes - 4, crc32_of(v3, 0, header_bytes - 4));
  {
    std::ofstream f(dir_ + "/v3.tstrace", std::ios::binary);
    f << v3;
  }
  r = tessera("trace info " + dir_ + "/v3.tstrace", dir_);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("format version 3"), std::string::npos) << r.out;
  expect_rejected("not a trace at all, but long enough to have a header ..........", "header", "bad magic");
}

TEST_F(BadTraces, ReferenceOutOfRange) {
  // Walk the commands of the first chunk to the first UploadBuffer (opcode 8), whose body starts with
  // the buffer id, point it past every resource, and fix the checksums so only the reference is wrong.
  std::string bad = good_;
  const Section cmds = section(bad, 0);
  const size_t chunk = cmds.offset, chunk_bytes = rd32(bad, chunk);
  size_t at = chunk + 8;
  while (at < chunk + 8 + chunk_bytes && uint8_t(bad[at]) != 8) at += 5 + rd32(bad, at + 1);
  ASSERT_LT(at, chunk + 8 + chunk_bytes);
  wr32(bad, at + 5, 100000);
  wr32(bad, chunk + 4, crc32_of(bad, chunk + 8, chunk_bytes));
  wr32(bad, 40 + 24, crc32_of(bad, cmds.offset, cmds.size));
  const size_t header_bytes = rd32(bad, 12);
  wr32(bad, header_bytes - 4, crc32_of(bad, 0, header_bytes - 4));
  expect_rejected(bad, "commands", "refers to resource 100000, out of range");
  const std::string off = "offset " + std::to_string(at - cmds.offset) + " ";
  Result r = tessera("trace validate " + dir_ + "/bad.tstrace", dir_);
  EXPECT_NE(r.err.find(off), std::string::npos) << r.err;
}

}  // namespace

// Copies and barriers are commands of the list like the others: recorded, validated and replayed.
#include "sim/device.h"
#include "traces/trace.h"

TEST(Traces, CopiesAndBarriersRecordAndReplay) {
  using namespace tessera;
  const std::string path = tessera::test::tmp_dir("trace_copies") + "/copies.tstrace";
  const uint8_t src_bytes[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
  const uint8_t texels[4 * 4 * 4] = {7, 7, 7, 255, 200, 100, 50, 255};
  {
    trace::TraceRecorder rec(path);
    Device dev;
    dev.set_recorder(&rec);
    rec.record(trace::FrameBeginCmd{0, 0.0f, {}});
    ResourceId a = dev.create_buffer("a", 16), b = dev.create_buffer("b", 16);
    dev.upload_buffer(a, 0, src_bytes, 16);
    dev.copy_buffer(a, b, 4, 2, 8);
    dev.barrier(kBarrierTransfer | kBarrierShaderRead);
    TextureDesc d;
    d.name = "t";
    d.format = Format::RGBA8;
    d.width = d.height = 4;
    ResourceId t1 = dev.create_texture(d), t2 = dev.create_texture(d);
    dev.upload_texture(t1, 0, 0, texels, sizeof texels);
    dev.copy_texture(t1, t2);
    EXPECT_THROW(dev.copy_buffer(a, b, 10, 0, 8), InputError) << "reads past the end of a";
    TextureDesc h = d;
    h.name = "history";
    h.format = Format::R32F;
    h.mip_levels = 2;
    ResourceId t3 = dev.create_texture(h);
    dev.clear_texture(t3, glm::vec4(0.625f));
    rec.record(trace::FrameEndCmd{0, {t2}, {t2}, {}});
    rec.finish(nlohmann::json::object(), 1);
  }
  trace::TraceReader reader(path);
  const trace::TraceSummary summary = trace::validate(reader, true);
  EXPECT_EQ(summary.frames, 1u);
  trace::TraceReader again(path);
  Device dev;
  trace::replay(again, dev, {});
  const std::vector<uint8_t>& b = dev.buffer(1).bytes;
  const std::vector<uint8_t> expect = {0, 0, 4, 5, 6, 7, 8, 9, 10, 11, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(b, expect);
  EXPECT_EQ(std::memcmp(dev.texture(3).data(0), texels, sizeof texels), 0) << "the copied texture";
  const Texture& cleared = dev.texture(4);
  EXPECT_EQ(cleared.load(0, 0, 3, 3).r, 0.625f) << "ClearTexture replayed";
  EXPECT_EQ(cleared.load(1, 0, 1, 1).r, 0.625f) << "every level";
}

// Compute passes of several dispatches: recorded as BeginComputePass, Dispatch..., EndComputePass
// (the one-dispatch form too), validated, and replayed into the same passes.
#include "workloads/light_culling.h"

namespace {

// Group g (linear) writes g + 1 + the uniform at element g of storage buffer 0.
class FillCS final : public tessera::ComputeShader {
 public:
  const char* name() const override { return "test_traces.fill"; }
  glm::uvec3 local_size() const override { return {2, 2, 1}; }
  tessera::ShaderCost cost() const override { return {}; }
  void run_group(tessera::ComputeContext& ctx) const override {
    const uint32_t g = ctx.group_id.x + ctx.group_count.x * ctx.group_id.y;
    const uint32_t v = g + 1 + ctx.res->u<uint32_t>();
    std::memcpy(ctx.rw_buffers[0]->bytes.data() + size_t(g) * 4, &v, 4);
  }
};
const FillCS kFill;
const bool kFillRegistered = (tessera::register_shader(&kFill), true);

tessera::DispatchCommand fill(tessera::ResourceId buf, uint32_t gx, uint32_t gy, uint32_t add) {
  tessera::DispatchCommand cmd;
  cmd.cs = &kFill;
  cmd.groups = glm::uvec3(gx, gy, 1);
  cmd.bindings.set_uniforms(add);
  cmd.rw_buffers[0] = buf;
  return cmd;
}

}  // namespace

TEST(Traces, ComputePassesOfSeveralDispatchesRecordAndReplay) {
  using namespace tessera;
  const std::string path = tessera::test::tmp_dir("trace_compute") + "/compute.tstrace";
  std::vector<uint8_t> live_a, live_b;
  {
    trace::TraceRecorder rec(path);
    Device dev;
    dev.set_recorder(&rec);
    rec.record(trace::FrameBeginCmd{0, 0.0f, {}});
    ResourceId a = dev.create_buffer("a", 64 * 4), b = dev.create_buffer("b", 64 * 4);
    dev.begin_compute_pass("chain");
    dev.dispatch(fill(a, 4, 3, 0));
    dev.barrier(kBarrierShaderWrite | kBarrierShaderRead);
    dev.dispatch(fill(b, 5, 2, 100));
    dev.end_compute_pass();
    dev.dispatch("single", fill(a, 2, 1, 1000));
    TextureDesc d;
    d.name = "out";
    d.format = Format::RGBA8_SRGB;
    ResourceId t = dev.create_texture(d);
    rec.record(trace::FrameEndCmd{0, {t}, {t}, {}});
    rec.finish(nlohmann::json::object(), 1);
    live_a = dev.buffer(a).bytes;
    live_b = dev.buffer(b).bytes;
  }
  trace::TraceReader reader(path);
  const trace::TraceSummary summary = trace::validate(reader, true);
  EXPECT_EQ(summary.passes, 2u);
  EXPECT_EQ(summary.dispatches, 3u);
  trace::TraceReader again(path);
  Device dev;
  trace::replay(again, dev, {});
  ASSERT_EQ(dev.passes().size(), 2u);
  EXPECT_EQ(dev.passes()[0].name, "chain");
  EXPECT_EQ(dev.passes()[0].dispatches, 2u);
  EXPECT_EQ(dev.passes()[0].counters.workgroups, 12u + 10u);
  EXPECT_EQ(dev.passes()[1].name, "single");
  EXPECT_EQ(dev.passes()[1].dispatches, 1u);
  EXPECT_EQ(dev.buffer(0).bytes, live_a);
  EXPECT_EQ(dev.buffer(1).bytes, live_b);
  uint32_t v;
  std::memcpy(&v, live_b.data() + 9 * 4, 4);
  EXPECT_EQ(v, 110u);
}

namespace {

// A trace of `cmds` (after a texture and a buffer are created) whose nesting is wrong: `trace validate`
// and `replay` must both exit 2 with one line saying `what`.
void expect_bad_nesting(const std::string& name, const std::function<void(tessera::trace::TraceRecorder&)>& cmds,
                        const std::string& what) {
  using namespace tessera;
  const std::string d = tessera::test::tmp_dir("traces/nesting");
  const std::string path = d + "/" + name + ".tstrace";
  {
    trace::TraceRecorder rec(path);
    TextureDesc t;
    t.name = "colour";
    rec.record(trace::CreateTextureCmd{{0}, t});
    rec.record(trace::CreateBufferCmd{{1}, "spheres", 64});
    rec.record(trace::FrameBeginCmd{0, 0.0f, {}});
    cmds(rec);
    const nlohmann::json meta = {{"tool", "tessera test"},
                                 {"scene", {{"name", "none"}, {"source", "none"}, {"triangles", 0}}},
                                 {"workload", {{"name", "forward"}, {"options", nlohmann::json::object()}}},
                                 {"arch", "desktop-imr"},
                                 {"run", {{"width", 8}, {"height", 8}, {"frames", 1}, {"fps", 30.0}, {"lights", 0}}}};
    rec.finish(meta, 1);
  }
  fs::remove_all(d + "/out");
  for (const std::string& cmd : {"trace validate " + path, "replay " + path + " --out " + d + "/out"}) {
    Result r = tessera(cmd, d);
    EXPECT_EQ(r.code, 2) << name << ": " << cmd;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find("section 'commands', offset "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << name << ": " << r.err;
  }
}

tessera::trace::DispatchCmd bounds_dispatch() {
  tessera::DispatchCommand cmd;
  cmd.cs = tessera::light_bounds_cs();  // a shader the tessera binary knows
  cmd.groups = glm::uvec3(1);
  cmd.rw_buffers[tessera::kBufLightSpheres] = 1;
  return {cmd};
}

}  // namespace

TEST(Traces, BadComputePassNestingIsRejected) {
  using namespace tessera::trace;
  expect_bad_nesting("outside", [](TraceRecorder& r) { r.record(bounds_dispatch()); }, "dispatch outside a compute pass");
  expect_bad_nesting(
      "nested",
      [](TraceRecorder& r) {
        r.record(BeginComputePassCmd{"a"});
        r.record(BeginComputePassCmd{"b"});
      },
      "compute pass begins inside a compute pass");
  expect_bad_nesting(
      "render_inside",
      [](TraceRecorder& r) {
        r.record(BeginComputePassCmd{"a"});
        tessera::RenderPassDesc rp;
        rp.name = "render";
        tessera::AttachmentDesc att;
        att.name = "colour";
        att.texture = 0;
        rp.attachments = {att};
        r.record(BeginRenderPassCmd{rp});
      },
      "render pass begins inside a compute pass");
  expect_bad_nesting("end_without_begin", [](TraceRecorder& r) { r.record(EndComputePassCmd{}); },
                     "end of a compute pass that did not begin");
  expect_bad_nesting(
      "copy_inside",
      [](TraceRecorder& r) {
        r.record(BeginComputePassCmd{"a"});
        r.record(CopyBufferCmd{{1}, {1}, 0, 0, 4});
      },
      "buffer copy inside a compute pass");
  expect_bad_nesting("ends_inside", [](TraceRecorder& r) { r.record(BeginComputePassCmd{"a"}); },
                     "the stream ends inside a compute pass");
}

// Version 4: a scissored draw (DrawScissored) into a BGRA8 target with a D16 depth buffer records and
// replays to the same bytes and counts; an unscissored draw stays a Draw.
namespace {

class OverVS final : public tessera::VertexShader {  // one triangle over the whole target
 public:
  const char* name() const override { return "test_traces.over_vs"; }
  int varying_count() const override { return 0; }
  tessera::ShaderCost cost() const override { return {}; }
  void run(const tessera::ShaderResources&, const tessera::VertexInput& in, tessera::VertexOutput& out) const override {
    const float x = in.vertex_index == 2 ? 3.0f : -1.0f, y = in.vertex_index == 1 ? -3.0f : 1.0f;
    out.clip = glm::vec4(x, y, 0.25f, 1.0f);
  }
};
class ColorFS final : public tessera::FragmentShader {  // the colour in its uniforms
 public:
  const char* name() const override { return "test_traces.color_fs"; }
  tessera::ShaderCost cost() const override { return {}; }
  void run(tessera::FragmentQuad& q) const override {
    for (int l = 0; l < 4; ++l) q.color[0][l] = q.res->u<glm::vec4>();
  }
};
const OverVS kOverVS;
const ColorFS kColorFS;
const bool kOverRegistered = (tessera::register_shader(&kOverVS), tessera::register_shader(&kColorFS), true);

}  // namespace

TEST(Traces, ScissoredDrawsD16AndBgra8RecordAndReplay) {
  using namespace tessera;
  const std::string path = tessera::test::tmp_dir("trace_scissor") + "/scissor.tstrace";
  std::vector<uint8_t> live_color, live_depth;
  Counters live;
  auto frame = [](Device& dev) {
    TextureDesc c;
    c.name = "color";
    c.format = Format::BGRA8;
    c.width = 20;
    c.height = 10;
    TextureDesc z = c;
    z.name = "depth";
    z.format = Format::D16;
    const ResourceId ct = dev.create_texture(c), zt = dev.create_texture(z);
    RenderPassDesc rp;
    rp.name = "pass";
    AttachmentDesc a;
    a.name = "color";
    a.texture = ct;
    AttachmentDesc d = a;
    d.name = "depth";
    d.texture = zt;
    rp.attachments = {a, d};
    dev.begin_render_pass(rp);
    DrawCommand cmd;
    cmd.pipeline.vs = &kOverVS;
    cmd.pipeline.fs = &kColorFS;
    cmd.pipeline.raster.cull = CullMode::None;
    cmd.count = 3;
    cmd.bindings.set_uniforms(glm::vec4(1.0f, 0.0f, 0.0f, 1.0f));
    cmd.label = "cut";
    cmd.scissor = {3, 1, 10, 6};
    dev.draw(cmd);
    cmd.bindings.set_uniforms(glm::vec4(0.0f, 0.0f, 1.0f, 1.0f));
    cmd.scissor = {};
    cmd.label = "whole";
    dev.draw(cmd);  // same depth: LESS fails where the first draw wrote
    dev.end_render_pass();
    return std::pair{ct, zt};
  };
  {
    trace::TraceRecorder rec(path);
    Device dev;
    dev.set_recorder(&rec);
    rec.record(trace::FrameBeginCmd{0, 0.0f, {}});
    const auto [ct, zt] = frame(dev);
    TextureDesc d;
    d.name = "out";
    d.format = Format::RGBA8_SRGB;
    ResourceId t = dev.create_texture(d);
    rec.record(trace::FrameEndCmd{0, {t}, {t}, {}});
    rec.finish(nlohmann::json::object(), 1);
    live_color.assign(dev.texture(ct).data(0), dev.texture(ct).data(0) + dev.texture(ct).size_bytes());
    live_depth.assign(dev.texture(zt).data(0), dev.texture(zt).data(0) + dev.texture(zt).size_bytes());
    live = dev.passes().back().counters;
    // Red (bytes B, G, R, A = 0, 0, 255, 255) inside [3, 10) x [1, 6), blue outside.
    const uint8_t* in = dev.texture(ct).data(dev.texture(ct).offset(0, 0, 3, 1));
    const uint8_t* out = dev.texture(ct).data(dev.texture(ct).offset(0, 0, 2, 1));
    EXPECT_EQ(in[0], 0);
    EXPECT_EQ(in[2], 255);
    EXPECT_EQ(out[0], 255);
    EXPECT_EQ(out[2], 0);
    EXPECT_EQ(live.fragments_rasterized, 7u * 5u + 20u * 10u);
    EXPECT_EQ(live.fragments_depth_passed, 7u * 5u + 20u * 10u - 7u * 5u);
  }
  trace::TraceReader reader(path);
  EXPECT_EQ(reader.format_version(), trace::kFormatVersion);
  const trace::TraceSummary summary = trace::validate(reader, true);
  EXPECT_EQ(summary.draws, 2u);
  trace::TraceReader again(path);
  Device dev;
  trace::replay(again, dev, {});
  ASSERT_EQ(dev.passes().size(), 1u);
  const Texture& c = dev.texture(0);
  const Texture& z = dev.texture(1);
  EXPECT_EQ(c.format(), Format::BGRA8);
  EXPECT_EQ(z.format(), Format::D16);
  EXPECT_EQ(std::vector<uint8_t>(c.data(0), c.data(0) + c.size_bytes()), live_color);
  EXPECT_EQ(std::vector<uint8_t>(z.data(0), z.data(0) + z.size_bytes()), live_depth);
  EXPECT_EQ(dev.passes()[0].counters.fragments_rasterized, live.fragments_rasterized);
  EXPECT_EQ(dev.passes()[0].counters.fragments_depth_passed, live.fragments_depth_passed);
}
