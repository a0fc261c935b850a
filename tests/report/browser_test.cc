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

namespace fs = std::filesystem;
using namespace stiffscope::analysis;
using nlohmann::json;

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

const char* kProbe = R"(<script>
(function () {
  const out = {width: innerWidth, height: innerHeight, scroll_width: document.documentElement.scrollWidth, svgs: 0,
               clipped: [], empty: [], verdict_top: null, verdict_bottom: null};
  const v = document.querySelector('p.verdict');
  if (v) { const r = v.getBoundingClientRect(); out.verdict_top = r.top + scrollY; out.verdict_bottom = r.bottom + scrollY; }
  for (const svg of document.querySelectorAll('svg')) {
    out.svgs++;
    const s = svg.getBoundingClientRect();
    const title = (svg.querySelector('text.title') || {textContent: '(untitled)'}).textContent;
    if (s.width < 10 || s.height < 10 || svg.querySelectorAll('rect.cell, rect.bar, polyline, circle.point').length === 0)
      out.empty.push(title);
    for (const t of svg.querySelectorAll('text')) {
      const b = t.getBoundingClientRect();
      if (b.width === 0) continue;
      if (b.left < s.left - 1 || b.right > s.right + 1 || b.top < s.top - 1 || b.bottom > s.bottom + 1)
        out.clipped.push(title + ': "' + t.textContent + '" ' + Math.round(b.left - s.left) + '..' + Math.round(b.right - s.left) +
                         ' of ' + Math.round(s.width));
    }
  }
  const pre = document.createElement('pre');
  pre.id = 'stiffscope-probe';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
})();
</script>)";

// Renders `html` at width x 900 px and returns the probe's findings.
json render(const std::string& html, const std::string& name, int width) {
  const fs::path dir = fs::temp_directory_path() / ("stiffscope_browser_" + name + "_" + std::to_string(width));
  fs::remove_all(dir);
  fs::create_directories(dir / "profile");
  std::string probed = html;
  const size_t end = probed.rfind("</body>");
  probed.insert(end == std::string::npos ? probed.size() : end, kProbe);
  std::ofstream(dir / "page.html") << probed;
  const std::string cmd = "timeout 120 chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
                          "--disable-background-networking --disable-component-update --disable-sync --hide-scrollbars "
                          "--user-data-dir=" + (dir / "profile").string() + " --window-size=" + std::to_string(width) +
                          ",900 --dump-dom file://" + (dir / "page.html").string() + " >" + (dir / "dom.html").string() + " 2>" +
                          (dir / "chromium.log").string();
  const int rc = std::system(cmd.c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << "chromium failed; see " << (dir / "chromium.log");
  std::ifstream in(dir / "dom.html");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string dom = ss.str();
  const size_t a = dom.find("<pre id=\"stiffscope-probe\">");
  if (a == std::string::npos) {
    ADD_FAILURE() << "no probe output in " << (dir / "dom.html");
    return json::object();
  }
  const size_t b = dom.find("</pre>", a);
  std::string text = dom.substr(a + 27, b - a - 27);
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"&quot;", "\""}, {"&lt;", "<"}, {"&gt;", ">"}, {"&amp;", "&"}}) {
    for (size_t p = text.find(from); p != std::string::npos; p = text.find(from, p + to.size())) text.replace(p, from.size(), to);
  }
  return json::parse(text);
}

void check(const std::string& html, const std::string& name) {
  for (int width : {900, 1600}) {
    const json r = render(html, name, width);
    ASSERT_TRUE(r.contains("svgs")) << name << " " << width;
    EXPECT_EQ(r["width"].get<int>(), width);
    ASSERT_FALSE(r["verdict_top"].is_null()) << name;
    EXPECT_LT(r["verdict_bottom"].get<double>(), 900) << name << " at " << width << " px: the verdict is not in the first screen";
    EXPECT_GT(r["svgs"].get<int>(), 3) << name;
    EXPECT_TRUE(r["clipped"].empty()) << name << " at " << width << " px: " << r["clipped"].dump(1);
    EXPECT_TRUE(r["empty"].empty()) << name << " at " << width << " px: " << r["empty"].dump(1);
    EXPECT_LE(r["scroll_width"].get<int>(), width) << name << " at " << width << " px needs a horizontal scroll";
  }
}

}  // namespace

TEST(ReportInBrowser, DemoReportReadsTopDownAt900And1600Px) { check(demo_html(), "demo"); }

TEST(ReportInBrowser, ThesisExtremesReportReadsTopDownAt900And1600Px) { check(thesis_html(), "thesis"); }
