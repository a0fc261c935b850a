// The four-circle detector against the simulated camera's ground truth.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <opencv2/features2d.hpp>
#include <random>

#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/detector.hpp"

using namespace stiffscope;
using namespace stiffscope::twin;

namespace {
constexpr double kDegOnSim = M_PI / 180;

// A random pose of the plate: 300-400 mm away, tilted by up to 20 deg, any in-plane rotation, anywhere in view.
Pose random_pose(const vision::Target& t, std::mt19937& g) {
  std::uniform_real_distribution<double> U(0, 1);
  const double tilt = 20 * kDegOnSim * std::sqrt(U(g)), az = 2 * M_PI * U(g);
  return make_pose(t, 0.30 + 0.10 * U(g), tilt * std::cos(az), tilt * std::sin(az), M_PI * (2 * U(g) - 1),
                   0.035 * (2 * U(g) - 1), 0.022 * (2 * U(g) - 1));
}

// The reference condition: contrast 200 DN, read noise 2 DN, blur sigma 1 px, 8-bit.
RenderOptions reference_options(uint64_t seed) {
  RenderOptions o;
  o.contrast_dn8 = 200;
  o.read_noise_dn8 = 2;
  o.blur_sigma_px = 1;
  o.bits = 8;
  o.illumination_gradient = {0.08, -0.05};
  o.seed = seed;
  return o;
}

// OpenCV's SimpleBlobDetector centres matched to the truth (nearest within 3 px); NaN if one is missing.
std::vector<Eigen::Vector2d> simple_blob_centres(const cv::Mat& img, const std::vector<CircleTruth>& truth) {
  cv::SimpleBlobDetector::Params p;
  p.minArea = 200;
  p.maxArea = 5000;
  p.filterByInertia = false;
  p.filterByConvexity = false;
  auto sbd = cv::SimpleBlobDetector::create(p);
  std::vector<cv::KeyPoint> kp;
  sbd->detect(img, kp);
  std::vector<Eigen::Vector2d> out;
  for (const auto& t : truth) {
    Eigen::Vector2d best(NAN, NAN);
    for (const auto& k : kp)
      if ((Eigen::Vector2d(k.pt.x, k.pt.y) - t.ellipse_center_px).norm() < 3) best = {k.pt.x, k.pt.y};
    out.push_back(best);
  }
  return out;
}
}  // namespace

TEST(DetectorOnSim, AccuracyAndCovarianceHonestyOver200RandomPoses) {
  const auto tgt = vision::hiphad_four_circle_target();
  const CameraModel cam = vision::genie_c1600_16mm();
  std::mt19937 g(2024);
  double se = 0, se_proj = 0, sbd_se = 0, t_ours = 0, t_sbd = 0;
  int n = 0, sbd_n = 0, sbd_missing = 0;
  std::vector<double> z;  // whitened error components
  Eigen::Vector2d bias = Eigen::Vector2d::Zero();
  double max_err = 0;
  for (int k = 0; k < 200; ++k) {
    const Pose pose = random_pose(tgt, g);
    const Rendered r = render(tgt, pose, cam, reference_options(1000 + k));
    const auto t0 = std::chrono::steady_clock::now();
    const vision::Detection d = vision::detect_target(r.image, tgt);
    t_ours += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(d.ok) << "pose " << k << ": " << d.error;
    for (int i = 0; i < 4; ++i) {
      ASSERT_EQ(d.circles[i].id, i);
      const Eigen::Vector2d e = d.circles[i].fit.ellipse.center_px - r.truth[i].ellipse_center_px;
      se += e.squaredNorm();
      se_proj += (d.circles[i].fit.ellipse.center_px - r.truth[i].center_px).squaredNorm();
      bias += e;
      max_err = std::max(max_err, e.norm());
      ++n;
      const Eigen::Matrix2d L = d.circles[i].fit.center_cov_px2.llt().matrixL();
      const Eigen::Vector2d w = L.triangularView<Eigen::Lower>().solve(e);
      z.push_back(w.x());
      z.push_back(w.y());
    }
    if (k < 40) {  // side by side with OpenCV's SimpleBlobDetector on the same images
      const auto t1 = std::chrono::steady_clock::now();
      const auto c = simple_blob_centres(r.image, r.truth);
      t_sbd += std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
      for (int i = 0; i < 4; ++i) {
        if (!c[i].allFinite()) {
          ++sbd_missing;
          continue;
        }
        sbd_se += (c[i] - r.truth[i].ellipse_center_px).squaredNorm();
        ++sbd_n;
      }
    }
  }
  const double rms = std::sqrt(se / n);
  double zs = 0;
  for (double v : z) zs += v * v;
  const double zsd = std::sqrt(zs / z.size());
  const double sbd_rms = std::sqrt(sbd_se / std::max(sbd_n, 1));
  std::printf("centre error vs projected-ellipse centre over %d circles: RMS %.5f px (radial), per axis %.5f px, "
              "max %.4f px, bias (%.5f, %.5f) px\n", n, rms, rms / std::sqrt(2.0), max_err, bias.x() / n, bias.y() / n);
  std::printf("vs the true projection of the centres (perspective offset not removed): RMS %.4f px\n", std::sqrt(se_proj / n));
  std::printf("normalised error sd %.3f (%zu components)\n", zsd, z.size());
  std::printf("SimpleBlobDetector on the first 40 images: RMS %.4f px (%d found, %d missed), %.1f ms/image; ours %.2f ms/image\n",
              sbd_rms, sbd_n, sbd_missing, t_sbd / 40 * 1e3, t_ours / 200 * 1e3);
  EXPECT_LE(rms, 0.005);
  EXPECT_GE(zsd, 0.8);
  EXPECT_LE(zsd, 1.25);
  EXPECT_LT((bias / n).norm(), 0.001);
  EXPECT_GT(sbd_rms, 2 * rms);  // the reason for the sub-pixel refinement
}

// Shot noise (full well 10 000 e-, the renderer's gain 10000/255 e-/DN): the refinement estimates the noise model
// var(I) = a + b I from each dot's residuals and weights by it, with the background ring pinning the illumination
// gradient. Against the renderer's truth on 60 random poses, beside the band-only, unweighted fit on the same images.
// (The 200-pose figure, <= 0.005 px, is BM_AccuracyReport/10000 in stiffscope_bench.)
TEST(DetectorOnSim, ShotNoiseWeightedFitOverSixtyRandomPoses) {
  const auto tgt = vision::hiphad_four_circle_target();
  const CameraModel cam = vision::genie_c1600_16mm();
  vision::DetectorOptions plain;
  plain.refine.weight_by_noise = false;
  plain.refine.background_ring_min_px = plain.refine.background_ring_radii = 0;
  std::mt19937 g(77);
  double se = 0, se_plain = 0, zs = 0, a = 0, b = 0;
  int n = 0;
  for (int k = 0; k < 60; ++k) {
    RenderOptions o = reference_options(3000 + k);
    o.full_well_e = 10000;
    const Rendered r = render(tgt, random_pose(tgt, g), cam, o);
    const vision::Detection d = vision::detect_target(r.image, tgt), dp = vision::detect_target(r.image, tgt, plain);
    ASSERT_TRUE(d.ok && dp.ok) << "pose " << k << ": " << d.error << dp.error;
    for (int i = 0; i < 4; ++i) {
      const auto& f = d.circles[i].fit;
      const Eigen::Vector2d e = f.ellipse.center_px - r.truth[i].ellipse_center_px;
      se += e.squaredNorm();
      se_plain += (dp.circles[i].fit.ellipse.center_px - r.truth[i].ellipse_center_px).squaredNorm();
      zs += e.dot(f.center_cov_px2.inverse() * e);
      a += f.noise_variance_dn2, b += f.noise_variance_per_dn;
      ++n;
    }
  }
  const double rms = std::sqrt(se / n), rms_plain = std::sqrt(se_plain / n), zsd = std::sqrt(zs / (2 * n));
  const double a_true = 4 + 1.0 / 12, b_true = 255.0 / 10000;  // read noise 2 DN + quantisation; 1 / gain
  std::printf("shot noise, %d circles: RMS %.5f px (band-only unweighted fit %.5f px), normalised sd %.3f; noise model "
              "%.3f + %.5f I DN^2 (truth %.3f + %.5f I)\n", n, rms, rms_plain, zsd, a / n, b / n, a_true, b_true);
  EXPECT_LE(rms, 0.0053);
  EXPECT_LT(rms, 0.93 * rms_plain);
  EXPECT_GT(zsd, 0.85);
  EXPECT_LT(zsd, 1.15);
  EXPECT_NEAR(a / n, a_true, 0.1 * a_true);
  EXPECT_NEAR(b / n, b_true, 0.1 * b_true);
}

TEST(DetectorOnSim, DiameterRepeatabilityOverTwentyStaticFrames) {
  const auto tgt = vision::hiphad_four_circle_target();
  const CameraModel cam = vision::genie_c1600_16mm();
  const Pose pose = make_pose(tgt, 0.35, 8 * kDegOnSim, -5 * kDegOnSim, 0.2, 0.01, 0.005);
  std::vector<double> d0, d1;
  double truth0 = 0;
  for (int k = 0; k < 20; ++k) {
    const Rendered r = render(tgt, pose, cam, reference_options(500 + k));
    const auto d = vision::detect_target(r.image, tgt);
    ASSERT_TRUE(d.ok) << d.error;
    d0.push_back(d.circles[0].fit.diameter_px);
    d1.push_back(d.circles[1].fit.diameter_px);
    truth0 = r.truth[0].diameter_px;
  }
  auto stats = [](const std::vector<double>& v) {
    double m = 0, s = 0;
    for (double x : v) m += x / v.size();
    for (double x : v) s += (x - m) * (x - m) / (v.size() - 1);
    return std::pair{m, std::sqrt(s)};
  };
  const auto [m0, s0] = stats(d0);
  const auto [m1, s1] = stats(d1);
  std::printf("3.03 mm circle: mean diameter %.4f px (truth %.4f), sd %.4f px over 20 frames; 3.08 mm: %.4f px, sd %.4f px\n",
              m0, truth0, s0, m1, s1);
  EXPECT_LE(s0, 0.01);
  EXPECT_GT(s0, 0.0);  // the frames do differ (noise is on)
  EXPECT_NEAR(m0, truth0, 0.03);
}

TEST(DetectorOnSim, TwelveAndSixteenBitImagesAndShotNoise) {
  const auto tgt = vision::hiphad_four_circle_target();
  const CameraModel cam = vision::genie_c1600_16mm();
  const Pose pose = make_pose(tgt, 0.33, -12 * kDegOnSim, 9 * kDegOnSim, 1.0);
  for (int bits : {12, 16}) {
    RenderOptions o = reference_options(7);
    o.bits = bits;
    o.full_well_e = 10000;
    const Rendered r = render(tgt, pose, cam, o);
    const auto d = vision::detect_target(r.image, tgt);
    ASSERT_TRUE(d.ok) << bits << " bit: " << d.error;
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector2d e = d.circles[i].fit.ellipse.center_px - r.truth[i].ellipse_center_px;
      EXPECT_LT(e.norm(), 5 * std::sqrt(d.circles[i].fit.center_cov_px2.trace()) + 1e-3) << bits << " bit, id " << i;
    }
  }
}

TEST(DetectorOnSim, ScaleFromTheRectangleSides) {
  const auto tgt = vision::hiphad_four_circle_target();
  CameraModel cam = vision::genie_c1600_16mm_no_distortion();  // no distortion: the fronto-parallel scale is exactly distance / f
  for (double dist : {0.30, 0.35, 0.40}) {
    const Pose pose = make_pose(tgt, dist, 0, 0, 0.4);
    const Rendered r = render(tgt, pose, cam, reference_options(3));
    const auto d = vision::detect_target(r.image, tgt);
    ASSERT_TRUE(d.ok) << d.error;
    EXPECT_NEAR(d.scale_m_per_px / (dist / cam.fx()), 1.0, 1e-4) << dist;
  }
}
