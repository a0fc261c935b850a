// `stiffscope demo`: the twin with hidden effects, diagnosed from the measurements alone, and the report.
#include <gtest/gtest.h>

#include "cli_util.hpp"
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace fs = std::filesystem;

using stiffscope_test::slurp;

TEST(DemoCli, QuickDemoFindsTheHiddenEffectsAndWritesTheReport) {
  const fs::path dir = stiffscope_test::scratch_dir("stiffscope_demo_cli");
  fs::remove_all(dir);
  const std::string cmd = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope demo --quick --out " + dir.string() + " >" +
                          (dir.string() + "_out.txt") + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string out = slurp(dir.string() + "_out.txt");
  ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << out;
  // config/effects/realistic.yaml hides stiffer braked actuators (j1 rz x5), stiffer elbow tilts (j6 x6) and a
  // 30 um clearance, which the thesis plan (one load sign) cannot tell from a base compliance.
  const size_t v = out.find("verdict:");
  ASSERT_NE(v, std::string::npos) << out;
  const std::string verdict = out.substr(v, out.find('\n', v) - v);
  EXPECT_NE(verdict.find("j1_rz_all"), std::string::npos) << verdict;
  EXPECT_NE(verdict.find("j6_tilt_all"), std::string::npos) << verdict;
  EXPECT_TRUE(verdict.find("clearance") != std::string::npos || verdict.find("base_compliance") != std::string::npos)
      << verdict;
  EXPECT_EQ(verdict.find("j5_tilt"), std::string::npos) << verdict;
  EXPECT_NE(out.find("not separable with this plan: compliance_scale / camera_scale"), std::string::npos) << out;
  EXPECT_LE(std::count(out.begin(), out.end(), '\n'), 10);  // the issue asks for a ten-line summary
  const std::string html = slurp(dir / "report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos);
  // the thesis plan's load series at the centre node gives the load-dimension terms their table
  EXPECT_NE(html.find("Fitted load-dimension terms"), std::string::npos);
  EXPECT_NE(html.find("slope_m_per_n"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir / "report_figures"));
  EXPECT_GE(std::distance(fs::directory_iterator(dir / "report_figures"), fs::directory_iterator{}), 30);
  // The diagnosis file records what it found; the truth lies apart in truth/.
  const auto d = nlohmann::json::parse(slurp(dir / "diagnosis.json"));
  EXPECT_TRUE(d.is_object());
  EXPECT_TRUE(fs::exists(dir / "truth" / "effects.yaml"));
}

TEST(DiagnoseReportCli, RealThesisExtremesGiveAVerdictAndAReport) {
  const fs::path dir = stiffscope_test::scratch_dir("stiffscope_thesis_report");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string cmd = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope diagnose --thesis-extremes " +
                          STIFFSCOPE_SHARED_DIR + "/data/thesis/measured_extremes.csv --report " +
                          (dir / "report.html").string() + " >" + (dir / "out.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string out = slurp(dir / "out.txt");
  ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << out;
  EXPECT_NE(out.find("verdict:"), std::string::npos) << out;
  EXPECT_NE(out.find("not separable"), std::string::npos) << out;  // 11 along-load numbers cannot tell everything
  const std::string html = slurp(dir / "report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos);
  // The report carries the same verdict as the command's output (its first 60 characters).
  const size_t v = out.find("verdict: ");
  ASSERT_NE(v, std::string::npos);
  EXPECT_NE(html.find(out.substr(v + 9, 60)), std::string::npos) << out.substr(v + 9, 60);
  EXPECT_GE(std::distance(fs::directory_iterator(dir / "report_figures"), fs::directory_iterator{}), 5);
}
