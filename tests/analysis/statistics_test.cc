// analysis/statistics.hpp against values worked out by hand, against a full sort, and (the Wilson interval) against
// its defining equation and the exact binomial distribution.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "stiffscope/analysis/statistics.hpp"

using stiffscope::analysis::median;
using stiffscope::analysis::wilson_interval;

TEST(Statistics, MedianOfOddEvenAndNoValues) {
  EXPECT_EQ(median({3.0}, -1), 3.0);
  EXPECT_EQ(median({5.0, 1.0, 3.0}, -1), 3.0);
  EXPECT_EQ(median({4.0, 1.0, 3.0, 2.0}, -1), 2.5);
  EXPECT_EQ(median({}, -1), -1);
  EXPECT_TRUE(std::isnan(median({}, std::nan(""))));
}

TEST(Statistics, MedianIsTheMiddleOfTheSortedValues) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  for (int n = 1; n < 60; ++n) {
    std::vector<double> v(static_cast<size_t>(n));
    for (double& x : v) x = std::round(g(rng) * 4);  // ties too
    std::vector<double> s = v;
    std::sort(s.begin(), s.end());
    const double want = n % 2 ? s[n / 2] : 0.5 * (s[n / 2 - 1] + s[n / 2]);
    EXPECT_EQ(median(v, 0), want) << n << " values";
  }
}

TEST(Statistics, WilsonIntervalEndsSolveItsDefiningEquation) {
  const double z = 1.959964;
  for (auto [k, n] : {std::pair{179, 201}, std::pair{1, 3}, std::pair{50, 100}, std::pair{7, 1000}}) {
    const auto [lo, hi] = wilson_interval(k, n, z);
    const double p = static_cast<double>(k) / n;
    EXPECT_LT(lo, p);
    EXPECT_GT(hi, p);
    for (double e : {lo, hi}) EXPECT_NEAR(std::abs(p - e), z * std::sqrt(e * (1 - e) / n), 1e-12) << k << "/" << n;
  }
  // At k = 0 and k = n the interval still has width (the Wald interval would be the point 0 or 1).
  EXPECT_EQ(wilson_interval(0, 20, z).first, 0.0);
  EXPECT_NEAR(wilson_interval(0, 20, z).second, z * z / (20 + z * z), 1e-12);
  EXPECT_EQ(wilson_interval(20, 20, z).second, 1.0);
  EXPECT_NEAR(wilson_interval(20, 20, z).first, 20 / (20 + z * z), 1e-12);
  EXPECT_EQ(wilson_interval(0, 0, z), std::make_pair(0.0, 1.0));
}

TEST(Statistics, WilsonNinetyFivePercentIntervalCoversABinomialProportionAtItsLevel) {
  // The exact coverage sum_k P(k) [p in W(k)] for the blind test's sizes: about 200 interval parameters (90 %) and
  // about 40 null trials (a 2 % false-alarm rate).
  for (auto [n, p] : {std::pair{201, 0.90}, std::pair{40, 0.02}, std::pair{120, 0.5}}) {
    double covered = 0, total = 0;
    for (int k = 0; k <= n; ++k) {
      const double logpmf = std::lgamma(n + 1.0) - std::lgamma(k + 1.0) - std::lgamma(n - k + 1.0) + k * std::log(p) + (n - k) * std::log1p(-p);
      const double pk = std::exp(logpmf);
      total += pk;
      const auto [lo, hi] = wilson_interval(k, n, 1.959964);
      if (lo <= p && p <= hi) covered += pk;
    }
    EXPECT_NEAR(total, 1.0, 1e-9);
    EXPECT_GT(covered, 0.92) << n << " " << p;
    EXPECT_LT(covered, 0.985) << n << " " << p;
  }
}
