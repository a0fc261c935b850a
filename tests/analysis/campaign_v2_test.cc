// Campaign version 2: every field round-trips, version 1 still loads, each new field's bad value is named in one
// sentence, the simulator writes references, times, rotations and cross covariances, and the diagnosis whitens with
// the full covariance (checked against a dense inverse of the whole campaign's covariance).
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "fixtures.hpp"
#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/twin.hpp"

using namespace stiffscope::analysis;
using nlohmann::json;

namespace {
using stiffscope_test::dev;
using stiffscope_test::plan;
using stiffscope_test::sim;
using stiffscope_test::thesis;

std::vector<double> cov36(double t_mm2, double r_mrad2, double tr = 0) {
  std::vector<double> v(36, 0.0);
  for (int a = 0; a < 3; ++a) v[7 * a] = t_mm2, v[7 * (a + 3)] = r_mrad2;
  v[3] = v[18] = tr;  // dx-rx coupling (mm mrad)
  return v;
}

// Two loaded captures (5, 6) at one node sharing reference capture 4, and one at another node (reference 7).
json good_v2() {
  json e = {{"node_mm", {220, 220, 220}}, {"load_n", {0, 0, -6.867}}, {"load_level_n", 6.867}, {"direction", "-u3"},
            {"repetition", 0}, {"capture_index", 5}, {"displacement_mm", {0.01, -0.02, -1.5}},
            {"rotation_mrad", {0.3, -0.1, 0.02}}, {"covariance_mm_mrad", cov36(1e-4, 4e-2, 1e-4)},
            {"reference_capture", 4}, {"time_s", 150.0}, {"reference_time_s", 120.0}, {"flags", {"low_contrast"}}};
  json e2 = e;
  e2["load_n"] = {0, 0, -3.434};
  e2["load_level_n"] = 3.434;
  e2["capture_index"] = 6;
  e2["time_s"] = 180.0;
  e2["flags"] = json::array();
  json e3 = e;
  e3["node_mm"] = {160, 220, 280};
  e3["capture_index"] = 8;
  e3["reference_capture"] = 7;
  e3["time_s"] = 240.0;
  e3["reference_time_s"] = 210.0;
  return {{"format", "stiffscope-campaign-2"},
          {"provenance", {{"device", "config/hiphad.yaml"}, {"device_sha256", "ab12"}, {"rig", "config/rig_sim.yaml"},
                          {"session", "sessions/s1"}, {"software_version", "0.1.0"}, {"produced_by", "process"}}},
          {"directions", {"-u3"}},
          {"measurements", {e, e2, e3}},
          {"cross_covariances", {{{"a", 0}, {"b", 1}, {"covariance_mm_mrad", cov36(5e-5, 2e-2)}}}}};
}

std::string v2_error_of(const json& j) { return stiffscope_test::campaign_error(j.dump(), "bad.json"); }
void expect_error(const json& j, const std::string& words) {
  const std::string e = v2_error_of(j);
  EXPECT_NE(e.find(words), std::string::npos) << e;
  EXPECT_NE(e.find("bad.json"), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}
}  // namespace

TEST(CampaignV2, RoundTripKeepsEveryField) {
  const Campaign c = parse_campaign(good_v2().dump(), "good.json", dev());
  ASSERT_EQ(c.measurements.size(), 3u);
  const Measurement& m = c.measurements[0];
  EXPECT_TRUE(m.has_rotation);
  EXPECT_NEAR(m.rotation_rad.x(), 0.3e-3, 1e-15);
  EXPECT_NEAR(m.covariance(0, 0), 1e-10, 1e-22);   // mm^2 -> m^2
  EXPECT_NEAR(m.covariance(3, 3), 4e-8, 1e-20);    // mrad^2 -> rad^2
  EXPECT_NEAR(m.covariance(0, 3), 1e-10, 1e-22);   // mm mrad -> m rad
  EXPECT_EQ(m.reference_capture, 4);
  EXPECT_DOUBLE_EQ(m.seconds_since_reference(), 30.0);
  EXPECT_EQ(m.flags, std::vector<std::string>{"low_contrast"});
  EXPECT_TRUE(c.has_time());
  EXPECT_EQ(c.provenance.produced_by, "process");
  ASSERT_EQ(c.cross_covariances.size(), 1u);
  EXPECT_NEAR(c.cross_covariances[0].covariance(1, 1), 5e-11, 1e-23);
  EXPECT_EQ(correlated_groups(c), (std::vector<std::vector<int>>{{0, 1}, {2}}));
  const Campaign c2 = parse_campaign(campaign_to_json(c), "again.json", dev());
  ASSERT_EQ(c2.measurements.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_LT((c2.measurements[i].covariance - c.measurements[i].covariance).norm(), 1e-20);
    EXPECT_LT((c2.measurements[i].rotation_rad - c.measurements[i].rotation_rad).norm(), 1e-15);
    EXPECT_EQ(c2.measurements[i].reference_capture, c.measurements[i].reference_capture);
    EXPECT_EQ(c2.measurements[i].time_s, c.measurements[i].time_s);
    EXPECT_EQ(c2.measurements[i].flags, c.measurements[i].flags);
  }
  EXPECT_LT((c2.cross_covariances[0].covariance - c.cross_covariances[0].covariance).norm(), 1e-20);
  EXPECT_EQ(c2.provenance.device_sha256, "ab12");
  EXPECT_EQ(c2.provenance.rig, "config/rig_sim.yaml");
}

TEST(CampaignV2, VersionOneStillLoadsWithoutTimeOrReferences) {
  json e = {{"node_mm", {220, 220, 220}}, {"load_n", {0, 0, -6.867}}, {"load_level_n", 6.867}, {"direction", "-u3"},
            {"repetition", 0}, {"capture_index", 0}, {"displacement_mm", {0.01, -0.02, -1.5}},
            {"covariance_mm2", {1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4}}};
  const json v1 = {{"format", "stiffscope-campaign-1"}, {"device", "/some/machine/config/hiphad.yaml"}, {"measurements", {e}}};
  const Campaign c = parse_campaign(v1.dump(), "v1.json", dev());
  EXPECT_FALSE(c.has_time());
  EXPECT_EQ(c.measurements[0].reference_capture, -1);
  EXPECT_DOUBLE_EQ(c.measurements[0].seconds_since_reference(), 0.0);
  // written back as version 2, the machine path becomes a portable one
  const json back = json::parse(campaign_to_json(c));
  EXPECT_EQ(back["format"], "stiffscope-campaign-2");
  EXPECT_EQ(back["provenance"]["device"], "config/hiphad.yaml");
  EXPECT_EQ(portable_path("/home/x/data/dev.yaml"), "dev.yaml");
  EXPECT_EQ(portable_path("mine/dev.yaml"), "mine/dev.yaml");
}

TEST(CampaignV2, EachBadNewFieldIsNamedInOneSentence) {
  json j = good_v2();
  j["measurements"][0].erase("rotation_mrad");
  expect_error(j, "needs 'rotation_mrad'");
  j = good_v2();
  j["measurements"][0]["covariance_mm_mrad"][21] = -1;  // rx variance negative
  expect_error(j, "covariance_mm_mrad' is not positive definite");
  j = good_v2();
  j["measurements"][0]["covariance_mm_mrad"][21] = 1e6;  // 1000 mrad sigma
  expect_error(j, "units cannot be right");
  j = good_v2();
  j["measurements"][2].erase("time_s");
  j["measurements"][2].erase("reference_time_s");
  expect_error(j, "'time_s' is given for 2 of 3 measurements");
  j = good_v2();
  j["measurements"][1]["reference_time_s"] = 200.0;
  expect_error(j, "'reference_time_s' is later");
  j = good_v2();
  j["measurements"][1]["reference_capture"] = 6;
  expect_error(j, "'reference_capture' must be a capture before this one");
  j = good_v2();
  j["measurements"][1]["reference_capture"] = 5;  // the capture of measurement 0
  expect_error(j, "not an unloaded reference");
  j = good_v2();
  j["measurements"][2]["reference_capture"] = 4;  // another node
  expect_error(j, "at another node");
  j = good_v2();
  j["cross_covariances"][0]["b"] = 2;  // measurements 0 and 2 do not share a reference
  expect_error(j, "do not share a reference capture");
  j = good_v2();
  j["cross_covariances"][0]["covariance_mm_mrad"] = cov36(2e-4, 4e-2);  // larger than either variance
  expect_error(j, "not positive definite");
  j = good_v2();
  j["cross_covariances"][0]["a"] = 1;
  j["cross_covariances"][0]["b"] = 0;
  expect_error(j, "a < b");
}

TEST(CampaignV2, SimulateWritesReferencesTimesRotationsAndCrossCovariances) {
  Effects e;
  e.noise_sigma_m = 1e-12;
  e.noise_sigma_rad = 1e-12;
  e.load_offset_m = Vec3(0.003, 0, -0.002);
  e.camera_scale = 1.02;
  const Campaign c = sim(e, "thesis", 3);
  EXPECT_TRUE(c.has_time());
  EXPECT_EQ(c.provenance.produced_by, "simulate");
  EXPECT_EQ(c.provenance.device, "config/hiphad.yaml");  // not the machine's absolute path
  for (const Measurement& x : c.measurements) {
    ASSERT_TRUE(x.has_rotation);
    ASSERT_GE(x.reference_capture, 0);
    // the rotation is the 6x6 compliance's (the camera scale stretches lengths, not angles); closed form at W_r
    const Mat6 k = wrist_stiffness(ModelKind::Vjm, dev(), inverse_kinematics(dev(), x.node_m), thesis());
    Vec6 w;
    w << x.load_n, e.load_offset_m.cross(x.load_n);
    const Vec6 d = k.ldlt().solve(w);
    EXPECT_LT((x.rotation_rad - d.tail<3>()).norm(), 1e-9 * d.tail<3>().norm() + 1e-11);
    EXPECT_LT((x.displacement_m - 1.02 * d.head<3>()).norm(), 1e-9 * d.head<3>().norm() + 1e-11);
  }
  EXPECT_TRUE(c.cross_covariances.empty());  // independent noise by default
  const Campaign c2 = parse_campaign(campaign_to_json(c), "again.json", dev());
  EXPECT_EQ(c2.measurements.size(), c.measurements.size());

  // with half the variance from the reference capture, every pair sharing a reference gets f sigma^2
  Effects f;
  f.reference_noise_share = 0.5;
  const Campaign cf = sim(f, "thesis", 3);
  size_t pairs = 0;
  for (const auto& g : correlated_groups(cf)) pairs += g.size() * (g.size() - 1) / 2;
  EXPECT_EQ(cf.cross_covariances.size(), pairs);
  EXPECT_GT(pairs, 27u);
  EXPECT_NEAR(cf.cross_covariances[0].covariance(2, 2), 0.5 * f.noise_sigma_m * f.noise_sigma_m, 1e-24);
  validate_campaign(cf, dev());
}

TEST(CampaignV2, SimulatedReferenceNoiseHasTheStatedCrossCovariance) {
  // Noise only: the sample covariance of two measurements' displacement noise over all pairs sharing a reference
  // is f sigma^2 (and 0 across references).
  Effects f;
  f.reference_noise_share = 0.6;
  f.noise_sigma_m = 1e-5;
  const Campaign c = sim(f, "extended", 8);
  Effects none;
  none.noise_sigma_m = 1e-15;
  none.noise_sigma_rad = 1e-15;
  const Campaign clean = sim(none, "extended", 8);
  double same = 0, var = 0;
  int n_same = 0, n_var = 0;
  for (const CrossCovariance& x : c.cross_covariances) {
    const Vec3 a = c.measurements[x.a].displacement_m - clean.measurements[x.a].displacement_m;
    const Vec3 b = c.measurements[x.b].displacement_m - clean.measurements[x.b].displacement_m;
    same += a.dot(b) / 3, ++n_same;
  }
  for (size_t i = 0; i < c.measurements.size(); ++i)
    var += (c.measurements[i].displacement_m - clean.measurements[i].displacement_m).squaredNorm() / 3, ++n_var;
  EXPECT_NEAR(var / n_var, 1e-10, 0.15e-10);
  // pairs within a group are not independent of each other: a loose 25 % bound on the mean of ~2000 pair products
  EXPECT_NEAR(same / n_same, 0.6e-10, 0.15e-10);
}

TEST(CampaignV2, DiagnosisWhitensWithTheWholeCovarianceOfEachGroup) {
  // chi2 of the nominal model = r^T S^-1 r with S the dense covariance of the whole campaign (cross covariances
  // included), computed here with one dense solve instead of the diagnosis's block Cholesky per group.
  Effects f;
  f.reference_noise_share = 0.7;
  f.joint_scales.push_back({5, 3, 1, 0.9});
  const Campaign c = sim(f, "thesis", 5);
  std::vector<int> all(c.measurements.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  const Eigen::MatrixXd s = joint_covariance(c, all, false);
  const std::vector<Vec3> nominal = predict_with(stiffscope_test::ctx(c), {}, {});
  Eigen::VectorXd r(3 * all.size());
  for (size_t i = 0; i < all.size(); ++i) r.segment<3>(3 * i) = c.measurements[i].displacement_m - nominal[i];
  const double chi2_dense = r.dot(s.ldlt().solve(r));
  const CampaignModel model(stiffscope_test::ctx(c));  // the nominal model: no candidate
  const double chi2 = model.chi2(model.nominal());
  EXPECT_NEAR(chi2, chi2_dense, 1e-9 * chi2_dense);
  // ignoring the cross covariances gives another number (the check above is not vacuous)
  const Eigen::MatrixXd diag = s.diagonal().asDiagonal();
  EXPECT_GT(std::abs(r.dot(diag.ldlt().solve(r)) - chi2_dense), 0.01 * chi2_dense);
}

TEST(CampaignV2, FittedSigmasAreHonestAndSmallerWithTheCrossCovariances) {
  // A shared reference shifts every displacement at a node together. With the full covariance the other directions
  // at a node read that shift, so the fitted base compliance is better determined: for 3 measurements per node with
  // share f, the information on c1 grows by (1 + f) / ((1 - f)(1 + 2 f)) = 3.46 at f = 0.8 (sigma x 0.54), and the
  // pulls (estimate - truth) / sigma keep unit spread over 24 campaigns.
  Effects e;
  e.reference_noise_share = 0.8;
  e.base_compliance.diagonal().head<3>() = Vec3(2e-6, 1e-6, 3e-6);
  double s2 = 0, ratio = 0;
  int n = 0;
  for (int seed = 0; seed < 24; ++seed) {
    const Campaign c = sim(e, "thesis", 100 + seed);
    const FitResult f = fit_candidates(stiffscope_test::ctx(c), {find_candidate("base_compliance")});
    Campaign naive = c;
    naive.cross_covariances.clear();
    const FitResult g = fit_candidates(stiffscope_test::ctx(naive), {find_candidate("base_compliance")});
    for (int a = 0; a < 3; ++a) {
      const double pull = (f.params[a] * 1e-5 - e.base_compliance(a, a)) / (f.sigma[a] * 1e-5);
      s2 += pull * pull, ++n;
      ratio += f.sigma[a] / g.sigma[a];
    }
  }
  EXPECT_NEAR(std::sqrt(s2 / n), 1.0, 0.3);  // 72 pulls: sd of the rms ~ 0.08
  EXPECT_NEAR(ratio / n, 0.54, 0.06);        // the centre node has more than 3 measurements
}

TEST(TwinMotion, FullSixDofDisplacementIncludesEveryEffect) {
  const Vec3 node(0.25, 0.19, 0.24), f(0, 6.867, 0);
  const Mat6 k = wrist_stiffness(ModelKind::Vjm, dev(), inverse_kinematics(dev(), node), thesis());
  Effects e;
  e.load_offset_m = Vec3(0.002, -0.001, 0.004);
  e.camera_scale = 1.01;
  e.camera_rotation_rad = Vec3(0, 0, 0.01);
  e.drift_m_per_s = Vec3(1e-8, 0, 0);
  e.clearance_m = Vec3(0, 20e-6, 0);
  const WristMotion w = twin_wrist_motion(ModelKind::Vjm, dev(), thesis(), e, node, f, 60);
  Vec6 wrench;
  wrench << f, e.load_offset_m.cross(f);
  Vec6 phys = k.ldlt().solve(wrench);
  phys[1] += 20e-6 * std::tanh(6.867 / 0.05);  // the clearance translates along the load
  EXPECT_LT((w.physical - phys).norm(), 1e-9 * phys.norm());
  const Mat3 rc = Eigen::AngleAxisd(0.01, Vec3::UnitZ()).toRotationMatrix();
  EXPECT_LT((w.measured.head<3>() - (1.01 * rc * phys.head<3>() + Vec3(60e-8, 0, 0))).norm(), 1e-9 * phys.norm());
  EXPECT_LT((w.measured.tail<3>() - rc * phys.tail<3>()).norm(), 1e-9 * phys.norm());
  // the translation-only functions agree with it
  EXPECT_LT((twin_displacement(ModelKind::Vjm, dev(), thesis(), e, node, f, 60) - w.measured.head<3>()).norm(), 1e-15);
}
