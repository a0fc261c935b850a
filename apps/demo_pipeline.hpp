// apps/demo_pipeline.hpp - the main job end to end on the built-in HIPHAD twin (issue 13), as a lab would run it:
//   1. calibrate the stereo rig from rendered dot-target views (calibration::calibrate_image_set);
//   2. an encoder calibration sweep on the twin (twin::simulate_sweep, calibrate_encoders);
//   3. the device axes from that sweep (its least-squares fit), written into the measured rig file;
//   4. a capture session with the simulated cameras and the twin's effects, through the capture driver the lab uses
//      (acquisition::run_capture_session, no prompts);
//   5. the session reprocessed from its recorded images with the measured rig (processing::process_session);
//   6. VJM and SMA predictions at every measurement;
//   7. the diagnosis of the processed campaign alone (the truth stays in DIR/truth/, never read back);
//   8. the report (diagnosis + the measurement chain: calibration residuals, the displacement noise floor per axis,
//      measured against true per measurement) and a summary of at most ten lines.
// Every number the summary prints is computed here from the run.
#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace stiffscope::app {

struct DemoOptions {
  std::filesystem::path out = "out";
  std::filesystem::path device;        // device file
  std::filesystem::path plan;          // measurement plan (quick: config/plans/demo_quick.yaml)
  std::filesystem::path effects;       // the twin's hidden effects
  std::filesystem::path true_rig;      // the twin's true rig (config/rig_sim.yaml): renders, never read by the diagnosis
  std::filesystem::path calibration_target;  // dot target of the calibration views
  std::uint64_t seed = 2026;
  bool quick = false;
  int threads = 2;
  int calibration_views = 12;
  int averaging = 4;  // frames averaged per captured state (the capture's default: 4 frames halve the image noise)
  std::string check() const;  // empty when usable, else one sentence naming the option
};

// The files the demo writes into its folder (relative to it; checked before the work: none may be an input).
std::vector<std::string> demo_outputs();

struct DemoResult {
  // 1. calibration
  double calibration_rms_px = 0, calibration_cv_px = 0;
  int calibration_views_used = 0, calibration_views = 0;
  // 2-3. encoders and device axes
  double encoder_held_out_thesis_mm = 0, encoder_held_out_lsq_mm = 0;
  double device_axes_rotation_sd_mrad = 0;
  // 4-5. capture and processing
  int captures = 0, measurements = 0, left_out = 0;
  Eigen::Vector3d noise_floor_um = Eigen::Vector3d::Zero();     // median sigma of the measured displacements per axis
  Eigen::Vector3d error_rms_um = Eigen::Vector3d::Zero();       // measured - true displacement, RMS per axis
  double normalised_sd = 0;                                      // of (measured - true) whitened by its covariance
  // 7. diagnosis
  std::vector<std::string> verdict;  // the diagnosis summary lines
  // 8. compensation on the twin's contact scenario: W_r's RMS tracking error per axis, um: none, the thesis's device
  // file, the identified device file with the clearance's dead band
  std::array<Eigen::Vector3d, 3> compensation_rms_um{};
  std::filesystem::path report;
  double seconds = 0;
  std::vector<std::pair<std::string, double>> stage_seconds;
  std::vector<std::string> summary;  // at most ten lines, as printed
};

// Progress of a stage: its name, items done and total.
using DemoProgress = std::function<void(const std::string& stage, std::size_t done, std::size_t total)>;

// Runs the whole chain into options.out (created when missing, its parent must exist), after reading and checking every
// input. Throws std::runtime_error (or the loaders' errors) with one sentence.
DemoResult run_demo(const DemoOptions& options, const DemoProgress& progress = {});

}  // namespace stiffscope::app
