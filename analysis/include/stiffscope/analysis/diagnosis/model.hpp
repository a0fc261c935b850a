// analysis/diagnosis/model.hpp - the per-campaign precomputation every diagnosis stage shares (built once, reused by
// diagnose, identify, the blind test and the design help): the campaign's nodes, the nominal 6x6 compliance at each,
// the whitening of each group of correlated measurements, the nominal prediction, and the candidates the campaign
// can carry (drift only with time stamps; per-leg effects not in the thesis's reduced VJM).
#pragma once
#include <map>
#include <mutex>
#include <vector>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/candidates.hpp"
#include "stiffscope/analysis/twin.hpp"

namespace stiffscope::analysis {

struct DiagnosisContext {
  ModelKind kind = ModelKind::Vjm;
  const DeviceModel* device = nullptr;
  JointSet joints{};
  const Campaign* campaign = nullptr;
  const CandidateTable* candidates = nullptr;  // nullptr: candidate_library()
  const CandidateTable& table() const { return candidates ? *candidates : candidate_library(); }
};

// A component flagged unknown (Measurement::unknown_axis, e.g. the off-load axes of the thesis values) is not measured:
// RMSE figures, residual counts and the whiteness tests leave it out. A large sigma is a sigma, not "unknown".
bool component_known(const Measurement& x, int axis);

class CampaignModel {
 public:
  explicit CampaignModel(const DiagnosisContext& ctx);
  CampaignModel(const CampaignModel&) = delete;
  CampaignModel& operator=(const CampaignModel&) = delete;

  const DiagnosisContext& context() const { return ctx_; }
  const Campaign& campaign() const { return *ctx_.campaign; }
  const std::vector<Measurement>& measurements() const { return ctx_.campaign->measurements; }
  const CandidateTable& table() const { return ctx_.table(); }
  size_t size() const { return ctx_.campaign->measurements.size(); }
  const std::vector<Vec3>& nodes() const { return nodes_; }
  const std::vector<int>& node_of() const { return node_of_; }  // per measurement, index into nodes()
  const std::vector<std::vector<int>>& groups() const { return groups_; }  // correlated measurements
  StatementContext statement_context() const;

  int nparams(const std::vector<int>& set) const;
  // Whether the campaign and model can carry the candidate at all (drift needs time stamps; per-leg effects need
  // vjm or sma).
  bool applicable(int candidate) const;
  // Every applicable candidate of `indices` (the selection pool when empty).
  std::vector<int> applicable_of(const std::vector<int>& indices) const;

  // The predicted displacement (m) of every measurement with the candidates of `set` at parameters p (fitted units,
  // stacked in set order; nullptr for an empty set). Friction walks the load path in capture order.
  std::vector<Vec3> predict(const std::vector<int>& set, const double* p) const;
  const std::vector<Vec3>& nominal() const { return nominal_; }
  std::vector<Vec3> residual(const std::vector<Vec3>& pred) const;  // measured - predicted

  // The whitened stack (3 per measurement, in measurement order) of per-measurement vectors: per group of
  // correlated measurements, L^-1 v with L L^T their joint translation covariance. Measurements outside `mask`
  // give zeros and leave their group's covariance (its Cholesky is recomputed for the rest).
  Eigen::VectorXd whiten(const std::vector<Vec3>& v, const std::vector<bool>& mask = {}) const;
  Eigen::VectorXd whitened_residual(const std::vector<Vec3>& pred, const std::vector<bool>& mask = {}) const {
    return whiten(residual(pred), mask);
  }
  double chi2(const std::vector<Vec3>& pred, const std::vector<bool>& mask = {}) const {
    return whitened_residual(pred, mask).squaredNorm();
  }
  // d(prediction)/dp (3 rows per measurement, m per fitted unit; one column per parameter of `set`) at p, by
  // central differences of 1e-3 fitted units; its whitened form (zero outside mask).
  Eigen::MatrixXd raw_jacobian(const std::vector<int>& set, const std::vector<double>& p) const;
  Eigen::MatrixXd whiten_columns(const Eigen::MatrixXd& raw, const std::vector<bool>& mask = {}) const;
  Eigen::MatrixXd jacobian(const std::vector<int>& set, const std::vector<double>& p, const std::vector<bool>& mask = {}) const {
    return whiten_columns(raw_jacobian(set, p), mask);
  }
  // The columns of `extra`'s parameters (each at 0) on top of `set` at p (for screening additions).
  Eigen::MatrixXd extension_jacobian(const std::vector<int>& set, const std::vector<double>& p, int extra) const;

  // Known components (component_known) of the measurements in mask (all when empty).
  int known_components(const std::vector<bool>& mask = {}) const;

 private:
  const std::vector<JointGapResponse>& nominal_gap(const JointGap& g) const;
  Eigen::MatrixXd group_whitening(const std::vector<int>& members) const;

  DiagnosisContext ctx_;
  std::vector<Vec3> nodes_;
  std::vector<int> node_of_;
  std::vector<Mat6> c_nominal_;  // nominal 6x6 compliance per node at W_r
  Vec3 base_point_ = Vec3::Zero();
  std::vector<std::vector<int>> groups_;
  std::vector<Eigen::MatrixXd> linv_;
  std::vector<Vec3> nominal_;
  // The nominal model's response of one joint gap at every node (independent of the gap's size), on first use.
  mutable std::mutex gap_mutex_;
  mutable std::map<std::array<int, 4>, std::vector<JointGapResponse>> gap_cache_;
};

}  // namespace stiffscope::analysis
