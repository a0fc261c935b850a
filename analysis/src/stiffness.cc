#include "stiffscope/analysis/stiffness.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace stiffscope::analysis {

namespace {

Vec3 node_pos(const LegPose& p, int idx) { return idx == kLegPlatform ? p.node[16] : p.node[idx]; }

// Sorts a joint's finite directions (columns of its frame, base coordinates) into springs first, then free ones.
struct JointDirs {
  std::array<Vec3, 6> axis;    // unit direction in the translational (rot = false) or rotational part
  std::array<bool, 6> rot{};
  std::array<double, 6> k{};   // > 0 for a spring, 0 for a free direction
  int n = 0;
};
JointDirs joint_dirs(const Mat3& frame, const JointStiffness& k) {
  JointDirs d;
  for (int pass = 0; pass < 2; ++pass)
    for (int c = 0; c < 6; ++c) {
      if (std::isinf(k[c]) || (pass == 0) != (k[c] > 0)) continue;
      d.axis[d.n] = frame.col(c % 3);
      d.rot[d.n] = c >= 3;
      d.k[d.n++] = pass == 0 ? k[c] : 0.0;
    }
  return d;
}

// ---- SMA: condensation along the chain --------------------------------------------------------------
struct Condensed {
  Mat6 k = Mat6::Zero();
  Vec6 f = Vec6::Zero();
};

// The local cantilever stiffness of each link (K_bb of its 12x12 element, eq 2.8): diagonal plus the two bending
// couplings (v, theta_z) and (w, theta_y).
using LinkStiffnesses = std::array<Mat6, kLinksPerLeg>;
LinkStiffnesses link_stiffnesses(const DeviceModel& m) {
  LinkStiffnesses k;
  for (int i = 0; i < kLinksPerLeg; ++i) k[i] = cantilever_stiffness_local(m.sections[i], m.material);
  return k;
}

// Adds R X_local R^T for a clamped beam's local compliance or stiffness X_local, which has only the diagonal and the
// two bending couplings (v, theta_z) and (w, theta_y): a sum of outer products of the frame's columns.
void add_rotated_beam(Mat6& c, const Mat3& r, const Mat6& local) {
  for (int i = 0; i < 3; ++i) {
    const Mat3 o = r.col(i) * r.col(i).transpose();
    c.topLeftCorner<3, 3>() += local(i, i) * o;
    c.bottomRightCorner<3, 3>() += local(i + 3, i + 3) * o;
  }
  const Mat3 tr = local(1, 5) * r.col(1) * r.col(2).transpose() + local(2, 4) * r.col(2) * r.col(1).transpose();
  c.topRightCorner<3, 3>() += tr;
  c.bottomLeftCorner<3, 3>() += tr.transpose();
}

// A stiffness and a wrench referred to a moved to b, along a rigid offset: K_b = T^T K_a T, w_b = T^T w_a with
// T = twist_transport(a - b) = [I S; 0 I], S = -[a - b]x (eqs 2.26-2.30), block-wise.
void transport_to(Condensed& c, const Vec3& a_minus_b) {
  const Mat3 sk = -skew(a_minus_b);
  const Mat3 a = c.k.topLeftCorner<3, 3>(), b = c.k.topRightCorner<3, 3>(), d = c.k.bottomRightCorner<3, 3>();
  const Mat3 tr = a * sk + b;
  c.k.topRightCorner<3, 3>() = tr;
  c.k.bottomLeftCorner<3, 3>() = tr.transpose();
  c.k.bottomRightCorner<3, 3>() = sk.transpose() * tr + b.transpose() * sk + d;
  c.f.tail<3>() += sk.transpose() * c.f.head<3>();
}

// Cholesky factor L (lower triangle, in place) of a symmetric positive definite 6x6, and the reciprocals of its
// diagonal; false if it is not one. Written out for the fixed size: Eigen's LLT solves through its blocked,
// dynamic-size kernels, several times slower at this size.
bool cholesky6(Mat6& a, Vec6& inv_diag) {
  for (int j = 0; j < 6; ++j) {
    double d = a(j, j);
    for (int k = 0; k < j; ++k) d -= a(j, k) * a(j, k);
    if (!(d > 0)) return false;
    d = std::sqrt(d);
    a(j, j) = d;
    inv_diag[j] = 1 / d;
    for (int i = j + 1; i < 6; ++i) {
      double s = a(i, j);
      for (int k = 0; k < j; ++k) s -= a(i, k) * a(j, k);
      a(i, j) = s * inv_diag[j];
    }
  }
  return true;
}

// Solves L L^T x = b for every column of b at once (row operations), in place.
using Rhs7 = Eigen::Matrix<double, 6, 7, Eigen::RowMajor>;
void cholesky6_solve(const Mat6& l, const Vec6& inv_diag, Rhs7& b) {
  for (int i = 0; i < 6; ++i) {
    for (int k = 0; k < i; ++k) b.row(i) -= l(i, k) * b.row(k);
    b.row(i) *= inv_diag[i];
  }
  for (int i = 5; i >= 0; --i) {
    for (int k = i + 1; k < 6; ++k) b.row(i) -= l(k, i) * b.row(k);
    b.row(i) *= inv_diag[i];
  }
}

Mat6 symmetrised(const Mat6& k) { return 0.5 * (k + k.transpose()); }

// A beam a -> b on the condensed node a (eq 2.25). The element is [G^T; -I] K_bb [G, -I] with K_bb the cantilever
// stiffness at b and G the rigid twist transport a -> b, so condensing a gives, with K' and f' the input moved to b,
//   K_b = K_bb - K_bb (K' + K_bb)^-1 K_bb = K' (K' + K_bb)^-1 K_bb,   f_b = f_node + K_bb (K' + K_bb)^-1 f'
// (K_bb - K_ba (K_a + K_aa)^-1 K_ab in a's frame, with 6x6 blocks only; the last form, two springs in series, has
// no cancellation when K' is much softer than the beam).
Condensed sma_beam(const Condensed* in, const Mat3& frame, double length, const Mat6& k_local, const Vec6& f_b) {
  Condensed out;
  Mat6 kbb = Mat6::Zero();
  add_rotated_beam(kbb, frame, k_local);
  if (!in) {  // clamped at the ground
    out.k = kbb;
    out.f = f_b;
    return out;
  }
  Condensed moved = *in;
  transport_to(moved, -length * frame.col(0));
  Mat6 l = moved.k + kbb;
  Vec6 inv_diag;
  if (!cholesky6(l, inv_diag))
    throw std::runtime_error("a leg's beam chain is not positive definite (a link of zero stiffness?)");
  Rhs7 x;
  x << kbb, moved.f;
  cholesky6_solve(l, inv_diag, x);
  out.k = symmetrised(moved.k * x.leftCols<6>());
  out.f = f_b + kbb * x.col(6);
  return out;
}

// Joint between coincident nodes a -> b: minimise over the relative motion in the N spring and free directions P,
// K_b = K - K P (P^T K P + diag k)^-1 P^T K.
template <int N>
Condensed sma_joint_fixed(const Condensed& in, const JointDirs& d, const Vec6& f_b) {
  Eigen::Matrix<double, 6, N> kp;
  Eigen::Matrix<double, N, 1> pf;
  for (int i = 0; i < N; ++i) {
    const int o = d.rot[i] ? 3 : 0;
    kp.col(i) = in.k.middleCols<3>(o) * d.axis[i];
    pf[i] = d.axis[i].dot(in.f.segment<3>(o));
  }
  Eigen::Matrix<double, N, N> mm;
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) mm(i, j) = d.axis[i].dot(kp.col(j).template segment<3>(d.rot[i] ? 3 : 0));
  for (int i = 0; i < N; ++i) mm(i, i) += d.k[i];
  const Eigen::LDLT<Eigen::Matrix<double, N, N>> ldlt(mm);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() ||
      ldlt.vectorD().minCoeff() <= 1e-12 * ldlt.vectorD().maxCoeff())
    throw std::runtime_error("the leg is a mechanism: a joint's free direction is not held by the links before it");
  Condensed out;
  out.k = in.k - kp * ldlt.solve(kp.transpose());
  out.f = in.f - kp * ldlt.solve(pf) + f_b;
  out.k = symmetrised(out.k);
  return out;
}

Condensed sma_joint(const Condensed& in, const JointDirs& d, const Vec6& f_b) {
  switch (d.n) {
    case 1: return sma_joint_fixed<1>(in, d, f_b);
    case 2: return sma_joint_fixed<2>(in, d, f_b);
    case 3: return sma_joint_fixed<3>(in, d, f_b);
    case 4: return sma_joint_fixed<4>(in, d, f_b);
    case 5: return sma_joint_fixed<5>(in, d, f_b);
    case 6: return sma_joint_fixed<6>(in, d, f_b);
    default: return Condensed{in.k, in.f + f_b};
  }
}

// Lumped link weights, half of each segment at each end node (the same for every leg and pose).
std::array<Vec6, 18> leg_nodal_weights(const DeviceModel& m, bool on) {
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
  const auto& t = leg_topology();
  walk(t.branch_a);
  walk(t.branch_b);
  walk(t.chain);
  return w;
}

Condensed sma_leg(const DeviceModel& m, const LinkStiffnesses& ks, const LegPose& p, const JointSet& joints,
                  bool gravity) {
  const auto& topo = leg_topology();
  const auto weights = leg_nodal_weights(m, gravity);
  auto run = [&](const std::vector<LegStep>& steps, const Condensed* start, bool skip_merge_weight) {
    Condensed cur;
    bool have = start != nullptr;
    if (have) cur = *start;
    for (const auto& s : steps) {
      Vec6 fb = (s.b >= 0 && s.b <= kLegPlatform) ? weights[s.b] : Vec6::Zero();
      if (skip_merge_weight && s.b == topo.merge_node) fb.setZero();
      if (s.kind == LegStep::kBeam) {
        cur = sma_beam(have ? &cur : nullptr, p.link_frame[s.index], m.sections[s.index].length_m, ks[s.index], fb);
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
// Fixed-size state (at most 6 passive twists) so that the per-node hot path does not allocate.
struct VjmState {
  Mat6 c = Mat6::Zero();
  Mat6 xi = Mat6::Zero();  // the first m columns are the passive-joint twists
  int m = 0;
  Vec3 at = Vec3::Zero();  // where c and xi are referred to
  // A link of collinear segments is summed in its own frame first (one transport per link, not per segment).
  bool pending = false;
  int pending_end = -2;
  Vec3 pending_to;
  const Mat3* pending_frame = nullptr;
  Mat6 pending_c;
};

// Clamped-beam compliance referred to a point `s` further along the local x axis (the tip of a longer link):
// v' = v + s theta_z, w' = w - s theta_y (the sparse form of the twist transport).
void extend_local(Mat6& c, double s) {
  c(1, 1) += 2 * s * c(1, 5) + s * s * c(5, 5);
  c(1, 5) += s * c(5, 5);
  c(5, 1) = c(1, 5);
  c(2, 2) += -2 * s * c(2, 4) + s * s * c(4, 4);
  c(2, 4) += -s * c(4, 4);
  c(4, 2) = c(2, 4);
}

// C' = T C T^T and Xi' = T Xi for T = twist_transport(r) = [I S; 0 I], S = -[r]x, done block-wise.
void transport(VjmState& st, const Vec3& r) {
  if (r.squaredNorm() == 0) return;
  const Mat3 sk = -skew(r);
  const Mat3 a = st.c.topLeftCorner<3, 3>(), b = st.c.topRightCorner<3, 3>(), d = st.c.bottomRightCorner<3, 3>();
  const Mat3 sd = sk * d;
  const Mat3 bsd = b + sd;
  st.c.topLeftCorner<3, 3>() = a + sk * b.transpose() + b * sk.transpose() + sd * sk.transpose();
  st.c.topRightCorner<3, 3>() = bsd;
  st.c.bottomLeftCorner<3, 3>() = bsd.transpose();
  for (int i = 0; i < st.m; ++i) st.xi.col(i).head<3>() += sk * st.xi.col(i).tail<3>();
}

// Inverse of a symmetric positive definite 6x6 by 3x3 blocks and the Schur complement (closed-form 3x3 inverses:
// far faster than a general factorisation at this size). Returns false if a block is not positive definite.
bool spd_inverse(const Mat6& c, Mat6& out) {
  const Mat3 a = c.topLeftCorner<3, 3>(), b = c.topRightCorner<3, 3>(), d = c.bottomRightCorner<3, 3>();
  const double da = a.determinant();
  if (!(da > 0) || !(a(0, 0) > 0)) return false;
  const Mat3 ai = a.inverse();
  const Mat3 aib = ai * b;
  const Mat3 sc = d - b.transpose() * aib;
  const double ds = sc.determinant();
  if (!(ds > 0) || !(sc(0, 0) > 0)) return false;
  const Mat3 si = sc.inverse();
  const Mat3 tr = -aib * si;
  out.topLeftCorner<3, 3>() = ai - tr * aib.transpose();
  out.topRightCorner<3, 3>() = tr;
  out.bottomLeftCorner<3, 3>() = tr.transpose();
  out.bottomRightCorner<3, 3>() = si;
  return true;
}

template <int M>
Mat6 bordered_fixed(const Mat6& ci, const Mat6& xi_all) {
  const Eigen::Matrix<double, 6, M> xi = xi_all.leftCols<M>();
  const Eigen::Matrix<double, 6, M> cx = ci * xi;
  const Eigen::Matrix<double, M, M> s = xi.transpose() * cx;
  Mat6 k = ci - cx * s.inverse() * cx.transpose();
  return 0.5 * (k + k.transpose());
}

Mat6 bordered_stiffness(const VjmState& st) {
  const Mat6& c = st.c;
  const int m = st.m;
  // eq 2.35 / 3.74: K_c = top-left block of [C J_q; J_q^T 0]^-1. When C is positive definite this is
  // C^-1 - C^-1 J_q (J_q^T C^-1 J_q)^-1 J_q^T C^-1, computed without forming the bordered inverse.
  Mat6 ci;
  if (spd_inverse(c, ci)) {
    switch (m) {
      case 0: return ci;
      case 1: return bordered_fixed<1>(ci, st.xi);
      case 2: return bordered_fixed<2>(ci, st.xi);
      case 3: return bordered_fixed<3>(ci, st.xi);
      case 4: return bordered_fixed<4>(ci, st.xi);
      case 5: return bordered_fixed<5>(ci, st.xi);
      default: break;
    }
  }
  // Singular C (rigid links): invert the bordered matrix itself, with J_q scaled to C's magnitude so that
  // the pivots are comparable (the scaling leaves the top-left block of the inverse unchanged).
  using MatB = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 12, 12>;
  const double scale = std::max(c.cwiseAbs().maxCoeff(), 1e-300);
  MatB b = MatB::Zero(6 + m, 6 + m);
  b.topLeftCorner<6, 6>() = c;
  b.topRightCorner(6, m) = scale * st.xi.leftCols(m);
  b.bottomLeftCorner(m, 6) = scale * st.xi.leftCols(m).transpose();
  Eigen::FullPivLU<MatB> lu(b);
  lu.setThreshold(1e-10);
  if (!lu.isInvertible())
    throw std::runtime_error("the VJM chain is singular: its springs do not hold every non-passive direction");
  MatB rhs = MatB::Zero(6 + m, 6);
  rhs.topRows<6>() = Mat6::Identity();
  Mat6 k = lu.solve(rhs).topRows<6>();
  return 0.5 * (k + k.transpose());
}

void flush(VjmState& st) {
  if (!st.pending) return;
  transport(st, st.pending_to - st.at);
  st.at = st.pending_to;
  add_rotated_beam(st.c, *st.pending_frame, st.pending_c);
  st.pending = false;
}

using LinkCompliances = std::array<Mat6, kLinksPerLeg>;

LinkCompliances link_compliances(const DeviceModel& m) {
  LinkCompliances c;
  for (int i = 0; i < kLinksPerLeg; ++i) c[i] = cantilever_compliance_local(m.sections[i], m.material);
  return c;
}

void vjm_step(VjmState& st, const DeviceModel& m, const LinkCompliances* lc, const LegPose& p, const LegStep& s,
              const JointSet& joints) {
  if (s.kind == LegStep::kBeam) {
    const Mat3& frame = p.link_frame[s.index];
    const Vec3 to = node_pos(p, s.b);
    if (st.pending && s.a == st.pending_end && frame == *st.pending_frame) {
      extend_local(st.pending_c, m.sections[s.index].length_m);  // collinear continuation of the same link
    } else {
      flush(st);
      if (s.a == kLegGround) st.at = to;  // the chain starts at the clamped bracket's end
      st.pending = true;
      st.pending_frame = &frame;
      st.pending_c.setZero();
    }
    if (lc) st.pending_c += (*lc)[s.index];
    st.pending_end = s.b;
    st.pending_to = to;
    return;
  }
  flush(st);
  const Mat3& r = p.joint_frame[s.index];
  const JointStiffness& k = joints[s.index];
  for (int c = 0; c < 6; ++c) {
    if (std::isinf(k[c])) continue;
    const Vec3 axis = r.col(c % 3);
    if (k[c] > 0) {  // a joint spring: translational or rotational compliance along one axis of the joint frame
      (c < 3 ? st.c.topLeftCorner<3, 3>() : st.c.bottomRightCorner<3, 3>()) += axis * axis.transpose() / k[c];
    } else {
      if (st.m == 6) throw std::runtime_error("a VJM chain has more than six passive directions");
      st.xi.col(st.m).setZero();
      (c < 3 ? st.xi.col(st.m).head<3>() : st.xi.col(st.m).tail<3>()) = axis;
      ++st.m;
    }
  }
}

// Walks a branch; lc = nullptr treats the links as rigid (the thesis's reduced model).
void vjm_walk(VjmState& st, const DeviceModel& m, const LinkCompliances* lc, const LegPose& p,
              const std::vector<LegStep>& steps, const JointSet& joints) {
  for (const auto& s : steps) vjm_step(st, m, lc, p, s, joints);
  flush(st);
}

Mat6 vjm_leg(const DeviceModel& m, const LinkCompliances& lc, const LegPose& p, const JointSet& joints) {
  const auto& topo = leg_topology();
  VjmState a, b;
  vjm_walk(a, m, &lc, p, topo.branch_a, joints);
  vjm_walk(b, m, &lc, p, topo.branch_b, joints);
  // The parallelogram loop closes at N8: the two branches act in parallel there.
  const Mat6 k8 = bordered_stiffness(a) + bordered_stiffness(b);
  VjmState c;
  if (!spd_inverse(k8, c.c)) throw std::runtime_error("the parallelogram of a leg is not stiff in every direction");
  c.at = p.node[topo.merge_node];
  vjm_walk(c, m, &lc, p, topo.chain, joints);
  return bordered_stiffness(c);
}

Mat6 platform_sum(const DevicePose& pose, const std::array<Mat6, 3>& k_leg) {
  // K_W = sum T_i^T K_i T_i: each leg's stiffness moved from T_i to W_r.
  Mat6 k = Mat6::Zero();
  for (int i = 0; i < 3; ++i) {
    Condensed c{k_leg[i], Vec6::Zero()};
    transport_to(c, pose.legs[i].tip() - pose.wrist);
    k += c.k;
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
  if (kind == ModelKind::Sma) {
    const LinkStiffnesses ks = link_stiffnesses(m);
    for (int i = 0; i < 3; ++i) k[i] = sma_leg(m, ks, pose.legs[i], joints, false).k;
  } else {
    const LinkCompliances lc = link_compliances(m);
    for (int i = 0; i < 3; ++i) k[i] = vjm_leg(m, lc, pose.legs[i], joints);
  }
  return k;
}

Mat6 leg_stiffness(ModelKind kind, const DeviceModel& m, const DevicePose& pose, const JointSet& joints, int leg) {
  if (kind == ModelKind::Sma) return sma_leg(m, link_stiffnesses(m), pose.legs[leg], joints, false).k;
  return vjm_leg(m, link_compliances(m), pose.legs[leg], joints);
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
    st.at = p.node[topo.merge_node];
    if (!std::isinf(joints[0][5])) {
      const Vec6 axis = block_rotation(p.joint_frame[3]).col(5);
      st.c += axis * axis.transpose() / joints[0][5];
    }
    vjm_walk(st, m, nullptr, p, topo.chain, joints);
    try {
      total += bordered_stiffness(st);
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
  return sma_gravity_wrench(m, pose, std::array<JointSet, 3>{joints, joints, joints});
}

Vec6 sma_gravity_wrench(const DeviceModel& m, const DevicePose& pose, const std::array<JointSet, 3>& joints) {
  Vec6 f = Vec6::Zero();
  const LinkStiffnesses ks = link_stiffnesses(m);
  for (int i = 0; i < 3; ++i) {
    const Condensed c = sma_leg(m, ks, pose.legs[i], joints[i], true);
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

namespace {

// The whole device as one structure: every leg's beams (SMA) or rigid bodies with their 6-DoF virtual springs
// (VJM network), the joints, and the rigid platform.
DeviceStructure build_device(const DeviceModel& m, const DevicePose& pose, const JointSet& joints, bool vjm_network) {
  DeviceStructure d;
  std::array<std::array<int, 18>, 3> g;
  const auto& topo = leg_topology();
  for (int i = 0; i < 3; ++i) {
    const LegPose& p = pose.legs[i];
    g[i] = add_leg_nodes(d.structure, p);
    if (!vjm_network) {
      const auto weights = leg_nodal_weights(m, true);
      for (int n = 0; n < 18; ++n)
        if (weights[n].squaredNorm() > 0) d.gravity.push_back({g[i][n], weights[n]});
    }
    for (const auto* steps : {&topo.branch_a, &topo.branch_b, &topo.chain})
      for (const auto& s : *steps) {
        if (s.kind == LegStep::kJoint) {
          d.structure.joints.push_back({g[i][s.a], g[i][s.b], p.joint_frame[s.index], joints[s.index]});
        } else if (!vjm_network) {
          d.structure.beams.push_back({global(g[i], s.a), g[i][s.b], m.sections[s.index], m.material,
                                       p.link_frame[s.index]});
        } else {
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
  }
  return finish_platform(std::move(d), pose, g, vjm_network ? 0.0 : m.platform_mass_kg, m.gravity_m_s2);
}

}  // namespace

DeviceStructure build_sma_structure(const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  return build_device(m, pose, joints, false);
}

DeviceStructure build_vjm_network(const DeviceModel& m, const DevicePose& pose, const JointSet& joints) {
  return build_device(m, pose, joints, true);
}

}  // namespace stiffscope::analysis
