#include "targets.h"

#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "arch/config.h"
#include "sim/common.h"
#include "sim/scene.h"
#include "traces/trace.h"
#include "workloads/post/cube_lut.h"
#include "workloads/volume/media.h"

namespace tessera::fuzz {

namespace {

// A private folder per process for the inputs that are read from a file (glTF); nothing else in it, so a
// relative URI in the input finds nothing.
const std::string& scratch_dir() {
  static const std::string dir = [] {
    const std::string d = (std::filesystem::temp_directory_path() / ("tessera_fuzz_" + std::to_string(::getpid()))).string();
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

std::string text_of(const uint8_t* data, size_t size) { return std::string(reinterpret_cast<const char*>(data), size); }

}  // namespace

bool gltf(const uint8_t* data, size_t size) {
  const bool glb = size >= 4 && std::memcmp(data, "glTF", 4) == 0;
  const std::string path = scratch_dir() + (glb ? "/input.glb" : "/input.gltf");
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  }
  try {
    const Scene s = load_gltf(path);
    (void)s.evaluate(0.0f);  // the node tree, animations and bounds of what was accepted
    return true;
  } catch (const InputError&) {
    return false;
  }
}

bool arch_toml(const uint8_t* data, size_t size) {
  try {
    (void)load_arch_text(text_of(data, size), "fuzz.toml");
    return true;
  } catch (const InputError&) {
    return false;
  }
}

bool media_toml(const uint8_t* data, size_t size) {
  try {
    (void)parse_media_text(text_of(data, size), "fuzz.toml", scratch_dir());
    return true;
  } catch (const InputError&) {
    return false;
  }
}

bool cube_lut(const uint8_t* data, size_t size) {
  try {
    (void)parse_cube_lut(text_of(data, size), "fuzz.cube");
    return true;
  } catch (const InputError&) {
    return false;
  }
}

bool trace(const uint8_t* data, size_t size) {
  // fmemopen needs a non-empty buffer; an empty file is refused by the reader like any short one.
  static const uint8_t kEmpty = 0;
  std::FILE* f = fmemopen(const_cast<uint8_t*>(size ? data : &kEmpty), size ? size : 1, "rb");
  if (!f) return false;
  try {
    trace::TraceReader reader(f, "fuzz.tstrace", true);
    (void)trace::validate(reader, true);
    return true;
  } catch (const InputError&) {
    return false;
  }
}

const std::vector<Target>& targets() {
  static const std::vector<Target> t = {
      {"gltf", &gltf}, {"arch_toml", &arch_toml}, {"media_toml", &media_toml}, {"cube_lut", &cube_lut}, {"trace", &trace}};
  return t;
}

}  // namespace tessera::fuzz
