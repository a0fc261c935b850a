// analysis/diagnosis/identifiability.cc - stage 3: the identifiability audit (diagnosis/identifiability.hpp).
#include "stiffscope/analysis/diagnosis/identifiability.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>

namespace stiffscope::analysis {
namespace {

// Orthonormal basis of a block's column space (rank by relative singular values; below `floor` nothing is seen).
Eigen::MatrixXd basis(const Eigen::MatrixXd& b, double floor = 1e-9) {
  if (b.cols() == 0) return b;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(b, Eigen::ComputeThinU);
  const auto& s = svd.singularValues();
  int rank = 0;
  for (int r = 0; r < s.size(); ++r)
    if (s(r) > 1e-6 * s(0) && s(r) > floor) ++rank;
  return svd.matrixU().leftCols(rank);
}

double cos_of_bases(const Eigen::MatrixXd& qa, const Eigen::MatrixXd& qb) {
  if (qa.cols() == 0 || qb.cols() == 0) return 0;
  Eigen::JacobiSVD<Eigen::MatrixXd> s2(qa.transpose() * qb);
  return std::min(1.0, s2.singularValues()(0));
}

std::string advice(const Candidate& a, const Candidate& b) {
  if (a.separation == b.separation) return a.separation;
  return a.name + ": " + a.separation + "; " + b.name + ": " + b.separation;
}

}  // namespace

double principal_cosine(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) { return cos_of_bases(basis(a), basis(b)); }

int Identifiability::index_of(int candidate) const {
  const auto it = std::find(candidates.begin(), candidates.end(), candidate);
  return it == candidates.end() ? -1 : static_cast<int>(it - candidates.begin());
}

bool Identifiability::is_insensitive(const std::string& name) const {
  return std::find(insensitive.begin(), insensitive.end(), name) != insensitive.end();
}

double Identifiability::cos(int ca, int cb) const {
  const int a = index_of(ca), b = index_of(cb);
  return a < 0 || b < 0 ? 0.0 : principal_cos(a, b);
}

Identifiability audit_identifiability(const CampaignModel& model, const std::vector<int>& set_in) {
  const CandidateTable& table = model.table();
  Identifiability a;
  a.candidates = set_in.empty() ? model.applicable_of({}) : set_in;
  const std::vector<int>& set = a.candidates;
  const int n = static_cast<int>(set.size());
  int cols = 0;
  for (int c : set) a.first_column.push_back(cols), cols += table[c].nparams();
  a.jacobian.resize(3 * static_cast<Eigen::Index>(model.size()), cols);
  for (int s = 0; s < n; ++s) {
    a.names.push_back(table[set[s]].name);
    a.jacobian.middleCols(a.first_column[s], table[set[s]].nparams()) = model.extension_jacobian({}, {}, set[s]);
  }
  // A sensitivity below 1e-9 of the whitened nominal prediction is numerical noise (a section property the ideal
  // mechanism does not load moves the wrist by ~1e-15 m): the plan does not see that candidate.
  const double floor = std::max(1e-9, 1e-9 * model.whiten(model.nominal()).norm());
  std::vector<Eigen::MatrixXd> q(n);
  for (int s = 0; s < n; ++s) {
    q[s] = basis(a.jacobian.middleCols(a.first_column[s], table[set[s]].nparams()), floor);
    if (q[s].cols() == 0) a.insensitive.push_back(a.names[s]);
  }
  // condition number of the column-normalised stack (eigenvalues of its Gram matrix)
  Eigen::MatrixXd jn = a.jacobian;
  for (int c = 0; c < jn.cols(); ++c) {
    const double nc = jn.col(c).norm();
    if (nc > 0) jn.col(c) /= nc;
  }
  if (cols > 0) {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(jn.transpose() * jn, Eigen::EigenvaluesOnly);
    const double lo = es.eigenvalues().minCoeff(), hi = es.eigenvalues().maxCoeff();
    a.condition_number = lo > 1e-14 * hi ? std::sqrt(hi / lo) : std::numeric_limits<double>::infinity();
  }
  a.condition_explained =
      !std::isfinite(a.condition_number)
          ? "some combination of candidates leaves every prediction unchanged - a candidate this plan does not see, an "
            "exactly confounded pair, or a group of candidates that together mimic another (listed below)"
      : a.condition_number > 1e3
          ? "the ratio of the largest to the smallest singular value of the column-normalised sensitivities; so large, some "
            "combination of candidates barely changes the predictions - the not-separable and closest pairs below are why"
          : "the ratio of the largest to the smallest singular value of the column-normalised sensitivities: every "
            "combination of candidates changes the predictions, the larger the number the weaker the weakest one";
  a.principal_cos = Eigen::MatrixXd::Identity(n, n);
  std::vector<Identifiability::Pair> all;
  for (int x = 0; x < n; ++x)
    for (int y = x + 1; y < n; ++y) {
      const double c = cos_of_bases(q[x], q[y]);
      a.principal_cos(x, y) = a.principal_cos(y, x) = c;
      Identifiability::Pair p{a.names[x], a.names[y], c, advice(table[set[x]], table[set[y]])};
      if (c > kNotSeparableCos) a.not_separable.push_back(p);
      else all.push_back(p);
    }
  std::sort(all.begin(), all.end(), [](const auto& l, const auto& r) { return l.cos > r.cos; });
  if (all.size() > 15) all.resize(15);
  a.closest = all;
  return a;
}

Identifiability audit_identifiability(const DiagnosisContext& ctx, const std::vector<int>& set) {
  check_candidate_set(ctx.table(), set, "audit_identifiability", false);
  const CampaignModel model(ctx);
  return audit_identifiability(model, set);
}

}  // namespace stiffscope::analysis
