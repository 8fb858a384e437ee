// What-if configuration: --arch-set (checked like a TOML key, applied to every architecture, unused keys
// listed per architecture), which model kinds read a parameter, deprecated parameters (one warning), the
// iso-imr / iso-tbr pair, and the command line end to end (run and replay; bad input: exit 2, one line,
// nothing written).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "arch/config.h"
#include "sim/common.h"
#include "test_support.h"

using namespace tessera;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string error_of_sets(const std::vector<std::string>& sets, const std::string& arch = "mali-g710-like") {
  try {
    ArchConfig a = load_arch(arch);
    apply_arch_sets(a, parse_arch_sets(sets));
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::vector<std::string> g_warnings;
void capture(const std::string& line) { g_warnings.push_back(line); }

struct WarningCapture {
  ArchWarningSink old;
  WarningCapture() : old(set_arch_warning_sink(&capture)) { g_warnings.clear(); }
  ~WarningCapture() { set_arch_warning_sink(old); }
};

}  // namespace

TEST(ArchSet, ValuesAreCheckedLikeTomlKeys) {
  const std::vector<ArchSet> ok = parse_arch_sets({"tile.buffer_bytes=16384", "hsr.mode=none", "dram.bandwidth_gbps=25",
                                                   "zs.hiz=true", "compression.colour=\"none\""});
  ASSERT_EQ(ok.size(), 5u);
  EXPECT_EQ(std::get<int64_t>(ok[0].value), 16384);
  EXPECT_EQ(std::get<std::string>(ok[1].value), "none") << "a choice may be typed bare";
  EXPECT_DOUBLE_EQ(std::get<double>(ok[2].value), 25.0) << "an integer is a valid number";
  EXPECT_TRUE(std::get<bool>(ok[3].value));
  EXPECT_EQ(std::get<std::string>(ok[4].value), "none") << "or quoted";

  struct Bad {
    std::string set, names;
  };
  for (const Bad& b : std::vector<Bad>{{"tile.bufer_bytes=1", "tile.buffer_bytes"},  // lists the table's keys
                                       {"nosuch.key=1", "nosuch.key"},
                                       {"tile.buffer_bytes=abc", "tile.buffer_bytes=abc"},
                                       {"tile.buffer_bytes=1.5", "expected an integer"},
                                       {"tile.buffer_bytes=100", "outside"},
                                       {"dram.bandwidth_gbps=inf", "outside"},
                                       {"hsr.mode=magic", "'magic' is not one of none, fpk, hsr, lrz"},
                                       {"zs.hiz=yes", "zs.hiz=yes"},
                                       {"tile.buffer_bytes", "expected KEY=VALUE"},
                                       {"=3", "expected KEY=VALUE"},
                                       {"tile.buffer_bytes=", "tile.buffer_bytes"},
                                       {"tile.buffer_bytes=1\ncore.clock_mhz = 5", "tile.buffer_bytes"}}) {
    std::string e;
    try {
      parse_arch_sets({b.set});
    } catch (const InputError& err) {
      e = err.what();
    }
    EXPECT_NE(e.find(b.names), std::string::npos) << b.set << " -> [" << e << "]";
    EXPECT_NE(e.find("--arch-set"), std::string::npos) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << "one line: " << e;
  }
  std::string twice;
  try {
    parse_arch_sets({"tile.buffer_bytes=16384", "tile.buffer_bytes=8192"});
  } catch (const InputError& err) {
    twice = err.what();
  }
  EXPECT_NE(twice.find("set twice"), std::string::npos) << twice;
}

TEST(ArchSet, OverridesEveryArchitectureAndListsUnusedKeys) {
  const std::vector<ArchSet> sets = parse_arch_sets({"tile.buffer_bytes=16384", "cache.rop_partitions=2", "core.clock_mhz=500"});
  ArchConfig mali = load_arch("mali-g710-like"), imr = load_arch("desktop-imr");
  const int64_t imr_tib = imr.i("tile.buffer_bytes"), mali_rops = mali.i("cache.rop_partitions");
  apply_arch_sets(mali, sets);
  apply_arch_sets(imr, sets);
  // Read by the kind: set, and recorded as set by --arch-set.
  EXPECT_EQ(mali.i("tile.buffer_bytes"), 16384);
  EXPECT_EQ(mali.set_by.at("tile.buffer_bytes"), "--arch-set");
  EXPECT_EQ(imr.i("cache.rop_partitions"), 2);
  EXPECT_DOUBLE_EQ(mali.f("core.clock_mhz"), 500.0);
  EXPECT_DOUBLE_EQ(imr.f("core.clock_mhz"), 500.0);
  // Not read by the kind: no error, the value untouched, listed as unused.
  EXPECT_EQ(imr.i("tile.buffer_bytes"), imr_tib);
  EXPECT_EQ(mali.i("cache.rop_partitions"), mali_rops);
  ASSERT_EQ(imr.unused.size(), 1u);
  EXPECT_EQ(imr.unused[0].key, "tile.buffer_bytes");
  EXPECT_EQ(imr.unused[0].value, "16384");
  ASSERT_EQ(mali.unused.size(), 1u);
  EXPECT_EQ(mali.unused[0].key, "cache.rop_partitions");
  const json j = imr.to_json();
  ASSERT_TRUE(j.contains("unused"));
  EXPECT_EQ(j["unused"][0]["key"], "tile.buffer_bytes");
  EXPECT_EQ(j["unused"][0]["set_by"], "--arch-set");
  EXPECT_EQ(j["unused"][0]["used_by"], "tbr, tbdr");
  EXPECT_EQ(mali.to_json()["parameters"]["tile.buffer_bytes"]["set_by"], "--arch-set");
  EXPECT_FALSE(load_arch("desktop-imr").to_json().contains("unused")) << "no key without --arch-set";

  // model.kind is applied first, so the other keys are judged against the new kind.
  ArchConfig as_tiler = load_arch("desktop-imr");
  apply_arch_sets(as_tiler, parse_arch_sets({"tile.buffer_bytes=8192", "model.kind=tbr"}));
  EXPECT_EQ(as_tiler.s("model.kind"), "tbr");
  EXPECT_EQ(as_tiler.i("tile.buffer_bytes"), 8192);
  EXPECT_TRUE(as_tiler.unused.empty());
}

TEST(ArchSet, ImpossibleCombinationsNameTheKeyAndValue) {
  std::string e = error_of_sets({"tile.buffer_bytes=12000"});
  EXPECT_NE(e.find("tile.buffer_bytes=12000"), std::string::npos) << e;
  EXPECT_NE(e.find("power of two"), std::string::npos) << e;
  EXPECT_NE(e.find("mali-g710-like"), std::string::npos) << "names the architecture: " << e;
  e = error_of_sets({"gmem.bytes=0"}, "adreno-740-like");
  EXPECT_NE(e.find("gmem.bytes"), std::string::npos) << e;
  e = error_of_sets({"model.kind=imr"});  // mali's FPK is a tiler mechanism
  EXPECT_NE(e.find("hsr.mode"), std::string::npos) << e;
  e = error_of_sets({"tile.width_px=7"});
  EXPECT_NE(e.find("tile.width_px=7"), std::string::npos) << e;
  e = error_of_sets({"tile.height_px=8"}, "apple-like");
  EXPECT_NE(e.find("tile.height_px=8"), std::string::npos) << e;
  EXPECT_EQ(error_of_sets({"model.kind=imr", "hsr.mode=none"}), "") << "consistent again";
}

TEST(ArchSet, KindsOfEveryParameterAreDeclared) {
  auto kinds = [](const char* key) { return find_param(key)->kinds; };
  EXPECT_EQ(kinds("gmem.bytes"), kKindTilers);
  EXPECT_EQ(kinds("tile.buffer_bytes"), kKindTilers);
  EXPECT_EQ(kinds("cache.rop_partitions"), kKindImr);
  EXPECT_EQ(kinds("cache.colour_bytes"), kKindImr);
  EXPECT_EQ(kinds("core.clock_mhz"), kKindAll);
  EXPECT_EQ(kinds("geometry.tiler"), kKindTilers);
  EXPECT_EQ(kinds("geometry.vertex_cache_entries"), kKindAll) << "exact keys, not prefixes, outside tile./gmem.";
  EXPECT_EQ(kinds_string(kKindTilers), "tbr, tbdr");
  EXPECT_EQ(kinds_string(kKindAll), "all");
  for (const ParamSpec& p : arch_params()) EXPECT_NE(p.kinds & kKindAll, 0) << p.key << " is read by no kind";
  EXPECT_EQ(kind_bit("tbdr"), kKindTbdr);
}

TEST(ArchSet, DeprecatedParametersWorkWithOneWarning) {
  const ParamSpec* old = find_param("hsr.fpk_kill_fraction");
  ASSERT_NE(old, nullptr);
  ASSERT_FALSE(old->deprecated.empty());
  EXPECT_NE(old->deprecated.find("hsr.fpk_queue_depth"), std::string::npos);
  const ParamSpec* repl = find_param("hsr.fpk_queue_depth");
  ASSERT_NE(repl, nullptr);
  EXPECT_EQ(repl->type, ParamType::Int);
  EXPECT_TRUE(repl->deprecated.empty());
  {
    WarningCapture w;
    ArchConfig a = load_arch("mali-g710-like");
    EXPECT_TRUE(g_warnings.empty()) << "the presets use no deprecated key";
    apply_arch_sets(a, parse_arch_sets({"hsr.fpk_kill_fraction=0.25", "hsr.fpk_queue_depth=8"}));
    EXPECT_DOUBLE_EQ(a.f("hsr.fpk_kill_fraction"), 0.25) << "still works";
    EXPECT_EQ(a.i("hsr.fpk_queue_depth"), 8);
    ASSERT_EQ(g_warnings.size(), 1u);
    EXPECT_NE(g_warnings[0].find("hsr.fpk_kill_fraction"), std::string::npos) << g_warnings[0];
    EXPECT_NE(g_warnings[0].find("hsr.fpk_queue_depth"), std::string::npos) << g_warnings[0];
    EXPECT_NE(g_warnings[0].find("--arch-set"), std::string::npos) << g_warnings[0];
    EXPECT_EQ(g_warnings[0].find('\n'), std::string::npos);
  }
  {
    WarningCapture w;
    ArchConfig a = load_arch_text("[preset]\ninherits = \"mali-g710-like\"\n[hsr]\nfpk_kill_fraction = 0.75\n", "old.toml");
    EXPECT_DOUBLE_EQ(a.f("hsr.fpk_kill_fraction"), 0.75);
    ASSERT_EQ(g_warnings.size(), 1u);
    EXPECT_NE(g_warnings[0].find("old.toml:4"), std::string::npos) << "names the file and line: " << g_warnings[0];
  }
}

TEST(ArchSet, IsoPresetsDifferOnlyInModelKind) {
  const ArchConfig imr = load_arch("iso-imr"), tbr = load_arch("iso-tbr");
  EXPECT_EQ(imr.s("model.kind"), "imr");
  EXPECT_EQ(tbr.s("model.kind"), "tbr");
  // The documented difference (docs/arch-models.md, arch/presets/iso-tbr.toml): model.kind alone; the
  // tiler's tile sizing is declared in iso-imr, where the IMR does not read it.
  std::set<std::string> differ;
  for (const ParamSpec& p : arch_params())
    if (imr.values.at(p.key) != tbr.values.at(p.key)) differ.insert(p.key);
  EXPECT_EQ(differ, std::set<std::string>{"model.kind"});
  EXPECT_EQ(tbr.s("tile.sizing"), "fixed");
  EXPECT_EQ(tbr.i("tile.width_px"), 32);
  // Both are listed, and neither is one of "the four presets" that tests and docs loop over.
  std::set<std::string> names;
  for (const PresetInfo& p : arch_presets()) names.insert(p.name);
  EXPECT_TRUE(names.count("iso-imr") && names.count("iso-tbr"));
}

// ---- the command line ----

namespace {

struct Result {
  int code = -1;
  std::string out, err;
};

std::string slurp(const std::string& path) {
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

std::string fresh_dir() {
  const std::string d = test::tmp_dir(std::string("arch_set/") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

Result tessera_cli(const std::string& dir, const std::vector<std::string>& args) {
  static int n = 0;
  const std::string tag = dir + "/.io" + std::to_string(n++);
  std::string cmd = quote(TESSERA_BINARY);
  for (const auto& a : args) {
    cmd += ' ';
    cmd += quote(a);
  }
  cmd += " >" + quote(tag + ".out") + " 2>" + quote(tag + ".err") + " </dev/null";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(tag + ".out");
  r.err = slurp(tag + ".err");
  fs::remove(tag + ".out");
  fs::remove(tag + ".err");
  return r;
}

json load_json(const std::string& path) {
  std::ifstream f(path);
  EXPECT_TRUE(f.good()) << path;
  return f.good() ? json::parse(f) : json();
}

const std::vector<std::string> kSmall = {"--width", "32", "--height", "16"};

std::vector<std::string> cat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace

TEST(ArchSetCli, RunAndReplayRecordTheOverridesInConfigJson) {
  const std::string dir = fresh_dir();
  const std::string out = dir + "/run", trace = dir + "/t.tstrace";
  Result r = tessera_cli(dir, cat({"run", "--arch", "desktop-imr,mali-g710-like", "--arch-set", "tile.buffer_bytes=16384",
                                   "--arch-set", "cache.rop_partitions=2", "--record", trace, "--out", out},
                                  kSmall));
  ASSERT_EQ(r.code, 0) << r.err;
  const json mali = load_json(out + "/mali-g710-like/config.json")["arch"];
  const json imr = load_json(out + "/desktop-imr/config.json")["arch"];
  EXPECT_EQ(mali["parameters"]["tile.buffer_bytes"]["value"], 16384);
  EXPECT_EQ(mali["parameters"]["tile.buffer_bytes"]["set_by"], "--arch-set");
  EXPECT_EQ(mali["unused"][0]["key"], "cache.rop_partitions");
  EXPECT_EQ(imr["parameters"]["cache.rop_partitions"]["value"], 2);
  EXPECT_EQ(imr["unused"][0]["key"], "tile.buffer_bytes");
  EXPECT_EQ(imr["unused"][0]["value"], "16384");

  const std::string rep = dir + "/replay";
  r = tessera_cli(dir, {"replay", trace, "--arch", "mali-g710-like", "--arch-set", "tile.buffer_bytes=8192", "--out", rep});
  ASSERT_EQ(r.code, 0) << r.err;
  const json rm = load_json(rep + "/config.json")["arch"];
  EXPECT_EQ(rm["parameters"]["tile.buffer_bytes"]["value"], 8192);
  EXPECT_EQ(rm["parameters"]["tile.buffer_bytes"]["set_by"], "--arch-set");

  // A deprecated key works and warns once on stderr.
  r = tessera_cli(dir, cat({"run", "--arch", "mali-g710-like", "--arch-set", "hsr.fpk_kill_fraction=0.25", "--out", dir + "/old"}, kSmall));
  ASSERT_EQ(r.code, 0) << r.err;
  size_t warnings = 0;
  for (size_t at = r.err.find("deprecated"); at != std::string::npos; at = r.err.find("deprecated", at + 1)) ++warnings;
  EXPECT_EQ(warnings, 1u) << r.err;
  EXPECT_NE(r.err.find("hsr.fpk_queue_depth"), std::string::npos) << r.err;

  // `arch show` says who reads what and takes the same overrides.
  r = tessera_cli(dir, {"arch", "show", "desktop-imr", "--arch-set", "gmem.bytes=1048576"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("read by"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("unused: gmem.bytes=1048576"), std::string::npos) << r.out;
}

TEST(ArchSetCli, BadOverridesExitTwoWithOneLineAndWriteNothing) {
  const std::string dir = fresh_dir();
  struct Case {
    std::vector<std::string> args;
    std::string names;
  };
  const std::vector<Case> cases = {
      {{"--arch-set", "tile.bufer_bytes=16384"}, "tile.bufer_bytes"},
      {{"--arch-set", "tile.buffer_bytes=lots"}, "tile.buffer_bytes=lots"},
      {{"--arch-set", "tile.buffer_bytes=1"}, "tile.buffer_bytes=1"},
      {{"--arch-set", "hsr.mode=magic"}, "magic"},
      {{"--arch-set", "tile.buffer_bytes"}, "--arch-set"},
      {{"--arch", "mali-g710-like", "--arch-set", "tile.buffer_bytes=12000"}, "tile.buffer_bytes=12000"},
  };
  int i = 0;
  for (const Case& c : cases) {
    const std::string out = dir + "/out" + std::to_string(i++);
    Result r = tessera_cli(dir, cat(cat({"run", "--out", out}, kSmall), c.args));
    EXPECT_EQ(r.code, 2) << c.names << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "one line: [" << r.err << "]";
    EXPECT_NE(r.err.find(c.names), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out) && !fs::is_empty(out)) << c.names << ": wrote into the output folder";
  }
}
