// analysis/diagnosis/linearity.cc - stage 6b: the load dependence the final fit leaves (diagnosis/linearity.hpp).
#include "stiffscope/analysis/diagnosis/linearity.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/statistics.hpp"
#include "stiffscope/core/text.hpp"

namespace stiffscope::analysis {
const char* linearity_state_name(LinearityState s) {
  return s == LinearityState::AsModelled ? "as modelled" : s == LinearityState::NotAsModelled ? "not as modelled" : "not tested";
}

LoadLinearity load_linearity(const CampaignModel& model, const std::vector<Vec3>& pred, double alpha) {
  const auto& ms = model.measurements();
  LoadLinearity out;
  out.alpha_family = alpha;
  // The series: node, direction, branch, repetition.
  std::map<std::tuple<int, std::string, std::string, int>, std::vector<size_t>> groups;
  for (size_t i = 0; i < ms.size(); ++i) groups[{model.node_of()[i], ms[i].direction, ms[i].branch, ms[i].repetition}].push_back(i);
  double sw = 0, swg = 0, chi2 = 0;
  for (const auto& [key, rows] : groups) {
    const auto [axis, sign] = parse_direction(std::get<1>(key));
    double f_top = 0, f_low = 1e300;
    for (size_t i : rows)
      if (component_known(ms[i], axis) && ms[i].load_level_n > 0)
        f_top = std::max(f_top, ms[i].load_level_n), f_low = std::min(f_low, ms[i].load_level_n);
    if (!(f_top > 0) || f_top - f_low < 1e-6 * f_top) continue;  // one level: no curvature to see
    // Weighted least squares r = beta f + gamma h, h = f (f / f_top)^2, along the load.
    Eigen::Matrix2d a = Eigen::Matrix2d::Zero();
    Eigen::Vector2d b = Eigen::Vector2d::Zero();
    for (size_t i : rows) {
      const Measurement& x = ms[i];
      if (!component_known(x, axis) || !(x.load_level_n > 0)) continue;
      const double f = x.load_level_n, h = f * (f / f_top) * (f / f_top), w = 1.0 / x.covariance(axis, axis);
      const double r = sign * (x.displacement_m[axis] - pred[i][axis]);
      const Eigen::Vector2d g(f, h);
      a += w * g * g.transpose();
      b += w * r * g;
    }
    if (std::abs(a.determinant()) <= 1e-12 * a.squaredNorm()) continue;
    const Eigen::Matrix2d ai = a.inverse();
    const double gamma = (ai * b)[1], var = ai(1, 1);
    if (!(var > 0)) continue;
    ++out.series;
    sw += 1 / var;
    swg += gamma / var;
    chi2 += gamma * gamma / var;
  }
  if (out.series == 0) {
    out.explanation = "not tested: no node and direction was measured at two or more load levels";
    return out;
  }
  out.pooled_gamma_m_per_n = swg / sw;
  out.pooled_sigma_m_per_n = 1 / std::sqrt(sw);
  WhitenessTest pooled;
  pooled.test = "pooled_curvature";
  pooled.where = "every series, along the load";
  pooled.n = out.series;
  pooled.statistic = out.pooled_gamma_m_per_n;
  pooled.z = out.pooled_gamma_m_per_n / out.pooled_sigma_m_per_n;
  pooled.p_value = normal_two_sided_p(pooled.z);
  out.tests.push_back(pooled);
  if (out.series >= 3) {
    WhitenessTest c;
    c.test = "chi2_curvature";
    c.where = pooled.where;
    c.n = out.series;
    c.statistic = chi2;
    c.expected = out.series;
    c.z = chi2_upper_z(chi2, out.series);
    c.p_value = normal_upper_p(c.z);
    out.tests.push_back(c);
  }
  out.alpha_each = alpha / static_cast<double>(out.tests.size());
  bool ok = true;
  for (auto& t : out.tests) ok = ok && (t.passed = t.p_value >= out.alpha_each);
  out.state = ok ? LinearityState::AsModelled : LinearityState::NotAsModelled;
  out.finding = "pooled curvature z = " + core::fixed(pooled.z, 2);
  if (!ok)
    out.finding += out.pooled_gamma_m_per_n > 0 ? ", softening: the larger load gives proportionally more displacement"
                                                : ", stiffening, or a dead zone: the larger load gives proportionally less";
  out.explanation = std::to_string(out.series) + " series at two or more load levels: " +
                    (ok ? "the load dependence left is consistent with the noise (" : "the selected effects leave a load dependence along the load (") +
                    out.finding + ")";
  return out;
}

}  // namespace stiffscope::analysis
