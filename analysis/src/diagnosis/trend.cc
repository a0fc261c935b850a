// analysis/diagnosis/trend.cc - stage 6c: the workspace trend the final fit leaves (diagnosis/trend.hpp).
#include "stiffscope/analysis/diagnosis/trend.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <tuple>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/statistics.hpp"
#include "stiffscope/core/text.hpp"

namespace stiffscope::analysis {
namespace {
// An orthonormal basis of the column space of a (rank-revealing QR: pivots above rel x the largest).
Eigen::MatrixXd orthonormal_columns(const Eigen::MatrixXd& a, double rel) {
  if (a.cols() == 0) return Eigen::MatrixXd(a.rows(), 0);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  qr.setThreshold(rel);
  const Eigen::Index r = qr.rank();
  return qr.householderQ() * Eigen::MatrixXd::Identity(a.rows(), r);
}
}  // namespace

const char* trend_state_name(TrendState s) {
  return s == TrendState::NoTrend ? "no trend" : s == TrendState::TrendLeft ? "trend left" : "not tested";
}

namespace {

const char* kAx[3] = {"u1", "u2", "u3"};

// One class's trend on one axis: four columns (offset, u1, u2, u3) from first_col on.
struct Block {
  std::string where;
  std::vector<Eigen::Index> rows;
  int axis, nodes, first_col;
};

// The classes (load direction, level to a micronewton, branch, repetition) at kTrendMinNodes or more nodes, and per
// class and axis its offset and linear trend in the node coordinates as columns of `raw_cols`, centred and scaled per
// class (the basis is the same column space either way; this keeps it well conditioned).
std::vector<Block> trend_blocks(const CampaignModel& model, std::vector<Eigen::VectorXd>& raw_cols, int* n_classes) {
  const auto& ms = model.measurements();
  const Eigen::Index n = static_cast<Eigen::Index>(ms.size());
  std::map<std::tuple<std::string, long long, std::string, int>, std::vector<Eigen::Index>> classes;
  for (Eigen::Index i = 0; i < n; ++i)
    if (ms[i].load_level_n > 0)
      classes[{ms[i].direction, std::llround(ms[i].load_level_n * 1e6), ms[i].branch, ms[i].repetition}].push_back(i);
  std::vector<Block> blocks;
  for (const auto& [key, rows] : classes) {
    std::set<int> nodes;
    for (Eigen::Index i : rows) nodes.insert(model.node_of()[i]);
    if (static_cast<int>(nodes.size()) < kTrendMinNodes) continue;
    ++*n_classes;
    Vec3 mean = Vec3::Zero();
    for (Eigen::Index i : rows) mean += ms[i].node_m;
    mean /= static_cast<double>(rows.size());
    double spread = 0;
    for (Eigen::Index i : rows) spread = std::max(spread, (ms[i].node_m - mean).cwiseAbs().maxCoeff());
    if (!(spread > 0)) spread = 1;
    const std::string load = std::get<0>(key) + " " + core::general(std::get<1>(key) * 1e-6, 4) + " N" +
                             (std::get<2>(key) == "loading" ? "" : " (" + std::get<2>(key) + ")") +
                             (std::get<3>(key) == 0 ? "" : ", repetition " + std::to_string(std::get<3>(key) + 1));
    for (int a = 0; a < 3; ++a) {
      Block b{std::string(kAx[a]) + " displacement, load " + load, rows, a, static_cast<int>(nodes.size()),
              static_cast<int>(raw_cols.size())};
      bool any = false;
      for (int e = 0; e < 4; ++e) {
        Eigen::VectorXd v = Eigen::VectorXd::Zero(3 * n);
        for (Eigen::Index i : rows) {
          if (!component_known(ms[i], a)) continue;
          v[3 * i + a] = e == 0 ? 1.0 : (ms[i].node_m[e - 1] - mean[e - 1]) / spread;
          any = true;
        }
        raw_cols.push_back(v);
      }
      if (any) blocks.push_back(b);
      else raw_cols.resize(raw_cols.size() - 4);
    }
  }
  return blocks;
}

// Where the trend is largest: each block's own trend (its four whitened columns), and the change of its fitted plane
// across the class's nodes in the residual's own units (r: the residual, w: whitened).
TrendBlock largest_block(const CampaignModel& model, const std::vector<Block>& blocks, const Eigen::MatrixXd& raw,
                         const Eigen::MatrixXd& basis, const Eigen::VectorXd& w, const std::vector<Vec3>& r) {
  const auto& ms = model.measurements();
  TrendBlock largest;
  for (const Block& b : blocks) {
    const Eigen::MatrixXd ub = orthonormal_columns(basis.middleCols(b.first_col, 4), 1e-8);
    const double chi2 = (ub.transpose() * w).squaredNorm();
    if (chi2 <= largest.chi2) continue;
    Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(4, 4);  // dynamic size: the fixed 4 x 4 trips GCC 12's bounds warnings
    Eigen::VectorXd atb = Eigen::VectorXd::Zero(4), g(4);
    for (Eigen::Index i : b.rows) {
      if (!component_known(ms[i], b.axis)) continue;
      const double wt = 1.0 / ms[i].covariance(b.axis, b.axis);
      for (int e = 0; e < 4; ++e) g[e] = raw(3 * i + b.axis, b.first_col + e);
      ata += wt * g * g.transpose();
      atb += wt * r[static_cast<size_t>(i)][b.axis] * g;
    }
    const Eigen::VectorXd c = ata.completeOrthogonalDecomposition().solve(atb);
    double lo = 1e300, hi = -1e300;
    for (Eigen::Index i : b.rows) {
      double v = c[0];
      for (int e = 1; e < 4; ++e) v += c[e] * raw(3 * i + b.axis, b.first_col + e);
      lo = std::min(lo, v), hi = std::max(hi, v);
    }
    largest = TrendBlock{b.where, b.nodes, chi2, hi - lo};
  }
  return largest;
}

}  // namespace

WorkspaceTrend workspace_trend(const CampaignModel& model, const std::vector<int>& set, const std::vector<double>& params,
                               double alpha) {
  const Eigen::Index n = static_cast<Eigen::Index>(model.measurements().size());
  WorkspaceTrend out;
  out.alpha = alpha;
  out.test.test = "workspace_trend";
  out.test.where = "offset and linear trend in the node coordinates, per load direction, level, branch and repetition, per axis";
  std::vector<Eigen::VectorXd> raw_cols;
  const std::vector<Block> blocks = trend_blocks(model, raw_cols, &out.classes);
  if (blocks.empty()) {
    out.explanation = "not tested: no load direction and level was measured at " + std::to_string(kTrendMinNodes) + " or more nodes";
    return out;
  }
  Eigen::MatrixXd raw(3 * n, static_cast<Eigen::Index>(raw_cols.size()));
  for (size_t q = 0; q < raw_cols.size(); ++q) raw.col(static_cast<Eigen::Index>(q)) = raw_cols[q];
  const Eigen::MatrixXd basis = model.whiten_columns(raw);
  const std::vector<Vec3> pred = model.predict(set, params.empty() ? nullptr : params.data());
  const Eigen::VectorXd w = model.whitened_residual(pred);
  // Take the fitted directions out of the basis; what is left is the part of any trend the fit could not absorb.
  Eigen::MatrixXd left = basis;
  if (!params.empty()) {
    const Eigen::MatrixXd q = orthonormal_columns(model.jacobian(set, params), 1e-9);
    left -= q * (q.transpose() * basis);
  }
  const Eigen::MatrixXd u = orthonormal_columns(left, 1e-8);
  const int dof = static_cast<int>(u.cols());
  if (dof == 0) {
    out.explanation = "not tested: the fitted effects absorb every trend the classes could show";
    return out;
  }
  out.test.n = dof;
  out.test.expected = dof;
  out.test.statistic = (u.transpose() * w).squaredNorm();
  out.test.z = chi2_upper_z(out.test.statistic, dof);
  out.test.p_value = normal_upper_p(out.test.z);
  out.test.passed = out.test.p_value >= alpha;
  out.state = out.test.passed ? TrendState::NoTrend : TrendState::TrendLeft;
  out.largest = largest_block(model, blocks, raw, basis, w, model.residual(pred));
  out.finding = "trend chi2 " + core::fixed(out.test.statistic, 1) + " on " + std::to_string(dof) + " dof (p " +
                core::general(out.test.p_value, 2) + "); largest in the " + out.largest.where + ", " +
                core::general(out.largest.span_m * 1e6, 2) + " um across its " + std::to_string(out.largest.nodes) + " nodes";
  out.explanation = std::to_string(out.classes) + " load classes at " + std::to_string(kTrendMinNodes) + " or more nodes: " +
                    (out.test.passed ? "what the selected effects leave does not change across the workspace beyond the noise ("
                                     : "what the selected effects leave still changes across the workspace (") +
                    out.finding + ")";
  return out;
}

}  // namespace stiffscope::analysis
