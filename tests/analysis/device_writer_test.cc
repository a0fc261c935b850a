// The corrected device file against a second computation (the twin with the same effects), and the thesis extremes
// importer against the CSV it reads.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "fixtures.hpp"
#include "stiffscope/analysis/device_writer.hpp"
#include "stiffscope/analysis/thesis_extremes.hpp"

using namespace stiffscope::analysis;

namespace {
using stiffscope_test::dev;
using stiffscope_test::thesis;
}  // namespace

TEST(DeviceWriter, TheWrittenFileReproducesTheFittedSharedEffectsExactly) {
  // A "fit" of shared joint, link and global effects plus two a device file cannot hold.
  FitResult f;
  f.candidates = {find_candidate("j1_rz_all"), find_candidate("j6_tilt_all"), find_candidate("l4_GJ_all"), find_candidate("modulus"),
                  find_candidate("compliance_scale"), find_candidate("clearance"), find_candidate("j5_rx_leg2")};
  f.params = {1.0, -0.5, 0.25, 0.05, 0.1, 2, 3, 4, 0.3};
  const CorrectedDevice out = corrected_device_file(dev(), thesis(), candidate_library(), f, "test");
  EXPECT_EQ(out.left_out, (std::vector<std::string>{"clearance", "j5_rx_leg2"}));
  EXPECT_NE(out.yaml.find("Not representable in a device file and left out: clearance j5_rx_leg2"), std::string::npos);
  const auto path = std::filesystem::temp_directory_path() / "stiffscope_device_writer_test.yaml";
  std::ofstream(path) << out.yaml;
  const DeviceModel written = load_device(path.string());
  // the twin with the representable effects applied, against the written file's nominal model
  Effects e;
  int o = 0;
  for (size_t k = 0; k < 5; ++k) {
    candidate_library()[f.candidates[k]].apply(f.params.data() + o, e);
    o += candidate_library()[f.candidates[k]].nparams();
  }
  for (const Vec3& n : {Vec3(0.16, 0.22, 0.28), Vec3(0.25, 0.19, 0.24), Vec3(0.22, 0.22, 0.22)}) {
    const Mat6 twin = device_compliance6(ModelKind::Vjm, apply_modulus(dev(), e.modulus_scale), thesis(), e, n);
    const Mat6 file = device_compliance6(ModelKind::Vjm, written, written.joint_set("identified"), Effects{}, n);
    EXPECT_LT((twin - file).norm(), 1e-9 * twin.norm()) << n.transpose();
  }
  EXPECT_TRUE(device_file_can_hold(candidate_library()[find_candidate("l3_EIy_all")]));
  EXPECT_FALSE(device_file_can_hold(candidate_library()[find_candidate("l3_EIy_leg1")]));
  EXPECT_FALSE(device_file_can_hold(candidate_library()[find_candidate("j1_rz_slope_all")]));
}

TEST(ThesisExtremes, MeasuredNodesOnlyAlongTheLoadWithoutTimeOrder) {
  const std::string csv = std::string(STIFFSCOPE_SHARED_DIR) + "/data/thesis/measured_extremes.csv";
  const Campaign c = load_thesis_extremes(csv, 0.05e-3, dev());
  ASSERT_EQ(c.measurements.size(), 11u);  // the rows with on_grid = yes
  EXPECT_FALSE(c.has_time());
  for (size_t i = 0; i < c.measurements.size(); ++i) {
    const Measurement& x = c.measurements[i];
    const int axis = parse_direction(x.direction).first;
    for (int a = 0; a < 3; ++a) EXPECT_EQ(x.unknown_axis[a], a != axis);
    EXPECT_NEAR(x.load_n.norm(), dev().default_force_n, 1e-12);
    EXPECT_EQ(x.capture_index, static_cast<int>(i));  // the row order, nothing more
  }
  // the first on-grid row of the file: (160, 160, 280) along +u1, 1.72 mm; the second (160, 160, 160), 0.84 mm
  EXPECT_NEAR((c.measurements[0].node_m - Vec3(0.16, 0.16, 0.28)).norm(), 0, 1e-12);
  EXPECT_NEAR(c.measurements[0].displacement_m.x(), 1.72e-3, 1e-9);
  EXPECT_NEAR(c.measurements[1].displacement_m.x(), 0.84e-3, 1e-9);
  // errors name the file and the row
  const auto bad = std::filesystem::temp_directory_path() / "stiffscope_bad_extremes.csv";
  std::ofstream(bad) << "u1_mm,u2_mm,u3_mm,load_dir,displacement_mm,on_grid\n160,160,160,+u1,0.8x,yes\n";
  try {
    load_thesis_extremes(bad.string(), 0.05e-3, dev());
    ADD_FAILURE() << "a bad number was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("row 1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
  }
  EXPECT_THROW(load_thesis_extremes("/nonexistent.csv", 0.05e-3, dev()), std::runtime_error);
}
