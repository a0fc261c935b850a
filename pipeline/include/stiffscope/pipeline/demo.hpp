// pipeline/demo.hpp - the main job end to end on the built-in HIPHAD twin, as a lab would run it, in named
// steps that run_demo calls in order (each step may also be run on its own, as tests/pipeline does):
//   1. calibrate_cameras: the stereo rig from rendered dot-target views (calibration::calibrate_image_set);
//   2. calibrate_encoders_and_axes: an encoder calibration sweep on the twin (calibration::simulate_sweep,
//      calibrate_encoders); its least-squares device axes go into the measured rig file DIR/rig.yaml;
//   3. capture_session: a session with the simulated cameras and the twin's effects, through the capture driver the
//      lab uses (acquisition::run_capture_session, no prompts);
//   4. process_capture: the session reprocessed from its recorded images with the measured rig
//      (processing::process_session);
//   5. measured_against_truth and predict_models: the twin's true motion of every measurement (kept in DIR/truth/,
//      never read by the diagnosis) and the VJM and SMA predictions; write_measurement_files writes them;
//   6. diagnose_campaign: the diagnosis of the processed campaign alone, read back from DIR/campaign.json;
//   7. compensate_contact: the identified device file and the thesis's on the twin's held-out contact scenario;
//   8. measurement_chain_section and write_demo_report: the report; demo_summary: at most ten lines.
// Every number the summary prints is computed from the run.
#pragma once
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/calibration/calibrate_images.hpp"
#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/processing/process.hpp"
#include "stiffscope/report/compensation_section.hpp"
#include "stiffscope/report/html.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope::pipeline {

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
  // Throws std::invalid_argument, one sentence naming the field, when a value is unusable.
  void check() const;
};

// The files the demo writes into its folder (relative to it; checked before the work: none may be an input).
std::vector<std::string> demo_outputs();

// Progress of a stage: its name, items done and total.
using DemoProgress = std::function<void(const std::string& stage, std::size_t done, std::size_t total)>;

// Every input, read and checked before anything is written.
struct DemoInputs {
  analysis::DeviceModel device;
  analysis::Effects effects;
  vision::StereoRig true_rig;
  calibration::TargetSpec dots;
  std::string effects_text;  // the effects file as read (kept in DIR/truth/)
};
DemoInputs read_demo_inputs(const DemoOptions& o);

// Creates DIR (its parent must exist), DIR/encoders and DIR/truth, and keeps the twin's truth (effects, true rig) in
// DIR/truth/.
void prepare_demo_folder(const DemoOptions& o, const DemoInputs& in);

// 1. The cameras, calibrated from rendered views of a dot target (the twin's true rig renders them); writes
// DIR/calibration.json. The rig holds the calibrated cameras and the plate's mount (known from its drawing).
struct CameraStage {
  calibration::ImageCalibration calibration;
  std::vector<std::string> view_names;
  vision::StereoRig rig;
  double rms_px = 0, cross_validation_px = 0;  // cross_validation_px: RMS over the cameras, 0 when not done
  int views_used = 0, views = 0;
};
CameraStage calibrate_cameras(const DemoOptions& o, const DemoInputs& in, const DemoProgress& progress = {});

// 2. An encoder calibration sweep of the twin seen by the cameras (DIR/encoders/run.csv, read back as the lab's file);
// the least-squares fit gives the encoders (DIR/encoders.json) and the device axes, written with `rig` into
// DIR/rig.yaml.
struct EncoderStage {
  vision::StereoRig rig;  // the calibrated rig with the fitted device axes
  double held_out_thesis_mm = 0, held_out_lsq_mm = 0, device_axes_rotation_sd_mrad = 0;
};
EncoderStage calibrate_encoders_and_axes(const DemoOptions& o, const DemoInputs& in, const vision::StereoRig& rig);

// 3. The session DIR/session: the capture driver the lab uses, with the twin's cameras (they render through the true
// rig) and no prompts. Returns the number of captures.
int capture_session(const DemoOptions& o, const DemoProgress& progress = {});

// 4. DIR/session reprocessed from its images with DIR/rig.yaml; writes DIR/campaign.json.
processing::ProcessResult process_capture(const DemoOptions& o, const DemoProgress& progress = {});

// 5. The twin's true motion of a loaded capture against its reference, as the cameras should see it (the twin's
// measured motion at W_r in the true device axes), per measurement of the campaign, and how the measurement compares.
struct TrueMotion {
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero(), rotation_rad = Eigen::Vector3d::Zero();
};
struct MeasurementTruth {
  std::vector<TrueMotion> truth;                                  // per measurement
  Eigen::Vector3d noise_floor_um = Eigen::Vector3d::Zero();      // median sigma of the measured displacements per axis
  Eigen::Vector3d error_rms_um = Eigen::Vector3d::Zero();        // measured - true displacement, RMS per axis
  double normalised_sd = 0;                                       // of (measured - true) whitened by its covariance
};
// The twin's states of the session's captures as recorded in DIR/session. Throws when the campaign is empty.
MeasurementTruth measured_against_truth(const DemoOptions& o, const DemoInputs& in, const analysis::Campaign& campaign);

// The VJM and SMA displacements at W_r (m) of every measurement, under its load, with the device's thesis joints.
struct ModelPrediction {
  Eigen::Vector3d vjm_m = Eigen::Vector3d::Zero(), sma_m = Eigen::Vector3d::Zero();
};
std::vector<ModelPrediction> predict_models(const analysis::DeviceModel& device, const analysis::Campaign& campaign);

// DIR/truth/displacements.csv, DIR/measurement.csv and DIR/prediction.json.
void write_measurement_files(const std::filesystem::path& dir, const analysis::Campaign& campaign, const MeasurementTruth& t,
                             const std::vector<ModelPrediction>& predictions);

// 6. The diagnosis of DIR/campaign.json as written (nothing of truth/ is read); writes DIR/diagnosis.json.
struct DiagnosisStage {
  std::unique_ptr<analysis::Campaign> measured;      // owned here: the model points at it
  std::unique_ptr<analysis::CampaignModel> model;
  analysis::Diagnosis diagnosis;
  std::vector<std::string> verdict;  // the diagnosis summary lines
};
DiagnosisStage diagnose_campaign(const DemoOptions& o, const DemoInputs& in);

// 7. The diagnosis's corrected model as a device file (DIR/identified_device.yaml, what diagnose --device-out writes)
// with the fitted clearance's dead band, and the thesis's device file, on the twin's held-out contact scenario.
struct CompensationStage {
  report::CompensationSummary summary;
  // W_r's RMS tracking error per axis, um: none, the thesis's device file, the identified file with its dead band
  std::array<Eigen::Vector3d, 3> rms_um{};
};
CompensationStage compensate_contact(const DemoOptions& o, const DemoInputs& in, const DiagnosisStage& d);

struct DemoResult {
  // 1. calibration
  double calibration_rms_px = 0, calibration_cv_px = 0;
  int calibration_views_used = 0, calibration_views = 0;
  // 2. encoders and device axes
  double encoder_held_out_thesis_mm = 0, encoder_held_out_lsq_mm = 0;
  double device_axes_rotation_sd_mrad = 0;
  // 3-5. capture and processing
  int captures = 0, measurements = 0, left_out = 0;
  Eigen::Vector3d noise_floor_um = Eigen::Vector3d::Zero();
  Eigen::Vector3d error_rms_um = Eigen::Vector3d::Zero();
  double normalised_sd = 0;
  // 6. diagnosis
  std::vector<std::string> verdict;
  // 7. compensation: none, the thesis's device file, the identified device file with the clearance's dead band
  std::array<Eigen::Vector3d, 3> compensation_rms_um{};
  std::filesystem::path report;
  double seconds = 0;
  std::vector<std::pair<std::string, double>> stage_seconds;
  std::vector<std::string> summary;  // at most ten lines, as printed
};

// 8. The section "The measurement chain" (id "measurement"): the calibration and encoder table, the residual per view,
// the noise floor and error against the truth, measured against true, the per-measurement table.
report::ReportSection measurement_chain_section(const DemoResult& r, const CameraStage& cameras, const analysis::Campaign& measured,
                                                const MeasurementTruth& t);
// The report DIR/report.html: the diagnosis, the measurement chain after its verdict, the compensation.
// The twin's truth (effects file, true motions) goes into the report's comparison against the verdict.
std::filesystem::path write_demo_report(const DemoOptions& o, const DemoInputs& in, const DiagnosisStage& d,
                                        const report::ReportSection& chain, const CompensationStage& c, const MeasurementTruth& t);
// The summary, at most ten lines, written to DIR/summary.txt too.
std::vector<std::string> demo_summary(const DemoOptions& o, const DemoResult& r);

// Runs the whole chain into o.out (created when missing, its parent must exist), after reading and checking every
// input. Throws std::invalid_argument for unusable options, std::runtime_error (or the loaders' errors) otherwise,
// each one sentence.
DemoResult run_demo(const DemoOptions& o, const DemoProgress& progress = {});

}  // namespace stiffscope::pipeline
