// Architecture descriptions: the parameter declarations, the built-in presets and their inheritance,
// and the errors for bad files (each naming the key, the file and the line).
#include <gtest/gtest.h>

#include <fstream>
#include <set>

#include "arch/config.h"
#include "sim/common.h"
#include "test_support.h"

using namespace tessera;

namespace {

std::string error_of(const std::string& text, const std::string& name = "user.toml") {
  try {
    load_arch_text(text, name);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ArchConfig, EveryParameterIsDeclaredOnceWithDocAndAValidDefault) {
  std::set<std::string> keys;
  for (const ParamSpec& p : arch_params()) {
    EXPECT_TRUE(keys.insert(p.key).second) << "declared twice: " << p.key;
    EXPECT_NE(p.key.find('.'), std::string::npos) << p.key << " lives in a table";
    EXPECT_FALSE(p.doc.empty()) << p.key;
    if (p.type == ParamType::Int || p.type == ParamType::Float) {
      const double d = std::stod(p.default_value);
      EXPECT_LE(p.min, d) << p.key;
      EXPECT_LE(d, p.max) << p.key;
    }
    if (p.type == ParamType::Choice) {
      EXPECT_NE(std::find(p.choices.begin(), p.choices.end(), p.default_value), p.choices.end()) << p.key;
    }
  }
  EXPECT_GT(keys.size(), 40u);
}

TEST(ArchConfig, PresetsResolveWithTheirSourcedValues) {
  std::set<std::string> names;
  for (const PresetInfo& p : arch_presets()) {
    names.insert(p.name);
    EXPECT_FALSE(p.description.empty()) << p.name;
    ArchConfig a = load_arch(p.name);
    EXPECT_EQ(a.values.size(), arch_params().size()) << p.name << ": every parameter resolved";
  }
  for (const char* n : {"desktop-imr", "mali-g710-like", "adreno-740-like", "apple-like"}) EXPECT_TRUE(names.count(n)) << n;

  const ArchConfig imr = load_arch("desktop-imr");
  EXPECT_EQ(imr.s("model.kind"), "imr");
  EXPECT_TRUE(imr.b("zs.hiz"));
  EXPECT_EQ(imr.s("compression.colour"), "dcc");
  EXPECT_DOUBLE_EQ(imr.f("dram.bandwidth_gbps"), 360.0);  // GA106 class: 192-bit GDDR6 at 15 Gbps
  EXPECT_EQ(imr.i("cache.l2_bytes"), 3 << 20);

  const ArchConfig mali = load_arch("mali-g710-like");
  EXPECT_EQ(mali.s("model.kind"), "tbr");
  EXPECT_EQ(mali.i("tile.width_px"), 32);
  EXPECT_EQ(mali.i("tile.height_px"), 32);
  EXPECT_EQ(mali.s("tile.sizing"), "panfrost");
  EXPECT_EQ(mali.s("hsr.mode"), "fpk");
  EXPECT_EQ(mali.s("geometry.mode"), "idvs");
  EXPECT_TRUE(mali.b("compression.transaction_elimination"));
  EXPECT_DOUBLE_EQ(mali.f("dram.bandwidth_gbps"), 51.2) << "inherited from tbr-base (LPDDR5 6400 x 64 bit)";
  ASSERT_EQ(mali.chain.size(), 3u);
  EXPECT_NE(mali.chain[1].find("tbr-base"), std::string::npos);

  const ArchConfig adreno = load_arch("adreno-740-like");
  EXPECT_EQ(adreno.i("gmem.bytes"), 3 << 20);
  EXPECT_EQ(adreno.s("hsr.mode"), "lrz");
  EXPECT_EQ(adreno.i("gmem.tile_align_w_px"), 96);
  EXPECT_EQ(adreno.i("gmem.tile_align_h_px"), 32);

  const ArchConfig apple = load_arch("apple-like");
  EXPECT_EQ(apple.s("model.kind"), "tbdr");
  EXPECT_EQ(apple.s("hsr.mode"), "hsr");
  EXPECT_EQ(apple.i("tile.buffer_bytes"), 32767);
}

TEST(ArchConfig, UserFilesInheritAndOverride) {
  const std::string dir = tessera::test::tmp_dir("arch_config");
  const std::string path = dir + "/wide-mali.toml";
  std::ofstream(path) << "[preset]\ninherits = \"mali-g710-like\"\ndescription = \"what if\"\n\n[dram]\nbandwidth_gbps = 102.4\n";
  const ArchConfig a = load_arch(path);
  const ArchConfig mali = load_arch("mali-g710-like");
  EXPECT_DOUBLE_EQ(a.f("dram.bandwidth_gbps"), 102.4);
  EXPECT_EQ(a.set_by.at("dram.bandwidth_gbps"), path);
  for (const ParamSpec& p : arch_params()) {
    if (p.key == "dram.bandwidth_gbps") continue;
    EXPECT_EQ(a.values.at(p.key), mali.values.at(p.key)) << p.key;
  }
  EXPECT_EQ(a.to_json()["parameters"]["dram.bandwidth_gbps"]["unit"], "GB/s");

  // A chain of files, relative to each other, and a cycle.
  std::ofstream(dir + "/a.toml") << "[preset]\ninherits = \"b.toml\"\n";
  std::ofstream(dir + "/b.toml") << "[preset]\ninherits = \"a.toml\"\n";
  try {
    load_arch(dir + "/a.toml");
    ADD_FAILURE() << "a cycle must be an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cycle"), std::string::npos) << e.what();
  }
}

TEST(ArchConfig, BadFilesNameTheKeyFileAndLine) {
  std::vector<std::string> all;  // every message, each checked to be one line at the end
  auto error_of = [&all](const std::string& toml) { return all.emplace_back(::error_of(toml)); };
  std::string e = error_of("[preset]\ninherits = \"desktop-imr\"\n[dram]\nbandwidth_gbs = 3\n");
  EXPECT_NE(e.find("user.toml:4"), std::string::npos) << e;
  EXPECT_NE(e.find("dram.bandwidth_gbs"), std::string::npos) << e;
  EXPECT_NE(e.find("dram.bandwidth_gbps"), std::string::npos) << "lists the valid keys of the table: " << e;

  e = error_of("[core]\n\nshader_cores = \"ten\"\n");
  EXPECT_NE(e.find("user.toml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("core.shader_cores"), std::string::npos) << e;

  e = error_of("[core]\nshader_cores = 0\n");
  EXPECT_NE(e.find("outside"), std::string::npos) << e;

  e = error_of("[model]\nkind = \"quantum\"\n");
  EXPECT_NE(e.find("imr, tbr, tbdr"), std::string::npos) << e;

  e = error_of("[model]\nkind = \"imr\"\n[hsr]\nmode = \"hsr\"\n");
  EXPECT_NE(e.find("user.toml:4"), std::string::npos) << "names the line that set hsr.mode: " << e;
  EXPECT_NE(e.find("tbdr"), std::string::npos) << e;

  e = error_of("[tile]\nwidth_px = 17\n[model]\nkind = \"tbr\"\n");
  EXPECT_NE(e.find("tile.width_px"), std::string::npos) << e;

  e = error_of("[preset]\nfavourite = 1\n");
  EXPECT_NE(e.find("preset.favourite"), std::string::npos) << e;

  e = error_of("[core\nclock_mhz = 1\n");
  EXPECT_NE(e.find("user.toml:1"), std::string::npos) << "parse errors carry the line: " << e;

  e = error_of("core = 3\n");
  EXPECT_NE(e.find("must be a table"), std::string::npos) << e;

  // A top-level inherits (outside [preset]) is told where it belongs, with its line.
  e = error_of("# mine\ninherits = \"mali-g710-like\"\n");
  EXPECT_NE(e.find("user.toml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("belongs in the [preset] table"), std::string::npos) << e;
  EXPECT_EQ(e.find("must be a table"), std::string::npos) << e;

  try {
    load_arch("rtx-9090");
    ADD_FAILURE();
  } catch (const InputError& err) {
    EXPECT_NE(std::string(err.what()).find("mali-g710-like"), std::string::npos) << "lists the presets: " << err.what();
    all.push_back(err.what());
  }
  ASSERT_EQ(all.size(), 11u);
  for (const std::string& msg : all) EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
}
