// The detector's search region (DetectorOptions::search_region_px): a region around the previous detection gives the
// same circles with the coarse search inside it, and a region that misses the target falls back to the whole image.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "stiffscope/vision/detector.hpp"

using namespace stiffscope::vision;

namespace {
// The four-circle target seen face-on at 10 px per mm, drawn 8x finer with anti-aliased discs, blurred there and
// averaged down (an independent drawing, not the twin's renderer), with 2 DN of noise.
cv::Mat face_on_target(const Target& t, const Eigen::Vector2d& origin_px, unsigned seed) {
  const int f = 8, w = 1000, h = 760;
  const double px_per_m = 1e4;
  cv::Mat big(h * f, w * f, CV_8U, cv::Scalar(215));
  for (const auto& c : t.circles) {
    const Eigen::Vector2d p = (origin_px + px_per_m * c.center_m + Eigen::Vector2d(0.5, 0.5)) * f;
    cv::circle(big, cv::Point(static_cast<int>(p.x() * 16), static_cast<int>(p.y() * 16)),
               static_cast<int>(0.5 * px_per_m * c.diameter_m * f * 16), cv::Scalar(35), cv::FILLED, cv::LINE_AA, 4);
  }
  cv::GaussianBlur(big, big, cv::Size(0, 0), f * 0.8);
  cv::Mat img;
  cv::resize(big, img, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  std::mt19937 g(seed);
  std::normal_distribution<double> n(0, 2);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) img.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(img.at<uint8_t>(y, x) + n(g));
  return img;
}

// The target face-on and its detection on the whole image.
struct Scene {
  Target t = hiphad_four_circle_target();
  cv::Mat img;
  Detection full;
  explicit Scene(unsigned seed) : img(face_on_target(t, {520, 380}, seed)), full(detect_target(img, t)) {}
};
}  // namespace

TEST(DetectorRegion, ARegionAroundThePreviousDetectionFindsTheSameCircles) {
  const Scene sc(3);
  const Target& t = sc.t;
  const cv::Mat& img = sc.img;
  const Detection& full = sc.full;
  ASSERT_TRUE(full.ok) << full.error;
  DetectorOptions o;
  o.search_region_px = search_region_around(full, 30);
  ASSERT_FALSE(o.search_region_px.empty());
  ASSERT_LT(o.search_region_px.area(), img.total() / 2);  // a real restriction
  // A stray dark disc outside the region: the whole image is refused, the region is not.
  cv::Mat stray = img.clone();
  cv::circle(stray, cv::Point(120, 110), 16, cv::Scalar(35), cv::FILLED, cv::LINE_AA);
  const Detection refused = detect_target(stray, t);
  ASSERT_FALSE(refused.ok);
  EXPECT_NE(refused.error.find("extra circle-like blob"), std::string::npos) << refused.error;
  const Detection roi = detect_target(stray, t, o);
  ASSERT_TRUE(roi.ok) << roi.error;
  for (const Blob& b : roi.blobs)  // the coarse search ran inside the region only
    EXPECT_TRUE(o.search_region_px.contains(cv::Point(static_cast<int>(b.ellipse.center_px.x()),
                                                      static_cast<int>(b.ellipse.center_px.y()))));
  double worst = 0;
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(roi.circles[i].id, full.circles[i].id);
    worst = std::max(worst, (roi.circles[i].fit.ellipse.center_px - full.circles[i].fit.ellipse.center_px).norm());
  }
  std::printf("largest centre difference, region vs whole image: %.2g px\n", worst);
  // The refinement starts from coarse seeds that differ by the local background near the region's edge; its
  // minimum is the same to far below the centre's own uncertainty.
  const double sd = std::sqrt(full.circles[0].fit.center_cov_px2.trace());
  EXPECT_LT(worst, 0.05 * sd);
}

TEST(DetectorRegion, ARegionThatMissesTheTargetFallsBackToTheWholeImage) {
  const Scene sc(4);
  ASSERT_TRUE(sc.full.ok) << sc.full.error;
  DetectorOptions o;
  o.search_region_px = cv::Rect(0, 0, 200, 150);  // an empty corner
  const Detection d = detect_target(sc.img, sc.t, o);
  const Detection& full = sc.full;
  ASSERT_TRUE(d.ok) << d.error;
  ASSERT_EQ(d.blobs.size(), full.blobs.size());
  for (int i = 0; i < 4; ++i) EXPECT_EQ(d.circles[i].fit.ellipse.center_px, full.circles[i].fit.ellipse.center_px);
  // A region outside the image is the whole image.
  o.search_region_px = cv::Rect(5000, 5000, 100, 100);
  EXPECT_TRUE(detect_target(sc.img, sc.t, o).ok);
  EXPECT_TRUE(search_region_around(Detection{}, 10).empty());
}
