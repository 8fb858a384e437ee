// Host time of the fast texture L2's exact LRU stack distances (arch::stack_distances) on a stream the
// size of the helmet job's G-buffer pass (1.38 M texture L2 accesses at 1080p), on 1 and 2 threads:
//   tessera_bench --benchmark_filter=arch/stack_distances
// The stream: mostly short reuse in a sliding window of lines (the tiles' texel footprints overlap),
// some lines reused from far back, and first accesses, as a texture-miss stream has.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <vector>

#include "arch/model_parts.h"

using namespace tessera;

namespace {

const std::vector<uint64_t>& stream() {
  static const std::vector<uint64_t> s = [] {
    std::vector<uint64_t> v(1378390);
    uint64_t x = 0x9E3779B97F4A7C15ull, front = 0;
    for (uint64_t& l : v) {
      x ^= x << 13, x ^= x >> 7, x ^= x << 17;
      const uint64_t r = x >> 8;
      if (r % 8 == 0) l = ++front;                                     // a new line
      else if (r % 8 == 1) l = (r >> 3) % (front + 1);                 // far back
      else l = front - std::min<uint64_t>(front, (r >> 3) % 512);      // the recent window
    }
    return v;
  }();
  return s;
}

void stack_distances_threads(benchmark::State& state) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, size_t(state.range(0)));
  const std::vector<uint64_t>& s = stream();
  std::vector<uint32_t> out(s.size());
  for (auto _ : state) {
    arch::stack_distances(s, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["accesses"] = double(s.size());
}

}  // namespace

BENCHMARK(stack_distances_threads)->Name("arch/stack_distances/threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
