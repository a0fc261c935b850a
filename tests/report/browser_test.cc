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
#include <map>
#include <regex>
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

// A second script in the page copies what a person reads in the gap table and under "What to measure next" into the
// DOM Chromium dumps (the probe's own file, beside the page).
const char* kReadProbe = R"(<script>
(function () {
  const out = {gap_caption: '', gap: [], next: [], accounts: [], accounts_top: -1, first_figure_top: -1};
  const acc = document.querySelector('div.accounts');
  if (acc) {
    out.accounts_top = acc.getBoundingClientRect().top + window.scrollY;
    for (const li of acc.querySelectorAll('li')) out.accounts.push(li.textContent);
  }
  for (const e of document.querySelectorAll('table, svg')) {
    const t = e.getBoundingClientRect().top + window.scrollY;
    if (out.first_figure_top < 0 || t < out.first_figure_top) out.first_figure_top = t;
  }
  for (const t of document.querySelectorAll('table')) {
    const c = t.querySelector('caption');
    if (!c || !c.textContent.startsWith('How far the gap shrinks')) continue;
    out.gap_caption = c.textContent;
    for (const tr of t.querySelectorAll('tr')) out.gap.push(Array.from(tr.children).map(x => x.textContent));
  }
  for (const b of document.querySelectorAll('b'))
    if (b.textContent === 'What to measure next')
      for (const li of b.parentElement.querySelectorAll('li')) out.next.push(li.textContent);
  const pre = document.createElement('pre');
  pre.id = 'stiffscope-read';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
})();
</script>)";

// The significant digits of a number as written ("0.000847" -> 3, "3440" -> 3, "12.5" -> 3, "100" -> 1).
int significant_digits(std::string t) {
  if (!t.empty() && (t[0] == '-' || t[0] == '+')) t.erase(0, 1);
  const bool has_point = t.find('.') != std::string::npos;
  std::string d;
  for (char ch : t)
    if (std::isdigit(static_cast<unsigned char>(ch))) d += ch;
  d.erase(0, std::min(d.find_first_not_of('0'), d.size()));
  if (!has_point) d.erase(d.find_last_not_of('0') + 1);
  return static_cast<int>(d.size());
}

// What the read probe found in the page as Chromium laid it out at `width_px` (check_in_browser ran it).
json read_probe(const std::string& name, int width_px) {
  std::ifstream in(fs::temp_directory_path() / ("stiffscope_browser_" + name + "_" + std::to_string(width_px)) / "dom.html");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string dom = ss.str();
  const std::string tag = "<pre id=\"stiffscope-read\">";
  const size_t a = dom.find(tag);
  if (a == std::string::npos) {
    ADD_FAILURE() << name << ": no read-probe output";
    return json::object();
  }
  std::string text = dom.substr(a + tag.size(), dom.find("</pre>", a) - a - tag.size());
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"&quot;", "\""}, {"&lt;", "<"}, {"&gt;", ">"}, {"&amp;", "&"}})
    for (size_t p = text.find(from); p != std::string::npos; p = text.find(from, p + to.size())) text.replace(p, from.size(), to);
  return json::parse(text);
}

// The accounts come first (issue 20): right under the verdict, before any table or figure, one list item each that
// names its effects and gives its probability, at both widths.
void check_accounts_first(const json& r, const std::string& name, int width_px) {
  ASSERT_FALSE(r["accounts"].empty()) << name << " at " << width_px << " px: no accounts list";
  EXPECT_GE(r["accounts_top"].get<double>(), 0) << name;
  EXPECT_LT(r["accounts_top"].get<double>(), r["first_figure_top"].get<double>()) << name << " at " << width_px << " px";
  EXPECT_LT(r["accounts_top"].get<double>(), 900) << name << " at " << width_px << " px: the accounts are not in the first screen";
  for (const auto& a : r["accounts"]) {
    const std::string t = a;
    const size_t colon = t.find(": "), pct = t.find(" % (");
    EXPECT_TRUE(colon != std::string::npos && pct != std::string::npos && pct < colon + 12) << name << ": \"" << t << "\"";
  }
}

// The page in the browser with both probes; what the read probe found at 1600 px, the accounts checked at both widths.
json read_in_browser(const std::string& html, const std::string& name) {
  std::string page = html;
  const size_t end = page.rfind("</body>");
  page.insert(end == std::string::npos ? page.size() : end, kReadProbe);
  check_in_browser(page, name);
  for (int w : {900, 1600}) check_accounts_first(read_probe(name, w), name, w);
  return read_probe(name, 1600);
}

// The report speaks to a person (issue 22): the gap table in µm, no figure in it with more than 3 significant digits,
// and "What to measure next" one list of distinct measurements.
void check_reads(const json& r, const std::string& name) {
  ASSERT_TRUE(r.contains("gap")) << name;
  EXPECT_NE(r["gap_caption"].get<std::string>().find("µm"), std::string::npos) << name << ": " << r["gap_caption"];
  ASSERT_GE(r["gap"].size(), 5u) << name;
  int numbers = 0;
  const std::regex number(R"([-+]?[0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)");
  for (const auto& row : r["gap"]) {
    if (row[0] == "axis") {  // the header names the unit of each RMSE column
      EXPECT_NE(row[1].get<std::string>().find("µm"), std::string::npos) << name;
      continue;
    }
    for (size_t k = 1; k < row.size(); ++k) {
      const std::string cell = row[k];
      EXPECT_EQ(cell.find_first_of("eE"), std::string::npos) << name << ": exponent notation in " << cell;
      for (std::sregex_iterator it(cell.begin(), cell.end(), number), e; it != e; ++it, ++numbers)
        EXPECT_LE(significant_digits(it->str()), 3) << name << ": " << row.dump() << " writes " << it->str();
    }
  }
  EXPECT_GE(numbers, 10) << name << ": the gap table holds too few numbers to judge";
  // No sentence is written twice: every line's clauses (split at ": ", " - " and "; ", the pairs it tells apart cut
  // off) of 30 or more characters appear under one line only.
  std::map<std::string, int> clause_line;
  int k = 0;
  for (const auto& l : r["next"]) {
    std::string line = l;
    line = line.substr(0, line.find(" (to tell "));
    for (size_t a = 0; a <= line.size();) {
      size_t b = line.size(), w = 0;
      for (const char* sep : {": ", " - ", "; "}) {
        const size_t p = line.find(sep, a);
        if (p < b) b = p, w = std::string(sep).size();
      }
      const std::string clause = line.substr(a, b - a);
      if (clause.size() >= 30) {
        const auto [it, fresh] = clause_line.insert({clause, k});
        EXPECT_TRUE(fresh || it->second == k) << name << ": \"" << clause << "\" is written under two lines of What to measure next";
      }
      if (b == line.size()) break;
      a = b + w;
    }
    ++k;
  }
  std::printf("%s: gap table %s; what to measure next: %s\n", name.c_str(), r["gap"].dump().c_str(), r["next"].dump(1).c_str());
}

}  // namespace

TEST(ReportInBrowser, DemoReportReadsTopDownAt900And1600Px) { check_reads(read_in_browser(demo_html(), "demo"), "demo"); }

TEST(ReportInBrowser, ThesisExtremesReportReadsTopDownAt900And1600Px) { check_reads(read_in_browser(thesis_html(), "thesis"), "thesis"); }

TEST(ReportText, NumbersAreShownWithAtMostThreeSignificantDigitsAndNoExponent) {
  using stiffscope::report::shown_number;
  EXPECT_EQ(shown_number(0.000847123), "0.000847");
  EXPECT_EQ(shown_number(3441.7), "3440");
  EXPECT_EQ(shown_number(12.549), "12.5");
  EXPECT_EQ(shown_number(999.7), "1000");
  EXPECT_EQ(shown_number(-0.0123456), "-0.0123");
  EXPECT_EQ(shown_number(0), "0");
  EXPECT_EQ(shown_number(NAN), "-");
  EXPECT_EQ(shown_number(0.9999995, 7), "0.9999995");
}
