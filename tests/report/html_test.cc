// The HTML report: self-contained, every figure also as CSV, and drawn by a real browser (headless Chromium).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "stiffscope/report/html.hpp"

namespace fs = std::filesystem;
using namespace stiffscope::report;

namespace {

Report sample_report() {
  Report r;
  r.title = "test report";
  r.summary = {"line one", "noise floor 0.010 mm"};
  Heatmap m;
  m.title = "measured +u1, plane 1";
  m.x_label = "u1 (mm)";
  m.y_label = "u3 (mm)";
  m.x_ticks = m.y_ticks = {"160", "220", "280"};
  m.values = {{0.84, 1.1, 1.2}, {1.0, 1.3, 1.5}, {1.72, 1.6, 2.0}};
  m.unit = "mm";
  Heatmap e = m;
  e.title = "error <model - measured>";
  e.diverging = true;
  e.values = {{-0.5, 0.1, 0.2}, {NAN, 0.0, 0.3}, {0.5, -0.2, 0.1}};
  LinePlot l;
  l.title = "residual against load";
  l.x_label = "load (N)";
  l.y_label = "residual (mm)";
  l.series.push_back({"-u3 at centre", {0.981, 1.962, 4.905, 6.867}, {0.01, 0.02, 0.05, 0.07}, {0.01, 0.01, 0.01, 0.01}, false});
  Table t;
  t.title = "RMSE, mm";
  t.header = {"direction", "plane 1", "plane 2"};
  t.rows = {{"+u1", "0.4878", "0.7537"}, {"-u3, \"quoted\"", "1.7315", "1.4336"}};
  r.sections.push_back({"maps", {m, e}});
  r.sections.push_back({"load", {l, t, Paragraph{"text & <escaped>"}}});
  return r;
}

int count_colour(const cv::Mat& img, int r, int g, int b, int tol) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);  // BGR
      if (std::abs(p[2] - r) <= tol && std::abs(p[1] - g) <= tol && std::abs(p[0] - b) <= tol) ++n;
    }
  return n;
}

}  // namespace

TEST(Report, IsSelfContainedAndEscaped) {
  const std::string html = render_html(sample_report());
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(html.find("src="), std::string::npos);
  EXPECT_EQ(html.find("href="), std::string::npos);
  EXPECT_NE(html.find("error &lt;model - measured&gt;"), std::string::npos);
  EXPECT_NE(html.find("text &amp; &lt;escaped&gt;"), std::string::npos);
  // one <svg> per figure, 9 cells per heatmap
  size_t svgs = 0, cells = 0;
  for (size_t p = html.find("<svg"); p != std::string::npos; p = html.find("<svg", p + 1)) ++svgs;
  for (size_t p = html.find("class=\"cell\""); p != std::string::npos; p = html.find("class=\"cell\"", p + 1)) ++cells;
  EXPECT_EQ(svgs, 3u);
  EXPECT_EQ(cells, 18u);
}

TEST(Report, EveryFigureAndTableIsAlsoCsv) {
  const fs::path dir = fs::temp_directory_path() / "stiffscope_report_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto files = report_files(sample_report(), dir / "report.html");
  ASSERT_EQ(files.size(), 5u);  // four figures and the page
  EXPECT_EQ(files.back().first, dir / "report.html");
  const auto csvs = figure_csvs(sample_report());
  ASSERT_EQ(csvs.size(), 4u);
  for (size_t k = 0; k < csvs.size(); ++k) {
    EXPECT_EQ(files[k].first, dir / "report_figures" / csvs[k].first);
    EXPECT_EQ(files[k].second, csvs[k].second);
  }
  EXPECT_EQ(csvs[0].first, "fig_01_measured_u1_plane_1.csv");
  EXPECT_NE(csvs[0].second.find("160,0.84,1.1,1.2"), std::string::npos) << csvs[0].second;
  EXPECT_NE(csvs[2].second.find("-u3 at centre,4.905,0.05,0.01"), std::string::npos) << csvs[2].second;
  EXPECT_NE(csvs[3].second.find("\"-u3, \"\"quoted\"\"\",1.7315"), std::string::npos) << csvs[3].second;
}

// Headless Chromium (Debian's chromium, installed by scripts/install-deps.sh) renders the file; the screenshot must
// contain the ends of both colour scales and the line colour, i.e. the plots were really drawn.
TEST(Report, HeadlessChromiumDrawsThePlots) {
  const fs::path dir = fs::temp_directory_path() / "stiffscope_report_browser";
  fs::remove_all(dir);
  fs::create_directories(dir / "profile");
  std::ofstream(dir / "report.html") << render_html(sample_report());
  const fs::path png = dir / "shot.png";
  const std::string cmd = "timeout 120 chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
                          "--disable-background-networking --disable-component-update --disable-sync "
                          "--hide-scrollbars --user-data-dir=" + (dir / "profile").string() +
                          " --window-size=1400,1400 --screenshot=" + png.string() + " file://" +
                          (dir / "report.html").string() + " >" + (dir / "chromium.log").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << "chromium failed; see " << (dir / "chromium.log");
  const cv::Mat img = cv::imread(png.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty()) << "no screenshot";
  // Sequential scale: the 2.0 mm cell is the top colour (#fde725), 0.84 the bottom one (#440154).
  EXPECT_GT(count_colour(img, 0xfd, 0xe7, 0x25, 6), 1000);
  EXPECT_GT(count_colour(img, 0x44, 0x01, 0x54, 6), 1000);
  // Diverging scale: -0.5 is #2166ac, +0.5 is #b2182b; the missing cell is grey.
  EXPECT_GT(count_colour(img, 0x21, 0x66, 0xac, 6), 1000);
  EXPECT_GT(count_colour(img, 0xb2, 0x18, 0x2b, 6), 1000);
  EXPECT_GT(count_colour(img, 0xbb, 0xbb, 0xbb, 3), 1000);
  // The line plot's series colour.
  EXPECT_GT(count_colour(img, 0x1f, 0x77, 0xb4, 10), 150);
}
