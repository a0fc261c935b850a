// CLI tests of `stiffscope design` (confounded pairs of a plan and the cheapest separating addition) and of the
// analytics `stiffscope diagnose` adds to its JSON and report (whiteness, element projections, design).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
const fs::path kDir = stiffscope_test::scratch_dir("stiffscope_design_cli");
stiffscope_test::CliRun run(const std::string& args) { return stiffscope_test::run_stiffscope(args, kDir); }
std::string p(const std::string& name) { return (kDir / name).string(); }
const std::string kSrc = STIFFSCOPE_SOURCE_DIR;
const json* pair_of(const json& confounded, const std::string& a, const std::string& b) {
  for (const auto& c : confounded)
    if ((c["a"] == a && c["b"] == b) || (c["a"] == b && c["b"] == a)) return &c;
  return nullptr;
}
}  // namespace

TEST(DesignCli, ThesisPlanNamesTheCheapestAdditionPerConfoundedPair) {
  fs::create_directories(kDir);
  const auto r = run("design --plan " + kSrc + "/config/plans/thesis.yaml --json " + p("design.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json d = json::parse(stiffscope_test::slurp(p("design.json")));
  EXPECT_EQ(d["measurements"], 84);  // 27 x 3 + the three extra levels at the centre
  const json* gap = pair_of(d["confounded"], "clearance", "base_compliance");
  ASSERT_NE(gap, nullptr) << d.dump(1);
  ASSERT_TRUE((*gap)["separable_by_these_additions"].get<bool>());
  // both are odd in the load, so the opposite sign alone leaves them parallel; a second level separates them
  EXPECT_EQ((*gap)["cheapest_addition"]["name"], "second_level_centre");
  EXPECT_EQ((*gap)["cheapest_addition"]["extra_measurements"], 3);
  EXPECT_GT((*gap)["principal_cos_after"]["opposite_sign_all"].get<double>(), 0.999);
  const json* scale = pair_of(d["confounded"], "camera_scale", "compliance_scale");
  ASSERT_NE(scale, nullptr);
  EXPECT_FALSE((*scale)["separable_by_these_additions"].get<bool>());
  EXPECT_TRUE((*scale)["cheapest_addition"].is_null());
  EXPECT_NE(r.out.find("separable by adding a second load level"), std::string::npos) << r.out;
}

TEST(DesignCli, AMissingPlanIsOneSentenceAndWritesNothing) {
  fs::create_directories(kDir);
  const auto r = run("design --plan " + p("no_such_plan.yaml") + " --json " + p("none.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("no_such_plan.yaml"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(p("none.json")));
}

TEST(DesignCli, DiagnoseJsonAndReportCarryWhitenessElementsAndDesign) {
  fs::create_directories(kDir);
  std::ofstream(p("effects.yaml")) << "joint_stiffness:\n  - {joint: j1, dof: rz, leg: 2, scale: 0.8}\nnoise_sigma_mm: 0.005\n";
  ASSERT_EQ(run("simulate --plan " + kSrc + "/config/plans/thesis.yaml --effects " + p("effects.yaml") + " --seed 5 --json " +
                p("m.json")).code, 0);
  const auto r = run("diagnose --measured " + p("m.json") + " --json " + p("d.json") + " --report " + p("r.html"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json d = json::parse(stiffscope_test::slurp(p("d.json")));
  ASSERT_GT(d["element_projections"]["elements"].size(), 0u);
  EXPECT_EQ(d["element_projections"]["elements"][0]["name"], "j1_rz_leg2");
  EXPECT_EQ(d["residual_whiteness"]["state"], "white") << d["residual_whiteness"].dump(1);
  EXPECT_GT(d["residual_whiteness"]["tests"].size(), 6u);
  EXPECT_NE(pair_of(d["design"]["confounded"], "clearance", "base_compliance"), nullptr);
  for (const auto& s : d["selection"]) EXPECT_TRUE(s.contains("lopo_whitened_rms"));
  const std::string html = stiffscope_test::slurp(p("r.html"));
  EXPECT_NE(html.find("is the corrected model's residual white"), std::string::npos);
  EXPECT_NE(html.find("workspace_trend"), std::string::npos);  // one table holds every test of the final residual
  EXPECT_NE(html.find("j1_rz_leg2"), std::string::npos);
  EXPECT_NE(html.find("Design help"), std::string::npos);
  // every figure also as CSV: the element heatmap is among them
  bool element_csv = false;
  for (const auto& f : fs::directory_iterator(kDir / "r_figures"))
    element_csv = element_csv || stiffscope_test::slurp(f.path()).find("j1_rz") != std::string::npos;
  EXPECT_TRUE(element_csv);
}
