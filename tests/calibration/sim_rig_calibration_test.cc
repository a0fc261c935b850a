// The simulated rig (config/rig_sim.yaml) calibrated from rendered views of its dot target (config/
// calibration_dots.yaml) as the demo does it: twin::simulate_calibration_views + calibrate_image_set, judged
// against the rig file the renderer used.
#include <gtest/gtest.h>

#include <chrono>

#include "stiffscope/calibration/calibrate_images.hpp"
#include "stiffscope/twin/calibration_views.hpp"

using namespace stiffscope;
using namespace stiffscope::calibration;

TEST(SimRigCalibration, TwelveRenderedViewsRecoverTheSimulatedRigWithinItsUncertainty) {
  const vision::StereoRig truth = vision::load_rig(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/rig_sim.yaml");
  const TargetSpec spec = parse_target_spec(std::string(STIFFSCOPE_SOURCE_DIR) + "/config/calibration_dots.yaml");
  twin::CalibrationViewOptions vo;
  vo.views = 12;
  vo.seed = 3;
  const auto t0 = std::chrono::steady_clock::now();
  const twin::CalibrationViews views = twin::simulate_calibration_views(truth, spec, vo);
  const auto t1 = std::chrono::steady_clock::now();
  std::vector<vision::RigCamera> cams = truth.cameras;
  for (auto& c : cams) c.model.params = {0, 0, 0, 0, 0, 0, 0, 0, 0}, c.cam_from_rig = vision::Rigid3{};
  ImageCalibrationOptions opt;
  opt.threads = 1;
  const ImageCalibration c = calibrate_image_set(spec, cams, views.images, views.names, opt);
  const auto t2 = std::chrono::steady_clock::now();
  const CalibrationResult& r = c.result;
  int used = 0;
  for (const auto& v : r.views) {
    used += v.used;
    EXPECT_TRUE(v.used) << v.name << ": " << v.reason;
  }
  ASSERT_EQ(r.stddev.size(), truth.parameter_vector().size()) << r.covariance_error;
  const Eigen::VectorXd z = (r.rig.parameter_vector() - truth.parameter_vector()).cwiseQuotient(r.stddev);
  double worst_px = 0;
  for (size_t k = 0; k < truth.cameras.size(); ++k) {
    std::vector<Eigen::Vector2d> seen;
    for (const auto& v : c.views)
      for (const auto& p : v.cameras[k]) seen.push_back(p.uv_px);
    const auto d = compare_projections(r.rig.cameras[k].model, truth.cameras[k].model, 32, seen);
    worst_px = std::max(worst_px, d.rms_px);
    std::printf("%s: fx %.2f (true %.2f, sd %.2f), projection off the truth by %.4f px RMS, %.4f px worst\n", truth.cameras[k].name.c_str(),
                r.rig.cameras[k].model.fx(), truth.cameras[k].model.fx(), r.stddev[r.rig.intrinsics_offset(k)], d.rms_px, d.worst_px);
  }
  const vision::Rigid3 e = r.rig.cameras[1].cam_from_rig * truth.cameras[1].cam_from_rig.inverse();
  const double cv0 = r.cross_validation.done ? r.cross_validation.camera[0].rms_px : -1;
  std::printf("%d of %zu views used, RMS %.4f px, worst |error|/sigma %.2f over %d parameters, right camera off by %.1f um and %.1f urad, "
              "cross-validation %.4f px; rendering %.1f s, detection %.1f s, calibration %.1f s (one thread)\n",
              used, r.views.size(), r.rms_px, z.cwiseAbs().maxCoeff(), static_cast<int>(z.size()), e.t_m.norm() * 1e6,
              Eigen::AngleAxisd(e.R).angle() * 1e6, cv0, std::chrono::duration<double>(t1 - t0).count(), c.detect_s, c.calibrate_s);
  EXPECT_EQ(used, 12);
  EXPECT_LT(z.cwiseAbs().maxCoeff(), 4.5);
  EXPECT_LT(worst_px, 0.05);
  EXPECT_LT(r.rms_px, 0.1);
  (void)t2;
}
