// The twin's linear effects of issue 3 section 1 (position-dependent joint stiffness, load attachment offset, 6x6
// base spring), each against an independent path: hand-scaled joint sets, the literal SMA structure solved directly
// (stiffness.hpp build_sma_structure / solve_static) with the offset point or the base spring added as elements,
// or a closed form. Then the diagnosis candidates recover what the twin was given.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <unistd.h>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "fixtures.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::dev;
using stiffscope_test::thesis;
const Vec3 kHome(0.22, 0.22, 0.22);
const Vec3 kLinearNode(0.16, 0.22, 0.28);
const Vec3 kLoad(2.0, -3.0, -6.867);

Vec3 disp(ModelKind kind, const Effects& e, const Vec3& node = kLinearNode, const Vec3& f = kLoad) {
  return twin_displacement(kind, dev(), thesis(), e, node, f, 0);
}

Mat6 inverse(const Mat6& k) { return k.inverse(); }

// The literal SMA structure at a node, and the global index of its wrist node.
DeviceStructure literal(const Vec3& node) { return build_sma_structure(dev(), inverse_kinematics(dev(), node), thesis()); }

Vec3 wrist_translation(const DeviceStructure& d, const NodalWrenches& loads) {
  return solve_static(d.structure, loads).segment<3>(6 * d.wrist_node);
}

Vec6 force(const Vec3& f) {
  Vec6 w = Vec6::Zero();
  w.head<3>() = f;
  return w;
}

// Puts the literal structure on a rigid base body at `point` held by a 6x6 spring to ground of compliance c_base:
// every beam clamped to the ground is re-clamped to its own node at the clamp, rigidly linked to the base node.
void add_base_spring(DeviceStructure& d, const Vec3& point, const Mat6& c_base, const DevicePose& pose) {
  Structure& s = d.structure;
  const int base = s.add_node(point);
  int reclamped = 0;
  for (auto& b : s.beams) {
    if (b.a != Structure::kGround) continue;
    const Vec3 clamp = s.nodes[b.b] - b.section.length_m * b.frame.col(0);
    double nearest = 1e9;  // the clamp must be one of the bracket ends of the pose
    for (const LegPose& l : pose.legs) nearest = std::min({nearest, (clamp - l.ground_wb1).norm(), (clamp - l.ground_wb2).norm()});
    EXPECT_LT(nearest, 1e-9);
    b.a = s.add_node(clamp);
    s.rigid_links.push_back({b.a, base});
    ++reclamped;
  }
  EXPECT_EQ(reclamped, 6);  // Wb1 and Wb2 of three legs
  s.springs.push_back({Structure::kGround, base, inverse(c_base), Mat3::Identity()});
}

// A general symmetric positive definite base compliance with coupled blocks ([m; rad] per [N; N m]).
Mat6 general_base_compliance() {
  Mat6 a;
  a << 3, 1, 0, 0, 2, 1,  //
      0, 2, 1, 1, 0, 0,   //
      1, 0, 4, 0, 1, 2,   //
      0, 1, 0, 3, 1, 0,   //
      2, 0, 1, 0, 2, 1,   //
      0, 0, 1, 1, 0, 3;
  Mat6 c = a * a.transpose();
  Mat6 s = Mat6::Zero();  // translation ~ 1e-6 m/N, rotation ~ 1e-5 rad/(N m) (times the entries of c)
  s.diagonal() << 1e-3, 1e-3, 1e-3, 3e-3, 3e-3, 3e-3;
  return s * c * s / 4;
}

std::filesystem::path scratch_file(const std::string& name, const std::string& text) {
  const auto p = std::filesystem::temp_directory_path() / (name + "_" + std::to_string(::getpid()) + ".yaml");
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST(TwinLinear, JointSlopeIsNominalAtHomeAndAHandScaledJointSetElsewhere) {
  Effects e;
  e.joint_slopes.push_back({0, 5, -1, 0.5});   // j1 rz of every leg: compliance x e^0.5 at the workspace edge
  e.joint_slopes.push_back({5, 3, 1, -0.4});   // j6 rx of leg 2: x e^-0.4 there
  for (ModelKind kind : {ModelKind::Vjm, ModelKind::Sma}) {
    const DevicePose home = inverse_kinematics(dev(), kHome);
    const Mat6 c0 = inverse(wrist_stiffness(kind, dev(), home, thesis()));
    EXPECT_LT((device_compliance6(kind, dev(), thesis(), e, kHome) - c0).norm(), 1e-9 * c0.norm());

    // the edge pose: every crank at its workspace_max_m angle, the reference of s = 1
    const DevicePose edge = inverse_kinematics(dev(), Vec3::Constant(dev().geometry.workspace_max_m));
    for (const Vec3& node : {kLinearNode, Vec3(0.25, 0.19, 0.27)}) {
      const DevicePose p = inverse_kinematics(dev(), node);
      std::array<JointSet, 3> hand{thesis(), thesis(), thesis()};
      double moved = 0;
      for (int i = 0; i < 3; ++i) {
        const double s = (p.legs[i].theta1 - home.legs[i].theta1) / (edge.legs[i].theta1 - home.legs[i].theta1);
        moved = std::max(moved, std::abs(s));
        hand[i][0][5] = thesis()[0][5] / std::exp(0.5 * s);
        if (i == 1) hand[i][5][3] = thesis()[5][3] / std::exp(-0.4 * s);
      }
      EXPECT_GT(moved, 0.3);  // the cranks are far enough from home for the slope to matter
      const Mat6 c_hand = inverse(wrist_stiffness_per_leg(kind, dev(), p, hand));
      const Mat6 c = device_compliance6(kind, dev(), thesis(), e, node);
      EXPECT_LT((c - c_hand).norm(), 1e-9 * c_hand.norm()) << model_name(kind);
      const Mat3 c_nom = inverse(wrist_stiffness(kind, dev(), p, thesis())).topLeftCorner<3, 3>();
      EXPECT_GT((c.topLeftCorner<3, 3>() - c_nom).norm(), 1e-2 * c_nom.norm()) << model_name(kind);
    }
  }
  EXPECT_THROW(device_compliance6(ModelKind::VjmThesis, dev(), thesis(), e, kLinearNode), std::runtime_error);
}

TEST(TwinLinear, LoadOffsetEqualsTheLiteralStructureLoadedAtTheOffsetPoint) {
  Effects e;
  e.load_offset_m = Vec3(0.010, -0.020, 0.015);
  DeviceStructure d = literal(kLinearNode);
  const int at = d.structure.add_node(d.structure.nodes[d.wrist_node] + e.load_offset_m);
  d.structure.rigid_links.push_back({at, d.wrist_node});
  const Vec3 direct = wrist_translation(d, {{at, force(kLoad)}});
  const Vec3 twin = disp(ModelKind::Sma, e);
  EXPECT_LT((twin - direct).norm(), 1e-6 * direct.norm());
  const Vec3 centred = wrist_translation(d, {{d.wrist_node, force(kLoad)}});
  EXPECT_GT((direct - centred).norm(), 1e-3 * centred.norm());  // the offset changes what the cameras see
}

TEST(TwinLinear, BaseSpringEqualsTheLiteralStructureOnASpringToGround) {
  const DevicePose pose = inverse_kinematics(dev(), kLinearNode);
  Effects e;
  e.base_compliance = general_base_compliance();
  DeviceStructure d = literal(kLinearNode);
  add_base_spring(d, base_reference_point(dev()), e.base_compliance, pose);
  const Vec3 direct = wrist_translation(d, {{d.wrist_node, force(kLoad)}});
  EXPECT_LT((disp(ModelKind::Sma, e) - direct).norm(), 1e-6 * direct.norm());
  EXPECT_GT((direct - disp(ModelKind::Sma, Effects{})).norm(), 1e-2 * direct.norm());

  // with the load offset as well: both act on the same wrench
  e.load_offset_m = Vec3(-0.015, 0.005, 0.020);
  const int at = d.structure.add_node(d.structure.nodes[d.wrist_node] + e.load_offset_m);
  d.structure.rigid_links.push_back({at, d.wrist_node});
  const Vec3 both = wrist_translation(d, {{at, force(kLoad)}});
  EXPECT_LT((disp(ModelKind::Sma, e) - both).norm(), 1e-6 * both.norm());
}

TEST(TwinLinear, PureBaseRotationMovesTheWristByTheRotationTimesTheLever) {
  // closed form: the base turns by C_r (a x F) about the base point, a = W_r - base point; W_r moves by that x a
  Effects e;
  const Vec3 cr(2e-5, 5e-5, 1e-5);
  e.base_compliance.diagonal().tail<3>() = cr;
  for (const Vec3& node : {kLinearNode, kHome, Vec3(0.28, 0.16, 0.22)}) {
    const Vec3 a = node - base_reference_point(dev());
    const Vec3 rot = cr.cwiseProduct(a.cross(kLoad));
    const Vec3 expect = disp(ModelKind::Vjm, Effects{}, node) + rot.cross(a);
    EXPECT_LT((disp(ModelKind::Vjm, e, node) - expect).norm(), 1e-12 * expect.norm());
    EXPECT_GT(rot.cross(a).norm(), 1e-6);
  }
  // the reference point is the centroid of the six bracket clamps, which do not move with the pose
  const DevicePose p = inverse_kinematics(dev(), kLinearNode);
  Vec3 c = Vec3::Zero();
  for (const LegPose& l : p.legs) c += (l.ground_wb1 + l.ground_wb2) / 6;
  EXPECT_LT((c - base_reference_point(dev())).norm(), 1e-12);
}

TEST(TwinLinear, EffectsFileReadsTheLinearKeysAndNamesBadOnes) {
  const auto good = scratch_file("twin_linear_good",
                                 "joint_compliance_slope:\n  - {joint: j1, dof: rz, at_edge: 0.3}\n"
                                 "  - {joint: j6, dof: rx, leg: 2, at_edge: -0.1}\n"
                                 "load_offset_mm: [1, -2, 3]\n"
                                 "base_compliance_mm_per_n: [0.001, 0.002, 0.003]\n"
                                 "base_rotation_mrad_per_nm: [0.01, 0.02, 0.03]\n");
  const Effects e = load_effects(good.string());
  ASSERT_EQ(e.joint_slopes.size(), 2u);
  EXPECT_EQ(e.joint_slopes[0].leg, -1);
  EXPECT_DOUBLE_EQ(e.joint_slopes[0].at_edge, 0.3);
  EXPECT_EQ(e.joint_slopes[1].joint, 5);
  EXPECT_EQ(e.joint_slopes[1].dof, 3);
  EXPECT_EQ(e.joint_slopes[1].leg, 1);
  EXPECT_LT((e.load_offset_m - Vec3(1e-3, -2e-3, 3e-3)).norm(), 1e-15);
  Vec6 diag;
  diag << 1e-6, 2e-6, 3e-6, 1e-5, 2e-5, 3e-5;
  EXPECT_LT((e.base_compliance - Mat6(diag.asDiagonal())).norm(), 1e-18);
  std::filesystem::remove(good);

  std::string rows5;  // the first five rows of the identity
  for (int r = 0; r < 5; ++r) {
    rows5 += "  - [";
    for (int q = 0; q < 6; ++q) rows5 += std::string(q ? ", " : "") + (q == r ? "1" : "0");
    rows5 += "]\n";
  }
  for (const auto& [text, field] : std::vector<std::pair<std::string, std::string>>{
           {"base_rotation_mrad_per_nm: [0.01, -0.02, 0]\n", "base_rotation_mrad_per_nm"},
           {"base_compliance_6x6_mm_mrad_per_n_nm:\n" + rows5, "base_compliance_6x6_mm_mrad_per_n_nm"},
           {"base_compliance_6x6_mm_mrad_per_n_nm:\n" + rows5 + "  - [1, 0, 0, 0, 0, 1]\n", "symmetric"},
           {"base_compliance_6x6_mm_mrad_per_n_nm:\n" + rows5 + "  - [0, 0, 0, 0, 0, -1]\n", "positive semi-definite"},
           {"load_offset_mm: [1, 2]\n", "load_offset_mm"},
           {"joint_compliance_slope:\n  - {joint: j9, dof: rz, at_edge: 0.3}\n", "joint_compliance_slope.joint"},
           {"joint_compliance_slope:\n  - {joint: j1, dof: rz}\n", "joint_compliance_slope.at_edge"},
           {"joint_compliance_slope:\n  - {joint: j1, dof: rz, at_edge: 7}\n", "joint_compliance_slope.at_edge"}}) {
    const auto bad = scratch_file("twin_linear_bad", text);
    try {
      load_effects(bad.string());
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& ex) {
      EXPECT_NE(std::string(ex.what()).find(field), std::string::npos) << ex.what();
      EXPECT_NE(std::string(ex.what()).find(bad.string()), std::string::npos) << ex.what();
    }
    std::filesystem::remove(bad);
  }
}

TEST(TwinLinear, DiagnosisCandidatesRecoverWhatTheTwinWasGiven) {
  // truths set on Effects directly (not through the table entries), simulated with noise; the fit of the candidate
  // alone must find them within 3 sigma and with a sigma small enough for that to mean something
  const Plan plan = load_plan(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/extended.yaml", dev());
  struct Case {
    std::string candidate;
    Effects e;
    std::vector<double> truth;  // in the candidate's units
  };
  std::vector<Case> cases(3);
  cases[0].candidate = "j1_rz_slope_all";
  cases[0].e.joint_slopes.push_back({0, 5, -1, 0.3});
  cases[0].truth = {0.3};
  cases[1].candidate = "load_offset";
  cases[1].e.load_offset_m = Vec3(0.004, -0.006, 0.003);
  cases[1].truth = {4, -6, 3};
  cases[2].candidate = "base_rotation";
  cases[2].e.base_compliance.diagonal().tail<3>() = Vec3(40e-6, 25e-6, 30e-6);
  cases[2].truth = {40, 25, 30};
  for (Case& k : cases) {
    k.e.noise_sigma_m = 1e-5;
    const Campaign c = simulate(ModelKind::Vjm, dev(), thesis(), k.e, plan, 11);
    const DiagnosisContext ctx{ModelKind::Vjm, &dev(), thesis(), &c};
    const int id = find_candidate(k.candidate);
    ASSERT_GE(id, 0) << k.candidate;
    const FitResult f = fit_candidates(ctx, {id});
    ASSERT_EQ(f.params.size(), k.truth.size());
    for (size_t q = 0; q < k.truth.size(); ++q) {
      EXPECT_LT(std::abs(f.params[q] - k.truth[q]), 3 * f.sigma[q] + 1e-9) << k.candidate << " " << q;
      EXPECT_LT(f.sigma[q], 0.3 * std::abs(k.truth[q])) << k.candidate << " " << q;
    }
    EXPECT_LT(f.chi2 / f.n_residuals, 1.3) << k.candidate;
  }
}

TEST(TwinLinear, DiagnosisSeparatesTheThreeInTheShippedFixtureFile) {
  // config/effects/fixture.yaml holds all three at once; the whole-library diagnosis must name exactly them and
  // recover the file's values (converted to candidate units by hand here) within 3 sigma
  const Effects e = load_effects(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/effects/fixture.yaml");
  const Plan plan = load_plan(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/extended.yaml", dev());
  const Campaign c = simulate(ModelKind::Vjm, dev(), thesis(), e, plan, 5);
  const DiagnosisContext ctx{ModelKind::Vjm, &dev(), thesis(), &c};
  DiagnoseOptions opt;
  opt.cross_validate = false;
  const Diagnosis d = diagnose(ctx, opt);
  EXPECT_TRUE(d.explained()) << d.verdict.text;
  const std::map<std::string, std::vector<double>> truth{
      {"j1_rz_slope_all", {0.26}}, {"load_offset", {3, 0, -2}}, {"base_rotation", {100, 100, 50}}};
  ASSERT_EQ(d.final_fit().candidates.size(), truth.size()) << d.verdict.text;
  size_t o = 0;
  for (int ci : d.final_fit().candidates) {
    const Candidate& cand = candidate_library()[ci];
    ASSERT_TRUE(truth.count(cand.name)) << d.verdict.text;
    const std::vector<double>& t = truth.at(cand.name);
    for (size_t q = 0; q < t.size(); ++q, ++o)
      EXPECT_LT(std::abs(d.final_fit().params[o] - t[q]), 3 * d.final_fit().sigma[o]) << cand.name << " " << q;
  }
}
