// Real photographs (Sandia DICe dot target, 14 stereo pairs, 2448 x 2048): the calibration from refined dot centres
// against OpenCV's own blob centres (SimpleBlobDetector) + calibrateCamera/stereoCalibrate on the same images; and the
// target-point refinement (each dot's position on the print estimated), judged on held-out views.
#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>

#include "stiffscope/calibration/calibrate_images.hpp"
#include "stiffscope/vision/image_io.hpp"

using namespace stiffscope;
using namespace stiffscope::calibration;
namespace fs = std::filesystem;

namespace {
const fs::path kDiceDir = fs::path(STIFFSCOPE_SHARED_DIR) / "data/real/dice-calb-sys2";

std::vector<vision::RigCamera> two_cameras() {
  std::vector<vision::RigCamera> cams(2);
  cams[0].name = "left", cams[1].name = "right";
  return cams;
}

// The calibration of all 14 pairs, shared by the tests of this file (detection is the slow part).
const ImageCalibration& dice() {
  static const ImageCalibration c = [] {
    ImageCalibrationOptions opt;
    opt.threads = 1;
    return calibrate_images(parse_target_spec("dots:10x8:3.5mm:donut"), two_cameras(),
                            {files_matching((kDiceDir / "*_0.jpeg").string()), files_matching((kDiceDir / "*_1.jpeg").string())}, opt);
  }();
  return c;
}

// Views with only the given pairs (the others emptied, so unused).
std::vector<CalibrationView> subset(const std::vector<CalibrationView>& all, int parity) {
  std::vector<CalibrationView> out = all;
  for (size_t v = 0; v < out.size(); ++v)
    if (static_cast<int>(v % 2) != parity)
      for (auto& c : out[v].cameras) c.clear();
  return out;
}

double mean_finite(const std::vector<double>& x) {
  double s = 0;
  int n = 0;
  for (double v : x)
    if (std::isfinite(v)) s += v * v, ++n;
  return std::sqrt(s / std::max(1, n));
}
}  // namespace

TEST(RealDice, StereoRmsBelowOpenCvBlobCentresWithEveryPairAccountedFor) {
  if (!fs::exists(kDiceDir)) GTEST_FAIL() << "missing real images in " << kDiceDir;  // a missing data set is a failure, not a skip
  const ImageCalibration& c = dice();
  const CalibrationResult& r = c.result;
  ASSERT_EQ(r.views.size(), 14u);
  for (const auto& v : r.views) EXPECT_TRUE(v.used || !v.reason.empty()) << v.name;
  int used = 0;
  for (const auto& v : r.views) used += v.used;
  EXPECT_EQ(used, 14);
  // OpenCV's blob centres for the same dots (matched to our labels within 5 px), then OpenCV's calibration.
  cv::SimpleBlobDetector::Params p;
  p.minArea = 2000;
  p.maxArea = 30000;
  const auto sbd = cv::SimpleBlobDetector::create(p);
  const auto target = make_target(c.target);
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img[2];
  int matched = 0, ours_total = 0;
  for (size_t v = 0; v < c.views.size(); ++v) {
    std::vector<cv::KeyPoint> kp[2];
    for (int k = 0; k < 2; ++k) sbd->detect(vision::load_grey_image(c.files[v][k]), kp[k]);
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> a, b;
    for (const auto& p0 : c.views[v].cameras[0]) {
      const PointObservation* p1 = nullptr;
      for (const auto& q : c.views[v].cameras[1])
        if (q.id == p0.id) p1 = &q;
      if (!p1) continue;
      ++ours_total;
      cv::Point2f m[2];
      bool ok = true;
      for (int k = 0; k < 2; ++k) {
        const Eigen::Vector2d uv = k == 0 ? p0.uv_px : p1->uv_px;
        double best = 5;
        ok = ok && [&] {
          bool f = false;
          for (const auto& kpt : kp[k])
            if (cv::norm(kpt.pt - cv::Point2f(uv.x(), uv.y())) < best) best = cv::norm(kpt.pt - cv::Point2f(uv.x(), uv.y())), m[k] = kpt.pt, f = true;
          return f;
        }();
      }
      if (!ok) continue;
      const Eigen::Vector3d P = target->nominal_point_m(p0.id);
      o.emplace_back(static_cast<float>(P.x()), static_cast<float>(P.y()), 0.f);
      a.push_back(m[0]), b.push_back(m[1]);
      ++matched;
    }
    obj.push_back(o), img[0].push_back(a), img[1].push_back(b);
  }
  EXPECT_GT(matched, 0.9 * ours_total);
  const cv::Size size(2448, 2048);
  cv::Mat K[2], D[2], R, T, E, F;
  std::vector<cv::Mat> rv, tv;
  for (int k = 0; k < 2; ++k) cv::calibrateCamera(obj, img[k], size, K[k], D[k], rv, tv);
  const double cv_fixed = cv::stereoCalibrate(obj, img[0], img[1], K[0], D[0], K[1], D[1], size, R, T, E, F, cv::CALIB_FIX_INTRINSIC);
  const double cv_joint = cv::stereoCalibrate(obj, img[0], img[1], K[0], D[0], K[1], D[1], size, R, T, E, F, cv::CALIB_USE_INTRINSIC_GUESS,
                                              cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-9));
  std::printf("DICe, 14 pairs: ours %.4f px over %d observations (dot diameter %.3f mm estimated, floor %.3f px); OpenCV's blob "
              "centres of %d of the same dots: stereoCalibrate %.4f px (fixed intrinsics), %.4f px (refined)\n",
              r.rms_px, r.observations, c.target.dot_diameter_m * 1e3, r.floor_px, matched, cv_fixed, cv_joint);
  EXPECT_LT(r.rms_px, cv_fixed);
  EXPECT_LT(r.rms_px, cv_joint);
  EXPECT_NEAR(c.target.dot_diameter_m, 1.5e-3, 0.15e-3);  // DICe's README: "about 1.5 mm"
}

// Each dot's position on the print estimated (gauge: no net translation, rotation or scale), from one half of the
// pairs; judged on the other half, whose target poses are fitted with the cameras held fixed.
TEST(RealDice, TargetPointRefinementLowersTheHeldOutRmsAndRepeatsAcrossHalves) {
  if (!fs::exists(kDiceDir)) GTEST_FAIL() << "missing real images in " << kDiceDir;
  const ImageCalibration& c = dice();
  const auto target = make_target(c.target);
  CalibrationOptions nominal;
  nominal.cross_validate = false;
  nominal.covariance = false;
  CalibrationOptions refine = nominal;
  refine.refine_target = true;
  refine.covariance = true;
  std::map<int, Eigen::Vector2d> offsets[2];
  double held_nominal = 0, held_refined = 0, in_nominal = 0, in_refined = 0;
  for (int half = 0; half < 2; ++half) {
    const auto train = subset(c.views, half), test = subset(c.views, 1 - half);
    const CalibrationResult a = calibrate_cameras(train, *target, two_cameras(), nominal);
    const CalibrationResult b = calibrate_cameras(train, *target, two_cameras(), refine);
    const double hn = mean_finite(held_out_rms_px(a, test, *target, nominal, false));
    const double hr = mean_finite(held_out_rms_px(b, test, *target, refine, true));
    std::printf("half %d: in-sample %.4f -> %.4f px; held-out %.4f -> %.4f px; print errors %.2f um RMS (max %.2f um) over %zu dots\n",
                half, a.rms_px, b.rms_px, hn, hr, b.print_error_rms_m * 1e6, b.print_error_max_m * 1e6, b.target_points.size());
    held_nominal += hn / 2, held_refined += hr / 2, in_nominal += a.rms_px / 2, in_refined += b.rms_px / 2;
    EXPECT_GT(b.target_points.size(), 60u);
    for (const auto& t : b.target_points) {
      offsets[half][t.id] = t.offset_m.head<2>();
      EXPECT_GT(t.sigma_m.x(), 0);
    }
  }
  // The two halves' estimates of the same dots agree (real print errors, not noise fitted twice).
  double sab = 0, saa = 0, sbb = 0;
  int n = 0;
  for (const auto& [id, a] : offsets[0]) {
    if (!offsets[1].count(id)) continue;
    const Eigen::Vector2d& b = offsets[1].at(id);
    sab += a.dot(b), saa += a.squaredNorm(), sbb += b.squaredNorm(), ++n;
  }
  const double corr = sab / std::sqrt(saa * sbb);
  std::printf("held-out RMS: nominal target %.4f px, refined %.4f px (in-sample %.4f -> %.4f); the halves' print errors of %d "
              "common dots correlate at %.2f\n", held_nominal, held_refined, in_nominal, in_refined, n, corr);
  EXPECT_LT(held_refined, 0.95 * held_nominal);
  EXPECT_GT(corr, 0.5);
}
