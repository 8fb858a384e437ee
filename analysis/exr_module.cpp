// Tessera's OpenEXR reader and writer, a module that analysis/image_io.cpp loads on first use
// (exr_module.h says why). C entry points; errors come back as messages, never as exceptions.
#include <ImfChannelList.h>
#include <ImfCompression.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfThreading.h>

#include <algorithm>
#include <exception>

#include "exr_module.h"

namespace {

std::string one_line(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  return s;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) int tessera_exr_write(const char* path, const tessera::ExrWrite* img,
                                                                        std::string* error) {
  // OpenEXR compresses a file's line blocks on its own thread pool, as many threads as Tessera may use
  // (--threads); the bytes do not depend on it. Set once, before the first file.
  static const bool threads_set = (Imf::setGlobalThreadCount(img->threads), true);
  (void)threads_set;
  try {
    Imf::Header header(int(img->width), int(img->height));
    // PIZ: lossless and, measured on 1080p frames and G-buffer targets (docs/benchmarks.md), 1.5-2.3x
    // faster to encode than ZIP's 16 scanlines at about the same size (smaller on half data).
    header.compression() = Imf::PIZ_COMPRESSION;
    const Imf::PixelType type = img->half ? Imf::HALF : Imf::FLOAT;
    const size_t bytes = img->half ? sizeof(uint16_t) : sizeof(float);
    Imf::FrameBuffer fb;
    for (size_t c = 0; c < img->channels; ++c) {
      header.channels().insert(img->names[c], Imf::Channel(type));
      // OpenEXR's Slice takes a non-const pointer but only reads it when writing a file.
      char* base = static_cast<char*>(const_cast<void*>(img->planes[c]));
      fb.insert(img->names[c], Imf::Slice(type, base, bytes, bytes * img->width));
    }
    Imf::OutputFile file(path, header);
    file.setFrameBuffer(fb);
    file.writePixels(int(img->height));
    return 0;
  } catch (const std::exception& e) {
    *error = one_line(e.what());
    return 1;
  }
}

extern "C" __attribute__((visibility("default"))) int tessera_exr_read(const char* path, tessera::ExrImage* img,
                                                                       std::string* error) {
  try {
    Imf::InputFile file(path);
    const Imath::Box2i dw = file.header().dataWindow();
    img->width = uint32_t(dw.max.x - dw.min.x + 1);
    img->height = uint32_t(dw.max.y - dw.min.y + 1);
    const size_t pixels = size_t(img->width) * img->height;
    Imf::FrameBuffer fb;
    for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it) {
      img->names.emplace_back(it.name());
      img->planes.emplace_back(pixels, 0.0f);
    }
    // Planes are filled after all are allocated, so their data pointers stay put.
    for (size_t c = 0; c < img->names.size(); ++c)
      fb.insert(img->names[c], Imf::Slice::Make(Imf::FLOAT, img->planes[c].data(), dw, sizeof(float),
                                                sizeof(float) * img->width));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return 0;
  } catch (const std::exception& e) {
    *error = one_line(e.what());
    return 1;
  }
}
