// SMA against closed-form Euler-Bernoulli results: cantilevers and an L-frame.
#include <gtest/gtest.h>

#include "stiffscope/analysis/hiphad.hpp"

using namespace stiffscope::analysis;

namespace {

const Material kAl{70e9, 26e9, 2700};
const Section kSec{0.3, 2e-4, 3e-9, 7e-9, 5e-9};

double rel(double a, double b) { return std::abs(a - b) / std::max(std::abs(b), 1e-300); }

// A clamped beam from the origin along `axis`, split into n elements; returns (structure, tip node).
std::pair<Structure, int> cantilever(int n, const Mat3& frame) {
  Structure s;
  int prev = Structure::kGround;
  for (int i = 1; i <= n; ++i) {
    const int node = s.add_node(frame.col(0) * kSec.length_m * i / n);
    Section part = kSec;
    part.length_m = kSec.length_m / n;
    s.beams.push_back({prev, node, part, kAl, frame});
    prev = node;
  }
  return {s, prev};
}

Mat3 some_rotation() {
  return (Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()) * Eigen::AngleAxisd(-1.1, Vec3::UnitZ()))
      .toRotationMatrix();
}

}  // namespace

TEST(Cantilever, TipDisplacementsMatchClosedForm) {
  const double L = kSec.length_m, E = kAl.youngs_modulus_pa, G = kAl.shear_modulus_pa, P = 3.7, M = 0.9;
  for (int n : {1, 4, 9}) {
    const Mat3 r = some_rotation();
    auto [s, tip] = cantilever(n, r);
    auto load = [&](const Vec3& f_local, const Vec3& m_local) {
      Vec6 w;
      w << r * f_local, r * m_local;
      const Eigen::VectorXd x = solve_static(s, {{tip, w}});
      Vec6 local;
      local << r.transpose() * x.segment<3>(6 * tip), r.transpose() * x.segment<3>(6 * tip + 3);
      return local;
    };
    Vec6 a = load(Vec3(P, 0, 0), Vec3::Zero());
    EXPECT_LT(rel(a[0], P * L / (E * kSec.area_m2)), 1e-9) << n;
    Vec6 b = load(Vec3(0, P, 0), Vec3::Zero());
    EXPECT_LT(rel(b[1], P * L * L * L / (3 * E * kSec.iz_m4)), 1e-9) << n;
    EXPECT_LT(rel(b[5], P * L * L / (2 * E * kSec.iz_m4)), 1e-9) << n;
    Vec6 c = load(Vec3(0, 0, P), Vec3::Zero());
    EXPECT_LT(rel(c[2], P * L * L * L / (3 * E * kSec.iy_m4)), 1e-9) << n;
    EXPECT_LT(rel(c[4], -P * L * L / (2 * E * kSec.iy_m4)), 1e-9) << n;
    Vec6 t = load(Vec3::Zero(), Vec3(M, 0, 0));
    EXPECT_LT(rel(t[3], M * L / (G * kSec.j_m4)), 1e-9) << n;
    Vec6 mz = load(Vec3::Zero(), Vec3(0, 0, M));
    EXPECT_LT(rel(mz[1], M * L * L / (2 * E * kSec.iz_m4)), 1e-9) << n;
    EXPECT_LT(rel(mz[5], M * L / (E * kSec.iz_m4)), 1e-9) << n;
  }
}

TEST(Cantilever, ClosedFormComplianceInvertsElementStiffness) {
  const Mat6 k = cantilever_stiffness_local(kSec, kAl), c = cantilever_compliance_local(kSec, kAl);
  EXPECT_LT((k * c - Mat6::Identity()).norm(), 1e-9);
}

// L-frame: member 1 (length a) along x clamped at the origin, member 2 (length b) along y from the corner.
TEST(LFrame, OutOfPlaneAndInPlaneLoadsMatchClosedForm) {
  const double a = 0.25, b = 0.18, P = 2.5, E = kAl.youngs_modulus_pa, G = kAl.shear_modulus_pa;
  Section s1 = kSec, s2 = kSec;
  s1.length_m = a;
  s2.length_m = b;
  s2.iy_m4 = 4e-9;
  s2.iz_m4 = 9e-9;
  // member frames: x along the member, z = global z for both
  Mat3 f1 = Mat3::Identity(), f2;
  f2.col(0) = Vec3::UnitY();
  f2.col(1) = -Vec3::UnitX();
  f2.col(2) = Vec3::UnitZ();
  for (bool through_joint : {false, true}) {
    Structure s;
    const int corner = s.add_node(Vec3(a, 0, 0));
    int start2 = corner;
    if (through_joint) {  // the same frame built with a fully rigid joint (Lagrange multipliers, eq 2.10)
      start2 = s.add_node(Vec3(a, 0, 0));
      s.joints.push_back({corner, start2, some_rotation(), JointStiffness::Constant(kRigid)});
    }
    const int tip = s.add_node(Vec3(a, b, 0));
    s.beams.push_back({Structure::kGround, corner, s1, kAl, f1});
    s.beams.push_back({start2, tip, s2, kAl, f2});
    // out of plane, P along z: both bend, member 1 twists under P b
    Vec6 wz = Vec6::Zero();
    wz[2] = P;
    double dz = solve_static(s, {{tip, wz}})[6 * tip + 2];
    double dz_cf = P * b * b * b / (3 * E * s2.iy_m4) + P * a * a * a / (3 * E * s1.iy_m4) + P * b * b * a / (G * s1.j_m4);
    EXPECT_LT(rel(dz, dz_cf), 1e-9) << through_joint;
    // in plane, P along x: member 2 bends (I_z of member 2), member 1 stretches and bends under -P b
    Vec6 wx = Vec6::Zero();
    wx[0] = P;
    double dx = solve_static(s, {{tip, wx}})[6 * tip + 0];
    double dx_cf = P * a / (E * s1.area_m2) + P * b * b * a / (E * s1.iz_m4) + P * b * b * b / (3 * E * s2.iz_m4);
    EXPECT_LT(rel(dx, dx_cf), 1e-9) << through_joint;
  }
}

TEST(Structure, MechanismIsReportedNotSolved) {
  Structure s;
  const int n1 = s.add_node(Vec3(0.1, 0, 0)), n2 = s.add_node(Vec3(0.1, 0, 0)), n3 = s.add_node(Vec3(0.2, 0, 0));
  Section sec = kSec;
  sec.length_m = 0.1;
  s.beams.push_back({Structure::kGround, n1, sec, kAl, Mat3::Identity()});
  JointStiffness hinge = JointStiffness::Constant(kRigid);
  hinge[5] = kFree;
  s.joints.push_back({n1, n2, Mat3::Identity(), hinge});
  s.joints.push_back({n2, n3, Mat3::Identity(), JointStiffness::Constant(kFree)});  // floating node
  Vec6 w = Vec6::Zero();
  w[1] = 1;
  EXPECT_THROW(solve_static(s, {{n3, w}}), std::runtime_error);
}
