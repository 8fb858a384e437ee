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
#include <vector>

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
    for (size_t c = 0; c < img->channels; ++c) header.channels().insert(img->names[c], Imf::Channel(type));
    Imf::OutputFile file(path, header);
    if (img->fill) {
      // Strip by strip: each strip's buffers are a frame buffer over rows [y0, y1) only. OpenEXR gathers
      // the rows into the same line blocks whatever the calls, so the file is the one-call file.
      const uint32_t strip = std::max<uint32_t>(1, img->strip_rows);
      std::vector<std::vector<char>> buffers(img->channels, std::vector<char>(size_t(strip) * img->width * bytes));
      std::vector<void*> planes;
      for (auto& b : buffers) planes.push_back(b.data());
      for (uint32_t y0 = 0; y0 < img->height; y0 += strip) {
        const uint32_t y1 = std::min(img->height, y0 + strip);
        img->fill(img->fill_context, y0, y1, planes.data());
        const Imath::Box2i rows(Imath::V2i(0, int(y0)), Imath::V2i(int(img->width) - 1, int(y1) - 1));
        Imf::FrameBuffer fb;
        for (size_t c = 0; c < img->channels; ++c)
          fb.insert(img->names[c], Imf::Slice::Make(type, planes[c], rows, bytes, bytes * img->width));
        file.setFrameBuffer(fb);
        file.writePixels(int(y1 - y0));
      }
      return 0;
    }
    Imf::FrameBuffer fb;
    for (size_t c = 0; c < img->channels; ++c) {
      // OpenEXR's Slice takes a non-const pointer but only reads it when writing a file.
      char* base = static_cast<char*>(const_cast<void*>(img->planes[c]));
      fb.insert(img->names[c], Imf::Slice(type, base, bytes, bytes * img->width));
    }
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
