// apps/demo_pipeline.cc - see demo_pipeline.hpp.
#include "demo_pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "options.hpp"
#include "report_output.hpp"
#include "stiffscope/acquisition/capture_session.hpp"
#include "stiffscope/analysis/device_writer.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/analysis/statistics.hpp"
#include "stiffscope/analysis/stiffness.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/calibration/calibrate_images.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/compensation/contact_scenario.hpp"
#include "stiffscope/processing/process.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/report/compensation_section.hpp"
#include "stiffscope/report/diagnosis_report.hpp"
#include "stiffscope/twin/calibration_views.hpp"
#include "stiffscope/twin/encoder_sim.hpp"
#include "stiffscope/twin/twin_bench.hpp"
#include "stiffscope/twin/twin_capture.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::app {
namespace fs = std::filesystem;
namespace an = stiffscope::analysis;
namespace cal = stiffscope::calibration;
namespace acq = stiffscope::acquisition;
namespace comp = stiffscope::compensation;

namespace {

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

std::string triple_text(const Eigen::Vector3d& v, int digits) {
  return fixed(v[0], digits) + " / " + fixed(v[1], digits) + " / " + fixed(v[2], digits);
}

// The true motion of a loaded capture against its reference, as the cameras should see it (the twin's measured
// motion at W_r in the true device axes): translation (m) and rotation vector (rad).
struct TrueMotion {
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero(), rotation_rad = Eigen::Vector3d::Zero();
};

class Stopwatch {
 public:
  double lap() {
    const auto now = std::chrono::steady_clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    last_ = now;
    return s;
  }
  double total() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }

 private:
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now(), last_ = start_;
};

}  // namespace

std::string DemoOptions::check() const {
  if (out.empty()) return "--out must name a folder.";
  if (threads < 1) return "--threads must be at least 1.";
  if (calibration_views < 6) return "the calibration needs at least 6 views.";
  if (averaging < 1) return "the averaging needs at least one frame per state.";
  return "";
}

std::vector<std::string> demo_outputs() {
  return {"calibration.json", "encoders/run.csv", "encoders.json", "rig.yaml", "campaign.json", "prediction.json",
          "diagnosis.json", "identified_device.yaml", "measurement.csv", "report.html", "summary.txt", "truth/effects.yaml", "truth/rig_sim.yaml",
          "truth/displacements.csv"};
}

DemoResult run_demo(const DemoOptions& o, const DemoProgress& progress) {
  if (const std::string e = o.check(); !e.empty()) throw std::runtime_error(e);
  auto report_progress = [&](const std::string& stage) {
    return [&progress, stage](std::size_t done, std::size_t total) {
      if (progress) progress(stage, done, total);
    };
  };
  DemoResult res;
  Stopwatch clock;
  const fs::path dir = o.out;
  // Every input is read and checked before anything is written.
  const an::DeviceModel device = an::load_device(o.device.string());
  const an::Effects effects = an::load_effects(o.effects.string());
  const vision::StereoRig true_rig = vision::load_rig(o.true_rig.string());
  const an::Plan plan_checked = an::load_plan(o.plan.string(), device);
  const cal::TargetSpec dots = cal::parse_target_spec(o.calibration_target.string());
  (void)plan_checked;
  make_output_dir(dir.string(), "--out");
  for (const char* sub : {"encoders", "truth"}) {
    std::error_code ec;
    fs::create_directory(dir / sub, ec);
    if (ec) throw std::runtime_error("cannot make the folder " + (dir / sub).string() + ": " + ec.message());
  }
  recordings::write_file_atomically(dir / "truth" / "effects.yaml", recordings::read_text_file(o.effects));
  recordings::write_file_atomically(dir / "truth" / "rig_sim.yaml", recordings::read_text_file(o.true_rig));

  // 1. The cameras, calibrated from rendered views of a dot target (the twin's true rig renders them).
  twin::CalibrationViewOptions vo;
  vo.views = o.calibration_views;
  vo.seed = o.seed;
  const twin::CalibrationViews views = twin::simulate_calibration_views(true_rig, dots, vo);
  std::vector<vision::RigCamera> blank = true_rig.cameras;  // names, connections and sizes only: nothing else is known
  for (auto& c : blank) {
    c.model.params.fill(0);
    c.cam_from_rig = {};
  }
  cal::ImageCalibrationOptions co;
  co.threads = o.threads;
  const cal::ImageCalibration calib = cal::calibrate_image_set(dots, blank, views.images, views.names, co, report_progress("calibration views"));
  recordings::write_file_atomically(dir / "calibration.json", cal::calibration_json(calib));
  res.calibration_rms_px = calib.result.rms_px;
  res.calibration_views = static_cast<int>(calib.result.views.size());
  for (const auto& v : calib.result.views) res.calibration_views_used += v.used ? 1 : 0;
  if (calib.result.cross_validation.done) {
    double s2 = 0;
    int n = 0;
    for (const auto& c : calib.result.cross_validation.camera) s2 += c.rms_px * c.rms_px, ++n;
    res.calibration_cv_px = n ? std::sqrt(s2 / n) : 0;
  }
  vision::StereoRig rig = calib.result.rig;
  rig.name = "demo: calibrated " + true_rig.name;
  rig.plate = true_rig.plate;  // chosen: the plate's mount on the wrist is known from its drawing
  res.stage_seconds.push_back({"calibration", clock.lap()});

  // 2-3. An encoder calibration sweep of the twin seen by the cameras; the least-squares fit gives the encoders and
  // the device axes, which go into the measured rig file.
  twin::EncoderSweepSpec sweep_spec;
  sweep_spec.seed = o.seed;
  if (o.quick) sweep_spec.points_per_axis = 12, sweep_spec.random_points = 30;
  const twin::SimulatedSweep sweep = twin::simulate_sweep(device, true_rig, sweep_spec);
  recordings::write_file_atomically(dir / "encoders" / "run.csv", cal::encoder_run_to_csv(sweep.run));
  const cal::EncoderRun run = cal::load_encoder_run((dir / "encoders" / "run.csv").string());
  const cal::EncoderReport enc = cal::calibrate_encoders(run, device, rig, {});
  recordings::write_file_atomically(dir / "encoders.json", cal::to_json(enc).dump(2) + "\n");
  res.encoder_held_out_thesis_mm = enc.held_out_thesis.rms_m * 1e3;
  res.encoder_held_out_lsq_mm = enc.held_out_least_squares.rms_m * 1e3;
  res.device_axes_rotation_sd_mrad = enc.least_squares.device.rotation_sd_rad.norm() * 1e3;
  rig = cal::with_device_axes(rig, enc.least_squares.device);
  recordings::write_file_atomically(dir / "rig.yaml", vision::rig_to_yaml(rig));
  res.stage_seconds.push_back({"encoders and device axes", clock.lap()});

  // 4. The session: the capture driver the lab uses, with the twin's cameras (they render through the true rig) and
  // no prompts. The measured rig is for the processing; the twin needs its truth to place the plate.
  const fs::path session = dir / "session";
  twin::CaptureSessionOptions so;
  so.plan_file = o.plan;
  so.session_dir = session;
  so.camera = acq::CameraBackend::sim;
  so.rig_file = o.true_rig;
  so.device_file = o.device;
  so.effects_file = o.effects;
  so.seed = o.seed;
  so.operator_name = "stiffscope demo";
  so.notes = "the built-in HIPHAD twin";
  so.capture.camera.pixel_format = acq::PixelFormat::Mono12;  // the Genie C1600's 12 bits
  so.capture.camera.averaging = o.averaging;
  if (const std::string e = so.check(); !e.empty()) throw std::runtime_error(e);
  acq::CaptureCallbacks cb;
  cb.on_status = [&](const acq::CaptureStatus& s) {
    if (progress && s.phase == acq::CaptureStatus::Phase::captured) progress("captures", s.capture + 1, s.total);
  };
  const acq::CaptureSessionResult cap = twin::run_capture_session(so, cb);
  if (!cap.run.stopped.empty()) throw std::runtime_error("the simulated capture stopped: " + cap.run.stopped);
  res.captures = cap.total;
  res.stage_seconds.push_back({"capture", clock.lap()});

  // 5. Reprocessed from the recorded images with the measured rig.
  processing::ProcessOptions po;
  po.threads = o.threads;
  po.progress = report_progress("processing");
  const processing::ProcessResult pr =
      processing::process_session(session, dir / "rig.yaml", vision::hiphad_four_circle_target(), po, o.device);
  recordings::write_file_atomically(dir / "campaign.json", an::campaign_to_json(pr.campaign));
  res.measurements = static_cast<int>(pr.campaign.measurements.size());
  res.left_out = static_cast<int>(pr.left_out.size());
  res.stage_seconds.push_back({"processing", clock.lap()});

  // The truth of every measurement (kept in truth/, never read by the diagnosis): the twin's states of the
  // session's captures as recorded.
  const recordings::SessionReader reader = recordings::SessionReader::open(session, recordings::Check::metadata);
  std::vector<recordings::CaptureState> steps(reader.captures().begin(), reader.captures().end());
  const an::JointSet& joints = device.joint_set("thesis");
  const std::vector<twin::TwinState> states = twin::twin_states(an::ModelKind::Vjm, device, joints, effects, steps, true_rig);
  std::vector<TrueMotion> truth;
  std::ostringstream truth_csv, meas_csv;
  truth_csv << "# the twin's true motion at W_r (true device axes) of each measurement of campaign.json\n"
               "capture,reference_capture,node_u1_mm,node_u2_mm,node_u3_mm,direction,load_n,d1_um,d2_um,d3_um,r1_urad,r2_urad,r3_urad\n";
  meas_csv << "capture,node_u1_mm,node_u2_mm,node_u3_mm,direction,load_n,measured_d1_um,measured_d2_um,measured_d3_um,"
              "true_d1_um,true_d2_um,true_d3_um,sigma_d1_um,sigma_d2_um,sigma_d3_um,vjm_d1_um,vjm_d2_um,vjm_d3_um,"
              "sma_d1_um,sma_d2_um,sma_d3_um\n";
  std::vector<double> whitened;
  std::array<std::vector<double>, 3> sigma;
  Eigen::Vector3d err2 = Eigen::Vector3d::Zero();
  nlohmann::json pred = {{"format", "stiffscope-prediction-1"}, {"joints", "thesis"}, {"units", "um at W_r along u1 u2 u3"},
                         {"measurements", nlohmann::json::array()}};
  for (const an::Measurement& m : pr.campaign.measurements) {
    const twin::TwinState& loaded = states.at(static_cast<size_t>(m.capture_index));
    const twin::TwinState& ref = states.at(static_cast<size_t>(m.reference_capture));
    TrueMotion t;
    t.translation_m = loaded.wrist_m - ref.wrist_m;
    t.rotation_rad = vision::Rigid3{loaded.device_from_plate.R * ref.device_from_plate.R.transpose(), {}}.rotation_vector();
    truth.push_back(t);
    const Eigen::Vector3d e = m.displacement_m - t.translation_m;
    err2 += e.cwiseAbs2();
    const Eigen::Matrix3d c = m.translation_covariance();
    const Eigen::Vector3d w = c.llt().matrixL().solve(e);
    for (int i = 0; i < 3; ++i) whitened.push_back(w[i]), sigma[i].push_back(std::sqrt(c(i, i)));
    // 6. the models' predictions at the node under the measurement's load
    std::array<Eigen::Vector3d, 2> model_d;
    for (int k = 0; k < 2; ++k) {
      const an::ModelKind kind = k == 0 ? an::ModelKind::Vjm : an::ModelKind::Sma;
      const an::Mat6 K = an::wrist_stiffness(kind, device, an::inverse_kinematics(device, m.node_m), joints);
      an::Vec6 wrench = an::Vec6::Zero();
      wrench.head<3>() = m.load_n;
      model_d[k] = an::compliant_displacement(K, wrench).head<3>();
    }
    pred["measurements"].push_back({{"capture", m.capture_index},
                                    {"node_mm", {m.node_m.x() * 1e3, m.node_m.y() * 1e3, m.node_m.z() * 1e3}},
                                    {"direction", m.direction},
                                    {"load_n", m.load_level_n},
                                    {"vjm_um", {model_d[0].x() * 1e6, model_d[0].y() * 1e6, model_d[0].z() * 1e6}},
                                    {"sma_um", {model_d[1].x() * 1e6, model_d[1].y() * 1e6, model_d[1].z() * 1e6}}});
    auto row = [](std::ostringstream& s, std::initializer_list<double> v) {
      for (double x : v) s << "," << std::setprecision(9) << x;
    };
    truth_csv << m.capture_index << "," << m.reference_capture;
    row(truth_csv, {m.node_m.x() * 1e3, m.node_m.y() * 1e3, m.node_m.z() * 1e3});
    truth_csv << "," << m.direction;
    row(truth_csv, {m.load_level_n, t.translation_m.x() * 1e6, t.translation_m.y() * 1e6, t.translation_m.z() * 1e6,
                    t.rotation_rad.x() * 1e6, t.rotation_rad.y() * 1e6, t.rotation_rad.z() * 1e6});
    truth_csv << "\n";
    meas_csv << m.capture_index;
    row(meas_csv, {m.node_m.x() * 1e3, m.node_m.y() * 1e3, m.node_m.z() * 1e3});
    meas_csv << "," << m.direction;
    row(meas_csv, {m.load_level_n, m.displacement_m.x() * 1e6, m.displacement_m.y() * 1e6, m.displacement_m.z() * 1e6,
                   t.translation_m.x() * 1e6, t.translation_m.y() * 1e6, t.translation_m.z() * 1e6, std::sqrt(c(0, 0)) * 1e6,
                   std::sqrt(c(1, 1)) * 1e6, std::sqrt(c(2, 2)) * 1e6, model_d[0].x() * 1e6, model_d[0].y() * 1e6,
                   model_d[0].z() * 1e6, model_d[1].x() * 1e6, model_d[1].y() * 1e6, model_d[1].z() * 1e6});
    meas_csv << "\n";
  }
  if (truth.empty()) throw std::runtime_error("the processed session " + session.string() + " gave no usable measurement.");
  recordings::write_file_atomically(dir / "truth" / "displacements.csv", truth_csv.str());
  recordings::write_file_atomically(dir / "measurement.csv", meas_csv.str());
  recordings::write_file_atomically(dir / "prediction.json", pred.dump(2) + "\n");
  res.error_rms_um = (err2 / static_cast<double>(truth.size())).cwiseSqrt() * 1e6;
  for (int i = 0; i < 3; ++i) res.noise_floor_um[i] = analysis::median(sigma[i], std::nan("")) * 1e6;
  {
    double s2 = 0;
    for (double w : whitened) s2 += w * w;
    res.normalised_sd = std::sqrt(s2 / whitened.size());
  }
  res.stage_seconds.push_back({"truth and predictions", clock.lap()});

  // 7. The diagnosis, from the campaign file as written (nothing of truth/ is read).
  const an::Campaign measured = an::load_campaign((dir / "campaign.json").string(), device);
  const an::DiagnosisContext ctx{an::ModelKind::Vjm, &device, joints, &measured};
  const an::CampaignModel model(ctx);
  an::DiagnoseOptions dopt;
  dopt.cross_validate = !o.quick;
  dopt.design = !o.quick;
  const an::Diagnosis d = an::diagnose(model, dopt);
  recordings::write_file_atomically(dir / "diagnosis.json", an::diagnosis_to_json(model, d));
  res.verdict = report::diagnosis_summary(model, d);
  res.stage_seconds.push_back({"diagnosis", clock.lap()});

  // 8. Compensation (issue 23): the diagnosis's corrected model as a device file (diagnose --device-out) with the fitted
  // clearance's dead band, and the thesis's device file, on the twin's held-out haptic-contact scenario.
  const fs::path identified_path = dir / "identified_device.yaml";
  recordings::write_file_atomically(identified_path, an::corrected_device_file(device, joints, model.table(), d.final_fit(), "stiffscope demo").yaml);
  comp::CompensatorOptions dead_band;
  dead_band.clearance_m = comp::fitted_clearance_m(model.table(), d.final_fit());
  const comp::Compensator identified = comp::Compensator::from_file(identified_path.string(), dead_band);
  const comp::Compensator thesis_file(device);
  const comp::TwinTruth twin(an::ModelKind::Vjm, device, joints, effects);
  const std::vector<comp::ContactResult> contact = comp::compare_on_contact_scenario(twin, {&identified, &thesis_file});
  report::CompensationSummary cs{contact[0].samples, comp::ContactScenarioOptions{}.paths, contact[0].max_force_n,
                                 device.default_force_n, {}, contact[0].path_before_um, contact[0].path_after_um,
                                 "identified device file", ""};
  auto line = [](const std::string& name, const comp::AxisError& e) {
    return report::CompensationLine{name, {e.rms_um[0], e.rms_um[1], e.rms_um[2]}, {e.max_um[0], e.max_um[1], e.max_um[2]}};
  };
  cs.lines = {line("none", contact[0].uncompensated), line("thesis device file (joints thesis)", contact[1].compensated),
              line("identified device file (identified_device.yaml) + clearance dead band", contact[0].compensated)};
  cs.note = "The identified file is the diagnosis's corrected model (what diagnose --device-out writes); its dead band is the "
            "fitted clearance, " + triple_text(dead_band.clearance_m * 1e6, 1) + " um per axis. The thesis's joints are "
            "5-6 times too soft on this twin, so they over-compensate: that is why the lab measures. Camera effects and the "
            "residual the diagnosis left unexplained cannot be compensated (compensation/README.md).";
  res.compensation_rms_um = {contact[0].uncompensated.rms_um, contact[1].compensated.rms_um, contact[0].compensated.rms_um};
  res.stage_seconds.push_back({"compensation", clock.lap()});

  // 9. The report: the diagnosis, and the measurement chain after its verdict.
  report::KeptTruth kept;
  kept.source = "truth/effects.yaml";
  kept.text = recordings::read_text_file(o.effects);
  for (const TrueMotion& t : truth) kept.clean.push_back(t.translation_m);
  report::Report rep = report::diagnosis_report(model, d, "stiffscope demo: the HIPHAD twin from calibration to verdict", &kept);
  report::ReportSection chain{"The measurement chain", {}, "measurement"};
  {
    report::Table t{"Calibration of the stereo rig (rendered dot-target views)", {"quantity", "value"}, {}};
    t.rows.push_back({"views used", std::to_string(res.calibration_views_used) + " of " + std::to_string(res.calibration_views)});
    t.rows.push_back({"reprojection RMS", fixed(res.calibration_rms_px, 4) + " px"});
    t.rows.push_back({"cross-validation (two halves' projections)", fixed(res.calibration_cv_px, 4) + " px"});
    for (size_t c = 0; c < calib.result.camera_rms_px.size(); ++c)
      t.rows.push_back({"camera " + rig.cameras[c].name + " RMS", fixed(calib.result.camera_rms_px[c], 4) + " px"});
    t.rows.push_back({"encoder held-out wrist error: thesis method / least squares",
                      fixed(res.encoder_held_out_thesis_mm * 1e3, 1) + " / " + fixed(res.encoder_held_out_lsq_mm * 1e3, 1) + " um"});
    t.rows.push_back({"device axes rotation uncertainty", fixed(res.device_axes_rotation_sd_mrad, 3) + " mrad"});
    chain.items.push_back(t);
    report::BarChart per_view{"Calibration residual per view", "RMS (px)", {}, {}, 0, 0, std::nan(""), ""};
    for (size_t v = 0; v < calib.result.views.size(); ++v) {
      per_view.labels.push_back(views.names[v]);
      const double r = calib.result.views[v].used ? calib.result.views[v].rms_all_px : 0;
      per_view.values.push_back(r);
      per_view.vmax = std::max(per_view.vmax, 1.2 * r);
    }
    if (per_view.vmax <= 0) per_view.vmax = 1;
    chain.items.push_back(per_view);
    report::Table floor{"Displacement noise floor and error against the twin's truth", {"axis", "median sigma (um)", "RMS measured - true (um)"}, {}};
    for (int i = 0; i < 3; ++i)
      floor.rows.push_back({"u" + std::to_string(i + 1), fixed(res.noise_floor_um[i], 3), fixed(res.error_rms_um[i], 3)});
    floor.rows.push_back({"normalised errors' sd", fixed(res.normalised_sd, 3), ""});
    chain.items.push_back(floor);
    report::LinePlot mvt{"Measured against true displacement, every measurement and axis", "true displacement (um)",
                         "measured - true (um)", {}};
    for (int i = 0; i < 3; ++i) {
      report::LinePlot::Series s{"u" + std::to_string(i + 1), {}, {}, {}, true};
      for (size_t k = 0; k < truth.size(); ++k) {
        const an::Measurement& m = measured.measurements[k];
        s.x.push_back(truth[k].translation_m[i] * 1e6);
        s.y.push_back((m.displacement_m[i] - truth[k].translation_m[i]) * 1e6);
        s.y_err.push_back(std::sqrt(m.covariance(i, i)) * 1e6);
      }
      mvt.series.push_back(s);
    }
    chain.items.push_back(mvt);
    report::Table per{"Per measurement: measured and true displacement (um)", {"capture", "node (mm)", "load", "measured u1 u2 u3", "true u1 u2 u3"}, {}};
    for (size_t k = 0; k < truth.size(); ++k) {
      const an::Measurement& m = measured.measurements[k];
      per.rows.push_back({std::to_string(m.capture_index),
                          fixed(m.node_m.x() * 1e3, 0) + "," + fixed(m.node_m.y() * 1e3, 0) + "," + fixed(m.node_m.z() * 1e3, 0),
                          m.direction + " " + fixed(m.load_level_n, 3) + " N", triple_text(m.displacement_m * 1e6, 2),
                          triple_text(truth[k].translation_m * 1e6, 2)});
    }
    chain.items.push_back(per);
  }
  rep.sections.insert(rep.sections.begin() + std::min<size_t>(1, rep.sections.size()), chain);
  rep.sections.push_back(report::compensation_section(cs));
  res.report = dir / "report.html";
  write_report(rep, res.report);
  res.stage_seconds.push_back({"report", clock.lap()});
  res.seconds = clock.total();

  // The summary: at most ten lines, every number from this run.
  std::vector<std::string>& s = res.summary;
  s.push_back("stiffscope demo: calibration " + std::to_string(res.calibration_views_used) + "/" + std::to_string(res.calibration_views) +
              " views, RMS " + fixed(res.calibration_rms_px, 4) + " px, cross-validation " + fixed(res.calibration_cv_px, 4) +
              " px; encoders held-out " + fixed(res.encoder_held_out_lsq_mm * 1e3, 1) + " um (thesis method " +
              fixed(res.encoder_held_out_thesis_mm * 1e3, 1) + " um)");
  s.push_back("session: " + std::to_string(res.captures) + " captures -> " + std::to_string(res.measurements) + " measurements (" +
              std::to_string(res.left_out) + " left out); noise floor u1/u2/u3 " + triple_text(res.noise_floor_um, 2) + " um");
  s.push_back("measured - true (twin, kept in " + (dir / "truth").string() + "): RMS u1/u2/u3 " + triple_text(res.error_rms_um, 2) +
              " um, normalised sd " + fixed(res.normalised_sd, 2));
  const size_t room = 10 - s.size() - 1;
  for (size_t k = 0; k < res.verdict.size() && k < room; ++k) s.push_back("  " + res.verdict[k]);
  s.push_back("report: " + res.report.string() + " (" + fixed(res.seconds, 0) + " s)");
  recordings::write_file_atomically(dir / "summary.txt", [&] {
    std::string t;
    for (const auto& l : s) t += l + "\n";
    return t;
  }());
  return res;
}

}  // namespace stiffscope::app
