#include "texture_exr.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <string>
#include <type_traits>

#include "sim/common.h"
#include "sim/format.h"

namespace tessera {

namespace {

struct View {
  Format format;
  uint32_t width, height;
  const uint8_t* data;  // rows tightly packed
};

const char* const kColourNames[4] = {"R", "G", "B", "A"};

bool is_nan_half(uint16_t h) { return (h & 0x7C00u) == 0x7C00u && (h & 0x03FFu) != 0; }

std::vector<std::string> channel_names(Format f) {
  const FormatInfo& fi = format_info(f);
  std::vector<std::string> names;
  if (fi.has_depth || fi.has_stencil) {
    if (fi.has_depth) names.push_back("Z");
    if (fi.has_stencil) names.push_back("S");
    return names;
  }
  for (int c = 0; c < std::max<int>(1, fi.channels); ++c) names.push_back(kColourNames[c]);
  return names;
}

// Rows [y0, y1) of `v` into planes[c] (row y0 first, v.width values a row), one plane per channel_names
// entry: IEEE half bits when `half`, floats otherwise, as the file holds them (a float decoded, then
// float_to_half for half). Rows in parallel.
void convert_rows(const View& v, bool half, uint32_t y0, uint32_t y1, void* const* planes) {
  const FormatInfo& fi = format_info(v.format);
  const size_t bytes = fi.bytes;
  auto out_f = [&](size_t c) { return static_cast<float*>(planes[c]); };
  auto out_h = [&](size_t c) { return static_cast<uint16_t*>(planes[c]); };
  if (fi.has_depth || fi.has_stencil) {
    tbb::parallel_for(y0, y1, [&](uint32_t y) {
      const size_t in = size_t(y) * v.width, out = size_t(y - y0) * v.width;
      for (uint32_t x = 0; x < v.width; ++x) {
        const uint8_t* p = v.data + (in + x) * bytes;
        size_t k = 0;
        float f[2];
        if (fi.has_depth) f[k++] = decode_depth(v.format, p);
        if (fi.has_stencil) f[k++] = float(decode_stencil(v.format, p));
        for (size_t c = 0; c < k; ++c) {
          if (half) out_h(c)[out + x] = float_to_half(f[c]);
          else out_f(c)[out + x] = f[c];
        }
      }
    });
    return;
  }
  const int channels = std::max<int>(1, fi.channels);
  const bool halves = v.format == Format::R16F || v.format == Format::RG16F || v.format == Format::RGBA16F;
  const bool bytes8 = v.format == Format::R8 || v.format == Format::RG8 || v.format == Format::RGBA8 ||
                      v.format == Format::RGBA8_SRGB;
  if (!half || (!halves && !bytes8)) {
    // Every texel decoded.
    tbb::parallel_for(y0, y1, [&](uint32_t y) {
      const size_t in = size_t(y) * v.width, out = size_t(y - y0) * v.width;
      for (uint32_t x = 0; x < v.width; ++x) {
        const glm::vec4 t = format_fast::decode(v.format, v.data + (in + x) * bytes);
        for (int c = 0; c < channels; ++c) {
          if (half) out_h(size_t(c))[out + x] = float_to_half(t[c]);
          else out_f(size_t(c))[out + x] = t[c];
        }
      }
    });
    return;
  }
  // 8-bit formats: channel c is a function of byte c alone (UNORM, or sRGB with linear alpha), so a
  // table of float_to_half(decode) per channel and byte value gives the same bits as the decode.
  std::array<std::array<uint16_t, 256>, 4> table{};
  if (bytes8)
    for (uint32_t b = 0; b < 256; ++b) {
      uint8_t texel[16];  // as wide as any format's texel
      std::memset(texel, int(b), sizeof texel);
      const glm::vec4 t = format_fast::decode(v.format, texel);
      for (int c = 0; c < channels; ++c) table[size_t(c)][b] = float_to_half(t[c]);
    }
  tbb::parallel_for(y0, y1, [&](uint32_t y) {
    const size_t row = size_t(y) * v.width;
    for (int c = 0; c < channels; ++c) {
      uint16_t* out = out_h(size_t(c)) + size_t(y - y0) * v.width;
      if (bytes8) {
        const uint8_t* in = v.data + row * bytes + size_t(c);
        const uint16_t* tc = table[size_t(c)].data();
        for (uint32_t x = 0; x < v.width; ++x) out[x] = tc[in[x * bytes]];
        continue;
      }
      // Half formats: the stored bits are float_to_half(half_to_float(bits)) except for NaNs, whose
      // payload the round trip may change: those take the decode.
      for (uint32_t x = 0; x < v.width; ++x) {
        uint16_t h;
        std::memcpy(&h, v.data + (row + x) * bytes + 2 * size_t(c), 2);
        out[x] = is_nan_half(h) ? float_to_half(format_fast::decode(v.format, v.data + (row + x) * bytes)[c]) : h;
      }
    }
  });
}

ExrImage view_to_exr(const View& v, bool half) {
  ExrImage img;
  img.width = v.width;
  img.height = v.height;
  img.names = channel_names(v.format);
  const size_t n = size_t(v.width) * v.height;
  // Depth and stencil stay float planes in the image (write_exr makes the halves when asked).
  const FormatInfo& fi = format_info(v.format);
  if (fi.has_depth || fi.has_stencil) half = false;
  std::vector<void*> planes;
  if (half) {
    img.half_planes.assign(img.names.size(), std::vector<uint16_t>(n));
    for (auto& p : img.half_planes) planes.push_back(p.data());
  } else {
    img.planes.assign(img.names.size(), std::vector<float>(n));
    for (auto& p : img.planes) planes.push_back(p.data());
  }
  convert_rows(v, half, 0, v.height, planes.data());
  return img;
}

}  // namespace

TexelCopy copy_texels(const Texture& t, uint32_t level, uint32_t layer) {
  TexelCopy c;
  c.format = t.format();
  c.width = t.width(level);
  c.height = t.height(level);
  if (is_depth_stencil(t.format())) level = 0, layer = 0;
  const size_t bytes = t.texel_bytes(), row = size_t(c.width) * bytes;
  c.bytes.resize(row * c.height);
  const uint32_t samples = t.samples();
  tbb::parallel_for(uint32_t(0), c.height, [&](uint32_t y) {
    uint8_t* dst = c.bytes.data() + size_t(y) * row;
    const uint8_t* src = t.data(t.offset(level, layer, 0, y, 0));
    if (samples == 1) {
      std::memcpy(dst, src, row);
      return;
    }
    for (uint32_t x = 0; x < c.width; ++x) std::memcpy(dst + x * bytes, src + size_t(x) * samples * bytes, bytes);
  });
  return c;
}

bool same_texels(const TexelCopy& c, const Texture& t, uint32_t level, uint32_t layer) {
  if (c.format != t.format() || c.width != t.width(level) || c.height != t.height(level)) return false;
  if (is_depth_stencil(t.format())) level = 0, layer = 0;
  const size_t bytes = t.texel_bytes(), row = size_t(c.width) * bytes;
  const uint32_t samples = t.samples();
  for (uint32_t y = 0; y < c.height; ++y) {
    const uint8_t* a = c.bytes.data() + size_t(y) * row;
    const uint8_t* b = t.data(t.offset(level, layer, 0, y, 0));
    if (samples == 1) {
      if (std::memcmp(a, b, row) != 0) return false;
      continue;
    }
    for (uint32_t x = 0; x < c.width; ++x)
      if (std::memcmp(a + x * bytes, b + size_t(x) * samples * bytes, bytes) != 0) return false;
  }
  return true;
}

ExrImage texels_to_exr(const TexelCopy& c, bool half) {
  TESSERA_CHECK(c.bytes.size() == size_t(c.width) * c.height * format_info(c.format).bytes, "texel copy of its size");
  return view_to_exr({c.format, c.width, c.height, c.bytes.data()}, half);
}

void write_texels_exr(const std::string& path, const TexelCopy& c, ExrPixel type) {
  TESSERA_CHECK(c.bytes.size() == size_t(c.width) * c.height * format_info(c.format).bytes, "texel copy of its size");
  const View v{c.format, c.width, c.height, c.bytes.data()};
  write_exr_strips(path, c.width, c.height, channel_names(c.format), type,
                   [&](uint32_t y0, uint32_t y1, void* const* planes) { convert_rows(v, type == ExrPixel::Half, y0, y1, planes); });
}

void write_texture_exr(const std::string& path, const Texture& t, ExrPixel type, uint32_t level, uint32_t layer) {
  if (t.samples() != 1 || is_depth_stencil(t.format())) return write_texels_exr(path, copy_texels(t, level, layer), type);
  const View v{t.format(), t.width(level), t.height(level), t.data(t.offset(level, layer, 0, 0, 0))};
  write_exr_strips(path, v.width, v.height, channel_names(v.format), type,
                   [&](uint32_t y0, uint32_t y1, void* const* planes) { convert_rows(v, type == ExrPixel::Half, y0, y1, planes); });
}

ExrImage texture_to_exr(const Texture& t, uint32_t level, uint32_t layer, bool half) {
  if (t.samples() != 1 || is_depth_stencil(t.format())) return texels_to_exr(copy_texels(t, level, layer), half);
  return view_to_exr({t.format(), t.width(level), t.height(level), t.data(t.offset(level, layer, 0, 0, 0))}, half);
}

ExrImage texture_to_exr_per_texel(const Texture& t, uint32_t level, uint32_t layer, bool half) {
  ExrImage img;
  img.width = t.width(level);
  img.height = t.height(level);
  const size_t n = size_t(img.width) * img.height;
  const FormatInfo& fi = format_info(t.format());
  if (fi.has_depth || fi.has_stencil) {
    if (fi.has_depth) img.names.push_back("Z");
    if (fi.has_stencil) img.names.push_back("S");
    img.planes.assign(img.names.size(), std::vector<float>(n));
    for (uint32_t y = 0; y < img.height; ++y)
      for (uint32_t x = 0; x < img.width; ++x) {
        const uint8_t* p = t.data(t.offset(0, 0, x, y, 0));
        size_t k = 0;
        if (fi.has_depth) img.planes[k++][size_t(y) * img.width + x] = decode_depth(t.format(), p);
        if (fi.has_stencil) img.planes[k][size_t(y) * img.width + x] = float(decode_stencil(t.format(), p));
      }
    return img;
  }
  const int channels = std::max<int>(1, fi.channels);
  for (int c = 0; c < channels; ++c) img.names.push_back(kColourNames[c]);
  auto capture = [&](auto& planes, auto convert) {
    planes.assign(size_t(channels), typename std::decay_t<decltype(planes)>::value_type(n));
    for (uint32_t y = 0; y < img.height; ++y)
      for (uint32_t x = 0; x < img.width; ++x) {
        const glm::vec4 v = t.load(level, layer, x, y, 0);
        for (int c = 0; c < channels; ++c) planes[size_t(c)][size_t(y) * img.width + x] = convert(v[c]);
      }
  };
  if (half) capture(img.half_planes, [](float f) { return float_to_half(f); });
  else capture(img.planes, [](float f) { return f; });
  return img;
}

}  // namespace tessera
