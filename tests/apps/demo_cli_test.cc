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
  // the thesis plan has one load sign: a clearance and a base compliance look alike, and the verdict says so
  EXPECT_NE(out.find("cannot be told apart with this plan:"), std::string::npos) << out;
  EXPECT_NE(out.find("clearance / base_compliance"), std::string::npos) << out;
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
  // The verdict states the j1 and j6 stiffnesses in N m/rad with their ratio to the thesis (eq 5.1: 11.0974 and
  // 99.25 N m/rad), in the summary and in the JSON, each within 3 sigma of the twin's truth: the kept effects file
  // scales the thesis values by 5 (j1 rz) and 6 (j6 rx and ry).
  const std::string truth = slurp(dir / "truth" / "effects.yaml");
  ASSERT_NE(truth.find("{joint: j1, dof: rz, scale: 5}"), std::string::npos) << truth;
  ASSERT_NE(truth.find("{joint: j6, dof: rx, scale: 6}"), std::string::npos) << truth;
  ASSERT_NE(truth.find("{joint: j6, dof: ry, scale: 6}"), std::string::npos) << truth;
  struct Want {
    const char* name;
    double thesis, scale;
  };
  for (const Want w : {Want{"j1_rz_all", 11.0974, 5}, Want{"j6_tilt_all", 99.25, 6}}) {
    const nlohmann::json* e = nullptr;
    for (const auto& x : d["verdict"]["effects"])
      if (x["name"] == w.name) e = &x;
    ASSERT_NE(e, nullptr) << w.name << " " << d["verdict"].dump(1);
    const auto& t = (*e)["device_terms"][0];
    EXPECT_EQ(t["unit"], "N m/rad");
    EXPECT_EQ(t["nominal_source"], "thesis");
    EXPECT_NEAR(t["nominal"].get<double>(), w.thesis, 1e-9);
    const double value = t["value"].get<double>(), sigma = t["sigma"].get<double>();
    EXPECT_GT(sigma, 0);
    EXPECT_NEAR(value, w.scale * w.thesis, 3 * sigma) << w.name;
    EXPECT_NEAR(t["ratio_to_nominal"].get<double>(), value / w.thesis, 1e-9);
    // the summary line carries the same numbers: "NAME: ... VALUE ± SIGMA N m/rad, RATIO × the thesis value THESIS"
    const size_t at = out.find(std::string("    ") + w.name + ": ");
    ASSERT_NE(at, std::string::npos) << out;
    const std::string line = out.substr(at, out.find('\n', at) - at);
    const size_t pm = line.find(" ± "), unit = line.find(" N m/rad, "), times = line.find(" × the thesis value ");
    ASSERT_TRUE(pm != std::string::npos && unit != std::string::npos && times != std::string::npos) << line;
    const double v_text = std::stod(line.substr(line.rfind(' ', pm - 1) + 1));
    const double s_text = std::stod(line.substr(pm + 4));
    const double r_text = std::stod(line.substr(unit + 10));
    const double k_text = std::stod(line.substr(times + 21));
    EXPECT_NEAR(v_text, value, 0.001 * value + 0.01) << line;
    EXPECT_NEAR(s_text, sigma, 0.05 * sigma) << line;
    EXPECT_NEAR(r_text, value / w.thesis, 0.01) << line;
    EXPECT_NEAR(k_text, w.thesis, 0.01 * w.thesis) << line;
    EXPECT_NEAR(v_text, w.scale * w.thesis, 3 * s_text) << line;
  }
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
  EXPECT_NE(out.find("cannot be told apart with this plan:"), std::string::npos) << out;  // 11 along-load numbers
  EXPECT_NE(out.find("next: "), std::string::npos) << out;  // and what to measure next
  const std::string html = slurp(dir / "report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos);
  // The report's verdict, before its first figure, names the same effects as the command's verdict line.
  const size_t v = out.find("verdict: ");
  ASSERT_NE(v, std::string::npos);
  const std::string line = out.substr(v, out.find('\n', v) - v);
  const size_t open = line.find("account: "), close = line.find(')', open);
  ASSERT_TRUE(open != std::string::npos && close != std::string::npos) << line;  // not explained: a partial account
  const std::string top = html.substr(0, html.find("<svg"));
  EXPECT_NE(top.find("Not explained by any candidate"), std::string::npos);
  std::stringstream names(line.substr(open + 9, close - open - 9));
  for (std::string n; std::getline(names, n, ',');) {
    while (!n.empty() && n[0] == ' ') n.erase(0, 1);
    EXPECT_NE(top.find(n), std::string::npos) << n;
  }
  EXPECT_GE(std::distance(fs::directory_iterator(dir / "report_figures"), fs::directory_iterator{}), 5);
}
