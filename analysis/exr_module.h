// The interface of Tessera's OpenEXR module (analysis/exr_module.cpp, libtessera_exr.so), which
// analysis/image_io.cpp loads with dlopen on the first EXR file read or written: linking OpenEXR and its
// Imath, Iex and IlmThread into the executables cost every process about 3 ms of start-up, and a
// `tessera recost` (tens of ms) writes no EXR.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

#include "image_io.h"

namespace tessera {

// One image's channels to write: names[c] and planes[c] (width*height values, IEEE half bits when
// `half`, floats otherwise; row 0 on top), PIZ compression, OpenEXR's pool at `threads` threads (set on
// the first call).
struct ExrWrite {
  uint32_t width = 0, height = 0;
  bool half = false;
  size_t channels = 0;
  const char* const* names = nullptr;
  const void* const* planes = nullptr;
  int threads = 1;
};

// Both return 0, or 1 with the library's message (one line) in *error.
using ExrWriteFn = int (*)(const char* path, const ExrWrite* image, std::string* error);
using ExrReadFn = int (*)(const char* path, ExrImage* image, std::string* error);

}  // namespace tessera
