// compensation/compensator.cc - the exact path: direct kinematics (eq 3.1), the pose's passive joints (eqs 3.14-3.22,
// analysis::inverse_kinematics after a reachability check of our own, so that it never throws), the model's 6x6
// stiffness at W_r (analysis: VJM eq 2.35 / 3.74 or SMA eqs 2.10-2.30; both allocation-free with fixed-size Eigen) and
// one fixed-size Cholesky solve.
#include "stiffscope/compensation/compensator.hpp"

#include <openssl/evp.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "stiffscope/compensation/compliance_map.hpp"
#include "vjm_evaluator.hpp"

namespace stiffscope::compensation {

namespace an = analysis;

std::string validity_text(std::uint32_t flags) {
  static const char* kNames[] = {"outside workspace", "unreachable", "near singularity", "force beyond identified range",
                                 "invalid input", "outside map"};
  std::string s;
  for (int i = 0; i < 6; ++i)
    if (flags & (1u << i)) {
      if (!s.empty()) s += ", ";
      s += kNames[i];
    }
  return s.empty() ? "valid" : s;
}

void CompensatorOptions::check() const {
  if (model != an::ModelKind::Vjm && model != an::ModelKind::Sma)
    throw std::invalid_argument("CompensatorOptions::model must be vjm or sma (the thesis's reduced VJM is for comparison only)");
  if (max_identified_force_n && !(std::isfinite(*max_identified_force_n) && *max_identified_force_n > 0))
    throw std::invalid_argument("CompensatorOptions::max_identified_force_n must be a finite force above 0 N");
  if (!(std::isfinite(near_singularity_rad) && near_singularity_rad >= 0 && near_singularity_rad < M_PI / 2))
    throw std::invalid_argument("CompensatorOptions::near_singularity_rad must be in [0, pi/2) rad");
  if (!clearance_m.allFinite() || clearance_m.minCoeff() < 0 || clearance_m.maxCoeff() > 1e-2)
    throw std::invalid_argument("CompensatorOptions::clearance_m must be three finite half-gaps in [0, 0.01] m");
  if (!(std::isfinite(clearance_breakaway_n) && clearance_breakaway_n > 0))
    throw std::invalid_argument("CompensatorOptions::clearance_breakaway_n must be a finite force above 0 N");
}

std::string sha256_hex(const void* data, std::size_t n) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (!EVP_Digest(data, n, md, &len, EVP_sha256(), nullptr)) return "";
  static const char* kHex = "0123456789abcdef";
  std::string hex;
  for (unsigned int i = 0; i < len; ++i) {
    hex += kHex[md[i] >> 4];
    hex += kHex[md[i] & 15];
  }
  return hex;
}

std::string file_sha256(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string bytes = ss.str();
  return sha256_hex(bytes.data(), bytes.size());
}

Compensator::Compensator(const an::DeviceModel& device, const CompensatorOptions& options)
    : device_(std::make_unique<an::DeviceModel>(device)), options_(options) {
  options_.check();
  joints_name_ = options_.joints.empty() ? (device.joint_sets.count("identified") ? "identified" : "thesis")
                                         : options_.joints;
  try {
    joints_ = device_->joint_set(joints_name_);
  } catch (const std::exception&) {
    throw std::invalid_argument(device.source + " has no joint set '" + joints_name_ + "' (CompensatorOptions::joints)");
  }
  device_sha256_ = file_sha256(device.source);
  vjm_ = std::make_unique<VjmEvaluator>(*device_, joints_);
  sin_limit_ = std::sin(device.geometry.crank_limit_rad);
  // 1e-9 inside analysis's refusal, so that inverse_kinematics never throws on a pose this lets through.
  cos_refuse_ = std::cos(device.geometry.singularity_margin_rad + 1e-9);
  cos_warn_ = std::cos(options_.near_singularity_rad);
  max_force_n_ = options_.max_identified_force_n.value_or(device.default_force_n);
  // The model must hold every direction at the home pose, or it cannot compensate anything.
  Mat6 c;
  Vec6 g;
  const double h = device.geometry.home_m;
  const std::uint32_t f = exact_compliance(Vec3(h, h, h), c, g);
  if (f & (kUnreachable | kInvalidInput))
    throw std::invalid_argument(device.source + ": the " + an::model_name(options_.model) + " model with joint set '" +
                                joints_name_ + "' is not stiff in every direction at the home pose");
}

Compensator Compensator::from_file(const std::string& device_path, const CompensatorOptions& options) {
  return Compensator(an::load_device(device_path), options);
}

Compensator::Compensator(Compensator&&) noexcept = default;
Compensator& Compensator::operator=(Compensator&&) noexcept = default;
Compensator::~Compensator() = default;

void Compensator::use_map(std::shared_ptr<const ComplianceMap> map) {
  if (!map) {
    map_.reset();
    return;
  }
  map->check_matches(*this);  // throws one sentence for a stale map
  map_ = std::move(map);
}

Vec3 Compensator::wrist_from_cranks(const std::array<double, 3>& th) const noexcept {
  const auto& g = device_->geometry;
  Vec3 w;
  for (int i = 0; i < 3; ++i) w[i] = g.s_m[i] + g.crank_length_m * std::sin(th[i]) - g.platform_offset_e_m;  // eq 3.1
  return w;
}

Vec3 Compensator::force_from_torques(const std::array<double, 3>& th, const Vec3& tau) const noexcept {
  Vec3 f;
  for (int i = 0; i < 3; ++i) f[i] = -tau[i] / (device_->geometry.crank_length_m * std::cos(th[i]));
  return f;
}

// The conditions under which analysis::inverse_kinematics would refuse the pose (the same expressions, eqs 3.3-3.22,
// with a margin of 1e-9 so that a rounding difference can never make it throw), the workspace box, the singularity
// warning, and each leg's joint angles for the VJM evaluator.
std::uint32_t Compensator::pose_flags(const Vec3& wrist, std::array<LegAngles, 3>* angles) const noexcept {
  const auto& g = device_->geometry;
  std::uint32_t flags = 0;
  const double tol = 1e-9;
  for (int i = 0; i < 3; ++i)
    if (wrist[i] < g.workspace_min_m - tol || wrist[i] > g.workspace_max_m + tol) flags |= kOutsideWorkspace;
  const double l = g.crank_length_m, l3 = device_->link3_length(), l4 = device_->link4_length();
  for (int leg = 0; leg < 3; ++leg) {
    const Vec3 q = an::leg_rotation(leg).transpose() * wrist;
    const double s1 = (q.x() + g.platform_offset_e_m - g.s_m[leg]) / l;
    if (!(std::abs(s1) <= sin_limit_ - tol)) return flags | kUnreachable;
    const double c1 = std::sqrt(1 - s1 * s1);  // theta_i1 in (-90, 90) deg (eq 3.5)
    const double wp_z = l * c1 + g.coupler_extension_m;
    const double dy = q.y() - g.p_m[leg], dz = q.z() - wp_z;
    const double d2 = dy * dy + dz * dz;
    const double c4 = (d2 - l3 * l3 - l4 * l4) / (2 * l3 * l4);  // eq 3.18
    if (!(std::abs(c4) <= 1 - tol)) return flags | kUnreachable;
    // The elbow's distance from straight or folded: min(|theta4|, pi - |theta4|) >= margin <=> |c4| <= cos(margin).
    if (!(std::abs(c4) <= cos_refuse_)) return flags | kUnreachable;
    if (std::abs(c4) > cos_warn_) flags |= kNearSingularity;
    if (angles) {  // eqs 3.19-3.22 without trigonometry: theta3 = atan2(dy, dz) - atan2(l4 s4, l3 + l4 c4)
      const double s4 = g.elbow_sign * std::sqrt(1 - c4 * c4), d = std::sqrt(d2);
      const double sa = dy / d, ca = dz / d, cp = (l3 + l4 * c4) / d, sp = l4 * s4 / d;  // |(l3 + l4 c4, l4 s4)| = d
      LegAngles& a = (*angles)[leg];
      a.s1 = s1;
      a.c1 = c1;
      a.s3 = sa * cp - ca * sp;
      a.c3 = ca * cp + sa * sp;
      a.s34 = a.s3 * c4 + a.c3 * s4;
      a.c34 = a.c3 * c4 - a.s3 * s4;
    }
  }
  return flags;
}

std::uint32_t Compensator::exact_compliance(const Vec3& wrist, Mat6& c, Vec6& gravity_twist) const noexcept {
  c.setZero();
  gravity_twist.setZero();
  if (!wrist.allFinite()) return kInvalidInput;
  std::array<LegAngles, 3> angles;
  const std::uint32_t flags = pose_flags(wrist, &angles);
  if (flags & kUnreachable) return flags;
  Mat6 k;
  std::optional<an::DevicePose> pose;
  if (options_.model == an::ModelKind::Vjm) {
    if (!vjm_->stiffness(wrist, angles, k)) return flags | kUnreachable;
  } else {
    pose = an::inverse_kinematics(*device_, wrist);
    k = an::wrist_stiffness(options_.model, *device_, *pose, joints_);
  }
  if (!VjmEvaluator::invert_spd(k, c)) return flags | kUnreachable;
  c = 0.5 * (c + c.transpose());
  if (options_.include_gravity) {
    if (!pose) pose = an::inverse_kinematics(*device_, wrist);
    gravity_twist = c * an::sma_gravity_wrench(*device_, *pose, joints_);
  }
  return flags;
}

Compensation Compensator::start(const std::array<double, 3>& th, const Vec6& wrench) const noexcept {
  Compensation r;
  r.stages = kStageInputs;
  r.gravity_included = options_.include_gravity;
  r.wrench = wrench;
  if (!std::isfinite(th[0] + th[1] + th[2]) || !wrench.allFinite()) {
    r.flags = kInvalidInput;
    return r;
  }
  r.wrist_m = wrist_from_cranks(th);
  r.corrected_wrist_m = r.wrist_m;
  if (wrench.head<3>().norm() > max_force_n_) r.flags |= kForceBeyondRange;
  return r;
}

void Compensator::finish(Compensation& r, const Mat6& c, const Vec6& gravity_twist) const noexcept {
  r.stages |= kStageSolve;
  r.displacement = c * r.wrench;
  if (options_.include_gravity) {
    r.stages |= kStageGravity;
    r.displacement += gravity_twist;
  }
  if (options_.clearance_m.maxCoeff() > 0) {  // construction-time choice: the same for every call
    r.stages |= kStageClearance;
    for (int a = 0; a < 3; ++a)
      r.displacement[a] += options_.clearance_m[a] * std::tanh(r.wrench[a] / options_.clearance_breakaway_n);
  }
  r.corrected_wrist_m = r.wrist_m + r.displacement.head<3>();
}

Compensation Compensator::compensate_exact(const std::array<double, 3>& th, const Vec6& wrench) const noexcept {
  Compensation r = start(th, wrench);
  if (r.flags & kInvalidInput) return r;
  Mat6 c;
  Vec6 g;
  r.stages |= kStageKinematics | kStageModel;
  r.flags |= exact_compliance(r.wrist_m, c, g);
  if (r.flags & (kUnreachable | kInvalidInput)) return r;
  finish(r, c, g);
  return r;
}

Compensation Compensator::compensate_map(const std::array<double, 3>& th, const Vec6& wrench) const noexcept {
  Compensation r = start(th, wrench);
  r.from_map = true;
  if (r.flags & kInvalidInput) return r;
  if (!map_) {
    r.flags |= kOutsideMap | kUnreachable;
    return r;
  }
  r.stages |= kStageMap;
  Mat6 c;
  Vec6 g;
  r.flags |= map_->lookup(th, options_.near_singularity_rad, c, g);
  finish(r, c, g);
  return r;
}

Compensation Compensator::compensate(const std::array<double, 3>& th, const Vec6& wrench) const noexcept {
  return map_ ? compensate_map(th, wrench) : compensate_exact(th, wrench);
}

Compensation Compensator::compensate_torques(const std::array<double, 3>& th, const Vec3& tau) const noexcept {
  Vec6 w = Vec6::Zero();
  w.head<3>() = force_from_torques(th, tau);
  return compensate(th, w);
}

}  // namespace stiffscope::compensation
