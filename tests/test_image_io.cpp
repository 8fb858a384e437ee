// Image files and atomic output folders: EXR and PNG round trips, error reporting, heat maps, OutputDir.
#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "analysis/image_io.h"
#include "analysis/output_dir.h"
#include "analysis/texture_exr.h"
#include "sim/common.h"
#include "sim/format.h"
#include "tests/test_support.h"

using namespace tessera;
namespace fs = std::filesystem;

namespace {

// A fresh, empty folder for one test.
std::string fresh_dir(const std::string& name) {
  const std::string d = test::tmp_dir("image_io/" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::vector<std::string> regular_files(const std::string& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out.push_back(fs::relative(e.path(), dir).string());
  std::sort(out.begin(), out.end());
  return out;
}

ExrImage sample_image() {
  ExrImage img;
  img.width = 5;
  img.height = 3;
  img.names = {"R", "G", "B", "A", "rasterized"};
  for (size_t c = 0; c < img.names.size(); ++c) {
    std::vector<float> p(15);
    for (size_t i = 0; i < p.size(); ++i) p[i] = float(c) * 100.0f + float(i) * 0.3f - 2.0f;
    img.planes.push_back(p);
  }
  img.planes[0][7] = 1e20f;     // beyond half: Inf when written as half
  img.planes[1][3] = 1.0e-6f;   // half subnormal
  return img;
}

const std::vector<float>& plane(const ExrImage& img, const std::string& name) {
  for (size_t c = 0; c < img.names.size(); ++c)
    if (img.names[c] == name) return img.planes[c];
  throw std::runtime_error("no channel " + name);
}

template <class F>
std::string error_of(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ImageIo, ExrFloatRoundTrip) {
  const std::string path = fresh_dir("exr_float") + "/img.exr";
  const ExrImage img = sample_image();
  write_exr(path, img, ExrPixel::Float);
  const ExrImage back = read_exr(path);
  EXPECT_EQ(back.width, 5u);
  EXPECT_EQ(back.height, 3u);
  ASSERT_EQ(back.names.size(), img.names.size());
  for (size_t c = 0; c < img.names.size(); ++c) EXPECT_EQ(plane(back, img.names[c]), img.planes[c]);  // exact
}

TEST(ImageIo, ExrHalfRoundTrip) {
  const std::string path = fresh_dir("exr_half") + "/img.exr";
  const ExrImage img = sample_image();
  write_exr(path, img, ExrPixel::Half);
  const ExrImage back = read_exr(path);
  for (size_t c = 0; c < img.names.size(); ++c) {
    const std::vector<float>& got = plane(back, img.names[c]);
    ASSERT_EQ(got.size(), img.planes[c].size());
    for (size_t i = 0; i < got.size(); ++i)
      EXPECT_EQ(got[i], half_to_float(float_to_half(img.planes[c][i]))) << img.names[c] << " " << i;
  }
  EXPECT_TRUE(std::isinf(plane(back, "R")[7]));
}

// Half planes given as bits write the same file as float planes converted by write_exr; they are only
// for Half files without float planes.
TEST(ImageIo, ExrHalfPlanesWriteTheSameFile) {
  const std::string dir = fresh_dir("exr_half_planes");
  ExrImage f;
  f.width = 5;
  f.height = 3;
  f.names = {"R", "G"};
  f.planes.assign(2, std::vector<float>(15));
  for (size_t i = 0; i < 15; ++i) f.planes[0][i] = float(i) * 0.37f - 2.0f, f.planes[1][i] = 1e5f * float(i);
  ExrImage h = f;
  h.planes.clear();
  for (const auto& p : f.planes) {
    std::vector<uint16_t>& b = h.half_planes.emplace_back();
    for (float v : p) b.push_back(float_to_half(v));
  }
  write_exr(dir + "/f.exr", f, ExrPixel::Half);
  write_exr(dir + "/h.exr", h, ExrPixel::Half);
  auto slurp = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_FALSE(slurp(dir + "/f.exr").empty());
  EXPECT_EQ(slurp(dir + "/f.exr"), slurp(dir + "/h.exr"));
  EXPECT_NE(error_of([&] { write_exr(dir + "/x.exr", h, ExrPixel::Float); }).find("half planes"), std::string::npos);
  h.half_planes[1].pop_back();
  EXPECT_NE(error_of([&] { write_exr(dir + "/y.exr", h, ExrPixel::Half); }).find("'G'"), std::string::npos);
}

TEST(ImageIo, ExrErrorsNameThePath) {
  const std::string bad = fresh_dir("exr_err") + "/missing/folder/img.exr";
  EXPECT_NE(error_of([&] { write_exr(bad, sample_image(), ExrPixel::Half); }).find(bad), std::string::npos);
  EXPECT_NE(error_of([&] { read_exr(bad); }).find(bad), std::string::npos);
  ExrImage wrong = sample_image();
  wrong.planes[2].pop_back();
  const std::string path = fresh_dir("exr_err2") + "/img.exr";
  EXPECT_NE(error_of([&] { write_exr(path, wrong, ExrPixel::Float); }).find(path), std::string::npos);
  // A file that is not an EXR.
  std::ofstream(path) << "not an exr";
  const std::string msg = error_of([&] { read_exr(path); });
  EXPECT_NE(msg.find(path), std::string::npos);
  EXPECT_EQ(msg.find('\n'), std::string::npos);  // one line
}

TEST(ImageIo, PngRoundTrip) {
  const std::string path = fresh_dir("png") + "/img.png";
  std::vector<uint8_t> rgba(7 * 3 * 4);
  for (size_t i = 0; i < rgba.size(); ++i) rgba[i] = uint8_t(i * 37 + 11);
  write_png(path, 7, 3, rgba.data());
  uint32_t w = 0, h = 0;
  EXPECT_EQ(read_png(path, w, h), rgba);
  EXPECT_EQ(w, 7u);
  EXPECT_EQ(h, 3u);
  const std::string bad = path + ".d/none/x.png";
  EXPECT_NE(error_of([&] { write_png(bad, 7, 3, rgba.data()); }).find(bad), std::string::npos);
  EXPECT_NE(error_of([&] { read_png(bad, w, h); }).find(bad), std::string::npos);
}

// write_png deflates 64-row stripes in parallel and joins them into one zlib stream: an image of several
// stripes (the last one partial) decodes to its exact bytes, and the file is the same on 1 and 2 threads.
TEST(ImageIo, PngStripesDecodeExactlyOnAnyThreadCount) {
  const std::string dir = fresh_dir("png_stripes");
  const uint32_t w = 93, h = 200;  // 3 full stripes and one of 8 rows
  std::vector<uint8_t> rgba(size_t(w) * h * 4);
  uint32_t x = 12345;
  for (size_t i = 0; i < rgba.size(); ++i) {
    x = x * 1664525u + 1013904223u;
    // Smooth rows with noise, so the Up filter and deflate both have something to do.
    rgba[i] = uint8_t((i / 4 % w) + (x >> 29));
  }
  std::string bytes[2];
  for (int threads : {1, 2}) {
    const std::string path = dir + "/t" + std::to_string(threads) + ".png";
    tbb::task_arena arena(threads);
    arena.execute([&] { write_png(path, w, h, rgba.data()); });
    uint32_t rw = 0, rh = 0;
    EXPECT_EQ(read_png(path, rw, rh), rgba) << threads << " thread(s)";
    EXPECT_EQ(rw, w);
    EXPECT_EQ(rh, h);
    std::ifstream f(path, std::ios::binary);
    bytes[threads - 1].assign(std::istreambuf_iterator<char>(f), {});
  }
  EXPECT_EQ(bytes[0], bytes[1]);
  ASSERT_GT(bytes[0].size(), 33u);
  EXPECT_EQ(bytes[0].substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(bytes[0].substr(12, 4), "IHDR");
  EXPECT_EQ(bytes[0].substr(bytes[0].size() - 8, 4), "IEND");
  // One row: a single stripe with no row above.
  const std::string one = dir + "/one.png";
  write_png(one, w, 1, rgba.data());
  uint32_t rw = 0, rh = 0;
  EXPECT_EQ(read_png(one, rw, rh), std::vector<uint8_t>(rgba.begin(), rgba.begin() + w * 4));
}

TEST(ImageIo, HeatmapSizeColoursAndLegend) {
  const std::string path = fresh_dir("heat") + "/overdraw.png";
  const uint32_t w = 64, h = 20;
  std::vector<uint32_t> counts(w * h);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) counts[y * w + x] = x / 4;  // 0 .. 15
  write_heatmap_png(path, w, h, counts.data(), "Overdraw (fragments/pixel)");
  uint32_t iw = 0, ih = 0;
  const std::vector<uint8_t> img = read_png(path, iw, ih);
  EXPECT_EQ(iw, w);
  EXPECT_EQ(ih, h + 48);  // image plus legend strip
  auto px = [&](uint32_t x, uint32_t y) { return &img[(size_t(y) * iw + x) * 4]; };
  EXPECT_EQ(px(0, 0)[0] + px(0, 0)[1] + px(0, 0)[2], 0);  // count 0 is black
  EXPECT_EQ(px(w - 1, 0)[3], 255);
  // The brightest count is the ramp's bright end; a mid count differs from both.
  const uint8_t* hi = px(w - 1, 5);
  EXPECT_GT(int(hi[0]) + hi[1] + hi[2], 400);
  const uint8_t* mid = px(w / 2, 5);
  EXPECT_NE(std::vector<uint8_t>(mid, mid + 3), std::vector<uint8_t>(hi, hi + 3));
  // The legend holds text: some bright pixels on the dark background below the bar.
  int bright = 0;
  for (uint32_t y = h + 22; y < h + 48; ++y)
    for (uint32_t x = 0; x < w; ++x) bright += px(x, y)[0] > 200;
  EXPECT_GT(bright, 20);

  // All zero and a 1x1 image still work.
  std::vector<uint32_t> zeros(4, 0);
  write_heatmap_png(path, 2, 2, zeros.data(), "empty");
  read_png(path, iw, ih);
  EXPECT_EQ(ih, 2u + 48);
  const uint32_t one = 3;
  write_heatmap_png(path, 1, 1, &one, "x");
  read_png(path, iw, ih);
  EXPECT_EQ(iw, 1u);
}

TEST(OutputDir, CommitMovesFilesIntoPlace) {
  const std::string parent = fresh_dir("out_commit"), root = parent + "/run";
  const std::string staging = parent + "/.run.tmp-" + std::to_string(::getpid());
  {
    OutputDir out(root);
    EXPECT_FALSE(fs::exists(root)) << "nothing at the final name before commit";
    EXPECT_EQ(out.path(), staging);
    out.write_text("summary.json", "{}\n");
    const std::string png = out.file("images/frame.png");
    EXPECT_EQ(png, staging + "/images/frame.png");
    EXPECT_EQ(out.file("images/frame.png"), png);
    const uint8_t rgba[4] = {1, 2, 3, 4};
    write_png(png, 1, 1, rgba);
    out.commit();
    EXPECT_EQ(out.path(), root);
  }
  EXPECT_FALSE(fs::exists(staging));
  EXPECT_EQ(regular_files(root), (std::vector<std::string>{"images/frame.png", "summary.json"}));
  std::ifstream in(root + "/summary.json");
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), "{}\n");
}

// A second run replaces the folder as a whole: no file of the first (e.g. frames/0005.png of a longer
// run) stays beside the second's; a failed run leaves the first run's folder as it was.
TEST(OutputDir, ReplacesThePreviousRunWholeAndKeepsItOnFailure) {
  const std::string root = fresh_dir("out_replace") + "/run";
  {
    OutputDir out(root);
    out.write_text("stats.json", "first");
    out.write_text("frames/0005.png", "old frame");
    out.commit();
  }
  {
    OutputDir failed(root);
    failed.write_text("stats.json", "half-written");
  }  // no commit: a run that threw
  EXPECT_EQ(regular_files(root), (std::vector<std::string>{"frames/0005.png", "stats.json"}));
  {
    std::ifstream in(root + "/stats.json");
    std::string t((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(t, "first");
  }
  {
    OutputDir out(root);
    out.write_text("stats.json", "second");
    out.commit();
  }
  EXPECT_EQ(regular_files(root), (std::vector<std::string>{"stats.json"}));
  for (const auto& e : fs::directory_iterator(fs::path(root).parent_path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << "staging left: " << e.path();
}

// A folder holding something that is not a Tessera output is never replaced.
TEST(OutputDir, RefusesToReplaceAForeignFolder) {
  const std::string root = fresh_dir("out_foreign");
  std::ofstream(root + "/thesis.tex") << "precious";
  const std::string e = error_of([&] { OutputDir out(root); });
  EXPECT_NE(e.find(root), std::string::npos) << e;
  EXPECT_NE(e.find("not replaced"), std::string::npos) << e;
  EXPECT_TRUE(fs::exists(root + "/thesis.tex"));
}

TEST(OutputDir, AbandonedRunLeavesNoFiles) {
  const std::string root = fresh_dir("out_abandon");
  {
    OutputDir out(root);
    out.write_text("a.txt", "partial");
    out.write_text("deep/er/b.txt", "partial");
    write_png(out.file("c.png"), 1, 1, std::vector<uint8_t>(4, 9).data());
  }  // destroyed without commit, as when a run throws
  EXPECT_TRUE(regular_files(root).empty());
}

TEST(OutputDir, Errors) {
  const std::string root = fresh_dir("out_err");
  std::ofstream(root + "/plain_file") << "x";
  const std::string blocked = root + "/plain_file/sub";
  EXPECT_NE(error_of([&] { OutputDir out(blocked); }).find(blocked), std::string::npos);
  OutputDir out(root + "/ok");
  EXPECT_THROW(out.file("../escape.txt"), InputError);
  EXPECT_THROW(out.file("/abs.txt"), InputError);
  EXPECT_THROW(out.file(""), InputError);
}

// ---- Texture levels as EXR channels (analysis/texture_exr.h) -----------------------------------------

namespace {

// Both channel sets, bit for bit (float planes compared as bits, so NaNs count too).
void expect_same_bits(const ExrImage& a, const ExrImage& b, const std::string& what) {
  ASSERT_EQ(a.width, b.width) << what;
  ASSERT_EQ(a.height, b.height) << what;
  ASSERT_EQ(a.names, b.names) << what;
  ASSERT_EQ(a.planes.size(), b.planes.size()) << what;
  ASSERT_EQ(a.half_planes.size(), b.half_planes.size()) << what;
  for (size_t c = 0; c < a.half_planes.size(); ++c) EXPECT_EQ(a.half_planes[c], b.half_planes[c]) << what << " channel " << c;
  for (size_t c = 0; c < a.planes.size(); ++c) {
    ASSERT_EQ(a.planes[c].size(), b.planes[c].size()) << what;
    EXPECT_EQ(std::memcmp(a.planes[c].data(), b.planes[c].data(), a.planes[c].size() * sizeof(float)), 0) << what << " channel " << c;
  }
}

}  // namespace

// The table and stored-bits paths against the per-texel decode, on random bits (NaN halves, every byte
// value) of every format, at a level and layer other than 0 and with 4 samples.
TEST(TextureExr, SameChannelsAsThePerTexelDecodeForEveryFormat) {
  uint32_t seed = 12345;
  auto next = [&] { return seed = seed * 1664525u + 1013904223u; };
  for (int f = 0; f < int(Format::Count); ++f) {
    const Format format = Format(f);
    for (uint32_t samples : {1u, 4u}) {
      TextureDesc d;
      d.name = "t";
      d.format = format;
      d.width = 37, d.height = 19, d.layers = 2, d.samples = samples;
      d.mip_levels = samples == 1 ? 2 : 1;
      Texture t(d);
      for (size_t i = 0; i < t.size_bytes(); ++i) *t.data(i) = uint8_t(next() >> 24);
      for (uint32_t level = 0; level < t.levels(); ++level)
        for (uint32_t layer = 0; layer < 2; ++layer)
          for (bool half : {false, true}) {
            const std::string what = std::string(format_info(format).name) + " samples " + std::to_string(samples) +
                                     " level " + std::to_string(level) + " layer " + std::to_string(layer) + (half ? " half" : " float");
            const ExrImage ref = texture_to_exr_per_texel(t, level, layer, half);
            if (!half) {
              // same_texels: true for its own copy, false once one texel of the view (sample 0) changes.
              const TexelCopy c = copy_texels(t, level, layer);
              EXPECT_TRUE(same_texels(c, t, level, layer)) << what;
              const bool depth = is_depth_stencil(format);
              uint8_t* p = t.data(t.offset(depth ? 0 : level, depth ? 0 : layer, t.width(level) - 1, t.height(level) - 1, 0));
              *p ^= 1;
              EXPECT_FALSE(same_texels(c, t, level, layer)) << what;
              *p ^= 1;
            }
            expect_same_bits(texels_to_exr(copy_texels(t, level, layer), half), ref, what + " (copy)");
            expect_same_bits(texture_to_exr(t, level, layer, half), ref, what + " (in place)");
          }
    }
  }
}

// Closed form: RGBA8 bytes 255, 0 and 51 are 1.0, 0.0 and 0.2 (half 0x3C00, 0x0000, 0x3266); RGBA16F keeps
// its stored bits; D32F keeps its float.
TEST(TextureExr, KnownTexels) {
  TextureDesc d;
  d.width = 2, d.height = 1;
  d.format = Format::RGBA8;
  Texture a(d);
  const uint8_t rgba8[8] = {255, 0, 51, 255, 0, 0, 0, 0};
  a.upload(0, 0, rgba8, sizeof rgba8);
  const ExrImage ia = texels_to_exr(copy_texels(a), true);
  ASSERT_EQ(ia.half_planes.size(), 4u);
  EXPECT_EQ(ia.half_planes[0], (std::vector<uint16_t>{0x3C00, 0x0000}));
  EXPECT_EQ(ia.half_planes[1], (std::vector<uint16_t>{0x0000, 0x0000}));
  EXPECT_EQ(ia.half_planes[2], (std::vector<uint16_t>{0x3266, 0x0000}));
  EXPECT_EQ(ia.half_planes[3], (std::vector<uint16_t>{0x3C00, 0x0000}));
  d.format = Format::RGBA16F;
  Texture h(d);
  const uint16_t rgba16[8] = {0x3555, 0xC000, 0x7C00, 0x0001, 0, 0x8000, 0x3C00, 0x7BFF};
  h.upload(0, 0, rgba16, sizeof rgba16);
  const ExrImage ih = texture_to_exr(h, 0, 0, true);
  ASSERT_EQ(ih.half_planes.size(), 4u);
  for (int c = 0; c < 4; ++c) EXPECT_EQ(ih.half_planes[size_t(c)], (std::vector<uint16_t>{rgba16[c], rgba16[4 + c]})) << c;
  d.format = Format::D32F;
  Texture z(d);
  const float depth[2] = {0.25f, 1.0f};
  z.upload(0, 0, depth, sizeof depth);
  const ExrImage iz = texels_to_exr(copy_texels(z), false);
  ASSERT_EQ(iz.names, std::vector<std::string>{"Z"});
  EXPECT_EQ(iz.planes[0], (std::vector<float>{0.25f, 1.0f}));
}

// write_texels_exr and write_texture_exr (strips of 256 rows into the encoder) write the very file of
// write_exr over the whole-image planes: 600x530 is two full strips and one of 18 rows, and 530 rows are
// 16 full PIZ blocks of 32 and one of 18, so strips and blocks end at different rows. Random bits (NaN
// halves included) in RGBA8, RGBA16F, D32F and D24S8. Closed form on top: the RGBA8 texel (0, 529) of
// bytes 255, 0, 51, 255 reads back as 1, 0, 0.2 (half 0x3266 = 0.199951171875) and 1.
TEST(TextureExr, StripWritesAreTheWholeImageFile) {
  const std::string dir = fresh_dir("strips");
  auto slurp = [](const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  };
  uint32_t seed = 777;
  auto next = [&] { return seed = seed * 1664525u + 1013904223u; };
  for (Format format : {Format::RGBA8, Format::RGBA16F, Format::D32F, Format::D24S8}) {
    TextureDesc d;
    d.name = "t";
    d.format = format;
    d.width = 600, d.height = 530;
    Texture t(d);
    for (size_t i = 0; i < t.size_bytes(); ++i) *t.data(i) = uint8_t(next() >> 24);
    if (format == Format::D32F)  // random floats would be NaNs and huge values: depths in [0, 1)
      for (size_t i = 0; i < t.size_bytes() / 4; ++i) {
        const float z = float(next() >> 8) / float(1u << 24);
        std::memcpy(t.data(4 * i), &z, 4);
      }
    if (format == Format::RGBA8) {
      const uint8_t texel[4] = {255, 0, 51, 255};
      std::memcpy(t.data(t.offset(0, 0, 0, 529, 0)), texel, 4);
    }
    for (ExrPixel type : {ExrPixel::Half, ExrPixel::Float}) {
      const std::string what = std::string(format_info(format).name) + (type == ExrPixel::Half ? " half" : " float");
      const bool half = type == ExrPixel::Half;
      write_exr(dir + "/whole.exr", texels_to_exr(copy_texels(t), half), type);
      write_texels_exr(dir + "/copy.exr", copy_texels(t), type);
      write_texture_exr(dir + "/place.exr", t, type);
      const std::string whole = slurp(dir + "/whole.exr");
      ASSERT_FALSE(whole.empty()) << what;
      EXPECT_EQ(slurp(dir + "/copy.exr"), whole) << what;
      EXPECT_EQ(slurp(dir + "/place.exr"), whole) << what;
      if (format == Format::RGBA8) {
        const ExrImage back = read_exr(dir + "/copy.exr");
        const size_t i = size_t(529) * 600;
        // The file lists its channels by name (A, B, G, R).
        ASSERT_EQ(back.names, (std::vector<std::string>{"A", "B", "G", "R"}));
        EXPECT_EQ(back.planes[3][i], 1.0f);
        EXPECT_EQ(back.planes[2][i], 0.0f);
        EXPECT_EQ(back.planes[1][i], half ? 0.199951171875f : 0.2f) << what;
        EXPECT_EQ(back.planes[0][i], 1.0f);
      }
    }
  }
}

// A fill that throws reaches the caller as that exception, and the channel names are checked first.
TEST(TextureExr, StripWriteErrors) {
  const std::string dir = fresh_dir("strip_errors");
  EXPECT_THROW(write_exr_strips(dir + "/a.exr", 4, 4, {"R", "R"}, ExrPixel::Float, [](uint32_t, uint32_t, void* const*) {}),
               InputError);
  EXPECT_THROW(write_exr_strips(dir + "/b.exr", 4, 4, {"R"}, ExrPixel::Float,
                                [](uint32_t, uint32_t, void* const*) { throw InputError("fill failed"); }),
               InputError);
}
