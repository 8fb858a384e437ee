// The fuzz targets' seed corpora and every crash the fuzzers found, replayed under the normal build (GCC)
// and the sanitizer leg: each file must parse (valid_*) or be refused as bad input (any other name), and
// nothing may crash or throw anything but InputError (docs/robustness.md, "Fuzzing").
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "targets.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace {

std::vector<uint8_t> bytes_of(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

}  // namespace

TEST(FuzzCorpus, EveryTargetReplaysItsCorpus) {
  for (const tessera::fuzz::Target& t : tessera::fuzz::targets()) {
    const fs::path dir = fs::path(TESSERA_SOURCE_DIR) / "fuzz" / "corpus" / t.name;
    ASSERT_TRUE(fs::is_directory(dir)) << dir;
    size_t valid = 0, refused = 0;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      const std::string name = e.path().filename().string();
      const std::vector<uint8_t> b = bytes_of(e.path());
      bool parsed = false;
      try {
        parsed = t.run(b.data(), b.size());
      } catch (const std::exception& ex) {
        ADD_FAILURE() << t.name << "/" << name << ": threw " << ex.what();
        continue;
      }
      const bool want = name.rfind("valid_", 0) == 0;
      EXPECT_EQ(parsed, want) << t.name << "/" << name << (want ? " should parse" : " should be refused as bad input");
      (want ? valid : refused)++;
    }
    // Each corpus has files of both kinds, so a target that accepts or refuses everything fails.
    EXPECT_GE(valid, 1u) << t.name;
    EXPECT_GE(refused, 1u) << t.name;
  }
}
