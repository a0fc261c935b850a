#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "stiffscope/vision/blobs.hpp"
#include "stiffscope/vision/dot_refine.hpp"
#include "stiffscope/vision/detector.hpp"

using namespace stiffscope::vision;

namespace {
// An independent renderer (not the simulator): a dark ellipse drawn on a 16x finer grid by point sampling,
// blurred there by OpenCV's Gaussian, then averaged down to pixels (exact pixel area). Noise: Gaussian of variance
// noise^2 + shot_per_dn * I (read noise and shot noise); `gradient`: the illumination's relative change across the image.
cv::Mat draw_ellipse(int size, Eigen::Vector2d c, double a, double b, double ang, double sigma, double noise, unsigned seed,
                     double shot_per_dn = 0, double gradient = 0) {
  const int f = 16, S = size * f;
  cv::Mat big(S, S, CV_32F);
  const double ca = std::cos(ang), sa = std::sin(ang);
  for (int y = 0; y < S; ++y)
    for (int x = 0; x < S; ++x) {
      // fine sample centre in pixel coordinates (pixel i covers [i-0.5, i+0.5])
      const double px = (x + 0.5) / f - 0.5 - c.x(), py = (y + 0.5) / f - 0.5 - c.y();
      const double u = ca * px + sa * py, v = -sa * px + ca * py;
      big.at<float>(y, x) = (u * u / (a * a) + v * v / (b * b) <= 1) ? 30.f : 220.f;
    }
  if (sigma > 0) cv::GaussianBlur(big, big, cv::Size(0, 0), sigma * f);
  cv::Mat small;
  cv::resize(big, small, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  std::mt19937 g(seed);
  std::normal_distribution<double> n(0, 1);
  cv::Mat out(size, size, CV_8U);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double I = small.at<float>(y, x) * (1 + gradient * (x - size / 2.0) / size);
      const double sd = std::sqrt(noise * noise + shot_per_dn * I);
      out.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(std::round(I + (sd > 0 ? sd * n(g) : 0.0)));
    }
  return out;
}
}  // namespace

TEST(DotRefine, RecoversSubPixelEllipseFromIndependentRendering) {
  const Eigen::Vector2d c(40.37, 39.81);
  const cv::Mat img = draw_ellipse(80, c, 16.0, 14.5, 0.4, 1.0, 0, 1);
  Ellipse seed;
  seed.center_px = c + Eigen::Vector2d(0.6, -0.5);  // a rough start, as from blob moments
  seed.a_px = seed.b_px = 15;
  const DotFit f = refine_dot(img, seed);
  ASSERT_TRUE(f.ok) << f.error;
  // noise-free: only quantisation to 8 bits and the reference renderer's 1/16 px sampling remain
  EXPECT_LT((f.ellipse.center_px - c).norm(), 0.004);
  EXPECT_NEAR(f.ellipse.a_px, 16.0, 0.02);
  EXPECT_NEAR(f.ellipse.b_px, 14.5, 0.02);
  EXPECT_NEAR(f.ellipse.angle_rad, 0.4, 0.01);
  EXPECT_NEAR(f.blur_px, std::sqrt(1.0 + 1.0 / 12), 0.05);  // optics + pixel box
  EXPECT_NEAR(f.contrast, 190, 3);
  EXPECT_LT(f.blur_anisotropy, 1.05);
}

TEST(DotRefine, CovarianceMatchesScatterOverNoiseDraws) {
  // Same dot, 40 noise draws (sigma 4 DN): the scatter of the centre must match the reported covariance.
  const Eigen::Vector2d c(30.25, 30.6);
  double chi2 = 0, se = 0, var_rep = 0;
  const int n = 40;
  for (int k = 0; k < n; ++k) {
    const cv::Mat img = draw_ellipse(60, c, 12, 12, 0, 1.2, 4.0, 100 + k);
    Ellipse seed;
    seed.center_px = {30, 30};
    seed.a_px = seed.b_px = 11;
    const DotFit f = refine_dot(img, seed);
    ASSERT_TRUE(f.ok) << f.error;
    const Eigen::Vector2d e = f.ellipse.center_px - c;
    chi2 += e.dot(f.center_cov_px2.inverse() * e);
    se += e.squaredNorm();
    var_rep += f.center_cov_px2.trace();
  }
  // chi2 with 2n degrees of freedom: mean 1 per dof, sd sqrt(2/(2n)) = 0.11
  EXPECT_GT(chi2 / (2 * n), 0.6);
  EXPECT_LT(chi2 / (2 * n), 1.5);
  EXPECT_NEAR(std::sqrt(se / n), std::sqrt(var_rep / n), 0.4 * std::sqrt(var_rep / n));
}

// Shot noise: the noise model var(I) = a + b I is estimated from the dot's own residuals (truth: a = 1.5^2 + 1/12 for
// quantisation, b = 0.05), and the weighted fit's covariance still matches the scatter.
TEST(DotRefine, EstimatesAnIntensityDependentNoiseModelAndStaysHonest) {
  const Eigen::Vector2d c(40.37, 39.81);
  const int n = 40;
  double a = 0, b = 0, chi2 = 0;
  for (int k = 0; k < n; ++k) {
    const cv::Mat img = draw_ellipse(80, c, 14, 12.5, 0.3, 1.0, 1.5, 300 + k, 0.05);
    Ellipse seed;
    seed.center_px = c + Eigen::Vector2d(0.4, -0.3);
    seed.a_px = seed.b_px = 13;
    const DotFit f = refine_dot(img, seed);
    ASSERT_TRUE(f.ok) << f.error;
    a += f.noise_variance_dn2 / n;
    b += f.noise_variance_per_dn / n;
    const Eigen::Vector2d e = f.ellipse.center_px - c;
    chi2 += e.dot(f.center_cov_px2.inverse() * e);
  }
  std::printf("noise model var = %.3f + %.4f I (truth %.3f + %.4f I); centre chi2 per dof %.3f\n", a, b, 1.5 * 1.5 + 1.0 / 12,
              0.05, chi2 / (2 * n));
  EXPECT_NEAR(a, 1.5 * 1.5 + 1.0 / 12, 0.15 * (1.5 * 1.5 + 1.0 / 12));
  EXPECT_NEAR(b, 0.05, 0.1 * 0.05);
  EXPECT_GT(chi2 / (2 * n), 0.6);  // chi2 with 80 dof: sd 0.16 per dof
  EXPECT_LT(chi2 / (2 * n), 1.5);
}

// Under an illumination gradient, the background ring beyond the edge band pins the gradient, which otherwise trades
// off against the centre: the centre's variance drops, and stays honest; without the ring the fit is the band alone.
TEST(DotRefine, BackgroundRingPinsTheIlluminationGradient) {
  const Eigen::Vector2d c(50.2, 49.7);
  const int n = 30;
  RefineOptions band_only;
  band_only.background_ring_min_px = band_only.background_ring_radii = 0;
  double var_ring = 0, var_band = 0, chi2_ring = 0, chi2_band = 0;
  for (int k = 0; k < n; ++k) {
    const cv::Mat img = draw_ellipse(100, c, 15, 15, 0, 1.0, 2.0, 700 + k, 0.0, 0.3);
    Ellipse seed;
    seed.center_px = c + Eigen::Vector2d(-0.3, 0.5);
    seed.a_px = seed.b_px = 14;
    const DotFit fr = refine_dot(img, seed), fb = refine_dot(img, seed, band_only);
    ASSERT_TRUE(fr.ok && fb.ok) << fr.error << fb.error;
    var_ring += fr.center_cov_px2.trace() / n;
    var_band += fb.center_cov_px2.trace() / n;
    const Eigen::Vector2d er = fr.ellipse.center_px - c, eb = fb.ellipse.center_px - c;
    chi2_ring += er.dot(fr.center_cov_px2.inverse() * er) / (2 * n);
    chi2_band += eb.dot(fb.center_cov_px2.inverse() * eb) / (2 * n);
  }
  std::printf("centre sd (radial) with the ring %.5f px, band alone %.5f px; chi2 per dof %.3f and %.3f\n",
              std::sqrt(var_ring), std::sqrt(var_band), chi2_ring, chi2_band);
  EXPECT_LT(var_ring, 0.85 * var_band);
  EXPECT_GT(chi2_ring, 0.55);
  EXPECT_LT(chi2_ring, 1.6);
}

// A grid's neighbours within the background ring: a dot 6.4 px across its minor axis (a 9 mm dot at 45 deg), its
// neighbours along that axis at 13 and 15.5 px (the pitch foreshortened unequally on the two sides, as perspective
// does). Drawn by the independent renderer above, noise-free. The neighbours' edges inside the window pull the
// centre towards the nearer one; kept out (RefineOptions::neighbours, as the dot-grid detector passes them), the
// centre is as good as for a dot alone.
TEST(DotRefine, NeighboursKeptOutOfTheWindowLeaveTheCentreUnbiased) {
  const int size = 80, f = 16, S = size * f;
  struct Dot {
    Eigen::Vector2d c;
    double a, b;
  };
  const double ang = 0.3, ca = std::cos(ang), sa = std::sin(ang);
  const Eigen::Vector2d c(40.31, 39.77), minor(-sa, ca);
  const std::vector<Dot> dots = {{c, 4.6, 3.2}, {c + 13.0 * minor, 4.6, 3.1}, {c - 15.5 * minor, 4.6, 3.3}};
  auto draw = [&](size_t n) {  // the first n dots
    cv::Mat big(S, S, CV_32F, cv::Scalar(220));
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x)
        for (size_t k = 0; k < n; ++k) {
          const double px = (x + 0.5) / f - 0.5 - dots[k].c.x(), py = (y + 0.5) / f - 0.5 - dots[k].c.y();
          const double u = ca * px + sa * py, v = -sa * px + ca * py;
          if (u * u / (dots[k].a * dots[k].a) + v * v / (dots[k].b * dots[k].b) <= 1) big.at<float>(y, x) = 30;
        }
    cv::GaussianBlur(big, big, cv::Size(0, 0), 0.8 * f);
    cv::Mat small, out;
    cv::resize(big, small, cv::Size(size, size), 0, 0, cv::INTER_AREA);
    small.convertTo(out, CV_8U);
    return out;
  };
  Ellipse seed;
  seed.center_px = c + Eigen::Vector2d(0.3, -0.2);
  seed.a_px = 4.4, seed.b_px = 3.3, seed.angle_rad = ang;
  RefineOptions kept;
  for (size_t k = 1; k < dots.size(); ++k) kept.neighbours.push_back({dots[k].c, dots[k].a, dots[k].b, ang});
  const DotFit alone = refine_dot(draw(1), seed), among = refine_dot(draw(3), seed), kept_out = refine_dot(draw(3), seed, kept);
  ASSERT_TRUE(alone.ok && among.ok && kept_out.ok) << alone.error << among.error << kept_out.error;
  const double e_alone = (alone.ellipse.center_px - c).norm(), e_among = (among.ellipse.center_px - c).norm(),
               e_kept = (kept_out.ellipse.center_px - c).norm();
  std::printf("centre error: alone %.4f px, among neighbours %.4f px, neighbours kept out %.4f px\n", e_alone, e_among, e_kept);
  EXPECT_GT(e_among, 0.006);              // the effect exists at this geometry
  EXPECT_LT(e_kept, e_alone + 0.002);     // and is gone
  EXPECT_LT(e_kept, 0.25 * e_among);
}

TEST(DotRefine, RefusesDotAtTheBorderAndFlatPatches) {
  const cv::Mat img = draw_ellipse(60, {8, 30}, 12, 12, 0, 1, 0, 1);
  Ellipse seed;
  seed.center_px = {8, 30};
  seed.a_px = seed.b_px = 12;
  DotFit f = refine_dot(img, seed);
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.error.find("border"), std::string::npos) << f.error;
  EXPECT_EQ(f.failure, DotFit::Failure::border);
  cv::Mat flat(60, 60, CV_8U, cv::Scalar(200));
  seed.center_px = {30, 30};
  f = refine_dot(flat, seed);
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.error.find("contrast"), std::string::npos) << f.error;
  EXPECT_EQ(f.failure, DotFit::Failure::no_contrast);
}

TEST(Blobs, FindsDotsWithRoughCentresAndSizes) {
  const Eigen::Vector2d c(40.3, 38.7);
  const cv::Mat img = draw_ellipse(80, c, 15, 15, 0, 1, 2, 3);
  const auto blobs = find_dark_blobs(img, 255);
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_LT((blobs[0].ellipse.center_px - c).norm(), 1.0);
  EXPECT_NEAR(blobs[0].diameter_px, 30, 3);
  EXPECT_FALSE(blobs[0].touches_border);
  EXPECT_GT(blobs[0].roundness, 0.85);
}

// The detector's options check themselves and their blob and refinement parts: one sentence naming the field.
TEST(DetectorOptions, CheckThrowsOneSentenceNamingTheField) {
  auto refusal_of = [](const DetectorOptions& o) {
    try {
      o.check();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(refusal_of(DetectorOptions{}), "");
  DetectorOptions o;
  o.blobs.threshold_fraction = 0;
  EXPECT_EQ(refusal_of(o), "blob options: threshold_fraction must be in (0, 1].");
  o = DetectorOptions{};
  o.refine.max_iterations = 0;
  EXPECT_EQ(refusal_of(o), "dot refinement options: max_iterations must be at least 1.");
  o = DetectorOptions{};
  o.max_candidates = 0;
  EXPECT_EQ(refusal_of(o), "detector options: max_candidates must be at least 1.");
  EXPECT_THROW(detect_target(cv::Mat(40, 40, CV_8U, cv::Scalar(128)), Target{}, o), std::invalid_argument);
}
