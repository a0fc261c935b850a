// compensation/vjm_evaluator.cc - see vjm_evaluator.hpp. The chain is the one of analysis::leg_topology (thesis Fig 3.7):
// two parallelogram branches (Wb1 j1 l11 j3 l21 | Wb2 j2 l12 j4) in parallel at N8, then l22 j5 link3 j6 link4 j7 to the
// platform. Along a branch the compliance C and the passive-joint twists Xi are carried to each joint (C' = T C T^T,
// Xi' = T Xi); a branch's stiffness is the top-left block of [C Xi; Xi^T 0]^-1 (eq 2.35).
#include "vjm_evaluator.hpp"

#include <cmath>
#include <stdexcept>

namespace stiffscope::compensation {

namespace an = analysis;
using an::Link;
using an::Mat3;
using an::Mat6;
using an::Vec3;

struct VjmEvaluator::Chain {
  Mat6 c = Mat6::Zero();
  Mat6 xi = Mat6::Zero();
  int m = 0;
};

namespace {

Mat3 frame(const Vec3& x, const Vec3& z) {  // columns x, z cross x, z (orthonormal inputs)
  Mat3 f;
  f << x, z.cross(x), z;
  return f;
}

// C := T C T^T, Xi := T Xi with T = [I -[r]x; 0 I] (twist transport to a point r further on).
void carry(Mat6& c, Mat6& xi, int m, const Vec3& r) {
  const Mat3 s = -an::skew(r);
  const Mat3 b = c.topRightCorner<3, 3>() + s * c.bottomRightCorner<3, 3>();
  c.topLeftCorner<3, 3>() += s * c.bottomLeftCorner<3, 3>() + b * s.transpose();
  c.topRightCorner<3, 3>() = b;
  c.bottomLeftCorner<3, 3>() = b.transpose();
  for (int i = 0; i < m; ++i) xi.col(i).head<3>() += s * xi.col(i).tail<3>();
}

// C += B L B^T for a link compliance L in the link frame R (B = diag(R, R)). A cantilever's L (and a sum of collinear
// ones) has its diagonal and the two bending couplings (v, theta_z) and (w, theta_y) only (analysis/beam.cc).
void add_link(Mat6& c, const Mat3& r, const Mat6& l) {
  c.topLeftCorner<3, 3>() += r * l.diagonal().head<3>().asDiagonal() * r.transpose();
  c.bottomRightCorner<3, 3>() += r * l.diagonal().tail<3>().asDiagonal() * r.transpose();
  const Mat3 tr = l(1, 5) * r.col(1) * r.col(2).transpose() + l(2, 4) * r.col(2) * r.col(1).transpose();
  c.topRightCorner<3, 3>() += tr;
  c.bottomLeftCorner<3, 3>() += tr.transpose();
}

}  // namespace

// Inverse of a symmetric positive definite 6x6 through its 3x3 blocks (closed-form 3x3 inverses).
bool VjmEvaluator::invert_spd(const Mat6& c, Mat6& out) noexcept {
  const Mat3 a = c.topLeftCorner<3, 3>(), b = c.topRightCorner<3, 3>();
  if (!(a(0, 0) > 0 && a.determinant() > 0)) return false;
  const Mat3 ai = a.inverse(), aib = ai * b;
  const Mat3 schur = c.bottomRightCorner<3, 3>() - b.transpose() * aib;
  if (!(schur(0, 0) > 0 && schur.determinant() > 0)) return false;
  const Mat3 si = schur.inverse(), off = -aib * si;
  out << ai - off * aib.transpose(), off, off.transpose(), si;
  return true;
}

namespace {

template <int M>
Mat6 condense(const Mat6& ci, const Mat6& xi_all) {
  const Eigen::Matrix<double, 6, M> xi = xi_all.leftCols<M>(), cx = ci * xi;
  const Eigen::Matrix<double, M, M> s = xi.transpose() * cx;
  const Mat6 k = ci - cx * s.inverse() * cx.transpose();
  return 0.5 * (k + k.transpose());
}

bool branch_stiffness(const Mat6& c, const Mat6& xi, int m, Mat6& k) {
  Mat6 ci;
  if (!VjmEvaluator::invert_spd(c, ci)) return false;
  switch (m) {
    case 0: k = ci; return true;
    case 1: k = condense<1>(ci, xi); return true;
    case 2: k = condense<2>(ci, xi); return true;
    case 3: k = condense<3>(ci, xi); return true;
    case 4: k = condense<4>(ci, xi); return true;
    case 5: k = condense<5>(ci, xi); return true;
    default: return false;  // six passive directions: the chain is a mechanism
  }
}

// The compliance of collinear segments a, then b, ... summed at the far tip (v' = v + s theta_z, w' = w - s theta_y).
Mat6 collinear(const std::array<an::Mat6, an::kLinksPerLeg>& local, const an::DeviceModel& m, std::initializer_list<Link> seg) {
  Mat6 sum = Mat6::Zero();
  for (Link l : seg) {
    const double s = m.section(l).length_m;
    Mat6 t = Mat6::Identity();
    t(1, 5) = s;
    t(2, 4) = -s;
    sum = t * sum * t.transpose() + local[static_cast<int>(l)];
  }
  return sum;
}

}  // namespace

VjmEvaluator::VjmEvaluator(const an::DeviceModel& m, const an::JointSet& joints) : m_(&m) {
  for (int leg = 0; leg < 3; ++leg) {
    const Mat3 r = an::leg_rotation(leg);
    for (int a = 0; a < 3; ++a) {
      r.col(a).cwiseAbs().maxCoeff(&axis_of_[leg][a]);
      if (r(axis_of_[leg][a], a) != 1) throw std::invalid_argument("the leg rotations are not the axis permutations of eq 3.75");
    }
  }
  for (int i = 0; i < an::kLinksPerLeg; ++i) local_[i] = an::cantilever_compliance_local(m.sections[i], m.material);
  link3_ = collinear(local_, m, {Link::l31, Link::l32});
  link4_ = collinear(local_, m, {Link::l41, Link::l42, Link::l43, Link::l44});
  for (int j = 0; j < an::kJointsPerLeg; ++j)
    for (int d = 0; d < 6; ++d) {
      const double k = joints[j][d];
      if (std::isinf(k)) continue;
      Joint& jt = joints_[j];
      if (k > 0) jt.springs[jt.n_springs++] = {d % 3, d >= 3, 1 / k};
      else jt.passive[jt.n_passive++] = {d % 3, d >= 3, 0};
    }
}

void VjmEvaluator::add_joint(Chain& s, int joint, const Mat3& f) const noexcept {
  const Joint& j = joints_[joint];
  for (int i = 0; i < j.n_springs; ++i) {
    const Vec3 a = f.col(j.springs[i].axis);
    (j.springs[i].rotation ? s.c.bottomRightCorner<3, 3>() : s.c.topLeftCorner<3, 3>()) += j.springs[i].compliance * a * a.transpose();
  }
  for (int i = 0; i < j.n_passive && s.m < 6; ++i) {
    s.xi.col(s.m).setZero();
    (j.passive[i].rotation ? s.xi.col(s.m).tail<3>() : s.xi.col(s.m).head<3>()) = f.col(j.passive[i].axis);
    ++s.m;
  }
}

// One leg in its own frame (leg 1 of Fig 3.3), then turned to the base: its stiffness at T_i and T_i.
bool VjmEvaluator::leg(int leg, const LegAngles& q, Mat6& k_tip, Vec3& tip) const noexcept {
  const auto& g = m_->geometry;
  const Vec3 ex = Vec3::UnitX(), ey = Vec3::UnitY(), ez = Vec3::UnitZ();
  const Vec3 crank(q.s1, 0, q.c1);
  const Vec3 d3(0, q.s3, q.c3), d4(0, q.s34, q.c34);
  const Vec3 n0(g.s_m[leg] - g.pivot_separation_m, g.p_m[leg], 0), n1(g.s_m[leg], g.p_m[leg], 0);
  const Vec3 n3 = n0 + g.crank_length_m * crank, n7 = n1 + g.crank_length_m * crank;
  const Vec3 n8 = n7 + g.coupler_extension_m * ez, n11 = n8 + m_->link3_length() * d3, n16 = n11 + m_->link4_length() * d4;
  const Mat3 f_base = frame(ey, ex), f_crank = frame(crank, ey), f_ex = frame(ex, ey), f_ez = frame(ez, ey);
  const Mat3 f3 = frame(d3, ex.cross(d3)), f5 = frame(d3, ex), f4 = frame(d4, ex);
  auto link = [&](Chain& s, Link l, const Mat3& f) { add_link(s.c, f, local_[static_cast<int>(l)]); };
  Chain a, b, c;
  link(a, Link::Wb1, f_base);  // clamped bracket, its tip at N1
  add_joint(a, 0, f_crank);
  carry(a.c, a.xi, a.m, n3 - n0);
  link(a, Link::l11, f_crank);
  add_joint(a, 2, f_ex);
  carry(a.c, a.xi, a.m, n7 - n3);
  link(a, Link::l21, f_ex);
  link(b, Link::Wb2, f_base);  // tip at N2
  add_joint(b, 1, f_crank);
  carry(b.c, b.xi, b.m, n7 - n1);
  link(b, Link::l12, f_crank);
  add_joint(b, 3, f_ez);
  Mat6 ka, kb;
  if (!branch_stiffness(a.c, a.xi, a.m, ka) || !branch_stiffness(b.c, b.xi, b.m, kb) || !invert_spd(ka + kb, c.c)) return false;
  carry(c.c, c.xi, c.m, n8 - n7);  // the parallelogram at N8, then the chain
  link(c, Link::l22, f_ez);
  add_joint(c, 4, f5);
  carry(c.c, c.xi, c.m, n11 - n8);
  add_link(c.c, f3, link3_);
  add_joint(c, 5, f4);
  carry(c.c, c.xi, c.m, n16 - n11);
  add_link(c.c, f4, link4_);
  add_joint(c, 6, f4);
  Mat6 k;
  if (!branch_stiffness(c.c, c.xi, c.m, k)) return false;
  // To the base frame: the leg rotation permutes the axes, so B K B^T only moves entries.
  int to[6];
  for (int a = 0; a < 3; ++a) {
    to[a] = axis_of_[leg][a];
    to[a + 3] = axis_of_[leg][a] + 3;
    tip[to[a]] = n16[a];
  }
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) k_tip(to[i], to[j]) = k(i, j);
  return true;
}

bool VjmEvaluator::stiffness(const Vec3& wrist, const std::array<LegAngles, 3>& legs, Mat6& k) const noexcept {
  k.setZero();
  for (int i = 0; i < 3; ++i) {
    Mat6 ki;
    Vec3 tip;
    if (!leg(i, legs[i], ki, tip)) return false;
    // K_W = sum T_i^T K_i T_i, T_i = [I S; 0 I], S = -[T_i - W_r]x, by blocks (thesis eqs 2.26-2.30)
    const Mat3 s = -an::skew(tip - wrist);
    const Mat3 a = ki.topLeftCorner<3, 3>(), b = ki.topRightCorner<3, 3>();
    const Mat3 asb = a * s + b;
    k.topLeftCorner<3, 3>() += a;
    k.topRightCorner<3, 3>() += asb;
    k.bottomLeftCorner<3, 3>() += asb.transpose();
    k.bottomRightCorner<3, 3>() += s.transpose() * asb + b.transpose() * s + ki.bottomRightCorner<3, 3>();
  }
  k = 0.5 * (k + k.transpose());
  return true;
}

}  // namespace stiffscope::compensation
