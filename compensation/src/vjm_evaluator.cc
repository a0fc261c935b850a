// compensation/vjm_evaluator.cc - see vjm_evaluator.hpp. The chain is the one of analysis::leg_topology (thesis Fig 3.7):
// two parallelogram branches (Wb1 j1 l11 j3 l21 | Wb2 j2 l12 j4) in parallel at N8, then l22 j5 link3 j6 link4 j7 to the
// platform. Along a branch the compliance C and the passive-joint twists Xi are carried to each joint (C' = T C T^T,
// Xi' = T Xi); a branch's stiffness is the top-left block of [C Xi; Xi^T 0]^-1 (eq 2.35).
#include "vjm_evaluator.hpp"

#include <cmath>
#include <stdexcept>
#include <tuple>

namespace stiffscope::compensation {

namespace an = analysis;
using an::Link;
using an::Mat3;
using an::Mat6;
using an::Vec3;
using an::Vec6;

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

namespace {

// Inverse of a symmetric positive definite 2H x 2H matrix through its H x H blocks (closed-form 2x2 and 3x3 inverses):
// false if it is not positive definite (a leading block or its Schur complement is not).
template <int H>
bool invert_spd_blocks(const Eigen::Matrix<double, 2 * H, 2 * H>& c, Eigen::Matrix<double, 2 * H, 2 * H>& out) {
  using M = Eigen::Matrix<double, H, H>;
  const M a = c.template topLeftCorner<H, H>(), b = c.template topRightCorner<H, H>();
  if (!(a(0, 0) > 0 && a.determinant() > 0)) return false;
  const M ai = a.inverse(), aib = ai * b;
  const M schur = c.template bottomRightCorner<H, H>() - b.transpose() * aib;
  if (!(schur(0, 0) > 0 && schur.determinant() > 0)) return false;
  const M si = schur.inverse(), off = -aib * si;
  out << ai - off * aib.transpose(), off, off.transpose(), si;
  return true;
}

}  // namespace

bool VjmEvaluator::invert_spd(const Mat6& c, Mat6& out) noexcept { return invert_spd_blocks<3>(c, out); }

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

// Branch b's two passive joints (j2 at N1, j4 at N7) both turn about the leg's y axis: at N7 their twists span the
// rotation about y and the translation along y x crank, so the wrenches that do no work on them are the forces along
// the crank and y and the moments about x and z. With P those four rows, K = P^T (P C P^T)^-1 P: eq 2.35's condensation
// (top-left block of [C Xi; Xi^T 0]^-1) in its projection form, one 4x4 inverse instead of a 6x6 and a 2x2.
// Column r of P has one entry, w[r] in row at[r] (column 4, the moment about y, has none).
bool pair_stiffness(const Mat6& c, double s1, double c1, Mat6& k) {
  const Vec6 u = s1 * c.col(0) + c1 * c.col(2);  // C p_0, p_0 = (crank, 0)
  constexpr int kKeep[3] = {1, 3, 5};
  Eigen::Matrix4d a, ai;
  a(0, 0) = s1 * u[0] + c1 * u[2];
  for (int i = 0; i < 3; ++i) {
    a(0, i + 1) = a(i + 1, 0) = u[kKeep[i]];
    for (int j = 0; j < 3; ++j) a(i + 1, j + 1) = c(kKeep[i], kKeep[j]);
  }
  if (!invert_spd_blocks<2>(a, ai)) return false;
  const int at[6] = {0, 1, 0, 2, -1, 3};
  const double w[6] = {s1, 1, c1, 1, 0, 1};
  for (int r = 0; r < 6; ++r)
    for (int q = 0; q < 6; ++q) k(r, q) = (at[r] < 0 || at[q] < 0) ? 0.0 : w[r] * w[q] * ai(at[r], at[q]);
  return true;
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

namespace {

// The {tx, ry, rz} block (rows and columns 0, 4, 5) of B L B^T: add_link's sum, only the entries the chain needs.
Mat3 link_block(const Mat3& r, const Mat6& l) {
  Mat3 x;
  x(0, 0) = r(0, 0) * r(0, 0) * l(0, 0) + r(0, 1) * r(0, 1) * l(1, 1) + r(0, 2) * r(0, 2) * l(2, 2);
  for (int a = 1; a < 3; ++a) {
    for (int b = a; b < 3; ++b)
      x(a, b) = x(b, a) = r(a, 0) * r(b, 0) * l(3, 3) + r(a, 1) * r(b, 1) * l(4, 4) + r(a, 2) * r(b, 2) * l(5, 5);
    x(0, a) = x(a, 0) = l(1, 5) * r(0, 1) * r(a, 2) + l(2, 4) * r(0, 2) * r(a, 1);
  }
  return x;
}

// X := G X G^T, the {tx, ry, rz} block of carry()'s T C T^T (rows 0, 4, 5 of T touch columns 0, 4, 5 only).
Mat3 carry_block(const Mat3& x, const Vec3& r) {
  Mat3 g = Mat3::Identity();
  g(0, 1) = r.z();
  g(0, 2) = -r.y();
  return g * x * g.transpose();
}

bool spd3_inverse(const Mat3& a, Mat3& out) {
  if (!(a(0, 0) > 0 && a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0) > 0 && a.determinant() > 0)) return false;
  out = a.inverse();
  return true;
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
  // The links whose frames do not move with the pose (leg frame, Fig 3.3): the brackets, l21 along x and l22 along z.
  const Mat3 f_base = frame(Vec3::UnitY(), Vec3::UnitX()), f_ex = frame(Vec3::UnitX(), Vec3::UnitY()),
             f_ez = frame(Vec3::UnitZ(), Vec3::UnitY());
  for (auto [out, l, f] : {std::tuple{&wb1_, Link::Wb1, &f_base}, {&wb2_, Link::Wb2, &f_base}, {&l21_, Link::l21, &f_ex},
                           {&l22_, Link::l22, &f_ez}}) {
    out->setZero();
    add_link(*out, *f, local_[static_cast<int>(l)]);
  }
  l22_block_ = link_block(f_ez, local_[static_cast<int>(Link::l22)]);
  for (int j = 0; j < an::kJointsPerLeg; ++j)
    for (int d = 0; d < 6; ++d) {
      const double k = joints[j][d];
      if (std::isinf(k)) continue;
      Joint& jt = joints_[j];
      if (k > 0) jt.springs[jt.n_springs++] = {d % 3, d >= 3, 1 / k};
      else jt.passive[jt.n_passive++] = {d % 3, d >= 3, 0};
    }
  // The projection forms apply when the passive joints are exactly the ones of the thesis's chain (each free about its
  // own axis only): j2 and j4 for branch b, j5, j6 and j7 for the chain; any other set takes the general condensation.
  auto only_rz = [&](int j) { return joints_[j].n_passive == 1 && joints_[j].passive[0].axis == 2 && joints_[j].passive[0].rotation; };
  pair_form_ = only_rz(1) && only_rz(3);
  planar_form_ = only_rz(4) && only_rz(5) && only_rz(6);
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


// The joint's springs in the {tx, ry, rz} block (its free directions do no work on f_x, m_y, m_z: see planar_leg).
void VjmEvaluator::add_joint_block(Mat3& x, int joint, const Mat3& f) const noexcept {
  const Joint& j = joints_[joint];
  for (int i = 0; i < j.n_springs; ++i) {
    const Vec3 a = f.col(j.springs[i].axis);
    const double c = j.springs[i].compliance;
    if (!j.springs[i].rotation) {
      x(0, 0) += c * a[0] * a[0];
      continue;
    }
    x(1, 1) += c * a[1] * a[1];
    x(2, 2) += c * a[2] * a[2];
    x(1, 2) += c * a[1] * a[2];
    x(2, 1) += c * a[1] * a[2];
  }
}

VjmEvaluator::Nodes VjmEvaluator::nodes(int leg, const LegAngles& q) const noexcept {
  const auto& g = m_->geometry;
  Nodes n;
  n.crank = Vec3(q.s1, 0, q.c1);
  n.d3 = Vec3(0, q.s3, q.c3);
  n.d4 = Vec3(0, q.s34, q.c34);
  n.n0 = Vec3(g.s_m[leg] - g.pivot_separation_m, g.p_m[leg], 0);
  n.n1 = Vec3(g.s_m[leg], g.p_m[leg], 0);
  n.n3 = n.n0 + g.crank_length_m * n.crank;
  n.n7 = n.n1 + g.crank_length_m * n.crank;
  n.n8 = n.n7 + g.coupler_extension_m * Vec3::UnitZ();
  n.n11 = n.n8 + m_->link3_length() * n.d3;
  n.n16 = n.n11 + m_->link4_length() * n.d4;
  return n;
}

// The parallelogram (two branches in parallel at N7): K_a + K_b at N7, leg frame.
bool VjmEvaluator::parallelogram(const Nodes& n, const LegAngles& q, Mat6& k) const noexcept {
  const Vec3 ex = Vec3::UnitX(), ey = Vec3::UnitY(), ez = Vec3::UnitZ();
  const Mat3 f_crank = frame(n.crank, ey), f_ex = frame(ex, ey), f_ez = frame(ez, ey);
  Chain a, b;
  a.c = wb1_;  // the clamped bracket (frame(ey, ex), pose-independent), its tip at N1
  add_joint(a, 0, f_crank);
  carry(a.c, a.xi, a.m, n.n3 - n.n0);
  add_link(a.c, f_crank, local_[static_cast<int>(Link::l11)]);
  add_joint(a, 2, f_ex);
  carry(a.c, a.xi, a.m, n.n7 - n.n3);
  a.c += l21_;  // along x: pose-independent
  b.c = wb2_;  // tip at N2
  add_joint(b, 1, f_crank);
  carry(b.c, b.xi, b.m, n.n7 - n.n1);
  add_link(b.c, f_crank, local_[static_cast<int>(Link::l12)]);
  add_joint(b, 3, f_ez);
  Mat6 ka, kb;
  const bool b_ok = pair_form_ ? pair_stiffness(b.c, q.s1, q.c1, kb) : branch_stiffness(b.c, b.xi, b.m, kb);
  if (!b_ok || !branch_stiffness(a.c, a.xi, a.m, ka)) return false;
  k = ka + kb;
  return true;
}

// One leg in its own frame (leg 1 of Fig 3.3), any joint set: its stiffness at its tip T_i (N16), leg frame.
bool VjmEvaluator::general_leg(const Nodes& n, const LegAngles& q, Mat6& k) const noexcept {
  const Vec3 ex = Vec3::UnitX();
  const Mat3 f3 = frame(n.d3, ex.cross(n.d3)), f5 = frame(n.d3, ex), f4 = frame(n.d4, ex);
  Chain c;
  Mat6 kpar;
  if (!parallelogram(n, q, kpar) || !invert_spd(kpar, c.c)) return false;
  carry(c.c, c.xi, c.m, n.n8 - n.n7);  // the parallelogram at N8, then the chain
  c.c += l22_;
  add_joint(c, 4, f5);
  carry(c.c, c.xi, c.m, n.n11 - n.n8);
  add_link(c.c, f3, link3_);
  add_joint(c, 5, f4);
  carry(c.c, c.xi, c.m, n.n16 - n.n11);
  add_link(c.c, f4, link4_);
  add_joint(c, 6, f4);
  return branch_stiffness(c.c, c.xi, c.m, k);
}

// The thesis's chain (planar_form_): its passive joints j5, j6 and j7 turn about the leg's x axis at points of the leg's
// y-z plane, so at N16 their twists span the translations along y and z and the rotation about x (the elbow is never
// straight: inverse_kinematics refuses it), and the wrenches doing no work on them are f_x, m_y and m_z. The chain's
// stiffness is then the inverse of its compliance's {tx, ry, rz} block, in those rows and columns (eq 2.35's
// condensation in its projection form, P picking coordinates), and only that block is carried: the parallelogram's
// part is the inverse of K_par's Schur complement of its {ty, tz, rx} block. Returns the 3x3 stiffness.
bool VjmEvaluator::planar_leg(const Nodes& n, const LegAngles& q, Mat3& m) const noexcept {
  const Vec3 ex = Vec3::UnitX();
  const Mat3 f3 = frame(n.d3, ex.cross(n.d3)), f5 = frame(n.d3, ex), f4 = frame(n.d4, ex);
  Mat6 kpar;
  if (!parallelogram(n, q, kpar)) return false;
  constexpr int kKeep[3] = {0, 4, 5}, kOther[3] = {1, 2, 3};
  Mat3 kk, ko, oo, ooi, s, cpar;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      kk(i, j) = kpar(kKeep[i], kKeep[j]);
      ko(i, j) = kpar(kKeep[i], kOther[j]);
      oo(i, j) = kpar(kOther[i], kOther[j]);
    }
  if (!spd3_inverse(oo, ooi)) return false;
  s = kk - ko * ooi * ko.transpose();
  if (!spd3_inverse(s, cpar)) return false;  // C_par's {tx, ry, rz} block at N7
  Mat3 x8 = l22_block_, x11 = link_block(f3, link3_), x16 = link_block(f4, link4_);
  add_joint_block(x8, 4, f5);
  add_joint_block(x11, 5, f4);
  add_joint_block(x16, 6, f4);
  const Mat3 a = carry_block(cpar, n.n16 - n.n7) + carry_block(x8, n.n16 - n.n8) + carry_block(x11, n.n16 - n.n11) + x16;
  return spd3_inverse(0.5 * (a + a.transpose()), m);
}

bool VjmEvaluator::stiffness(const Vec3& wrist, const std::array<LegAngles, 3>& legs, Mat6& k) const noexcept {
  k.setZero();
  for (int i = 0; i < 3; ++i) {
    const Nodes n = nodes(i, legs[i]);
    const std::array<int, 3>& to = axis_of_[i];  // the leg rotation permutes the axes (eq 3.75)
    Vec3 tip;
    for (int a = 0; a < 3; ++a) tip[to[a]] = n.n16[a];
    // K_W = sum T_i^T K_i T_i, T_i = [I S; 0 I], S = -[T_i - W_r]x (thesis eqs 2.26-2.30)
    const Mat3 s = -an::skew(tip - wrist);
    if (planar_form_) {  // K_i = P^T M P with P picking {tx, ry, rz} of the leg frame: T_i^T K_i T_i = Q^T M Q
      Mat3 m;
      if (!planar_leg(n, legs[i], m)) return false;
      Eigen::Matrix<double, 3, 6> qm = Eigen::Matrix<double, 3, 6>::Zero();
      qm(0, to[0]) = 1;
      qm.block<1, 3>(0, 3) = s.row(to[0]);
      qm(1, 3 + to[1]) = 1;
      qm(2, 3 + to[2]) = 1;
      k.noalias() += qm.transpose() * (m * qm);
      continue;
    }
    Mat6 kl, ki;
    if (!general_leg(n, legs[i], kl)) return false;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) ki(to[r % 3] + 3 * (r / 3), to[c % 3] + 3 * (c / 3)) = kl(r, c);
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
