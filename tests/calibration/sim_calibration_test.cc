// Simulated calibrations against the renderer's ground truth: the dot-grid detector on steep, turned, partial views
// with specks; the projected-circle model against ellipse centres.
#include <gtest/gtest.h>

#include <algorithm>

#include "sim_fixture.hpp"

using namespace simcal;
using namespace stiffscope::calibration;

TEST(SimDotGrid, SteepTurnedPartialViewsAreLabelledAsTheRendererDrewThem) {
  std::mt19937 g(21);
  const TargetSpec spec = sim_target();
  const auto target = make_target(spec);
  const vision::CameraModel cam = random_camera(g);
  int views = 0, found = 0, points = 0, partial = 0, border_dropped = 0;
  double worst = 0;
  for (int k = 0; k < 24; ++k) {
    const vision::Rigid3 pose = random_pose(g, spec, 50 * kDeg);
    twin::RenderOptions o = sim_optics(100 + k);
    o.specks = {{{100.0 + 20 * k, 80.0}, 6, 1}, {{500.0, 400.0 - 10 * k}, 4, 0.8}};  // stray marks
    const auto r = twin::render_calibration_target(spec, pose, cam, o);
    const TargetDetection d = target->detect(r.image);
    ++views;
    if (!d.found) {
      EXPECT_FALSE(d.reason.empty());
      continue;
    }
    ++found;
    border_dropped += d.dropped_at_border;
    int inside = 0;
    for (size_t i = 0; i < r.ids.size(); ++i)
      if (r.ids[i] >= 0 && cam.in_image(r.truth[i].center_px, r.truth[i].a_px + 3)) ++inside;
    partial += inside < 13 * 10 - 3;
    for (const auto& p : d.points) {
      // the renderer's dot with this id is where the detector says
      const auto it = std::find(r.ids.begin(), r.ids.end(), p.id);
      ASSERT_NE(it, r.ids.end()) << "view " << k << ": point " << point_label(p.id) << " is not on the target";
      const auto& t = r.truth[it - r.ids.begin()];
      bool specked = false;  // a speck on the dot itself shifts its centre (the calibration's robust loss handles that)
      for (const auto& sp : o.specks) specked |= (sp.center_px - t.ellipse_center_px).norm() < t.a_px + sp.diameter_px / 2 + 3;
      if (specked) continue;
      worst = std::max(worst, (p.uv_px - t.ellipse_center_px).norm());
      EXPECT_LT((p.uv_px - t.ellipse_center_px).norm(), 0.2) << "view " << k << " point " << point_label(p.id);
      EXPECT_TRUE(cam.in_image(p.uv_px, t.a_px)) << "a dot cut by the border was used";
      ++points;
    }
  }
  std::printf("%d of %d views found (%d partly out of view), %d dots, worst centre error %.3f px, %d dots cut by the border dropped\n",
              found, views, partial, points, worst, border_dropped);
  EXPECT_GE(found, views * 3 / 4);
  EXPECT_GE(partial, 3);
  EXPECT_GT(border_dropped, 0);
}

TEST(SimDotGrid, OtherMarkerPlacesGiveTheSameFrame) {
  // The L at another place and turned the other way round on the grid: coordinates still count from its corner.
  TargetSpec spec = sim_target();
  spec.markers = MarkerLayout{{9, 7}, {5, 7}, {9, 4}};  // x arm of 4 pointing -columns, y arm of 3 pointing -rows
  const auto target = make_target(spec);
  std::mt19937 g(5);
  const vision::CameraModel cam = random_camera(g);
  int found = 0;
  for (int k = 0; k < 6; ++k) {
    const auto r = twin::render_calibration_target(spec, random_pose(g, spec, 35 * kDeg), cam, sim_optics(k));
    const TargetDetection d = target->detect(r.image);
    if (!d.found) {
      std::printf("view %d: %s\n", k, d.reason.c_str());
      continue;
    }
    ++found;
    for (const auto& p : d.points) {
      const auto it = std::find(r.ids.begin(), r.ids.end(), p.id);
      ASSERT_NE(it, r.ids.end());
      EXPECT_LT((p.uv_px - r.truth[it - r.ids.begin()].ellipse_center_px).norm(), 0.2);
    }
  }
  EXPECT_GE(found, 4);
}

// The projected-circle model against the ellipse centre taken as the dot centre, on the same simulated views: the
// latter's perspective bias shows in the calibrated camera's projection error against the truth. Dots of 10, 12 and
// 16 mm on the 20 mm pitch (12-20, 15-24 and 19-32 px across, gaps down to a third of a dot at 50 deg): until the
// dot fit kept its neighbours out of its window (vision::RefineOptions::neighbours), the larger dots' projected-circle
// fits were further from the truth than the ellipse centres (12 mm: 0.094 vs 0.036 px).
class SimCalibrationDots : public ::testing::TestWithParam<double> {};

TEST_P(SimCalibrationDots, ProjectedCirclesRemoveThePerspectiveBiasOfEllipseCentres) {
  TargetSpec spec = sim_target();
  spec.dot_diameter_m = GetParam() * 1e-3;
  spec.hole_diameter_m = spec.dot_diameter_m / 2;
  std::mt19937 g(8);
  const vision::StereoRig truth = random_rig(g);
  const SimSet set = simulate(truth, 10, g, 50 * kDeg, spec);
  const auto target = make_target(spec);
  CalibrationOptions conic, ellipse;
  conic.cross_validate = ellipse.cross_validate = false;
  ellipse.projected_circles = false;
  const CalibrationResult a = calibrate_cameras(set.views, *target, rig_cameras(truth), conic);
  const CalibrationResult b = calibrate_cameras(set.views, *target, rig_cameras(truth), ellipse);
  std::vector<Eigen::Vector2d> seen;
  for (const auto& v : set.views)
    for (const auto& p : v.cameras[0]) seen.push_back(p.uv_px);
  const double ea = compare_projections(a.rig.cameras[0].model, truth.cameras[0].model, 32, seen).rms_px;
  const double eb = compare_projections(b.rig.cameras[0].model, truth.cameras[0].model, 32, seen).rms_px;
  const Eigen::VectorXd za = (a.rig.parameter_vector() - truth.parameter_vector()).cwiseQuotient(a.stddev);
  const Eigen::VectorXd zb = (b.rig.parameter_vector() - truth.parameter_vector()).cwiseQuotient(b.stddev);
  std::printf("%.0f mm dots: projected circles: RMS %.4f px, camera 0 off the truth by %.4f px, worst |error|/sigma %.2f; "
              "ellipse centres: RMS %.4f px, off by %.4f px, worst %.2f\n",
              GetParam(), a.rms_px, ea, za.cwiseAbs().maxCoeff(), b.rms_px, eb, zb.cwiseAbs().maxCoeff());
  EXPECT_LT(a.rms_px, b.rms_px);
  EXPECT_LT(ea, 0.5 * eb);
  EXPECT_LT(za.cwiseAbs().maxCoeff(), 4.0);
  EXPECT_GT(zb.cwiseAbs().maxCoeff(), 4.0);
}

INSTANTIATE_TEST_SUITE_P(DotDiameters, SimCalibrationDots, ::testing::Values(10.0, 12.0, 16.0),
                         [](const ::testing::TestParamInfo<double>& i) { return std::to_string(static_cast<int>(i.param)) + "mm"; });

// Honest uncertainty over random rigs (each parameter inside its 2 sigma interval in 90-98 % of trials, the
// cross-validation figure within 1.5x of the halves' true difference) is run by the benchmark
// BM_CalibrationUncertainty (bench/bench_camera_calibration.cc; 100 calibrations take ~6 min, too long for a test):
// 96.0 % inside 2 sigma, cross-validation ratio median 1.09 (calibration/README.md).
