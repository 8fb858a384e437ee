#include "common.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

namespace tessera::fuzz {

const std::string& scratch_dir() {
  static const std::string dir = [] {
    const std::string d = (std::filesystem::temp_directory_path() / ("tessera_fuzz_" + std::to_string(::getpid()))).string();
    std::filesystem::create_directories(d);
    // libFuzzer's fork mode runs one process per job: without this each left its folder in /tmp. The
    // handler runs after `dir` is destroyed (it is registered first), so it keeps its own, never-freed copy.
    static const std::string* const owned = new std::string(d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(*owned, ec);
    });
    return d;
  }();
  return dir;
}

void note_refusal(const char* what) {
  static const bool print = std::getenv("TESSERA_FUZZ_PRINT") != nullptr;
  if (print) std::fprintf(stderr, "tessera_fuzz: refused: %s\n", what);
}

std::string write_scratch(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = scratch_dir() + "/" + name;
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return path;
}

}  // namespace tessera::fuzz
