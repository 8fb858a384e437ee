// Image files: OpenEXR (linear HDR, half or float channels) and 8-bit PNG, plus heat maps with legends.
// Row 0 is the top row everywhere.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace tessera {

enum class ExrPixel : uint8_t { Half, Float };

// Planar float channels of one image; `names` and `planes` pair up, each plane width*height floats.
struct ExrImage {
  uint32_t width = 0, height = 0;
  std::vector<std::string> names;           // e.g. "R","G","B","A" or "rasterized"
  std::vector<std::vector<float>> planes;
  // Instead of `planes`: the channels as IEEE half bits, written as Half without a float copy (the run's
  // captured targets: half the memory of float planes).
  std::vector<std::vector<uint16_t>> half_planes;
};

// Writes with PIZ compression (lossless wavelet; chosen for encode speed). Throws InputError naming the path on failure.
void write_exr(const std::string& path, const ExrImage& img, ExrPixel type);
// The same file as write_exr of an image with these channels, whose rows are made strip by strip:
// fill(y0, y1, planes) writes rows [y0, y1) of channel c into planes[c] (row y0 first, width values a
// row; uint16_t half bits for Half, float for Float). Only a strip of each channel is held at a time.
void write_exr_strips(const std::string& path, uint32_t width, uint32_t height, const std::vector<std::string>& names,
                      ExrPixel type, const std::function<void(uint32_t y0, uint32_t y1, void* const* planes)>& fill);
// Reads every channel as float (for tests and tools). Throws InputError on failure.
ExrImage read_exr(const std::string& path);

// rgba: width*height*4 bytes. Throws InputError naming the path on failure.
void write_png(const std::string& path, uint32_t width, uint32_t height, const uint8_t* rgba);
// Returns RGBA8 (for tests). Throws InputError on failure.
std::vector<uint8_t> read_png(const std::string& path, uint32_t& width, uint32_t& height);

// Heat map of per-pixel counts (e.g. fragments shaded per pixel) with a legend strip below the image
// that shows the colour scale and its count labels (0 .. max), drawn with a built-in bitmap font.
// 0 is black; 1..max runs through a perceptual ramp. The image is width x (height + legend) pixels.
void write_heatmap_png(const std::string& path, uint32_t width, uint32_t height, const uint32_t* counts,
                       const std::string& title);

}  // namespace tessera
