// analysis/twin.cc - effects and the campaign simulator (twin.hpp, EFFECTS.md).
#include "stiffscope/analysis/twin.hpp"

#include <yaml-cpp/yaml.h>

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

// The `joint`, `dof` and `leg` fields of one list entry of `field` (joint_stiffness, joint_gaps).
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
  } catch (const YAML::Exception& ex) {
    throw std::runtime_error(path + ": cannot be read as YAML (" + std::string(ex.what()) + ")");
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
    } else if (k == "base_compliance_mm_per_n") {
      e.base_compliance_m_per_n = vec3(v, path, k) * 1e-3;
      if (e.base_compliance_m_per_n.minCoeff() < 0) throw std::runtime_error(path + ": field '" + k + "' must not be negative");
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
    } else {
      throw std::runtime_error(path + ": field '" + k + "' is not a known effect (see analysis/EFFECTS.md)");
    }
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

Mat3 device_compliance(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node) {
  const DevicePose pose = inverse_kinematics(m, true_node(m, believed_node, e));
  Mat6 k;
  if (e.joint_scales.empty() || kind == ModelKind::VjmThesis) {
    k = kind == ModelKind::VjmThesis ? wrist_stiffness(kind, m, pose, scaled_joints(joints, e, 0))
                                     : wrist_stiffness(kind, m, pose, joints);
  } else {
    k = wrist_stiffness_per_leg(kind, m, pose,
                                {scaled_joints(joints, e, 0), scaled_joints(joints, e, 1), scaled_joints(joints, e, 2)});
  }
  Eigen::LDLT<Mat6> ldlt(k);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
    throw std::runtime_error("the stiffness matrix is not positive definite at this node");
  const Mat6 c = ldlt.solve(Mat6::Identity());
  return e.compliance_scale * 0.5 * (c.topLeftCorner<3, 3>() + c.topLeftCorner<3, 3>().transpose());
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

Vec3 twin_displacement_from_compliance(const Mat3& c_device, const Effects& e, const Vec3& load_n, int capture,
                                       const NodeResponse* nl) {
  const Vec3 f = rotvec(e.load_tilt_rad) * load_n;
  Vec3 d = c_device * f + e.base_compliance_m_per_n.cwiseProduct(f);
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
  const NodeResponse nl = node_response(kind, m, joints, e, believed_node);
  return twin_displacement_from_compliance(device_compliance(kind, m, joints, e, believed_node), e, load_n, capture, &nl);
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
  struct Cached {
    Vec3 node;
    Mat3 c;
    NodeResponse nl;
  };
  std::vector<Cached> cache;
  for (const PlannedMeasurement& p : plan.items) {
    const Cached* cd = nullptr;
    for (const Cached& cc : cache)
      if ((cc.node - p.node_m).norm() < 1e-9) cd = &cc;
    if (!cd) {
      cache.push_back({p.node_m, device_compliance(kind, m, joints, e, p.node_m), node_response(kind, m, joints, e, p.node_m)});
      cd = &cache.back();
    }
    Measurement x;
    x.node_m = p.node_m;
    x.load_level_n = p.load_level_n;
    x.load_n = p.load_n();
    x.direction = p.direction;
    x.repetition = p.repetition;
    x.capture_index = p.capture_index;
    x.displacement_m = twin_displacement_from_compliance(cd->c, e, x.load_n, p.capture_index, &cd->nl);
    for (int a = 0; a < 3; ++a) x.displacement_m[a] += e.noise_sigma_m * n01(rng);
    x.covariance_m2 = Mat3::Identity() * e.noise_sigma_m * e.noise_sigma_m;
    c.measurements.push_back(x);
  }
  return c;
}

}  // namespace stiffscope::analysis
