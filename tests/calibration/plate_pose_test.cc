// The plate's pose from both cameras and the displacement between two poses: the prediction against the renderer's
// conic fit, the covariance against Monte Carlo (pixel noise and the rig's calibration error), the geometry against
// closed forms, and refusals.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "plate_study.hpp"
#include "stiffscope/calibration/plate_pose.hpp"
#include "stiffscope/calibration/stereo_track.hpp"
#include "stiffscope/twin/sim_camera.hpp"

#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

using namespace stiffscope;
using namespace stiffscope::calibration;
using stiffscope_test::centre_node_m;

namespace {

const vision::Target& target() {
  static const vision::Target t = vision::hiphad_four_circle_target();
  return t;
}

// rig_from_plate at a wrist position and platform rotation (device frame) of the twin's rig.
vision::Rigid3 plate_in_rig(const vision::StereoRig& rig, const Eigen::Vector3d& wrist_m, const Eigen::Vector3d& rot = Eigen::Vector3d::Zero()) {
  return rig.device->device_from_rig.inverse() * vision::device_from_plate(*rig.plate, wrist_m, rot);
}

// Detections without images: the predicted ellipse centres of `truth` (the rig that made the "images"), plus Gaussian
// noise of the given per-circle covariance, which the detections report.
std::vector<vision::Detection> synthetic_detections(const vision::StereoRig& truth, const vision::Rigid3& rig_from_plate,
                                                     const Eigen::Matrix2d& cov, std::mt19937_64& g) {
  std::normal_distribution<double> N(0, 1);
  const Eigen::Matrix2d L = cov.llt().matrixL();
  std::vector<vision::Detection> out;
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    vision::Detection d;
    d.ok = true;
    for (const auto& circ : target().circles) {
      vision::DetectedCircle dc;
      dc.id = circ.id;
      dc.nominal_diameter_m = circ.diameter_m;
      dc.fit.ok = true;
      dc.fit.ellipse.center_px = predicted_ellipse_center_px(truth, static_cast<int>(c), rig_from_plate, circ, 48) +
                                 L * Eigen::Vector2d(N(g), N(g));
      dc.fit.center_cov_px2 = cov;
      d.circles.push_back(dc);
    }
    out.push_back(d);
  }
  return out;
}

// Local-coordinate error (d_rot, d_t) of an estimated pose against the truth.
Vector6d pose_error(const vision::Rigid3& est, const vision::Rigid3& truth) {
  Vector6d e;
  e << vision::Rigid3{est.R * truth.R.transpose(), Eigen::Vector3d::Zero()}.rotation_vector(), est.t_m - truth.t_m;
  return e;
}

double whitened_sq(const Vector6d& e, const Matrix6d& cov) { return cov.llt().matrixL().solve(e).squaredNorm(); }

// A plausible calibration covariance for the twin's pair (diagonal): focal lengths and principal points 0.5 px,
// k1 3e-4, k2 2e-3, p1 p2 3e-5, k3 1e-3; camera 1's pose 30 urad and 30 um.
Eigen::MatrixXd calibration_covariance(const vision::StereoRig& rig) {
  Eigen::VectorXd sd(rig.parameter_count());
  for (size_t c = 0; c < rig.cameras.size(); ++c)
    sd.segment<9>(rig.intrinsics_offset(static_cast<int>(c))) << 0.5, 0.5, 0.5, 0.5, 3e-4, 2e-3, 3e-5, 3e-5, 1e-3;
  sd.tail<6>() << 30e-6, 30e-6, 30e-6, 30e-6, 30e-6, 30e-6;
  return sd.cwiseAbs2().asDiagonal();
}

vision::StereoRig perturbed(const vision::StereoRig& rig, const Eigen::MatrixXd& cov, std::mt19937_64& g) {
  std::normal_distribution<double> N(0, 1);
  Eigen::VectorXd z(cov.rows());
  for (int i = 0; i < z.size(); ++i) z[i] = N(g);
  vision::StereoRig out = rig;
  out.set_parameter_vector(rig.parameter_vector() + Eigen::MatrixXd(cov.llt().matrixL()) * z);
  out.covariance = cov;
  return out;
}

}  // namespace

// The prediction is the centre of the projected rim's ellipse (what the detector measures), through the rig's lens
// model: it equals the renderer's 720-point conic fit, and differs from the projection of the circle's centre.
TEST(PlatePose, PredictedEllipseCentreEqualsTheRenderersConicFit) {
  const vision::StereoRig rig = vision::load_default_sim_rig();
  double worst = 0, offset = 0;
  for (const Eigen::Vector3d& w : {centre_node_m(), Eigen::Vector3d(0.16, 0.16, 0.16), Eigen::Vector3d(0.28, 0.16, 0.28),
                                   Eigen::Vector3d(0.16, 0.28, 0.28)}) {
    const vision::Rigid3 rp = plate_in_rig(rig, w, {0.02, -0.03, 0.01});
    for (int c = 0; c < 2; ++c) {
      const vision::Rigid3 cp = rig.cameras[c].cam_from_rig * rp;
      const auto truth = twin::project_truth(target(), cp, rig.cameras[c].model);
      for (const auto& circ : target().circles) {
        const Eigen::Vector2d p = predicted_ellipse_center_px(rig, c, rp, circ);
        worst = std::max(worst, (p - truth[circ.id].ellipse_center_px).norm());
        offset = std::max(offset, (p - truth[circ.id].center_px).norm());
      }
    }
  }
  std::printf("predicted vs rendered ellipse centre: worst %.2e px; the perspective offset it models: up to %.4f px\n", worst, offset);
  EXPECT_LT(worst, 2e-5);
  EXPECT_GT(offset, 0.005);
}

// Monte Carlo without images: pixel noise of known covariance on both cameras' centres, 400 poses. The estimate is
// unbiased, its pixel covariance matches the scatter, and it reaches the Cramer-Rao bound (it is that bound).
TEST(PlatePose, CovarianceFromThePixelsMatchesMonteCarlo) {
  const vision::StereoRig rig = vision::load_default_sim_rig();
  std::mt19937_64 g(11);
  Eigen::Matrix2d cov;
  cov << 9e-6, 2e-6, 2e-6, 1.2e-5;  // ~0.003 px per axis, correlated
  const vision::Rigid3 truth = plate_in_rig(rig, centre_node_m(), {0.01, 0.0, -0.02});
  double z2 = 0;
  Vector6d mean = Vector6d::Zero();
  const int n = 400;
  for (int k = 0; k < n; ++k) {
    const PlatePose p = estimate_plate_pose(rig, target(), synthetic_detections(rig, truth, cov, g));
    const Vector6d e = pose_error(p.rig_from_plate, truth);
    z2 += whitened_sq(e, p.covariance_pixels);
    mean += e / n;
    EXPECT_EQ(p.cameras.size(), 2u);
  }
  const double sd = std::sqrt(z2 / (6 * n));  // sd of the whitened components: 1 +- 0.02
  std::printf("pose from pixels: normalised sd %.3f over %d poses\n", sd, n);
  EXPECT_GT(sd, 0.93);
  EXPECT_LT(sd, 1.07);
  // Unbiased: the mean error is within 4 standard errors in every component.
  const PlatePose p0 = estimate_plate_pose(rig, target(), synthetic_detections(rig, truth, cov, g));
  for (int i = 0; i < 6; ++i) EXPECT_LT(std::abs(mean[i]), 4 * std::sqrt(p0.covariance_pixels(i, i) / n)) << i;
}

// The rig's calibration error: each trial processes with a rig drawn from its covariance. The pose's error then
// follows the full covariance; the displacement between two poses measured with the same (wrong) rig follows its
// covariance too, which is much smaller than if the poses' rig errors were independent (the shared error cancels).
TEST(PlatePose, CalibrationCovarianceAndItsCancellationInTheDisplacement) {
  const vision::StereoRig truth_rig = vision::load_default_sim_rig();
  const Eigen::MatrixXd rig_cov = calibration_covariance(truth_rig);
  std::mt19937_64 g(12);
  Eigen::Matrix2d cov = Eigen::Matrix2d::Identity() * 1e-6;  // 0.001 px: the rig's error dominates
  const Eigen::Vector3d move(2.5e-3, -1.5e-3, 1.8e-3), rot(4e-4, -3e-4, 2e-4);
  const vision::Rigid3 tb = plate_in_rig(truth_rig, centre_node_m()), ta = plate_in_rig(truth_rig, centre_node_m() + move, rot);
  const Eigen::Vector3d true_t = ta.t_m - tb.t_m;
  const Eigen::Vector3d true_r = vision::Rigid3{ta.R * tb.R.transpose(), Eigen::Vector3d::Zero()}.rotation_vector();
  double zp = 0, zd = 0, zd_indep = 0, frac_rig = 0;
  const int n = 250;
  for (int k = 0; k < n; ++k) {
    const vision::StereoRig rig = perturbed(truth_rig, rig_cov, g);
    PlatePose pb = estimate_plate_pose(rig, target(), synthetic_detections(truth_rig, tb, cov, g));
    PlatePose pa = estimate_plate_pose(rig, target(), synthetic_detections(truth_rig, ta, cov, g));
    pb.capture = 0, pa.capture = 1;
    zp += whitened_sq(pose_error(pb.rig_from_plate, tb), pb.covariance);
    const PlateDisplacement d = plate_displacement(rig, pb, pa);
    Vector6d e;
    e << d.plate.translation_m - true_t, d.plate.rotation_rad - true_r;
    zd += whitened_sq(e, d.plate.covariance);
    // As if the two poses' errors were independent: each pose's full covariance through its Jacobian.
    const Matrix6d indep = d.plate.jacobian_before * pb.covariance * d.plate.jacobian_before.transpose() +
                           d.plate.jacobian_after * pa.covariance * d.plate.jacobian_after.transpose();
    zd_indep += whitened_sq(e, indep);
    frac_rig += (d.plate.covariance - d.plate.covariance_pixels).trace() / d.plate.covariance.trace() / n;
  }
  const double sd_pose = std::sqrt(zp / (6 * n)), sd_disp = std::sqrt(zd / (6 * n)), sd_indep = std::sqrt(zd_indep / (6 * n));
  std::printf("with the rig drawn from its covariance: pose normalised sd %.3f, displacement %.3f (as if independent: %.3f); "
              "the rig's share of the displacement's variance %.2f\n", sd_pose, sd_disp, sd_indep, frac_rig);
  EXPECT_GT(sd_pose, 0.9);
  EXPECT_LT(sd_pose, 1.1);
  EXPECT_GT(sd_disp, 0.9);
  EXPECT_LT(sd_disp, 1.1);
  EXPECT_LT(sd_indep, 0.5);  // treating the shared calibration error as independent would overstate the uncertainty
  EXPECT_GT(frac_rig, 0.2);  // the test exercises the rig's part
}

// Geometry against closed forms, noise-free: the plate origin's translation, the rotation vector of R_a R_b^T, and at
// W_r (device axes) exactly the wrist's commanded move and the platform's rotation.
TEST(PlateDisplacement, TranslationRotationAndWristAgainstTheCommandedMotion) {
  const vision::StereoRig rig = vision::load_default_sim_rig();
  std::mt19937_64 g(3);
  const Eigen::Matrix2d tiny = Eigen::Matrix2d::Identity() * 1e-16;
  const Eigen::Vector3d node(0.25, 0.19, 0.23), move(1.2e-3, -0.7e-3, 2.9e-3), rot(2e-3, -1e-3, 1.5e-3);
  const vision::Rigid3 tb = plate_in_rig(rig, node), ta = plate_in_rig(rig, node + move, rot);
  const PlateDisplacement d = plate_displacement(rig, estimate_plate_pose(rig, target(), synthetic_detections(rig, tb, tiny, g)),
                                                 estimate_plate_pose(rig, target(), synthetic_detections(rig, ta, tiny, g)));
  EXPECT_LT((d.plate.translation_m - (ta.t_m - tb.t_m)).norm(), 1e-9);
  EXPECT_LT((d.plate.point_m - tb.t_m).norm(), 1e-9);
  ASSERT_TRUE(d.wrist.has_value());
  EXPECT_LT((d.wrist->translation_m - move).norm(), 1e-9);
  EXPECT_LT((d.wrist->rotation_rad - rot).norm(), 1e-9);
  EXPECT_LT((d.wrist->point_m - node).norm(), 1e-9);
  const Eigen::Matrix3d Rdr = rig.device->device_from_rig.R;
  EXPECT_LT((Rdr * d.plate.rotation_rad - rot).norm(), 1e-9);
  // Without the device axes there is no wrist displacement.
  vision::StereoRig no_device = rig;
  no_device.device.reset();
  const PlateDisplacement d2 = plate_displacement(no_device, estimate_plate_pose(no_device, target(), synthetic_detections(rig, tb, tiny, g)),
                                                  estimate_plate_pose(no_device, target(), synthetic_detections(rig, ta, tiny, g)));
  EXPECT_FALSE(d2.wrist.has_value());
}

// The device axes' covariance enters the wrist displacement: Monte Carlo over device_from_rig drawn from it (exact
// pixels) against the propagated covariance.
TEST(PlateDisplacement, DeviceAxesCovarianceReachesTheWrist) {
  const vision::StereoRig truth = vision::load_default_sim_rig();
  std::mt19937_64 g(4);
  std::normal_distribution<double> N(0, 1);
  const Eigen::Matrix2d tiny = Eigen::Matrix2d::Identity() * 1e-16, cov = Eigen::Matrix2d::Identity() * 1e-6;
  const Eigen::Vector3d move(3e-3, 1e-3, -2e-3), rot(1e-3, 0, 0);
  const vision::Rigid3 tb = plate_in_rig(truth, centre_node_m()), ta = plate_in_rig(truth, centre_node_m() + move, rot);
  Matrix6d dev_cov = Matrix6d::Zero();
  dev_cov.diagonal() << 1e-7, 3e-7, 2e-7, 1e-8, 1e-8, 1e-8;  // 0.3-0.55 mrad in the axes' directions, 0.1 mm in the origin
  double z2 = 0;
  const int n = 200;
  for (int k = 0; k < n; ++k) {
    vision::StereoRig rig = truth;
    Vector6d z;
    for (int i = 0; i < 6; ++i) z[i] = N(g);
    const Vector6d dv = Matrix6d(dev_cov.llt().matrixL()) * z;
    rig.device->device_from_rig = vision::Rigid3::from_rotation_vector(truth.device->device_from_rig.rotation_vector() + dv.head<3>(),
                                                                       truth.device->device_from_rig.t_m + dv.tail<3>());
    rig.device->covariance = dev_cov;
    if (k == 0) {  // the formula for any axes, exact pixels: the true rig-frame motion seen through the drawn axes
      const PlateDisplacement d = plate_displacement(rig, estimate_plate_pose(rig, target(), synthetic_detections(truth, tb, tiny, g)),
                                                     estimate_plate_pose(rig, target(), synthetic_detections(truth, ta, tiny, g)));
      const Eigen::Matrix3d R = rig.device->device_from_rig.R;
      const Eigen::Vector3d r_rig = R.transpose() * rig.plate->wrist_from_plate_m;
      const Eigen::Matrix3d Q = ta.R * tb.R.transpose();
      EXPECT_LT((d.wrist->translation_m - R * (ta.t_m - tb.t_m + (Q - Eigen::Matrix3d::Identity()) * r_rig)).norm(), 1e-9);
      EXPECT_LT((d.wrist->rotation_rad - R * vision::Rigid3{Q, Eigen::Vector3d::Zero()}.rotation_vector()).norm(), 1e-9);
    }
    const PlateDisplacement d = plate_displacement(rig, estimate_plate_pose(rig, target(), synthetic_detections(truth, tb, cov, g)),
                                                   estimate_plate_pose(rig, target(), synthetic_detections(truth, ta, cov, g)));
    // Against the commanded motion: the error is what the axes' error (and the pixels) make of it.
    Vector6d e_cmd;
    e_cmd << d.wrist->translation_m - move, d.wrist->rotation_rad - rot;
    z2 += whitened_sq(e_cmd, d.wrist->covariance);
  }
  const double sd = std::sqrt(z2 / (6 * n));
  std::printf("device axes drawn from their covariance: wrist displacement normalised sd %.3f\n", sd);
  EXPECT_GT(sd, 0.85);
  EXPECT_LT(sd, 1.15);
}

// Two loads against one reference capture: their cross-covariance (shared reference pixels and rig) matches Monte
// Carlo, and cross_covariance(a, a) is a's own covariance.
TEST(PlateDisplacement, CrossCovarianceOfTwoLoadsSharingAReference) {
  const vision::StereoRig truth = vision::load_default_sim_rig();
  const Eigen::MatrixXd rig_cov = calibration_covariance(truth) * 0.05;
  std::mt19937_64 g(5);
  const Eigen::Matrix2d cov = Eigen::Matrix2d::Identity() * 1e-5;
  const vision::Rigid3 t0 = plate_in_rig(truth, centre_node_m()), t1 = plate_in_rig(truth, centre_node_m() + Eigen::Vector3d(2e-3, 0, 0)),
                       t2 = plate_in_rig(truth, centre_node_m() + Eigen::Vector3d(0, 0, -2e-3), {0, 5e-4, 0});
  const int n = 300;
  std::vector<Vector6d> e1, e2;
  Matrix6d predicted = Matrix6d::Zero();
  for (int k = 0; k < n; ++k) {
    const vision::StereoRig rig = perturbed(truth, rig_cov, g);
    PlatePose p0 = estimate_plate_pose(rig, target(), synthetic_detections(truth, t0, cov, g));
    PlatePose p1 = estimate_plate_pose(rig, target(), synthetic_detections(truth, t1, cov, g));
    PlatePose p2 = estimate_plate_pose(rig, target(), synthetic_detections(truth, t2, cov, g));
    p0.capture = 0, p1.capture = 1, p2.capture = 2;
    const PlateDisplacement d1 = plate_displacement(rig, p0, p1), d2 = plate_displacement(rig, p0, p2);
    if (k == 0) {
      const Matrix6d self = cross_covariance(rig, d1.wrist.value(), d1.wrist.value());
      EXPECT_LT((self - d1.wrist->covariance).norm(), 1e-9 * d1.wrist->covariance.norm());
    }
    predicted += cross_covariance(rig, d1.wrist.value(), d2.wrist.value()) / n;
    e1.push_back(d1.wrist->vector());
    e2.push_back(d2.wrist->vector());
  }
  Vector6d m1 = Vector6d::Zero(), m2 = Vector6d::Zero();
  for (int k = 0; k < n; ++k) m1 += e1[k] / n, m2 += e2[k] / n;
  Matrix6d mc = Matrix6d::Zero();
  for (int k = 0; k < n; ++k) mc += (e1[k] - m1) * (e2[k] - m2).transpose() / (n - 1);
  // Compare in correlation units: cross-covariance / (sd1 sd2) per element, Monte Carlo standard error ~ 1/sqrt(n).
  Vector6d s1 = Vector6d::Zero(), s2 = Vector6d::Zero();
  for (int k = 0; k < n; ++k) s1 += (e1[k] - m1).cwiseAbs2() / (n - 1), s2 += (e2[k] - m2).cwiseAbs2() / (n - 1);
  s1 = s1.cwiseSqrt(), s2 = s2.cwiseSqrt();
  double worst = 0, largest = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) {
      worst = std::max(worst, std::abs(mc(i, j) - predicted(i, j)) / (s1[i] * s2[j]));
      largest = std::max(largest, std::abs(predicted(i, j)) / (s1[i] * s2[j]));
    }
  std::printf("cross-covariance of two loads sharing a reference: largest correlation %.2f, worst miss %.3f\n", largest, worst);
  EXPECT_GT(largest, 0.3);           // they are strongly correlated
  EXPECT_LT(worst, 4 / std::sqrt(n));  // and the prediction matches
}

TEST(PlatePose, RefusesTooFewCamerasAndPosesFromAnotherRig) {
  const vision::StereoRig rig = vision::load_default_sim_rig();
  std::mt19937_64 g(6);
  const Eigen::Matrix2d cov = Eigen::Matrix2d::Identity() * 1e-5;
  const vision::Rigid3 tb = plate_in_rig(rig, centre_node_m());
  auto dets = synthetic_detections(rig, tb, cov, g);
  auto message = [&](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  auto one = dets;
  one[1].ok = false;
  EXPECT_NE(message([&] { estimate_plate_pose(rig, target(), one); }).find("at least two cameras"), std::string::npos);
  EXPECT_NE(message([&] { estimate_plate_pose(rig, target(), {dets[0]}); }).find("one detection per camera"), std::string::npos);
  // A pose from a rig with another calibration (camera 1's focal length differs) is not compared with this rig's.
  vision::StereoRig other = rig;
  other.cameras[1].model.params[0] += 1.0;
  const PlatePose pb = estimate_plate_pose(rig, target(), dets);
  const PlatePose pa = estimate_plate_pose(other, target(), synthetic_detections(rig, tb, cov, g));
  EXPECT_NE(message([&] { plate_displacement(rig, pb, pa); }).find("different rigs"), std::string::npos);
  EXPECT_EQ(message([&] { plate_displacement(other, pa, pa); }), "");
  EXPECT_NE(message([&] { plate_displacement(rig, pa, pa); }).find("another rig"), std::string::npos);
  EXPECT_NE(rig_fingerprint(rig), rig_fingerprint(other));
}

// From image files (what a session's processing calls per capture): the rendered pose within its uncertainty, and
// a capture with the wrong number of images refused.
TEST(MeasureCapture, FromImageFilesGivesTheRenderedPose) {
  const vision::StereoRig rig = vision::load_default_sim_rig();
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("stiffscope_measure_capture_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const vision::Rigid3 truth = plate_in_rig(rig, {0.23, 0.21, 0.215}, {1e-3, 0, -1e-3});
  std::vector<std::filesystem::path> files;
  for (int c = 0; c < 2; ++c) {
    const auto r = twin::render(target(), rig.cameras[c].cam_from_rig * truth, rig.cameras[c].model,
                                       stiffscope_test::study_render_options(40 + c));
    files.push_back(dir / (rig.cameras[c].name + ".png"));
    ASSERT_TRUE(cv::imwrite(files.back().string(), r.image));
  }
  const CaptureMeasurement m = measure_capture(rig, target(), files, 7);
  EXPECT_EQ(m.pose.capture, 7);
  ASSERT_EQ(m.detections.size(), 2u);
  const Vector6d e = pose_error(m.pose.rig_from_plate, truth);
  EXPECT_LT(std::sqrt(whitened_sq(e, m.pose.covariance) / 6), 3.0) << e.transpose();
  EXPECT_LT(m.pose.chi2 / m.pose.dof, 3.0);
  try {
    measure_capture(rig, target(), {files[0]}, 0);
    ADD_FAILURE() << "one image for a two-camera rig was accepted";
  } catch (const std::runtime_error& err) {
    EXPECT_NE(std::string(err.what()).find("one per camera"), std::string::npos) << err.what();
  }
  std::filesystem::remove_all(dir);
}
