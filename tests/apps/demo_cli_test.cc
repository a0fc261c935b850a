// `stiffscope demo --quick`: the whole chain on the twin (calibrate, encoders, capture, process, predict, diagnose,
// report), run once for the suite. Checked: the summary (at most ten lines, every number in it from the run's files),
// the verdict against the twin's truth (the effects file kept apart), the measured displacements against the twin's
// motion computed here by analysis' own twin (not by the demo's code path), and the report in headless Chromium.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli_util.hpp"
#include "common/browser_probe.hpp"
#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/compensation/contact_scenario.hpp"

namespace fs = std::filesystem;
namespace an = stiffscope::analysis;
using stiffscope_test::slurp;

namespace {

struct DemoRun {
  fs::path dir;
  std::string out, err;
  int rc = -1;
};

const DemoRun& demo() {
  static const DemoRun r = [] {
    DemoRun d;
    d.dir = stiffscope_test::scratch_dir("stiffscope_demo_cli");
    fs::remove_all(d.dir);
    const std::string cmd = std::string(STIFFSCOPE_BIN_DIR) + "/stiffscope demo --quick --out " + d.dir.string() + " >" +
                            d.dir.string() + "_out.txt 2>" + d.dir.string() + "_err.txt";
    d.rc = std::system(cmd.c_str());
    d.out = slurp(d.dir.string() + "_out.txt");
    d.err = slurp(d.dir.string() + "_err.txt");
    return d;
  }();
  return r;
}

std::string line_with(const std::string& text, const std::string& key) {
  const size_t a = text.find(key);
  if (a == std::string::npos) return "";
  const size_t b = text.rfind('\n', a);
  return text.substr(b == std::string::npos ? 0 : b + 1, text.find('\n', a) - (b == std::string::npos ? 0 : b + 1));
}

// "... RMS u1/u2/u3 2.05 / 0.85 / 2.36 um ..." -> the three numbers after `key`
Eigen::Vector3d three_after(const std::string& line, const std::string& key) {
  const size_t a = line.find(key);
  EXPECT_NE(a, std::string::npos) << line;
  Eigen::Vector3d v;
  char slash;
  std::istringstream in(line.substr(a + key.size()));
  in >> v[0] >> slash >> v[1] >> slash >> v[2];
  return v;
}

void QuickDemoRunsTheChainAndSummarisesItInTenLines() {
  const DemoRun& d = demo();
  ASSERT_EQ(d.rc, 0) << d.out << d.err;
  EXPECT_LE(std::count(d.out.begin(), d.out.end(), '\n'), 10) << d.out;  // the summary; progress went to stderr
  EXPECT_NE(d.err.find("demo captures:"), std::string::npos) << d.err;
  for (const char* f : {"calibration.json", "rig.yaml", "encoders.json", "encoders/run.csv", "campaign.json", "prediction.json",
                        "diagnosis.json", "identified_device.yaml", "measurement.csv", "report.html", "summary.txt", "session/session.json",
                        "truth/effects.yaml", "truth/displacements.csv"})
    EXPECT_TRUE(fs::exists(d.dir / f)) << f;
  EXPECT_EQ(slurp(d.dir / "summary.txt"), d.out);
  // The calibration numbers of the summary are the calibration record's.
  const auto cal = nlohmann::json::parse(slurp(d.dir / "calibration.json"));
  const std::string l1 = line_with(d.out, "stiffscope demo: calibration");
  const double rms = std::stod(l1.substr(l1.find("RMS ") + 4));
  EXPECT_NEAR(rms, cal["rms_px"].get<double>(), 1e-4) << l1;
  EXPECT_LT(rms, 0.02);  // rendered views: a few thousandths of a pixel
  // The campaign the diagnosis read was produced by `process` from the session, with the calibrated rig, not the truth.
  const auto camp = nlohmann::json::parse(slurp(d.dir / "campaign.json"));
  EXPECT_EQ(camp["provenance"]["produced_by"], "process") << camp["provenance"].dump();
}

void QuickDemoNamesTheHiddenEffectsWithTheirValuesWithin3Sigma() {
  const DemoRun& d = demo();
  ASSERT_EQ(d.rc, 0) << d.err;
  const std::string verdict = line_with(d.out, "verdict:");
  for (const char* n : {"j1_rz_all", "j6_tilt_all", "clearance"}) EXPECT_NE(verdict.find(n), std::string::npos) << verdict;
  const std::string truth = slurp(d.dir / "truth" / "effects.yaml");
  ASSERT_NE(truth.find("{joint: j1, dof: rz, scale: 5}"), std::string::npos) << truth;
  ASSERT_NE(truth.find("{joint: j6, dof: rx, scale: 6}"), std::string::npos) << truth;
  ASSERT_NE(truth.find("clearance_mm: [0.03, 0.03, 0.03]"), std::string::npos) << truth;
  const auto j = nlohmann::json::parse(slurp(d.dir / "diagnosis.json"));
  struct Want {
    const char* name;
    double thesis, scale;
  };
  // eq 5.1's 11.0974 (j1 rz) and 99.25 N m/rad (j6 tilt), scaled by the kept truth's 5 and 6.
  for (const Want w : {Want{"j1_rz_all", 11.0974, 5}, Want{"j6_tilt_all", 99.25, 6}}) {
    const nlohmann::json* e = nullptr;
    for (const auto& x : j["verdict"]["effects"])
      if (x["name"] == w.name) e = &x;
    ASSERT_NE(e, nullptr) << w.name;
    const auto& t = (*e)["device_terms"][0];
    EXPECT_EQ(t["unit"], "N m/rad");
    const double value = t["value"].get<double>(), sigma = t["sigma"].get<double>();
    EXPECT_GT(sigma, 0);
    EXPECT_NEAR(value, w.scale * w.thesis, 3 * sigma) << w.name;
    // the summary line carries the same numbers
    const std::string line = line_with(d.out, std::string(w.name) + ": ");
    const size_t pm = line.find(" ± ");
    ASSERT_NE(pm, std::string::npos) << line;
    EXPECT_NEAR(std::stod(line.substr(line.rfind(' ', pm - 1) + 1)), value, 0.001 * value + 0.01) << line;
  }
}

void QuickDemoMeasuresTheTwinsMotionFromItsImages() {
  const DemoRun& d = demo();
  ASSERT_EQ(d.rc, 0) << d.err;
  // The twin's true motion of each measurement, computed here by analysis' twin from the campaign's node and load (the
  // effects file kept apart): the cameras see the measured motion at W_r.
  const an::DeviceModel m = an::load_device(an::default_device_path());
  const an::Effects e = an::load_effects(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/effects/realistic.yaml");
  const an::Campaign c = an::load_campaign((d.dir / "campaign.json").string(), m);
  ASSERT_GE(c.measurements.size(), 20u);
  Eigen::Vector3d e2 = Eigen::Vector3d::Zero();
  double z2 = 0;
  for (const an::Measurement& x : c.measurements) {
    const an::WristMotion t = an::twin_wrist_motion(an::ModelKind::Vjm, an::apply_modulus(m, e.modulus_scale), m.joint_set("thesis"), e,
                                                    x.node_m, x.load_n, 0);
    const Eigen::Vector3d err = x.displacement_m - t.measured.head<3>();
    e2 += err.cwiseAbs2();
    z2 += err.dot(x.translation_covariance().ldlt().solve(err));
  }
  const Eigen::Vector3d rms_um = (e2 / c.measurements.size()).cwiseSqrt() * 1e6;
  const double normalised_sd = std::sqrt(z2 / (3.0 * c.measurements.size()));
  std::printf("[ demo ] measured - true RMS u1/u2/u3 %.3f / %.3f / %.3f um, normalised sd %.3f\n", rms_um[0], rms_um[1], rms_um[2],
              normalised_sd);
  for (int i = 0; i < 3; ++i) EXPECT_LE(rms_um[i], 2.0) << "u" << i + 1;  // issue 13: <= 2 um RMS per axis
  EXPECT_GE(normalised_sd, 0.7);
  EXPECT_LE(normalised_sd, 1.3);
  // ... and the summary states the same RMS.
  const Eigen::Vector3d said = three_after(line_with(d.out, "measured - true"), "RMS u1/u2/u3 ");
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(said[i], rms_um[i], 0.011) << "u" << i + 1;
}

void QuickDemoReportInHeadlessChromium() {
  const DemoRun& d = demo();
  ASSERT_EQ(d.rc, 0) << d.err;
  const nlohmann::json r = stiffscope_test::check_in_browser(slurp(d.dir / "report.html"), "demo_cli");
  ASSERT_TRUE(r.contains("sections")) << r.dump();
  bool chain = false;
  for (const auto& s : r["sections"]) {
    EXPECT_GT(s["text"].get<int>(), 0) << s["heading"];  // every section has content
    if (s["id"] == "measurement") {
      chain = true;
      EXPECT_GE(s["svgs"].get<int>(), 2) << "the calibration residuals and the measured-against-true figure";
      EXPECT_GE(s["table_rows"].get<int>(), 20) << "the calibration table, the noise floor and the per-measurement table";
    }
  }
  EXPECT_TRUE(chain) << "no measurement-chain section: " << r["sections"].dump();
  bool compensation = false;
  for (const auto& s : r["sections"])
    if (s["id"] == "compensation") {
      compensation = true;
      EXPECT_GE(s["svgs"].get<int>(), 1) << "the error along a path before and after";
      EXPECT_GE(s["table_rows"].get<int>(), 3) << "none, the thesis's device file, the identified one";
    }
  EXPECT_TRUE(compensation) << "no Compensation section: " << r["sections"].dump();
  const std::string html = slurp(d.dir / "report.html");
  for (const char* s : {"Calibration of the stereo rig", "Displacement noise floor", "Measured against true displacement"})
    EXPECT_NE(html.find(s), std::string::npos) << s;
}

// The report's Compensation rows (um, u1 u2 u3 RMS) of one compensation.
Eigen::Vector3d compensation_rms(const std::string& html, const std::string& name) {
  const std::size_t at = html.find("<td>" + name + "</td>");
  Eigen::Vector3d v = Eigen::Vector3d::Constant(std::nan(""));
  if (at == std::string::npos) return v;
  std::size_t p = at + name.size() + 9;
  for (int a = 0; a < 3; ++a) {
    p = html.find("<td>", p) + 4;
    v[a] = std::stod(html.substr(p));
  }
  return v;
}

// Issue 23 on the demo: the device file its diagnosis identified from the images, with the fitted clearance's dead band,
// against the twin's truth on the held-out contact scenario; and that file's stiffness alone, recomputed here from the
// file the demo wrote, leaves about the twin's 30 um clearance while the thesis's file is worse than no compensation.
void QuickDemoCompensatesTheHeldOutContactScenario() {
  const DemoRun& d = demo();
  ASSERT_EQ(d.rc, 0) << d.err;
  const std::string html = slurp(d.dir / "report.html");
  const Eigen::Vector3d none = compensation_rms(html, "none"),
                        thesis = compensation_rms(html, "thesis device file (joints thesis)"),
                        ident = compensation_rms(html, "identified device file (identified_device.yaml) + clearance dead band");
  std::printf("[ demo ] compensation RMS u1/u2/u3: none %.1f / %.1f / %.1f, thesis file %.1f / %.1f / %.1f, identified %.3f / %.3f / %.3f um\n",
              none[0], none[1], none[2], thesis[0], thesis[1], thesis[2], ident[0], ident[1], ident[2]);
  for (int a = 0; a < 3; ++a) {
    EXPECT_LE(ident[a], 0.05 * none[a]) << "u" << a + 1;
    EXPECT_LE(ident[a], 5.0) << "u" << a + 1;
    EXPECT_GT(thesis[a], none[a]) << "u" << a + 1 << ": the thesis's too soft joints over-compensate";
  }
  namespace comp = stiffscope::compensation;
  const an::DeviceModel m = an::load_device(an::default_device_path());
  const comp::TwinTruth twin(an::ModelKind::Vjm, m, m.joint_set("thesis"), an::load_effects((d.dir / "truth" / "effects.yaml").string()));
  const comp::Compensator stiffness_only = comp::Compensator::from_file((d.dir / "identified_device.yaml").string());
  const comp::ContactResult r = comp::run_contact_scenario(stiffness_only, twin);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(r.uncompensated.rms_um[a], none[a], 0.01 * none[a]) << "u" << a + 1;
    EXPECT_GT(r.compensated.rms_um[a], 20.0) << "u" << a + 1;  // the gap remains without its dead band
    EXPECT_LT(r.compensated.rms_um[a], 40.0) << "u" << a + 1;
  }
}

}  // namespace

// One test, so that ctest (a process per test) runs the demo once.
TEST(DemoCli, QuickDemoEndToEnd) {
  ASSERT_TRUE(WIFEXITED(demo().rc) && WEXITSTATUS(demo().rc) == 0) << demo().out << demo().err;
  {
    SCOPED_TRACE("summary and files");
    QuickDemoRunsTheChainAndSummarisesItInTenLines();
  }
  {
    SCOPED_TRACE("verdict against the kept truth");
    QuickDemoNamesTheHiddenEffectsWithTheirValuesWithin3Sigma();
  }
  {
    SCOPED_TRACE("metrology against analysis' twin");
    QuickDemoMeasuresTheTwinsMotionFromItsImages();
  }
  {
    SCOPED_TRACE("report in headless Chromium");
    QuickDemoReportInHeadlessChromium();
  }
  {
    SCOPED_TRACE("compensation on the held-out contact scenario");
    QuickDemoCompensatesTheHeldOutContactScenario();
  }
}
