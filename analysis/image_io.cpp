// Image files: OpenEXR through the OpenEXR C++ API (in a module loaded on first use, exr_module.h), PNG written with zlib and read with stb, and heat maps with a legend drawn
// with a small built-in bitmap font.
#include "image_io.h"

#include <dlfcn.h>
#include <tbb/global_control.h>
#include <stb_image.h>
#include <tbb/parallel_for.h>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <climits>
#include <cstdio>
#include <cstring>
#include <cmath>
#include <exception>
#include <filesystem>
#include <set>

#include "exr_module.h"
#include "sim/common.h"
#include "sim/format.h"

namespace tessera {

namespace {

// Library messages may span lines; errors are reported on one.
std::string one_line(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  return s;
}

}  // namespace

// ---- OpenEXR ------------------------------------------------------------------------------------

namespace {

// The OpenEXR module (exr_module.h), loaded on the first EXR file: its build path, or beside the
// executable for a copied binary.
template <class Fn>
Fn exr_function(const char* name) {
  static void* lib = []() -> void* {
    void* h = dlopen(TESSERA_EXR_MODULE, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      std::error_code ec;
      const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
      if (!ec) h = dlopen((exe.parent_path() / std::filesystem::path(TESSERA_EXR_MODULE).filename()).c_str(), RTLD_NOW | RTLD_LOCAL);
    }
    if (!h) throw InternalError(std::string("cannot load Tessera's OpenEXR module " TESSERA_EXR_MODULE " (") + dlerror() + ")");
    return h;
  }();
  void* f = dlsym(lib, name);
  if (!f) throw InternalError(std::string("Tessera's OpenEXR module has no ") + name);
  return reinterpret_cast<Fn>(f);
}

}  // namespace

void write_exr(const std::string& path, const ExrImage& img, ExrPixel type) {
  const std::string what = "cannot write EXR '" + path + "': ";
  if (img.width == 0 || img.height == 0 || img.width > INT_MAX || img.height > INT_MAX)
    throw InputError(what + "image size " + std::to_string(img.width) + "x" + std::to_string(img.height));
  const bool given_halves = !img.half_planes.empty();
  if (given_halves && (type != ExrPixel::Half || !img.planes.empty()))
    throw InputError(what + "half planes are written as Half and without float planes");
  const size_t planes = given_halves ? img.half_planes.size() : img.planes.size();
  if (img.names.empty() || img.names.size() != planes)
    throw InputError(what + std::to_string(img.names.size()) + " channel names for " + std::to_string(planes) + " planes");
  const size_t pixels = size_t(img.width) * img.height;
  std::set<std::string> seen;
  for (size_t c = 0; c < img.names.size(); ++c) {
    if (img.names[c].empty() || !seen.insert(img.names[c]).second)
      throw InputError(what + "empty or repeated channel name '" + img.names[c] + "'");
    const size_t n = given_halves ? img.half_planes[c].size() : img.planes[c].size();
    if (n != pixels)
      throw InputError(what + "channel '" + img.names[c] + "' has " + std::to_string(n) + " values, expected " +
                       std::to_string(pixels));
  }
  static const ExrWriteFn write = exr_function<ExrWriteFn>("tessera_exr_write");
  // Half planes are converted with Tessera's own round-to-nearest-even, matching RGBA16F targets.
  std::vector<std::vector<uint16_t>> halves;
  std::vector<const char*> names;
  std::vector<const void*> bases;
  for (size_t c = 0; c < img.names.size(); ++c) {
    names.push_back(img.names[c].c_str());
    if (given_halves) {
      bases.push_back(img.half_planes[c].data());
    } else if (type == ExrPixel::Half) {
      std::vector<uint16_t>& h = halves.emplace_back(pixels);
      for (size_t i = 0; i < pixels; ++i) h[i] = float_to_half(img.planes[c][i]);
      bases.push_back(h.data());
    } else {
      bases.push_back(img.planes[c].data());
    }
  }
  ExrWrite w;
  w.width = img.width, w.height = img.height, w.half = type == ExrPixel::Half;
  w.channels = names.size(), w.names = names.data(), w.planes = bases.data();
  w.threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
  std::string error;
  if (write(path.c_str(), &w, &error) != 0) throw InputError(what + error);
}

// Rows a strip: eight of PIZ's 32-row line blocks, so OpenEXR's pool has blocks to share within a strip;
// about 4 MB of RGBA halves at 1920 wide, where the whole-image planes were 16.6 MB of fresh memory.
constexpr uint32_t kExrStripRows = 256;

void write_exr_strips(const std::string& path, uint32_t width, uint32_t height, const std::vector<std::string>& names,
                      ExrPixel type, const std::function<void(uint32_t y0, uint32_t y1, void* const* planes)>& fill) {
  const std::string what = "cannot write EXR '" + path + "': ";
  if (width == 0 || height == 0 || width > INT_MAX || height > INT_MAX)
    throw InputError(what + "image size " + std::to_string(width) + "x" + std::to_string(height));
  std::set<std::string> seen;
  for (const std::string& n : names)
    if (n.empty() || !seen.insert(n).second) throw InputError(what + "empty or repeated channel name '" + n + "'");
  if (names.empty()) throw InputError(what + "no channels");
  static const ExrWriteFn write = exr_function<ExrWriteFn>("tessera_exr_write");
  std::vector<const char*> cnames;
  for (const std::string& n : names) cnames.push_back(n.c_str());
  // The fill runs on this thread, inside the module's loop; an exception it throws is carried across.
  struct Context {
    const std::function<void(uint32_t, uint32_t, void* const*)>* fill;
    std::exception_ptr error;
  } ctx{&fill, nullptr};
  ExrWrite w;
  w.width = width, w.height = height, w.half = type == ExrPixel::Half;
  w.channels = cnames.size(), w.names = cnames.data();
  w.threads = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
  w.fill = [](void* c, uint32_t y0, uint32_t y1, void* const* planes) {
    auto* x = static_cast<Context*>(c);
    if (x->error) return;
    try {
      (*x->fill)(y0, y1, planes);
    } catch (...) {
      x->error = std::current_exception();
    }
  };
  w.fill_context = &ctx;
  w.strip_rows = kExrStripRows;
  std::string error;
  const int rc = write(path.c_str(), &w, &error);
  if (ctx.error) std::rethrow_exception(ctx.error);
  if (rc != 0) throw InputError(what + error);
}

ExrImage read_exr(const std::string& path) {
  static const ExrReadFn read = exr_function<ExrReadFn>("tessera_exr_read");
  ExrImage img;
  std::string error;
  if (read(path.c_str(), &img, &error) != 0) throw InputError("cannot read EXR '" + path + "': " + error);
  return img;
}

// ---- PNG ----------------------------------------------------------------------------------------

namespace {

// PNG encoding (RFC 2083 / ISO 15948) with zlib: filter "Up" on every row and deflate level 2, in stripes
// of kPngStripeRows rows compressed independently and concatenated into one zlib stream (each stripe but
// the last ends on a sync flush; the stream's Adler-32 is combined from the stripes'). stb's encoder tried
// five filters per row and used its own deflate: about 280 ms per 1080p frame on one core, against a few
// tens of ms here spread over all cores. The stripe size is fixed, so the bytes do not depend on the
// thread count; the decoded pixels are the input's exactly (PNG is lossless).
constexpr uint32_t kPngStripeRows = 64;
constexpr int kPngLevel = 2;

void put_be32(std::vector<uint8_t>& out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(uint8_t(v >> s));
}

void put_chunk(std::vector<uint8_t>& out, const char type[4], const uint8_t* data, size_t n) {
  put_be32(out, uint32_t(n));
  const size_t at = out.size();
  out.insert(out.end(), type, type + 4);
  if (n) out.insert(out.end(), data, data + n);
  put_be32(out, uint32_t(crc32(0L, out.data() + at, uInt(n + 4))));
}

}  // namespace

void write_png(const std::string& path, uint32_t width, uint32_t height, const uint8_t* rgba) {
  const std::string what = "cannot write PNG '" + path + "'";
  if (width == 0 || height == 0 || width > INT_MAX / 4 || height > INT_MAX || rgba == nullptr)
    throw InputError(what + ": image size " + std::to_string(width) + "x" + std::to_string(height));
  const size_t row = size_t(width) * 4;
  const size_t stripes = (size_t(height) + kPngStripeRows - 1) / kPngStripeRows;
  struct Stripe {
    std::vector<uint8_t> deflated;
    uLong adler = 1;
    size_t raw_bytes = 0;
    bool ok = false;
  };
  std::vector<Stripe> parts(stripes);
  tbb::parallel_for(size_t(0), stripes, [&](size_t s) {
    const size_t y0 = s * kPngStripeRows, y1 = std::min<size_t>(height, y0 + kPngStripeRows);
    std::vector<uint8_t> raw((y1 - y0) * (row + 1));
    for (size_t y = y0; y < y1; ++y) {
      uint8_t* d = raw.data() + (y - y0) * (row + 1);
      const uint8_t* cur = rgba + y * row;
      if (y == 0) {  // no row above: filter None
        d[0] = 0;
        std::memcpy(d + 1, cur, row);
      } else {  // Up: the byte minus the one above it
        d[0] = 2;
        const uint8_t* up = cur - row;
        for (size_t i = 0; i < row; ++i) d[1 + i] = uint8_t(cur[i] - up[i]);
      }
    }
    Stripe& p = parts[s];
    p.raw_bytes = raw.size();
    p.adler = adler32(1L, raw.data(), uInt(raw.size()));
    z_stream z{};
    if (deflateInit2(&z, kPngLevel, Z_DEFLATED, -15, 8, Z_DEFAULT_STRATEGY) != Z_OK) return;
    p.deflated.resize(deflateBound(&z, uLong(raw.size())) + 16);
    z.next_in = raw.data();
    z.avail_in = uInt(raw.size());
    z.next_out = p.deflated.data();
    z.avail_out = uInt(p.deflated.size());
    const bool last = s + 1 == stripes;
    const int rc = deflate(&z, last ? Z_FINISH : Z_SYNC_FLUSH);
    p.ok = last ? rc == Z_STREAM_END : (rc == Z_OK && z.avail_in == 0 && z.avail_out > 0);
    p.deflated.resize(p.deflated.size() - z.avail_out);
    deflateEnd(&z);
  });
  std::vector<uint8_t> idat = {0x78, 0x5e};  // zlib header: deflate, 32 KiB window, "fast" level, no dictionary
  uLong adler = 1;
  size_t total = 0;
  for (const Stripe& p : parts) total += p.deflated.size();
  idat.reserve(total + 6);
  for (const Stripe& p : parts) {
    if (!p.ok) throw InputError(what + ": deflate failed");
    idat.insert(idat.end(), p.deflated.begin(), p.deflated.end());
    adler = adler32_combine(adler, p.adler, z_off_t(p.raw_bytes));
  }
  put_be32(idat, uint32_t(adler));
  std::vector<uint8_t> file = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  file.reserve(idat.size() + 64);
  std::vector<uint8_t> ihdr;
  put_be32(ihdr, width);
  put_be32(ihdr, height);
  ihdr.insert(ihdr.end(), {8, 6, 0, 0, 0});  // 8 bits, RGBA, deflate, adaptive filtering, no interlace
  put_chunk(file, "IHDR", ihdr.data(), ihdr.size());
  // IDAT chunks of at most 1 GiB each (a chunk's length is a 31-bit number).
  for (size_t at = 0; at < idat.size(); at += size_t(1) << 30)
    put_chunk(file, "IDAT", idat.data() + at, std::min(idat.size() - at, size_t(1) << 30));
  put_chunk(file, "IEND", nullptr, 0);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw InputError(what + ": cannot open for writing");
  const bool wrote = std::fwrite(file.data(), 1, file.size(), f) == file.size();
  if (std::fclose(f) != 0 || !wrote) throw InputError(what + ": write failed");
}

std::vector<uint8_t> read_png(const std::string& path, uint32_t& width, uint32_t& height) {
  int w = 0, h = 0, comp = 0;
  uint8_t* pixels = stbi_load(path.c_str(), &w, &h, &comp, 4);
  if (pixels == nullptr)
    throw InputError("cannot read PNG '" + path + "': " + one_line(stbi_failure_reason()));
  std::vector<uint8_t> out(pixels, pixels + size_t(w) * h * 4);
  stbi_image_free(pixels);
  width = uint32_t(w);
  height = uint32_t(h);
  return out;
}

// ---- heat maps ----------------------------------------------------------------------------------

namespace {

constexpr uint32_t kLegendHeight = 48;

struct Rgb {
  uint8_t r, g, b;
};

// Viridis (perceptually uniform, readable in grey scale) approximated by evenly spaced control points.
constexpr std::array<Rgb, 10> kRamp = {{{68, 1, 84},
                                        {72, 40, 120},
                                        {62, 74, 137},
                                        {49, 104, 142},
                                        {38, 130, 142},
                                        {31, 158, 137},
                                        {53, 183, 121},
                                        {109, 205, 89},
                                        {180, 222, 44},
                                        {253, 231, 37}}};

Rgb ramp(float t) {
  t = std::clamp(t, 0.0f, 1.0f) * float(kRamp.size() - 1);
  const size_t i = std::min(size_t(t), kRamp.size() - 2);
  const float f = t - float(i);
  const auto mix = [f](uint8_t a, uint8_t b) { return uint8_t(std::lround(a + (float(b) - float(a)) * f)); };
  return {mix(kRamp[i].r, kRamp[i + 1].r), mix(kRamp[i].g, kRamp[i + 1].g), mix(kRamp[i].b, kRamp[i + 1].b)};
}

// 0 is black; 1..max spread over the whole ramp (a single non-zero value uses the ramp's bright end).
Rgb count_colour(uint32_t count, uint32_t max_count) {
  if (count == 0) return {0, 0, 0};
  if (max_count <= 1) return ramp(1.0f);
  return ramp(float(count - 1) / float(max_count - 1));
}

// A 5x7 font: each row is 5 bits, bit 4 the leftmost pixel.
struct Glyph {
  char c;
  uint8_t rows[7];
};
constexpr Glyph kFont[] = {
    {' ', {0, 0, 0, 0, 0, 0, 0}},
    {'0', {0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110}},
    {'1', {0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {'2', {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111}},
    {'3', {0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110}},
    {'4', {0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010}},
    {'5', {0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110}},
    {'6', {0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110}},
    {'7', {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000}},
    {'8', {0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110}},
    {'9', {0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100}},
    {'A', {0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001}},
    {'B', {0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110}},
    {'C', {0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110}},
    {'D', {0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100}},
    {'E', {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111}},
    {'F', {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000}},
    {'G', {0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111}},
    {'H', {0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001}},
    {'I', {0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110}},
    {'J', {0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100}},
    {'K', {0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001}},
    {'L', {0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111}},
    {'M', {0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001}},
    {'N', {0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001}},
    {'O', {0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110}},
    {'P', {0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000}},
    {'Q', {0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101}},
    {'R', {0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001}},
    {'S', {0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110}},
    {'T', {0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100}},
    {'U', {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110}},
    {'V', {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100}},
    {'W', {0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010}},
    {'X', {0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001}},
    {'Y', {0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100}},
    {'Z', {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111}},
    {'.', {0, 0, 0, 0, 0, 0b01100, 0b01100}},
    {',', {0, 0, 0, 0, 0b01100, 0b00100, 0b01000}},
    {':', {0, 0b01100, 0b01100, 0, 0b01100, 0b01100, 0}},
    {'-', {0, 0, 0, 0b11111, 0, 0, 0}},
    {'_', {0, 0, 0, 0, 0, 0, 0b11111}},
    {'+', {0, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0}},
    {'=', {0, 0, 0b11111, 0, 0b11111, 0, 0}},
    {'/', {0b00001, 0b00010, 0b00010, 0b00100, 0b01000, 0b01000, 0b10000}},
    {'(', {0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010}},
    {')', {0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000}},
    {'%', {0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011}},
    {'#', {0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010}},
    {'\'', {0b00100, 0b00100, 0b01000, 0, 0, 0, 0}},
    {'?', {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0, 0b00100}},
};
constexpr int kGlyphAdvance = 6;  // 5 columns plus one of spacing

const Glyph& glyph(char c) {
  if (c >= 'a' && c <= 'z') c = char(c - 'a' + 'A');  // one case only
  for (const Glyph& g : kFont)
    if (g.c == c) return g;
  return kFont[std::size(kFont) - 1];  // '?'
}

// RGBA8 canvas with clipped drawing, so long titles and narrow images are safe.
struct Canvas {
  uint32_t width, height;
  std::vector<uint8_t> rgba;
  Canvas(uint32_t w, uint32_t h) : width(w), height(h), rgba(size_t(w) * h * 4, 255) {}
  void put(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || uint32_t(x) >= width || uint32_t(y) >= height) return;
    uint8_t* p = &rgba[(size_t(y) * width + uint32_t(x)) * 4];
    p[0] = c.r, p[1] = c.g, p[2] = c.b, p[3] = 255;
  }
  void fill(int x0, int y0, int x1, int y1, Rgb c) {  // inclusive bounds
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) put(x, y, c);
  }
  void text(int x, int y, const std::string& s, Rgb c) {
    for (char ch : s) {
      const Glyph& g = glyph(ch);
      for (int row = 0; row < 7; ++row)
        for (int col = 0; col < 5; ++col)
          if (g.rows[row] & (0x10 >> col)) put(x + col, y + row, c);
      x += kGlyphAdvance;
    }
  }
};

int text_width(const std::string& s) { return s.empty() ? 0 : int(s.size()) * kGlyphAdvance - 1; }

}  // namespace

void write_heatmap_png(const std::string& path, uint32_t width, uint32_t height, const uint32_t* counts,
                       const std::string& title) {
  if (width == 0 || height == 0 || counts == nullptr)
    throw InputError("cannot write heat map '" + path + "': image size " + std::to_string(width) + "x" +
                     std::to_string(height));
  const size_t pixels = size_t(width) * height;
  const uint32_t max_count = *std::max_element(counts, counts + pixels);

  Canvas img(width, height + kLegendHeight);
  // Neighbouring pixels mostly hold the same count (a tile's, for the tilers' map): its colour is
  // computed once per run of equal counts, not per pixel (the ramp's float mixing was most of the map).
  uint32_t last = 0;
  Rgb colour = count_colour(0, max_count);
  for (uint32_t y = 0; y < height; ++y)
    for (uint32_t x = 0; x < width; ++x) {
      const uint32_t c = counts[size_t(y) * width + x];
      if (c != last) last = c, colour = count_colour(c, max_count);
      img.put(int(x), int(y), colour);
    }

  // Legend: dark background, colour bar, ticks and labels at 0, max/2, max, then the title.
  const Rgb background{32, 32, 32}, ink{235, 235, 235};
  const int top = int(height);
  const int w = int(width);
  img.fill(0, top, w - 1, top + int(kLegendHeight) - 1, background);
  const int bar_x0 = w >= 16 ? 4 : 0, bar_x1 = w >= 16 ? w - 5 : w - 1;
  const int bar_y0 = top + 6, bar_y1 = top + 19;
  const int bar_span = std::max(1, bar_x1 - bar_x0);
  for (int x = bar_x0; x <= bar_x1; ++x) {
    // The bar shows the colour the image uses for the count at this position.
    const uint32_t c = uint32_t(std::lround(double(x - bar_x0) / bar_span * max_count));
    img.fill(x, bar_y0, x, bar_y1, count_colour(c, max_count));
  }
  const int bar_mid = (bar_x0 + bar_x1) / 2;
  for (int x : {bar_x0, bar_mid, bar_x1}) img.fill(x, bar_y1 + 1, x, bar_y1 + 3, ink);
  const std::string lo = "0";
  const std::string mid = std::to_string(max_count / 2) + (max_count % 2 ? ".5" : "");
  const std::string hi = std::to_string(max_count);
  const int label_y = top + 24;
  img.text(bar_x0, label_y, lo, ink);
  img.text(bar_mid - text_width(mid) / 2, label_y, mid, ink);
  img.text(bar_x1 - text_width(hi) + 1, label_y, hi, ink);
  img.text(bar_x0, top + 36, title, ink);

  write_png(path, img.width, img.height, img.rgba.data());
}

}  // namespace tessera
