// CLI tests of `stiffscope predict` (run the built binary).
#include <gtest/gtest.h>

#include "cli_util.hpp"
#include <sys/wait.h>

#include <Eigen/Dense>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const fs::path kDir = stiffscope_test::scratch_dir("stiffscope_predict_cli");

using stiffscope_test::slurp;
using CliResult = stiffscope_test::CliRun;

CliResult run(const std::string& args) { return stiffscope_test::run_stiffscope(args, kDir); }

std::string p(const std::string& name) { return (kDir / name).string(); }

Eigen::Matrix<double, 6, 6> stiffness(const json& node) {
  Eigen::Matrix<double, 6, 6> k;
  for (int i = 0; i < 36; ++i) k(i / 6, i % 6) = node["stiffness_6x6"][i].get<double>();
  return k;
}

}  // namespace

TEST(PredictCli, JsonHasThe27NodesAndDisplacementsFollowFromTheStiffness) {
  const CliResult r = run("predict --model vjm --joints thesis --force-n 6.867 --json " + p("vjm.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(slurp(p("vjm.json")));
  EXPECT_EQ(j["model"], "vjm");
  ASSERT_EQ(j["nodes"].size(), 27u);
  std::set<std::vector<double>> positions;
  for (const json& n : j["nodes"]) {
    positions.insert(n["position_mm"].get<std::vector<double>>());
    for (double c : n["position_mm"]) EXPECT_TRUE(c == 160 || c == 220 || c == 280) << c;
    ASSERT_EQ(n["stiffness_6x6"].size(), 36u);
    // The written displacements are K^-1 w for the written stiffness (SI inside, mm in the file).
    const Eigen::Matrix<double, 6, 6> k = stiffness(n);
    const struct { const char* key; int axis; double sign; } dirs[] = {{"+u1", 0, 1}, {"+u2", 1, 1}, {"-u3", 2, -1}};
    for (const auto& d : dirs) {
      Eigen::Matrix<double, 6, 1> w = Eigen::Matrix<double, 6, 1>::Zero();
      w[d.axis] = d.sign * 6.867;
      const Eigen::Matrix<double, 6, 1> x = k.ldlt().solve(w) * 1e3;
      for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(n["displacement_mm"][d.key][a].get<double>(), x[a], 1e-9 + 1e-7 * std::abs(x[a])) << d.key;
      // The load axis moves with the load, by millimetres.
      const double along = d.sign * n["displacement_mm"][d.key][d.axis].get<double>();
      EXPECT_GT(along, 0.3);
      EXPECT_LT(along, 10.0);
    }
  }
  EXPECT_EQ(positions.size(), 27u);
}

TEST(PredictCli, SmaAgreesWithVjmAndLinksOnlyIsTenthsOfAMillimetre) {
  ASSERT_EQ(run("predict --model sma --json " + p("sma.json")).code, 0);
  ASSERT_EQ(run("predict --model vjm --json " + p("vjm2.json")).code, 0);
  ASSERT_EQ(run("predict --model sma --joints rigid --json " + p("rigid.json")).code, 0);
  const json s = json::parse(slurp(p("sma.json"))), v = json::parse(slurp(p("vjm2.json")));
  const json rg = json::parse(slurp(p("rigid.json")));
  for (int i = 0; i < 27; ++i) {
    const double a = s["nodes"][i]["displacement_mm"]["+u1"][0], b = v["nodes"][i]["displacement_mm"]["+u1"][0];
    EXPECT_NEAR(a, b, 1e-6 * std::abs(b));
    const double c = rg["nodes"][i]["displacement_mm"]["-u3"][2];
    EXPECT_LT(c, -0.005);
    EXPECT_GT(c, -1.0);
  }
}

TEST(PredictCli, OneNodeAndCsv) {
  CliResult r = run("predict --node 230,170,250 --json " + p("one.json") + " --csv " + p("one.csv"));
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(slurp(p("one.json")));
  ASSERT_EQ(j["nodes"].size(), 1u);
  EXPECT_NEAR(j["nodes"][0]["position_mm"][1].get<double>(), 170.0, 1e-9);
  const std::string csv = slurp(p("one.csv"));
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 2);
  EXPECT_EQ(csv.rfind("u1_mm,u2_mm,u3_mm,d+u1_x_mm", 0), 0u);
  r = run("predict --csv " + p("all.csv"));
  ASSERT_EQ(r.code, 0);
  const std::string all = slurp(p("all.csv"));
  EXPECT_EQ(std::count(all.begin(), all.end(), '\n'), 28);
}

TEST(PredictCli, BadInputIsOneSentenceAndWritesNothing) {
  fs::remove(p("bad.json"));
  CliResult r = run("predict --node 400,220,220 --json " + p("bad.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("400"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("leg 1"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(p("bad.json")));
  r = run("predict --model fem");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("fem"), std::string::npos) << r.err;
  r = run("predict --joints worn");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("worn"), std::string::npos) << r.err;
  r = run("predict --node 220,220");
  EXPECT_EQ(r.code, 2);
  r = run("predict --device " + p("missing.yaml"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("missing.yaml"), std::string::npos) << r.err;
  r = run("predict --json /nonexistent_dir_q/x.json");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("/nonexistent_dir_q"), std::string::npos) << r.err;
}
