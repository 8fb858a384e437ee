// Sampled simulation's statistics (docs/fidelity.md): stratified random sampling of work units (cost
// tiles, draws) with the estimator of the population total and its 95% confidence interval from the
// sample's variance, and MEGsim-style clustering of frames by their functional signature. The models'
// sampled fidelity (tile sampling, arch/model_common.cpp) and `recost --fidelity sampled` (frame
// sampling) use them; tested against closed forms and coverage checks (tests/test_sampling.cpp).
#pragma once
#include <cstdint>
#include <vector>

namespace tessera::sampling {

// Stratum of a tile from what the functional pipeline knows before costing it: primitives binned to it
// and its overdraw (fragments shaded / pixels), each on a log2 scale (16 overdraw classes).
uint32_t tile_stratum(uint64_t primitives, double overdraw);

// Stratum of a draw: its primitives on a log2 scale (draws of similar size cost alike).
uint32_t draw_stratum(uint64_t primitives);

struct Plan {
  std::vector<uint32_t> stratum_of;          // per unit
  std::vector<uint64_t> population;          // N_h, by stratum id (dense 0..max)
  std::vector<std::vector<uint32_t>> picked; // per stratum: the sampled units, ascending
  std::vector<uint8_t> sampled;              // per unit: 1 if in the sample
  uint64_t sample_size() const;
};

// Simple random sampling without replacement inside each stratum: n_h = ceil(rate * N_h), at least
// min(N_h, 2) so every stratum has a variance. Deterministic in `seed` (SplitMix64 Fisher-Yates).
// rate in (0, 1]; rate 1 samples everything.
Plan plan_stratified(const std::vector<uint32_t>& stratum_of, double rate, uint64_t seed);

struct Estimate {
  double total = 0.0;     // sum_h N_h * mean_h
  double variance = 0.0;  // sum_h N_h^2 (1 - n_h/N_h) s_h^2 / n_h
  double df = 0.0;        // Welch-Satterthwaite degrees of freedom of the variance estimate
  double ci95 = 0.0;      // t_0.975(df) * sqrt(variance): the half-width of the 95% interval
};
// Student's t quantile for a two-sided 95% interval at `df` degrees of freedom (df < 1 gives df 1's).
double t_quantile_975(double df);
// `value_of_unit` holds the detailed cost of every sampled unit (others are not read).
Estimate estimate_total(const Plan& plan, const std::vector<double>& value_of_unit);
// Difference estimator (Cochran, Sampling Techniques, ch. 7, stratified): a cheap cost x is known for every
// unit (its total `x_total`), the detailed cost y on the sampled ones. Total = x_total + sum_h N_h
// mean_h(y - x), variance and interval as estimate_total of d = y - x. Exact when y - x is constant in
// every stratum, and when every unit is sampled (then equal to sum y up to rounding).
Estimate estimate_difference(const Plan& plan, double x_total, const std::vector<double>& y, const std::vector<double>& x);

// Frames clustered by signature (functional counters per pass, normalised per dimension by the largest
// magnitude over the frames): leader clustering in frame order with relative distance `threshold`
// (Euclidean over normalised dimensions / sqrt(dims)); the representative of a cluster is its member
// nearest the cluster mean (lowest index on ties).
struct Clusters {
  std::vector<uint32_t> cluster_of;      // per frame
  std::vector<uint32_t> representative;  // per cluster: a frame index
};
Clusters cluster_frames(const std::vector<std::vector<double>>& signatures, double threshold);

}  // namespace tessera::sampling
