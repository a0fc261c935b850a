// pipeline/src/demo.cc - the demo's steps (demo.hpp), each writing its own files into the demo's folder.
#include "stiffscope/pipeline/demo.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "stiffscope/acquisition/capture_session.hpp"
#include "stiffscope/analysis/device_writer.hpp"
#include "stiffscope/analysis/statistics.hpp"
#include "stiffscope/analysis/stiffness.hpp"
#include "stiffscope/calibration/encoder_report.hpp"
#include "stiffscope/compensation/contact_scenario.hpp"
#include "stiffscope/core/text.hpp"
#include "stiffscope/recordings/atomic_file.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/report/diagnosis_report.hpp"
#include "stiffscope/twin/calibration_views.hpp"
#include "stiffscope/twin/encoder_sim.hpp"
#include "stiffscope/twin/twin_bench.hpp"
#include "stiffscope/twin/twin_capture.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::pipeline {
namespace fs = std::filesystem;
namespace an = stiffscope::analysis;
namespace cal = stiffscope::calibration;
namespace acq = stiffscope::acquisition;
namespace twin = stiffscope::twin;
namespace comp = stiffscope::compensation;
using core::fixed;

namespace {

std::string triple_text(const Eigen::Vector3d& v, int digits) {
  return fixed(v[0], digits) + " / " + fixed(v[1], digits) + " / " + fixed(v[2], digits);
}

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

std::function<void(std::size_t, std::size_t)> stage_progress(const DemoProgress& progress, const std::string& stage) {
  return [progress, stage](std::size_t done, std::size_t total) {
    if (progress) progress(stage, done, total);
  };
}

// Makes the folder unless it exists (its parent must); `what` names it in the error.
void make_folder(const fs::path& dir, const std::string& what) {
  std::error_code ec;
  if (fs::is_directory(dir, ec)) return;
  fs::create_directory(dir, ec);
  if (ec) throw std::runtime_error(what + dir.string() + ": the folder cannot be created (" + ec.message() + ")");
}

}  // namespace

void DemoOptions::check() const {
  if (out.empty()) throw std::invalid_argument("--out must name a folder.");
  if (threads < 1) throw std::invalid_argument("--threads must be at least 1.");
  if (calibration_views < 6) throw std::invalid_argument("calibration_views must be at least 6 (the calibration needs 6 views).");
  if (averaging < 1) throw std::invalid_argument("averaging must be at least 1 frame per state.");
}

std::vector<std::string> demo_outputs() {
  return {"calibration.json", "encoders/run.csv", "encoders.json", "rig.yaml", "campaign.json", "prediction.json",
          "diagnosis.json", "identified_device.yaml", "measurement.csv", "report.html", "summary.txt", "truth/effects.yaml", "truth/rig_sim.yaml",
          "truth/displacements.csv"};
}

DemoInputs read_demo_inputs(const DemoOptions& o) {
  DemoInputs in{an::load_device(o.device.string()), an::load_effects(o.effects.string()), vision::load_rig(o.true_rig.string()),
                cal::parse_target_spec(o.calibration_target.string()), recordings::read_text_file(o.effects)};
  (void)an::load_plan(o.plan.string(), in.device);  // checked now; the capture reads it again
  return in;
}

void prepare_demo_folder(const DemoOptions& o, const DemoInputs& in) {
  make_folder(o.out, "--out ");
  for (const char* sub : {"encoders", "truth"}) make_folder(o.out / sub, "");
  recordings::write_file_atomically(o.out / "truth" / "effects.yaml", in.effects_text);
  recordings::write_file_atomically(o.out / "truth" / "rig_sim.yaml", recordings::read_text_file(o.true_rig));
}

CameraStage calibrate_cameras(const DemoOptions& o, const DemoInputs& in, const DemoProgress& progress) {
  twin::CalibrationViewOptions vo;
  vo.views = o.calibration_views;
  vo.seed = o.seed;
  const twin::CalibrationViews views = twin::simulate_calibration_views(in.true_rig, in.dots, vo);
  std::vector<vision::RigCamera> blank = in.true_rig.cameras;  // names, connections and sizes only: nothing else is known
  for (auto& c : blank) {
    c.model.params.fill(0);
    c.cam_from_rig = {};
  }
  cal::ImageCalibrationOptions co;
  co.threads = o.threads;
  CameraStage s{cal::calibrate_image_set(in.dots, blank, views.images, views.names, co, stage_progress(progress, "calibration views")),
                views.names, {}, 0, 0, 0, 0};
  recordings::write_file_atomically(o.out / "calibration.json", cal::calibration_json(s.calibration));
  const cal::CalibrationResult& r = s.calibration.result;
  s.rms_px = r.rms_px;
  s.views = static_cast<int>(r.views.size());
  for (const auto& v : r.views) s.views_used += v.used ? 1 : 0;
  if (r.cross_validation.done) {
    double s2 = 0;
    int n = 0;
    for (const auto& c : r.cross_validation.camera) s2 += c.rms_px * c.rms_px, ++n;
    s.cross_validation_px = n ? std::sqrt(s2 / n) : 0;
  }
  s.rig = r.rig;
  s.rig.name = "demo: calibrated " + in.true_rig.name;
  s.rig.plate = in.true_rig.plate;  // chosen: the plate's mount on the wrist is known from its drawing
  return s;
}

EncoderStage calibrate_encoders_and_axes(const DemoOptions& o, const DemoInputs& in, const vision::StereoRig& rig) {
  twin::EncoderSweepSpec sweep_spec;
  sweep_spec.seed = o.seed;
  if (o.quick) sweep_spec.points_per_axis = 12, sweep_spec.random_points = 30;
  const twin::SimulatedSweep sweep = twin::simulate_sweep(in.device, in.true_rig, sweep_spec);
  const fs::path run_file = o.out / "encoders" / "run.csv";
  recordings::write_file_atomically(run_file, cal::encoder_run_to_csv(sweep.run));
  const cal::EncoderRun run = cal::load_encoder_run(run_file.string());
  const cal::EncoderReport enc = cal::calibrate_encoders(run, in.device, rig, {});
  recordings::write_file_atomically(o.out / "encoders.json", cal::to_json(enc).dump(2) + "\n");
  EncoderStage s{cal::with_device_axes(rig, enc.least_squares.device), enc.held_out_thesis.rms_m * 1e3,
                 enc.held_out_least_squares.rms_m * 1e3, enc.least_squares.device.rotation_sd_rad.norm() * 1e3};
  recordings::write_file_atomically(o.out / "rig.yaml", vision::rig_to_yaml(s.rig));
  return s;
}

int capture_session(const DemoOptions& o, const DemoProgress& progress) {
  twin::CaptureSessionOptions so;
  so.plan_file = o.plan;
  so.session_dir = o.out / "session";
  so.camera = acq::CameraBackend::sim;
  so.rig_file = o.true_rig;  // the twin needs its truth to place the plate; the measured rig is for the processing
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
  return cap.total;
}

processing::ProcessResult process_capture(const DemoOptions& o, const DemoProgress& progress) {
  processing::ProcessOptions po;
  po.threads = o.threads;
  po.progress = stage_progress(progress, "processing");
  processing::ProcessResult pr =
      processing::process_session(o.out / "session", o.out / "rig.yaml", vision::hiphad_four_circle_target(), po, o.device);
  recordings::write_file_atomically(o.out / "campaign.json", an::campaign_to_json(pr.campaign));
  return pr;
}

MeasurementTruth measured_against_truth(const DemoOptions& o, const DemoInputs& in, const an::Campaign& campaign) {
  const fs::path session = o.out / "session";
  const recordings::SessionReader reader = recordings::SessionReader::open(session, recordings::Check::metadata);
  std::vector<recordings::CaptureState> steps(reader.captures().begin(), reader.captures().end());
  const std::vector<twin::TwinState> states =
      twin::twin_states(an::ModelKind::Vjm, in.device, in.device.joint_set("thesis"), in.effects, steps, in.true_rig);
  MeasurementTruth t;
  std::vector<double> whitened;
  std::array<std::vector<double>, 3> sigma;
  Eigen::Vector3d err2 = Eigen::Vector3d::Zero();
  for (const an::Measurement& m : campaign.measurements) {
    const twin::TwinState& loaded = states.at(static_cast<size_t>(m.capture_index));
    const twin::TwinState& ref = states.at(static_cast<size_t>(m.reference_capture));
    TrueMotion motion;
    motion.translation_m = loaded.wrist_m - ref.wrist_m;
    motion.rotation_rad = vision::Rigid3{loaded.device_from_plate.R * ref.device_from_plate.R.transpose(), {}}.rotation_vector();
    t.truth.push_back(motion);
    const Eigen::Vector3d e = m.displacement_m - motion.translation_m;
    err2 += e.cwiseAbs2();
    const Eigen::Matrix3d c = m.translation_covariance();
    const Eigen::Vector3d w = c.llt().matrixL().solve(e);
    for (int i = 0; i < 3; ++i) whitened.push_back(w[i]), sigma[i].push_back(std::sqrt(c(i, i)));
  }
  if (t.truth.empty()) throw std::runtime_error("the processed session " + session.string() + " gave no usable measurement.");
  t.error_rms_um = (err2 / static_cast<double>(t.truth.size())).cwiseSqrt() * 1e6;
  for (int i = 0; i < 3; ++i) t.noise_floor_um[i] = an::median(sigma[i], std::nan("")) * 1e6;
  double s2 = 0;
  for (double w : whitened) s2 += w * w;
  t.normalised_sd = std::sqrt(s2 / whitened.size());
  return t;
}

std::vector<ModelPrediction> predict_models(const an::DeviceModel& device, const an::Campaign& campaign) {
  const an::JointSet& joints = device.joint_set("thesis");
  std::vector<ModelPrediction> out;
  for (const an::Measurement& m : campaign.measurements) {
    const an::DevicePose pose = an::inverse_kinematics(device, m.node_m);
    an::Vec6 wrench = an::Vec6::Zero();
    wrench.head<3>() = m.load_n;
    ModelPrediction p;
    p.vjm_m = an::compliant_displacement(an::wrist_stiffness(an::ModelKind::Vjm, device, pose, joints), wrench).head<3>();
    p.sma_m = an::compliant_displacement(an::wrist_stiffness(an::ModelKind::Sma, device, pose, joints), wrench).head<3>();
    out.push_back(p);
  }
  return out;
}

namespace {

void csv_values(std::ostringstream& s, std::initializer_list<double> v) {
  for (double x : v) s << "," << core::general(x, 9);
}

nlohmann::json um_triple(const Eigen::Vector3d& v_m) { return {v_m.x() * 1e6, v_m.y() * 1e6, v_m.z() * 1e6}; }

}  // namespace

void write_measurement_files(const fs::path& dir, const an::Campaign& campaign, const MeasurementTruth& t,
                             const std::vector<ModelPrediction>& predictions) {
  std::ostringstream truth_csv, meas_csv;
  truth_csv << "# the twin's true motion at W_r (true device axes) of each measurement of campaign.json\n"
               "capture,reference_capture,node_u1_mm,node_u2_mm,node_u3_mm,direction,load_n,d1_um,d2_um,d3_um,r1_urad,r2_urad,r3_urad\n";
  meas_csv << "capture,node_u1_mm,node_u2_mm,node_u3_mm,direction,load_n,measured_d1_um,measured_d2_um,measured_d3_um,"
              "true_d1_um,true_d2_um,true_d3_um,sigma_d1_um,sigma_d2_um,sigma_d3_um,vjm_d1_um,vjm_d2_um,vjm_d3_um,"
              "sma_d1_um,sma_d2_um,sma_d3_um\n";
  nlohmann::json pred = {{"format", "stiffscope-prediction-1"}, {"joints", "thesis"}, {"units", "um at W_r along u1 u2 u3"},
                         {"measurements", nlohmann::json::array()}};
  for (size_t k = 0; k < campaign.measurements.size(); ++k) {
    const an::Measurement& m = campaign.measurements[k];
    const TrueMotion& tm = t.truth.at(k);
    const ModelPrediction& p = predictions.at(k);
    const Eigen::Matrix3d c = m.translation_covariance();
    pred["measurements"].push_back({{"capture", m.capture_index},
                                    {"node_mm", {m.node_m.x() * 1e3, m.node_m.y() * 1e3, m.node_m.z() * 1e3}},
                                    {"direction", m.direction},
                                    {"load_n", m.load_level_n},
                                    {"vjm_um", um_triple(p.vjm_m)},
                                    {"sma_um", um_triple(p.sma_m)}});
    truth_csv << m.capture_index << "," << m.reference_capture;
    csv_values(truth_csv, {m.node_m.x() * 1e3, m.node_m.y() * 1e3, m.node_m.z() * 1e3});
    truth_csv << "," << m.direction;
    csv_values(truth_csv, {m.load_level_n, tm.translation_m.x() * 1e6, tm.translation_m.y() * 1e6, tm.translation_m.z() * 1e6,
                           tm.rotation_rad.x() * 1e6, tm.rotation_rad.y() * 1e6, tm.rotation_rad.z() * 1e6});
    truth_csv << "\n";
    meas_csv << m.capture_index;
    csv_values(meas_csv, {m.node_m.x() * 1e3, m.node_m.y() * 1e3, m.node_m.z() * 1e3});
    meas_csv << "," << m.direction;
    csv_values(meas_csv, {m.load_level_n, m.displacement_m.x() * 1e6, m.displacement_m.y() * 1e6, m.displacement_m.z() * 1e6,
                          tm.translation_m.x() * 1e6, tm.translation_m.y() * 1e6, tm.translation_m.z() * 1e6,
                          std::sqrt(c(0, 0)) * 1e6, std::sqrt(c(1, 1)) * 1e6, std::sqrt(c(2, 2)) * 1e6, p.vjm_m.x() * 1e6,
                          p.vjm_m.y() * 1e6, p.vjm_m.z() * 1e6, p.sma_m.x() * 1e6, p.sma_m.y() * 1e6, p.sma_m.z() * 1e6});
    meas_csv << "\n";
  }
  recordings::write_file_atomically(dir / "truth" / "displacements.csv", truth_csv.str());
  recordings::write_file_atomically(dir / "measurement.csv", meas_csv.str());
  recordings::write_file_atomically(dir / "prediction.json", pred.dump(2) + "\n");
}

DiagnosisStage diagnose_campaign(const DemoOptions& o, const DemoInputs& in) {
  DiagnosisStage s;
  s.measured = std::make_unique<an::Campaign>(an::load_campaign((o.out / "campaign.json").string(), in.device));
  const an::DiagnosisContext ctx{an::ModelKind::Vjm, &in.device, in.device.joint_set("thesis"), s.measured.get()};
  s.model = std::make_unique<an::CampaignModel>(ctx);
  an::DiagnoseOptions dopt;
  dopt.cross_validate = !o.quick;
  dopt.design = !o.quick;
  s.diagnosis = an::diagnose(*s.model, dopt);
  recordings::write_file_atomically(o.out / "diagnosis.json", an::diagnosis_to_json(*s.model, s.diagnosis));
  s.verdict = report::diagnosis_summary(*s.model, s.diagnosis);
  return s;
}

CompensationStage compensate_contact(const DemoOptions& o, const DemoInputs& in, const DiagnosisStage& d) {
  const an::JointSet& joints = in.device.joint_set("thesis");
  const fs::path identified_path = o.out / "identified_device.yaml";
  recordings::write_file_atomically(
      identified_path, an::corrected_device_file(in.device, joints, d.model->table(), d.diagnosis.final_fit(), "stiffscope demo").yaml);
  comp::CompensatorOptions dead_band;
  dead_band.clearance_m = comp::fitted_clearance_m(d.model->table(), d.diagnosis.final_fit());
  const comp::Compensator identified = comp::Compensator::from_file(identified_path.string(), dead_band);
  const comp::Compensator thesis_file(in.device);
  const comp::TwinTruth twin(an::ModelKind::Vjm, in.device, joints, in.effects);
  const std::vector<comp::ContactResult> contact = comp::compare_on_contact_scenario(twin, {&identified, &thesis_file});
  CompensationStage s;
  s.summary = report::CompensationSummary{contact[0].samples, comp::ContactScenarioOptions{}.paths, contact[0].max_force_n,
                                          in.device.default_force_n, {}, contact[0].path_before_um, contact[0].path_after_um,
                                          "identified device file", ""};
  auto line = [](const std::string& name, const comp::AxisError& e) {
    return report::CompensationLine{name, {e.rms_um[0], e.rms_um[1], e.rms_um[2]}, {e.max_um[0], e.max_um[1], e.max_um[2]}};
  };
  s.summary.lines = {line("none", contact[0].uncompensated), line("thesis device file (joints thesis)", contact[1].compensated),
                     line("identified device file (identified_device.yaml) + clearance dead band", contact[0].compensated)};
  s.summary.note = "The identified file is the diagnosis's corrected model (what diagnose --device-out writes); its dead band is the "
                   "fitted clearance, " + triple_text(dead_band.clearance_m * 1e6, 1) + " um per axis. The thesis's joints are "
                   "5-6 times too soft on this twin, so they over-compensate: that is why the lab measures. Camera effects and the "
                   "residual the diagnosis left unexplained cannot be compensated (compensation/README.md).";
  s.rms_um = {contact[0].uncompensated.rms_um, contact[1].compensated.rms_um, contact[0].compensated.rms_um};
  return s;
}

namespace {

report::Table calibration_table(const DemoResult& r, const CameraStage& cameras) {
  report::Table t{"Calibration of the stereo rig (rendered dot-target views)", {"quantity", "value"}, {}};
  t.rows.push_back({"views used", std::to_string(r.calibration_views_used) + " of " + std::to_string(r.calibration_views)});
  t.rows.push_back({"reprojection RMS", fixed(r.calibration_rms_px, 4) + " px"});
  t.rows.push_back({"cross-validation (two halves' projections)", fixed(r.calibration_cv_px, 4) + " px"});
  const auto& camera_rms = cameras.calibration.result.camera_rms_px;
  for (size_t c = 0; c < camera_rms.size(); ++c)
    t.rows.push_back({"camera " + cameras.rig.cameras[c].name + " RMS", fixed(camera_rms[c], 4) + " px"});
  t.rows.push_back({"encoder held-out wrist error: thesis method / least squares",
                    fixed(r.encoder_held_out_thesis_mm * 1e3, 1) + " / " + fixed(r.encoder_held_out_lsq_mm * 1e3, 1) + " um"});
  t.rows.push_back({"device axes rotation uncertainty", fixed(r.device_axes_rotation_sd_mrad, 3) + " mrad"});
  return t;
}

report::BarChart residual_per_view(const CameraStage& cameras) {
  report::BarChart per_view{"Calibration residual per view", "RMS (px)", {}, {}, 0, 0, std::nan(""), ""};
  const auto& views = cameras.calibration.result.views;
  for (size_t v = 0; v < views.size(); ++v) {
    per_view.labels.push_back(cameras.view_names[v]);
    const double r = views[v].used ? views[v].rms_all_px : 0;
    per_view.values.push_back(r);
    per_view.vmax = std::max(per_view.vmax, 1.2 * r);
  }
  if (per_view.vmax <= 0) per_view.vmax = 1;
  return per_view;
}

report::LinePlot measured_against_true(const an::Campaign& measured, const MeasurementTruth& t) {
  report::LinePlot mvt{"Measured against true displacement, every measurement and axis", "true displacement (um)",
                       "measured - true (um)", {}};
  for (int i = 0; i < 3; ++i) {
    report::LinePlot::Series s{"u" + std::to_string(i + 1), {}, {}, {}, true};
    for (size_t k = 0; k < t.truth.size(); ++k) {
      const an::Measurement& m = measured.measurements[k];
      s.x.push_back(t.truth[k].translation_m[i] * 1e6);
      s.y.push_back((m.displacement_m[i] - t.truth[k].translation_m[i]) * 1e6);
      s.y_err.push_back(std::sqrt(m.covariance(i, i)) * 1e6);
    }
    mvt.series.push_back(s);
  }
  return mvt;
}

}  // namespace

report::ReportSection measurement_chain_section(const DemoResult& r, const CameraStage& cameras, const an::Campaign& measured,
                                                const MeasurementTruth& t) {
  report::ReportSection chain{"The measurement chain", {}, "measurement"};
  chain.items.push_back(calibration_table(r, cameras));
  chain.items.push_back(residual_per_view(cameras));
  report::Table floor{"Displacement noise floor and error against the twin's truth", {"axis", "median sigma (um)", "RMS measured - true (um)"}, {}};
  for (int i = 0; i < 3; ++i)
    floor.rows.push_back({"u" + std::to_string(i + 1), fixed(r.noise_floor_um[i], 3), fixed(r.error_rms_um[i], 3)});
  floor.rows.push_back({"normalised errors' sd", fixed(r.normalised_sd, 3), ""});
  chain.items.push_back(floor);
  chain.items.push_back(measured_against_true(measured, t));
  report::Table per{"Per measurement: measured and true displacement (um)", {"capture", "node (mm)", "load", "measured u1 u2 u3", "true u1 u2 u3"}, {}};
  for (size_t k = 0; k < t.truth.size(); ++k) {
    const an::Measurement& m = measured.measurements[k];
    per.rows.push_back({std::to_string(m.capture_index),
                        fixed(m.node_m.x() * 1e3, 0) + "," + fixed(m.node_m.y() * 1e3, 0) + "," + fixed(m.node_m.z() * 1e3, 0),
                        m.direction + " " + fixed(m.load_level_n, 3) + " N", triple_text(m.displacement_m * 1e6, 2),
                        triple_text(t.truth[k].translation_m * 1e6, 2)});
  }
  chain.items.push_back(per);
  return chain;
}

fs::path write_demo_report(const DemoOptions& o, const DemoInputs& in, const DiagnosisStage& d, const report::ReportSection& chain,
                           const CompensationStage& c, const MeasurementTruth& t) {
  report::KeptTruth kept;
  kept.source = "truth/effects.yaml";
  kept.text = in.effects_text;
  for (const TrueMotion& m : t.truth) kept.clean.push_back(m.translation_m);
  report::Report rep = report::diagnosis_report(*d.model, d.diagnosis, "stiffscope demo: the HIPHAD twin from calibration to verdict", &kept);
  rep.sections.insert(rep.sections.begin() + std::min<size_t>(1, rep.sections.size()), chain);
  rep.sections.push_back(report::compensation_section(c.summary));
  const fs::path html = o.out / "report.html";
  report::write_report(rep, html);
  return html;
}

std::vector<std::string> demo_summary(const DemoOptions& o, const DemoResult& r) {
  std::vector<std::string> s;
  s.push_back("stiffscope demo: calibration " + std::to_string(r.calibration_views_used) + "/" + std::to_string(r.calibration_views) +
              " views, RMS " + fixed(r.calibration_rms_px, 4) + " px, cross-validation " + fixed(r.calibration_cv_px, 4) +
              " px; encoders held-out " + fixed(r.encoder_held_out_lsq_mm * 1e3, 1) + " um (thesis method " +
              fixed(r.encoder_held_out_thesis_mm * 1e3, 1) + " um)");
  s.push_back("session: " + std::to_string(r.captures) + " captures -> " + std::to_string(r.measurements) + " measurements (" +
              std::to_string(r.left_out) + " left out); noise floor u1/u2/u3 " + triple_text(r.noise_floor_um, 2) + " um");
  s.push_back("measured - true (twin, kept in " + (o.out / "truth").string() + "): RMS u1/u2/u3 " + triple_text(r.error_rms_um, 2) +
              " um, normalised sd " + fixed(r.normalised_sd, 2));
  const size_t room = 10 - s.size() - 1;
  for (size_t k = 0; k < r.verdict.size() && k < room; ++k) s.push_back("  " + r.verdict[k]);
  s.push_back("report: " + r.report.string() + " (" + fixed(r.seconds, 0) + " s)");
  std::string text;
  for (const auto& l : s) text += l + "\n";
  recordings::write_file_atomically(o.out / "summary.txt", text);
  return s;
}

DemoResult run_demo(const DemoOptions& o, const DemoProgress& progress) {
  o.check();
  DemoResult res;
  Stopwatch clock;
  const DemoInputs in = read_demo_inputs(o);
  prepare_demo_folder(o, in);

  const CameraStage cameras = calibrate_cameras(o, in, progress);
  res.calibration_rms_px = cameras.rms_px;
  res.calibration_cv_px = cameras.cross_validation_px;
  res.calibration_views_used = cameras.views_used;
  res.calibration_views = cameras.views;
  res.stage_seconds.push_back({"calibration", clock.lap()});

  const EncoderStage enc = calibrate_encoders_and_axes(o, in, cameras.rig);
  res.encoder_held_out_thesis_mm = enc.held_out_thesis_mm;
  res.encoder_held_out_lsq_mm = enc.held_out_lsq_mm;
  res.device_axes_rotation_sd_mrad = enc.device_axes_rotation_sd_mrad;
  res.stage_seconds.push_back({"encoders and device axes", clock.lap()});

  res.captures = capture_session(o, progress);
  res.stage_seconds.push_back({"capture", clock.lap()});

  const processing::ProcessResult pr = process_capture(o, progress);
  res.measurements = static_cast<int>(pr.campaign.measurements.size());
  res.left_out = static_cast<int>(pr.left_out.size());
  res.stage_seconds.push_back({"processing", clock.lap()});

  const MeasurementTruth truth = measured_against_truth(o, in, pr.campaign);
  write_measurement_files(o.out, pr.campaign, truth, predict_models(in.device, pr.campaign));
  res.error_rms_um = truth.error_rms_um;
  res.noise_floor_um = truth.noise_floor_um;
  res.normalised_sd = truth.normalised_sd;
  res.stage_seconds.push_back({"truth and predictions", clock.lap()});

  const DiagnosisStage d = diagnose_campaign(o, in);
  res.verdict = d.verdict;
  res.stage_seconds.push_back({"diagnosis", clock.lap()});

  const CompensationStage comp = compensate_contact(o, in, d);
  res.compensation_rms_um = comp.rms_um;
  res.stage_seconds.push_back({"compensation", clock.lap()});

  res.report = write_demo_report(o, in, d, measurement_chain_section(res, cameras, *d.measured, truth), comp, truth);
  res.stage_seconds.push_back({"report", clock.lap()});
  res.seconds = clock.total();
  res.summary = demo_summary(o, res);
  return res;
}

}  // namespace stiffscope::pipeline
