// analysis/statistics.hpp against values worked out by hand and against a full sort.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "stiffscope/analysis/statistics.hpp"

using stiffscope::analysis::median;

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
