// The finite-element reality (analysis/fe_reality.hpp), a structure built differently from the models under test:
// its section model against closed forms, its assembly against the SMA where both model the same thing, and the
// diagnosis on campaigns it measures (EFFECTS.md "A reality of our own"): either the reported accounts hold the
// truth's account in the library's terms, or the verdict is "not explained"; never one confident wrong account.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "fixtures.hpp"
#include "stiffscope/analysis/fe_reality.hpp"
#include "stiffscope/analysis/stiffness.hpp"

namespace {

using namespace stiffscope::analysis;
using namespace stiffscope_test;

TEST(FeReality, RectangleTorsionConstantMatchesTheTabulatedValues) {
  // Timoshenko & Goodier's table: k1 = J / (b h^3) = 0.141 (square), 0.196 (b/h = 1.5), 0.229 (2), 0.263 (3), 0.312 (10)
  const double h = 0.01;
  for (auto [ratio, k1] : {std::pair{1.0, 0.1406}, {1.5, 0.196}, {2.0, 0.229}, {3.0, 0.263}, {10.0, 0.312}})
    EXPECT_NEAR(rectangle_torsion_constant(ratio * h, h) / (ratio * h * h * h * h), k1, 0.0015) << "b/h " << ratio;
  // a thin strip: b h^3 / 3 (1 - 0.630 h / b)
  EXPECT_NEAR(rectangle_torsion_constant(1.0, 0.01) / (1.0 * 1e-6 / 3), 1 - 0.630 * 0.01, 1e-4);
}

// The wrist compliance of a reality, column by column (unit forces and moments at W_r).
Mat6 fe_compliance(const FeReality& r, const Vec3& w) {
  std::vector<Vec6> unit;
  for (int i = 0; i < 6; ++i) unit.push_back(Vec6::Unit(i));
  const std::vector<Vec6> d = fe_displacements(dev(), r, w, unit);
  Mat6 c;
  for (int i = 0; i < 6; ++i) c.col(i) = d[i];
  return c;
}

TEST(FeReality, ItsTimoshenkoSegmentsAreTheSmaAndEulerBernoulliLeavesTheShearOut) {
  // the device file's links are Timoshenko beams (shear_coefficient 5/6); this reality cuts each into six segments
  // with its own element, assembly and penalty constraints, which for a uniform beam under end loads is the same
  DeviceModel eb_device = dev();
  for (Section& s : eb_device.sections) s.shear_area_m2 = 0;
  for (const Vec3& w : {Vec3(0.22, 0.22, 0.22), Vec3(0.16, 0.28, 0.2), Vec3(0.28, 0.17, 0.26)}) {
    const Mat3 sma = sma_stiffness(dev(), inverse_kinematics(dev(), w), thesis()).inverse().topLeftCorner<3, 3>();
    const Mat3 sma_eb = sma_stiffness(eb_device, inverse_kinematics(eb_device, w), thesis()).inverse().topLeftCorner<3, 3>();
    FeReality eb = fe_reality_of(thesis(), "Euler-Bernoulli");
    eb.shear = false;
    eb.segments_per_link = 1;
    const Mat3 c_eb = fe_compliance(eb, w).topLeftCorner<3, 3>();
    const Mat3 c_fine = fe_compliance(fe_reality_of(thesis(), "Timoshenko"), w).topLeftCorner<3, 3>();
    const double rel_eb = (c_eb - sma_eb).norm() / sma_eb.norm(), rel_fine = (c_fine - sma).norm() / sma.norm();
    const double shear = (sma - sma_eb).norm() / sma.norm();
    std::printf("[ fe ] node %.0f %.0f %.0f mm: EB x1 vs SMA(EB) %.1e, Timoshenko x6 vs SMA %.1e, shear's share %.1e\n",
                1e3 * w[0], 1e3 * w[1], 1e3 * w[2], rel_eb, rel_fine, shear);
    EXPECT_LT(rel_eb, 1e-5);
    EXPECT_LT(rel_fine, 1e-5);
    EXPECT_GT(shear, 5e-4);  // what the thesis's Euler-Bernoulli links leave out: 5-10 um at 5 mm
    EXPECT_LT(shear, 5e-3);
  }
}

}  // namespace

namespace {

// A reality and its differences from the thesis device in the library's terms (the candidates they are, by
// construction; those the plan cannot see are dropped by visible_truth).
struct FeCase {
  FeReality reality;
  std::vector<std::string> truth;
};

std::vector<FeCase> fe_cases() {
  std::vector<FeCase> c;
  c.push_back({fe_reality_of(thesis(), "control (the thesis device)"), {}});
  {
    FeReality r = fe_reality_of(thesis(), "joints: braked cranks 2x stiffer, leg 3's elbow tilts 0.7x");
    for (auto& leg : r.joints) leg[0][5] *= 2;
    r.joints[2][5][3] *= 0.7;
    r.joints[2][5][4] *= 0.7;
    c.push_back({r, {"j1_rz_all", "j6_tilt_leg3"}});
  }
  {
    FeReality r = fe_reality_of(thesis(), "links: leg 1's link 4 EIz 0.6x, leg 2's link 3 GJ 0.5x");
    for (Link l : {Link::l41, Link::l42, Link::l43, Link::l44}) r.eiz[0][int(l)] = 0.6;
    for (Link l : {Link::l31, Link::l32}) r.gj[1][int(l)] = 0.5;
    c.push_back({r, {"l4_EIz_leg1", "l3_GJ_leg2"}});
  }
  {  // Saint-Venant torsion where Table 3.7 writes the polar moment, on the sections that are solid rectangles
    FeReality r = fe_reality_of(thesis(), "torsion: Saint-Venant constants of the solid rectangles");
    r.saint_venant_torsion = true;
    std::vector<std::string> t;
    for (int l = 0; l < kLinksPerLeg; ++l) {
      const Section& s = dev().sections[l];
      const double dy = std::sqrt(12 * s.iz_m4 / s.area_m2), dz = std::sqrt(12 * s.iy_m4 / s.area_m2);
      if (std::abs(dy * dz / s.area_m2 - 1) >= 0.02) continue;
      std::string n = link_name(Link(l));
      if (n == "l31" || n == "l32") n = "l3";
      if (n.size() == 3 && n[1] == '4') n = "l4";
      if (!has(t, n + "_GJ_all")) t.push_back(n + "_GJ_all");
    }
    c.push_back({r, t});
  }
  return c;
}

// The members of `truth` the plan can see on the noise-free campaign `m`: repeatedly the member whose removal
// raises the fit's chi2 least is dropped while that rise is below 9 (three sigma of one parameter). `weakest`: the
// smallest rise among the members kept (0 when none is).
std::vector<std::string> visible_truth(const CampaignModel& m, std::vector<std::string> truth, double* weakest) {
  *weakest = 0;
  while (!truth.empty()) {
    const double full = fit_candidates(m, candidate_indices(truth), {}, {}, false).chi2;
    double least = 1e300;
    size_t drop = 0;
    for (size_t k = 0; k < truth.size(); ++k) {
      std::vector<std::string> less = truth;
      less.erase(less.begin() + static_cast<long>(k));
      const double rise = (less.empty() ? m.chi2(m.nominal()) : fit_candidates(m, candidate_indices(less), {}, {}, false).chi2) - full;
      if (rise < least) least = rise, drop = k;
    }
    if (least >= 9) {
      *weakest = least;
      break;
    }
    truth.erase(truth.begin() + static_cast<long>(drop));
  }
  return truth;
}

// Whether a reported account stands for `truth` (up to the plan's exact equivalents, as the blind test scores it).
bool truth_reported(const CandidateTable& t, const Diagnosis& g, const std::vector<std::string>& truth) {
  const EquivalenceClasses eq(g.audit);
  auto classes = [&](const std::vector<std::string>& names) {
    std::vector<std::string> c;
    for (const std::string& n : names) c.push_back(eq.of(n));
    std::sort(c.begin(), c.end());
    return c;
  };
  const std::vector<std::string> want = classes(truth);
  for (const Account& a : g.accounts.reported) {
    std::vector<std::vector<int>> sets = a.equivalent_sets;
    sets.push_back(a.candidates);
    for (const auto& set : sets) {
      std::vector<std::string> names;
      for (int c : set) names.push_back(t[c].name);
      if (classes(names) == want) return true;
    }
  }
  return false;
}

// Every case of the reality, measured on the thesis plan with 10 um of noise (seeds 1..STIFFSCOPE_FE_SEEDS, 2 unless
// set): the reported accounts hold the truth's visible account, or the verdict is "not explained" (never an explained
// verdict whose accounts all miss the truth). The README and EFFECTS.md quote the rates over 20 seeds.
TEST(FeRealityDiagnosis, TheReportedAccountsHoldTheTruthOrTheVerdictIsNotExplained) {
  const Campaign base = noise_free_campaign("thesis");
  for (const FeCase& k : fe_cases()) {
    Campaign exact = base;
    const std::vector<Vec3> d = fe_campaign_displacements(dev(), k.reality, base);
    for (size_t i = 0; i < d.size(); ++i) exact.measurements[i].displacement_m = d[i];
    const CampaignModel m(ctx(exact));
    double weakest = 0;  // the smallest chi2 rise of leaving one member of the truth out
    const std::vector<std::string> truth = visible_truth(m, k.truth, &weakest);
    std::string shown;
    for (const std::string& n : truth) shown += (shown.empty() ? "" : " + ") + n;
    std::printf("[ fe case ] %s: chi2 against the thesis device %.1f on %zu residuals; visible truth: %s\n",
                k.reality.name.c_str(), m.chi2(m.nominal()), 3 * d.size(), shown.empty() ? "(no effect)" : shown.c_str());
    const char* env = std::getenv("STIFFSCOPE_FE_SEEDS");
    const int seeds = env ? std::max(1, std::atoi(env)) : 2;
    int held_or_unexplained = 0;
    for (int seed = 1; seed <= seeds; ++seed) {
      std::mt19937_64 rng(static_cast<std::uint64_t>(seed));
      const Campaign noisy = noisy_campaign(base, d, 10e-6, rng);
      const Diagnosis g = diagnose(ctx(noisy), DiagnoseOptions{});
      const bool held = truth_reported(candidate_library(), g, truth);
      std::printf("[ fe case ]   seed %d: %s, truth's account %s; accounts:", seed, g.explained() ? "explained" : "not explained",
                  held ? "reported" : "NOT reported");
      for (const Account& a : g.accounts.reported) std::printf(" %s (p %.2f)", a.names().c_str(), a.probability);
      std::printf("\n");
      held_or_unexplained += held || !g.explained();
      EXPECT_TRUE(held || !g.explained()) << k.reality.name << ", seed " << seed << ": " << g.verdict.text;
    }
    std::printf("[ fe case ]   truth reported or not explained in %d of %d seeds (weakest member: chi2 rise %.0f)\n",
                held_or_unexplained, seeds, weakest);
  }
}

}  // namespace
