// analysis/twin.cc - effects and the campaign simulator (twin.hpp, EFFECTS.md).
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/analysis/effect.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <stdexcept>

#include "stiffscope/core/text.hpp"
#include "stiffscope/core/yaml.hpp"

namespace stiffscope::analysis {
namespace {

const char* kDofName[6] = {"tx", "ty", "tz", "rx", "ry", "rz"};

Mat3 rotvec(const Vec3& v) {
  const double a = v.norm();
  if (a == 0) return Mat3::Identity();
  return Eigen::AngleAxisd(a, v / a).toRotationMatrix();
}

}  // namespace

Effects effects_from_yaml(const std::string& path, const YAML::Node& r);

Effects load_effects(const std::string& path) {
  const YAML::Node r = core::load_yaml_file(path, "effects file");
  try {
    return effects_from_yaml(path, r);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(core::yaml_value_error(path, e));
  }
}

// load_effects's fields (yaml-cpp's exceptions are worded by load_effects): each field read by the effect of the
// registry (effect.hpp) that declares it, then each effect's checks across its fields.
Effects effects_from_yaml(const std::string& path, const YAML::Node& r) {
  Effects e;
  if (!r || r.IsNull()) return e;
  if (!r.IsMap()) throw std::runtime_error(path + ": must be a map of effects");
  for (const auto& kv : r) {
    const std::string k = kv.first.as<std::string>();
    const EffectType* t = effect_for_key(k);
    if (!t) throw std::runtime_error(path + ": field " + core::quoted(k) + " is not a known effect (see analysis/EFFECTS.md)");
    t->parse(k, kv.second, path, e);
  }
  for (const auto& t : effect_registry()) t->check_file(path, e);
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

std::array<DeviceModel, 3> leg_models(const DeviceModel& m, const Effects& e) {
  std::array<DeviceModel, 3> out{m, m, m};
  for (const LinkScale& x : e.link_scales)
    for (int leg = 0; leg < 3; ++leg) {
      if (x.leg >= 0 && x.leg != leg) continue;
      Section& s = out[leg].sections[x.link];
      switch (x.property) {
        case SectionProperty::Axial: s.area_m2 *= x.scale; break;
        case SectionProperty::BendingY: s.iy_m4 *= x.scale; break;
        case SectionProperty::BendingZ: s.iz_m4 *= x.scale; break;
        case SectionProperty::Torsion: s.j_m4 *= x.scale; break;
      }
    }
  return out;
}

Mat6 device_compliance6(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                        const Vec3& believed_node) {
  const DevicePose pose = inverse_kinematics(m, true_node(m, believed_node, e));
  Mat6 k;
  if (e.joint_slopes.empty() && e.link_scales.empty() && (e.joint_scales.empty() || kind == ModelKind::VjmThesis)) {
    k = kind == ModelKind::VjmThesis ? wrist_stiffness(kind, m, pose, scaled_joints(joints, e, 0))
                                     : wrist_stiffness(kind, m, pose, joints);
  } else {
    if (kind == ModelKind::VjmThesis)
      throw std::runtime_error("the vjm-thesis model has one joint set for all legs and rigid links: joint compliance slopes and "
                               "link stiffness effects need vjm or sma");
    std::array<JointSet, 3> js;
    for (int i = 0; i < 3; ++i) js[i] = posed_joints(m, joints, e, i, pose.legs[i].theta1);
    if (e.link_scales.empty()) {
      k = wrist_stiffness_per_leg(kind, m, pose, js);
    } else {
      const std::array<DeviceModel, 3> ml = leg_models(m, e);
      std::array<Mat6, 3> kl;
      for (int i = 0; i < 3; ++i) kl[i] = leg_stiffness(kind, ml[i], pose, js[i], i);
      k = assemble_legs(pose, kl);
    }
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
  const std::array<DeviceModel, 3> ml = leg_models(m, e);
  std::array<Mat6, 3> kl;
  for (int i = 0; i < 3; ++i) kl[i] = leg_stiffness(ModelKind::Sma, ml[i], pose, js[i], i);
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
      kk[gap.leg] = leg_stiffness(ModelKind::Sma, ml[gap.leg], pose, j[gap.leg], gap.leg);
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

Vec6 joint_gap_twist(const JointGapResponse& r, double c, const Vec3& f) {
  if (r.beta == 0) return Vec6::Zero();
  // A joint torque below 1e-7 of what the load would give along u is no torque at all (the joint stays where it
  // is): the Sherman-Morrison extraction of u carries ~1e-10 relative noise off its axis.
  const double tol = 1e-7 * r.beta / r.k0 * r.twist_per_rad.head<3>().norm() * std::max(f.norm(), 1.0);
  auto sat = [&](double a) { return std::abs(a) <= tol ? 0.0 : gap_saturation(a, r.beta, c); };
  return r.beta * r.twist_per_rad * (sat(r.preload_rad + r.load_rad(f)) - sat(r.preload_rad));
}

WristMotion twin_wrist_motion_from_compliance(const Mat6& c_wrist, const Effects& e, const Vec3& load_n,
                                              double seconds_since_reference, const Vec3& friction_force,
                                              const NodeResponse* nl, const Vec3& node_m) {
  const Vec3 f = rotvec(e.load_tilt_rad) * load_n;
  // the friction slider at W_r carries friction_force of the load; the load offset's moment passes elastically
  Vec6 w;
  w << f - friction_force, e.load_offset_m.cross(f);
  WristMotion out;
  Vec6& d = out.physical;
  d = c_wrist * w;
  if ((!e.joint_gaps.empty() || e.gravity_preload) && (!nl || nl->gaps.size() != e.joint_gaps.size()))
    throw std::logic_error("twin_wrist_motion_from_compliance: joint gaps or gravity preload need the node's response");
  // Clearance: a gap element per base axis in series at W_r, carrying the same force (plus, with the gravity
  // preload, the wrist-equivalent weight; the displacement is measured from the preloaded state). Its law
  // u = c tanh(F / F0) + F / k_c is monotone and inverted exactly (no linearisation about the load). It translates.
  const Vec3 fg = e.gravity_preload ? nl->gravity_force_n : Vec3::Zero();
  auto gap = [&](int a, double force) {
    return e.clearance_m[a] * std::tanh(force / e.clearance_breakaway_n) + force / e.clearance_contact_n_per_m;
  };
  for (int a = 0; a < 3; ++a)
    if (e.clearance_m[a] != 0) d[a] += gap(a, fg[a] + f[a]) - gap(a, fg[a]);
  for (size_t i = 0; i < e.joint_gaps.size(); ++i) d += joint_gap_twist(nl->gaps[i], e.joint_gaps[i].half_gap, f);
  CaptureContext cc{node_m, load_n, f, seconds_since_reference, &c_wrist};
  const auto& hooked = effects_with_capture_hooks();
  for (const EffectType* t : hooked)
    if (t->active(e)) t->add_physical(cc, e, d);
  // The cameras: a scale error stretches lengths (not angles); an axis error turns both parts; drift adds a
  // translation growing with the time between the reference and this capture.
  const Mat3 rc = rotvec(e.camera_rotation_rad);
  out.measured.head<3>() = e.camera_scale * (rc * d.head<3>()) + e.drift_m_per_s * seconds_since_reference;
  out.measured.tail<3>() = rc * d.tail<3>();
  for (const EffectType* t : hooked)
    if (t->active(e)) t->add_measured(cc, e, out.measured);
  return out;
}

Vec3 twin_displacement_from_compliance(const Mat6& c_wrist, const Effects& e, const Vec3& load_n, double seconds_since_reference,
                                       const Vec3& friction_force, const NodeResponse* nl, const Vec3& node_m) {
  return twin_wrist_motion_from_compliance(c_wrist, e, load_n, seconds_since_reference, friction_force, nl, node_m).measured.head<3>();
}

WristMotion twin_wrist_motion(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                              const Vec3& believed_node, const Vec3& load_n, double seconds_since_reference) {
  const Mat6 c = with_base_spring(device_compliance6(kind, m, joints, e, believed_node), e,
                                  true_node(m, believed_node, e) - base_reference_point(m));
  const NodeResponse nl = node_response(kind, m, joints, e, believed_node);
  return twin_wrist_motion_from_compliance(c, e, load_n, seconds_since_reference, Vec3::Zero(), &nl, believed_node);
}

Vec3 twin_displacement(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Effects& e,
                       const Vec3& believed_node, const Vec3& load_n, double seconds_since_reference) {
  return twin_wrist_motion(kind, m, joints, e, believed_node, load_n, seconds_since_reference).measured.head<3>();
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
    if (!prev || (prev->node_m - s.node_m).norm() > 1e-9 || prev->reference_capture != s.reference_capture) {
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

std::vector<WristMotion> twin_plan_motions(ModelKind kind, const DeviceModel& m0, const JointSet& joints, const Effects& e,
                                           const Plan& plan) {
  const DeviceModel m = apply_modulus(m0, e.modulus_scale);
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
    path.push_back({p.node_m, p.direction, p.load_n(), p.capture_index, cache[k].c.topLeftCorner<3, 3>(), p.reference_capture});
  }
  const std::vector<Vec3> phi = friction_forces(path, e);
  std::vector<WristMotion> out;
  out.reserve(plan.items.size());
  for (size_t i = 0; i < plan.items.size(); ++i) {
    const PlannedMeasurement& p = plan.items[i];
    const Cached& cd = cache[node_of[i]];
    const double dt = std::isfinite(p.time_s) ? p.time_s - p.reference_time_s : 0.0;
    out.push_back(twin_wrist_motion_from_compliance(cd.c, e, p.load_n(), dt, phi[i], &cd.nl, p.node_m));
  }
  return out;
}

Campaign simulate(ModelKind kind, const DeviceModel& m0, const JointSet& joints, const Effects& e, const Plan& plan,
                  std::uint64_t seed) {
  // Three streams: the translation noise (drawn exactly as before rotations and references existed), the rotation
  // noise and the reference captures' noise.
  std::mt19937_64 rng(seed), rng_rot(seed ^ 0x9e3779b97f4a7c15ULL), rng_ref(seed ^ 0xc2b2ae3d27d4eb4fULL);
  std::normal_distribution<double> n01(0, 1);
  Campaign c;
  c.source = "simulated";
  c.provenance.device = portable_path(m0.source);
  c.provenance.produced_by = "simulate";
  c.provenance.software_version = STIFFSCOPE_VERSION;
  c.directions = plan.directions;
  const std::vector<WristMotion> motions = twin_plan_motions(kind, m0, joints, e, plan);
  const double f = e.reference_noise_share, st = e.noise_sigma_m, sr = e.noise_sigma_rad;
  Vec6 var;
  var << Vec3::Constant(st * st), Vec3::Constant(sr * sr);
  std::map<int, Vec6> reference_noise;  // per reference capture (drawn on first use, in capture order of the plan)
  for (size_t i = 0; i < plan.items.size(); ++i) {
    const PlannedMeasurement& p = plan.items[i];
    Measurement x = planned_measurement(p);
    const Vec6& motion = motions[i].measured;
    Vec6 noise;
    for (int a = 0; a < 3; ++a) noise[a] = st * n01(rng);
    for (int a = 3; a < 6; ++a) noise[a] = sr * n01(rng_rot);
    if (f > 0) {
      auto it = reference_noise.find(p.reference_capture);
      if (it == reference_noise.end()) {
        Vec6 r;
        for (int a = 0; a < 6; ++a) r[a] = std::sqrt(var[a]) * n01(rng_ref);
        it = reference_noise.emplace(p.reference_capture, r).first;
      }
      noise = std::sqrt(1 - f) * noise - std::sqrt(f) * it->second;  // loaded minus reference capture
    }
    x.displacement_m = motion.head<3>() + noise.head<3>();
    x.has_rotation = true;
    x.rotation_rad = motion.tail<3>() + noise.tail<3>();
    x.covariance = var.asDiagonal();
    c.measurements.push_back(x);
  }
  if (f > 0) {  // measurements sharing a reference share its noise: cross covariance f var
    std::map<int, std::vector<int>> by_reference;
    for (size_t i = 0; i < c.measurements.size(); ++i)
      if (c.measurements[i].reference_capture >= 0) by_reference[c.measurements[i].reference_capture].push_back(static_cast<int>(i));
    for (const auto& [r, g] : by_reference)
      for (size_t a = 0; a < g.size(); ++a)
        for (size_t b = a + 1; b < g.size(); ++b) c.cross_covariances.push_back({g[a], g[b], Mat6((f * var).asDiagonal())});
  }
  return c;
}

}  // namespace stiffscope::analysis
