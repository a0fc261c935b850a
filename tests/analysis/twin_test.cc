// The twin's effects, each against a closed form or a second computation.
#include <gtest/gtest.h>

#include <cmath>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "fixtures.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::dev;
using stiffscope_test::thesis;
const Vec3 kNode(0.16, 0.22, 0.28);
const Vec3 kTwinTestLoad(0, 0, -6.867);
Vec3 disp(const Effects& e, const Vec3& node = kNode, const Vec3& f = kTwinTestLoad, double seconds_since_reference = 0) {
  return twin_displacement(ModelKind::Vjm, apply_modulus(dev(), e.modulus_scale), thesis(), e, node, f, seconds_since_reference);
}
Vec3 nominal(const Vec3& node = kNode, const Vec3& f = kTwinTestLoad) {
  const Mat6 k = wrist_stiffness(ModelKind::Vjm, dev(), inverse_kinematics(dev(), node), thesis());
  Vec6 w = Vec6::Zero();
  w.head<3>() = f;
  return compliant_displacement(k, w).head<3>();
}
}  // namespace

TEST(Twin, NoEffectIsTheNominalModel) {
  const Vec3 d = disp(Effects{});
  EXPECT_LT((d - nominal()).norm(), 1e-12 * nominal().norm() + 1e-15);
  EXPECT_GT(nominal().norm(), 1e-5);  // the model is compliant enough for the checks below to mean something
}

TEST(Twin, CameraScaleScalesEveryDisplacementExactly) {
  Effects e;
  e.camera_scale = 1.01;
  for (const Vec3& f : {Vec3(6.867, 0, 0), Vec3(0, 6.867, 0), kTwinTestLoad}) {
    const Vec3 d = disp(e, kNode, f), d0 = nominal(kNode, f);
    EXPECT_LT((d - 1.01 * d0).norm(), 1e-12 * d0.norm());
  }
}

TEST(Twin, CameraRotationRotatesTheDisplacement) {
  Effects e;
  e.camera_rotation_rad = Vec3(0, 0, 0.01);
  const Vec3 d0 = nominal(), d = disp(e);
  const Vec3 expect(std::cos(0.01) * d0.x() - std::sin(0.01) * d0.y(), std::sin(0.01) * d0.x() + std::cos(0.01) * d0.y(),
                    d0.z());
  EXPECT_LT((d - expect).norm(), 1e-12 * d0.norm());
}

TEST(Twin, ClearanceAddsAForceIndependentStepOfTheLoadSign) {
  Effects e;
  e.clearance_m = Vec3(0, 0, 50e-6);
  e.clearance_contact_n_per_m = 1e6;
  for (double f : {2.0, 4.905, 6.867}) {
    for (double sign : {-1.0, 1.0}) {
      const Vec3 load(0, 0, sign * f);
      const Vec3 step = disp(e, kNode, load) - nominal(kNode, load);
      // closed form of the gap element: c tanh(F/F0) + F/k_c, tanh(40) = 1 to double precision
      EXPECT_NEAR(step.z(), sign * (50e-6 + f / 1e6), 1e-12) << f;
      EXPECT_NEAR(step.x(), 0, 1e-15);
    }
  }
  // the slope between two load levels is the nominal one plus the contact compliance
  const double slope = (disp(e, kNode, Vec3(0, 0, -6.867)) - disp(e, kNode, Vec3(0, 0, -2.0))).z() / -4.867;
  const double slope0 = (nominal(kNode, Vec3(0, 0, -6.867)) - nominal(kNode, Vec3(0, 0, -2.0))).z() / -4.867;
  EXPECT_NEAR(slope, slope0 + 1e-6, 1e-12);
}

TEST(Twin, ScalingEveryJointAndTheModulusScalesComplianceExactly) {
  // All springs (joints and links) at half stiffness: the compliance doubles exactly.
  Effects e;
  for (int leg = -1; leg < 0; ++leg)
    for (int j = 0; j < kJointsPerLeg; ++j)
      for (int q = 0; q < 6; ++q) e.joint_scales.push_back({j, q, leg, 0.5});
  e.modulus_scale = 0.5;
  for (const Vec3& f : {Vec3(6.867, 0, 0), Vec3(0, 6.867, 0), kTwinTestLoad}) {
    const Vec3 d = disp(e, kNode, f), d0 = nominal(kNode, f);
    EXPECT_LT((d - 2 * d0).norm(), 1e-8 * d0.norm());
  }
}

TEST(Twin, PerLegJointScaleAgreesWithAnEditedJointSet) {
  // Halving j1 rz on all three legs through the per-leg path = the model with the joint set edited by hand.
  Effects e;
  for (int leg = 0; leg < 3; ++leg) e.joint_scales.push_back({0, 5, leg, 0.5});
  e.joint_scales.push_back({4, 3, 1, 1.0});  // a no-op on leg 2 forces the per-leg assembly
  JointSet edited = thesis();
  edited[0][5] *= 0.5;
  const Mat6 k = wrist_stiffness(ModelKind::Vjm, dev(), inverse_kinematics(dev(), kNode), edited);
  Vec6 w = Vec6::Zero();
  w.head<3>() = kTwinTestLoad;
  const Vec3 expect = compliant_displacement(k, w).head<3>();
  EXPECT_LT((disp(e) - expect).norm(), 1e-9 * expect.norm());
  // a softer j1 on one leg only lies strictly between nominal and all legs
  Effects one;
  one.joint_scales.push_back({0, 5, 2, 0.5});
  const double z1 = disp(one).z(), z0 = nominal().z(), z3 = expect.z();
  EXPECT_LT(z1, z0);
  EXPECT_GT(z1, z3);
}

TEST(Twin, BaseComplianceAddsItsDiagonal) {
  Effects e;
  e.base_compliance.diagonal().head<3>() = Vec3(1e-5, 2e-5, 3e-5);  // base_compliance_mm_per_n in the YAML
  const Vec3 f(1.0, -2.0, 3.0);
  EXPECT_LT((disp(e, kNode, f) - nominal(kNode, f) - Vec3(1e-5, -4e-5, 9e-5)).norm(), 1e-15);
}

TEST(Twin, LoadTiltRotatesTheForce) {
  Effects e;
  e.load_tilt_rad = Vec3(0.02, 0, 0);  // about u1
  const Vec3 f_true(0, 6.867 * std::sin(0.02), -6.867 * std::cos(0.02));
  EXPECT_LT((disp(e) - nominal(kNode, f_true)).norm(), 1e-12 * nominal().norm());
  Effects about_axis;
  about_axis.load_tilt_rad = Vec3(0, 0, 0.02);  // about the load axis: no change
  EXPECT_LT((disp(about_axis) - nominal()).norm(), 1e-12 * nominal().norm());
}

TEST(Twin, EncoderErrorMovesTheNodeByTheCrankOffset) {
  Effects e;
  e.encoder_rad = Vec3(0.002, -0.001, 0.0005);
  const Vec3 t = true_node(dev(), kNode, e);
  const DevicePose pb = inverse_kinematics(dev(), kNode), pt = inverse_kinematics(dev(), t);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(pt.legs[i].theta1 - pb.legs[i].theta1, e.encoder_rad[i], 1e-9);
  EXPECT_GT((t - kNode).norm(), 1e-5);
  EXPECT_LT((disp(e) - nominal(t)).norm(), 1e-12 * nominal().norm());
}

TEST(Twin, DriftGrowsLinearlyWithTheTimeSinceTheReferenceCapture) {
  Effects e;
  e.drift_m_per_s = Vec3(1e-7, 0, -2e-7);
  EXPECT_LT((disp(e, kNode, kTwinTestLoad, 40) - disp(e, kNode, kTwinTestLoad, 0) - 40 * e.drift_m_per_s).norm(), 1e-15);
}

TEST(Twin, SimulatedNoiseHasTheRequestedSigmaAndTheRightMean) {
  const Plan p = load_plan(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/extended.yaml", dev());
  Effects e;
  e.noise_sigma_m = 20e-6;
  const Campaign c = simulate(ModelKind::Vjm, dev(), thesis(), e, p, 7);
  ASSERT_EQ(c.measurements.size(), p.items.size());
  double s2 = 0, mean = 0;
  int n = 0;
  for (const auto& x : c.measurements) {
    const Vec3 r = x.displacement_m - nominal(x.node_m, x.load_n);
    s2 += r.squaredNorm();
    mean += r.sum();
    n += 3;
    EXPECT_NEAR(x.covariance(0, 0), 4e-10, 1e-22);
  }
  const double sd = std::sqrt(s2 / n);
  EXPECT_NEAR(sd, 20e-6, 20e-6 * 4 / std::sqrt(2.0 * n));  // 4 sigma of the sample sd
  EXPECT_LT(std::abs(mean / n), 4 * 20e-6 / std::sqrt(n));
  validate_campaign(c, dev());  // what the simulator writes passes the loader's checks
}

TEST(Twin, EffectsFileIsReadAndBadFieldsNamed) {
  const Effects e = load_effects(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/effects/realistic.yaml");
  ASSERT_EQ(e.joint_scales.size(), 3u);  // j1 rz x5, j6 rx and ry x6
  EXPECT_EQ(e.joint_scales[0].joint, 0);
  EXPECT_EQ(e.joint_scales[0].dof, 5);
  EXPECT_DOUBLE_EQ(e.joint_scales[0].scale, 5.0);
  EXPECT_EQ(e.joint_scales[2].joint, 5);
  EXPECT_EQ(e.joint_scales[2].dof, 4);
  EXPECT_DOUBLE_EQ(e.joint_scales[2].scale, 6.0);
  EXPECT_DOUBLE_EQ(e.camera_scale, 1.0);  // not in the file: no effect
  EXPECT_NEAR(e.clearance_m.z(), 30e-6, 1e-18);
}
