// Calibration target specs (string and YAML), point ids, printed layout.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/refusal.hpp"
#include "stiffscope/calibration/targets.hpp"

using namespace stiffscope::calibration;
namespace fs = std::filesystem;

namespace {
std::string refusal(const std::string& spec) {
  return stiffscope::test::refusal_of<std::invalid_argument>([&] { parse_target_spec(spec); });
}

fs::path write_temp(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("stiffscope_target_" + std::to_string(::getpid()) + "_" + name);
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST(TargetSpec, ParsesTheSpecStrings) {
  const TargetSpec c = parse_target_spec("chessboard:9x6:25mm");
  EXPECT_EQ(c.kind, TargetSpec::Kind::Chessboard);
  EXPECT_EQ(c.cols, 9);
  EXPECT_EQ(c.rows, 6);
  EXPECT_DOUBLE_EQ(c.pitch_m, 0.025);
  EXPECT_EQ(c.to_string(), "chessboard:9x6:25mm");
  const TargetSpec d = parse_target_spec("dots:10x8:3.5mm:donut");
  EXPECT_EQ(d.kind, TargetSpec::Kind::Dots);
  EXPECT_TRUE(d.donut);
  EXPECT_DOUBLE_EQ(d.pitch_m, 0.0035);
  EXPECT_EQ(d.to_string(), "dots:10x8:3.5mm:donut");
  EXPECT_FALSE(parse_target_spec("dots:7x5:12mm").donut);
}

TEST(TargetSpec, RefusesBadSpecsWithOneSentenceNamingThem) {
  EXPECT_NE(refusal("chessboard:9x6:25cm").find("must be in mm"), std::string::npos);
  EXPECT_NE(refusal("chessboard:9x6").find("not of the form"), std::string::npos);
  EXPECT_NE(refusal("chessboard:8x6:25mm").find("turned by 180 degrees"), std::string::npos);
  EXPECT_NE(refusal("dots:1x8:3.5mm").find("2 to 500"), std::string::npos);
  EXPECT_NE(refusal("dots:10x8:3500mm").find("unit must be mm"), std::string::npos);
  EXPECT_NE(refusal("chessboard:9x6:25mm:donut").find("dot grids"), std::string::npos);
  EXPECT_NE(refusal("hexagons:3x3:1mm").find("neither a spec"), std::string::npos);
  EXPECT_NE(refusal("").find("empty"), std::string::npos);
  for (const std::string s : {"chessboard:9x6:25cm", "dots:10x8:3500mm", "hexagons:3x3:1mm"}) {
    const std::string m = refusal(s);
    EXPECT_EQ(m.back(), '.') << m;
    EXPECT_EQ(std::count(m.begin(), m.end(), '.'), std::count(s.begin(), s.end(), '.') + 1) << "one sentence: " << m;
  }
}

TEST(TargetSpec, ReadsYamlFilesAndRefusesUnitSlips) {
  const fs::path good = write_temp("good.yaml",
                                   "kind: dots\ndots: [10, 8]\npitch_mm: 3.5\ndonut: true\ndot_diameter_mm: 1.5\n"
                                   "markers: {corner: [2, 2], x_end: [7, 2], y_end: [2, 5]}\n");
  const TargetSpec s = parse_target_spec(good.string());
  EXPECT_EQ(s.cols, 10);
  EXPECT_TRUE(s.donut);
  EXPECT_DOUBLE_EQ(s.dot_diameter_m, 0.0015);
  ASSERT_TRUE(s.markers.has_value());
  EXPECT_EQ(s.markers->x_end, Eigen::Vector2i(7, 2));
  const fs::path slip = write_temp("slip.yaml", "kind: chessboard\ninner_corners: [9, 6]\nsquare_m: 0.025\n");
  const std::string m = refusal(slip.string());
  EXPECT_NE(m.find(slip.string()), std::string::npos) << m;
  EXPECT_NE(m.find("square_m"), std::string::npos) << m;
  const fs::path l = write_temp("l.yaml", "kind: dots\ndots: [10, 8]\npitch_mm: 3.5\ndonut: true\n"
                                          "markers: {corner: [2, 2], x_end: [2, 5], y_end: [7, 2]}\n");
  EXPECT_NE(refusal(l.string()).find("longer than the y arm"), std::string::npos);
  fs::remove(good), fs::remove(slip), fs::remove(l);
}

TEST(TargetSpec, PointIdsRoundTripNegativeIndices) {
  for (int i : {-7, -1, 0, 3, 600})
    for (int j : {-5, 0, 2, 900}) {
      EXPECT_EQ(point_index(point_id(i, j)), Eigen::Vector2i(i, j));
    }
  EXPECT_EQ(point_label(point_id(3, -2)), "(3,-2)");
}

TEST(TargetSpec, PrintedLayoutPutsTheCornerMarkerAtTheOriginAndXAlongTheLongerArm) {
  TargetSpec s = parse_target_spec("dots:10x8:3.5mm:donut");
  s.markers = MarkerLayout{{2, 5}, {7, 5}, {2, 2}};  // y arm pointing up the grid
  const PrintedLayout L = printed_layout(s);
  ASSERT_EQ(L.discs.size(), 80u);
  int markers = 0;
  for (size_t k = 0; k < L.discs.size(); ++k) {
    if (L.disc_ids[k] >= 0) {
      EXPECT_EQ(L.discs[k].hole_diameter_m, 0);
      const Eigen::Vector2i ij = point_index(L.disc_ids[k]);
      EXPECT_NEAR(L.discs[k].center_m.x(), ij.x() * 0.0035, 1e-12);
      EXPECT_NEAR(L.discs[k].center_m.y(), ij.y() * 0.0035, 1e-12);
      continue;
    }
    ++markers;
    EXPECT_GT(L.discs[k].hole_diameter_m, 0);
    const Eigen::Vector2d c = L.discs[k].center_m / 0.0035;
    EXPECT_TRUE(c.isApprox(Eigen::Vector2d(0, 0)) || c.isApprox(Eigen::Vector2d(5, 0)) || c.isApprox(Eigen::Vector2d(0, 3)))
        << c.transpose();
  }
  EXPECT_EQ(markers, 3);
  EXPECT_THROW(printed_layout(parse_target_spec("dots:10x8:3.5mm:donut")), std::invalid_argument);  // no marker layout
}
