// The sampling statistics (analysis/sampling.h) against closed forms: a population that is uniform
// inside each stratum is estimated exactly with a zero interval whatever the rate; a full sample is
// exact; the 95% interval covers the true total about 95% of the time on a skewed synthetic population
// (a wrong variance formula gives a coverage far from it); frames cluster by signature.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "analysis/sampling.h"

using namespace tessera::sampling;

namespace {

TEST(Sampling, UniformStrataAreEstimatedExactly) {
  // 3 strata of 10, 25 and 7 tiles costing 100, 40 and 3 each: total 10*100 + 25*40 + 7*3 = 2021.
  std::vector<uint32_t> st;
  std::vector<double> y;
  for (int i = 0; i < 10; ++i) st.push_back(0), y.push_back(100);
  for (int i = 0; i < 25; ++i) st.push_back(1), y.push_back(40);
  for (int i = 0; i < 7; ++i) st.push_back(2), y.push_back(3);
  for (double rate : {0.05, 0.2, 0.5}) {
    const Plan p = plan_stratified(st, rate, 7);
    EXPECT_LT(p.sample_size(), st.size());
    const Estimate e = estimate_total(p, y);
    EXPECT_DOUBLE_EQ(e.total, 2021.0);
    EXPECT_EQ(e.ci95, 0.0);
  }
}

TEST(Sampling, SampleSizesPerStratumAndFullSample) {
  std::vector<uint32_t> st(100, 0);
  for (int i = 0; i < 30; ++i) st[size_t(i)] = 1;
  const Plan p = plan_stratified(st, 0.1, 1);
  EXPECT_EQ(p.population[0], 70u);
  EXPECT_EQ(p.population[1], 30u);
  EXPECT_EQ(p.picked[0].size(), 7u);   // ceil(0.1 * 70)
  EXPECT_EQ(p.picked[1].size(), 3u);   // ceil(0.1 * 30)
  for (uint32_t u : p.picked[1]) EXPECT_LT(u, 30u);
  EXPECT_EQ(plan_stratified(st, 0.1, 1).picked, p.picked);  // deterministic in the seed
  EXPECT_NE(plan_stratified(st, 0.1, 2).picked, p.picked);
  std::vector<double> y(100);
  for (size_t i = 0; i < y.size(); ++i) y[i] = double(i * i % 17);
  const Estimate all = estimate_total(plan_stratified(st, 1.0, 3), y);
  EXPECT_DOUBLE_EQ(all.total, std::accumulate(y.begin(), y.end(), 0.0));
  EXPECT_EQ(all.ci95, 0.0);  // finite-population correction: nothing left to estimate
  EXPECT_THROW(plan_stratified(st, 0.0, 1), std::exception);
}

TEST(Sampling, ConfidenceIntervalCoversTheTotalAbout95Percent) {
  // 4 strata of 500 tiles with skewed (squared-uniform) costs of different scales.
  std::vector<uint32_t> st;
  std::vector<double> y;
  uint64_t s = 12345;
  auto uni = [&] {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return double(s >> 11) / double(1ull << 53);
  };
  for (uint32_t h = 0; h < 4; ++h)
    for (int i = 0; i < 500; ++i) {
      st.push_back(h);
      const double u = uni();
      y.push_back((h + 1) * 1000.0 * u * u);
    }
  const double truth = std::accumulate(y.begin(), y.end(), 0.0);
  int covered = 0;
  const int reps = 400;
  for (int r = 0; r < reps; ++r) {
    const Estimate e = estimate_total(plan_stratified(st, 0.08, uint64_t(r) + 100), y);
    EXPECT_GT(e.ci95, 0.0);
    covered += std::abs(e.total - truth) <= e.ci95;
  }
  const double coverage = double(covered) / reps;
  EXPECT_GE(coverage, 0.91) << coverage;
  EXPECT_LE(coverage, 0.985) << coverage;
}

TEST(Sampling, DifferenceEstimatorOnASyntheticPass) {
  // A pass of 3 strata (12, 30 and 6 tiles). The fast cost x of every tile is known; the detailed cost y
  // differs from it by a constant per stratum (+5, -2, +40): the total is sum x + 12*5 - 30*2 + 6*40
  // exactly, with a zero interval, at any rate.
  std::vector<uint32_t> st;
  std::vector<double> x, y;
  const double delta[3] = {5.0, -2.0, 40.0};
  const int sizes[3] = {12, 30, 6};
  for (uint32_t h = 0; h < 3; ++h)
    for (int i = 0; i < sizes[h]; ++i) {
      st.push_back(h);
      x.push_back(double(100 + 7 * i + 13 * int(h)));
      y.push_back(x.back() + delta[h]);
    }
  const double X = std::accumulate(x.begin(), x.end(), 0.0);
  for (double rate : {0.1, 0.3, 0.7}) {
    const Plan p = plan_stratified(st, rate, 3);
    EXPECT_LT(p.sample_size(), st.size());
    const Estimate e = estimate_difference(p, X, y, x);
    EXPECT_DOUBLE_EQ(e.total, X + 12 * 5.0 - 30 * 2.0 + 6 * 40.0);
    EXPECT_EQ(e.ci95, 0.0);
  }
  // Two sampled tiles of one stratum of N = 4 with differences 1 and 3: total X + 4 * 2, variance
  // N^2 (1 - n/N) s^2 / n = 16 * 0.5 * 2 / 2 = 8 at 1 degree of freedom: ci95 = 12.706 sqrt(8).
  Plan q;
  q.stratum_of = {0, 0, 0, 0};
  q.population = {4};
  q.picked = {{0, 2}};
  q.sampled = {1, 0, 1, 0};
  const Estimate e = estimate_difference(q, 50.0, {11, 0, 23, 0}, {10, 0, 20, 0});
  EXPECT_DOUBLE_EQ(e.total, 58.0);
  EXPECT_DOUBLE_EQ(e.variance, 8.0);
  EXPECT_NEAR(e.ci95, 12.706 * std::sqrt(8.0), 1e-9);
}

TEST(Sampling, DifferenceIntervalCoversAbout95Percent) {
  // 2000 tiles in 4 strata; y = x (1 + e) with e skewed around 0.1: the difference estimator's interval
  // covers the true total in about 95% of 400 seeded samples at 8%.
  std::vector<uint32_t> st;
  std::vector<double> x, y;
  uint64_t s = 777;
  auto uni = [&] {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return double(s >> 11) / double(1ull << 53);
  };
  for (uint32_t h = 0; h < 4; ++h)
    for (int i = 0; i < 500; ++i) {
      st.push_back(h);
      x.push_back((h + 1) * 500.0 * (0.2 + uni()));
      const double u = uni();
      y.push_back(x.back() * (1.0 + 0.3 * u * u));
    }
  const double X = std::accumulate(x.begin(), x.end(), 0.0), truth = std::accumulate(y.begin(), y.end(), 0.0);
  int covered = 0;
  const int reps = 400;
  for (int r = 0; r < reps; ++r) {
    const Estimate e = estimate_difference(plan_stratified(st, 0.08, uint64_t(r) + 500), X, y, x);
    EXPECT_GT(e.ci95, 0.0);
    covered += std::abs(e.total - truth) <= e.ci95;
  }
  const double coverage = double(covered) / reps;
  EXPECT_GE(coverage, 0.91) << coverage;
  EXPECT_LE(coverage, 0.985) << coverage;
}

TEST(Sampling, TileStrataSeparatePrimitiveCountsAndOverdraw) {
  EXPECT_EQ(tile_stratum(0, 0.0), 0u);
  EXPECT_EQ(tile_stratum(1, 0.0), 16u);
  EXPECT_EQ(tile_stratum(3, 0.0), 32u);   // bit_width(3) = 2
  EXPECT_EQ(tile_stratum(3, 1.0), 34u);   // floor(log2(5)) = 2
  EXPECT_NE(tile_stratum(100, 1.0), tile_stratum(100, 4.0));
}

TEST(Sampling, FramesClusterByFunctionalSignature) {
  // Frames 0-2 alike, 3-4 alike and far from them, frame 5 like the first group.
  const std::vector<std::vector<double>> sig = {{100, 10}, {101, 10}, {99, 10}, {10, 50}, {11, 50}, {100, 11}};
  const Clusters c = cluster_frames(sig, 0.05);
  ASSERT_EQ(c.representative.size(), 2u);
  EXPECT_EQ(c.cluster_of, (std::vector<uint32_t>{0, 0, 0, 1, 1, 0}));
  // Mean of cluster 0 is (100, 10.25): frame 0 is nearest (frame 5 is 0.75 away in the second value).
  EXPECT_EQ(c.representative[0], 0u);
  EXPECT_EQ(c.representative[1], 3u);  // tie between 3 and 4: the lower index
  EXPECT_EQ(cluster_frames(sig, 2.0).representative.size(), 1u);
}

}  // namespace

// Draw sampling's strata and estimator on known per-draw costs. Primitives {2, 2, 3, 3, 100, 100} give
// two strata (log2 classes: bit_width 2 and 7), of 4 and 2 draws. At rate 0.5 the first stratum samples
// 2 of its 4 draws, the second both. The estimate is 4 mean(picked costs) + 500 + 700, the variance
// 4^2 (1 - 2/4) s^2 / 2 with s^2 of the two picked costs, one degree of freedom (t = 12.706), computed
// here by hand from the picked draws.
TEST(Sampling, DrawStrataAndEstimateOnKnownPerDrawCosts) {
  const std::vector<uint64_t> prims = {2, 2, 3, 3, 100, 100};
  const std::vector<double> cost = {10, 20, 30, 40, 500, 700};
  std::vector<uint32_t> strata;
  for (uint64_t p : prims) strata.push_back(draw_stratum(p));
  EXPECT_EQ(strata, (std::vector<uint32_t>{2, 2, 2, 2, 7, 7}));
  EXPECT_EQ(draw_stratum(0), 0u);
  EXPECT_EQ(draw_stratum(1), 1u);
  for (uint64_t seed : {1ull, 2ull, 3ull, 17ull}) {
    const Plan plan = plan_stratified(strata, 0.5, seed);
    ASSERT_EQ(plan.picked[2].size(), 2u);
    ASSERT_EQ(plan.picked[7], (std::vector<uint32_t>{4, 5}));
    const double a = cost[plan.picked[2][0]], b = cost[plan.picked[2][1]];
    const double mean = (a + b) / 2, s2 = ((a - mean) * (a - mean) + (b - mean) * (b - mean)) / 1.0;
    const double variance = 16.0 * 0.5 * s2 / 2.0;
    const Estimate e = estimate_total(plan, cost);
    EXPECT_DOUBLE_EQ(e.total, 4.0 * mean + 1200.0) << seed;
    EXPECT_DOUBLE_EQ(e.variance, variance) << seed;
    EXPECT_NEAR(e.ci95, 12.706 * std::sqrt(variance), 1e-9) << seed;
  }
  // Every draw sampled: the total of the costs, no interval.
  const Estimate all = estimate_total(plan_stratified(strata, 1.0, 1), cost);
  EXPECT_DOUBLE_EQ(all.total, 1300.0);
  EXPECT_EQ(all.ci95, 0.0);
}
