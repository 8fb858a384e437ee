// Helpers shared by the tests: where the real scenes are, and a skip with a visible reason when absent.
#pragma once
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace tessera::test {

inline std::string scenes_dir() { return TESSERA_SCENES_DIR; }

// Path of a scene file under the scenes folder, e.g. scene_path("Box/glTF-Binary/Box.glb").
inline std::string scene_path(const std::string& rel) { return scenes_dir() + "/" + rel; }

inline std::string tmp_dir(const std::string& name) {
  std::string d = std::string(TESSERA_TEST_TMP) + "/" + name;
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace tessera::test

// Skips the current test, visibly, when a scene file is missing (a user's clone without ../shared).
#define TESSERA_REQUIRE_SCENE(path)                                                          \
  do {                                                                                       \
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "scene not found, skipped: " << (path); \
  } while (0)
