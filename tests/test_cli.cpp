// The `tessera` command line against ../shared/contract.md: the files a run writes and the names in
// stats.json, help texts, bad input (exit code 2, one line on stderr, nothing written), thread-count
// determinism, multi-frame runs, the scene export round trip and a real scene.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "analysis/image_io.h"
#include "sim/common.h"
#include "tests/test_support.h"

using namespace tessera;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct Result {
  int code = -1;
  std::string out, err;
};

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// A fresh, empty folder for the current test (ctest may run several tests of this file at once).
std::string test_dir() {
  const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  const std::string d = test::tmp_dir("cli/" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Runs `tessera args...`, capturing stdout and stderr in files beside `dir`'s contents.
Result tessera_cli(const std::string& dir, const std::vector<std::string>& args) {
  static int n = 0;
  const std::string tag = dir + "/.io" + std::to_string(n++);
  std::string cmd = quote(TESSERA_BINARY);
  // Appended piece by piece (GCC 12 warns falsely on `" " + std::string&&`).
  for (const auto& a : args) {
    cmd += ' ';
    cmd += quote(a);
  }
  cmd += " >";
  cmd += quote(tag + ".out");
  cmd += " 2>";
  cmd += quote(tag + ".err");
  cmd += " </dev/null";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_file(tag + ".out");
  r.err = read_file(tag + ".err");
  fs::remove(tag + ".out");
  fs::remove(tag + ".err");
  return r;
}

json load_json(const std::string& path) {
  std::ifstream f(path);
  EXPECT_TRUE(f.good()) << path;
  return json::parse(f);
}

std::vector<std::string> files_under(const std::string& dir) {
  std::vector<std::string> out;
  if (!fs::exists(dir)) return out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), dir).string());
  std::sort(out.begin(), out.end());
  return out;
}

// Removes host wall-clock times ("host_ms" of passes and frames, "host_timing_ms" of the run): every key
// that starts with "host_", at any depth.
void erase_host_times(json& j) {
  if (j.is_object()) {
    std::vector<std::string> drop;
    for (auto& [k, v] : j.items())
      if (k.rfind("host_", 0) == 0) drop.push_back(k);
    for (const auto& k : drop) j.erase(k);
    for (auto& [k, v] : j.items()) erase_host_times(v);
  } else if (j.is_array()) {
    for (auto& v : j) erase_host_times(v);
  }
}

const json* find_pass(const json& stats, const std::string& name) {
  for (const auto& p : stats.at("passes"))
    if (p.at("name") == name) return &p;
  return nullptr;
}

// Functional counters of the contract: integers, then the two derived floats.
const std::vector<std::string> kIntegerCounters = {
    "vertices_fetched", "vertices_shaded", "primitives_in", "primitives_culled", "primitives_clipped",
    "primitives_rasterized", "fragments_rasterized", "fragments_depth_passed", "fragments_shaded",
    "helper_invocations", "quads", "texel_fetches", "blend_ops", "covered_pixels"};
const std::vector<std::string> kFloatCounters = {"overdraw", "depth_complexity"};
// Lighting counters, in the passes that do the work (and the frame).
const std::vector<std::string> kLightCounters = {"lights_evaluated", "lights_per_pixel_mean", "lights_per_pixel_max",
                                                 "light_false_positive_share"};

void expect_counters(const json& j, const std::string& where) {
  for (const auto& c : kIntegerCounters) {
    ASSERT_TRUE(j.contains(c)) << where << " lacks " << c;
    EXPECT_TRUE(j.at(c).is_number_integer()) << where << "." << c << " = " << j.at(c);
  }
  for (const auto& c : kFloatCounters) {
    ASSERT_TRUE(j.contains(c)) << where << " lacks " << c;
    EXPECT_TRUE(j.at(c).is_number()) << where << "." << c;
  }
}

// The embedded scene's own camera, given explicitly (the framing camera shows it small).
const std::vector<std::string> kCamera = {"--eye", "0,1.7,12", "--target", "0,1.2,0", "--near", "0.1", "--far", "100"};

std::vector<std::string> cat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace

TEST(Cli, RunWritesTheContractFilesAndStats) {
  const std::string dir = test_dir(), out = dir + "/out";
  Result r = tessera_cli(dir, cat({"run", "--width", "160", "--height", "90", "--out", out}, kCamera));
  ASSERT_EQ(r.code, 0) << r.err;

  for (const char* f : {"stats.json", "config.json", "frame.exr", "frame.png", "overdraw.png",
                        "targets/forward.hdr.exr", "targets/forward.depth.exr", "targets/tonemap.display.exr",
                        "counters/forward.exr"})
    EXPECT_TRUE(fs::is_regular_file(out + "/" + f)) << f;
  for (const auto& f : files_under(out)) EXPECT_EQ(f.find(".tmp-"), std::string::npos) << "leftover temporary " << f;

  const json s = load_json(out + "/stats.json");
  for (const char* k : {"tessera_version", "scene", "workload", "arch", "width", "height", "frame", "passes", "culled_passes"})
    EXPECT_TRUE(s.contains(k)) << "stats.json lacks " << k;
  EXPECT_EQ(s.at("scene"), "default");
  EXPECT_EQ(s.at("workload"), "forward");
  EXPECT_EQ(s.at("arch"), "desktop-imr");
  EXPECT_EQ(s.at("width"), 160);
  EXPECT_EQ(s.at("height"), 90);
  EXPECT_TRUE(s.at("culled_passes").is_array());
  ASSERT_TRUE(s.at("passes").is_array());
  ASSERT_GE(s.at("passes").size(), 2u);

  const json& frame = s.at("frame");
  expect_counters(frame, "frame");
  for (const auto& c : kLightCounters) EXPECT_TRUE(frame.contains(c)) << "frame lacks " << c;

  uint64_t geo_shaded = 0, geo_rasterized = 0;
  int geometry_passes = 0;
  for (const auto& p : s.at("passes")) {
    const std::string name = p.at("name");
    expect_counters(p, name);
    const std::string kind = p.at("kind");
    EXPECT_TRUE(kind == "geometry" || kind == "fullscreen" || kind == "compute") << name << " kind " << kind;
    ASSERT_TRUE(p.contains("attachments")) << name;
    for (const auto& a : p.at("attachments")) {
      for (const char* k : {"name", "format", "samples", "load", "store", "transient", "resolve_to"})
        EXPECT_TRUE(a.contains(k)) << name << " attachment lacks " << k;
      const std::string load = a.at("load"), store = a.at("store");
      EXPECT_TRUE(load == "LOAD" || load == "CLEAR" || load == "DONT_CARE") << load;
      EXPECT_TRUE(store == "STORE" || store == "DONT_CARE") << store;
      EXPECT_TRUE(a.at("transient").is_boolean());
      EXPECT_TRUE(a.at("resolve_to").is_null() || a.at("resolve_to").is_string());
      EXPECT_TRUE(a.at("samples").is_number_integer());
    }
    const uint64_t covered = p.at("covered_pixels");
    if (covered) {
      EXPECT_DOUBLE_EQ(p.at("overdraw").get<double>(), double(p.at("fragments_shaded").get<uint64_t>()) / double(covered)) << name;
      EXPECT_DOUBLE_EQ(p.at("depth_complexity").get<double>(),
                       double(p.at("fragments_rasterized").get<uint64_t>()) / double(covered)) << name;
    }
    if (kind == "geometry") {
      ++geometry_passes;
      geo_shaded += p.at("fragments_shaded").get<uint64_t>();
      geo_rasterized += p.at("fragments_rasterized").get<uint64_t>();
    }
  }
  // Frame counters: sums over all passes (covered_pixels is the union over geometry passes, the light
  // maximum a maximum).
  for (const auto& c : kIntegerCounters) {
    if (c == "covered_pixels") continue;
    uint64_t sum = 0;
    for (const auto& p : s.at("passes")) sum += p.at(c).get<uint64_t>();
    EXPECT_EQ(frame.at(c).get<uint64_t>(), sum) << "frame." << c << " is the sum over passes";
  }

  const json* fwd = find_pass(s, "forward");
  ASSERT_NE(fwd, nullptr);
  EXPECT_EQ(fwd->at("kind"), "geometry");
  for (const auto& c : kLightCounters) EXPECT_TRUE(fwd->contains(c)) << "forward lacks " << c;
  ASSERT_EQ(geometry_passes, 1);
  EXPECT_EQ(frame.at("covered_pixels"), fwd->at("covered_pixels")) << "one geometry pass: same covered pixels";
  const uint64_t fc = frame.at("covered_pixels");
  ASSERT_GT(fc, 0u);
  EXPECT_DOUBLE_EQ(frame.at("overdraw").get<double>(), double(geo_shaded) / double(fc));
  EXPECT_DOUBLE_EQ(frame.at("depth_complexity").get<double>(), double(geo_rasterized) / double(fc));

  // The forward pass renders to RGBA16F colour, read by tone mapping (stored), and D32F depth that lives
  // only inside the pass (DONT_CARE, transient).
  bool saw_hdr = false, saw_depth = false;
  for (const auto& a : fwd->at("attachments")) {
    if (a.at("name") == "hdr") {
      saw_hdr = true;
      EXPECT_EQ(a.at("format"), "RGBA16F");
      EXPECT_EQ(a.at("store"), "STORE");
      EXPECT_EQ(a.at("transient"), false);
    } else if (a.at("name") == "depth") {
      saw_depth = true;
      EXPECT_EQ(a.at("format"), "D32F");
      EXPECT_EQ(a.at("store"), "DONT_CARE");
      EXPECT_EQ(a.at("transient"), true);
    }
  }
  EXPECT_TRUE(saw_hdr && saw_depth);

  // counters/forward.exr holds the per-pixel counts whose sums are the pass counters.
  ExrImage c = read_exr(out + "/counters/forward.exr");
  ASSERT_EQ(c.width, 160u);
  ASSERT_EQ(c.height, 90u);
  auto plane = [&](const std::string& n) -> const std::vector<float>& {
    auto it = std::find(c.names.begin(), c.names.end(), n);
    EXPECT_NE(it, c.names.end()) << n;
    return c.planes.at(size_t(it - c.names.begin()));
  };
  double sr = 0, sd = 0, ss = 0;
  uint64_t nonzero = 0;
  for (size_t i = 0; i < size_t(c.width) * c.height; ++i) {
    sr += plane("rasterized")[i];
    sd += plane("depth_passed")[i];
    ss += plane("shaded")[i];
    nonzero += plane("rasterized")[i] != 0.0f;
  }
  EXPECT_EQ(uint64_t(sr), fwd->at("fragments_rasterized").get<uint64_t>());
  EXPECT_EQ(uint64_t(sd), fwd->at("fragments_depth_passed").get<uint64_t>());
  EXPECT_EQ(uint64_t(ss), fwd->at("fragments_shaded").get<uint64_t>());
  EXPECT_EQ(nonzero, fwd->at("covered_pixels").get<uint64_t>());

  uint32_t w = 0, h = 0;
  std::vector<uint8_t> png = read_png(out + "/frame.png", w, h);
  EXPECT_EQ(w, 160u);
  EXPECT_EQ(h, 90u);

  const json cfg = load_json(out + "/config.json");
  EXPECT_EQ(cfg.at("workload").at("options").at("exposure"), "1");
  EXPECT_EQ(cfg.at("workload").at("options").at("ambient"), "0.03");
}

TEST(Cli, HelpListsTheContractFlags) {
  const std::string dir = test_dir();
  struct Case {
    std::vector<std::string> args;
    std::vector<std::string> mentions;
  };
  const std::vector<Case> cases = {
      {{"--help"}, {"run", "workloads", "scene"}},
      {{"run", "--help"},
       {"--scene", "--workload", "--arch", "--width", "--height", "--lights", "--frames", "--threads", "--eye",
        "--target", "--up", "--fovy", "--near", "--far", "--camera", "--set", "--outputs", "--out"}},
      {{"workloads", "--help"}, {"--verbose"}},
      {{"scene", "export", "--help"}, {"--scene", "--out"}},
  };
  for (const Case& c : cases) {
    Result r = tessera_cli(dir, c.args);
    std::string what;
    for (const auto& a : c.args) what += a + " ";
    EXPECT_EQ(r.code, 0) << what << r.err;
    for (const auto& m : c.mentions) EXPECT_NE(r.out.find(m), std::string::npos) << what << "does not mention " << m;
  }
}

struct BadCase {
  std::vector<std::string> args;
  std::string names;  // what the one-line message must mention
};

// Each case: exit code 2, exactly one line on stderr naming the flag, file or value, and no file in the
// output folder.
void expect_bad_input(const std::string& dir, const std::vector<BadCase>& cases) {
  int i = 0;
  for (const BadCase& c : cases) {
    const std::string out = dir + "/out" + std::to_string(i++);
    std::vector<std::string> args = {"run", "--width", "32", "--height", "16", "--out", out};
    args.insert(args.end(), c.args.begin(), c.args.end());
    Result r = tessera_cli(dir, args);
    std::string what;
    for (const auto& a : c.args) what += a + " ";
    EXPECT_EQ(r.code, 2) << what << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << what << ": exactly one line, got [" << r.err << "]";
    EXPECT_TRUE(r.err.size() > 1 && r.err.back() == '\n') << what;
    EXPECT_NE(r.err.find(c.names), std::string::npos) << what << ": message does not name " << c.names << ": " << r.err;
    EXPECT_TRUE(files_under(out).empty()) << what << ": wrote files into the output folder";
  }
}

TEST(Cli, BadInputExitsTwoWithOneLineAndWritesNothing) {
  const std::string dir = test_dir();
  const std::string garbage = dir + "/garbage.gltf";
  std::ofstream(garbage) << "this is { not json";
  expect_bad_input(dir, {
      {{"--bogus"}, "--bogus"},
      {{"--width", "0"}, "--width"},
      {{"--width", "abc"}, "--width"},
      {{"--frames", "0"}, "--frames"},
      {{"--workload", "nosuchworkload"}, "nosuchworkload"},
      {{"--arch", "nosucharch"}, "nosucharch"},
      {{"--set", "badkey=1"}, "badkey"},
      {{"--set", "exposure=-1"}, "exposure"},
      {{"--set", "exposure=abc"}, "abc"},
      {{"--set", "exposure"}, "--set"},
      {{"--eye", "1,2"}, "--eye"},
      {{"--camera", "5"}, "--camera"},  // the embedded scene has one camera
      {{"--near", "1", "--far", "1"}, "--far"},
      {{"--near", "2", "--far", "1"}, "--far"},
      {{"--scene", dir + "/missing.gltf"}, "missing.gltf"},
      {{"--scene", garbage}, "garbage.gltf"},
  });
}

TEST(Cli, TruncatedGlbAndSceneWithoutCamerasAreBadInput) {
  const std::string box = test::scene_path("Box/glTF-Binary/Box.glb");
  TESSERA_REQUIRE_SCENE(box);
  const std::string dir = test_dir();
  const std::string bytes = read_file(box), truncated = dir + "/truncated.glb";
  ASSERT_GT(bytes.size(), 100u);
  std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 2);  // cut in half
  expect_bad_input(dir, {
      {{"--scene", truncated}, "truncated.glb"},
      {{"--scene", box, "--camera", "0"}, "--camera"},  // Box has no camera
  });
}

TEST(Cli, ThreadCountDoesNotChangeImagesOrStats) {
  const std::string dir = test_dir();
  std::string png[2];
  json stats[2];
  for (int k = 0; k < 2; ++k) {
    const std::string out = dir + "/t" + std::to_string(k + 1);
    Result r = tessera_cli(dir, {"run", "--width", "200", "--height", "120", "--threads", std::to_string(k + 1), "--out", out});
    ASSERT_EQ(r.code, 0) << r.err;
    png[k] = read_file(out + "/frame.png");
    stats[k] = load_json(out + "/stats.json");
    erase_host_times(stats[k]);
  }
  ASSERT_FALSE(png[0].empty());
  EXPECT_TRUE(png[0] == png[1]) << "frame.png differs between 1 and 2 threads";
  EXPECT_EQ(stats[0], stats[1]) << "stats.json differs between 1 and 2 threads";
}

TEST(Cli, MultipleFramesWriteEachFrame) {
  const std::string dir = test_dir(), out = dir + "/out";
  Result r = tessera_cli(dir, cat({"run", "--width", "160", "--height", "90", "--frames", "3", "--out", out}, kCamera));
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* f : {"frames/0000.png", "frames/0001.png", "frames/0002.png"})
    EXPECT_TRUE(fs::is_regular_file(out + "/" + f)) << f;
  EXPECT_FALSE(fs::exists(out + "/frames/0003.png"));
  const json s = load_json(out + "/stats.json");
  ASSERT_TRUE(s.contains("frames"));
  ASSERT_EQ(s.at("frames").size(), 3u);
  for (int f = 0; f < 3; ++f) EXPECT_EQ(s.at("frames")[f].at("frame"), f);
  const std::string f0 = read_file(out + "/frames/0000.png"), f2 = read_file(out + "/frames/0002.png");
  EXPECT_NE(f0, f2) << "the default scene is animated: frame 0 and frame 2 must differ";
  // frame.png is the last frame's display image.
  uint32_t w = 0, h = 0, w2 = 0, h2 = 0;
  EXPECT_EQ(read_png(out + "/frame.png", w, h), read_png(out + "/frames/0002.png", w2, h2));
}

// --outputs minimal writes stats.json, config.json and the frame images only, and they are the default
// run's, byte for byte (stats without host times).
TEST(Cli, MinimalOutputsWriteStatsConfigAndFrameImagesOnly) {
  const std::string dir = test_dir(), full = dir + "/default", minimal = dir + "/minimal";
  const std::vector<std::string> args = cat({"run", "--width", "96", "--height", "64", "--frames", "2", "--workload", "deferred"}, kCamera);
  Result r = tessera_cli(dir, cat(args, {"--out", full}));
  ASSERT_EQ(r.code, 0) << r.err;
  r = tessera_cli(dir, cat(args, {"--outputs", "minimal", "--out", minimal}));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<std::string> expected = {"config.json", "frame.exr", "frame.png", "frames/0000.png", "frames/0001.png",
                                             "stats.json"};
  EXPECT_EQ(files_under(minimal), expected);
  const std::vector<std::string> all = files_under(full);
  for (const char* f : {"overdraw.png", "dram.svg", "timeline.json", "tiles.json", "counters/gbuffer.exr"})
    EXPECT_TRUE(std::find(all.begin(), all.end(), f) != all.end()) << "default outputs lack " << f;
  EXPECT_TRUE(std::any_of(all.begin(), all.end(), [](const std::string& f) { return f.rfind("targets/", 0) == 0; }));
  for (const std::string& f : expected) {
    if (f.size() > 5 && f.substr(f.size() - 5) == ".json") continue;
    EXPECT_TRUE(read_file(full + "/" + f) == read_file(minimal + "/" + f)) << f << " differs";
  }
  json a = load_json(full + "/stats.json"), b = load_json(minimal + "/stats.json");
  erase_host_times(a);
  erase_host_times(b);
  EXPECT_EQ(a, b);

  const std::string bad = dir + "/bad";
  r = tessera_cli(dir, {"run", "--width", "32", "--height", "32", "--outputs", "some", "--out", bad});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--outputs"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'some'"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(bad));
}

// frame.exr is the frame's final hdr image whether it is encoded or copied from an equal captured target:
// with bloom compositing into hdr after the lighting pass, default outputs' frame.exr equals minimal's
// byte for byte, and differs from the lighting pass's hdr target (which bloom then changed).
TEST(Cli, FrameExrIsTheFinalHdrWhenAnEffectWritesItAfterLighting) {
  const std::string dir = test_dir(), full = dir + "/default", minimal = dir + "/minimal";
  const std::vector<std::string> args = cat({"run", "--width", "96", "--height", "64", "--workload", "deferred", "--effects", "bloom"}, kCamera);
  Result r = tessera_cli(dir, cat(args, {"--out", full}));
  ASSERT_EQ(r.code, 0) << r.err;
  r = tessera_cli(dir, cat(args, {"--outputs", "minimal", "--out", minimal}));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(read_file(full + "/frame.exr") == read_file(minimal + "/frame.exr"));
  ASSERT_TRUE(fs::exists(full + "/targets/lighting.hdr.exr"));
  EXPECT_FALSE(read_file(full + "/frame.exr") == read_file(full + "/targets/lighting.hdr.exr"));
  // The G-buffer depth the lighting pass only tests against: the same file under both names.
  EXPECT_TRUE(read_file(full + "/targets/gbuffer.depth.exr") == read_file(full + "/targets/lighting.depth.exr"));
}

// replay --outputs minimal: the same files as run --outputs minimal, byte for byte (stats up to host
// times); a bad value is one line, exit 2, nothing written.
TEST(Cli, ReplayTakesMinimalOutputs) {
  const std::string dir = test_dir(), trace = dir + "/t.tstrace", ran = dir + "/ran", replayed = dir + "/replayed";
  Result r = tessera_cli(dir, cat({"run", "--width", "64", "--height", "48", "--frames", "2", "--workload", "deferred",
                                   "--outputs", "minimal", "--record", trace, "--out", ran}, kCamera));
  ASSERT_EQ(r.code, 0) << r.err;
  r = tessera_cli(dir, {"replay", trace, "--outputs", "minimal", "--out", replayed});
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<std::string> expected = {"config.json", "frame.exr", "frame.png", "frames/0000.png", "frames/0001.png",
                                             "stats.json"};
  EXPECT_EQ(files_under(replayed), expected);
  for (const char* f : {"frame.exr", "frame.png", "frames/0001.png"})
    EXPECT_TRUE(read_file(ran + "/" + f) == read_file(replayed + "/" + f)) << f << " differs";
  json a = load_json(ran + "/stats.json"), b = load_json(replayed + "/stats.json");
  erase_host_times(a);
  erase_host_times(b);
  EXPECT_EQ(a["passes"], b["passes"]);
  EXPECT_EQ(a["frame"], b["frame"]);
  const std::string bad = dir + "/bad";
  r = tessera_cli(dir, {"replay", trace, "--outputs", "few", "--out", bad});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--outputs"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("'few'"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(bad));
}

TEST(Cli, ExportedDefaultSceneRendersTheSame) {
  const std::string dir = test_dir(), glb = dir + "/default.glb";
  Result e = tessera_cli(dir, {"scene", "export", "--out", glb});
  ASSERT_EQ(e.code, 0) << e.err;
  ASSERT_TRUE(fs::is_regular_file(glb));
  json stats[2];
  std::string exr[2];
  for (int k = 0; k < 2; ++k) {
    const std::string out = dir + "/r" + std::to_string(k);
    std::vector<std::string> args = cat({"run", "--width", "160", "--height", "90", "--out", out}, kCamera);
    if (k == 1) args = cat(args, {"--scene", glb});
    Result r = tessera_cli(dir, args);
    ASSERT_EQ(r.code, 0) << r.err;
    stats[k] = load_json(out + "/stats.json");
    erase_host_times(stats[k]);
    exr[k] = read_file(out + "/frame.exr");
  }
  // Geometry, materials and textures survive exactly: every fragment, texture and vertex counter of every
  // pass is equal, not only the coverage. Lights survive up to the loader's renormalisation of node
  // rotations (an ulp, which moves spot-light cones): lights_evaluated within 0.1 %, the image within
  // 1e-3 mean absolute error. (Found by this test: the export of a node's raw quaternion and the loader's
  // normalisation do not round-trip bit for bit.)
  ASSERT_GT(exr[0].size(), 1000u);
  ASSERT_EQ(stats[0].at("passes").size(), stats[1].at("passes").size());
  for (size_t i = 0; i < stats[0].at("passes").size(); ++i) {
    const json &a = stats[0]["passes"][i], &b = stats[1]["passes"][i];
    for (const char* k : {"fragments_rasterized", "fragments_depth_passed", "fragments_shaded", "texel_fetches", "covered_pixels",
                          "quads", "blend_ops", "vertices_fetched", "vertices_shaded", "primitives_in", "primitives_rasterized",
                          "lit_fragments", "helper_invocations"})
      if (a.contains(k)) {
        EXPECT_EQ(a.at(k), b.at(k)) << a.at("name") << " " << k;
      }
    if (a.contains("lights_evaluated") && a.at("lights_evaluated").get<double>() > 0) {
      EXPECT_NEAR(b.at("lights_evaluated").get<double>() / a.at("lights_evaluated").get<double>(), 1.0, 1e-3);
    }
  }
  const json* a = find_pass(stats[0], "forward");
  ASSERT_TRUE(a);
  EXPECT_GT(a->at("texel_fetches").get<uint64_t>(), 0u) << "the default scene is textured";
  const ExrImage i0 = read_exr(dir + "/r0/frame.exr"), i1 = read_exr(dir + "/r1/frame.exr");
  ASSERT_EQ(i0.planes.size(), i1.planes.size());
  double diff = 0;
  size_t n = 0;
  for (size_t c = 0; c < 3; ++c)
    for (size_t p = 0; p < i0.planes[c].size(); ++p, ++n) diff += std::fabs(double(i0.planes[c][p]) - i1.planes[c][p]);
  EXPECT_LT(diff / double(n), 1e-3);
}

TEST(Cli, WorkloadsVerboseListsOptions) {
  const std::string dir = test_dir();
  Result r = tessera_cli(dir, {"workloads", "--verbose"});
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* m : {"forward", "exposure", "ambient"}) EXPECT_NE(r.out.find(m), std::string::npos) << m;
}

// Only the command named first gets its options (apps/tessera_main.cpp): each command's help, built on its
// own, is its full help, and a command named later on the line still parses as the command it names.
TEST(Cli, EveryCommandParsesWhenBuiltAlone) {
  const std::string dir = test_dir();
  Result all = tessera_cli(dir, {"--help"});  // every command built
  ASSERT_EQ(all.code, 0) << all.err;
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"run", "--help"}, "--record-events"}, {{"workloads", "--help"}, "--verbose"},
      {{"effects", "--help"}, "--verbose"},   {{"arch", "show", "--help"}, "--arch-set"},
      {{"scene", "export", "--help"}, "--allow-outside-files"}, {{"replay", "--help"}, "--outputs"},
      {{"trace", "info", "--help"}, ".tstrace"},  {{"recost", "--help"}, "--sampling-seed"},
      {{"post", "--help"}, "--effects"},      {{"report", "--help"}, "--out"},
      {{"sweep", "--help"}, "--partition"}};
  for (const auto& [args, mention] : cases) {
    EXPECT_NE(all.out.find(args[0]), std::string::npos) << "tessera --help does not list " << args[0];
    Result r = tessera_cli(dir, args);
    EXPECT_EQ(r.code, 0) << args[0] << ": " << r.err;
    EXPECT_NE(r.out.find(mention), std::string::npos) << args[0] << " --help does not mention " << mention;
  }
  // `run` built, `recost` bare: an extra command name is refused as before, in one line with exit 2.
  Result extra = tessera_cli(dir, {"run", "--out", dir + "/never", "recost"});
  EXPECT_EQ(extra.code, 2) << extra.err;
  EXPECT_EQ(std::count(extra.err.begin(), extra.err.end(), '\n'), 1) << extra.err;
  EXPECT_FALSE(fs::exists(dir + "/never"));
  Result version = tessera_cli(dir, {"--version"});  // no command built at all
  EXPECT_EQ(version.code, 0) << version.err;
  EXPECT_EQ(version.out, std::string(kVersion) + "\n");
}

// TinyGLTF and toml++ are compiled in and stb comes from its archive (deps/CMakeLists.txt): every tessera
// process would otherwise map and relocate their shared libraries at start-up, whatever the command.
TEST(Cli, DamagedHelmetRenders) {
  const std::string scene = test::scene_path("DamagedHelmet/glTF-Binary/DamagedHelmet.glb");
  TESSERA_REQUIRE_SCENE(scene);
  const std::string dir = test_dir(), out = dir + "/out";
  Result r = tessera_cli(dir, {"run", "--scene", scene, "--width", "320", "--height", "180", "--out", out});
  ASSERT_EQ(r.code, 0) << r.err;
  const json s = load_json(out + "/stats.json");
  const json* fwd = find_pass(s, "forward");
  ASSERT_NE(fwd, nullptr);
  EXPECT_GT(fwd->at("fragments_shaded").get<uint64_t>(), 0u);
  uint32_t w = 0, h = 0;
  std::vector<uint8_t> px = read_png(out + "/frame.png", w, h);
  ASSERT_EQ(w, 320u);
  ASSERT_EQ(h, 180u);
  int brightest = 0;
  for (size_t i = 0; i < px.size(); i += 4) brightest = std::max({brightest, int(px[i]), int(px[i + 1]), int(px[i + 2])});
  EXPECT_GT(brightest, 10) << "frame.png is all black";
}

TEST(Cli, SeveralArchitecturesWriteOneFolderEachAndPictures) {
  const std::string d = test_dir();
  const std::string out = d + "/out";
  Result r = tessera_cli(d, {"run", "--width", "160", "--height", "96", "--arch", "mali-g710-like,desktop-imr", "--out", out});
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* f : {"frame.png", "frame.exr", "compare.csv", "compare.md", "mali-g710-like/stats.json",
                        "mali-g710-like/config.json", "mali-g710-like/dram.svg", "mali-g710-like/primitives_per_tile.png",
                        "desktop-imr/stats.json", "desktop-imr/dram.svg"})
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  EXPECT_FALSE(fs::exists(out + "/desktop-imr/primitives_per_tile.png")) << "an IMR does not bin";
  const auto mali = nlohmann::json::parse(read_file(out + "/mali-g710-like/stats.json"));
  const auto& fwd = mali["passes"][0];
  ASSERT_TRUE(fwd.contains("primitives_per_tile"));
  // The histogram covers every tile of the pass: 160x96 in 32x32 tiles is 5 x 3.
  uint64_t tiles = 0;
  for (const auto& b : fwd["primitives_per_tile"]["histogram"]) tiles += b["tiles"].get<uint64_t>();
  EXPECT_EQ(tiles, 15u);
  EXPECT_EQ(fwd["onchip"]["tiles"], 15);
  EXPECT_EQ(mali["arch"], "mali-g710-like");
  EXPECT_NE(read_file(out + "/mali-g710-like/dram.svg").find("<svg"), std::string::npos);
}

namespace {

// A floor quad filling a top-down view and one point light above it (no range), as a .gltf with its buffer
// in a .bin at `bin_uri` relative to the .gltf (written at `bin_path`).
void write_floor_scene(const std::string& gltf_path, const std::string& bin_uri, const std::string& bin_path,
                       double light_intensity, const std::function<void(json&)>& edit = {},
                       const std::function<void(std::vector<float>&, std::vector<float>&)>& edit_vertices = {}) {
  std::vector<float> pos = {-50, 0, -50, 50, 0, -50, 50, 0, 50, -50, 0, 50};
  std::vector<float> nrm = {0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0};
  if (edit_vertices) edit_vertices(pos, nrm);
  const uint16_t idx[6] = {0, 2, 1, 0, 3, 2};
  std::string bin(reinterpret_cast<const char*>(pos.data()), 48);
  bin.append(reinterpret_cast<const char*>(nrm.data()), 48);
  bin.append(reinterpret_cast<const char*>(idx), sizeof idx);
  std::ofstream(bin_path, std::ios::binary) << bin;
  json j;
  j["asset"] = {{"version", "2.0"}};
  j["buffers"] = json::array({{{"uri", bin_uri}, {"byteLength", bin.size()}}});
  j["bufferViews"] = json::array({{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 48}},
                                  {{"buffer", 0}, {"byteOffset", 48}, {"byteLength", 48}},
                                  {{"buffer", 0}, {"byteOffset", 96}, {"byteLength", 12}}});
  j["accessors"] = json::array({{{"bufferView", 0}, {"componentType", 5126}, {"count", 4}, {"type", "VEC3"},
                                 {"min", {-50, 0, -50}}, {"max", {50, 0, 50}}},
                                {{"bufferView", 1}, {"componentType", 5126}, {"count", 4}, {"type", "VEC3"}},
                                {{"bufferView", 2}, {"componentType", 5123}, {"count", 6}, {"type", "SCALAR"}}});
  j["materials"] = json::array({{{"pbrMetallicRoughness", {{"baseColorFactor", {1, 1, 1, 1}}, {"metallicFactor", 0.0},
                                                           {"roughnessFactor", 0.5}}}}});
  j["meshes"] = json::array(
      {{{"primitives", json::array({{{"attributes", {{"POSITION", 0}, {"NORMAL", 1}}}, {"indices", 2}, {"material", 0}}})}}});
  j["extensionsUsed"] = {"KHR_lights_punctual"};
  j["extensions"]["KHR_lights_punctual"]["lights"] = json::array({{{"type", "point"}, {"intensity", light_intensity}}});
  j["nodes"] = json::array({{{"mesh", 0}}, {{"translation", {0, 2, 0}}, {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}}});
  j["scenes"] = json::array({{{"nodes", {0, 1}}}});
  j["scene"] = 0;
  if (edit) edit(j);
  std::ofstream(gltf_path) << j.dump();
}

const std::vector<std::string> kTopDown = {"--eye", "0,10,0", "--target", "0,0,0", "--up", "0,0,-1", "--fovy", "60",
                                           "--near", "0.1", "--far", "100"};

}  // namespace

// A light of intensity 1e38 overflows the RGBA16F HDR target to +Inf at every floor pixel (all of the
// view): the display stays finite (the tone map takes Inf as 1e4, i.e. white) and the tone-map pass counts
// every pixel it sanitised in nonfinite_pixels.
TEST(Cli, OverflowingLightGivesAFiniteDisplayAndCountsThePixels) {
  const std::string dir = test_dir(), out = dir + "/out";
  write_floor_scene(dir + "/floor.gltf", "floor.bin", dir + "/floor.bin", 1e38);
  const uint32_t W = 64, H = 48;
  Result r = tessera_cli(dir, cat({"run", "--scene", dir + "/floor.gltf", "--width", std::to_string(W), "--height",
                                   std::to_string(H), "--out", out}, kTopDown));
  ASSERT_EQ(r.code, 0) << r.err;
  const json s = load_json(out + "/stats.json");
  const json* tm = find_pass(s, "tonemap");
  ASSERT_TRUE(tm) << s.dump();
  ASSERT_TRUE(tm->contains("nonfinite_pixels")) << tm->dump();
  EXPECT_EQ(tm->at("nonfinite_pixels").get<uint64_t>(), uint64_t(W) * H);
  EXPECT_EQ(s.at("frame").at("nonfinite_pixels").get<uint64_t>(), uint64_t(W) * H);
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> px = read_png(out + "/frame.png", w, h);
  ASSERT_EQ(px.size(), size_t(W) * H * 4);
  for (size_t i = 0; i < px.size(); i += 4) ASSERT_EQ(px[i], 255) << "white where the light overflowed, pixel " << i / 4;
  // The same scene at a finite intensity has no key (stats of ordinary frames keep their bytes).
  write_floor_scene(dir + "/floor.gltf", "floor.bin", dir + "/floor.bin", 10.0);
  r = tessera_cli(dir, cat({"run", "--scene", dir + "/floor.gltf", "--width", "64", "--height", "48", "--out", out}, kTopDown));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(find_pass(load_json(out + "/stats.json"), "tonemap")->contains("nonfinite_pixels"));
}

// A scene's files stay in its folder unless --allow-outside-files (contract, "A scene's files").
TEST(Cli, SceneFilesOutsideTheSceneFolderNeedTheFlag) {
  const std::string dir = test_dir(), out = dir + "/out";
  fs::create_directories(dir + "/scene");
  write_floor_scene(dir + "/scene/floor.gltf", "../shared.bin", dir + "/shared.bin", 10.0);
  Result r = tessera_cli(dir, cat({"run", "--scene", dir + "/scene/floor.gltf", "--width", "32", "--height", "24", "--out", out},
                                  kTopDown));
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("'../shared.bin' leaves the scene's folder"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(out));
  r = tessera_cli(dir, cat({"run", "--scene", dir + "/scene/floor.gltf", "--width", "32", "--height", "24",
                            "--allow-outside-files", "--out", out}, kTopDown));
  EXPECT_EQ(r.code, 0) << r.err;
  r = tessera_cli(dir, {"scene", "export", "--scene", dir + "/scene/floor.gltf", "--out", dir + "/x.glb"});
  EXPECT_EQ(r.code, 2) << r.err;
  r = tessera_cli(dir, {"scene", "export", "--scene", dir + "/scene/floor.gltf", "--allow-outside-files", "--out", dir + "/x.glb"});
  EXPECT_EQ(r.code, 0) << r.err;
}

// A frame whose render targets cannot fit is refused before rendering (exit 2, one line, nothing written)
// rather than killed by the OS: 16384 x 16384 deferred with 4x MSAA needs tens of GiB.
TEST(Cli, AFrameTooLargeForMemoryIsRefusedBeforeRendering) {
  const std::string dir = test_dir(), out = dir + "/out";
  {
    std::ifstream mi("/proc/meminfo");
    std::string key, unit;
    uint64_t kib = 0;
    while (mi >> key >> kib >> unit)
      if (key == "MemAvailable:" && kib > (64ull << 20)) GTEST_SKIP() << "more than 64 GiB available: the frame would fit";
  }
  Result r = tessera_cli(dir, {"run", "--width", "16384", "--height", "16384", "--workload", "deferred", "--set", "msaa=4",
                               "--out", out});
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("GiB of memory available"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(out));
  // The limit can be given (TESSERA_MEMORY_LIMIT_BYTES): a 64x48 forward frame's targets need more than 1 KB.
  const std::string cmd = "TESSERA_MEMORY_LIMIT_BYTES=1000 " + quote(TESSERA_BINARY) + " run --width 64 --height 48 --out " +
                          quote(out) + " >/dev/null 2>" + quote(dir + "/err.txt");
  const int status = std::system(cmd.c_str());
  EXPECT_EQ(WEXITSTATUS(status), 2);
  EXPECT_NE(read_file(dir + "/err.txt").find("need"), std::string::npos);
}

// A history's pair is made before the frame's graph, so it is checked on its own: the clouds' full-
// resolution scatter history at 64x48 is two RGBA16F textures, 2 x 64 x 48 x 8 = 49 152 B. One byte less
// refuses it by name; exactly that passes the pair and the frame, whose other targets do not fit, is refused.
TEST(Cli, AHistoryTooLargeForMemoryIsRefusedByName) {
  const std::string dir = test_dir(), out = dir + "/out";
  auto run_with_limit = [&](uint64_t limit) {
    const std::string cmd = "TESSERA_MEMORY_LIMIT_BYTES=" + std::to_string(limit) + " " + quote(TESSERA_BINARY) +
                            " run --width 64 --height 48 --effects clouds --set clouds.resolution=full --set clouds.temporal=on"
                            " --out " + quote(out) + " >/dev/null 2>" + quote(dir + "/err.txt");
    return WEXITSTATUS(std::system(cmd.c_str()));
  };
  EXPECT_EQ(run_with_limit(49151), 2);
  std::string err = read_file(dir + "/err.txt");
  EXPECT_NE(err.find("history 'clouds.scatter'"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_EQ(run_with_limit(49152), 2);
  err = read_file(dir + "/err.txt");
  EXPECT_EQ(err.find("history"), std::string::npos) << err;
  EXPECT_NE(err.find("render targets and buffers need"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out));
}

// SIGTERM or SIGINT part-way through a run: the previous run's folder is as it was and no staging
// folder is left; a finished second run replaces the first whole (no stale frames of a longer run).
TEST(Cli, InterruptedRunLeavesThePreviousOutputIntact) {
  const std::string dir = test_dir(), out = dir + "/out";
  Result r = tessera_cli(dir, cat({"run", "--width", "64", "--height", "36", "--frames", "3", "--out", out}, kCamera));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string before = read_file(out + "/stats.json");
  ASSERT_TRUE(fs::exists(out + "/frames/0002.png"));
  for (const char* sig : {"TERM", "INT"}) {
    // A long run in the background, signalled once its staging folder exists.
    // env --default-signal: a shell's background job would otherwise start with SIGINT ignored.
    const std::string cmd = "cd " + quote(dir) + " && (env --default-signal=INT " + quote(TESSERA_BINARY) +
                            " run --width 1280 --height 720 --frames 20 --out out >/dev/null 2>&1 & pid=$!; "
                            "for i in $(seq 1 200); do ls -a | grep -q '^\\.out\\.tmp-' && break; sleep 0.05; done; sleep 0.5; "
                            "kill -" + sig + " $pid; wait $pid; echo $? > rc.txt)";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    const std::string rc = read_file(dir + "/rc.txt");
    EXPECT_EQ(std::stoi(rc), 128 + (std::string(sig) == "TERM" ? 15 : 2)) << sig << ": ended by the signal";
    EXPECT_EQ(read_file(out + "/stats.json"), before) << sig;
    EXPECT_TRUE(fs::exists(out + "/frames/0002.png")) << sig;
    for (const auto& e : fs::directory_iterator(dir))
      EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << sig << ": left " << e.path();
  }
  r = tessera_cli(dir, cat({"run", "--width", "64", "--height", "36", "--out", out}, kCamera));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(fs::exists(out + "/frames")) << "a one-frame run keeps no frames of the earlier three-frame run";
  // A trace recorded inside --out would go with the old folder: refused before anything is written.
  r = tessera_cli(dir, cat({"run", "--width", "64", "--height", "36", "--out", out, "--record", out + "/t.tstrace"}, kCamera));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("is inside --out"), std::string::npos) << r.err;
}

// Each architecture's stats.json names it and its config.json holds every resolved parameter: the preset's
// own values (as `tessera arch show --json` gives them) with the --arch-set override applied to each.
TEST(Cli, ArchitectureNamesAndResolvedParametersAreRecorded) {
  const std::string dir = test_dir(), out = dir + "/out";
  Result r = tessera_cli(dir, cat({"run", "--width", "64", "--height", "36", "--arch", "mali-g710-like,desktop-imr",
                                   "--arch-set", "dram.bandwidth_gbps=12.5", "--out", out}, kCamera));
  ASSERT_EQ(r.code, 0) << r.err;
  for (const std::string arch : {"mali-g710-like", "desktop-imr"}) {
    SCOPED_TRACE(arch);
    const json s = load_json(out + "/" + arch + "/stats.json");
    EXPECT_EQ(s.at("arch"), arch);
    const json c = load_json(out + "/" + arch + "/config.json");
    ASSERT_TRUE(c.contains("arch")) << c.dump();
    EXPECT_EQ(c["arch"]["name"], arch);
    Result show = tessera_cli(dir, {"arch", "show", arch, "--json"});
    ASSERT_EQ(show.code, 0) << show.err;
    const json preset = json::parse(show.out);
    const json& got = c["arch"]["parameters"];
    ASSERT_EQ(got.size(), preset["parameters"].size());
    size_t same = 0;
    for (auto it = preset["parameters"].begin(); it != preset["parameters"].end(); ++it) {
      ASSERT_TRUE(got.contains(it.key())) << it.key();
      if (it.key() == "dram.bandwidth_gbps") {
        EXPECT_EQ(got[it.key()]["value"].get<double>(), 12.5);
        EXPECT_NE(it.value()["value"].get<double>(), 12.5) << "the preset's own value differs";
      } else {
        EXPECT_EQ(got[it.key()]["value"], it.value()["value"]) << it.key();
        ++same;
      }
    }
    EXPECT_EQ(same + 1, preset["parameters"].size());
  }
}

// Numeric stress on the floor scene (docs/robustness.md, "Numeric stress"): each run succeeds, its display
// image is written, and where the HDR image may hold only finite values it does; the overflowing cases are
// counted in nonfinite_pixels (every pixel: the floor fills the view).
TEST(Cli, NumericStressGivesFiniteDocumentedResults) {
  const std::string dir = test_dir();
  const uint32_t W = 48, H = 32;
  struct Case {
    std::string name;
    double light;
    std::function<void(json&)> edit;
    std::function<void(std::vector<float>&, std::vector<float>&)> vertices;
    std::vector<std::string> extra;
    int64_t nonfinite;  // expected nonfinite_pixels of the tonemap pass, -1: no key (none)
  };
  const std::vector<Case> cases = {
      {"emissive_1e38", 0.0,
       [](json& j) {
         j["materials"][0]["emissiveFactor"] = {1, 1, 1};
         j["materials"][0]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] = 1e38;
         j["extensionsUsed"].push_back("KHR_materials_emissive_strength");
       },
       {}, {}, int64_t(W) * H},
      {"roughness_0", 10.0, [](json& j) { j["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"] = 0.0; }, {}, {}, -1},
      {"roughness_1_metal", 10.0,
       [](json& j) {
         j["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"] = 1.0;
         j["materials"][0]["pbrMetallicRoughness"]["metallicFactor"] = 1.0;
       },
       {}, {}, -1},
      {"zero_normals", 10.0, {}, [](std::vector<float>&, std::vector<float>& n) { std::fill(n.begin(), n.end(), 0.0f); }, {}, -1},
      {"sliver_and_zero_area", 10.0, {},
       [](std::vector<float>& p, std::vector<float>&) {
         p[3 * 3 + 0] = p[0];  // vertex 3 onto vertex 0: the second triangle has zero area
         p[3 * 3 + 2] = p[2];
         p[3 * 2 + 0] = p[0] + 1e-6f;  // vertex 2 nearly on the 0-1 edge: the first triangle is a sliver
         p[3 * 2 + 2] = p[2] + 1e-6f;
       },
       {}, -1},
      {"near_1e-9_far_1e30", 10.0, {}, {}, {"--near", "1e-9", "--far", "1e30"}, -1},
      {"coordinates_1e30", 10.0, [](json& j) { j["nodes"][0]["translation"] = {1e30, 0, 1e30}; }, {}, {}, -1},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string out = dir + "/" + c.name;
    write_floor_scene(dir + "/floor.gltf", "floor.bin", dir + "/floor.bin", c.light, c.edit, c.vertices);
    std::vector<std::string> args = {"run", "--scene", dir + "/floor.gltf", "--width", std::to_string(W), "--height",
                                     std::to_string(H), "--out", out, "--eye", "0,10,0", "--target", "0,0,0", "--up", "0,0,-1"};
    if (c.extra.empty()) args = cat(args, {"--near", "0.1", "--far", "100"});
    args = cat(args, c.extra);
    Result r = tessera_cli(dir, args);
    ASSERT_EQ(r.code, 0) << r.err;
    const json s = load_json(out + "/stats.json");
    const json* tm = find_pass(s, "tonemap");
    ASSERT_TRUE(tm);
    if (c.nonfinite < 0) {
      EXPECT_FALSE(tm->contains("nonfinite_pixels")) << tm->dump();
      const ExrImage hdr = read_exr(out + "/frame.exr");
      for (const auto& plane : hdr.planes)
        for (float v : plane) ASSERT_TRUE(std::isfinite(v)) << "HDR value " << v;
    } else {
      ASSERT_TRUE(tm->contains("nonfinite_pixels"));
      EXPECT_EQ(tm->at("nonfinite_pixels").get<int64_t>(), c.nonfinite);
    }
    uint32_t w = 0, h = 0;
    EXPECT_EQ(read_png(out + "/frame.png", w, h).size(), size_t(W) * H * 4);
  }
}
