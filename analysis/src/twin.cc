// analysis/twin.cc - effects and the campaign simulator (twin.hpp, EFFECTS.md).
#include "stiffscope/analysis/twin.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace stiffscope::analysis {
namespace {

Mat3 rotvec(const Vec3& v) {
  const double a = v.norm();
  if (a == 0) return Mat3::Identity();
  return Eigen::AngleAxisd(a, v / a).toRotationMatrix();
}

Vec3 vec3(const YAML::Node& n, const std::string& path, const std::string& field) {
  try {
    const auto v = n.as<std::vector<double>>();
    if (v.size() != 3) throw std::runtime_error(path + ": field '" + field + "' needs three numbers");
    Vec3 r(v[0], v[1], v[2]);
    if (!r.allFinite()) throw std::runtime_error(path + ": field '" + field + "' holds a non-finite number");
    return r;
  } catch (const YAML::Exception&) {
    throw std::runtime_error(path + ": field '" + field + "' must be a list of three numbers");
  }
}

double scalar(const YAML::Node& n, const std::string& path, const std::string& field) {
  try {
    const double v = n.as<double>();
    if (!std::isfinite(v)) throw std::runtime_error(path + ": field '" + field + "' is not finite");
    return v;
  } catch (const YAML::Exception&) {
    throw std::runtime_error(path + ": field '" + field + "' must be a number");
  }
}

const char* kDofName[6] = {"tx", "ty", "tz", "rx", "ry", "rz"};

// joint: j1..j7, dof: tx..rz, leg: 1..3 (omitted = all) of one entry of a joint list `field`.
void joint_dof_leg(const YAML::Node& js, const std::string& path, const std::string& field, int& joint, int& dof,
                   int& leg) {
  const std::string j = js["joint"] ? js["joint"].as<std::string>() : "";
  if (j.size() != 2 || j[0] != 'j' || j[1] < '1' || j[1] > '7')
    throw std::runtime_error(path + ": field '" + field + ".joint' must be j1..j7");
  joint = j[1] - '1';
  const std::string d = js["dof"] ? js["dof"].as<std::string>() : "";
  dof = -1;
  for (int q = 0; q < 6; ++q)
    if (d == kDofName[q]) dof = q;
  if (dof < 0) throw std::runtime_error(path + ": field '" + field + ".dof' must be one of tx ty tz rx ry rz");
  leg = js["leg"] ? js["leg"].as<int>() - 1 : -1;
  if (leg < -1 || leg > 2) throw std::runtime_error(path + ": field '" + field + ".leg' must be 1, 2 or 3");
}

}  // namespace

Effects load_effects(const std::string& path) {
  YAML::Node r;
  try {
    r = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(path + ": cannot open the effects file");
  } catch (const YAML::Exception& ex) {
    throw std::runtime_error(path + ": not valid YAML (line " + std::to_string(ex.mark.line + 1) + ", column " +
                             std::to_string(ex.mark.column + 1) + ")");
  }
  Effects e;
  if (!r || r.IsNull()) return e;
  if (!r.IsMap()) throw std::runtime_error(path + ": must be a map of effects");
  for (const auto& kv : r) {
    const std::string k = kv.first.as<std::string>();
    const YAML::Node& v = kv.second;
    if (k == "joint_stiffness") {
      if (!v.IsSequence()) throw std::runtime_error(path + ": field 'joint_stiffness' must be a list");
      for (const auto& js : v) {
        JointScale s;
        joint_dof_leg(js, path, k, s.joint, s.dof, s.leg);
        s.scale = scalar(js["scale"], path, "joint_stiffness.scale");
        if (!(s.scale > 0)) throw std::runtime_error(path + ": field 'joint_stiffness.scale' must be positive");
        e.joint_scales.push_back(s);
      }
    } else if (k == "modulus_scale") {
      e.modulus_scale = scalar(v, path, k);
      if (!(e.modulus_scale > 0.1 && e.modulus_scale < 10)) throw std::runtime_error(path + ": field 'modulus_scale' must be within 0.1-10");
    } else if (k == "compliance_scale") {
      e.compliance_scale = scalar(v, path, k);
      if (!(e.compliance_scale > 0.1 && e.compliance_scale < 10)) throw std::runtime_error(path + ": field 'compliance_scale' must be within 0.1-10");
    } else if (k == "base_compliance_mm_per_n") {  // the translational diagonal of the base spring
      const Vec3 c = vec3(v, path, k) * 1e-3;
      if (c.minCoeff() < 0) throw std::runtime_error(path + ": field '" + k + "' must not be negative");
      e.base_compliance.diagonal().head<3>() += c;
    } else if (k == "camera_scale") {
      e.camera_scale = scalar(v, path, k);
      if (!(e.camera_scale > 0.5 && e.camera_scale < 2)) throw std::runtime_error(path + ": field 'camera_scale' must be within 0.5-2");
    } else if (k == "camera_rotation_mrad") {
      e.camera_rotation_rad = vec3(v, path, k) * 1e-3;
    } else if (k == "load_tilt_mrad") {
      e.load_tilt_rad = vec3(v, path, k) * 1e-3;
    } else if (k == "clearance_mm") {
      e.clearance_m = vec3(v, path, k) * 1e-3;
      if (e.clearance_m.minCoeff() < 0) throw std::runtime_error(path + ": field 'clearance_mm' must not be negative");
    } else if (k == "clearance_breakaway_n") {
      e.clearance_breakaway_n = scalar(v, path, k);
      if (!(e.clearance_breakaway_n > 0)) throw std::runtime_error(path + ": field '" + k + "' must be positive");
    } else if (k == "clearance_contact_n_per_mm") {
      e.clearance_contact_n_per_m = scalar(v, path, k) * 1e3;
      if (!(e.clearance_contact_n_per_m > 0)) throw std::runtime_error(path + ": field '" + k + "' must be positive");
    } else if (k == "encoder_mrad") {
      e.encoder_rad = vec3(v, path, k) * 1e-3;
    } else if (k == "drift_mm_per_capture") {
      e.drift_m_per_capture = vec3(v, path, k) * 1e-3;
    } else if (k == "friction_n") {
      e.friction_n = vec3(v, path, k);
      if (e.friction_n.minCoeff() < 0) throw std::runtime_error(path + ": field 'friction_n' must not be negative");
      if (e.friction_n.maxCoeff() > 100)
        throw std::runtime_error(path + ": field 'friction_n' exceeds 100 N: the units cannot be right (N expected)");
    } else if (k == "noise_sigma_mm") {
      e.noise_sigma_m = scalar(v, path, k) * 1e-3;
      if (!(e.noise_sigma_m > 0 && e.noise_sigma_m < 1e-3))
        throw std::runtime_error(path + ": field 'noise_sigma_mm' must be positive and below 1 mm");
    // ---- non-linear effects: joint dead zones, gravity preload ----
    } else if (k == "joint_gaps") {
      if (!v.IsSequence()) throw std::runtime_error(path + ": field 'joint_gaps' must be a list");
      for (const auto& js : v) {
        JointGap g;
        joint_dof_leg(js, path, k, g.joint, g.dof, g.leg);
        if (g.leg < 0) throw std::runtime_error(path + ": field 'joint_gaps.leg' must be given (1, 2 or 3)");
        const bool rot = g.dof >= 3;
        const std::string unit = rot ? "half_gap_mrad" : "half_gap_mm";
        if (!js[unit]) throw std::runtime_error(path + ": field 'joint_gaps." + unit + "' must be given for dof " + kDofName[g.dof]);
        g.half_gap = scalar(js[unit], path, "joint_gaps." + unit) * 1e-3;
        if (g.half_gap < 0) throw std::runtime_error(path + ": field 'joint_gaps." + unit + "' must not be negative");
        e.joint_gaps.push_back(g);
      }
    } else if (k == "gravity_preload") {
      try {
        e.gravity_preload = v.as<bool>();
      } catch (const YAML::Exception&) {
        throw std::runtime_error(path + ": field 'gravity_preload' must be true or false");
      }
    } else if (k == "preload_mass_scale") {
      e.preload_mass_scale = scalar(v, path, k);
      if (!(e.preload_mass_scale >= 0 && e.preload_mass_scale <= 10))
        throw std::runtime_error(path + ": field 'preload_mass_scale' must be within 0-10");
    } else if (k == "joint_compliance_slope") {
      if (!v.IsSequence()) throw std::runtime_error(path + ": field 'joint_compliance_slope' must be a list");
      for (const auto& js : v) {
        JointSlope s;
        joint_dof_leg(js, path, k, s.joint, s.dof, s.leg);
        s.at_edge = scalar(js["at_edge"], path, "joint_compliance_slope.at_edge");
        if (!(std::abs(s.at_edge) <= 5))
          throw std::runtime_error(path + ": field 'joint_compliance_slope.at_edge' must be within -5..5 (a factor e^5 at the edge)");
        e.joint_slopes.push_back(s);
      }
    } else if (k == "load_offset_mm") {
      e.load_offset_m = vec3(v, path, k) * 1e-3;
    } else if (k == "base_rotation_mrad_per_nm") {  // the rotational diagonal of the base spring
      const Vec3 c = vec3(v, path, k) * 1e-3;
      if (c.minCoeff() < 0) throw std::runtime_error(path + ": field '" + k + "' must not be negative");
      e.base_compliance.diagonal().tail<3>() += c;
    } else if (k == "base_compliance_6x6_mm_mrad_per_n_nm") {  // rows [dx dy dz (mm) rx ry rz (mrad)], cols [F (N) M (N m)]
      Mat6 c;
      try {
        const auto rows = v.as<std::vector<std::vector<double>>>();
        if (rows.size() != 6) throw std::runtime_error(path + ": field '" + k + "' needs six rows of six numbers");
        for (int a = 0; a < 6; ++a) {
          if (rows[a].size() != 6) throw std::runtime_error(path + ": field '" + k + "' needs six rows of six numbers");
          for (int b = 0; b < 6; ++b) c(a, b) = rows[a][b] * 1e-3;
        }
      } catch (const YAML::Exception&) {
        throw std::runtime_error(path + ": field '" + k + "' must be six rows of six numbers");
      }
      if (!c.allFinite()) throw std::runtime_error(path + ": field '" + k + "' holds a non-finite number");
      if ((c - c.transpose()).norm() > 1e-9 * c.norm())
        throw std::runtime_error(path + ": field '" + k + "' must be symmetric");
      e.base_compliance += c;
    } else {
      throw std::runtime_error(path + ": field '" + k + "' is not a known effect (see analysis/EFFECTS.md)");
    }
  }
  if ((e.base_compliance.array() != 0).any()) {
    const Eigen::SelfAdjointEigenSolver<Mat6> es(e.base_compliance);
    if (es.eigenvalues().minCoeff() < -1e-9 * es.eigenvalues().cwiseAbs().maxCoeff())
      throw std::runtime_error(path + ": the base spring (base_compliance_*, base_rotation_*) is not positive semi-definite");
  }
  return e;
}

JointSet scaled_joints(const JointSet& base, const Effects& e, int leg) {
  JointSet j = base;
  for (const JointScale& s : e.joint_scales)
    if (s.leg < 0 || s.leg == leg) {
      double& v = j[s.joint][s.dof];
      if (std::isfinite(v) && v > 0) v *= s.scale;
    }
  return j;
}

double crank_position(const DeviceModel& m, int leg, double theta1) {
  const double home = inverse_kinematics(m, Vec3::Constant(m.geometry.home_m)).legs[leg].theta1;
  const double edge = inverse_kinematics(m, Vec3::Constant(m.geometry.workspace_max_m)).legs[leg].theta1;
  return (theta1 - home) / (edge - home);
}

Vec3 base_reference_point(const DeviceModel& m) {
  const DevicePose p = inverse_kinematics(m, Vec3::Constant(m.geometry.home_m));
  Vec3 c = Vec3::Zero();
  for (const LegPose& l : p.legs) c += l.ground_wb1 + l.ground_wb2;
  return c / 6;
}

JointSet posed_joints(const DeviceModel& m, const JointSet& base, const Effects& e, int leg, double theta1) {
  JointSet j = scaled_joints(base, e, leg);
  if (e.joint_slopes.empty()) return j;
  const double x = crank_position(m, leg, theta1);
  for (const JointSlope& s : e.joint_slopes)
    if (s.leg < 0 || s.leg == leg) {
      double& v = j[s.joint][s.dof];
      if (std::isfinite(v) && v > 0) v /= std::exp(s.at_edge * x);
    }
  return j;
}

namespace {
// The legs' stiffness at T_i assembled at W_r (the same transport as wrist_stiffness).
Mat6 assemble_legs(const DevicePose& pose, const std::array<Mat6, 3>& kl) {
  Mat6 k = Mat6::Zero();
  for (int i = 0; i < 3; ++i) {
    const Mat6 t = twist_transport(pose.legs[i].tip() - pose.wrist);
    k += t.transpose() * kl[i] * t;
  }
  return 0.5 * (k + k.transpose());
}
}  // namespace

Mat6 wrist_stiffness_per_leg(ModelKind kind, const DeviceModel& m, const DevicePose& pose,
                             const std::array<JointSet, 3>& joints) {
  std::array<Mat6, 3> kl;
  if (joints[0] == joints[1] && joints[1] == joints[2]) {
    kl = leg_stiffness(kind, m, pose, joints[0]);
  } else {
    for (int i = 0; i < 3; ++i) kl[i] = leg_stiffness(kind, m, pose, joints[i], i);
  }
  return assemble_legs(pose, kl);
}

DeviceModel apply_modulus(const DeviceModel& m, double scale) {
  DeviceModel r = m;
  r.material.youngs_modulus_pa *= scale;
  r.material.shear_modulus_pa *= scale;
  return r;
}

Vec3 true_node(const DeviceModel& m, const Vec3& believed, const Effects& e) {
  if (e.encoder_rad.isZero()) return believed;
  const DevicePose p = inverse_kinematics(m, believed);
  std::array<double, 3> th;
  for (int i = 0; i < 3; ++i) th[i] = p.legs[i].theta1 + e.encoder_rad[i];
  return wrist_from_actuators(m, th);
}

Mat6 device_compliance6(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                        const Vec3& believed_node) {
  const DevicePose pose = inverse_kinematics(m, true_node(m, believed_node, e));
  Mat6 k;
  if (e.joint_slopes.empty() && (e.joint_scales.empty() || kind == ModelKind::VjmThesis)) {
    k = kind == ModelKind::VjmThesis ? wrist_stiffness(kind, m, pose, scaled_joints(joints, e, 0))
                                     : wrist_stiffness(kind, m, pose, joints);
  } else {
    if (kind == ModelKind::VjmThesis)
      throw std::runtime_error("the vjm-thesis model has one joint set for all legs: a joint compliance slope needs vjm or sma");
    std::array<JointSet, 3> js;
    for (int i = 0; i < 3; ++i) js[i] = posed_joints(m, joints, e, i, pose.legs[i].theta1);
    k = wrist_stiffness_per_leg(kind, m, pose, js);
  }
  Eigen::LDLT<Mat6> ldlt(k);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
    throw std::runtime_error("the stiffness matrix is not positive definite at this node");
  const Mat6 c = ldlt.solve(Mat6::Identity());
  return e.compliance_scale * 0.5 * (c + c.transpose());
}

Mat3 device_compliance(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node) {
  return device_compliance6(kind, m, joints, e, believed_node).topLeftCorner<3, 3>();
}

Mat6 with_base_spring(const Mat6& c_device, const Effects& e, const Vec3& wrist_minus_base) {
  if ((e.base_compliance.array() == 0).all()) return c_device;  // exact: tiny trial values in numeric differences count
  const Mat6 t = twist_transport(wrist_minus_base);
  return c_device + t * e.base_compliance * t.transpose();
}

// ---- non-linear effects: joint dead zones and gravity preload (EFFECTS.md) ----
namespace {

// The SMA wrist compliance with one joint set per leg and, with a gravity model, the weight's wrist wrench and
// the wrist twist it causes.
struct LinearState {
  Mat6 c;
  Vec6 gravity_wrench = Vec6::Zero(), gravity_twist = Vec6::Zero();
};
LinearState linear_state(const DeviceModel* gravity, const DevicePose& pose, const std::array<JointSet, 3>& js,
                         const std::array<Mat6, 3>& kl) {
  Eigen::LDLT<Mat6> ldlt(assemble_legs(pose, kl));
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
    throw std::runtime_error("the stiffness matrix is not positive definite at this node");
  LinearState s;
  s.c = ldlt.solve(Mat6::Identity());
  if (gravity) {
    s.gravity_wrench = sma_gravity_wrench(*gravity, pose, js);
    s.gravity_twist = s.c * s.gravity_wrench;
  }
  return s;
}

// sat_c(phi) at the solution phi of phi - beta sat_c(phi) = a (c < 0, met only by numeric differences, continues
// the crossed branch linearly).
double gap_saturation(double a, double beta, double c) {
  if (a == 0) return 0;
  if (std::abs(a) >= (1 - beta) * c) return a > 0 ? c : -c;
  return a / (1 - beta);
}

}  // namespace

NodeResponse node_response(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                           const Vec3& believed_node) {
  NodeResponse r;
  if (e.joint_gaps.empty() && !e.gravity_preload) return r;
  if (kind == ModelKind::VjmThesis)
    throw std::runtime_error("joint gaps and the gravity preload need the vjm or sma model (vjm-thesis has neither per-leg joints nor link weights)");
  const DevicePose pose = inverse_kinematics(m, true_node(m, believed_node, e));
  const std::array<JointSet, 3> js{scaled_joints(joints, e, 0), scaled_joints(joints, e, 1), scaled_joints(joints, e, 2)};
  DeviceModel mg = m;
  mg.gravity_m_s2 *= e.preload_mass_scale;
  bool any_preloaded = e.gravity_preload;
  for (const JointGap& gap : e.joint_gaps) any_preloaded = any_preloaded || gap.preloaded;
  const DeviceModel* g = any_preloaded ? &mg : nullptr;
  std::array<Mat6, 3> kl;
  for (int i = 0; i < 3; ++i) kl[i] = leg_stiffness(ModelKind::Sma, m, pose, js[i], i);
  const LinearState s0 = linear_state(g, pose, js, kl);
  r.gravity_force_n = s0.gravity_wrench.head<3>();
  for (const JointGap& gap : e.joint_gaps) {
    const double k0 = js[gap.leg][gap.joint][gap.dof];
    if (!(std::isfinite(k0) && k0 > 0))
      throw std::runtime_error("joint gap at leg " + std::to_string(gap.leg + 1) + " j" + std::to_string(gap.joint + 1) +
                               " " + kDofName[gap.dof] +
                               ": the joint set gives that direction no finite spring (it is rigid or free), so the dead zone has no contact stiffness");
    // Sherman-Morrison on the joint's spring k: C(k) = C0 - (k - k0) g0 u u^T g0 / (1 + (k - k0) g0), so
    // C0 - C(inf) = g0 u u^T and C0 - C(2 k0) = beta / (1 + beta) (C0 - C(inf)); gravity likewise gives u a_g.
    auto with = [&](double k, const DeviceModel* grav) {
      std::array<JointSet, 3> j = js;
      j[gap.leg][gap.joint][gap.dof] = k;
      std::array<Mat6, 3> kk = kl;
      kk[gap.leg] = leg_stiffness(ModelKind::Sma, m, pose, j[gap.leg], gap.leg);
      return linear_state(grav, pose, j, kk);
    };
    const LinearState si = with(kRigid, g);
    const Mat6 mm = s0.c - si.c, nn = s0.c - with(2 * k0, nullptr).c;
    int q = 0;
    for (int i = 1; i < 6; ++i)
      if (mm(i, i) / s0.c(i, i) > mm(q, q) / s0.c(q, q)) q = i;
    JointGapResponse x;
    x.k0 = k0;
    if (mm(q, q) > 1e-12 * s0.c(q, q)) {  // else the joint does not move the wrist: no effect
      const double rho = nn(q, q) / mm(q, q);
      x.beta = std::clamp(rho / (1 - rho), 0.0, 1.0);
      x.twist_per_rad = mm.col(q) / std::sqrt(x.beta / k0 * mm(q, q));
      if (e.gravity_preload || gap.preloaded) x.preload_rad = (s0.gravity_twist - si.gravity_twist)[q] / x.twist_per_rad[q];
    }
    r.gaps.push_back(x);
  }
  return r;
}

double joint_gap_rotation(double a, double beta, double c) { return a + beta * gap_saturation(a, beta, c); }

Vec3 joint_gap_displacement(const JointGapResponse& r, double c, const Vec3& f) {
  if (r.beta == 0) return Vec3::Zero();
  // A joint torque below 1e-7 of what the load would give along u is no torque at all (the joint stays where it
  // is): the Sherman-Morrison extraction of u carries ~1e-10 relative noise off its axis.
  const double tol = 1e-7 * r.beta / r.k0 * r.twist_per_rad.head<3>().norm() * std::max(f.norm(), 1.0);
  auto sat = [&](double a) { return std::abs(a) <= tol ? 0.0 : gap_saturation(a, r.beta, c); };
  return r.beta * r.twist_per_rad.head<3>() * (sat(r.preload_rad + r.load_rad(f)) - sat(r.preload_rad));
}

Vec3 twin_displacement_from_compliance(const Mat6& c_wrist, const Effects& e, const Vec3& load_n, int capture,
                                       const Vec3& friction_force, const NodeResponse* nl) {
  const Vec3 f = rotvec(e.load_tilt_rad) * load_n;
  // the friction slider at W_r carries friction_force of the load; the load offset's moment passes elastically
  Vec6 w;
  w << f - friction_force, e.load_offset_m.cross(f);
  Vec3 d = (c_wrist * w).head<3>();
  if ((!e.joint_gaps.empty() || e.gravity_preload) && (!nl || nl->gaps.size() != e.joint_gaps.size()))
    throw std::logic_error("twin_displacement_from_compliance: joint gaps or gravity preload need the node's response");
  // Clearance: a gap element per base axis in series at W_r, carrying the same force (plus, with the gravity
  // preload, the wrist-equivalent weight; the displacement is measured from the preloaded state). Its law
  // u = c tanh(F / F0) + F / k_c is monotone and inverted exactly (no linearisation about the load).
  const Vec3 fg = e.gravity_preload ? nl->gravity_force_n : Vec3::Zero();
  auto gap = [&](int a, double force) {
    return e.clearance_m[a] * std::tanh(force / e.clearance_breakaway_n) + force / e.clearance_contact_n_per_m;
  };
  for (int a = 0; a < 3; ++a)
    if (e.clearance_m[a] != 0) d[a] += gap(a, fg[a] + f[a]) - gap(a, fg[a]);
  for (size_t i = 0; i < e.joint_gaps.size(); ++i) d += joint_gap_displacement(nl->gaps[i], e.joint_gaps[i].half_gap, f);
  return e.camera_scale * (rotvec(e.camera_rotation_rad) * d) + e.drift_m_per_capture * capture;
}

Vec3 twin_displacement(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node, const Vec3& load_n, int capture) {
  const Mat6 c = with_base_spring(device_compliance6(kind, m, joints, e, believed_node), e,
                                  true_node(m, believed_node, e) - base_reference_point(m));
  const NodeResponse nl = node_response(kind, m, joints, e, believed_node);
  return twin_displacement_from_compliance(c, e, load_n, capture, Vec3::Zero(), &nl);
}

namespace {
// friction_step for limits fs >= 0 and the stiffness k = C^-1.
Vec3 friction_step_k(const Mat3& k, const Vec3& fs, const Vec3& d_prev, const Vec3& load_n) {
  // Pattern: axes in `slip` obey row a of F - K d = f_a s_a (s_a = -1 where bit a of `neg` is set), the others d_a = d_prev_a.
  auto solve = [&](int slip, int neg) {
    Mat3 a = Mat3::Identity();
    Vec3 b = d_prev;
    for (int r = 0; r < 3; ++r)
      if (slip >> r & 1) a.row(r) = k.row(r), b[r] = load_n[r] - fs[r] * (neg >> r & 1 ? -1.0 : 1.0);
    return Vec3(a.inverse() * b);
  };
  // The minimum is unique (K is positive definite), so a point satisfying the Coulomb conditions is it.
  auto coulomb = [&](const Vec3& d, int slip, int neg) {
    const Vec3 phi = load_n - k * d;
    for (int r = 0; r < 3; ++r) {
      const double tol = 1e-12 * (fs[r] + load_n.cwiseAbs().maxCoeff());
      if (slip >> r & 1) {
        if ((neg >> r & 1 ? -1.0 : 1.0) * (d[r] - d_prev[r]) < 0) return false;
      } else if (std::abs(phi[r]) > fs[r] + tol) {
        return false;
      }
    }
    return true;
  };
  // The usual cases first: everything sticks, or everything slips the way the frictionless solution moves.
  if (coulomb(d_prev, 0, 0)) return d_prev;
  const Vec3 free = k.inverse() * load_n - d_prev;
  const int neg = (free[0] < 0) | (free[1] < 0) << 1 | (free[2] < 0) << 2;
  const Vec3 all = solve(7, neg);
  if (coulomb(all, 7, neg)) return all;
  // Otherwise the 27 stick/slip patterns: the minimiser satisfies one pattern's equations and every pattern's
  // solution is a feasible point, so the lowest energy among them is the minimum.
  auto energy = [&](const Vec3& d) { return 0.5 * d.dot(k * d) - load_n.dot(d) + fs.dot((d - d_prev).cwiseAbs()); };
  Vec3 best = all;
  double e_best = energy(best);
  for (int slip = 0; slip < 8; ++slip)
    for (int sg = 0; sg < 8; ++sg) {
      if (sg & ~slip) continue;  // signs only on slipping axes
      const Vec3 d = solve(slip, sg);
      const double en = energy(d);
      if (en < e_best) e_best = en, best = d;
    }
  return best;
}
}  // namespace

Vec3 friction_step(const Mat3& c_device, const Vec3& friction_n, const Vec3& d_prev, const Vec3& load_n) {
  const Mat3 k = c_device.inverse();
  const Vec3 best = friction_step_k(k, friction_n.cwiseAbs(), d_prev, load_n);
  if ((friction_n.array() >= 0).all()) return best;
  // mirror image for negative limits: phi_a -> -phi_a on those axes
  Vec3 phi = load_n - k * best;
  for (int a = 0; a < 3; ++a)
    if (friction_n[a] < 0) phi[a] = -phi[a];
  return c_device * (load_n - phi);
}

std::vector<Vec3> friction_forces(const std::vector<LoadStep>& steps, const Effects& e) {
  std::vector<Vec3> phi(steps.size(), Vec3::Zero());
  if ((e.friction_n.array() == 0).all()) return phi;
  std::vector<size_t> order(steps.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return steps[a].capture_index < steps[b].capture_index; });
  const Mat3 tilt = rotvec(e.load_tilt_rad);
  // The state is the physical one (|f|); the mirror of negative limits is applied to each step's output only.
  const Vec3 fs = e.friction_n.cwiseAbs();
  Vec3 d = Vec3::Zero();
  const LoadStep* prev = nullptr;
  for (size_t i : order) {
    const LoadStep& s = steps[i];
    const Vec3 f = tilt * s.load_n;
    const Mat3 k = s.c_device.inverse();
    if (!prev || (prev->node_m - s.node_m).norm() > 1e-9) {
      d = Vec3::Zero();  // arrived at the node unloaded: the reference
    } else if (prev->direction != s.direction) {
      d = friction_step_k(k, fs, d, Vec3::Zero());  // the previous weight comes off first
    }
    d = friction_step_k(k, fs, d, f);
    phi[i] = f - k * d;
    for (int a = 0; a < 3; ++a)
      if (e.friction_n[a] < 0) phi[i][a] = -phi[i][a];
    prev = &s;
  }
  return phi;
}

Campaign simulate(ModelKind kind, const DeviceModel& m0, const JointSet& joints, const Effects& e, const Plan& plan,
                  std::uint64_t seed) {
  const DeviceModel m = apply_modulus(m0, e.modulus_scale);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n01(0, 1);
  Campaign c;
  c.source = "simulated";
  c.device = m0.source;
  c.directions = plan.directions;
  const Vec3 base_point = base_reference_point(m);
  struct Cached {
    Vec3 node;
    Mat6 c;           // the 6x6 compliance at W_r with the base spring
    NodeResponse nl;  // joint gaps and gravity preload
  };
  std::vector<Cached> cache;
  std::vector<size_t> node_of;
  std::vector<LoadStep> path;
  for (const PlannedMeasurement& p : plan.items) {
    size_t k = 0;
    while (k < cache.size() && (cache[k].node - p.node_m).norm() >= 1e-9) ++k;
    if (k == cache.size())
      cache.push_back({p.node_m,
                       with_base_spring(device_compliance6(kind, m, joints, e, p.node_m), e, true_node(m, p.node_m, e) - base_point),
                       node_response(kind, m, joints, e, p.node_m)});
    node_of.push_back(k);
    path.push_back({p.node_m, p.direction, p.load_n(), p.capture_index, cache[k].c.topLeftCorner<3, 3>()});
  }
  const std::vector<Vec3> phi = friction_forces(path, e);
  for (size_t i = 0; i < plan.items.size(); ++i) {
    const PlannedMeasurement& p = plan.items[i];
    Measurement x;
    x.node_m = p.node_m;
    x.load_level_n = p.load_level_n;
    x.load_n = p.load_n();
    x.direction = p.direction;
    x.repetition = p.repetition;
    x.capture_index = p.capture_index;
    x.branch = p.branch;
    const Cached& cd = cache[node_of[i]];
    x.displacement_m = twin_displacement_from_compliance(cd.c, e, x.load_n, p.capture_index, phi[i], &cd.nl);
    for (int a = 0; a < 3; ++a) x.displacement_m[a] += e.noise_sigma_m * n01(rng);
    x.covariance_m2 = Mat3::Identity() * e.noise_sigma_m * e.noise_sigma_m;
    c.measurements.push_back(x);
  }
  return c;
}

}  // namespace stiffscope::analysis
