// The report's section "Compensation" (issue 23): what it shows is the numbers it was given, per axis and per device
// file, and a plot of the error along the path, thinned to a readable number of points.
#include <gtest/gtest.h>

#include "stiffscope/report/compensation_section.hpp"

namespace {

using namespace stiffscope::report;

CompensationSummary compensation_sample() {
  CompensationSummary s;
  s.samples = 4659;
  s.paths = 40;
  s.max_force_n = 15.04;
  s.thesis_load_n = 6.867;
  s.lines = {{"none", {1090.2, 1571.6, 926.5}, {4324.5, 4870.2, 3755.7}},
             {"thesis device file", {1500.1, 2347.2, 1249.6}, {5607.2, 5602.3, 5323.4}},
             {"identified device file", {1.74, 1.56, 0.70}, {2.92, 4.34, 4.18}}};
  for (int i = 0; i < 480; ++i) {
    s.path_before_um.push_back(1000 + i);
    s.path_after_um.push_back(0.001 * i);
  }
  s.after_name = "identified device file";
  s.note = "a note";
  return s;
}

TEST(CompensationSection, ShowsEachLinesNumbersPerAxisAndThePathBeforeAndAfter) {
  const CompensationSummary in = compensation_sample();
  const ReportSection sec = compensation_section(in);
  EXPECT_EQ(sec.heading, "Compensation");
  EXPECT_EQ(sec.id, "compensation");
  const Table* table = nullptr;
  const LinePlot* plot = nullptr;
  for (const Item& it : sec.items) {
    if (std::holds_alternative<Table>(it)) table = &std::get<Table>(it);
    if (std::holds_alternative<LinePlot>(it)) plot = &std::get<LinePlot>(it);
  }
  ASSERT_NE(table, nullptr);
  ASSERT_EQ(table->rows.size(), in.lines.size());
  for (std::size_t r = 0; r < in.lines.size(); ++r) {
    ASSERT_EQ(table->rows[r].size(), 7u);
    EXPECT_EQ(table->rows[r][0], in.lines[r].name);
    for (int a = 0; a < 3; ++a) {
      EXPECT_EQ(table->rows[r][1 + a], shown_number(in.lines[r].rms_um[a]));
      EXPECT_EQ(table->rows[r][4 + a], shown_number(in.lines[r].max_um[a]));
    }
  }
  EXPECT_EQ(table->rows[2][1], "1.74");
  EXPECT_EQ(table->rows[0][2], "1570");
  ASSERT_NE(plot, nullptr);
  ASSERT_EQ(plot->series.size(), 2u);
  EXPECT_EQ(plot->series[0].name, "none");
  EXPECT_EQ(plot->series[1].name, "identified device file");
  const auto& before = plot->series[0];
  EXPECT_LE(before.x.size(), 61u);
  EXPECT_GE(before.x.size(), 40u);
  for (std::size_t k = 0; k < before.x.size(); ++k) {  // x is the sample's time (ms), y its value there
    const auto i = static_cast<std::size_t>(before.x[k]);
    EXPECT_EQ(before.y[k], in.path_before_um[i]);
    EXPECT_EQ(plot->series[1].y[k], in.path_after_um[i]);
  }
  Report rep;
  rep.title = "t";
  rep.sections.push_back(sec);
  const std::string html = render_html(rep);
  for (const std::string& s : {std::string("id=\"compensation\""), std::string(">Compensation<"),
                               std::string("Tracking error of W_r"), std::string("4659 samples"),
                               "forces up to " + shown_number(in.max_force_n) + " N"})
    EXPECT_NE(html.find(s), std::string::npos) << s;
}

TEST(CompensationSection, NoPathNoPlot) {
  CompensationSummary in = compensation_sample();
  in.path_after_um.clear();
  for (const Item& it : compensation_section(in).items) EXPECT_FALSE(std::holds_alternative<LinePlot>(it));
}

}  // namespace
