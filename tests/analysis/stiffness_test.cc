// VJM and SMA: each against an independent computation (direct solution of the whole structure), against each
// other, and for the properties a stiffness matrix must have.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"

using namespace stiffscope::analysis;

namespace {

const DeviceModel& stiffness_model() {
  static const DeviceModel m = load_device(default_device_path());
  return m;
}

double rel_norm(const Mat6& a, const Mat6& b) { return (a - b).norm() / b.norm(); }

Vec6 force(int axis, double f) {
  Vec6 w = Vec6::Zero();
  w[axis] = f;
  return w;
}

JointSet all_rigid() {
  JointSet j;
  for (auto& k : j) k = JointStiffness::Constant(kRigid);
  return j;
}

// Direct static equilibrium of the whole structure under a finite (6.867 N) and a tiny (1e-6 N) load along each
// axis: displacement / load must equal K^-1 for both.
void expect_same_slope(const DeviceStructure& d, const Mat6& k) {
  const double loads[2] = {6.867, 1e-6};
  std::vector<NodalWrenches> cases;
  for (double f : loads)
    for (int axis = 0; axis < 3; ++axis) cases.push_back({{d.wrist_node, force(axis, f)}});
  const auto x = solve_static(d.structure, cases);
  for (int c = 0; c < 6; ++c) {
    const Vec6 x_direct = x[c].segment<6>(6 * d.wrist_node) / loads[c / 3];
    const Vec6 x_k = compliant_displacement(k, force(c % 3, 1.0));
    EXPECT_LT((x_direct - x_k).norm() / x_k.norm(), 1e-6) << "axis " << c % 3 << " load " << loads[c / 3];
  }
}

class EveryNode : public ::testing::TestWithParam<std::tuple<int, std::string>> {};

}  // namespace

TEST_P(EveryNode, FastSmaEqualsTheCondensedFullSystem) {
  const auto [node, set] = GetParam();
  const Vec3 w = thesis_grid(stiffness_model())[node];
  const DevicePose p = inverse_kinematics(stiffness_model(), w);
  const Mat6 fast = sma_stiffness(stiffness_model(), p, stiffness_model().joint_set(set));
  const DeviceStructure full = build_sma_structure(stiffness_model(), p, stiffness_model().joint_set(set));
  EXPECT_LT(rel_norm(fast, condensed_stiffness(full.structure, full.wrist_node)), 1e-8);
  expect_same_slope(full, fast);
}

TEST_P(EveryNode, VjmEqualsItsSpringNetworkSolvedDirectly) {
  const auto [node, set] = GetParam();
  const DevicePose p = inverse_kinematics(stiffness_model(), thesis_grid(stiffness_model())[node]);
  const Mat6 k = vjm_stiffness(stiffness_model(), p, stiffness_model().joint_set(set));
  expect_same_slope(build_vjm_network(stiffness_model(), p, stiffness_model().joint_set(set)), k);
}

TEST_P(EveryNode, BothModelsAreSymmetricPositiveDefiniteAndAgree) {
  const auto [node, set] = GetParam();
  const DevicePose p = inverse_kinematics(stiffness_model(), thesis_grid(stiffness_model())[node]);
  const Mat6 kv = vjm_stiffness(stiffness_model(), p, stiffness_model().joint_set(set));
  const Mat6 ks = sma_stiffness(stiffness_model(), p, stiffness_model().joint_set(set));
  for (const Mat6& k : {kv, ks}) {
    EXPECT_LT((k - k.transpose()).norm() / k.norm(), 1e-12);
    // translational block of the compliance (what a camera sees) and the whole matrix are PD
    const Mat6 c = k.inverse();
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(c.topLeftCorner<3, 3>()).eigenvalues().minCoeff(), 0);
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat6>(k).eigenvalues().minCoeff(), 0);
  }
  // Both are exact for Euler-Bernoulli links and ideal joints, so they must coincide.
  EXPECT_LT(rel_norm(kv, ks), 1e-6);
}

INSTANTIATE_TEST_SUITE_P(Grid27, EveryNode,
                         ::testing::Combine(::testing::Range(0, 27), ::testing::Values("thesis", "rigid")));

TEST(SerialChain, RigidJointedLegSmaEqualsVjm) {
  // Every joint rigid: each leg is a rigid-jointed frame of 12 beams (with the parallelogram loop).
  for (const Vec3& w : {Vec3(0.16, 0.22, 0.28), Vec3(0.25, 0.19, 0.17)}) {
    const DevicePose p = inverse_kinematics(stiffness_model(), w);
    const auto ks = leg_stiffness(ModelKind::Sma, stiffness_model(), p, all_rigid());
    const auto kv = leg_stiffness(ModelKind::Vjm, stiffness_model(), p, all_rigid());
    for (int leg = 0; leg < 3; ++leg) EXPECT_LT(rel_norm(kv[leg], ks[leg]), 1e-6) << leg;
  }
}

TEST(Gravity, CondensedGravityWrenchReproducesTheDirectSolution) {
  const DevicePose p = inverse_kinematics(stiffness_model(), Vec3(0.24, 0.18, 0.26));
  const JointSet& j = stiffness_model().joint_set("thesis");
  const Vec6 x = compliant_displacement(sma_stiffness(stiffness_model(), p, j), sma_gravity_wrench(stiffness_model(), p, j));
  const DeviceStructure full = build_sma_structure(stiffness_model(), p, j);
  const Vec6 x_direct = solve_static(full.structure, full.gravity).segment<6>(6 * full.wrist_node);
  EXPECT_LT((x - x_direct).norm() / x_direct.norm(), 1e-6);
  EXPECT_LT(x[2], 0);  // the device sags under its own weight
}

TEST(ThesisComparison, MagnitudeAndTrendUnderTheThesisLoad) {
  const double f = stiffness_model().default_force_n;
  auto disp = [&](const Vec3& w, const std::string& set, int axis, double sign) {
    const DevicePose p = inverse_kinematics(stiffness_model(), w);
    return sign * compliant_displacement(sma_stiffness(stiffness_model(), p, stiffness_model().joint_set(set)), force(axis, sign * f))[axis];
  };
  const Vec3 folded(0.16, 0.16, 0.16), extended(0.28, 0.28, 0.28);
  const double sign[3] = {+1, +1, -1};
  for (int axis = 0; axis < 3; ++axis) {
    // thesis joints: millimetres (measured 0.5-3.5 mm, thesis VJM 0.37-2.8 mm), growing towards the extended corner
    const double a = disp(folded, "thesis", axis, sign[axis]), b = disp(extended, "thesis", axis, sign[axis]);
    EXPECT_GT(a, 0.3e-3);
    EXPECT_LT(b, 10e-3);
    EXPECT_GT(b, a);
    // links only: tenths of a millimetre, not the thesis's 1e-7 mm
    const double c = disp(folded, "rigid", axis, sign[axis]), d = disp(extended, "rigid", axis, sign[axis]);
    EXPECT_GT(c, 0.005e-3);
    EXPECT_LT(d, 1.0e-3);
    EXPECT_GT(d, c);
  }
}

TEST(ThesisReducedVjm, RunsAndDiffersFromTheFullModel) {
  const DevicePose p = inverse_kinematics(stiffness_model(), Vec3(0.22, 0.22, 0.22));
  const Mat6 kt = vjm_thesis_stiffness(stiffness_model(), p, stiffness_model().joint_set("thesis"));
  EXPECT_LT((kt - kt.transpose()).norm(), 1e-9 * kt.norm());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat6>(kt).eigenvalues().minCoeff(), 0);
  EXPECT_GT(rel_norm(kt, vjm_stiffness(stiffness_model(), p, stiffness_model().joint_set("thesis"))), 0.05);
  EXPECT_THROW(vjm_thesis_stiffness(stiffness_model(), p, stiffness_model().joint_set("rigid")), std::runtime_error);
}

// The braked actuator alone (every other joint rigid, links made 10^4 times stiffer): the wrist moves along u_i by
// the crank lever, dW_i/dtheta_i1 = l cos(theta_i1) (eq 3.1), so C_ii = (l cos theta_i1)^2 / K_brake in closed form.
// With the thesis's KQ4 = 11.0974 N m/rad this is 2.61 mm at the centre under 6.867 N - near the top of issue 2's
// 0.3-3 mm band before any tilt compliance is added (MODEL.md, "Results and the thesis").
TEST(ThesisComparison, BrakeAloneGivesTheCrankLeverClosedForm) {
  const DeviceModel stiff_links = apply_modulus(stiffness_model(), 1e4);
  const double k_brake = stiffness_model().joint_set("thesis")[0][5];
  JointSet j = all_rigid();
  for (int joint = 1; joint < kJointsPerLeg; ++joint) j[joint][5] = stiffness_model().joint_set("rigid")[joint][5];  // passive axes
  j[0][5] = k_brake;
  const double l = stiffness_model().geometry.crank_length_m;
  for (const Vec3& w : {Vec3(0.22, 0.22, 0.22), Vec3(0.16, 0.25, 0.28), Vec3(0.28, 0.19, 0.17)}) {
    const DevicePose p = inverse_kinematics(stiff_links, w);
    for (const ModelKind kind : {ModelKind::Vjm, ModelKind::Sma}) {
      const Mat6 c = wrist_stiffness(kind, stiff_links, p, j).inverse();
      for (int i = 0; i < 3; ++i) {
        const double lever = l * std::cos(p.legs[i].theta1);
        EXPECT_NEAR(c(i, i) / (lever * lever / k_brake), 1.0, 1e-3) << "leg " << i + 1 << " at " << w.transpose();
      }
    }
  }
  const double centre_mm = 1e3 * stiffness_model().default_force_n * l * l / k_brake;
  EXPECT_GT(centre_mm, 2.6);
  EXPECT_LT(centre_mm, 2.62);
}

// The lengths the thesis leaves unstated do not move the thesis-joint map: E (with S = home + E) shifts every leg
// rigidly, and P can only vary inside the narrow window where every grid node stays reachable. Over that freedom the
// along-load displacement under 6.867 N stays 2.1-6.7 mm, so issue 2's 0.3-3 mm band cannot be reached by a
// geometry choice, only by other joint stiffness values (MODEL.md).
TEST(ThesisComparison, UnstatedLengthsDoNotMoveTheThesisJointMap) {
  const double f = stiffness_model().default_force_n;
  const double sign[3] = {+1, +1, -1};
  auto map_range = [&](const DeviceModel& m) {
    double lo = 1e9, hi = 0;
    for (const Vec3& w : thesis_grid(m)) {
      const Mat6 k = vjm_stiffness(m, inverse_kinematics(m, w), m.joint_set("thesis"));
      for (int a = 0; a < 3; ++a) {
        const double d = sign[a] * compliant_displacement(k, force(a, sign[a] * f))[a];
        lo = std::min(lo, d);
        hi = std::max(hi, d);
      }
    }
    return std::pair{lo, hi};
  };
  for (const double e : {0.0, 0.025, 0.06})
    for (const double pp : {0.072, 0.079, 0.09}) {
      DeviceModel m = stiffness_model();
      m.geometry.platform_offset_e_m = e;
      m.geometry.s_m.fill(m.geometry.home_m + e);
      m.geometry.p_m.fill(pp);
      const auto [lo, hi] = map_range(m);
      EXPECT_GT(lo, 2.1e-3) << "E " << e << " P " << pp;
      EXPECT_GT(hi, 6.0e-3) << "E " << e << " P " << pp;
      EXPECT_LT(hi, 6.7e-3) << "E " << e << " P " << pp;
    }
  for (const double pp : {0.065, 0.10}) {  // outside the window some grid node is out of reach
    DeviceModel m = stiffness_model();
    m.geometry.p_m.fill(pp);
    EXPECT_THROW(map_range(m), std::runtime_error) << "P " << pp;
  }
}
