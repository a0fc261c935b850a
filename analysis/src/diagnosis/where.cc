// analysis/diagnosis/where.cc - stage 2: where the gap is (diagnosis/where.hpp).
#include "stiffscope/analysis/diagnosis/where.hpp"

#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "stiffscope/analysis/diagnosis/fit.hpp"
#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::analysis {

std::vector<PlaneAxisRmse> rmse_table(const Campaign& c, const std::vector<Vec3>& res) {
  std::map<std::pair<std::string, int>, std::pair<double, int>> acc;
  for (size_t i = 0; i < res.size(); ++i) {
    const Measurement& x = c.measurements[i];
    const int axis = parse_direction(x.direction).first;
    auto& a = acc[{x.direction, plane_of(x.node_m)}];
    a.first += res[i][axis] * res[i][axis];
    a.second++;
  }
  std::vector<PlaneAxisRmse> out;
  for (const auto& [k, v] : acc) out.push_back({k.first, k.second, std::sqrt(v.first / v.second), v.second});
  return out;
}

Vec3 rmse_per_axis(const Campaign& c, const std::vector<Vec3>& res) {
  Vec3 out;
  for (int a = 0; a < 3; ++a) {
    double s = 0;
    int n = 0;
    for (size_t i = 0; i < res.size(); ++i)
      if (component_known(c.measurements[i], a)) s += res[i][a] * res[i][a], ++n;
    out[a] = n ? std::sqrt(s / n) : std::numeric_limits<double>::quiet_NaN();
  }
  return out;
}

double rmse_known(const Campaign& c, const std::vector<Vec3>& res) {
  double s = 0;
  int n = 0;
  for (size_t i = 0; i < res.size(); ++i)
    for (int a = 0; a < 3; ++a)
      if (component_known(c.measurements[i], a)) s += res[i][a] * res[i][a], ++n;
  return n ? std::sqrt(s / n) : 0;
}

std::vector<LoadSeries> load_dimension(const CampaignModel& model, const std::vector<Vec3>& residual) {
  const auto& ms = model.measurements();
  std::vector<LoadSeries> out;
  std::map<std::pair<int, int>, std::vector<size_t>> groups;
  for (size_t i = 0; i < ms.size(); ++i) groups[{model.node_of()[i], parse_direction(ms[i].direction).first}].push_back(i);
  for (const auto& [key, rows] : groups) {
    std::set<long> levels, pos_levels, neg_levels;
    for (size_t i : rows) {
      const double f = ms[i].load_n[key.second];
      levels.insert(std::lround(f * 1e4));
      (f > 0 ? pos_levels : neg_levels).insert(std::lround(f * 1e4));
    }
    if (levels.size() < 2) continue;
    LoadSeries ls;
    ls.node_m = model.nodes()[key.first];
    ls.axis = key.second;
    ls.n = static_cast<int>(rows.size());
    const bool both = !pos_levels.empty() && !neg_levels.empty();
    const bool curv = pos_levels.size() >= 3 || neg_levels.size() >= 3 || (both && levels.size() >= 4);
    ls.terms = {"slope_m_per_n"};
    if (both) ls.terms.push_back("step_m");
    if (levels.size() >= 3 || both) ls.terms.push_back("intercept_m");
    if (curv) ls.terms.push_back("curvature_m_per_n2");
    if (levels.size() < ls.terms.size()) ls.terms.resize(levels.size());
    // Hysteresis: unloading minus loading branch along the load (sign(F)) at a level both branches hold.
    {
      std::set<long> on_loading, on_unloading;
      for (size_t i : rows) (ms[i].branch == "unloading" ? on_unloading : on_loading).insert(std::lround(ms[i].load_n[key.second] * 1e4));
      bool shared = false;
      for (long l : on_unloading) shared = shared || on_loading.count(l);
      if (shared) ls.terms.push_back("hysteresis_m");
    }
    const int kk = static_cast<int>(ls.terms.size());
    Eigen::MatrixXd a(rows.size(), kk);
    Eigen::VectorXd b(rows.size());
    for (size_t r = 0; r < rows.size(); ++r) {
      const Measurement& x = ms[rows[r]];
      const double f = x.load_n[key.second], w = 1.0 / std::sqrt(x.covariance(key.second, key.second));
      const double sg = f > 0 ? 1.0 : -1.0;
      for (int c = 0; c < kk; ++c) {
        const std::string& t = ls.terms[c];
        a(r, c) = w * (t == "slope_m_per_n" ? f : t == "step_m" ? sg : t == "intercept_m" ? 1.0
                       : t == "hysteresis_m" ? (x.branch == "unloading" ? sg : 0.0) : f * f);
      }
      b[r] = w * residual[rows[r]][key.second];
    }
    const Eigen::MatrixXd ata = a.transpose() * a;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(ata);
    if (svd.singularValues()(kk - 1) < 1e-12 * svd.singularValues()(0)) continue;
    const Eigen::MatrixXd cov = ata.inverse();
    const Eigen::VectorXd x = cov * a.transpose() * b;
    for (int c = 0; c < kk; ++c) {
      ls.value.push_back(x[c]);
      ls.sigma.push_back(std::sqrt(cov(c, c)));
    }
    out.push_back(ls);
  }
  return out;
}

Where where_is_the_gap(const CampaignModel& model) {
  const Campaign& c = model.campaign();
  const auto& ms = model.measurements();
  Where w;
  w.residual_nominal = model.residual(model.nominal());
  w.rmse_nominal = rmse_table(c, w.residual_nominal);
  w.rmse_axis_nominal = rmse_per_axis(c, w.residual_nominal);
  w.rmse_nominal_m = rmse_known(c, w.residual_nominal);
  w.load_series = load_dimension(model, w.residual_nominal);
  // Correlation of the residual with coordinates, time since the reference and crank angles.
  Eigen::MatrixXd v(ms.size(), 7), r(ms.size(), 3);
  std::vector<std::array<double, 3>> theta(model.nodes().size());
  for (size_t k = 0; k < model.nodes().size(); ++k) {
    const DevicePose pose = inverse_kinematics(*model.context().device, model.nodes()[k]);
    for (int l = 0; l < 3; ++l) theta[k][l] = pose.legs[l].theta1;
  }
  for (size_t i = 0; i < ms.size(); ++i) {
    const auto& th = theta[model.node_of()[i]];
    v.row(i) << ms[i].node_m.x(), ms[i].node_m.y(), ms[i].node_m.z(), ms[i].seconds_since_reference(), th[0], th[1], th[2];
    r.row(i) = w.residual_nominal[i].transpose();
  }
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 7; ++b) {
      const Eigen::VectorXd x = r.col(a).array() - r.col(a).mean(), y = v.col(b).array() - v.col(b).mean();
      const double den = x.norm() * y.norm();
      w.residual_correlation(a, b) = den > 0 ? x.dot(y) / den : 0;
    }
  return w;
}

}  // namespace stiffscope::analysis
