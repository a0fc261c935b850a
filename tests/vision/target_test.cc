#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "stiffscope/vision/target.hpp"

using namespace stiffscope::vision;
namespace fs = std::filesystem;

namespace {
fs::path write_tmp(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("stiffscope_target_" + name + ".yaml");
  std::ofstream(p) << text;
  return p;
}
std::string load_error(const fs::path& p) {
  try {
    load_target(p);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Target, ConfigFileIsTheHiphadPlate) {
  const Target t = load_target(fs::path(STIFFSCOPE_SOURCE_DIR) / "config/four_circle.yaml");
  const Target b = hiphad_four_circle_target();
  ASSERT_EQ(t.circles.size(), 4u);
  const double diam_mm[] = {3.03, 3.08, 3.5, 4.0};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(t.circles[i].id, i);
    EXPECT_NEAR(t.circles[i].diameter_m, diam_mm[i] * 1e-3, 1e-12);
    EXPECT_NEAR((t.circles[i].center_m - b.circles[i].center_m).norm(), 0, 1e-12);
    EXPECT_NEAR(t.circles[i].diameter_m, b.circles[i].diameter_m, 1e-12);
  }
}

TEST(Target, LayoutBreaksEverySymmetryOfTheRectangleBySize) {
  // Every relabelling that maps the rectangle of centres onto itself must move some circle onto a circle
  // whose diameter differs by >= 10 %: only then can diameter rank + geometry identify all four.
  const Target t = hiphad_four_circle_target();
  const Eigen::Vector2d mid = 0.25 * (t.circles[0].center_m + t.circles[1].center_m + t.circles[2].center_m + t.circles[3].center_m);
  const Eigen::Matrix2d syms[] = {(Eigen::Matrix2d() << -1, 0, 0, -1).finished(), (Eigen::Matrix2d() << -1, 0, 0, 1).finished(),
                                  (Eigen::Matrix2d() << 1, 0, 0, -1).finished()};
  for (const auto& S : syms) {
    double worst = 0;
    for (const auto& c : t.circles) {
      const Eigen::Vector2d img = mid + S * (c.center_m - mid);
      for (const auto& o : t.circles)
        if ((o.center_m - img).norm() < 1e-9) worst = std::max(worst, std::abs(o.diameter_m / c.diameter_m - 1));
    }
    EXPECT_GE(worst, 0.10);
  }
  // and the 90-degree relabelling is impossible: the sides differ by 50 %
  EXPECT_NEAR((t.circles[1].center_m - t.circles[0].center_m).norm() / (t.circles[2].center_m - t.circles[0].center_m).norm(), 1.5, 1e-12);
}

TEST(Target, BadFilesNameFileAndField) {
  EXPECT_NE(load_error("/nonexistent/t.yaml").find("/nonexistent/t.yaml"), std::string::npos);
  auto p = write_tmp("neg", "circles:\n  - {id: 0, x_mm: 0, y_mm: 0, diameter_mm: 3}\n  - {id: 1, x_mm: 10, y_mm: 0, diameter_mm: -3}\n"
                            "  - {id: 2, x_mm: 0, y_mm: 10, diameter_mm: 3}\n");
  auto e = load_error(p);
  EXPECT_NE(e.find(p.string()), std::string::npos) << e;
  EXPECT_NE(e.find("circles[1].diameter_mm"), std::string::npos) << e;
  p = write_tmp("missing", "circles:\n  - {id: 0, x_mm: 0, diameter_mm: 3}\n");
  EXPECT_NE(load_error(p).find("circles[0].y_mm is missing"), std::string::npos) << load_error(p);
  p = write_tmp("overlap", "circles:\n  - {id: 0, x_mm: 0, y_mm: 0, diameter_mm: 3}\n  - {id: 1, x_mm: 1, y_mm: 0, diameter_mm: 3}\n"
                           "  - {id: 2, x_mm: 0, y_mm: 10, diameter_mm: 3}\n");
  EXPECT_NE(load_error(p).find("overlaps"), std::string::npos) << load_error(p);
  p = write_tmp("ids", "circles:\n  - {id: 0, x_mm: 0, y_mm: 0, diameter_mm: 3}\n  - {id: 0, x_mm: 10, y_mm: 0, diameter_mm: 3}\n"
                       "  - {id: 2, x_mm: 0, y_mm: 10, diameter_mm: 3}\n");
  EXPECT_NE(load_error(p).find("id must be 1"), std::string::npos) << load_error(p);
  p = write_tmp("notyaml", "circles: [ {id: 0,\n");
  EXPECT_NE(load_error(p).find("not valid YAML"), std::string::npos) << load_error(p);
  p = write_tmp("nolist", "name: x\n");
  EXPECT_NE(load_error(p).find("circles is missing"), std::string::npos) << load_error(p);
}
