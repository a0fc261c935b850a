// The run file (stiffscope-encoder-run-1): round trip, and one sentence naming the file, line and column for each kind
// of bad input.
#include <gtest/gtest.h>

#include <string>

#include "common/refusal.hpp"
#include "stiffscope/calibration/encoder_fit.hpp"
#include "stiffscope/calibration/encoder_run.hpp"
#include "stiffscope/twin/encoder_sim.hpp"

using namespace stiffscope;
using namespace stiffscope::calibration;
using namespace stiffscope::twin;

namespace {

const std::string kHeader = "role,c1,c2,c3,x_mm,y_mm,z_mm,cov_xx_mm2,cov_xy_mm2,cov_xz_mm2,cov_yy_mm2,cov_yz_mm2,cov_zz_mm2\n";
const std::string kRow = "sweep,800,790,801,12.5,-3.25,540.1,4e-6,0,0,4e-6,0,1.6e-5\n";

std::string refusal(const std::string& text) {
  return test::refusal_of([&] { parse_encoder_run(text, "run.csv"); });
}

std::string replace(std::string s, const std::string& from, const std::string& to) { return test::replace_once(std::move(s), from, to); }

}  // namespace

TEST(EncoderRun, SimulatedRunRoundTripsThroughTheFile) {
  EncoderSweepSpec spec;
  spec.points_per_axis = 5;
  spec.random_points = 4;
  const SimulatedSweep s = simulate_sweep(analysis::load_device(analysis::default_device_path()),
                                          vision::load_default_sim_rig(), spec);
  const std::string text = encoder_run_to_csv(s.run);
  const EncoderRun back = parse_encoder_run(text, "run.csv");
  ASSERT_EQ(back.rows.size(), s.run.rows.size());
  EXPECT_EQ(back.note, s.run.note);
  for (size_t k = 0; k < back.rows.size(); ++k) {
    EXPECT_EQ(back.rows[k].role, s.run.rows[k].role);
    EXPECT_EQ(back.rows[k].counts, s.run.rows[k].counts);
    EXPECT_TRUE(back.rows[k].p_rig_m.isApprox(s.run.rows[k].p_rig_m, 1e-15));
    EXPECT_TRUE(back.rows[k].cov_m2.isApprox(s.run.rows[k].cov_m2, 1e-14));
  }
  // 1 mid + 6 limits + 3 x 5 sweep + 4 random rows; the roles are spelled as the format says.
  EXPECT_EQ(back.rows.size(), 1u + 6u + 15u + 4u);
  EXPECT_NE(text.find("\nmid,"), std::string::npos);
  EXPECT_NE(text.find("\nu2-,"), std::string::npos);
  EXPECT_TRUE(has_thesis_rows(back));
}

TEST(EncoderRun, ColumnsMayComeInAnyOrderWithTime) {
  const std::string text = "# format: stiffscope-encoder-run-1\n"
                           "time_s,c3,c2,c1,role,z_mm,y_mm,x_mm,cov_zz_mm2,cov_yz_mm2,cov_yy_mm2,cov_xz_mm2,cov_xy_mm2,cov_xx_mm2\n"
                           "1.5,3,2,1,u3+,30,20,10,9e-6,0,4e-6,0,0,1e-6\n";
  const EncoderRun r = parse_encoder_run(text, "run.csv");
  ASSERT_EQ(r.rows.size(), 1u);
  EXPECT_EQ(r.rows[0].counts, Eigen::Vector3d(1, 2, 3));
  EXPECT_TRUE(r.rows[0].p_rig_m.isApprox(Eigen::Vector3d(0.010, 0.020, 0.030)));
  EXPECT_NEAR(r.rows[0].cov_m2(2, 2), 9e-12, 1e-24);
  EXPECT_EQ(r.rows[0].role.name(), "u3+");
  EXPECT_EQ(*r.rows[0].time_s, 1.5);
}

TEST(EncoderRun, BadInputIsOneSentenceNamingFileLineAndColumn) {
  const std::string good = "# format: stiffscope-encoder-run-1\n" + kHeader + kRow + kRow;
  ASSERT_EQ(refusal(good), "");
  // A missing column.
  EXPECT_EQ(refusal(replace(replace(good, ",z_mm", ""), ",540.1", "")),
            "run file run.csv line 2: column 'z_mm' is missing from the header.");
  // Non-numeric counts.
  EXPECT_EQ(refusal(replace(good, "sweep,800,790", "sweep,800,abc")),
            "run file run.csv line 3: column c2: 'abc' is not a number.");
  EXPECT_EQ(refusal(replace(good, "sweep,800,790", "sweep,800,790x")),
            "run file run.csv line 3: column c2: '790x' is not a number.");
  EXPECT_EQ(refusal(replace(good, "sweep,800,790", "sweep,nan,790")),
            "run file run.csv line 3: column c1: 'nan' is not finite.");
  // A unit slip in the header.
  EXPECT_EQ(refusal(replace(good, "x_mm", "x_m")),
            "run file run.csv line 2: column 'x_m' is not a column of the format (positions are in mm: x_mm, y_mm, z_mm).");
  // Metres written under a mm column: the run is 20 m from the rig.
  EXPECT_NE(refusal(replace(good, "12.5,-3.25,540.1", "0.0125,-0.00325,54010")).find("line 3: the position is more than 20 m"),
            std::string::npos);
  EXPECT_EQ(refusal(replace(good, "4e-6,0,0,4e-6", "4e-6,1,0,4e-6")),
            "run file run.csv line 3: the covariance (cov_xx_mm2 .. cov_zz_mm2) is not positive definite.");
  EXPECT_EQ(refusal(replace(good, "sweep,800", "top,800")),
            "run file run.csv line 3: column role: 'top' is not sweep, check, mid or u1+ .. u3-.");
  EXPECT_EQ(refusal(replace(good, "1.6e-5\n", "1.6e-5,7\n")), "run file run.csv line 3: has 14 fields, the header has 13.");
  EXPECT_EQ(refusal(kHeader + kRow), "run file run.csv line 1: the file must start with the line '# format: "
                                     "stiffscope-encoder-run-1'.");
  EXPECT_EQ(refusal("# format: stiffscope-encoder-run-1\n" + kHeader), "run file run.csv: there are no rows after the header.");
}

// Too few positions: the least-squares fit and the device-axes fit each refuse with the axis and the count.
TEST(EncoderRun, TooFewPositionsAreRefusedByBothFits) {
  const analysis::DeviceModel device = analysis::load_device(analysis::default_device_path());
  EncoderSweepSpec spec;
  spec.points_per_axis = 3;
  spec.random_points = 0;
  spec.thesis_rows = false;
  SimulatedSweep s = simulate_sweep(device, vision::load_default_sim_rig(), spec);
  s.run.source = "few.csv";
  std::vector<size_t> rows(s.run.rows.size());
  for (size_t k = 0; k < rows.size(); ++k) rows[k] = k;
  const EncoderCalibration start = nominal_calibration(device, spec.believed_zero_counts);
  try {
    fit_encoders(s.run, rows, start, device);
    FAIL() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()),
              "run file few.csv: too few positions for the least-squares fit: axis 1 has 3 distinct counts spanning "
              "134.8 deg among the 9 rows used (at least 5 spanning 40 deg are needed).");
  }
  std::vector<size_t> four(rows.begin(), rows.begin() + 4);
  try {
    fit_device_axes(s.run, four, start);
    FAIL() << "accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("run file few.csv: too few positions for the device axes: axis 1 moves over"),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("among the 4 rows used"), std::string::npos) << e.what();
  }
}
