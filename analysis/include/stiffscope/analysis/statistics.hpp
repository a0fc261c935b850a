// analysis/statistics.hpp - small order statistics shared by the modules (robust scales, noise floors, summaries).
#pragma once
#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace stiffscope::analysis {

// The median of `v`: the middle value, or the mean of the two middle values of an even count; `if_empty` for none.
inline double median(std::vector<double> v, double if_empty) {
  if (v.empty()) return if_empty;
  const size_t n = v.size(), h = n / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
  const double upper = v[h];
  if (n % 2) return upper;
  const double lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h));
  return 0.5 * (lower + upper);
}

// The upper-tail z of chi2 with nu degrees of freedom (Wilson-Hilferty: (chi2 / nu)^(1/3) is nearly normal).
inline double chi2_upper_z(double chi2, double nu) {
  const double c = 2.0 / (9.0 * nu);
  return (std::cbrt(chi2 / nu) - (1 - c)) / std::sqrt(c);
}
// The standard normal's upper-tail p-value P(Z >= z) (of chi2_upper_z: the chi2's upper tail).
inline double normal_upper_p(double z) { return 0.5 * std::erfc(z / std::sqrt(2.0)); }
// ... and its two-sided one, P(|Z| >= |z|).
inline double normal_two_sided_p(double z) { return std::erfc(std::abs(z) / std::sqrt(2.0)); }

// The Wilson score interval of a proportion of k successes in n trials at the two-sided normal quantile z (1.96 for
// 95 %): the p with |k/n - p| <= z sqrt(p (1 - p) / n). Inside [0, 1] and never empty, unlike the Wald interval at
// k = 0 or n; {0, 1} when n = 0 (nothing is known).
inline std::pair<double, double> wilson_interval(int k, int n, double z) {
  if (n <= 0) return {0.0, 1.0};
  const double nn = n, p = static_cast<double>(k) / nn, z2 = z * z;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z / (1 + z2 / nn) * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn));
  // At k = 0 (k = n) the lower (upper) end is exactly 0 (1); rounding would leave it a few ulp inside.
  return {k <= 0 ? 0.0 : std::max(0.0, centre - half), k >= n ? 1.0 : std::min(1.0, centre + half)};
}

}  // namespace stiffscope::analysis
