// analysis/diagnosis/model.cc - the per-campaign precomputation (diagnosis/model.hpp).
#include "stiffscope/analysis/diagnosis/model.hpp"

#include <Eigen/Cholesky>

namespace stiffscope::analysis {

// Not measured is its own state (Measurement::unknown_axis), not a large sigma: a 1 mm sigma is a sigma.
bool component_known(const Measurement& x, int axis) { return !x.unknown_axis[axis]; }

CampaignModel::CampaignModel(const DiagnosisContext& ctx) : ctx_(ctx) {
  const Campaign& c = *ctx_.campaign;
  for (const Measurement& x : c.measurements) {
    int id = -1;
    for (size_t i = 0; i < nodes_.size(); ++i)
      if ((nodes_[i] - x.node_m).norm() < 1e-9) id = static_cast<int>(i);
    if (id < 0) {
      id = static_cast<int>(nodes_.size());
      nodes_.push_back(x.node_m);
    }
    node_of_.push_back(id);
  }
  groups_ = correlated_groups(c);
  for (const auto& g : groups_) linv_.push_back(group_whitening(g));
  const Effects none;
  for (const Vec3& n : nodes_) c_nominal_.push_back(device_compliance6(ctx_.kind, *ctx_.device, ctx_.joints, none, n));
  base_point_ = base_reference_point(*ctx_.device);
  nominal_ = predict({}, nullptr);
}

StatementContext CampaignModel::statement_context() const {
  StatementContext s;
  s.device = ctx_.device;
  s.joints = ctx_.joints;
  const auto it = ctx_.device->joint_sets.find("thesis");
  s.thesis_joints = it != ctx_.device->joint_sets.end() && it->second == ctx_.joints;
  return s;
}

int CampaignModel::known_components(const std::vector<bool>& mask) const {
  int n = 0;
  for (size_t i = 0; i < size(); ++i)
    if (mask.empty() || mask[i])
      for (int a = 0; a < 3; ++a) n += component_known(measurements()[i], a);
  return n;
}

int CampaignModel::nparams(const std::vector<int>& set) const {
  int k = 0;
  for (int c : set) k += table()[c].nparams();
  return k;
}

bool CampaignModel::applicable(int candidate) const {
  const Candidate& c = table()[candidate];
  if (c.needs_time && !ctx_.campaign->has_time()) return false;
  if (c.needs_per_leg_model && ctx_.kind == ModelKind::VjmThesis) return false;
  return true;
}

std::vector<int> CampaignModel::applicable_of(const std::vector<int>& indices) const {
  const std::vector<int> from = indices.empty() ? table().selection_pool() : indices;
  std::vector<int> out;
  for (int c : from)
    if (applicable(c)) out.push_back(c);
  return out;
}

const std::vector<JointGapResponse>& CampaignModel::nominal_gap(const JointGap& g) const {
  const std::lock_guard<std::mutex> lock(gap_mutex_);
  auto& v = gap_cache_[{g.joint, g.dof, g.leg, g.preloaded ? 1 : 0}];
  if (v.empty()) {
    Effects one;
    one.joint_gaps = {g};
    for (const Vec3& n : nodes_)
      v.push_back(ctx_.kind == ModelKind::VjmThesis ? JointGapResponse{}
                                                    : node_response(ctx_.kind, *ctx_.device, ctx_.joints, one, n).gaps[0]);
  }
  return v;
}

std::vector<Vec3> CampaignModel::predict(const std::vector<int>& set, const double* p) const {
  Effects e;
  bool structural = false;
  int o = 0;
  for (int ci : set) {
    const Candidate& c = table()[ci];
    c.apply(p + o, e);
    o += c.nparams();
    structural = structural || c.structural;
  }
  const auto& ms = measurements();
  std::vector<Mat6> cn(nodes_.size());
  if (structural) {
    const DeviceModel dm = apply_modulus(*ctx_.device, e.modulus_scale);
    for (size_t i = 0; i < nodes_.size(); ++i) cn[i] = device_compliance6(ctx_.kind, dm, ctx_.joints, e, nodes_[i]);
  } else {
    for (size_t i = 0; i < nodes_.size(); ++i) cn[i] = c_nominal_[i] * e.compliance_scale;
  }
  if ((e.base_compliance.array() != 0).any())
    for (size_t i = 0; i < nodes_.size(); ++i)
      cn[i] = with_base_spring(cn[i], e, true_node(*ctx_.device, nodes_[i], e) - base_point_);
  std::vector<Vec3> phi(ms.size(), Vec3::Zero());
  if ((e.friction_n.array() != 0).any()) {  // friction depends on the load path: walk it in capture order
    std::vector<LoadStep> path;
    path.reserve(ms.size());
    for (size_t i = 0; i < ms.size(); ++i)
      path.push_back({ms[i].node_m, ms[i].direction, ms[i].load_n, ms[i].capture_index, cn[node_of_[i]].topLeftCorner<3, 3>(),
                      ms[i].reference_capture});
    phi = friction_forces(path, e);
  }
  // Joint gaps use the nominal model's response even beside stiffness candidates: exact for the braked-actuator
  // gaps of the library (beta = 1, their step is kinematic), except for the pose change of an encoder offset.
  const bool nonlinear = !e.joint_gaps.empty() || e.gravity_preload;
  std::vector<NodeResponse> nr(nonlinear ? nodes_.size() : 0);
  for (const JointGap& g : e.joint_gaps) {
    const auto& resp = nominal_gap(g);
    for (size_t i = 0; i < nodes_.size(); ++i) nr[i].gaps.push_back(resp[i]);
  }
  std::vector<Vec3> out;
  out.reserve(ms.size());
  for (size_t i = 0; i < ms.size(); ++i)
    out.push_back(twin_displacement_from_compliance(cn[node_of_[i]], e, ms[i].load_n, ms[i].seconds_since_reference(), phi[i],
                                                    nonlinear ? &nr[node_of_[i]] : nullptr, ms[i].node_m));
  return out;
}

std::vector<Vec3> CampaignModel::residual(const std::vector<Vec3>& pred) const {
  std::vector<Vec3> r(pred.size());
  for (size_t i = 0; i < pred.size(); ++i) r[i] = measurements()[i].displacement_m - pred[i];
  return r;
}

Eigen::MatrixXd CampaignModel::group_whitening(const std::vector<int>& members) const {
  // L^-1 of the measured components' joint covariance, as a (3 m) x (3 m) matrix with zero rows and columns for the
  // unmeasured ones (Measurement::unknown_axis): they carry no information.
  const Eigen::MatrixXd cov = joint_covariance(campaign(), members, false);
  std::vector<int> k;
  for (size_t m = 0; m < members.size(); ++m)
    for (int a = 0; a < 3; ++a)
      if (!measurements()[members[m]].unknown_axis[a]) k.push_back(static_cast<int>(3 * m + a));
  const int n = static_cast<int>(k.size());
  Eigen::MatrixXd sub(n, n);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) sub(r, c) = cov(k[r], k[c]);
  const Eigen::LLT<Eigen::MatrixXd> llt(sub);
  const Eigen::MatrixXd w = llt.matrixL().solve(Eigen::MatrixXd::Identity(n, n));
  Eigen::MatrixXd full = Eigen::MatrixXd::Zero(cov.rows(), cov.cols());
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c) full(k[r], k[c]) = w(r, c);
  return full;
}

Eigen::VectorXd CampaignModel::whiten(const std::vector<Vec3>& v, const std::vector<bool>& mask) const {
  Eigen::VectorXd out = Eigen::VectorXd::Zero(3 * static_cast<Eigen::Index>(v.size()));
  std::vector<int> in;
  for (size_t g = 0; g < groups_.size(); ++g) {
    in.clear();
    for (int i : groups_[g])
      if (mask.empty() || mask[i]) in.push_back(i);
    if (in.empty()) continue;
    if (in.size() == 1 && groups_[g].size() == 1) {  // the common case: one measurement
      out.segment<3>(3 * in[0]) = linv_[g].topLeftCorner<3, 3>() * v[in[0]];
      continue;
    }
    Eigen::VectorXd r(3 * in.size());
    for (size_t k = 0; k < in.size(); ++k) r.segment<3>(3 * k) = v[in[k]];
    const Eigen::VectorXd w = in.size() == groups_[g].size() ? Eigen::VectorXd(linv_[g] * r) : Eigen::VectorXd(group_whitening(in) * r);
    for (size_t k = 0; k < in.size(); ++k) out.segment<3>(3 * in[k]) = w.segment<3>(3 * k);
  }
  return out;
}

Eigen::MatrixXd CampaignModel::raw_jacobian(const std::vector<int>& set, const std::vector<double>& p) const {
  const int k = static_cast<int>(p.size());
  Eigen::MatrixXd j(3 * static_cast<Eigen::Index>(size()), k);
  const double h = 1e-3;
  for (int q = 0; q < k; ++q) {
    std::vector<double> a = p, b = p;
    a[q] += h;
    b[q] -= h;
    const auto pa = predict(set, a.data()), pb = predict(set, b.data());
    for (size_t i = 0; i < size(); ++i) j.block<3, 1>(3 * i, q) = (pa[i] - pb[i]) / (2 * h);
  }
  return j;
}

Eigen::MatrixXd CampaignModel::whiten_columns(const Eigen::MatrixXd& raw, const std::vector<bool>& mask) const {
  Eigen::MatrixXd w(raw.rows(), raw.cols());
  std::vector<Vec3> v(size());
  for (Eigen::Index q = 0; q < raw.cols(); ++q) {
    for (size_t i = 0; i < size(); ++i) v[i] = raw.block<3, 1>(3 * i, q);
    w.col(q) = whiten(v, mask);
  }
  return w;
}

Eigen::MatrixXd CampaignModel::extension_jacobian(const std::vector<int>& set, const std::vector<double>& p, int extra) const {
  std::vector<int> s = set;
  s.push_back(extra);
  std::vector<double> q = p;
  const int k = table()[extra].nparams();
  q.resize(p.size() + k, 0.0);
  const int n0 = static_cast<int>(p.size());
  Eigen::MatrixXd j(3 * static_cast<Eigen::Index>(size()), k);
  const double h = 1e-3;
  std::vector<Vec3> dp(size());
  for (int c = 0; c < k; ++c) {
    std::vector<double> a = q, b = q;
    a[n0 + c] += h;
    b[n0 + c] -= h;
    const auto pa = predict(s, a.data()), pb = predict(s, b.data());
    for (size_t i = 0; i < size(); ++i) dp[i] = (pa[i] - pb[i]) / (2 * h);
    j.col(c) = whiten(dp);
  }
  return j;
}

}  // namespace stiffscope::analysis
