// The exact path against analysis: direct kinematics (eq 3.1), the reachability check against inverse_kinematics's
// refusals, and the compliant displacement against analysis's VJM and SMA (K solved by analysis's own LDLT).
#include <gtest/gtest.h>

#include <random>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/compensation/compensator.hpp"

namespace {

using namespace stiffscope::compensation;
namespace an = stiffscope::analysis;

double rel(const Vec6& a, const Vec6& b) { return (a - b).norm() / b.norm(); }

struct ExactCall {
  std::array<double, 3> crank;
  Vec6 wrench;
};

// n random crank triples over +-1.1 rad (some unreachable) and wrenches up to 10 N and 0.5 N m per axis.
std::vector<ExactCall> exact_calls(std::uint64_t seed, int n) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> th(-1.1, 1.1), f(-10, 10);
  std::vector<ExactCall> v(n);
  for (ExactCall& x : v) {
    x.crank = {th(rng), th(rng), th(rng)};
    x.wrench << f(rng), f(rng), f(rng), 0.05 * f(rng), 0.05 * f(rng), 0.05 * f(rng);
  }
  return v;
}

TEST(CompensationExact, TheDisplacementIsAnalysisVjmAndSmaToOneInABillion) {
  const an::DeviceModel m = an::load_device(an::default_device_path());
  for (an::ModelKind kind : {an::ModelKind::Vjm, an::ModelKind::Sma}) {
    CompensatorOptions o;
    o.model = kind;
    const Compensator c(m, o);
    int n = 0;
    double worst = 0;
    for (const auto& [crank, w] : exact_calls(11, kind == an::ModelKind::Vjm ? 3000 : 300)) {
      const Compensation r = c.compensate_exact(crank, w);
      if (r.flags & kUnreachable) continue;
      const Vec3 wrist = an::wrist_from_actuators(m, crank);
      ASSERT_LT((r.wrist_m - wrist).norm(), 1e-15);
      const an::DevicePose pose = an::inverse_kinematics(m, wrist);
      for (int leg = 0; leg < 3; ++leg) ASSERT_NEAR(pose.legs[leg].theta1, crank[leg], 1e-12);
      const Vec6 truth = an::compliant_displacement(an::wrist_stiffness(kind, m, pose, m.joint_set("thesis")), w);
      worst = std::max(worst, rel(r.displacement, truth));
      EXPECT_LT((r.corrected_wrist_m - (wrist + truth.head<3>())).norm(), 1e-9 * truth.head<3>().norm() + 1e-15);
      ++n;
    }
    EXPECT_GT(n, 100);
    EXPECT_LT(worst, 1e-9) << an::model_name(kind);
    std::printf("%s: %d poses, worst relative difference to analysis %.2e\n", an::model_name(kind), n, worst);
  }
}

// The evaluator's projection forms (branch b's two parallel passive axes, the chain's three) hold for the joint sets
// whose free directions are the joints' own axes; any other set takes the general condensation. Every form against the
// literal reference, analysis::vjm_stiffness (the chain in base coordinates, eq 2.35 through its KKT system).
TEST(CompensationExact, EveryFormOfTheEvaluatorIsAnalysisVjmForItsJointSet) {
  an::DeviceModel m = an::load_device(an::default_device_path());
  an::JointSet b_spring = m.joint_set("thesis"), chain_spring = b_spring, both = b_spring;
  b_spring[3][5] = 40.0;      // j4 about its axis: branch b keeps one passive joint (general form)
  chain_spring[5][5] = 25.0;  // j6 about its axis: the chain keeps two (general form)
  both[1][5] = 60.0;
  both[6][2] = 2e5;           // j7 along its axis: a translational spring in the chain
  both[6][5] = 15.0;
  m.joint_sets["b_spring"] = b_spring;
  m.joint_sets["chain_spring"] = chain_spring;
  m.joint_sets["both"] = both;
  for (const char* set : {"thesis", "rigid", "b_spring", "chain_spring", "both"}) {
    CompensatorOptions o;
    o.joints = set;
    const Compensator c(m, o);
    int n = 0;
    double worst = 0;
    for (const auto& [crank, w] : exact_calls(21, 500)) {
      const Compensation r = c.compensate_exact(crank, w);
      if (r.flags & kUnreachable) continue;
      const an::DevicePose pose = an::inverse_kinematics(m, an::wrist_from_actuators(m, crank));
      const Vec6 truth = an::compliant_displacement(an::vjm_stiffness(m, pose, m.joint_set(set)), w);
      worst = std::max(worst, rel(r.displacement, truth));
      ++n;
    }
    EXPECT_GT(n, 100) << set;
    EXPECT_LT(worst, 1e-9) << set;
    std::printf("joint set %s: %d poses, worst relative difference to analysis's VJM %.2e\n", set, n, worst);
  }
}

TEST(CompensationExact, UnreachableIsFlaggedExactlyWhereInverseKinematicsRefuses) {
  const an::DeviceModel m = an::load_device(an::default_device_path());
  const Compensator c(m);
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> th(-1.45, 1.45);
  int refused = 0, accepted = 0;
  for (int i = 0; i < 20000; ++i) {
    const std::array<double, 3> crank{th(rng), th(rng), th(rng)};
    const Vec3 wrist = an::wrist_from_actuators(m, crank);
    bool throws = false;
    try {
      an::inverse_kinematics(m, wrist);
    } catch (const an::KinematicsError&) {
      throws = true;
    }
    const Compensation r = c.compensate_exact(crank, Vec6::Zero());
    ASSERT_EQ(throws, (r.flags & kUnreachable) != 0) << crank[0] << " " << crank[1] << " " << crank[2];
    (throws ? refused : accepted)++;
    if (!throws) {
      const bool in_box = (wrist.array() >= m.geometry.workspace_min_m - 1e-9).all() &&
                          (wrist.array() <= m.geometry.workspace_max_m + 1e-9).all();
      EXPECT_EQ(in_box, (r.flags & kOutsideWorkspace) == 0);
    }
  }
  EXPECT_GT(refused, 1000);
  EXPECT_GT(accepted, 1000);
}

TEST(CompensationExact, TorquesAreTheHandsReactionThroughTheJacobianTranspose) {
  const Compensator c = Compensator::from_file(an::default_device_path());
  const std::array<double, 3> crank{0.3, -0.2, 0.5};
  const Vec3 tau(0.1, -0.2, 0.3);
  // Virtual work, by finite differences of eq 3.1: the motors' tau holds the hand's load F when tau . dtheta = -F . dW.
  const Vec3 f = c.force_from_torques(crank, tau);
  for (int i = 0; i < 3; ++i) {
    std::array<double, 3> a = crank, b = crank;
    a[i] += 1e-6;
    b[i] -= 1e-6;
    const Vec3 dw = (c.wrist_from_cranks(a) - c.wrist_from_cranks(b)) / 2e-6;
    EXPECT_NEAR(tau[i], -f.dot(dw), 1e-8);
  }
  Vec6 w = Vec6::Zero();
  w.head<3>() = f;
  const Compensation a = c.compensate_torques(crank, tau), b = c.compensate(crank, w);
  EXPECT_EQ(a.displacement, b.displacement);
}

TEST(CompensationExact, FlagsAndOptionsSayWhatTheyMean) {
  const an::DeviceModel m = an::load_device(an::default_device_path());
  CompensatorOptions o;
  o.include_gravity = true;
  const Compensator g(m, o);
  const Compensator plain(m);
  const std::array<double, 3> home{0, 0, 0};
  const Compensation with = g.compensate(home, Vec6::Zero()), without = plain.compensate(home, Vec6::Zero());
  EXPECT_TRUE(with.gravity_included);
  EXPECT_FALSE(without.gravity_included);
  EXPECT_EQ(without.displacement, Vec6::Zero());
  // The weight pulls the handle down (u3 is vertical, gravity -u3) by the model's compliance times the SMA's wrench.
  const an::DevicePose pose = an::inverse_kinematics(m, Vec3::Constant(0.22));
  const Vec6 truth = an::compliant_displacement(an::vjm_stiffness(m, pose, m.joint_set("thesis")),
                                                an::sma_gravity_wrench(m, pose, m.joint_set("thesis")));
  EXPECT_LT(with.displacement[2], 0);
  EXPECT_LT(rel(with.displacement, truth), 1e-9);
  Vec6 big = Vec6::Zero();
  big[0] = 7;
  EXPECT_EQ(plain.compensate(home, big).flags, kForceBeyondRange);
  big[0] = 6.8;
  EXPECT_EQ(plain.compensate(home, big).flags, kValid);
  Vec6 nan = Vec6::Zero();
  nan[4] = std::nan("");
  EXPECT_EQ(plain.compensate(home, nan).flags, kInvalidInput);
  EXPECT_EQ(validity_text(kOutsideWorkspace | kNearSingularity), "outside workspace, near singularity");
  CompensatorOptions bad;
  bad.near_singularity_rad = -1;
  try {
    Compensator x(m, bad);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("near_singularity_rad"), std::string::npos);
  }
  bad = {};
  bad.joints = "nonesuch";
  EXPECT_THROW(Compensator(m, bad), std::invalid_argument);
}

}  // namespace
