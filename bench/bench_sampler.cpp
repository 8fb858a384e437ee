// Host time of sample_quad on the scenes' case: isotropic trilinear quads over a 2048x2048 mip chain,
// footprints of 0.7 to 3 texels (LOD -0.5 to 1.6), against the per-lane reference path.
//   tessera_bench --benchmark_filter=sampler/
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "sim/sampler.h"

using namespace tessera;

namespace {

struct QuadSet {
  Texture texture;
  std::vector<glm::vec2> uv;  // 4 per quad
};

const QuadSet& quad_set(Format f) {
  static QuadSet sets[size_t(Format::Count)];
  QuadSet& q = sets[size_t(f)];
  if (!q.uv.empty()) return q;
  TextureDesc d;
  d.name = "bench";
  d.format = f;
  d.width = d.height = 2048;
  d.mip_levels = 0;
  q.texture = Texture(d);
  std::mt19937 rng(1);
  std::uniform_int_distribution<uint32_t> bits;
  for (uint32_t l = 0; l < q.texture.levels(); ++l) {
    std::vector<uint32_t> texels(size_t(q.texture.width(l)) * q.texture.height(l) * q.texture.texel_bytes() / 4);
    for (uint32_t& t : texels) t = bits(rng);
    q.texture.upload(l, 0, texels.data(), texels.size() * 4);
  }
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  for (int i = 0; i < 4096; ++i) {
    const glm::vec2 uv0(unit(rng), unit(rng));
    const float step = (0.7f + 2.3f * unit(rng)) / 2048.0f;
    q.uv.insert(q.uv.end(), {uv0, uv0 + glm::vec2(step, 0), uv0 + glm::vec2(0, step), uv0 + glm::vec2(step, step)});
  }
  return q;
}

void sampler_quad(benchmark::State& state, Format f, bool reference) {
  const QuadSet& q = quad_set(f);
  SamplerDesc s;
  s.mip = MipFilter::Linear;
  SampleContext ctx;
  glm::vec4 out[4];
  for (auto _ : state) {
    for (size_t i = 0; i < q.uv.size(); i += 4) {
      if (reference)
        sample_quad_reference(q.texture, s, &q.uv[i], out, 0, ctx);
      else
        sample_quad(q.texture, s, &q.uv[i], out, 0, ctx);
      benchmark::DoNotOptimize(out);
    }
  }
  state.counters["texels/s"] = benchmark::Counter(double(ctx.texel_fetches), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK_CAPTURE(sampler_quad, sampler/RGBA8, Format::RGBA8, false);
BENCHMARK_CAPTURE(sampler_quad, sampler/RGBA8/reference, Format::RGBA8, true);
BENCHMARK_CAPTURE(sampler_quad, sampler/RGBA8_SRGB, Format::RGBA8_SRGB, false);
BENCHMARK_CAPTURE(sampler_quad, sampler/RGBA8_SRGB/reference, Format::RGBA8_SRGB, true);
BENCHMARK_CAPTURE(sampler_quad, sampler/RGBA16F, Format::RGBA16F, false);
BENCHMARK_CAPTURE(sampler_quad, sampler/RGBA16F/reference, Format::RGBA16F, true);
