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

// Fills rows [y0, y1) of every channel: planes[c] holds (y1 - y0) * width values, row y0 first.
using ExrFillFn = void (*)(void* context, uint32_t y0, uint32_t y1, void* const* planes);

// One image's channels to write: names[c] and planes[c] (width*height values, IEEE half bits when
// `half`, floats otherwise; row 0 on top), PIZ compression, OpenEXR's pool at `threads` threads (set on
// the first call). With `fill`, `planes` is unused: the module asks for strip_rows rows at a time into
// buffers of its own, so no whole-image copy of the channels is made (the file's bytes are the same).
struct ExrWrite {
  uint32_t width = 0, height = 0;
  bool half = false;
  size_t channels = 0;
  const char* const* names = nullptr;
  const void* const* planes = nullptr;
  int threads = 1;
  ExrFillFn fill = nullptr;
  void* fill_context = nullptr;
  uint32_t strip_rows = 0;
};

// Both return 0, or 1 with the library's message (one line) in *error.
using ExrWriteFn = int (*)(const char* path, const ExrWrite* image, std::string* error);
using ExrReadFn = int (*)(const char* path, ExrImage* image, std::string* error);

}  // namespace tessera
