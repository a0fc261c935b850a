// calibration/encoder_report.hpp - one encoder calibration of a run file, as `stiffscope encoders` does it: the rows
// split into fitted and held out, the thesis's method (when the run has its rows), the least-squares fit with the
// device axes, both methods' wrist-position error on the held-out rows; and the JSON of it (calibration/README.md).
#pragma once
#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "stiffscope/calibration/encoder_fit.hpp"

namespace stiffscope::calibration {

struct EncoderReportOptions {
  double holdout_fraction = 0.25;  // of the sweep rows, when the run has no check rows
  std::uint64_t seed = 1;          // of the held-out draw
  double count_step = 1;           // the counts' resolution (EncoderFitOptions)
  bool keep_rig_axes = false;      // fit S_i - E with the rig's device axes instead of fitting the axes
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

struct EncoderReport {
  std::string run_source;
  EncoderReportOptions options;
  RowSplit split;
  std::optional<ThesisMethodResult> thesis;  // empty when the run has no mid / limit rows
  std::string thesis_skipped;                // why it is empty
  EncoderFitResult least_squares;
  Eigen::Vector3d wrist_from_plate_m = Eigen::Vector3d::Zero();
  std::vector<std::string> notes;  // what the result assumes (e.g. no plate mount in the rig)
  // The wrist-position error of each calibration on the held-out rows, against the wrist the cameras see through the
  // least-squares fit's device axes (the thesis's method has no axes of its own).
  HeldOutError held_out_thesis, held_out_least_squares;
};

// `rig`: its plate mount gives wrist_from_plate (zero without it) and, with keep_rig_axes, its device axes. Throws
// std::runtime_error with one sentence naming the run file (too few positions, ...) or the rig.
EncoderReport calibrate_encoders(const EncoderRun& run, const analysis::DeviceModel& device,
                                 const std::optional<vision::StereoRig>& rig, const EncoderReportOptions& options);

// JSON (format stiffscope-encoders-1); its "calibration" member is the least-squares calibration, which
// load_encoder_calibration reads.
nlohmann::json to_json(const EncoderReport& r);
nlohmann::json to_json(const DeviceAxesResult& d, bool linear_fit);
nlohmann::json to_json(const ThesisMethodResult& t);

// Plain-text summaries for the terminal (a few lines each, units in the column names).
std::string summary_text(const EncoderReport& r);
std::string summary_text(const DeviceAxesResult& d, bool linear_fit);

// The rig with its device block replaced by the fitted axes.
vision::StereoRig with_device_axes(vision::StereoRig rig, const DeviceAxesResult& axes);

}  // namespace stiffscope::calibration
