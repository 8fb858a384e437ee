#include "analysis/sampling.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <numeric>

#include "sim/common.h"

namespace tessera::sampling {

namespace {
uint64_t splitmix(uint64_t& s) {
  uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
}  // namespace

uint32_t tile_stratum(uint64_t primitives, double overdraw) {
  const uint32_t p = uint32_t(std::bit_width(primitives));  // 0 for an empty tile
  const double o = std::max(0.0, overdraw);
  const uint32_t d = std::min<uint32_t>(15, uint32_t(std::floor(std::log2(1.0 + 4.0 * o))));
  return p * 16 + d;
}

uint32_t draw_stratum(uint64_t primitives) { return uint32_t(std::bit_width(primitives)); }

uint64_t Plan::sample_size() const {
  uint64_t n = 0;
  for (const auto& p : picked) n += p.size();
  return n;
}

Plan plan_stratified(const std::vector<uint32_t>& stratum_of, double rate, uint64_t seed) {
  if (!(rate > 0.0 && rate <= 1.0)) throw InputError("sampling rate must be in (0, 1], got " + std::to_string(rate));
  Plan plan;
  plan.stratum_of = stratum_of;
  const uint32_t strata = stratum_of.empty() ? 0 : *std::max_element(stratum_of.begin(), stratum_of.end()) + 1;
  std::vector<std::vector<uint32_t>> members(strata);
  for (uint32_t i = 0; i < stratum_of.size(); ++i) members[stratum_of[i]].push_back(i);
  plan.population.resize(strata);
  plan.picked.resize(strata);
  plan.sampled.assign(stratum_of.size(), 0);
  uint64_t s = seed;
  for (uint32_t h = 0; h < strata; ++h) {
    std::vector<uint32_t>& m = members[h];
    const uint64_t N = m.size();
    plan.population[h] = N;
    if (!N) continue;
    const uint64_t n = std::min<uint64_t>(N, std::max<uint64_t>(std::min<uint64_t>(N, 2), uint64_t(std::ceil(rate * double(N) - 1e-9))));
    // Partial Fisher-Yates: the first n of a uniform random permutation.
    for (uint64_t k = 0; k < n; ++k) {
      const uint64_t j = k + splitmix(s) % (N - k);
      std::swap(m[k], m[j]);
    }
    plan.picked[h].assign(m.begin(), m.begin() + long(n));
    std::sort(plan.picked[h].begin(), plan.picked[h].end());
    for (uint32_t u : plan.picked[h]) plan.sampled[u] = 1;
  }
  return plan;
}

double t_quantile_975(double df) {
  // Student's t, two-sided 95%: tabulated for 1..30 degrees of freedom (a fractional df is rounded
  // down, which widens the interval), the Cornish-Fisher expansion in 1/df above.
  static constexpr double kTable[30] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
                                        2.201,  2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
                                        2.080,  2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042};
  if (!(df >= 1.0)) return kTable[0];
  if (df < 31.0) return kTable[size_t(df) - 1];
  const double z = 1.959964, z3 = z * z * z, z5 = z3 * z * z;
  return z + (z3 + z) / (4.0 * df) + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * df * df);
}

Estimate estimate_total(const Plan& plan, const std::vector<double>& y) {
  Estimate e;
  double df_den = 0.0;  // Satterthwaite: sum over strata of (a_h s_h^2)^2 / (n_h - 1)
  for (size_t h = 0; h < plan.picked.size(); ++h) {
    const auto& p = plan.picked[h];
    if (p.empty()) continue;
    const double N = double(plan.population[h]), n = double(p.size());
    double mean = 0.0;
    for (uint32_t u : p) mean += y.at(u);
    mean /= n;
    e.total += N * mean;
    if (p.size() < 2) continue;  // only when N_h = 1: the stratum was taken whole
    double ss = 0.0;
    for (uint32_t u : p) ss += (y[u] - mean) * (y[u] - mean);
    const double s2 = ss / (n - 1.0);
    const double v = N * N * (1.0 - n / N) * s2 / n;
    e.variance += v;
    df_den += v * v / (n - 1.0);
  }
  // Few sampled units per stratum (two frames of a cluster) make the normal quantile far too narrow:
  // the t quantile at the Welch-Satterthwaite degrees of freedom.
  e.df = df_den > 0.0 ? e.variance * e.variance / df_den : 0.0;
  e.ci95 = e.variance > 0.0 ? t_quantile_975(e.df) * std::sqrt(e.variance) : 0.0;
  return e;
}

Estimate estimate_difference(const Plan& plan, double x_total, const std::vector<double>& y, const std::vector<double>& x) {
  std::vector<double> d(plan.sampled.size(), 0.0);
  for (size_t u = 0; u < d.size(); ++u)
    if (plan.sampled[u]) d[u] = y.at(u) - x.at(u);
  Estimate e = estimate_total(plan, d);
  e.total += x_total;
  return e;
}

Clusters cluster_frames(const std::vector<std::vector<double>>& sig, double threshold) {
  Clusters c;
  if (sig.empty()) return c;
  const size_t D = sig[0].size();
  for (const auto& s : sig)
    if (s.size() != D) throw InternalError("frame signatures differ in length");
  std::vector<double> scale(D, 0.0);
  for (const auto& s : sig)
    for (size_t k = 0; k < D; ++k) scale[k] = std::max(scale[k], std::abs(s[k]));
  auto dist = [&](const std::vector<double>& a, const std::vector<double>& b) {
    double d = 0.0;
    for (size_t k = 0; k < D; ++k)
      if (scale[k] > 0) d += (a[k] - b[k]) * (a[k] - b[k]) / (scale[k] * scale[k]);
    return D ? std::sqrt(d / double(D)) : 0.0;
  };
  std::vector<uint32_t> leaders;
  c.cluster_of.resize(sig.size());
  for (uint32_t f = 0; f < sig.size(); ++f) {
    uint32_t best = ~0u;
    double bd = threshold;
    for (uint32_t l = 0; l < leaders.size(); ++l) {
      const double d = dist(sig[f], sig[leaders[l]]);
      if (d <= bd) bd = d, best = l;
    }
    if (best == ~0u) {
      best = uint32_t(leaders.size());
      leaders.push_back(f);
    }
    c.cluster_of[f] = best;
  }
  c.representative.resize(leaders.size());
  for (uint32_t l = 0; l < leaders.size(); ++l) {
    std::vector<double> mean(D, 0.0);
    uint32_t n = 0;
    for (uint32_t f = 0; f < sig.size(); ++f)
      if (c.cluster_of[f] == l) {
        for (size_t k = 0; k < D; ++k) mean[k] += sig[f][k];
        ++n;
      }
    for (double& m : mean) m /= double(n);
    double bd = INFINITY;
    for (uint32_t f = 0; f < sig.size(); ++f)
      if (c.cluster_of[f] == l) {
        const double d = dist(sig[f], mean);
        if (d < bd) bd = d, c.representative[l] = f;
      }
  }
  return c;
}

}  // namespace tessera::sampling
