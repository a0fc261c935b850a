// Real photographs (OpenCV's stereo chessboard sample, 13 pairs, 9x6 inner corners): the Ceres stereo calibration
// against OpenCV's calibrateCamera + stereoCalibrate on the same corners, in one process.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "stiffscope/calibration/calibrate_images.hpp"

using namespace stiffscope;
using namespace stiffscope::calibration;
namespace fs = std::filesystem;

namespace {
const fs::path kDir = fs::path(STIFFSCOPE_SHARED_DIR) / "data/real/opencv-stereo-chessboard";

struct OpenCvStereo {
  double rms_fixed = 0;  // OpenCV's usual flow: calibrateCamera per camera, then stereoCalibrate (CALIB_FIX_INTRINSIC)
  double rms_joint = 0;  // stereoCalibrate refining both cameras' intrinsics too (CALIB_USE_INTRINSIC_GUESS)
  cv::Mat K[2], D[2];
};

OpenCvStereo opencv_stereo(const std::vector<CalibrationView>& views, const CalibrationTarget& target) {
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img[2];
  for (const auto& v : views) {
    if (v.cameras[0].empty() || v.cameras[1].empty()) continue;
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> a, b;
    for (size_t k = 0; k < v.cameras[0].size(); ++k) {
      EXPECT_EQ(v.cameras[0][k].id, v.cameras[1][k].id);
      const Eigen::Vector3d P = target.nominal_point_m(v.cameras[0][k].id);
      o.emplace_back(static_cast<float>(P.x()), static_cast<float>(P.y()), 0.f);
      a.emplace_back(static_cast<float>(v.cameras[0][k].uv_px.x()), static_cast<float>(v.cameras[0][k].uv_px.y()));
      b.emplace_back(static_cast<float>(v.cameras[1][k].uv_px.x()), static_cast<float>(v.cameras[1][k].uv_px.y()));
    }
    obj.push_back(o), img[0].push_back(a), img[1].push_back(b);
  }
  OpenCvStereo out;
  const cv::Size size(640, 480);
  std::vector<cv::Mat> rv, tv;
  for (int k = 0; k < 2; ++k) cv::calibrateCamera(obj, img[k], size, out.K[k], out.D[k], rv, tv);
  cv::Mat R, T, E, F;
  out.rms_fixed = cv::stereoCalibrate(obj, img[0], img[1], out.K[0], out.D[0], out.K[1], out.D[1], size, R, T, E, F,
                                      cv::CALIB_FIX_INTRINSIC);
  out.rms_joint = cv::stereoCalibrate(obj, img[0], img[1], out.K[0], out.D[0], out.K[1], out.D[1], size, R, T, E, F,
                                      cv::CALIB_USE_INTRINSIC_GUESS,
                                      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-9));
  return out;
}
}  // namespace

TEST(RealChessboard, StereoRmsAtMostOpenCvsAndIntrinsicsWithinThreeSigma) {
  if (!fs::exists(kDir)) GTEST_FAIL() << "missing real images in " << kDir;  // a missing data set is a failure, not a skip
  const TargetSpec spec = parse_target_spec("chessboard:9x6:25mm");  // the square size is not documented: 25 mm
  std::vector<vision::RigCamera> cams(2);
  cams[0].name = "left", cams[1].name = "right";
  ImageCalibrationOptions opt;
  opt.threads = 1;
  const ImageCalibration c = calibrate_images(spec, cams, {files_matching((kDir / "left*.jpg").string()), files_matching((kDir / "right*.jpg").string())}, opt);
  const CalibrationResult& r = c.result;
  for (const auto& v : r.views) EXPECT_TRUE(v.used) << v.name << ": " << v.reason;
  ASSERT_EQ(r.stddev.size(), 24) << r.covariance_error;
  const auto target = make_target(spec);
  const OpenCvStereo cv = opencv_stereo(c.views, *target);
  std::printf("stereo RMS over %d corner observations: ours %.4f px; OpenCV stereoCalibrate %.4f px (fixed intrinsics, its default), "
              "%.4f px (intrinsics refined)\n", r.observations, r.rms_px, cv.rms_fixed, cv.rms_joint);
  EXPECT_LE(r.rms_px, cv.rms_fixed);
  EXPECT_LE(r.rms_px, cv.rms_joint + 1e-4);  // the same model and corners: the same optimum
  const auto names = r.rig.parameter_names();
  for (int k = 0; k < 2; ++k)
    for (int i = 0; i < 4; ++i) {
      const double theirs = cv.K[k].at<double>(i < 2 ? i : i - 2, i < 2 ? i : 2);
      const double ours = r.rig.cameras[k].model.params[i], sd = r.stddev[r.rig.intrinsics_offset(k) + i];
      std::printf("%-14s ours %9.3f +- %.3f   OpenCV %9.3f   (%.2f sigma)\n", names[r.rig.intrinsics_offset(k) + i].c_str(), ours, sd,
                  theirs, (ours - theirs) / sd);
      EXPECT_LE(std::abs(ours - theirs), 3 * sd) << names[r.rig.intrinsics_offset(k) + i];
    }
}

// The same images with OpenCV's own sample corners (findChessboardCorners, cornerSubPix with an 11 px half-window and
// (30, 0.01) termination: the ~0.44 px of the data set's README). Some corners of the first and last columns are
// pulled by the board's edge; the robust loss reports them as outliers and keeps them from pulling the camera.
TEST(RealChessboard, OnOpenCvsSampleCornersLeastSquaresMatchesOpenCvAndTheRobustFitReportsTheEdgeCorners) {
  if (!fs::exists(kDir)) GTEST_FAIL() << "missing real images in " << kDir;
  const TargetSpec spec = parse_target_spec("chessboard:9x6:25mm");
  const auto target = make_target(spec);
  std::vector<CalibrationView> views;
  const auto left = files_matching((kDir / "left*.jpg").string()), right = files_matching((kDir / "right*.jpg").string());
  ASSERT_EQ(left.size(), right.size());
  for (size_t v = 0; v < left.size(); ++v) {
    CalibrationView view;
    view.name = left[v].filename().string();
    for (const auto& f : {left[v], right[v]}) {
      const cv::Mat g = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
      std::vector<cv::Point2f> corners;
      ASSERT_TRUE(cv::findChessboardCorners(g, cv::Size(9, 6), corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) << f;
      cv::cornerSubPix(g, corners, cv::Size(11, 11), cv::Size(-1, -1), cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, 0.01));
      // our detector's order for the same corners (its orientation rule), matched by position
      const TargetDetection ours = target->detect(g);
      ASSERT_TRUE(ours.found) << f;
      std::vector<PointObservation> pts;
      for (const auto& p : ours.points) {
        size_t best = 0;
        for (size_t k = 1; k < corners.size(); ++k)
          if (cv::norm(corners[k] - cv::Point2f(p.uv_px.x(), p.uv_px.y())) < cv::norm(corners[best] - cv::Point2f(p.uv_px.x(), p.uv_px.y()))) best = k;
        ASSERT_LT(cv::norm(corners[best] - cv::Point2f(p.uv_px.x(), p.uv_px.y())), 8.0);  // corners are >= 20 px apart
        pts.push_back({p.id, Eigen::Vector2d(corners[best].x, corners[best].y), Eigen::Matrix2d::Zero()});
      }
      view.cameras.push_back(pts);
    }
    views.push_back(view);
  }
  std::vector<vision::RigCamera> cams(2);
  cams[0].name = "left", cams[1].name = "right";
  for (auto& c : cams) c.model.width_px = 640, c.model.height_px = 480;
  CalibrationOptions plain;
  plain.huber_sigmas = 0;
  plain.max_outlier_fraction = 1;  // plain least squares over every corner, as OpenCV
  plain.cross_validate = false;
  CalibrationOptions robust;
  robust.cross_validate = false;
  const CalibrationResult ls = calibrate_cameras(views, *target, cams, plain);
  const CalibrationResult rb = calibrate_cameras(views, *target, cams, robust);
  const OpenCvStereo cv = opencv_stereo(views, *target);
  int outliers = 0;
  for (const auto& v : rb.views) outliers += static_cast<int>(v.outliers.size());
  std::printf("OpenCV's sample corners: OpenCV stereoCalibrate %.4f px (fixed intrinsics), %.4f px (refined); ours least squares "
              "%.4f px (%d observations), ours robust %.4f px with %d outliers reported (beyond 5 sigma)\n",
              cv.rms_fixed, cv.rms_joint, ls.rms_px, ls.observations, rb.rms_px, outliers);
  for (const auto& v : ls.views) EXPECT_TRUE(v.used) << v.name << ": " << v.reason;
  EXPECT_LE(ls.rms_px, cv.rms_fixed);
  EXPECT_LE(ls.rms_px, cv.rms_joint + 1e-4);
  EXPECT_GE(outliers, 5);
  EXPECT_LT(outliers, 0.05 * rb.observations);
}
