// The diagnosis report in a real browser (headless Chromium, Debian's chromium): the demo's report and the thesis
// extremes' report, at 900 and 1600 px wide. A copy of each page gets a measuring script (the report itself holds no
// script) that records, in the DOM Chromium dumps, where the verdict lies, every SVG text's box against its SVG's
// box, each figure's drawn content, and the page's width. The verdict must be in the first screen (900 px high),
// no label may leave its SVG, every figure must draw something, and nothing may need a horizontal scroll.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/thesis_extremes.hpp"
#include "stiffscope/report/diagnosis_report.hpp"
#include "common/browser_probe.hpp"

namespace fs = std::filesystem;
using namespace stiffscope::analysis;
using nlohmann::json;

using stiffscope_test::check_in_browser;

namespace {

const DeviceModel& dev() {
  static const DeviceModel m = load_device(default_device_path());
  return m;
}

// The demo's report: the thesis plan on the twin with config/effects/realistic.yaml, seed 2026, its truth kept apart.
std::string demo_html() {
  const std::string effects = std::string(STIFFSCOPE_SOURCE_DIR) + "/config/effects/realistic.yaml";
  const Effects truth = load_effects(effects);
  const Plan plan = load_plan(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/thesis.yaml", dev());
  const Campaign c = simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), truth, plan, 2026);
  const CampaignModel model(DiagnosisContext{ModelKind::Vjm, &dev(), dev().joint_set("thesis"), &c});
  DiagnoseOptions o;
  o.design = true;
  const Diagnosis d = diagnose(model, o);
  stiffscope::report::KeptTruth kept;
  kept.source = "truth/effects.yaml";
  std::ifstream in(effects);
  std::stringstream ss;
  ss << in.rdbuf();
  kept.text = ss.str();
  Effects exact = truth;
  exact.noise_sigma_m = exact.noise_sigma_rad = 0;
  for (const auto& x : simulate(ModelKind::Vjm, dev(), dev().joint_set("thesis"), exact, plan, 2026).measurements) kept.clean.push_back(x.displacement_m);
  return stiffscope::report::render_html(stiffscope::report::diagnosis_report(model, d, "stiffscope demo: the HIPHAD twin, thesis plan", &kept));
}

std::string thesis_html() {
  const Campaign c = load_thesis_extremes(std::string(STIFFSCOPE_SHARED_DIR) + "/data/thesis/measured_extremes.csv", 0.05e-3, dev());
  const CampaignModel model(DiagnosisContext{ModelKind::Vjm, &dev(), dev().joint_set("thesis"), &c});
  DiagnoseOptions o;
  o.design = true;
  return stiffscope::report::render_html(stiffscope::report::diagnosis_report(model, diagnose(model, o), "stiffscope diagnose: the thesis's measured extremes"));
}

}  // namespace

TEST(ReportInBrowser, DemoReportReadsTopDownAt900And1600Px) { check_in_browser(demo_html(), "demo"); }

TEST(ReportInBrowser, ThesisExtremesReportReadsTopDownAt900And1600Px) { check_in_browser(thesis_html(), "thesis"); }
