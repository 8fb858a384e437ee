// Image error metrics. Built with -ffp-contract=off (analysis/CMakeLists.txt): the figures are then the same
// with and without FMA hardware, and SSIM of identical images is exactly 1 (2*m*m == m*m + m*m).
#include "analysis/metrics.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <string>

#include "sim/common.h"

namespace tessera {
namespace {

constexpr int kRadius = 5;  // 11x11 window
constexpr int kTaps = 2 * kRadius + 1;
constexpr double kSigma = 1.5;
constexpr double kK1 = 0.01, kK2 = 0.03;
// Fixed row blocks: the unit of parallel work and of partial sums, so sums never depend on scheduling.
constexpr uint32_t kErrorRowsPerBlock = 16;
constexpr uint32_t kSsimRowsPerBlock = 16;

uint32_t block_count(uint32_t height, uint32_t rows_per_block) {
  return (height + rows_per_block - 1) / rows_per_block;
}

std::string size_text(const MetricImage& im) { return std::to_string(im.width) + "x" + std::to_string(im.height); }

void check_scale(double v, const char* what) {
  if (!std::isfinite(v) || v <= 0)
    throw InputError(std::string("metrics: ") + what + " must be finite and > 0, got " + std::to_string(v));
}

void check_images(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask) {
  if (test.width == 0 || test.height == 0 || !test.data)
    throw InputError("metrics: test image is empty (" + size_text(test) + ")");
  if (ref.width == 0 || ref.height == 0 || !ref.data)
    throw InputError("metrics: reference image is empty (" + size_text(ref) + ")");
  if (test.width != ref.width || test.height != ref.height)
    throw InputError("metrics: image sizes differ: test " + size_text(test) + ", reference " + size_text(ref));
  const uint64_t n = uint64_t(test.width) * test.height;
  if (!mask.empty() && mask.size() != n)
    throw InputError("metrics: mask has " + std::to_string(mask.size()) + " entries, image " + size_text(test) +
                     " has " + std::to_string(n) + " pixels");
}

[[noreturn]] void throw_empty_mask() { throw InputError("metrics: the mask selects no pixels"); }

// ---- MSE, mean absolute and signed error ----

struct ErrorSums {
  double sum_d = 0, sum_abs = 0, sum_sq = 0;
  uint64_t pixels = 0, nonfinite = 0;
};

ErrorSums error_sums(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask, double peak) {
  check_images(test, ref, mask);
  check_scale(peak, "peak");
  const uint32_t w = test.width, h = test.height;
  std::vector<ErrorSums> blocks(block_count(h, kErrorRowsPerBlock));
  tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks.size()), [&](const tbb::blocked_range<size_t>& br) {
    for (size_t b = br.begin(); b != br.end(); ++b) {
      ErrorSums s;
      const uint32_t y1 = std::min<uint32_t>(h, uint32_t(b + 1) * kErrorRowsPerBlock);
      for (uint32_t y = uint32_t(b) * kErrorRowsPerBlock; y < y1; ++y) {
        const size_t row = size_t(y) * w;
        for (uint32_t x = 0; x < w; ++x) {
          if (!mask.empty() && !mask[row + x]) continue;
          const float t = test.data[row + x], r = ref.data[row + x];
          double d;
          if (std::isfinite(t) && std::isfinite(r)) {
            d = double(t) - double(r);
          } else {
            d = peak;
            ++s.nonfinite;
          }
          s.sum_d += d;
          s.sum_abs += std::abs(d);
          s.sum_sq += d * d;
          ++s.pixels;
        }
      }
      blocks[b] = s;
    }
  });
  ErrorSums total;
  for (const ErrorSums& s : blocks) {  // row order: the same sum for any thread count
    total.sum_d += s.sum_d;
    total.sum_abs += s.sum_abs;
    total.sum_sq += s.sum_sq;
    total.pixels += s.pixels;
    total.nonfinite += s.nonfinite;
  }
  if (total.pixels == 0) throw_empty_mask();
  return total;
}

double psnr_from_mse(double mse_value, double peak) {
  if (mse_value == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(peak * peak / mse_value);
}

// ---- SSIM ----

// The 11-tap Gaussian, normalised over all taps; truncated windows renormalise over their taps.
struct Gaussian {
  double w[kTaps];
  Gaussian() {
    double sum = 0;
    for (int k = 0; k < kTaps; ++k)
      sum += w[k] = std::exp(-double((k - kRadius) * (k - kRadius)) / (2 * kSigma * kSigma));
    for (double& v : w) v /= sum;
  }
};
const Gaussian& gaussian() {
  static const Gaussian g;
  return g;
}

// The five filtered planes: x, y, x^2, y^2, xy (x test, y ref).
constexpr int kPlanes = 5;

// Gaussian blur of one row of one plane, window truncated at the row's ends.
void filter_row(const double* in, double* out, uint32_t w) {
  const double* g = gaussian().w;
  const uint32_t ilo = std::min<uint32_t>(kRadius, w);
  const uint32_t ihi = w > 2 * kRadius ? w - kRadius : ilo;  // interior columns [ilo, ihi) see all 11 taps
  // Interior: all 11 taps in registers, vectorised across columns (GCC unrolls the constant tap loop).
  for (uint32_t c = ilo; c < ihi; ++c) {
    const double* src = in + c - kRadius;
    double s = 0;
    for (int k = 0; k < kTaps; ++k) s += g[k] * src[k];
    out[c] = s;
  }
  auto border = [&](uint32_t c) {
    const int lo = std::max(0, int(c) - kRadius), hi = std::min(int(w) - 1, int(c) + kRadius);
    double s = 0, wsum = 0;
    for (int j = lo; j <= hi; ++j) {
      const double gk = g[j - int(c) + kRadius];
      s += gk * in[j];
      wsum += gk;
    }
    out[c] = s / wsum;
  };
  for (uint32_t c = 0; c < ilo; ++c) border(c);
  for (uint32_t c = ihi; c < w; ++c) border(c);
}

// Non-finite floats have every exponent bit set; integer tests vectorise where float compares may not.
inline bool all_finite(const float* v, uint32_t n) {
  uint32_t bad = 0;
  for (uint32_t i = 0; i < n; ++i)
    bad |= uint32_t((std::bit_cast<uint32_t>(v[i]) & 0x7f800000u) == 0x7f800000u);
  return bad == 0;
}

// Replaces a non-finite pair by (r, r + L), see the header; the substitutes are rounded to float.
void sanitize_row(const float* t, const float* r, float* t_out, float* r_out, uint32_t n, double dynamic_range) {
  for (uint32_t i = 0; i < n; ++i) {
    double tv = t[i], rv = r[i];
    const bool tf = std::isfinite(tv), rf = std::isfinite(rv);
    if (!rf) rv = tf ? tv - dynamic_range : 0.0;
    if (!tf) tv = rv + dynamic_range;
    t_out[i] = float(tv);
    r_out[i] = float(rv);
  }
}

struct SsimBlockSum {
  double sum = 0;
  uint64_t pixels = 0;
};

// SSIM for every pixel; writes the map when `map` is non-null, and returns per-block sums over the mask.
// Vertical pass first, straight from the float images: it forms x^2, y^2, xy on the fly, so each output
// row reads 11 rows of two float images (L2-resident as the window slides) instead of 11 rows of five
// filtered double planes; the horizontal pass then runs on five rows that sit in L1.
std::vector<SsimBlockSum> ssim_blocks(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask,
                                      double dynamic_range, float* map) {
  const uint32_t w = test.width, h = test.height;
  const double c1 = (kK1 * dynamic_range) * (kK1 * dynamic_range);
  const double c2 = (kK2 * dynamic_range) * (kK2 * dynamic_range);
  const double* g = gaussian().w;
  std::vector<SsimBlockSum> blocks(block_count(h, kSsimRowsPerBlock));
  // Scratch rows per thread, not per task: TBB runs many small tasks, and fresh buffers of this size come
  // from mmap and page faults (a third of the run time when they were per task).
  struct Scratch {
    std::vector<double> vert, filt;  // planes x, y, x^2, y^2, xy: vertically filtered, then horizontally
    std::vector<float> sanitized;    // 2 * kTaps rows, allocated on first need
  };
  tbb::enumerable_thread_specific<Scratch> scratch;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, blocks.size()), [&](const tbb::blocked_range<size_t>& br) {
    Scratch& sc = scratch.local();
    if (sc.vert.empty()) {
      sc.vert.resize(size_t(kPlanes) * w);
      sc.filt.resize(size_t(kPlanes) * w);
    }
    std::vector<double>& vert = sc.vert;
    std::vector<double>& filt = sc.filt;
    std::vector<float>& sanitized = sc.sanitized;
    // The window's input rows by slot (row % 11): the image's own rows, or sanitised copies of rows with a
    // non-finite sample.
    const float* t_rows[kTaps];
    const float* r_rows[kTaps];
    for (size_t b = br.begin(); b != br.end(); ++b) {
      const uint32_t y0 = uint32_t(b) * kSsimRowsPerBlock, y1 = std::min<uint32_t>(h, y0 + kSsimRowsPerBlock);
      uint32_t next_row = y0 > uint32_t(kRadius) ? y0 - kRadius : 0;  // next input row to enter the window
      SsimBlockSum s;
      for (uint32_t y = y0; y < y1; ++y) {
        const uint32_t lo = y > uint32_t(kRadius) ? y - kRadius : 0, hi = std::min(h - 1, y + kRadius);
        for (; next_row <= hi; ++next_row) {
          const uint32_t slot = next_row % kTaps;
          const float* t = test.data + size_t(next_row) * w;
          const float* r = ref.data + size_t(next_row) * w;
          if (all_finite(t, w) && all_finite(r, w)) {
            t_rows[slot] = t;
            r_rows[slot] = r;
          } else {
            if (sanitized.empty()) sanitized.resize(size_t(2) * kTaps * w);
            float* ts = sanitized.data() + size_t(2 * slot) * w;
            float* rs = ts + w;
            sanitize_row(t, r, ts, rs, w, dynamic_range);
            t_rows[slot] = ts;
            r_rows[slot] = rs;
          }
        }
        // Vertical pass over rows lo..hi, weights renormalised over the rows inside the image; tap-major over
        // contiguous columns, so it vectorises, with one fixed order per pixel.
        double wsum = 0;
        for (uint32_t j = lo; j <= hi; ++j) wsum += g[int(j) - int(y) + kRadius];
        double* __restrict vx = vert.data();
        double* __restrict vy = vx + w;
        double* __restrict vxx = vy + w;
        double* __restrict vyy = vxx + w;
        double* __restrict vxy = vyy + w;
        std::fill(vert.begin(), vert.end(), 0.0);
        for (uint32_t j = lo; j <= hi; ++j) {
          const double gj = g[int(j) - int(y) + kRadius] / wsum;
          const float* __restrict t = t_rows[j % kTaps];
          const float* __restrict r = r_rows[j % kTaps];
          for (size_t c = 0; c < w; ++c) {
            const double tx = t[c], ry = r[c];
            vx[c] += gj * tx;
            vy[c] += gj * ry;
            vxx[c] += gj * (tx * tx);
            vyy[c] += gj * (ry * ry);
            vxy[c] += gj * (tx * ry);
          }
        }
        for (int p = 0; p < kPlanes; ++p) filter_row(vert.data() + size_t(p) * w, filt.data() + size_t(p) * w, w);
        const double* mx = filt.data();
        const double* my = mx + w;
        const double* exx = my + w;
        const double* eyy = exx + w;
        const double* exy = eyy + w;
        const size_t row = size_t(y) * w;
        for (uint32_t c = 0; c < w; ++c) {
          const double sxx = exx[c] - mx[c] * mx[c], syy = eyy[c] - my[c] * my[c], sxy = exy[c] - mx[c] * my[c];
          const double v = ((2 * mx[c] * my[c] + c1) * (2 * sxy + c2)) /
                           ((mx[c] * mx[c] + my[c] * my[c] + c1) * (sxx + syy + c2));
          if (map) map[row + c] = float(v);
          if (mask.empty() || mask[row + c]) {
            s.sum += v;
            ++s.pixels;
          }
        }
      }
      blocks[b] = s;
    }
  });
  return blocks;
}

double ssim_mean(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask, double dynamic_range) {
  double sum = 0;
  uint64_t pixels = 0;
  for (const SsimBlockSum& s : ssim_blocks(test, ref, mask, dynamic_range, nullptr)) {  // row order
    sum += s.sum;
    pixels += s.pixels;
  }
  if (pixels == 0) throw_empty_mask();
  return sum / double(pixels);
}

}  // namespace

double mse(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask, double peak) {
  const ErrorSums s = error_sums(test, ref, mask, peak);
  return s.sum_sq / double(s.pixels);
}

double psnr_db(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask, double peak) {
  return psnr_from_mse(mse(test, ref, mask, peak), peak);
}

double mean_abs_error(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask, double peak) {
  const ErrorSums s = error_sums(test, ref, mask, peak);
  return s.sum_abs / double(s.pixels);
}

double mean_signed_error(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask, double peak) {
  const ErrorSums s = error_sums(test, ref, mask, peak);
  return s.sum_d / double(s.pixels);
}

double ssim(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask, double dynamic_range) {
  check_images(test, ref, mask);
  check_scale(dynamic_range, "dynamic range");
  return ssim_mean(test, ref, mask, dynamic_range);
}

std::vector<float> ssim_map(const MetricImage& test, const MetricImage& ref, double dynamic_range) {
  check_images(test, ref, {});
  check_scale(dynamic_range, "dynamic range");
  std::vector<float> map(size_t(test.width) * test.height);
  ssim_blocks(test, ref, {}, dynamic_range, map.data());
  return map;
}

ImageErrors compare_images(const MetricImage& test, const MetricImage& ref, std::span<const uint8_t> mask,
                           double peak) {
  const ErrorSums s = error_sums(test, ref, mask, peak);  // validates everything
  ImageErrors e;
  e.pixels = s.pixels;
  e.nonfinite = s.nonfinite;
  e.mse = s.sum_sq / double(s.pixels);
  e.mean_abs = s.sum_abs / double(s.pixels);
  e.mean_signed = s.sum_d / double(s.pixels);
  e.psnr_db = psnr_from_mse(e.mse, peak);
  e.ssim = ssim_mean(test, ref, mask, peak);
  return e;
}

}  // namespace tessera
