// The twin's non-linear effects (joint dead zones, gravity preload) against the literal structure, closed forms
// from the kinematics, and a second computation through the fast linear model.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <unistd.h>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "fixtures.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::dev;
using stiffscope_test::plan;
using stiffscope_test::thesis;
const Vec3 kGapNode(0.25, 0.19, 0.24);

Vec3 twin(const Effects& e, const Vec3& f, const Vec3& node = kGapNode) {
  return twin_displacement(ModelKind::Sma, dev(), thesis(), e, node, f, 0);
}
// The linear model with the joint sets edited per leg (the fast SMA), for a wrist force.
Vec3 linear(const std::array<JointSet, 3>& js, const Vec3& f, const Vec3& node = kGapNode) {
  const Mat6 k = wrist_stiffness_per_leg(ModelKind::Sma, dev(), inverse_kinematics(dev(), node), js);
  Vec6 w = Vec6::Zero();
  w.head<3>() = f;
  return compliant_displacement(k, w).head<3>();
}
Vec3 linear(const Vec3& f, const Vec3& node = kGapNode) { return linear({thesis(), thesis(), thesis()}, f, node); }
// The dead-zone law itself: tau(phi) = 0 in the gap, k (|phi| - c) sign(phi) beyond.
double law(double phi, double k, double c) { return std::abs(phi) < c ? 0.0 : k * (std::abs(phi) - c) * (phi > 0 ? 1 : -1); }
Effects with_gap(int joint, int dof, int leg, double c) {
  Effects e;
  e.joint_gaps.push_back({joint, dof, leg, c});
  return e;
}
// One joint of the literal structure: its two global nodes and the direction of one DoF (a 6-vector).
struct LiteralJoint {
  int a = -1, b = -1;
  Vec6 axis;
  double rotation(const Eigen::VectorXd& x) const { return axis.dot(x.segment<6>(6 * b) - x.segment<6>(6 * a)); }
};
LiteralJoint literal_joint(const DeviceStructure& ds, int leg, int joint, int dof) {
  const auto& topo = leg_topology();
  int a = -1, b = -1;
  for (const auto* steps : {&topo.branch_a, &topo.branch_b, &topo.chain})
    for (const LegStep& s : *steps)
      if (s.kind == LegStep::kJoint && s.index == joint) a = s.a, b = s.b;
  LiteralJoint lj;
  for (const auto& j : ds.structure.joints)  // build_sma_structure adds 18 nodes per leg, in order
    if (j.a == 18 * leg + a && j.b == 18 * leg + b) lj = {j.a, j.b, block_rotation(j.frame).col(dof)};
  return lj;
}
}  // namespace

// (a) The converged state, put back into the literal structure (3 x 17 nodes + platform, KKT solve) as the joint's
// spring plus the pair torque that turns the spring into the dead-zone law: the joint rotation it produces is the
// solver's, satisfies the law, and the wrist moves as the twin says.
TEST(JointGap, ConvergedStateSatisfiesTheLawInTheLiteralStructure) {
  struct Case {
    int joint, dof, leg;
    double c;
    Vec3 f;
    bool crosses;
  };
  const Case cases[] = {
      {0, 5, 0, 1e-3, Vec3(6.867, -2.0, 1.0), true},   // braked actuator of leg 1
      {4, 3, 1, 2e-3, Vec3(1.0, -6.867, 2.0), true},   // W_p tilt of leg 2 (other joints also hold it)
      {5, 4, 2, 20e-3, Vec3(0.0, 0.5, -0.3), false},   // elbow tilt of leg 3, a small load: stays in the gap
  };
  for (const Case& cs : cases) {
    const Effects e = with_gap(cs.joint, cs.dof, cs.leg, cs.c);
    const JointGapResponse r = node_response(ModelKind::Sma, dev(), thesis(), e, kGapNode).gaps.at(0);
    const double k0 = thesis()[cs.joint][cs.dof];
    const double phi = joint_gap_rotation(r.load_rad(cs.f), r.beta, cs.c);
    EXPECT_EQ(std::abs(phi) > cs.c, cs.crosses) << cs.joint;
    const double pair = k0 * phi - law(phi, k0, cs.c);  // what the structure must carry besides the law

    const DeviceStructure ds = build_sma_structure(dev(), inverse_kinematics(dev(), kGapNode), thesis());
    const LiteralJoint lj = literal_joint(ds, cs.leg, cs.joint, cs.dof);
    ASSERT_GE(lj.a, 0);
    Vec6 w = Vec6::Zero();
    w.head<3>() = cs.f;
    const Eigen::VectorXd x = solve_static(ds.structure, {{ds.wrist_node, w}, {lj.b, pair * lj.axis}, {lj.a, -pair * lj.axis}});
    const double phi_s = lj.rotation(x);
    EXPECT_NEAR(phi_s, phi, 1e-8 * std::abs(phi)) << cs.joint;
    // law residual: the torque the joint carries (spring minus pair) against tau(phi), relative to k0 c
    EXPECT_LT(std::abs(k0 * phi_s - pair - law(phi_s, k0, cs.c)), 1e-9 * k0 * cs.c) << cs.joint;
    const Vec3 d = twin(e, cs.f), d_s = x.segment<3>(6 * ds.wrist_node);
    EXPECT_LT((d - d_s).norm(), 1e-8 * d_s.norm()) << cs.joint << ": " << d.transpose() << " vs " << d_s.transpose();
    EXPECT_GT((d - linear(cs.f)).norm(), 1e-7) << "the gap changes the displacement measurably";
  }
}

// Gaps in two braked actuators at once: each pair torque moves the mechanism rigidly and loads no other joint, so
// solving them one at a time is exact. The literal structure with both pair torques satisfies both laws.
TEST(JointGap, TwoBrakedActuatorGapsAreIndependentInTheLiteralStructure) {
  Effects e = with_gap(0, 5, 0, 0.7e-3);
  e.joint_gaps.push_back({0, 5, 2, 1.2e-3});
  const Vec3 f(-4.0, 1.5, 5.0);
  const NodeResponse nr = node_response(ModelKind::Sma, dev(), thesis(), e, kGapNode);
  const DeviceStructure ds = build_sma_structure(dev(), inverse_kinematics(dev(), kGapNode), thesis());
  Vec6 w = Vec6::Zero();
  w.head<3>() = f;
  NodalWrenches loads{{ds.wrist_node, w}};
  std::vector<LiteralJoint> lj;
  std::vector<double> phi;
  const double k0 = thesis()[0][5];
  for (size_t g = 0; g < 2; ++g) {
    const JointGap& gap = e.joint_gaps[g];
    const JointGapResponse& r = nr.gaps[g];
    phi.push_back(joint_gap_rotation(r.load_rad(f), r.beta, gap.half_gap));
    lj.push_back(literal_joint(ds, gap.leg, 0, 5));
    const double pair = k0 * phi.back() - law(phi.back(), k0, gap.half_gap);
    loads.push_back({lj.back().b, pair * lj.back().axis});
    loads.push_back({lj.back().a, -pair * lj.back().axis});
  }
  const Eigen::VectorXd x = solve_static(ds.structure, loads);
  for (size_t g = 0; g < 2; ++g) EXPECT_NEAR(lj[g].rotation(x), phi[g], 1e-8 * std::abs(phi[g])) << g;
  const Vec3 d_s = x.segment<3>(6 * ds.wrist_node);
  EXPECT_LT((twin(e, f) - d_s).norm(), 1e-8 * d_s.norm());
}

// (b) Closed form: backlash c in leg i's braked actuator is the crank turning by c once the torque reverses the
// contact, so a load along u_i adds c dW_ri/dtheta_i1 = c l cos(theta_i1) u_i (eq 3.1), whatever its size, with
// its sign; the other legs' loads leave it alone.
TEST(JointGap, BrakedActuatorBacklashIsAForceIndependentStepAlongUi) {
  const double c = 0.8e-3, l = dev().geometry.crank_length_m;
  for (const Vec3& node : {Vec3(0.22, 0.22, 0.22), kGapNode, Vec3(0.17, 0.27, 0.16)})
    for (int leg = 0; leg < 3; ++leg) {
      const Effects e = with_gap(0, 5, leg, c);
      const double th = inverse_kinematics(dev(), node).legs[leg].theta1;
      for (double f : {0.981, 3.434, 6.867})
        for (double sign : {-1.0, 1.0}) {
          const Vec3 load = sign * f * Vec3::Unit(leg);
          const Vec3 step = twin(e, load, node) - linear(load, node);
          EXPECT_LT((step - sign * c * l * std::cos(th) * Vec3::Unit(leg)).norm(), 1e-6 * c * l) << node.transpose() << " leg " << leg;
          const Vec3 other = f * Vec3::Unit((leg + 1) % 3);
          EXPECT_LT((twin(e, other, node) - linear(other, node)).norm(), 1e-12) << "no torque at that crank, no step";
        }
    }
}

// (c) Two independent computations of the same equilibrium:
//  - the fast linear model with the joint's secant stiffness tau(phi)/phi at the solver's phi gives the same
//    displacement (a linear structure with that spring is in equilibrium with exactly that state);
//  - for the braked actuator, the crossed gap is the crank turned by c: forward kinematics at theta + c.
TEST(JointGap, SecantSpringAndCrankOffsetReproduceTheDisplacement) {
  struct Case {
    int joint, dof, leg;
    double c;
    Vec3 f;
  };
  for (const Case& cs : {Case{0, 5, 2, 1e-3, Vec3(0.5, 1.0, -6.867)}, Case{4, 4, 0, 3e-3, Vec3(-6.867, 1.0, 2.0)},
                         Case{5, 3, 1, 2e-3, Vec3(2.0, 6.867, -1.0)}}) {
    const Effects e = with_gap(cs.joint, cs.dof, cs.leg, cs.c);
    const JointGapResponse r = node_response(ModelKind::Sma, dev(), thesis(), e, kGapNode).gaps.at(0);
    const double k0 = thesis()[cs.joint][cs.dof];
    const double phi = joint_gap_rotation(r.load_rad(cs.f), r.beta, cs.c);
    ASSERT_GT(std::abs(phi), cs.c) << "the case must cross the gap";
    std::array<JointSet, 3> js{thesis(), thesis(), thesis()};
    js[cs.leg][cs.joint][cs.dof] = law(phi, k0, cs.c) / phi;
    const Vec3 d = twin(e, cs.f), d_secant = linear(js, cs.f);
    EXPECT_LT((d - d_secant).norm(), 1e-8 * d.norm()) << cs.joint;
  }
  const double c = 1e-3;
  for (int leg = 0; leg < 3; ++leg) {
    const Effects e = with_gap(0, 5, leg, c);
    const Vec3 load = 6.867 * Vec3::Unit(leg);
    const DevicePose p = inverse_kinematics(dev(), kGapNode);
    std::array<double, 3> th{p.legs[0].theta1, p.legs[1].theta1, p.legs[2].theta1};
    th[leg] += c;
    const Vec3 kinematic = wrist_from_actuators(dev(), th) - kGapNode;
    // second order in c: l c^2 / 2 = 3e-8 m
    EXPECT_LT((twin(e, load) - linear(load) - kinematic).norm(), 5e-8) << leg;
    EXPECT_GT(kinematic.norm(), 3e-5);
  }
}

// Gravity preload: the weight of the links and the platform turns leg 3's (vertical) crank onto one side of its
// gap before the test load is hung. A load along gravity keeps it there (no step); a load against gravity reverses
// the crank torque only beyond the weight's share F*, and then crosses the whole gap (2 c l cos theta).
// F* is checked against the virtual work of the nodal weights over the crank-3 motion (kinematics only).
TEST(GravityPreload, DecidesWhichLoadsCrossTheBrakedActuatorGap) {
  const double c = 0.5e-3, l = dev().geometry.crank_length_m;
  Effects e = with_gap(0, 5, 2, c);
  e.gravity_preload = true;
  const JointGapResponse r = node_response(ModelKind::Sma, dev(), thesis(), e, kGapNode).gaps.at(0);
  const double f_star = -r.preload_rad / r.load_rad(Vec3::UnitZ());

  // Virtual work: Q = sum w_n . dP_n/dW3 with the other cranks fixed (the decoupled mechanism moves W along u3).
  const double h = 1e-6;
  const DeviceStructure s0 = build_sma_structure(dev(), inverse_kinematics(dev(), kGapNode), thesis());
  const DeviceStructure sp = build_sma_structure(dev(), inverse_kinematics(dev(), kGapNode + h * Vec3::UnitZ()), thesis());
  const DeviceStructure sm = build_sma_structure(dev(), inverse_kinematics(dev(), kGapNode - h * Vec3::UnitZ()), thesis());
  double q = 0;
  for (const auto& [n, w] : s0.gravity) q += w.head<3>().dot(sp.structure.nodes[n] - sm.structure.nodes[n]) / (2 * h);
  EXPECT_NEAR(f_star, -q, 1e-7 * std::abs(q));
  EXPECT_GT(f_star, 1.47);  // more than the platform alone (0.15 kg), less than the test load
  EXPECT_LT(f_star, 6.867);

  const double th = inverse_kinematics(dev(), kGapNode).legs[2].theta1;
  auto step = [&](const Effects& ef, double fz) { return (twin(ef, Vec3(0, 0, fz)) - linear(Vec3(0, 0, fz))).z(); };
  for (double fz : {-0.981, -3.434, -6.867}) EXPECT_NEAR(step(e, fz), 0, 1e-12) << fz;
  EXPECT_NEAR(step(e, 0.98 * f_star), 0, 1e-12);
  EXPECT_NEAR(step(e, 1.02 * f_star), 2 * c * l * std::cos(th), 1e-6 * c * l);
  EXPECT_NEAR(step(e, 6.867), 2 * c * l * std::cos(th), 1e-6 * c * l);
  // Without the preload the joint starts centred: every load crosses half the gap, with its sign.
  Effects centred = with_gap(0, 5, 2, c);
  EXPECT_NEAR(step(centred, -6.867), -c * l * std::cos(th), 1e-6 * c * l);
  EXPECT_NEAR(step(centred, 0.5), c * l * std::cos(th), 1e-6 * c * l);
  // The mass scale moves F* in proportion.
  Effects heavy = e;
  heavy.preload_mass_scale = 2;
  EXPECT_NEAR(step(heavy, 1.02 * f_star), 0, 1e-12);
  EXPECT_NEAR(step(heavy, 2.04 * f_star), 2 * c * l * std::cos(th), 1e-6 * c * l);
}

// The lumped wrist clearance seen from the preloaded state: the wrist-equivalent weight already closes the z gap
// on the -u3 side, so -u3 loads add nothing and a +u3 load beyond that weight crosses 2 c.
TEST(GravityPreload, LumpedClearanceIsMeasuredFromThePreloadedState) {
  Effects e;
  e.clearance_m = Vec3(0, 0, 20e-6);
  e.gravity_preload = true;
  const double fg = node_response(ModelKind::Sma, dev(), thesis(), e, kGapNode).gravity_force_n.z();
  EXPECT_LT(fg, -1.5);  // at least the platform's weight
  auto step = [&](double fz) { return (twin(e, Vec3(0, 0, fz)) - linear(Vec3(0, 0, fz))).z(); };
  EXPECT_NEAR(step(-6.867), 0, 1e-15);
  EXPECT_NEAR(step(0.5 * -fg), 0, 1e-15);
  EXPECT_NEAR(step(6.867), 40e-6, 1e-12);
  // tanh law by hand at the reversal region
  const double f = -fg + 0.02;
  EXPECT_NEAR(step(f), 20e-6 * (std::tanh((fg + f) / 0.05) - std::tanh(fg / 0.05)), 1e-15);
}

TEST(JointGap, EffectsFileAndRefusals) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("twin_nl_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string p = (dir / "e.yaml").string();
  auto write = [&](const std::string& text) { std::ofstream(p) << text; };
  write("joint_gaps:\n  - {joint: j1, dof: rz, leg: 3, half_gap_mrad: 0.5}\n  - {joint: j5, dof: rx, leg: 1, half_gap_mrad: 2}\n"
        "gravity_preload: true\npreload_mass_scale: 1.5\n");
  const Effects e = load_effects(p);
  ASSERT_EQ(e.joint_gaps.size(), 2u);
  EXPECT_EQ(e.joint_gaps[0].leg, 2);
  EXPECT_EQ(e.joint_gaps[0].joint, 0);
  EXPECT_EQ(e.joint_gaps[0].dof, 5);
  EXPECT_DOUBLE_EQ(e.joint_gaps[0].half_gap, 0.5e-3);
  EXPECT_DOUBLE_EQ(e.joint_gaps[1].half_gap, 2e-3);
  EXPECT_TRUE(e.gravity_preload);
  EXPECT_DOUBLE_EQ(e.preload_mass_scale, 1.5);
  auto refused = [&](const std::string& text, const std::string& field) {
    write(text);
    try {
      load_effects(p);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& ex) {
      EXPECT_NE(std::string(ex.what()).find(field), std::string::npos) << ex.what();
    }
  };
  refused("joint_gaps:\n  - {joint: j1, dof: rz, leg: 1, half_gap_mrad: -1}\n", "joint_gaps.half_gap_mrad");
  refused("joint_gaps:\n  - {joint: j1, dof: rz, half_gap_mrad: 1}\n", "joint_gaps.leg");
  refused("joint_gaps:\n  - {joint: j1, dof: tx, leg: 1, half_gap_mrad: 1}\n", "joint_gaps.half_gap_mm");
  refused("gravity_preload: maybe\n", "gravity_preload");
  std::filesystem::remove_all(dir);
  // A dead zone needs a finite contact spring: j1 rz of the links-only (rigid) set has none.
  try {
    node_response(ModelKind::Sma, dev(), dev().joint_set("rigid"), with_gap(0, 5, 0, 1e-3), kGapNode);
    ADD_FAILURE() << "a gap in a rigid direction was accepted";
  } catch (const std::runtime_error& ex) {
    EXPECT_NE(std::string(ex.what()).find("no finite spring"), std::string::npos) << ex.what();
  }
  // No gap is exactly the linear model, through the simulator's path too.
  EXPECT_LT((twin(with_gap(0, 5, 1, 0.0), Vec3(1, 2, 3)) - linear(Vec3(1, 2, 3))).norm(), 1e-12 * linear(Vec3(1, 2, 3)).norm());
}

// The audit of backlash_j1_leg1 against the lumped clearance. Both are force-independent steps along u1 with the
// load's sign; they differ only through the size of the backlash step, c l cos(theta_11), which follows the node's
// u1 coordinate. So the principal cosine between them is the closed form sum(cos) / sqrt(N sum(cos^2)) over the
// measurements loaded along u1, and at a single node (one u1 level) they are the same effect.
TEST(JointGap, AuditSeparatesBacklashFromClearanceOnlyThroughTheWorkspace) {
  Effects quiet;
  quiet.noise_sigma_m = 1e-5;
  const Campaign thesis_campaign = simulate(ModelKind::Vjm, dev(), thesis(), quiet, plan("thesis"), 3);
  const int b = find_candidate("backlash_j1_leg1"), cl = find_candidate("clearance");
  ASSERT_GE(b, 0);
  double s = 0, s2 = 0;
  int n = 0;
  for (const Measurement& x : thesis_campaign.measurements)
    if (x.load_n.x() != 0) {
      const double cth = std::cos(inverse_kinematics(dev(), x.node_m).legs[0].theta1);
      s += cth, s2 += cth * cth, ++n;
    }
  ASSERT_GT(n, 20);
  const DiagnosisContext ctx{ModelKind::Vjm, &dev(), thesis(), &thesis_campaign};
  const Identifiability a = audit_identifiability(ctx, {b, cl});
  EXPECT_NEAR(a.principal_cos(0, 1), s / std::sqrt(n * s2), 1e-6);
  EXPECT_TRUE(a.not_separable.empty()) << "three u1 levels tell them apart (cos " << a.principal_cos(0, 1) << ")";

  Campaign centre = thesis_campaign;  // only the centre node: one u1 level
  centre.measurements.clear();
  for (const Measurement& x : thesis_campaign.measurements)
    if ((x.node_m - Vec3(0.22, 0.22, 0.22)).norm() < 1e-9) centre.measurements.push_back(x);
  const DiagnosisContext ctx1{ModelKind::Vjm, &dev(), thesis(), &centre};
  const Identifiability a1 = audit_identifiability(ctx1, {b, cl});
  ASSERT_EQ(a1.not_separable.size(), 1u);
  EXPECT_EQ(a1.not_separable[0].a, "backlash_j1_leg1");
  EXPECT_EQ(a1.not_separable[0].b, "clearance");
}

// A campaign simulated with a braked-actuator backlash on leg 2: the fit of that candidate recovers the half-gap
// within its sigma, and the interval is honest (the truth within 3 sigma, sigma well below the truth).
TEST(JointGap, FitRecoversTheBacklashHalfGap) {
  Effects truth = with_gap(0, 5, 1, 0.3e-3);
  truth.noise_sigma_m = 1e-5;
  const Campaign c = simulate(ModelKind::Vjm, dev(), thesis(), truth, plan("extended"), 11);
  const DiagnosisContext ctx{ModelKind::Vjm, &dev(), thesis(), &c};
  const FitResult f = fit_candidates(ctx, {find_candidate("backlash_j1_leg2")});
  ASSERT_TRUE(f.converged);
  EXPECT_NEAR(f.params[0], 0.3, 3 * f.sigma[0]);
  EXPECT_LT(f.sigma[0], 0.03);
  EXPECT_LT(f.chi2 / f.n_residuals, 1.2);
  // the wrong leg does not explain it
  const FitResult g = fit_candidates(ctx, {find_candidate("backlash_j1_leg1")});
  EXPECT_GT(g.chi2, f.chi2 + 100);
}

// The real device always hangs under its weight: a campaign simulated with braked-actuator backlash and the
// gravity preload is recovered by the preloaded candidates (the truth within 3 sigma) and fitted far better by them
// than by the centred ones, which cannot produce the preloaded pattern (no step on one side, 2c on the other).
TEST(GravityPreload, PreloadedBacklashCandidateRecoversThePreloadedTruth) {
  Effects truth = with_gap(0, 5, 2, 0.4e-3);
  truth.gravity_preload = true;
  truth.noise_sigma_m = 1e-5;
  const Campaign c = simulate(ModelKind::Vjm, dev(), thesis(), truth, plan("extended"), 5);
  const DiagnosisContext ctx{ModelKind::Vjm, &dev(), thesis(), &c};
  const FitResult f = fit_candidates(ctx, {find_candidate("gravity_backlash_j1_leg3")});
  ASSERT_TRUE(f.converged);
  EXPECT_NEAR(f.params[0], 0.4, 3 * f.sigma[0]);
  EXPECT_LT(f.sigma[0], 0.04);
  EXPECT_LT(f.chi2 / f.n_residuals, 1.2);
  const FitResult centred = fit_candidates(ctx, {find_candidate("backlash_j1_leg3")});
  EXPECT_GT(centred.chi2, f.chi2 + 100);
  // the candidate's prediction is the twin's: the same effect through the table entry's apply
  Effects e;
  const double p = 0.4;
  candidate_library()[find_candidate("gravity_backlash_j1_leg3")].apply(&p, e);
  ASSERT_EQ(e.joint_gaps.size(), 1u);
  EXPECT_TRUE(e.joint_gaps[0].preloaded);
  const std::vector<Vec3> pred = predict_with(ctx, {find_candidate("gravity_backlash_j1_leg3")}, {0.4});
  for (size_t i = 0; i < c.measurements.size(); i += 37) {
    const Measurement& x = c.measurements[i];
    const Vec3 d = twin_displacement(ModelKind::Vjm, dev(), thesis(), truth, x.node_m, x.load_n, x.seconds_since_reference());
    EXPECT_LT((pred[i] - d).norm(), 1e-12 + 1e-9 * d.norm()) << i;
  }
}
