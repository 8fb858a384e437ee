// Image error metrics (analysis/metrics.h): every expected value is a closed form or worked by hand in a
// comment, never taken from the code under test.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include "analysis/metrics.h"
#include "sim/common.h"

using namespace tessera;

namespace {

constexpr double kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;  // L = 1

struct Img {
  uint32_t w = 0, h = 0;
  std::vector<float> v;
  Img(uint32_t width, uint32_t height, float fill = 0) : w(width), h(height), v(size_t(width) * height, fill) {}
  float& at(uint32_t x, uint32_t y) { return v[size_t(y) * w + x]; }
  MetricImage view() const { return {w, h, v.data()}; }
};

// Values k/1024 in [0, 0.5): sums with 0.25 are exact in float.
Img random_image(uint32_t w, uint32_t h, uint32_t seed) {
  Img im(w, h);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> k(0, 511);
  for (float& f : im.v) f = float(k(rng)) / 1024.0f;
  return im;
}

// The 1D Gaussian of the SSIM window, unnormalised: g(k) = exp(-k^2 / (2 * 1.5^2)).
double g(int k) { return std::exp(-double(k * k) / 4.5); }

// SSIM from local statistics, Wang et al. 2004 eq. 13.
double ssim_formula(double mx, double my, double vx, double vy, double cxy) {
  return ((2 * mx * my + kC1) * (2 * cxy + kC2)) / ((mx * mx + my * my + kC1) * (vx + vy + kC2));
}

}  // namespace

TEST(Metrics, IdenticalImages) {
  const Img a = random_image(37, 23, 1);
  const ImageErrors e = compare_images(a.view(), a.view());
  EXPECT_EQ(e.mse, 0.0);
  EXPECT_EQ(e.mean_abs, 0.0);
  EXPECT_EQ(e.mean_signed, 0.0);
  EXPECT_TRUE(std::isinf(e.psnr_db) && e.psnr_db > 0);
  EXPECT_EQ(e.ssim, 1.0);  // exact: the numerator and denominator are the same sums (no FMA contraction)
  EXPECT_EQ(e.pixels, 37u * 23u);
  EXPECT_EQ(e.nonfinite, 0u);
  EXPECT_TRUE(std::isinf(psnr_db(a.view(), a.view())));
  EXPECT_EQ(ssim(a.view(), a.view()), 1.0);
  for (float s : ssim_map(a.view(), a.view())) ASSERT_EQ(s, 1.0f);
}

TEST(Metrics, ConstantOffset) {
  // test = ref + c exactly (c = 0.25, ref in k/1024 < 0.5): d = c at every pixel.
  const Img ref = random_image(29, 17, 2);
  Img test = ref;
  for (float& f : test.v) f += 0.25f;
  const double c = 0.25;
  EXPECT_DOUBLE_EQ(mse(test.view(), ref.view()), c * c);                        // 0.0625
  EXPECT_DOUBLE_EQ(psnr_db(test.view(), ref.view()), 10 * std::log10(1 / (c * c)));  // 12.0412 dB
  EXPECT_NEAR(psnr_db(test.view(), ref.view()), 12.041199826559248, 1e-12);
  EXPECT_DOUBLE_EQ(mean_abs_error(test.view(), ref.view()), c);
  EXPECT_DOUBLE_EQ(mean_signed_error(test.view(), ref.view()), c);
  EXPECT_DOUBLE_EQ(mean_signed_error(ref.view(), test.view()), -c);
  EXPECT_DOUBLE_EQ(mean_abs_error(ref.view(), test.view()), c);
  const ImageErrors e = compare_images(ref.view(), test.view());
  EXPECT_DOUBLE_EQ(e.mse, c * c);
  EXPECT_DOUBLE_EQ(e.mean_signed, -c);
  EXPECT_EQ(e.pixels, 29u * 17u);
}

TEST(Metrics, HandComputedMasked3x3) {
  // ref              test              d = test - ref     mask
  // 0    0.5  1      0.25 0.5  0.5     0.25  0    -0.5    1 0 1
  // 0.25 0.5  0.75   0.25 1    0.75    0     0.5   0      0 1 0
  // 1    0    0.5    0.75 0.5  0.5    -0.25  0.5   0      1 1 0
  // Masked d: 0.25, -0.5, 0.5, -0.25, 0.5 (N = 5)
  //   sum d   = 0.5                          -> mean_signed = 0.1
  //   sum |d| = 2.0                          -> mean_abs    = 0.4
  //   sum d^2 = 0.0625+0.25+0.25+0.0625+0.25 = 0.875 -> MSE = 0.175
  //   PSNR = 10 log10(1 / 0.175) = 7.569619513 dB
  Img ref(3, 3), test(3, 3);
  ref.v = {0, 0.5f, 1, 0.25f, 0.5f, 0.75f, 1, 0, 0.5f};
  test.v = {0.25f, 0.5f, 0.5f, 0.25f, 1, 0.75f, 0.75f, 0.5f, 0.5f};
  const std::vector<uint8_t> mask = {1, 0, 1, 0, 1, 0, 1, 1, 0};
  const ImageErrors e = compare_images(test.view(), ref.view(), mask);
  EXPECT_EQ(e.pixels, 5u);
  EXPECT_DOUBLE_EQ(e.mean_signed, 0.1);
  EXPECT_DOUBLE_EQ(e.mean_abs, 0.4);
  EXPECT_DOUBLE_EQ(e.mse, 0.175);
  EXPECT_NEAR(e.psnr_db, 7.569619513137056, 1e-12);
  EXPECT_DOUBLE_EQ(mse(test.view(), ref.view(), mask), 0.175);
  EXPECT_DOUBLE_EQ(mean_abs_error(test.view(), ref.view(), mask), 0.4);
  EXPECT_DOUBLE_EQ(mean_signed_error(test.view(), ref.view(), mask), 0.1);
  // Unmasked, the same 9 pixels: sum d = 0.5, sum |d| = 2.0, sum d^2 = 0.875 (the others are 0).
  EXPECT_DOUBLE_EQ(mse(test.view(), ref.view()), 0.875 / 9);
  EXPECT_DOUBLE_EQ(mean_abs_error(test.view(), ref.view()), 2.0 / 9);
}

TEST(Metrics, PsnrWithOtherPeak) {
  // 8-bit-like values, offset 5: MSE = 25, PSNR = 10 log10(255^2 / 25) = 20 log10(51) = 34.1514 dB.
  Img ref(16, 8), test(16, 8);
  for (size_t i = 0; i < ref.v.size(); ++i) {
    ref.v[i] = float(i % 200);
    test.v[i] = ref.v[i] + 5;
  }
  EXPECT_DOUBLE_EQ(mse(test.view(), ref.view(), {}, 255.0), 25.0);
  EXPECT_NEAR(psnr_db(test.view(), ref.view(), {}, 255.0), 34.15140352195873, 1e-12);
  EXPECT_NEAR(compare_images(test.view(), ref.view(), {}, 255.0).psnr_db, 20 * std::log10(51.0), 1e-12);
  // HDR peak 4, offset 0.25: 10 log10(16 / 0.0625) = 10 log10(256) = 24.0824 dB.
  Img a(5, 5, 1.0f), b(5, 5, 1.25f);
  EXPECT_NEAR(psnr_db(b.view(), a.view(), {}, 4.0), 10 * std::log10(256.0), 1e-12);
}

TEST(Metrics, SsimOfConstantImages) {
  // Every window is constant: variances and covariance 0, so contrast-structure = C2 / C2 = 1 and
  // SSIM = (2ab + C1) / (a^2 + b^2 + C1) = (0.25 + 1e-4) / (0.3125 + 1e-4) = 0.80006398 for a=0.5, b=0.25.
  // 20x15 covers interior and truncated border windows alike.
  const Img a(20, 15, 0.5f), b(20, 15, 0.25f);
  const double expected = (2 * 0.5 * 0.25 + kC1) / (0.5 * 0.5 + 0.25 * 0.25 + kC1);
  EXPECT_NEAR(expected, 0.8000639795265515, 1e-15);
  EXPECT_NEAR(ssim(a.view(), b.view()), expected, 1e-12);
  EXPECT_NEAR(ssim(b.view(), a.view()), expected, 1e-12);  // symmetric
  for (float s : ssim_map(a.view(), b.view())) ASSERT_NEAR(s, expected, 1e-7);
  // Dynamic range 2: C1 = (0.02)^2 = 4e-4.
  EXPECT_NEAR(ssim(a.view(), b.view(), {}, 2.0), (0.25 + 4e-4) / (0.3125 + 4e-4), 1e-12);
  // Images smaller than the window, down to one pixel: the same closed form.
  for (const auto& [w, h] : {std::pair{1u, 1u}, std::pair{1u, 13u}, std::pair{13u, 2u}, std::pair{7u, 7u}}) {
    const Img sa(w, h, 0.5f), sb(w, h, 0.25f);
    EXPECT_NEAR(ssim(sa.view(), sb.view()), expected, 1e-12) << w << "x" << h;
  }
}

TEST(Metrics, SsimOnePixelDiffersInteriorWindow) {
  // 11x11, x = 0.5 except x(5,5) = 1.0; y = 0.5 except y(5,5) = 0.0 (the structure negated).
  // Pixel (5,5) sees the whole window. Its own weight is w0 = g(0)^2 / S^2 with S = sum_{k=-5..5} g(k)
  // = 3.759233, w0 = 0.0707622. With d = 0.5:
  //   mu_x = 0.5 + w0 d = 0.535381, mu_y = 0.5 - w0 d = 0.464619
  //   var_x = var_y = w0 (1 - w0) d^2 = 0.0164387 (two values, weights w0 and 1 - w0), cov = -var_x
  //   SSIM = (2 mu_x mu_y + C1)(C2 - 2 var) / ((mu_x^2 + mu_y^2 + C1)(2 var + C2)) = -0.937278
  Img x(11, 11, 0.5f), y(11, 11, 0.5f);
  x.at(5, 5) = 1.0f;
  y.at(5, 5) = 0.0f;
  double s = 0;
  for (int k = -5; k <= 5; ++k) s += g(k);
  const double w0 = 1 / (s * s), d = 0.5, var = w0 * (1 - w0) * d * d;
  const double expected = ssim_formula(0.5 + w0 * d, 0.5 - w0 * d, var, var, -var);
  EXPECT_NEAR(expected, -0.9372782460324632, 1e-12);
  const std::vector<float> map = ssim_map(x.view(), y.view());
  EXPECT_NEAR(map[5 * 11 + 5], expected, 1e-6);  // the map is float
  std::vector<uint8_t> only_centre(121, 0);
  only_centre[5 * 11 + 5] = 1;
  EXPECT_NEAR(ssim(x.view(), y.view(), only_centre), expected, 1e-12);
}

TEST(Metrics, SsimOnePixelDiffersTruncatedCornerWindow) {
  // Border choice: at the corner (0,0) the window keeps rows and columns 0..5, renormalised, so the corner's
  // weight is w0 = 1 / S'^2 with S' = sum_{k=0..5} g(k) = 2.379616, w0 = 0.176598.
  // x = 0.25 except x(0,0) = 0.75 (d = 0.5); y = 0.5 + s (x - 0.25) with s = 0.5: a scaled copy.
  //   mu_x = 0.25 + w0 d, mu_y = 0.5 + s w0 d, var_x = w0 (1 - w0) d^2, var_y = s^2 var_x, cov = s var_x
  //   SSIM = 0.7209315
  Img x(16, 13, 0.25f), y(16, 13, 0.5f);
  x.at(0, 0) = 0.75f;
  y.at(0, 0) = 0.75f;
  double s_trunc = 0;
  for (int k = 0; k <= 5; ++k) s_trunc += g(k);
  const double w0 = 1 / (s_trunc * s_trunc), d = 0.5, scale = 0.5, var = w0 * (1 - w0) * d * d;
  const double expected = ssim_formula(0.25 + w0 * d, 0.5 + scale * w0 * d, var, scale * scale * var, scale * var);
  EXPECT_NEAR(expected, 0.7209315096769866, 1e-12);
  std::vector<uint8_t> only_corner(16 * 13, 0);
  only_corner[0] = 1;
  EXPECT_NEAR(ssim(x.view(), y.view(), only_corner), expected, 1e-12);
  // Far from the odd pixel (more than 5 px away) every window is constant: the luminance closed form.
  const std::vector<float> map = ssim_map(x.view(), y.view());
  const double flat = (2 * 0.25 * 0.5 + kC1) / (0.25 * 0.25 + 0.5 * 0.5 + kC1);
  EXPECT_NEAR(map[12 * 16 + 15], flat, 1e-7);
  EXPECT_NEAR(map[0 * 16 + 6], flat, 1e-7);
}

TEST(Metrics, SsimMatchesTheDefinitionEvaluatedIn2D) {
  // The definition evaluated directly: for each pixel, the 2D window truncated to the image with weights
  // g(dx) g(dy) renormalised to sum 1, two-pass weighted mean, variances and covariance. Independent of the
  // separable, one-pass (E[x^2] - mu^2) implementation; 23x19 so most windows touch a border.
  const uint32_t w = 23, h = 19;
  std::mt19937 rng(6);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Img x(w, h), y(w, h);
  for (size_t i = 0; i < x.v.size(); ++i) {
    x.v[i] = u(rng);
    y.v[i] = 0.6f * x.v[i] + 0.4f * u(rng);
  }
  const std::vector<float> map = ssim_map(x.view(), y.view());
  double sum = 0;
  for (int py = 0; py < int(h); ++py)
    for (int px = 0; px < int(w); ++px) {
      double wsum = 0, mx = 0, my = 0;
      for (int qy = std::max(0, py - 5); qy <= std::min(int(h) - 1, py + 5); ++qy)
        for (int qx = std::max(0, px - 5); qx <= std::min(int(w) - 1, px + 5); ++qx) {
          const double wt = g(qx - px) * g(qy - py);
          wsum += wt;
          mx += wt * x.at(qx, qy);
          my += wt * y.at(qx, qy);
        }
      mx /= wsum;
      my /= wsum;
      double vx = 0, vy = 0, cxy = 0;
      for (int qy = std::max(0, py - 5); qy <= std::min(int(h) - 1, py + 5); ++qy)
        for (int qx = std::max(0, px - 5); qx <= std::min(int(w) - 1, px + 5); ++qx) {
          const double wt = g(qx - px) * g(qy - py) / wsum, dx = x.at(qx, qy) - mx, dy = y.at(qx, qy) - my;
          vx += wt * dx * dx;
          vy += wt * dy * dy;
          cxy += wt * dx * dy;
        }
      const double expected = ssim_formula(mx, my, vx, vy, cxy);
      ASSERT_NEAR(map[size_t(py) * w + px], expected, 1e-6) << px << "," << py;
      sum += expected;
    }
  EXPECT_NEAR(ssim(x.view(), y.view()), sum / (w * h), 1e-10);
}

TEST(Metrics, MaskExcludesPixels) {
  const uint32_t w = 40, h = 30;
  const Img ref = random_image(w, h, 3);
  Img test = random_image(w, h, 4);
  // Masked: a 10x8 block at (15,11). SSIM also reads the window around each masked pixel (5 px), so the
  // SSIM check below only changes pixels more than 5 px from the block.
  std::vector<uint8_t> mask(size_t(w) * h, 0);
  for (uint32_t y = 11; y < 19; ++y)
    for (uint32_t x = 15; x < 25; ++x) mask[size_t(y) * w + x] = 1;
  const ImageErrors before = compare_images(test.view(), ref.view(), mask);
  EXPECT_EQ(before.pixels, 80u);

  // Errors: any unmasked pixel, even NaN, changes nothing.
  Img test2 = test, ref2 = ref;
  for (size_t i = 0; i < mask.size(); ++i)
    if (!mask[i]) {
      test2.v[i] = (i % 7 == 0) ? std::numeric_limits<float>::quiet_NaN() : 3.0f;
      ref2.v[i] = -1.0f;
    }
  EXPECT_EQ(mse(test2.view(), ref2.view(), mask), before.mse);
  EXPECT_EQ(mean_abs_error(test2.view(), ref2.view(), mask), before.mean_abs);
  EXPECT_EQ(mean_signed_error(test2.view(), ref2.view(), mask), before.mean_signed);
  EXPECT_EQ(psnr_db(test2.view(), ref2.view(), mask), before.psnr_db);
  EXPECT_EQ(compare_images(test2.view(), ref2.view(), mask).nonfinite, 0u);

  // SSIM: pixels outside the block grown by 5 px change nothing, bit for bit.
  Img test3 = test, ref3 = ref;
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x)
      if (x < 10 || x >= 30 || y < 6 || y >= 24) {
        test3.at(x, y) = std::numeric_limits<float>::infinity();
        ref3.at(x, y) = 0.9f;
      }
  const ImageErrors after = compare_images(test3.view(), ref3.view(), mask);
  EXPECT_EQ(after.ssim, before.ssim);
  EXPECT_EQ(after.mse, before.mse);

  // Any nonzero byte selects; the masked mean is the mean of the map over the mask.
  std::vector<uint8_t> mask255 = mask;
  for (uint8_t& m : mask255) m = m ? 255 : 0;
  EXPECT_EQ(ssim(test.view(), ref.view(), mask255), before.ssim);
  const std::vector<float> map = ssim_map(test.view(), ref.view());
  double sum = 0;
  for (size_t i = 0; i < map.size(); ++i)
    if (mask[i]) sum += map[i];
  EXPECT_NEAR(before.ssim, sum / 80, 1e-6);
}

TEST(Metrics, NonFiniteChargedAsPeak) {
  // 4x4, ref = test = 0.5 except test has one NaN and one +inf: those two pixels have d = peak.
  //   peak 1: MSE = 2 * 1 / 16 = 0.125, MAE = signed = 2 / 16 = 0.125
  //   peak 2: MSE = 2 * 4 / 16 = 0.5,   MAE = signed = 4 / 16 = 0.25
  Img ref(4, 4, 0.5f), test(4, 4, 0.5f);
  test.at(1, 1) = std::numeric_limits<float>::quiet_NaN();
  ref.at(3, 2) = std::numeric_limits<float>::infinity();
  ImageErrors e = compare_images(test.view(), ref.view());
  EXPECT_EQ(e.nonfinite, 2u);
  EXPECT_DOUBLE_EQ(e.mse, 0.125);
  EXPECT_DOUBLE_EQ(e.mean_abs, 0.125);
  EXPECT_DOUBLE_EQ(e.mean_signed, 0.125);
  EXPECT_NEAR(e.psnr_db, 10 * std::log10(8.0), 1e-12);
  EXPECT_TRUE(std::isfinite(e.ssim));
  EXPECT_LT(e.ssim, 1.0);
  e = compare_images(test.view(), ref.view(), {}, 2.0);
  EXPECT_DOUBLE_EQ(e.mse, 0.5);
  EXPECT_DOUBLE_EQ(e.mean_abs, 0.25);
  // SSIM sees the documented substitute pair (r, r + L): test NaN over ref 0.5 -> test 1.5;
  // ref inf under test 0.5 -> ref 0.5 - 1 = -0.5.
  Img test_sub = test, ref_sub = ref;
  test_sub.at(1, 1) = 1.5f;
  ref_sub.at(3, 2) = -0.5f;
  EXPECT_EQ(ssim(test.view(), ref.view()), ssim(test_sub.view(), ref_sub.view()));
  // Both non-finite: the pair becomes (0, L).
  Img t2(4, 4, 0.5f), r2(4, 4, 0.5f);
  t2.at(0, 0) = std::numeric_limits<float>::quiet_NaN();
  r2.at(0, 0) = -std::numeric_limits<float>::infinity();
  Img t2s = t2, r2s = r2;
  t2s.at(0, 0) = 1.0f;
  r2s.at(0, 0) = 0.0f;
  EXPECT_EQ(ssim(t2.view(), r2.view()), ssim(t2s.view(), r2s.view()));
  EXPECT_DOUBLE_EQ(mse(t2.view(), r2.view()), 1.0 / 16);
}

TEST(Metrics, BadInputThrows) {
  const Img a(8, 6, 0.5f), b(6, 8, 0.5f);
  EXPECT_THROW(mse(a.view(), b.view()), InputError);            // size mismatch
  EXPECT_THROW(ssim(a.view(), b.view()), InputError);
  EXPECT_THROW(ssim_map(a.view(), b.view()), InputError);
  EXPECT_THROW(compare_images(a.view(), b.view()), InputError);
  const MetricImage empty{0, 6, a.v.data()}, null_data{8, 6, nullptr};
  EXPECT_THROW(mse(empty, empty), InputError);                  // empty image
  EXPECT_THROW(ssim(null_data, a.view()), InputError);
  EXPECT_THROW(psnr_db(a.view(), null_data), InputError);
  const std::vector<uint8_t> short_mask(47, 1), no_pixels(48, 0);
  EXPECT_THROW(mean_abs_error(a.view(), a.view(), short_mask), InputError);  // mask of the wrong size
  EXPECT_THROW(ssim(a.view(), a.view(), short_mask), InputError);
  EXPECT_THROW(mean_signed_error(a.view(), a.view(), no_pixels), InputError);  // mask selects nothing
  EXPECT_THROW(ssim(a.view(), a.view(), no_pixels), InputError);
  EXPECT_THROW(compare_images(a.view(), a.view(), no_pixels), InputError);
  EXPECT_THROW(psnr_db(a.view(), a.view(), {}, 0.0), InputError);           // peak not finite and > 0
  EXPECT_THROW(compare_images(a.view(), a.view(), {}, -1.0), InputError);
  EXPECT_THROW(ssim(a.view(), a.view(), {}, std::nan("")), InputError);
  try {
    ssim(a.view(), a.view(), no_pixels);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("mask selects no pixels"), std::string::npos) << e.what();
  }
}

TEST(Metrics, DeterministicAcrossThreadCounts) {
  const uint32_t w = 257, h = 131;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Img ref(w, h), test(w, h);
  std::vector<uint8_t> mask(size_t(w) * h);
  for (size_t i = 0; i < ref.v.size(); ++i) {
    ref.v[i] = u(rng);
    test.v[i] = ref.v[i] + 0.2f * (u(rng) - 0.5f);
    mask[i] = u(rng) < 0.7f;
  }
  auto run = [&](int threads, ImageErrors& e, std::vector<float>& map) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    e = compare_images(test.view(), ref.view(), mask);
    map = ssim_map(test.view(), ref.view());
  };
  ImageErrors e1, e2;
  std::vector<float> m1, m2;
  run(1, e1, m1);
  run(2, e2, m2);
  EXPECT_EQ(std::memcmp(&e1.psnr_db, &e2.psnr_db, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&e1.ssim, &e2.ssim, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&e1.mean_abs, &e2.mean_abs, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&e1.mean_signed, &e2.mean_signed, sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(&e1.mse, &e2.mse, sizeof(double)), 0);
  EXPECT_EQ(e1.pixels, e2.pixels);
  ASSERT_EQ(m1.size(), m2.size());
  EXPECT_EQ(std::memcmp(m1.data(), m2.data(), m1.size() * sizeof(float)), 0);
  EXPECT_GT(e1.ssim, 0.0);
  EXPECT_LT(e1.ssim, 1.0);
}
