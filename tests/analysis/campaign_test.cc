// Campaign JSON and plan YAML: round trip, the thesis plan's size, and each bad input named in one sentence.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "fixtures.hpp"

using namespace stiffscope::analysis;
using nlohmann::json;

namespace {
using stiffscope_test::dev;
using stiffscope_test::plan_path;

json good() {
  json e = {{"node_mm", {220, 220, 220}}, {"load_n", {0, 0, -6.867}}, {"load_level_n", 6.867}, {"direction", "-u3"},
            {"repetition", 0}, {"capture_index", 0}, {"displacement_mm", {0.01, -0.02, -1.5}},
            {"covariance_mm2", {1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4}}};
  json e2 = e;
  e2["node_mm"] = {160, 220, 280};
  e2["capture_index"] = 1;
  return {{"format", "stiffscope-campaign-1"}, {"directions", {"-u3"}}, {"measurements", {e, e2}}};
}

std::string error_of(const json& j) { return stiffscope_test::campaign_error(j.dump(), "bad.json"); }
}  // namespace

TEST(Campaign, RoundTripKeepsEveryField) {
  const Campaign c = parse_campaign(good().dump(), "good.json", dev());
  ASSERT_EQ(c.measurements.size(), 2u);
  EXPECT_NEAR(c.measurements[0].displacement_m.z(), -1.5e-3, 1e-15);
  EXPECT_NEAR(c.measurements[1].node_m.x(), 0.160, 1e-15);
  EXPECT_NEAR(c.measurements[0].covariance(1, 1), 1e-10, 1e-22);
  const Campaign c2 = parse_campaign(campaign_to_json(c), "again.json", dev());
  ASSERT_EQ(c2.measurements.size(), 2u);
  EXPECT_NEAR((c2.measurements[1].displacement_m - c.measurements[1].displacement_m).norm(), 0, 1e-15);
  EXPECT_EQ(c2.measurements[1].capture_index, 1);
  EXPECT_EQ(c2.directions, c.directions);
}

TEST(Campaign, NaNIsNamed) {
  json j = good();
  j["measurements"][1]["displacement_mm"][2] = nullptr;  // JSON writes NaN as null
  const std::string e = error_of(j);
  EXPECT_NE(e.find("measurement 1"), std::string::npos) << e;
  EXPECT_NE(e.find("displacement_mm"), std::string::npos) << e;
}

TEST(Campaign, NodeOutsideTheWorkspaceIsNamed) {
  json j = good();
  j["measurements"][0]["node_mm"] = {220, 220, 400};
  const std::string e = error_of(j);
  EXPECT_NE(e.find("measurement 0"), std::string::npos) << e;
  EXPECT_NE(e.find("outside the workspace"), std::string::npos) << e;
}

TEST(Campaign, DeclaredDirectionWithoutMeasurementsIsNamed) {
  json j = good();
  j["directions"] = {"-u3", "+u1"};
  const std::string e = error_of(j);
  EXPECT_NE(e.find("+u1"), std::string::npos) << e;
  EXPECT_NE(e.find("no measurements"), std::string::npos) << e;
}

TEST(Campaign, ZeroLoadIsNamed) {
  json j = good();
  j["measurements"][1]["load_n"] = {0, 0, 0};
  j["measurements"][1]["load_level_n"] = 0;
  const std::string e = error_of(j);
  EXPECT_NE(e.find("measurement 1"), std::string::npos) << e;
  EXPECT_NE(e.find("zero load"), std::string::npos) << e;
}

TEST(Campaign, DuplicateEntryIsNamed) {
  json j = good();
  j["measurements"][1]["node_mm"] = {220, 220, 220};
  const std::string e = error_of(j);
  EXPECT_NE(e.find("measurement 1 duplicates"), std::string::npos) << e;
}

TEST(Campaign, OneMetreDisplacementIsUnitsCannotBeRight) {
  json j = good();
  j["measurements"][0]["displacement_mm"] = {0, 0, -1000};
  const std::string e = error_of(j);
  EXPECT_NE(e.find("units cannot be right"), std::string::npos) << e;
  EXPECT_NE(e.find("measurement 0"), std::string::npos) << e;
}

TEST(Campaign, LoadNotAlongItsDirectionAndBadCovarianceAreNamed) {
  json j = good();
  j["measurements"][0]["load_n"] = {6.867, 0, 0};
  EXPECT_NE(error_of(j).find("does not point along"), std::string::npos);
  j = good();
  j["measurements"][0]["covariance_mm2"] = {1e-4, 0, 0, 0, -1e-4, 0, 0, 0, 1e-4};
  EXPECT_NE(error_of(j).find("positive definite"), std::string::npos);
  j = good();
  j["measurements"][0]["direction"] = "x";
  EXPECT_NE(error_of(j).find("'direction'"), std::string::npos);
}

TEST(Plan, ThesisPlanIs27x3PlusTheLoadSeries) {
  const Plan p = load_plan(plan_path("thesis"), dev());
  EXPECT_EQ(p.items.size(), 27u * 3u + 3u);  // 6.867 N at the centre node is not measured twice
  int centre_levels = 0;
  for (const auto& x : p.items)
    if ((x.node_m - Vec3(0.22, 0.22, 0.22)).norm() < 1e-9 && x.direction == "-u3") ++centre_levels;
  EXPECT_EQ(centre_levels, 4);
  EXPECT_EQ(p.directions.size(), 3u);
  const Plan e = load_plan(plan_path("extended"), dev());
  // thesis items + 27 x 6 directions x 2 levels minus the 27 x 3 already measured at 6.867 N
  EXPECT_EQ(e.items.size(), 27u * 3u + 3u + 27u * 6u * 2u - 27u * 3u);
  EXPECT_EQ(e.directions.size(), 6u);
  // captures in expansion order, an unloaded reference capture before each arrival at a node, times at 30 s a capture
  int references = 0;
  for (size_t i = 0; i < e.items.size(); ++i) {
    const PlannedMeasurement& x = e.items[i];
    const bool arrival = i == 0 || (e.items[i - 1].node_m - x.node_m).norm() > 1e-9;
    references += arrival;
    EXPECT_EQ(x.capture_index, static_cast<int>(i) + references) << i;
    EXPECT_EQ(x.reference_capture, arrival ? x.capture_index - 1 : e.items[i - 1].reference_capture) << i;
    EXPECT_DOUBLE_EQ(x.time_s, 30.0 * x.capture_index);
    EXPECT_DOUBLE_EQ(x.reference_time_s, 30.0 * x.reference_capture);
  }
}
