// calibration/encoder_run.hpp - the encoder calibration run file (format stiffscope-encoder-run-1, CSV, documented in
// calibration/README.md): per row the three encoder counts and the camera-measured position of a point fixed to the
// mobile platform (the plate origin), in the rig frame, with its covariance. How the positions were measured
// (rendered or real images, another tracker) is not part of the format.
#pragma once
#include <array>
#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace stiffscope::calibration {

// What a row is for.
//   sweep : any position; used by the fits (and, picked at random, held out)
//   check : a position kept for evaluation only, never fitted
//   mid   : the thesis's mid position, theta_i1 = 0 on every axis found with a set-square (3.5)
//   limit : the thesis's workspace limit of one axis (u<axis>+ or u<axis>-), the other axes at mid
struct RunRole {
  enum class Kind { Sweep, Check, Mid, Limit };
  Kind kind = Kind::Sweep;
  int axis = 0;   // Limit: 0, 1, 2
  int sign = 0;   // Limit: +1 or -1
  std::string name() const;  // "sweep", "check", "mid", "u1+", ...
  static std::optional<RunRole> parse(const std::string& text);
  bool operator==(const RunRole& o) const { return kind == o.kind && axis == o.axis && sign == o.sign; }
};

struct RunRow {
  int line = 0;          // line number in the file (1-based; 0 for rows made in memory)
  RunRole role;
  Eigen::Vector3d counts = Eigen::Vector3d::Zero();  // encoder counts c1 c2 c3 (as read, or a mean of readings)
  Eigen::Vector3d p_rig_m = Eigen::Vector3d::Zero();  // the plate origin in the rig frame
  Eigen::Matrix3d cov_m2 = Eigen::Matrix3d::Zero();   // its covariance
  std::optional<double> time_s;                       // optional: seconds since the run started
};

struct EncoderRun {
  std::string source;        // the file it came from (messages only)
  std::string note;          // the `# note:` header line, if any
  std::vector<RunRow> rows;
};

// Reads a run file. Throws std::runtime_error with one sentence naming the file, the line and the column at fault:
// a missing format line or column, an unknown column (a unit slip such as x_m), a value that is not a number or not
// finite, a covariance that is not positive definite, an unknown role, no rows.
EncoderRun load_encoder_run(const std::filesystem::path& path);
EncoderRun parse_encoder_run(const std::string& text, const std::string& source);
// The file's text; parse_encoder_run(encoder_run_to_csv(r)) gives r back (17 significant digits).
std::string encoder_run_to_csv(const EncoderRun& run);

}  // namespace stiffscope::calibration
