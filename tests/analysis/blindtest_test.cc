// The blind test's library: the truth generator (kinds, magnitudes, signs, never two inseparable effects), the
// out-of-library shapes, the equivalence classes and the scoring of a trial against hand-made verdicts.
#include <gtest/gtest.h>

#include <cmath>

#include "fixtures.hpp"
#include "stiffscope/analysis/blindtest.hpp"
#include "stiffscope/analysis/statistics.hpp"

using namespace stiffscope::analysis;
using nlohmann::json;

namespace {
using stiffscope_test::ctx;
using stiffscope_test::sim;

struct Base {
  Campaign c;
  std::unique_ptr<CampaignModel> model;
  Identifiability audit;
  explicit Base(const std::string& plan) {
    Effects none;
    none.noise_sigma_m = 1e-5;
    c = sim(none, plan, 0);
    model = std::make_unique<CampaignModel>(ctx(c));
    audit = audit_identifiability(*model);
  }
};
const Base& thesis_base() {
  static const Base b("thesis");
  return b;
}

double rms(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]).squaredNorm();
  return std::sqrt(s / (3.0 * a.size()));
}

BlindVerdict verdict(std::vector<std::string> names, std::vector<std::vector<double>> p, std::vector<std::vector<double>> s, bool explained) {
  BlindVerdict v;
  v.found = std::move(names);
  v.params = std::move(p);
  v.sigma = std::move(s);
  v.explained = explained;
  v.heldout_after_m = 1e-5;
  return v;
}
}  // namespace

TEST(BlindTruth, KindsMagnitudesSignsAndNoInseparablePairs) {
  const Base& b = thesis_base();
  TruthOptions o;
  std::mt19937_64 rng(5);
  int kinds[4] = {0, 0, 0, 0};
  const int n = 300;
  for (int t = 0; t < n; ++t) {
    std::vector<Vec3> clean;
    const BlindTruth tr = draw_truth(*b.model, b.audit, b.audit.candidates, o, rng, &clean);
    ASSERT_EQ(clean.size(), b.c.measurements.size());
    const double mag = rms(clean, b.model->nominal()) / o.sigma_m;
    if (tr.kind == "null") {
      ++kinds[0];
      EXPECT_EQ(mag, 0);
    } else if (tr.kind == "outside") {
      ++kinds[3];
      EXPECT_NEAR(mag, tr.magnitude_sigma[0], 1e-9 * mag);
    } else {
      ++kinds[tr.kind == "library1" ? 1 : 2];
      ASSERT_EQ(tr.set.size(), tr.kind == "library1" ? 1u : 2u);
      size_t o2 = 0;
      for (size_t k = 0; k < tr.set.size(); ++k) {
        const Candidate& c = candidate_library()[tr.set[k]];
        // one correction step for the non-linear effects: within 5 % of the drawn magnitude, alone
        const std::vector<double> p(tr.params.begin() + o2, tr.params.begin() + o2 + c.params.size());
        const double alone = rms(b.model->predict({tr.set[k]}, p.data()), b.model->nominal()) / o.sigma_m;
        EXPECT_NEAR(alone, tr.magnitude_sigma[k], 0.05 * tr.magnitude_sigma[k]) << c.name;
        EXPECT_GE(tr.magnitude_sigma[k], o.min_sigma * 0.95 * (c.draw_cap < kUnbounded ? 0 : 1)) << c.name;
        for (size_t q = 0; q < c.params.size(); ++q) {
          if (c.draw_positive) EXPECT_GT(p[q], 0) << c.name;
          EXPECT_GE(p[q], c.params[q].plausible_lower) << c.name;
          EXPECT_LE(p[q], c.params[q].plausible_upper) << c.name;
          EXPECT_LE(std::abs(p[q]), c.draw_cap) << c.name;
        }
        o2 += c.params.size();
      }
      if (tr.set.size() == 2) EXPECT_LE(b.audit.cos(tr.set[0], tr.set[1]), kNotSeparableCos);
    }
  }
  // shares 20 / 40 / 20 / 20 %: each count within 4 binomial sd
  const double want[4] = {0.2, 0.4, 0.2, 0.2};
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(kinds[k], n * want[k], 4 * std::sqrt(n * want[k] * (1 - want[k]))) << k;
}

TEST(BlindTruth, OutOfLibraryShapesHaveUnitRmsAndTheirOwnLoadDependence) {
  const Base& b = thesis_base();
  for (int s = 0; s < kOutOfLibraryShapes; ++s) {
    std::string name;
    const auto v = out_of_library_shape(s, 2, b.c, &name);
    EXPECT_FALSE(name.empty());
    EXPECT_NEAR(rms(v, std::vector<Vec3>(v.size(), Vec3::Zero())), 1.0, 1e-12) << name;
  }
  // at the centre node, -u3 at four levels: the bowl does not depend on the load, the cube grows as F^3
  std::vector<size_t> centre;
  for (size_t i = 0; i < b.c.measurements.size(); ++i)
    if ((b.c.measurements[i].node_m - Vec3(0.22, 0.22, 0.22)).norm() < 1e-9 && b.c.measurements[i].direction == "-u3") centre.push_back(i);
  ASSERT_EQ(centre.size(), 4u);
  const auto bowl = out_of_library_shape(0, 2, b.c, nullptr), cube = out_of_library_shape(2, 2, b.c, nullptr);
  for (size_t i : centre) {
    EXPECT_NEAR(bowl[i].z(), bowl[centre[0]].z(), 1e-15);
    const double f = b.c.measurements[i].load_level_n, f0 = b.c.measurements[centre[0]].load_level_n;
    EXPECT_NEAR(cube[i].z() / cube[centre[0]].z(), std::pow(f / f0, 3), 1e-9);
  }
  EXPECT_THROW(out_of_library_shape(kOutOfLibraryShapes, 0, b.c, nullptr), std::invalid_argument);
}

TEST(BlindScore, AttributionUpToExactEquivalentsAndCoverageInTheFoundParameters) {
  const Base& b = thesis_base();
  const EquivalenceClasses eq(b.audit);
  EXPECT_EQ(eq.of("compliance_scale"), eq.of("camera_scale"));  // no load plan separates them
  EXPECT_NE(eq.of("clearance"), eq.of("j1_rz_all"));
  BlindTruth tr;
  tr.kind = "library1";
  tr.set = {find_candidate("compliance_scale")};
  tr.params = {0.01};
  tr.magnitude_sigma = {2.5};
  const auto clean = b.model->predict(tr.set, tr.params.data());
  // found as the camera scale: the same attribution; the truth restated as a camera scale is 0.01 too
  json s = score_trial(*b.model, eq, tr, clean, verdict({"camera_scale"}, {{0.0101}}, {{0.0002}}, true), 1e-5);
  EXPECT_TRUE(s["attributed"].get<bool>());
  EXPECT_TRUE(s["location_top1"].get<bool>());
  ASSERT_EQ(s["params"].size(), 1u);
  EXPECT_NEAR(s["params"][0]["truth"].get<double>(), 0.01, 1e-6);
  EXPECT_TRUE(s["params"][0]["inside_90"].get<bool>());
  // an estimate 3 sigma off is outside the 90 % interval
  s = score_trial(*b.model, eq, tr, clean, verdict({"compliance_scale"}, {{0.0106}}, {{0.0002}}, true), 1e-5);
  EXPECT_FALSE(s["params"][0]["inside_90"].get<bool>());
  // something else found, or not explained: no attribution
  EXPECT_FALSE(score_trial(*b.model, eq, tr, clean, verdict({"clearance"}, {{1, 1, 1}}, {{0.1, 0.1, 0.1}}, true), 1e-5)["attributed"].get<bool>());
  EXPECT_FALSE(score_trial(*b.model, eq, tr, clean, verdict({"camera_scale"}, {{0.01}}, {{0.0002}}, false), 1e-5)["attributed"].get<bool>());
  // a null trial: a false alarm if anything is found or the residual is called unexplained
  BlindTruth null;
  null.kind = "null";
  EXPECT_FALSE(score_trial(*b.model, eq, null, b.model->nominal(), verdict({}, {}, {}, true), 1e-5)["false_alarm"].get<bool>());
  EXPECT_TRUE(score_trial(*b.model, eq, null, b.model->nominal(), verdict({"drift"}, {{1, 1, 1}}, {{1, 1, 1}}, true), 1e-5)["false_alarm"].get<bool>());
  EXPECT_TRUE(score_trial(*b.model, eq, null, b.model->nominal(), verdict({}, {}, {}, false), 1e-5)["false_alarm"].get<bool>());
}

TEST(BlindScore, SummaryRatesCountWhatTheRecordsSay) {
  auto rec = [](const std::string& kind, double mag, bool attributed, bool top1, bool fa, bool out_ok, bool in90, double heldout) {
    json params = json::array();
    if (kind.rfind("library", 0) == 0) params.push_back({{"inside_90", in90}});
    return json{{"truth", {{"kind", kind}, {"magnitude_sigma", {mag}}}},
                {"scores", {{"attributed", attributed}, {"location_top1", top1}, {"false_alarm", fa}, {"outside_left_unexplained", out_ok},
                            {"residual_not_white", false}, {"heldout_rmse_over_sigma", heldout}, {"params", params}}}};
  };
  const std::vector<json> r = {rec("null", 0, false, false, false, false, false, 1),   rec("null", 0, false, false, true, false, false, 1),
                               rec("library1", 3, true, true, false, false, true, 0.9), rec("library1", 1.5, false, true, false, false, false, 2),
                               rec("library2", 0.7, true, false, false, false, false, 1.1), rec("outside", 2, false, false, false, true, false, 3)};
  const json s = blindtest_summary(r);
  EXPECT_DOUBLE_EQ(s["false_alarm_rate"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(s["attribution_rate_1sigma"].get<double>(), 0.5);  // magnitudes 3 and 1.5
  EXPECT_DOUBLE_EQ(s["attribution_rate_2sigma"].get<double>(), 1.0);  // only 3
  EXPECT_DOUBLE_EQ(s["location_top1_rate"].get<double>(), 2.0 / 3);
  EXPECT_DOUBLE_EQ(s["out_of_library_unexplained_rate"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(s["interval_coverage_90"].get<double>(), 1.0 / 3);
  EXPECT_DOUBLE_EQ(s["heldout_rmse_over_sigma"].get<double>(), 1.1);  // median of the attributed (0.9, 1.1)
  // Each rate's 95 % band is the Wilson interval of the same count over the same trials (statistics_test checks the
  // interval itself): 1 of 2 null trials, 2 of 3 library trials, 1 of 3 parameters, 1 of 1 outside.
  const auto band_is = [&](const char* name, int k, int n) {
    const auto [lo, hi] = stiffscope::analysis::wilson_interval(k, n, 1.959964);
    ASSERT_TRUE(s["bands_95"][name].is_array()) << name;
    EXPECT_DOUBLE_EQ(s["bands_95"][name][0].get<double>(), lo) << name;
    EXPECT_DOUBLE_EQ(s["bands_95"][name][1].get<double>(), hi) << name;
    EXPECT_LE(lo, s[name].get<double>());
    EXPECT_GE(hi, s[name].get<double>());
  };
  band_is("false_alarm_rate", 1, 2);
  band_is("location_top1_rate", 2, 3);
  band_is("interval_coverage_90", 1, 3);
  band_is("out_of_library_unexplained_rate", 1, 1);
  // No trials of a kind: no rate and no band.
  const json only_null = blindtest_summary({rec("null", 0, false, false, false, false, false, 1)});
  EXPECT_TRUE(only_null["interval_coverage_90"].is_null());
  EXPECT_TRUE(only_null["bands_95"]["interval_coverage_90"].is_null());
}
