// The demo's steps run as a library (pipeline/demo.hpp), on the quick plan, each against truth it did not compute:
// the calibrated rig against the twin's true rig file, the fitted device axes against the true rig's, the processed
// displacements against analysis' own twin (twin_wrist_motion, not the twin's session states the step uses), the
// identified joint stiffnesses against the effects file's scale of the thesis's eq 5.1 values, the compensation
// against no compensation, and the files every step wrote read back.
#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/pipeline/demo.hpp"
#include "stiffscope/vision/rig.hpp"

namespace vision = stiffscope::vision;

namespace fs = std::filesystem;
namespace an = stiffscope::analysis;
namespace pl = stiffscope::pipeline;

namespace {

std::string config(const std::string& relative) { return std::string(STIFFSCOPE_SOURCE_DIR) + "/config/" + relative; }

pl::DemoOptions quick_options(const fs::path& out) {
  pl::DemoOptions o;
  o.out = out;
  o.device = config("hiphad.yaml");
  o.plan = config("plans/demo_quick.yaml");
  o.effects = config("effects/realistic.yaml");
  o.true_rig = config("rig_sim.yaml");
  o.calibration_target = config("calibration_dots.yaml");
  o.quick = true;
  o.calibration_views = 8;
  return o;
}

std::string read_text(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// The value of a device term of an identified effect in diagnosis.json, with its sigma.
std::pair<double, double> identified(const nlohmann::json& diagnosis, const std::string& name) {
  for (const auto& e : diagnosis["verdict"]["effects"])
    if (e["name"] == name) return {e["device_terms"][0]["value"].get<double>(), e["device_terms"][0]["sigma"].get<double>()};
  ADD_FAILURE() << name << " not identified";
  return {std::nan(""), std::nan("")};
}

TEST(DemoPipeline, OptionCheckNamesTheField) {
  const pl::DemoOptions good = quick_options("out");
  EXPECT_NO_THROW(good.check());
  struct Case {
    void (*spoil)(pl::DemoOptions&);
    const char* field;
  };
  for (const Case c : {Case{[](pl::DemoOptions& o) { o.out.clear(); }, "--out"}, Case{[](pl::DemoOptions& o) { o.threads = 0; }, "--threads"},
                       Case{[](pl::DemoOptions& o) { o.calibration_views = 5; }, "calibration_views"},
                       Case{[](pl::DemoOptions& o) { o.averaging = 0; }, "averaging"}}) {
    pl::DemoOptions o = good;
    c.spoil(o);
    try {
      o.check();
      ADD_FAILURE() << c.field << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(c.field), std::string::npos) << e.what();
    }
    EXPECT_THROW(pl::run_demo(o), std::invalid_argument) << c.field;
  }
}

// One test, so that ctest (a process per test) runs the quick chain once.
TEST(DemoPipeline, QuickStepsAgainstTheTwinsTruth) {
  const fs::path dir = fs::temp_directory_path() / ("stiffscope_pipeline_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const pl::DemoOptions o = quick_options(dir);
  const pl::DemoInputs in = pl::read_demo_inputs(o);
  EXPECT_FALSE(fs::exists(dir)) << "reading the inputs writes nothing";
  pl::prepare_demo_folder(o, in);
  EXPECT_EQ(read_text(dir / "truth" / "effects.yaml"), read_text(o.effects));

  // 1. The calibrated cameras against the true rig file.
  const pl::CameraStage cameras = pl::calibrate_cameras(o, in);
  EXPECT_LT(cameras.rms_px, 0.02);
  EXPECT_EQ(cameras.views, 8);
  const an::Vec3 true_baseline = in.true_rig.cameras.at(1).cam_from_rig.t_m, baseline = cameras.rig.cameras.at(1).cam_from_rig.t_m;
  EXPECT_LT((baseline - true_baseline).norm(), 1e-3 * true_baseline.norm()) << baseline.transpose();
  for (size_t c = 0; c < 2; ++c)
    EXPECT_NEAR(cameras.rig.cameras[c].model.fx(), in.true_rig.cameras[c].model.fx(), 1e-3 * in.true_rig.cameras[c].model.fx());
  EXPECT_NEAR(nlohmann::json::parse(read_text(dir / "calibration.json"))["rms_px"].get<double>(), cameras.rms_px, 1e-12);

  // 2. The device axes against the true rig's.
  const pl::EncoderStage enc = pl::calibrate_encoders_and_axes(o, in, cameras.rig);
  ASSERT_TRUE(enc.rig.device && in.true_rig.device);
  const auto& fit = enc.rig.device->device_from_rig;
  const auto& truth = in.true_rig.device->device_from_rig;
  const double rotation_error_rad = Eigen::AngleAxisd(fit.R * truth.R.transpose()).angle();
  std::printf("[ pipeline ] device axes: rotation error %.3f mrad (sd %.3f), translation error %.1f um\n", rotation_error_rad * 1e3,
              enc.device_axes_rotation_sd_mrad, (fit.t_m - truth.t_m).norm() * 1e6);
  EXPECT_LT(rotation_error_rad * 1e3, 4 * enc.device_axes_rotation_sd_mrad + 0.05);
  EXPECT_LT((fit.t_m - truth.t_m).norm(), 0.5e-3);
  EXPECT_LT(enc.held_out_lsq_mm, 0.05);
  EXPECT_EQ(vision::load_rig((dir / "rig.yaml").string()).device.has_value(), true);

  // 3-4. Capture and processing; the measured motion against analysis' twin at the campaign's nodes and loads.
  const int captures = pl::capture_session(o);
  EXPECT_GT(captures, 0);
  EXPECT_TRUE(fs::exists(dir / "session" / "session.json"));
  const stiffscope::processing::ProcessResult pr = pl::process_capture(o);
  ASSERT_GE(pr.campaign.measurements.size(), 20u);
  const an::Campaign written = an::load_campaign((dir / "campaign.json").string(), in.device);
  EXPECT_EQ(written.measurements.size(), pr.campaign.measurements.size());
  const pl::MeasurementTruth t = pl::measured_against_truth(o, in, pr.campaign);
  Eigen::Vector3d e2 = Eigen::Vector3d::Zero(), d2 = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < pr.campaign.measurements.size(); ++k) {
    const an::Measurement& m = pr.campaign.measurements[k];
    const an::WristMotion w = an::twin_wrist_motion(an::ModelKind::Vjm, an::apply_modulus(in.device, in.effects.modulus_scale),
                                                    in.device.joint_set("thesis"), in.effects, m.node_m, m.load_n, 0);
    d2 += (t.truth[k].translation_m - w.measured.head<3>()).cwiseAbs2();
    e2 += (m.displacement_m - w.measured.head<3>()).cwiseAbs2();
  }
  const Eigen::Vector3d rms_um = (e2 / pr.campaign.measurements.size()).cwiseSqrt() * 1e6;
  const Eigen::Vector3d truth_rms_um = (d2 / pr.campaign.measurements.size()).cwiseSqrt() * 1e6;
  std::printf("[ pipeline ] measured - true RMS u1/u2/u3 %.3f / %.3f / %.3f um; the step's truth - analysis' twin %.3f / %.3f / %.3f um\n",
              rms_um[0], rms_um[1], rms_um[2], truth_rms_um[0], truth_rms_um[1], truth_rms_um[2]);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(rms_um[i], 2.0) << "u" << i + 1;  // issue 13: <= 2 um RMS per axis
    EXPECT_LT(truth_rms_um[i], 0.01) << "u" << i + 1;  // two computations of the twin's motion
    EXPECT_NEAR(t.error_rms_um[i], rms_um[i], 0.1 + 0.1 * rms_um[i]) << "u" << i + 1;
  }
  EXPECT_GT(t.normalised_sd, 0.7);
  EXPECT_LT(t.normalised_sd, 1.3);

  // 5. The predictions: VJM and SMA are two methods for the same compliance (thesis ch. 5: within a few per cent).
  const std::vector<pl::ModelPrediction> p = pl::predict_models(in.device, pr.campaign);
  ASSERT_EQ(p.size(), pr.campaign.measurements.size());
  for (const pl::ModelPrediction& x : p) EXPECT_LT((x.vjm_m - x.sma_m).norm(), 0.1 * x.vjm_m.norm());
  pl::write_measurement_files(dir, pr.campaign, t, p);
  const auto pred = nlohmann::json::parse(read_text(dir / "prediction.json"));
  ASSERT_EQ(pred["measurements"].size(), p.size());
  EXPECT_NEAR(pred["measurements"][0]["sma_um"][0].get<double>(), p[0].sma_m.x() * 1e6, 1e-9);

  // 6. The diagnosis from campaign.json: the twin's hidden joints, eq 5.1's 11.0974 (j1 rz) and 99.25 N m/rad (j6
  // tilt) scaled by the effects file's 5 and 6.
  const pl::DiagnosisStage d = pl::diagnose_campaign(o, in);
  ASSERT_NE(read_text(o.effects).find("{joint: j1, dof: rz, scale: 5}"), std::string::npos);
  ASSERT_NE(read_text(o.effects).find("{joint: j6, dof: rx, scale: 6}"), std::string::npos);
  const auto diagnosis = nlohmann::json::parse(read_text(dir / "diagnosis.json"));
  for (const auto& [name, value] : {std::pair{"j1_rz_all", 5 * 11.0974}, std::pair{"j6_tilt_all", 6 * 99.25}}) {
    const auto [v, sigma] = identified(diagnosis, name);
    EXPECT_GT(sigma, 0) << name;
    EXPECT_NEAR(v, value, 3 * sigma) << name;
  }

  // 7. Compensation: the identified file with its dead band against none, on the held-out contact scenario.
  const pl::CompensationStage c = pl::compensate_contact(o, in, d);
  for (int a = 0; a < 3; ++a) {
    EXPECT_LE(c.rms_um[2][a], 0.05 * c.rms_um[0][a]) << "u" << a + 1;
    EXPECT_GT(c.rms_um[1][a], c.rms_um[0][a]) << "u" << a + 1 << ": the thesis's too soft joints over-compensate";
  }
  EXPECT_TRUE(fs::exists(dir / "identified_device.yaml"));

  // 8. The report and the summary.
  pl::DemoResult r;
  r.calibration_rms_px = cameras.rms_px;
  r.error_rms_um = t.error_rms_um;
  r.verdict = d.verdict;
  const stiffscope::report::ReportSection chain = pl::measurement_chain_section(r, cameras, *d.measured, t);
  EXPECT_EQ(chain.id, "measurement");
  r.report = pl::write_demo_report(o, in, d, chain, c, t);
  const std::string html = read_text(r.report);
  for (const char* s : {"Calibration of the stereo rig", "Displacement noise floor", "Measured against true displacement", "id=\"compensation\""})
    EXPECT_NE(html.find(s), std::string::npos) << s;
  const std::vector<std::string> summary = pl::demo_summary(o, r);
  EXPECT_LE(summary.size(), 10u);
  EXPECT_EQ(std::count(summary.begin(), summary.end(), std::string()), 0);
  EXPECT_NE(read_text(dir / "summary.txt").find(summary.front()), std::string::npos);
  for (const std::string& f : pl::demo_outputs()) EXPECT_TRUE(fs::exists(dir / f)) << f;
}

}  // namespace
