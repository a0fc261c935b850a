// The acceptance test's page (report/verify_report.hpp): the verdict and its cause first, every figure with its u and
// limit, and the errors against length as an inline SVG plot with the limits, each figure also as CSV.
#include <gtest/gtest.h>

#include "stiffscope/report/verify_report.hpp"

namespace verify_report_test {

using namespace stiffscope::report;

VerifyReportData failing() {
  VerifyReportData d;
  d.rig = "rig.yaml", d.target = "four_circle.yaml";
  d.causes = {"The rig's stereo scale is off: the moves read 1080 +- 76 ppm.", "So the length error reaches 213 um."};
  d.figures = {{"moves' scale error", "ppm", 1080.4, 76.2, 305, true}, {"circle distance error, max", "um", 1.45, 0.449, 1.79, false}};
  d.moves = {{50.1, 52.3, 25.5}, {173.2, 213.1, 26.0}};
  d.circles = {{20, 0.5, 0.4}, {36.06, -1.2, 0.45}};
  d.length_limit_um = 101.8, d.circle_limit_um = 1.79;
  return d;
}

TEST(VerifyReport, TheCauseComesFirstThenTheFiguresThenTheErrorsAgainstLength) {
  const std::string html = render_html(verify_report(failing()));
  const size_t cause = html.find("FAIL: The rig&#39;s stereo scale is off"), cause2 = html.find("FAIL: The rig's stereo scale is off");
  const size_t at = cause != std::string::npos ? cause : cause2;
  ASSERT_NE(at, std::string::npos) << html.substr(0, 2000);
  const size_t table = html.find("moves&#39;") != std::string::npos ? html.find("moves&#39;") : html.find("moves' scale error");
  const size_t plot = html.find("Length measurement error of each move");
  EXPECT_LT(at, table);
  EXPECT_LT(table, plot);
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("1080"), std::string::npos);  // 3 significant digits at most: 1080.4 -> 1080
  EXPECT_EQ(html.find("1080.4"), std::string::npos);
  EXPECT_NE(html.find("So the length error reaches 213 um."), std::string::npos);
  // Each figure as CSV: the table and both plots.
  const auto csvs = figure_csvs(verify_report(failing()));
  EXPECT_EQ(csvs.size(), 3u);
}

TEST(VerifyReport, APassSaysSoAndListsNoCause) {
  VerifyReportData d = failing();
  d.pass = true, d.causes.clear();
  const Report r = verify_report(d);
  EXPECT_EQ(r.title, "stiffscope verify: PASS");
  EXPECT_EQ(render_html(r).find("Also seen"), std::string::npos);
}

}  // namespace verify_report_test
