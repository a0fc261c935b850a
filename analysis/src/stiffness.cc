#include "stiffscope/analysis/stiffness.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace stiffscope::analysis {

namespace {

using Mat6x = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, 12>;

Vec3 node_pos(const LegPose& p, int idx) { return idx == kLegPlatform ? p.node[16] : p.node[idx]; }

Mat12 beam_world(const DeviceModel& m, const LegPose& p, int link) {
  Mat12 t = Mat12::Zero();
  for (int q = 0; q < 4; ++q) t.block<3, 3>(3 * q, 3 * q) = p.link_frame[link];
  return t * beam_stiffness_local(m.sections[link], m.material) * t.transpose();
}

// Sorts the six joint-frame directions into spring (with stiffness) and free ones, in base coordinates.
struct JointDirs {
  Mat6x spring, free;
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1> k;
};
JointDirs joint_dirs(const Mat3& frame, const JointStiffness& k) {
  const Mat6 t = block_rotation(frame);
  JointDirs d;
  int ns = 0, nf = 0;
  for (int c = 0; c < 6; ++c) {
    if (std::isinf(k[c])) continue;
    (k[c] > 0 ? ns : nf)++;
  }
  d.spring.resize(6, ns);
  d.free.resize(6, nf);
  d.k.resize(ns);
  ns = nf = 0;
  for (int c = 0; c < 6; ++c) {
    if (std::isinf(k[c])) continue;
    if (k[c] > 0) {
      d.spring.col(ns) = t.col(c);
      d.k[ns++] = k[c];
    } else {
      d.free.col(nf++) = t.col(c);
    }
  }
  return d;
}

// ---- SMA: condensation along the chain --------------------------------------------------------------
struct Condensed {
  Mat6 k = Mat6::Zero();
  Vec6 f = Vec6::Zero();
};

Condensed sma_beam(const Condensed* in, const Mat12& kw, const Vec6& f_b) {
  Condensed out;
  if (!in) {  // clamped at the ground
    out.k = kw.block<6, 6>(6, 6);
    out.f = f_b;
    return out;
  }
  const Mat6 s = in->k + kw.block<6, 6>(0, 0);
  Eigen::LDLT<Mat6> ldlt(s);
  const Mat6 kba = kw.block<6, 6>(6, 0);
  out.k = kw.block<6, 6>(6, 6) - kba * ldlt.solve(kw.block<6, 6>(0, 6));
  out.f = f_b - kba * ldlt.solve(in->f);
  out.k = 0.5 * (out.k + out.k.transpose());
  return out;
}

// Joint between coincident nodes a -> b: minimise over the relative motion in the spring and free directions.
Condensed sma_joint(const Condensed& in, const JointDirs& d, const Vec6& f_b) {
  const int ns = static_cast<int>(d.spring.cols()), nf = static_cast<int>(d.free.cols());
  Condensed out{in.k, in.f + f_b};
  if (ns + nf == 0) return out;
  Mat6x p(6, ns + nf);
  p << d.spring, d.free;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6> mm = p.transpose() * in.k * p;
  for (int i = 0; i < ns; ++i) mm(i, i) += d.k[i];
  Eigen::LDLT<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>> ldlt(mm);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() ||
      ldlt.vectorD().minCoeff() <= 1e-12 * ldlt.vectorD().maxCoeff())
    throw std::runtime_error("the leg is a mechanism: a joint's free direction is not held by the links before it");
  const Mat6x kp = in.k * p;
  out.k = in.k - kp * ldlt.solve(kp.transpose());
  out.f = in.f - kp * ldlt.solve(p.transpose() * in.f) + f_b;
  out.k = 0.5 * (out.k + out.k.transpose());
  return out;
}

std::array<Vec6, 18> leg_nodal_weights(const DeviceModel& m, const LegPose& p, bool on) {
  std::array<Vec6, 18> w;
  for (auto& v : w) v.setZero();
  if (!on) return w;
  auto add = [&](int idx, double mass) {
    if (idx >= 0) w[idx].head<3>() += mass * m.gravity_m_s2;
  };
  auto walk = [&](const std::vector<LegStep>& steps) {
    for (const auto& s : steps)
      if (s.kind == LegStep::kBeam) {
        const Section& sec = m.sections[s.index];
        const double mass = m.material.density_kg_m3 * sec.area_m2 * sec.length_m;
        add(s.a, 0.5 * mass);
        add(s.b, 0.5 * mass);
      }
  };
  (void)p;
  const auto& t = leg_topology();
  walk(t.branch_a);
  walk(t.branch_b);
  walk(t.chain);
  return w;
}

Condensed sma_leg(const DeviceModel& m, const LegPose& p, const JointSet& joints, bool gravity) {
  const auto& topo = leg_topology();
  const auto weights = leg_nodal_weights(m, p, gravity);
  auto run = [&](const std::vector<LegStep>& steps, const Condensed* start, bool skip_merge_weight) {
    Condensed cur;
    bool have = start != nullptr;
    if (have) cur = *start;
    for (const auto& s : steps) {
      Vec6 fb = (s.b >= 0 && s.b <= kLegPlatform) ? weights[s.b] : Vec6::Zero();
      if (skip_merge_weight && s.b == topo.merge_node) fb.setZero();
      if (s.kind == LegStep::kBeam) {
        cur = sma_beam(have ? &cur : nullptr, beam_world(m, p, s.index), fb);
        have = true;
      } else {
        cur = sma_joint(cur, joint_dirs(p.joint_frame[s.index], joints[s.index]), fb);
      }
    }
    return cur;
  };
  const Condensed a = run(topo.branch_a, nullptr, false);
  const Condensed b = run(topo.branch_b, nullptr, true);
  Condensed merged{a.k + b.k, a.f + b.f};
  return run(topo.chain, &merged, false);
}

// ---- VJM: compliance and passive-joint twists along the chain ------------------------------------------
struct VjmState {
  Mat6 c = Mat6::Zero();
  Mat6x xi = Mat6x(6, 0);
};

Mat6 bordered_stiffness(const Mat6& c, const Mat6x& xi) {
  const int m = static_cast<int>(xi.cols());
  if (m == 0) return c.ldlt().solve(Mat6::Identity());
  // eq 2.35 / 3.74: K_c = top-left block of [C J_q; J_q^T 0]^-1. When C is positive definite this is
  // C^-1 - C^-1 J_q (J_q^T C^-1 J_q)^-1 J_q^T C^-1, computed without forming the bordered inverse.
  Eigen::LDLT<Mat6> ldlt(c);
  if (ldlt.info() == Eigen::Success && ldlt.isPositive() &&
      ldlt.vectorD().minCoeff() > 1e-12 * ldlt.vectorD().maxCoeff()) {
    const Mat6 ci = ldlt.solve(Mat6::Identity());
    const Mat6x cx = ci * xi;
    const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 12, 12> s = xi.transpose() * cx;
    Mat6 k = ci - cx * s.ldlt().solve(cx.transpose());
    return 0.5 * (k + k.transpose());
  }
  // Singular C (rigid links): invert the bordered matrix itself, with J_q scaled to C's magnitude so that
  // the pivots are comparable (the scaling leaves the top-left block of the inverse unchanged).
  using MatB = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 18, 18>;
  const double scale = std::max(c.cwiseAbs().maxCoeff(), 1e-300);
  MatB b = MatB::Zero(6 + m, 6 + m);
  b.topLeftCorner<6, 6>() = c;
  b.topRightCorner(6, m) = scale * xi;
  b.bottomLeftCorner(m, 6) = scale * xi.transpose();
  Eigen::FullPivLU<MatB> lu(b);
  lu.setThreshold(1e-10);
  if (!lu.isInvertible())
    throw std::runtime_error("the VJM chain is singular: its springs do not hold every non-passive direction");
  MatB rhs = MatB::Zero(6 + m, 6);
  rhs.topRows<6>() = Mat6::Identity();
  Mat6 k = lu.solve(rhs).topRows<6>();
  return 0.5 * (k + k.transpose());
}

void vjm_step(VjmState& st, const DeviceModel& m, const LegPose& p, const LegStep& s, const JointSet& joints,
              bool links_rigid) {
  if (s.kind == LegStep::kBeam) {
    if (s.a != kLegGround) {
      const Mat6 t = twist_transport(node_pos(p, s.b) - node_pos(p, s.a));
      st.c = t * st.c * t.transpose();
      st.xi = t * st.xi;
    }
    if (!links_rigid) {
      const Mat6 r = block_rotation(p.link_frame[s.index]);
      st.c += r * cantilever_compliance_local(m.sections[s.index], m.material) * r.transpose();
    }
    return;
  }
  const JointDirs d = joint_dirs(p.joint_frame[s.index], joints[s.index]);
  for (int i = 0; i < d.spring.cols(); ++i) st.c += d.spring.col(i) * d.spring.col(i).transpose() / d.k[i];
  if (d.free.cols() > 0) {
    Mat6x xi(6, st.xi.cols() + d.free.cols());
    xi << st.xi, d.free;
    st.xi = xi;
  }
}

Mat6 vjm_leg(const DeviceModel& m, const LegPose& p, const JointSet& joints) {
  const auto& topo = leg_topology();
  VjmState a, b;
  for (const auto& s : topo.branch_a) vjm_step(a, m, p, s, joints, false);
  for (const auto& s : topo.branch_b) vjm_step(b, m, p, s, joints, false);
  // The parallelogram loop closes at N8: the two branches act in parallel there.
  const Mat6 k8 = bordered_stiffness(a.c, a.xi) + bordered_stiffness(b.c, b.xi);
  VjmState c;
  c.c = k8.ldlt().solve(Mat6::Identity());
  for (const auto& s : topo.chain) vjm_step(c, m, p, s, joints, false);
  return bordered_stiffness(c.c, c.xi);
}

Mat6 platform_sum(const DevicePose& pose, const std::array<Mat6, 3>& k_leg) {
  Mat6 k = Mat6::Zero();
  for (int i = 0; i < 3; ++i) {
    const Mat6 t = twist_transport(pose.legs[i].tip() - pose.wrist);  // x_Ti = t x_W
    k += t.transpose() * k_leg[i] * t;
  }
  return 0.5 * (k + k.transpose());
}

}  // namespace

const LegTopology& leg_topology() {
  static const LegTopology t = [] {
    using S = LegStep;
    LegTopology x;
    x.branch_a = {{S::kBeam, int(Link::Wb1), kLegGround, 0}, {S::kJoint, 0, 0, 2}, {S::kBeam, int(Link::l11), 2, 3},
                  {S::kJoint, 2, 3, 6},  {S::kBeam, int(Link::l21), 6, 7}};
    x.branch_b = {{S::kBeam, int(Link::Wb2), kLegGround, 1}, {S::kJoint, 1, 1, 4}, {S::kBeam, int(Link::l12), 4, 5},
                  {S::kJoint, 3, 5, 7}};
    x.chain = {{S::kBeam, int(Link::l22), 7, 8},   {S::kJoint, 4, 8, 9},          {S::kBeam, int(Link::l31), 9, 10},
               {S::kBeam, int(Link::l32), 10, 11}, {S::kJoint, 5, 11, 12},        {S::kBeam, int(Link::l41), 12, 13},
               {S::kBeam, int(Link::l42), 13, 14}, {S::kBeam, int(Link::l43), 14, 15},
               {S::kBeam, int(Link::l44), 15, 16}, {S::kJoint, 6, 16, kLegPlatform}};
    return x;
  }();
  return t;
}

ModelKind parse_model_kind(const std::string& n) {
  if (n == "vjm") return ModelKind::Vjm;
  if (n == "sma") return ModelKind::Sma;
  if (n == "vjm-thesis") return ModelKind::VjmThesis;
  throw std::invalid_argument("unknown model '" + n + "' (expected vjm, sma or vjm-thesis)");
}

const char* model_name(ModelKind k) {
  switch (k) {
    case ModelKind::Vjm: return "vjm";
    case ModelKind::Sma: return "sma";
    case ModelKind::VjmThesis: return "vjm-thesis";
  }
  return "?";
}

std::array<Mat6, 3> leg_stiffness(ModelKind kind, const DeviceModel& m, const DevicePose& pose,
                                  const JointSet& joints) {
  std::array<Mat6, 3> k;
  for (int i = 0; i < 3; ++i)
    k[i] = kind == ModelKind::Sma ? sma_leg(m, pose.legs[i], joints, false).k : vjm_leg(m, pose.legs[i], joints);
  return k;
}

Mat6 vjm_stiffness(const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  return platform_sum(pose, leg_stiffness(ModelKind::Vjm, m, pose, joints));
}

Mat6 sma_stiffness(const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  return platform_sum(pose, leg_stiffness(ModelKind::Sma, m, pose, joints));
}

Mat6 vjm_thesis_stiffness(const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  // Rigid links; springs only where Table 3.8 has them: theta_4 (coupler rotation about the crank axis at N8,
  // stiffness KQ4 = the j1 value), theta_6/7 (tilts of j5) and theta_10/11 (tilts of j6); passive theta_8,
  // theta_12 and the platform joint. Legs summed at W_r without transport (eq 3.77).
  const auto& topo = leg_topology();
  Mat6 total = Mat6::Zero();
  for (int i = 0; i < 3; ++i) {
    const LegPose& p = pose.legs[i];
    VjmState st;
    if (!std::isinf(joints[0][5])) {
      const Vec6 axis = block_rotation(p.joint_frame[3]).col(5);
      st.c += axis * axis.transpose() / joints[0][5];
    }
    for (const auto& s : topo.chain) {
      if (s.kind == LegStep::kBeam) {
        vjm_step(st, m, p, s, joints, true);
      } else {
        vjm_step(st, m, p, s, joints, true);
      }
    }
    try {
      total += bordered_stiffness(st.c, st.xi);
    } catch (const std::runtime_error&) {
      throw std::runtime_error("the thesis's reduced VJM has no springs with this joint set: use --joints thesis");
    }
  }
  return 0.5 * (total + total.transpose());
}

Mat6 wrist_stiffness(ModelKind kind, const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  switch (kind) {
    case ModelKind::Vjm: return vjm_stiffness(m, pose, joints);
    case ModelKind::Sma: return sma_stiffness(m, pose, joints);
    case ModelKind::VjmThesis: return vjm_thesis_stiffness(m, pose, joints);
  }
  throw std::logic_error("unknown model");
}

Vec6 sma_gravity_wrench(const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  Vec6 f = Vec6::Zero();
  for (int i = 0; i < 3; ++i) {
    const Condensed c = sma_leg(m, pose.legs[i], joints, true);
    f += twist_transport(pose.legs[i].tip() - pose.wrist).transpose() * c.f;
  }
  f.head<3>() += m.platform_mass_kg * m.gravity_m_s2;
  return f;
}

Vec6 compliant_displacement(const Mat6& k, const Vec6& w) {
  Eigen::LDLT<Mat6> ldlt(k);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || ldlt.vectorD().minCoeff() <= 0)
    throw std::runtime_error("the stiffness matrix is not positive definite: the device is a mechanism here");
  return ldlt.solve(w);
}

namespace {

// Adds the leg's nodes to a structure; returns the global index of each leg node (0..16, 17 = T_i).
std::array<int, 18> add_leg_nodes(Structure& s, const LegPose& p) {
  std::array<int, 18> g;
  for (int i = 0; i < kNodesPerLeg; ++i) g[i] = s.add_node(p.node[i]);
  g[kLegPlatform] = s.add_node(p.tip());
  return g;
}

DeviceStructure finish_platform(DeviceStructure d, const DevicePose& pose, const std::array<std::array<int, 18>, 3>& g,
                                double platform_mass, const Vec3& gravity) {
  d.wrist_node = d.structure.add_node(pose.wrist);
  for (int i = 0; i < 3; ++i) d.structure.rigid_links.push_back({g[i][kLegPlatform], d.wrist_node});
  if (platform_mass > 0) {
    Vec6 w = Vec6::Zero();
    w.head<3>() = platform_mass * gravity;
    d.gravity.push_back({d.wrist_node, w});
  }
  return d;
}

int global(const std::array<int, 18>& g, int idx) { return idx == kLegGround ? Structure::kGround : g[idx]; }

}  // namespace

DeviceStructure build_sma_structure(const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  DeviceStructure d;
  std::array<std::array<int, 18>, 3> g;
  const auto& topo = leg_topology();
  for (int i = 0; i < 3; ++i) {
    const LegPose& p = pose.legs[i];
    g[i] = add_leg_nodes(d.structure, p);
    const auto weights = leg_nodal_weights(m, p, true);
    for (int n = 0; n < 18; ++n)
      if (weights[n].squaredNorm() > 0) d.gravity.push_back({g[i][n], weights[n]});
    for (const auto* steps : {&topo.branch_a, &topo.branch_b, &topo.chain})
      for (const auto& s : *steps) {
        if (s.kind == LegStep::kBeam)
          d.structure.beams.push_back({global(g[i], s.a), g[i][s.b], m.sections[s.index], m.material,
                                       p.link_frame[s.index]});
        else
          d.structure.joints.push_back({g[i][s.a], g[i][s.b], p.joint_frame[s.index], joints[s.index]});
      }
  }
  return finish_platform(std::move(d), pose, g, m.platform_mass_kg, m.gravity_m_s2);
}

DeviceStructure build_vjm_network(const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  DeviceStructure d;
  std::array<std::array<int, 18>, 3> g;
  const auto& topo = leg_topology();
  for (int i = 0; i < 3; ++i) {
    const LegPose& p = pose.legs[i];
    g[i] = add_leg_nodes(d.structure, p);
    for (const auto* steps : {&topo.branch_a, &topo.branch_b, &topo.chain})
      for (const auto& s : *steps) {
        if (s.kind == LegStep::kJoint) {
          d.structure.joints.push_back({g[i][s.a], g[i][s.b], p.joint_frame[s.index], joints[s.index]});
          continue;
        }
        // Rigid link body from a to the end of the link, then the 6-DoF virtual spring at b.
        const Mat6 ks = cantilever_compliance_local(m.sections[s.index], m.material).inverse();
        if (s.a == kLegGround) {
          d.structure.springs.push_back({Structure::kGround, g[i][s.b], ks, p.link_frame[s.index]});
        } else {
          const int body_end = d.structure.add_node(node_pos(p, s.b));
          d.structure.rigid_links.push_back({body_end, g[i][s.a]});
          d.structure.springs.push_back({body_end, g[i][s.b], ks, p.link_frame[s.index]});
        }
      }
  }
  return finish_platform(std::move(d), pose, g, 0.0, m.gravity_m_s2);
}

}  // namespace stiffscope::analysis
