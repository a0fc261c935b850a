// CLI tests of `stiffscope simulate`, `diagnose` and `identify`: a run on a simulated campaign, and bad campaigns
// rejected with one sentence, exit 1 and nothing written.
#include <gtest/gtest.h>

#include "cli_util.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/wait.h>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
const fs::path kDir = stiffscope_test::scratch_dir("stiffscope_diagnose_cli");
using stiffscope_test::CliRun;
using stiffscope_test::slurp;
CliRun run(const std::string& args) { return stiffscope_test::run_stiffscope(args, kDir); }
std::string p(const std::string& name) { return (kDir / name).string(); }
const std::string kSrc = STIFFSCOPE_SOURCE_DIR;

class DiagnoseCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    fs::remove_all(kDir);
    fs::create_directories(kDir);
    std::ofstream(p("effects.yaml")) << "joint_stiffness:\n  - {joint: j1, dof: rz, scale: 0.5}\nnoise_sigma_mm: 0.01\n";
    ASSERT_EQ(run("simulate --plan " + kSrc + "/config/plans/thesis.yaml --effects " + p("effects.yaml") +
                  " --seed 4 --json " + p("m.json"))
                  .code,
              0);
  }
  // Writes a copy of the simulated campaign with one change, runs diagnose, and checks the rejection.
  static void expect_rejected(const std::string& name, const std::function<void(json&)>& edit, const std::string& words) {
    json j = json::parse(slurp(p("m.json")));
    edit(j);
    std::ofstream(p(name + ".json")) << j.dump();
    const CliRun r = run("diagnose --measured " + p(name + ".json") + " --json " + p(name + "_out.json"));
    EXPECT_EQ(r.code, 1) << name << ": " << r.err;
    EXPECT_NE(r.err.find(words), std::string::npos) << name << ": " << r.err;
    EXPECT_NE(r.err.find(name + ".json"), std::string::npos) << r.err;  // names the file
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;  // one line
    EXPECT_FALSE(fs::exists(p(name + "_out.json"))) << name;
  }
};
}  // namespace

TEST_F(DiagnoseCli, DiagnoseFindsTheSimulatedJointAndWritesJson) {
  const CliRun r = run("diagnose --measured " + p("m.json") + " --json " + p("d.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json d = json::parse(slurp(p("d.json")));
  ASSERT_GE(d["fit"]["effects"].size(), 1u);
  EXPECT_EQ(d["fit"]["effects"][0]["name"], "j1_rz_all") << d["verdict"];
  const double v = d["fit"]["effects"][0]["params"][0]["value"].get<double>();
  const double s = d["fit"]["effects"][0]["params"][0]["sigma"].get<double>();
  EXPECT_NEAR(v, 1.0, 4 * s);  // scale 0.5 = compliance +100 %
  EXPECT_TRUE(d["explained"].get<bool>());
  EXPECT_LT(d["how_far"]["heldout_rmse_after_mm"].get<double>(), 0.011);
  EXPECT_GT(d["how_far"]["nominal_rmse_mm"].get<double>(), 0.1);
  EXPECT_NE(r.out.find("verdict: explained by j1_rz_all"), std::string::npos) << r.out;
}

TEST_F(DiagnoseCli, IdentifyReportsJointStiffnessWithSigma) {
  const CliRun r = run("identify --measured " + p("m.json") + " --candidates j1_rz_all,j5_tilt_all --json " + p("i.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json f = json::parse(slurp(p("i.json")));
  ASSERT_EQ(f["effects"].size(), 2u);
  const double v = f["effects"][0]["params"][0]["value"].get<double>(), s = f["effects"][0]["params"][0]["sigma"].get<double>();
  EXPECT_NEAR(v, 1.0, 4 * s);
  const double v5 = f["effects"][1]["params"][0]["value"].get<double>(), s5 = f["effects"][1]["params"][0]["sigma"].get<double>();
  EXPECT_NEAR(v5, 0.0, 4 * s5);
}

TEST_F(DiagnoseCli, BadCampaignsAreRejectedWithNothingWritten) {
  expect_rejected("nan", [](json& j) { j["measurements"][3]["displacement_mm"][0] = nullptr; }, "measurement 3");
  expect_rejected("outside", [](json& j) { j["measurements"][5]["node_mm"] = {220, 100, 220}; }, "outside the workspace");
  expect_rejected("nodir", [](json& j) {
    json keep = json::array();
    for (auto& m : j["measurements"])
      if (m["direction"] != "+u2") keep.push_back(m);
    j["measurements"] = keep;
  }, "+u2 is declared");
  expect_rejected("zero", [](json& j) {
    j["measurements"][0]["load_n"] = {0, 0, 0};
    j["measurements"][0]["load_level_n"] = 0;
  }, "zero load");
  expect_rejected("dup", [](json& j) { j["measurements"].push_back(j["measurements"][7]); }, "duplicates");
  expect_rejected("metre", [](json& j) { j["measurements"][2]["displacement_mm"] = {0, 0, 1000}; }, "units cannot be right");
}

// Four shards of one trial set run by GNU parallel and merged give the unsharded run's output, byte for byte (the
// records in trial order, the summary, the keys).
TEST_F(DiagnoseCli, BlindtestShardsRunByGnuParallelMergeToTheUnshardedOutput) {
  const std::string common = "--trials 8 --seed 5 --plan thesis --threads 1";
  const CliRun whole = run("blindtest " + common + " --json " + p("whole.json"));
  ASSERT_EQ(whole.code, 0) << whole.err;
  const std::string cmd = "parallel --halt now,fail=1 " + std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope blindtest " + common +
                          " --shard {}/4 --json " + p("shard{}.json") + " ::: 1 2 3 4 2>" + p("parallel_err.txt");
  ASSERT_EQ(std::system(cmd.c_str()), 0) << slurp(p("parallel_err.txt"));
  for (int k = 1; k <= 4; ++k) {
    const json s = json::parse(slurp(p("shard" + std::to_string(k) + ".json")));
    EXPECT_EQ(s["records"].size(), 2u);  // trials k-1 and k+3
    EXPECT_EQ(s["shard"], std::to_string(k) + "/4");
  }
  const CliRun merged = run("blindtest --merge " + p("shard3.json") + " " + p("shard1.json") + " " + p("shard4.json") + " " +
                            p("shard2.json") + " --json " + p("merged.json"));
  ASSERT_EQ(merged.code, 0) << merged.err;
  EXPECT_EQ(slurp(p("merged.json")), slurp(p("whole.json")));
  EXPECT_EQ(slurp(p("merged.json.keys.json")), slurp(p("whole.json.keys.json")));
  // a shard missing, or one of another trial set, is refused naming it
  const CliRun missing = run("blindtest --merge " + p("shard1.json") + " " + p("shard2.json") + " --json " + p("m2.json"));
  EXPECT_EQ(missing.code, 1);
  EXPECT_NE(missing.err.find("is in none of the shards"), std::string::npos) << missing.err;
  const CliRun twice = run("blindtest --merge " + p("shard1.json") + " " + p("shard1.json") + " --json " + p("m3.json"));
  EXPECT_EQ(twice.code, 1);
  EXPECT_NE(twice.err.find("is in both"), std::string::npos) << twice.err;
}

TEST_F(DiagnoseCli, BlindtestWritesSummaryAndASeparateKeyFile) {
  const CliRun r = run("blindtest --trials 4 --seed 4 --plan thesis --keep --work " + p("bt_work") + " --json " + p("bt.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json b = json::parse(slurp(p("bt.json")));
  for (const char* k : {"attribution_rate_1sigma", "attribution_rate_2sigma", "false_alarm_rate", "location_top1_rate",
                        "heldout_rmse_over_sigma", "interval_coverage_90", "out_of_library_unexplained_rate"})
    EXPECT_TRUE(b["summary"].contains(k)) << k;
  ASSERT_EQ(b["records"].size(), 4u);
  const json keys = json::parse(slurp(p("bt.json.keys.json")));
  ASSERT_EQ(keys.size(), 4u);
  for (int t = 0; t < 4; ++t) EXPECT_EQ(keys[t], b["records"][t]["truth"]);
  // Each trial was diagnosed by a separate process from its campaign file alone: the kept folder holds the
  // campaign and that process's diagnosis (whose verdict is the one scored), and nothing of the key.
  for (int t = 0; t < 4; ++t) {
    const std::string dir = p("bt_work") + "/trial_" + std::to_string(t);
    const std::string campaign = slurp(dir + "/campaign.json");
    EXPECT_EQ(campaign.find("magnitude_sigma"), std::string::npos);
    EXPECT_EQ(campaign.find("library1"), std::string::npos);
    const json d = json::parse(slurp(dir + "/diagnosis.json"));
    EXPECT_EQ(d["verdict"]["text"], b["records"][t]["verdict"]);
    EXPECT_EQ(b["records"][t]["scores"]["residual_not_white"].get<bool>(), d["residual_whiteness"]["state"] == "not white");
    for (const auto& e : keys[t].value("effects", json::array()))
      EXPECT_EQ(campaign.find(e["name"].get<std::string>()), std::string::npos);
  }
  // the thesis plan cannot separate clearance from base compliance: the blind test says so
  bool found = false;
  for (const auto& q : b["not_separable_with_this_plan"])
    found = found || (q["a"] == "base_compliance" && q["b"] == "clearance");
  EXPECT_TRUE(found);
}

TEST_F(DiagnoseCli, ThesisExtremesGiveAVerdict) {
  const std::string csv = std::string(STIFFSCOPE_SHARED_DIR) + "/data/thesis/measured_extremes.csv";
  int on_grid = 0;  // rows at measured nodes, counted from the file itself
  {
    std::ifstream in(csv);
    for (std::string line; std::getline(in, line);)
      if (line.find(",yes,") != std::string::npos) ++on_grid;
  }
  ASSERT_GT(on_grid, 5);
  const CliRun r = run("diagnose --thesis-extremes " + csv + " --json " + p("thesis.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json d = json::parse(slurp(p("thesis.json")));
  EXPECT_EQ(d["measurements"].get<int>(), on_grid);
  EXPECT_FALSE(d["verdict"]["text"].get<std::string>().empty());
  EXPECT_GT(d["identifiability"]["not_separable_with_this_plan"].size(), 0u);
}

TEST_F(DiagnoseCli, CorrectedDeviceFilePredictsTheTwinsTruth) {
  // m.json was simulated with j1 rz at half stiffness on all legs; `predict` with the written device file's joint set
  // "identified" must match those measurements to the noise level, where the nominal model is off by far more.
  ASSERT_EQ(run("diagnose --measured " + p("m.json") + " --device-out " + p("corrected.yaml")).code, 0);
  const CliRun a = run("predict --device " + p("corrected.yaml") + " --joints identified --json " + p("pa.json"));
  ASSERT_EQ(a.code, 0) << a.err;
  const CliRun n = run("predict --json " + p("pn.json"));
  ASSERT_EQ(n.code, 0) << n.err;
  const json pa = json::parse(slurp(p("pa.json"))), pn = json::parse(slurp(p("pn.json")));
  const json m = json::parse(slurp(p("m.json")));
  // compare with the measured campaign (noise 0.01 mm): rms of (measured - corrected prediction) ~ sigma, while the
  // nominal model is off by far more
  double s2a = 0, s2n = 0;
  int k = 0;
  for (const auto& x : m["measurements"]) {
    if (x["load_level_n"].get<double>() != 6.867) continue;
    const std::string dir = x["direction"];
    const int axis = dir[2] - '1';
    for (size_t i = 0; i < pa["nodes"].size(); ++i) {
      if (pa["nodes"][i]["position_mm"] != x["node_mm"]) continue;
      const double meas = x["displacement_mm"][axis].get<double>();
      s2a += std::pow(meas - pa["nodes"][i]["displacement_mm"][dir][axis].get<double>(), 2);
      s2n += std::pow(meas - pn["nodes"][i]["displacement_mm"][dir][axis].get<double>(), 2);
      ++k;
    }
  }
  ASSERT_EQ(k, 81);
  EXPECT_LT(std::sqrt(s2a / k), 0.02);
  EXPECT_GT(std::sqrt(s2n / k), 0.2);
}

TEST_F(DiagnoseCli, ReducedThesisModelIsRefusedWhereJointEffectsArePerLeg) {
  const std::string csv = std::string(STIFFSCOPE_SHARED_DIR) + "/data/thesis/measured_extremes.csv";
  for (const std::string cmd : {"diagnose --thesis-extremes " + csv, "simulate --plan " + std::string(STIFFSCOPE_SOURCE_DIR) +
                                                                         "/config/plans/thesis.yaml --json " + p("never.json")}) {
    const CliRun r = run(cmd + " --model vjm-thesis");
    EXPECT_EQ(r.code, 2) << cmd;
    EXPECT_NE(r.err.find("--model"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("vjm or sma"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(p("never.json")));
}
