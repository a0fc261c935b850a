// Loading/unloading and hysteresis end to end: the plan's load path, the campaign's branch field, the twin's joint
// friction against the closed form of the loop and against an independent minimiser, the load dimension's hysteresis
// term against its closed form, and the diagnosis of friction on the hysteresis plan.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "fixtures.hpp"

using namespace stiffscope::analysis;
using nlohmann::json;

namespace {
using stiffscope_test::dev;
using stiffscope_test::plan;
using stiffscope_test::ctx;
using stiffscope_test::plan_path;
// A scratch file of this process (ctest runs tests of one executable as parallel processes).
std::string scratch(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("stiffscope_hysteresis_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}
std::string plan_error(const std::string& yaml) {
  const std::string p = scratch("plan.yaml");
  std::ofstream(p) << yaml;
  try {
    load_plan(p, dev());
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}
json entry(double fz, const std::string& branch, int capture) {
  json e = {{"node_mm", {220, 220, 220}}, {"load_n", {0, 0, -fz}}, {"load_level_n", fz}, {"direction", "-u3"},
            {"repetition", 0}, {"capture_index", capture}, {"displacement_mm", {0.0, 0.0, -0.2 * fz}},
            {"covariance_mm2", {1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4}}};
  if (!branch.empty()) e["branch"] = branch;
  return e;
}
std::string campaign_error(const json& ms) {
  try {
    parse_campaign(json{{"format", "stiffscope-campaign-1"}, {"measurements", ms}}.dump(), "hyst.json", dev());
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}
bool has_pair_h(const Identifiability& a, const std::string& x, const std::string& y) {
  for (const auto& p : a.not_separable)
    if ((p.a == x && p.b == y) || (p.a == y && p.b == x)) return true;
  return false;
}
}  // namespace

TEST(HysteresisPlan, LevelsGoUpThenDownInCaptureOrder) {
  const Plan h = plan("hysteresis"), x = plan("extended");
  // the extended plan plus 4 nodes x 3 directions x (3 loading + 2 unloading) captures
  ASSERT_EQ(h.items.size(), x.items.size() + 4 * 3 * 5);
  int unloading = 0;
  for (const auto& m : h.items) unloading += m.branch == "unloading";
  EXPECT_EQ(unloading, 4 * 3 * 2);
  // the first loading/unloading sequence: (160,160,160) along +u1
  size_t k = x.items.size();
  const double want[5] = {2.453, 4.905, 7.358, 4.905, 2.453};
  const char* branch[5] = {"loading", "loading", "loading", "unloading", "unloading"};
  for (int s = 0; s < 5; ++s, ++k) {
    const auto& m = h.items[k];
    EXPECT_NEAR((m.node_m - Vec3(0.16, 0.16, 0.16)).norm(), 0, 1e-12);
    EXPECT_EQ(m.direction, "+u1");
    EXPECT_DOUBLE_EQ(m.load_level_n, want[s]);
    EXPECT_EQ(m.branch, branch[s]);
    // one arrival at the node: one reference capture before the five loaded ones, which follow each other
    EXPECT_EQ(m.reference_capture, h.items[x.items.size()].capture_index - 1);
    if (s > 0) EXPECT_EQ(m.capture_index, h.items[k - 1].capture_index + 1);
  }
  // the simulated campaign carries the branches and passes the load-path check
  Effects e;
  const Campaign c = simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), e, h, 3);
  const Campaign c2 = parse_campaign(campaign_to_json(c), "again.json", dev());
  EXPECT_EQ(c2.measurements[x.items.size() + 3].branch, "unloading");
}

TEST(HysteresisPlan, BadUnloadingSeriesAreNamed) {
  const std::string overlap = plan_error(
      "series:\n  - nodes: [[220, 220, 220]]\n    directions: [+u1]\n    loads_n: [3.434]\n"
      "  - nodes: [[220, 220, 220]]\n    directions: [+u1]\n    loads_n: [3.434, 6.867]\n    unloading: true\n");
  EXPECT_NE(overlap.find("series 1"), std::string::npos) << overlap;
  EXPECT_NE(overlap.find("repeats an earlier series"), std::string::npos) << overlap;
  const std::string one = plan_error("series:\n  - nodes: [[220, 220, 220]]\n    directions: [+u1]\n    loads_n: [3.434]\n"
                                     "    unloading: true\n");
  EXPECT_NE(one.find("field 'loads_n'"), std::string::npos) << one;
  const std::string flag = plan_error("series:\n  - nodes: [[220, 220, 220]]\n    directions: [+u1]\n    loads_n: [1, 2]\n"
                                      "    unloading: maybe\n");
  EXPECT_NE(flag.find("field 'unloading'"), std::string::npos) << flag;
}

TEST(HysteresisCampaign, BranchDefaultsToLoadingAndIsChecked) {
  // an old file without branches still loads, as loading
  const Campaign old =
      parse_campaign(json{{"format", "stiffscope-campaign-1"}, {"measurements", {entry(2, "", 0), entry(4, "", 1)}}}.dump(),
                     "old.json", dev());
  EXPECT_EQ(old.measurements[1].branch, "loading");
  // the same node, direction, level and repetition on both branches is not a duplicate; the round trip keeps branches
  const json loop = {entry(2, "loading", 0), entry(4, "loading", 1), entry(2, "unloading", 2)};
  EXPECT_EQ(campaign_error(loop), "");
  const Campaign c = parse_campaign(json{{"format", "stiffscope-campaign-1"}, {"measurements", loop}}.dump(), "l.json", dev());
  EXPECT_EQ(parse_campaign(campaign_to_json(c), "again.json", dev()).measurements[2].branch, "unloading");
  // a duplicate on the same branch is named with its branch
  const std::string dup = campaign_error({entry(2, "loading", 0), entry(4, "loading", 1), entry(2, "loading", 2)});
  EXPECT_NE(dup.find("measurement 2 duplicates"), std::string::npos) << dup;
  EXPECT_NE(dup.find("branch loading"), std::string::npos) << dup;
  // an unknown branch names file, entry and field
  const std::string bad = campaign_error({entry(2, "loading", 0), entry(4, "reloading", 1)});
  EXPECT_NE(bad.find("hyst.json: measurement 1 field 'branch'"), std::string::npos) << bad;
  // unloading needs a larger load just before it at the same node and direction (capture order, not file order)
  const std::string up = campaign_error({entry(2, "loading", 0), entry(4, "unloading", 1)});
  EXPECT_NE(up.find("measurement 1 field 'branch'"), std::string::npos) << up;
  EXPECT_NE(up.find("larger load"), std::string::npos) << up;
  EXPECT_EQ(campaign_error({entry(2, "unloading", 2), entry(2, "loading", 0), entry(4, "loading", 1)}), "");
  const std::string first = campaign_error({entry(2, "unloading", 0), entry(4, "loading", 1)});
  EXPECT_NE(first.find("measurement 0 field 'branch'"), std::string::npos) << first;
}

TEST(HysteresisTwin, FrictionYamlKeyIsReadAndChecked) {
  const std::string p = scratch("fr.yaml");
  std::ofstream(p) << "friction_n: [0.02, 0.01, 0.03]\n";
  EXPECT_NEAR((load_effects(p).friction_n - Vec3(0.02, 0.01, 0.03)).norm(), 0, 1e-15);
  std::ofstream(p) << "friction_n: [0.02, -0.01, 0.03]\n";
  try {
    load_effects(p);
    ADD_FAILURE() << "negative friction accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("field 'friction_n'"), std::string::npos) << e.what();
  }
}

// Diagonal compliance: each axis is a spring c in parallel with a Coulomb slider f. Closed form (from rest):
// loading d = c (F - f) once F > f; on reversal from F_max the slider sticks until F = F_max - 2 f, then the
// unloading branch is d = c (F + f): at the same level the branches differ by 2 c f (the loop width, 2 f in force).
TEST(HysteresisTwin, LoopMatchesTheClosedFormOfASpringWithACoulombSlider) {
  const Mat3 c = Vec3(0.4e-3, 0.3e-3, 0.5e-3).asDiagonal();  // m/N
  Effects e;
  e.friction_n = Vec3(0.25, 0.1, 0.0);
  const double f = 0.25, cx = 0.4e-3;
  const Vec3 a(0.22, 0.22, 0.22), b(0.16, 0.22, 0.28);
  struct S {
    Vec3 node;
    std::string dir;
    double fx;
    double want_x;  // closed form, m
  };
  const std::vector<S> path = {
      {a, "+u1", 0.2, 0.0},                  // below the friction limit from rest: nothing moves
      {a, "+u1", 1.0, cx * (1.0 - f)},       // loading branch
      {a, "+u1", 2.0, cx * (2.0 - f)},
      {a, "+u1", 3.0, cx * (3.0 - f)},       // turning point
      {a, "+u1", 2.8, cx * (3.0 - f)},       // within 2 f of the turning point: stuck
      {a, "+u1", 2.0, cx * (2.0 + f)},       // unloading branch
      {a, "+u1", 1.0, cx * (1.0 + f)},
      {a, "-u1", 2.0, cx * (-2.0 + f)},      // unloaded to 0 first (slips back to c f), then loaded the other way
      {b, "+u1", 1.0, cx * (1.0 - f)},       // another node: from rest again
  };
  std::vector<LoadStep> steps;
  for (size_t i = 0; i < path.size(); ++i) {
    Vec3 load = Vec3::Zero();
    load.x() = (path[i].dir[0] == '-' ? -1 : 1) * path[i].fx;
    steps.push_back({path[i].node, path[i].dir, load, static_cast<int>(i), c});
  }
  // the capture order, not the vector order, is the load path
  std::swap(steps[2], steps[5]);
  const std::vector<Vec3> phi = friction_forces(steps, e);
  std::swap(steps[2], steps[5]);
  std::vector<Vec3> ph = phi;
  std::swap(ph[2], ph[5]);
  std::vector<double> dx;
  Mat6 c6 = Mat6::Zero();  // the twin takes the 6x6 compliance at W_r; with no load offset only its 3x3 block acts
  c6.topLeftCorner<3, 3>() = c;
  for (size_t i = 0; i < path.size(); ++i) {
    const Vec3 d = twin_displacement_from_compliance(c6, e, steps[i].load_n, steps[i].capture_index, ph[i]);
    EXPECT_NEAR(d.x(), path[i].want_x, 1e-15) << "step " << i;
    EXPECT_NEAR(d.y(), 0, 1e-18);
    EXPECT_NEAR(d.z(), 0, 1e-18);
    dx.push_back(d.x());
  }
  EXPECT_NEAR(dx[5] - dx[2], 2 * cx * f, 1e-15);  // loop width at 2 N
  EXPECT_NEAR(dx[6] - dx[1], 2 * cx * f, 1e-15);  // and at 1 N
}

// The full coupled 3x3 compliance of the device: friction_step (exact stick/slip enumeration) against a coordinate
// descent on the same incremental energy (soft-thresholded coordinate minimisation, an independent algorithm).
TEST(HysteresisTwin, CoupledStepMatchesCoordinateDescentOnTheIncrementalEnergy) {
  const Mat3 c = device_compliance(ModelKind::Vjm, dev(), dev().joint_set("thesis"), Effects{}, Vec3(0.28, 0.16, 0.22));
  const Mat3 k = c.inverse();
  const Vec3 fs(0.3, 0.2, 0.5);
  auto descent = [&](const Vec3& p, const Vec3& f) {
    Vec3 d = p;
    for (int it = 0; it < 20000; ++it)
      for (int a = 0; a < 3; ++a) {
        const double g = f[a] - k.row(a).dot(d) + k(a, a) * d[a];  // F_a - sum_{b != a} K_ab d_b
        const double z = g - k(a, a) * p[a];
        d[a] = p[a] + (z > 0 ? 1 : -1) * std::max(std::abs(z) - fs[a], 0.0) / k(a, a);
      }
    return d;
  };
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n01(0, 1);
  Vec3 p = Vec3::Zero();
  int stuck_axes = 0, slipping_axes = 0, mixed_steps = 0;
  for (int step = 0; step < 12; ++step) {
    const Vec3 f = Vec3(n01(rng), n01(rng), n01(rng)) * (step % 3 == 0 ? 0.3 : 3.0);
    const Vec3 d = friction_step(c, fs, p, f), ref = descent(p, f);
    EXPECT_LT((d - ref).norm(), 1e-9 * ref.norm() + 1e-13) << "step " << step;
    // Coulomb: |phi_a| <= f_a, and phi_a = f_a sign(motion) where the axis moved
    const Vec3 phi = f - k * d;
    const int stuck_before = stuck_axes;
    for (int a = 0; a < 3; ++a) {
      EXPECT_LE(std::abs(phi[a]), fs[a] * (1 + 1e-9));
      if (std::abs(d[a] - p[a]) > 1e-12) {
        EXPECT_NEAR(phi[a], fs[a] * (d[a] > p[a] ? 1 : -1), 1e-9);
        ++slipping_axes;
      } else {
        ++stuck_axes;
      }
    }
    const int stuck_now = stuck_axes - stuck_before;
    mixed_steps += stuck_now > 0 && stuck_now < 3;
    p = d;
  }
  EXPECT_GT(stuck_axes, 0);  // both regimes were exercised, and steps where some axes stick while others slip
  EXPECT_GT(slipping_axes, 0);
  EXPECT_GT(mixed_steps, 0);
}

TEST(HysteresisTwin, ZeroFrictionLeavesTheTwinUnchanged) {
  const Plan h = plan("hysteresis");
  Effects e0, e1, e2;
  e0.load_tilt_rad = e1.load_tilt_rad = e2.load_tilt_rad = Vec3(0.01, -0.02, 0.005);
  e1.friction_n = Vec3::Zero();
  e2.friction_n = Vec3(0.02, 0.0, 0.0);
  const JointSet& j = dev().joint_set("thesis");
  const Campaign c0 = simulate(ModelKind::Vjm, dev(), j, e0, h, 9), c1 = simulate(ModelKind::Vjm, dev(), j, e1, h, 9),
                 c2 = simulate(ModelKind::Vjm, dev(), j, e2, h, 9);
  double max_change = 0;
  for (size_t i = 0; i < c0.measurements.size(); ++i) {
    EXPECT_EQ(c0.measurements[i].displacement_m, c1.measurements[i].displacement_m) << i;
    max_change = std::max(max_change, (c2.measurements[i].displacement_m - c0.measurements[i].displacement_m).norm());
  }
  EXPECT_GT(max_change, 1e-6);  // and a small friction does change it
}

// The load dimension's hysteresis term, at a node with one loading/unloading series along +u1 (3 levels up, 2 down):
// with r = p(F) + h [unloading], p quadratic, the fit leaves the top level to p and gives h = mean over the two
// shared levels of (r_unloading - r_loading), so with sigma s per capture sigma_h = s / 2 * sqrt(4) = s exactly.
TEST(HysteresisDiagnosis, LoadDimensionHysteresisTermMatchesItsClosedForm) {
  Plan p;
  const double lv[5] = {2.453, 4.905, 7.358, 4.905, 2.453};
  for (int s = 0; s < 5; ++s) p.items.push_back({Vec3(0.22, 0.22, 0.22), "+u1", lv[s], 0, s, s < 3 ? "loading" : "unloading"});
  p.directions = {"+u1"};
  Effects e;
  e.noise_sigma_m = 7e-6;
  Campaign c = simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), e, p, 1);
  const std::vector<Vec3> nominal = predict_with(ctx(c), {}, {});
  const double off[5] = {1e-6, -2e-6, 3e-6, 5e-6, 9e-6};  // residual along u1; unloading - loading = 7e-6 and 8e-6
  for (int s = 0; s < 5; ++s) c.measurements[s].displacement_m = nominal[s] + Vec3(off[s], 0, 0);
  const Diagnosis d = diagnose(ctx(c), DiagnoseOptions{{}, 0, 10, false});
  const LoadSeries* u1 = nullptr;
  for (const auto& ls : d.where.load_series) {
    if (ls.axis == 0) u1 = &ls;
    else EXPECT_EQ(std::find(ls.terms.begin(), ls.terms.end(), "hysteresis_m"), ls.terms.end());
  }
  ASSERT_NE(u1, nullptr);
  const auto it = std::find(u1->terms.begin(), u1->terms.end(), "hysteresis_m");
  ASSERT_NE(it, u1->terms.end());
  const size_t t = it - u1->terms.begin();
  EXPECT_NEAR(u1->value[t], 0.5 * (7e-6 + 8e-6), 1e-12);
  EXPECT_NEAR(u1->sigma[t], 7e-6, 1e-12);
  EXPECT_NE(diagnosis_to_json(ctx(c), d).find("hysteresis_m"), std::string::npos);
}

TEST(HysteresisDiagnosis, FrictionOnTheHysteresisPlanIsAttributedToFriction) {
  const Plan h = plan("hysteresis");
  Effects e;
  e.noise_sigma_m = 10e-6;
  e.friction_n = Vec3(0.02, 0.015, 0.03);
  const Campaign c = simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), e, h, 21);
  const Diagnosis d = diagnose(ctx(c));
  ASSERT_EQ(d.final_fit().candidates.size(), 1u) << d.verdict.text;
  EXPECT_EQ(candidate_library()[d.final_fit().candidates[0]].name, "friction") << d.verdict.text;
  EXPECT_TRUE(d.explained()) << d.verdict.text;
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(d.final_fit().params[a], e.friction_n[a] * 100, 4 * d.final_fit().sigma[a]) << a;
  // the loops themselves: the mean hysteresis term over the series is positive and several sigma
  double s = 0, w = 0;
  for (const auto& ls : d.where.load_series)
    for (size_t t = 0; t < ls.terms.size(); ++t)
      if (ls.terms[t] == "hysteresis_m") s += ls.value[t] / (ls.sigma[t] * ls.sigma[t]), w += 1 / (ls.sigma[t] * ls.sigma[t]);
  ASSERT_GT(w, 0);
  EXPECT_GT(s / w * std::sqrt(w), 4);
}

TEST(HysteresisDiagnosis, NoFrictionOnTheHysteresisPlanAttributesNothing) {
  Effects e;
  e.noise_sigma_m = 10e-6;
  const Campaign c = simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), e, plan("hysteresis"), 22);
  const Diagnosis d = diagnose(ctx(c));
  EXPECT_TRUE(d.final_fit().candidates.empty()) << d.verdict.text;
  EXPECT_TRUE(d.explained()) << d.verdict.text;
}

// One direction, one level, from rest at every node: friction along the load axis only shortens the loading branch,
// d = C (F - f1 e1) = (1 - f1 / F) C F, exactly a compliance (or camera) scale, so the audit must call them not separable.
TEST(HysteresisDiagnosis, AuditCallsFrictionAScaleOnALoadingOnlyOneDirectionPlan) {
  Plan p;
  for (const Vec3& n : thesis_grid(dev()))
    p.items.push_back({n, "+u1", 6.867, 0, static_cast<int>(p.items.size()), "loading"});
  p.directions = {"+u1"};
  Effects e;
  const Campaign c = simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), e, p, 2);
  const Identifiability a =
      audit_identifiability(ctx(c), {find_candidate("friction"), find_candidate("compliance_scale"), find_candidate("clearance")});
  EXPECT_TRUE(has_pair_h(a, "friction", "compliance_scale"));
  EXPECT_TRUE(a.insensitive.empty());
  // on the hysteresis plan the loops separate friction from every other candidate
  const Campaign ch = simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), e, plan("hysteresis"), 2);
  std::vector<int> all;
  for (size_t i = 0; i < candidate_library().size(); ++i) all.push_back(static_cast<int>(i));
  const Identifiability ah = audit_identifiability(ctx(ch), all);
  for (const auto& q : ah.not_separable) EXPECT_TRUE(q.a != "friction" && q.b != "friction") << q.a << " / " << q.b;
}
