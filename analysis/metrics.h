// Image error metrics against a ground-truth reference: MSE, PSNR, mean absolute and signed error, SSIM.
// One API for every screen-space effect (AO, reflections, GI, ...) to report how far it is from its
// ray-traced reference.
//
// Images are single-channel float, row-major, width*height samples, row 0 first. A mask has one byte per
// pixel; a nonzero byte selects the pixel. An empty mask selects every pixel.
//
// Conventions, shared by every function here:
//  - Errors are test - ref: a positive mean_signed means the test image is too bright.
//  - Non-finite samples (NaN, +-inf) in test or ref are charged an error of exactly `peak` (|d| = peak,
//    d = +peak) and counted in ImageErrors::nonfinite (masked pixels only). For SSIM the pair is replaced,
//    before filtering, by (r, r + L) (rounded to float) where r is ref if finite, else test - L if test is
//    finite, else 0, so every figure stays finite and a broken pixel always counts as wrong.
//  - PSNR is +infinity when MSE == 0 (identical images over the mask).
//  - SSIM follows Wang et al. 2004: 11x11 Gaussian window, sigma 1.5, K1 = 0.01, K2 = 0.03,
//    C1 = (K1 L)^2, C2 = (K2 L)^2, L the dynamic range; local statistics are Gaussian-weighted means,
//    variances and covariance (weights summing to 1, no N/(N-1) correction).
//  - SSIM border choice: one SSIM value per pixel (the map has the image's size). Near the border the
//    window is truncated to the pixels inside the image and its weights renormalised to sum to 1 (the
//    Gaussian is separable, so this is exact per axis). No padding values are invented. Tools that pad
//    (MATLAB's ssim replicates, scikit-image reflects) agree in the interior and differ within 5 px of
//    the border.
//  - The mask selects which pixels' SSIM values are averaged; each pixel's local statistics use every
//    in-image pixel of its window, masked or not, as is standard.
//  - Results are bit-identical for any TBB thread count: work is cut into fixed row blocks, each summed
//    in double in a fixed order, and the blocks are summed in row order. They are also the same with and
//    without FMA hardware (metrics.cpp is built without FMA contraction).
// Bad input throws InputError: size mismatch, an empty image (zero width or height, or null data), a mask
// of the wrong size, a mask selecting no pixels, a peak or dynamic range that is not finite and positive.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

namespace tessera {

// A view of one single-channel float image; the caller owns the pixels.
struct MetricImage {
  uint32_t width = 0, height = 0;
  const float* data = nullptr;  // width*height samples, row-major
};

// Every figure at once, over the masked pixels.
struct ImageErrors {
  double psnr_db = 0;      // 10 log10(peak^2 / MSE); +infinity when MSE == 0
  double ssim = 0;         // mean SSIM over masked pixels, L = peak
  double mean_abs = 0;     // mean |test - ref|
  double mean_signed = 0;  // mean (test - ref)
  double mse = 0;          // mean (test - ref)^2
  uint64_t pixels = 0;     // masked pixels counted
  uint64_t nonfinite = 0;  // of those, pixels with a non-finite test or ref sample (each charged |d| = peak)
};

// `peak` in mse/mean_*: the error charged to a non-finite sample (see above).
double mse(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask = {}, double peak = 1.0);
double psnr_db(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask = {},
               double peak = 1.0);
double mean_abs_error(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask = {},
                      double peak = 1.0);
double mean_signed_error(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask = {},
                         double peak = 1.0);

// Mean SSIM over the masked pixels.
double ssim(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask = {},
            double dynamic_range = 1.0);
// Per-pixel SSIM, width*height values (float: a picture, not a sum).
std::vector<float> ssim_map(const MetricImage& test, const MetricImage& ref, double dynamic_range = 1.0);

// All figures in one call; SSIM uses L = peak.
ImageErrors compare_images(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask = {},
                           double peak = 1.0);

}  // namespace tessera
