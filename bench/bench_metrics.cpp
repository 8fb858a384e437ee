// Host time of the image metrics at 1920x1080: SSIM alone and every figure at once.
//   tessera_bench --benchmark_filter=metrics/
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "analysis/metrics.h"

using namespace tessera;

namespace {

struct Pair {
  std::vector<float> test, ref;
};

const Pair& full_hd_pair() {
  static const Pair p = [] {
    Pair q;
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    q.ref.resize(size_t(1920) * 1080);
    q.test.resize(q.ref.size());
    for (size_t i = 0; i < q.ref.size(); ++i) {
      q.ref[i] = u(rng);
      q.test[i] = q.ref[i] + 0.1f * (u(rng) - 0.5f);
    }
    return q;
  }();
  return p;
}

void metrics_ssim(benchmark::State& state) {
  const Pair& p = full_hd_pair();
  const MetricImage t{1920, 1080, p.test.data()}, r{1920, 1080, p.ref.data()};
  for (auto _ : state) benchmark::DoNotOptimize(ssim(t, r));
}

void metrics_compare(benchmark::State& state) {
  const Pair& p = full_hd_pair();
  const MetricImage t{1920, 1080, p.test.data()}, r{1920, 1080, p.ref.data()};
  for (auto _ : state) benchmark::DoNotOptimize(compare_images(t, r));
}

}  // namespace

BENCHMARK(metrics_ssim)->Name("metrics/ssim/1920x1080")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(metrics_compare)->Name("metrics/compare_images/1920x1080")->Unit(benchmark::kMillisecond)->UseRealTime();
