// Real photographs (Sandia DICe dot target, ../shared/data/real/dice-calb-sys2): the sub-pixel dot refinement
// must fit the plane's geometry better than OpenCV's SimpleBlobDetector centres of the same dots.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <queue>

#include "stiffscope/vision/blobs.hpp"
#include "stiffscope/vision/dot_refine.hpp"
#include "stiffscope/vision/image_io.hpp"

using namespace stiffscope::vision;
namespace fs = std::filesystem;

namespace {
const fs::path kDir = fs::path(STIFFSCOPE_SHARED_DIR) / "data/real/dice-calb-sys2";

struct Dot {
  int i, j;                 // lattice index
  Eigen::Vector2d ours, sbd;
};

// Labels the dots with lattice indices by growing from the dot nearest the image centre,
// predicting each neighbour from the local lattice vectors (tolerates perspective and distortion).
std::map<std::pair<int, int>, int> label_lattice(const std::vector<Eigen::Vector2d>& c, Eigen::Vector2d centre) {
  std::map<std::pair<int, int>, int> lab;
  if (c.size() < 9) return lab;
  int o = 0;
  for (size_t k = 1; k < c.size(); ++k)
    if ((c[k] - centre).norm() < (c[o] - centre).norm()) o = static_cast<int>(k);
  auto nearest = [&](const Eigen::Vector2d& p, double tol) {
    int best = -1;
    double bd = tol;
    for (size_t k = 0; k < c.size(); ++k)
      if ((c[k] - p).norm() < bd) bd = (c[k] - p).norm(), best = static_cast<int>(k);
    return best;
  };
  // basis: nearest neighbour, then nearest one roughly perpendicular to it
  int n1 = -1, n2 = -1;
  for (size_t k = 0; k < c.size(); ++k)
    if (static_cast<int>(k) != o && (n1 < 0 || (c[k] - c[o]).norm() < (c[n1] - c[o]).norm())) n1 = static_cast<int>(k);
  const Eigen::Vector2d e1 = c[n1] - c[o];
  for (size_t k = 0; k < c.size(); ++k) {
    const Eigen::Vector2d d = c[k] - c[o];
    if (static_cast<int>(k) == o || std::abs(d.normalized().dot(e1.normalized())) > 0.3) continue;
    if (n2 < 0 || d.norm() < (c[n2] - c[o]).norm()) n2 = static_cast<int>(k);
  }
  Eigen::Vector2d e2 = c[n2] - c[o];
  if (e1.x() * e2.y() - e1.y() * e2.x() < 0) e2 = -e2;
  const double tol = 0.3 * e1.norm();
  std::queue<std::pair<int, int>> q;
  lab[{0, 0}] = o;
  q.push({0, 0});
  while (!q.empty()) {
    auto [i, j] = q.front();
    q.pop();
    const Eigen::Vector2d p = c[lab[{i, j}]];
    // local lattice vectors from labelled neighbours when available
    auto local = [&](int di, int dj, const Eigen::Vector2d& dflt) {
      auto it = lab.find({i + di, j + dj});
      if (it != lab.end()) return Eigen::Vector2d(c[it->second] - p);
      it = lab.find({i - di, j - dj});
      if (it != lab.end()) return Eigen::Vector2d(p - c[it->second]);
      return dflt;
    };
    const Eigen::Vector2d a = local(1, 0, e1), b = local(0, 1, e2);
    const std::pair<int, int> nb[] = {{i + 1, j}, {i - 1, j}, {i, j + 1}, {i, j - 1}};
    const Eigen::Vector2d pr[] = {p + a, p - a, p + b, p - b};
    for (int k = 0; k < 4; ++k) {
      if (lab.count(nb[k])) continue;
      const int m = nearest(pr[k], tol);
      if (m < 0) continue;
      bool taken = false;
      for (auto& [key, v] : lab) taken |= v == m;
      if (taken) continue;
      lab[nb[k]] = m;
      q.push(nb[k]);
    }
  }
  return lab;
}

std::vector<Dot> measure(const fs::path& file, int* refined_fail) {
  const cv::Mat img = load_grey_image(file);
  BlobOptions bo;
  bo.min_diameter_px = 40;
  bo.max_diameter_px = 200;
  std::vector<Eigen::Vector2d> ours;
  for (const Blob& b : find_dark_blobs(img, 255, bo)) {
    if (b.touches_border || b.fill < 0.9 || b.roundness < 0.7) continue;  // donut markers have holes
    const DotFit f = refine_dot(img, b.ellipse);
    if (!f.ok) {
      ++*refined_fail;
      continue;
    }
    ours.push_back(f.ellipse.center_px);
  }
  cv::SimpleBlobDetector::Params p;
  p.minArea = 2000;
  p.maxArea = 30000;
  auto sbd = cv::SimpleBlobDetector::create(p);
  std::vector<cv::KeyPoint> kp;
  sbd->detect(img, kp);
  const auto lab = label_lattice(ours, {img.cols / 2.0, img.rows / 2.0});
  std::vector<Dot> dots;
  for (const auto& [ij, k] : lab) {
    // the same dot in OpenCV's list
    int best = -1;
    double bd = 5;
    for (size_t m = 0; m < kp.size(); ++m) {
      const double d = (Eigen::Vector2d(kp[m].pt.x, kp[m].pt.y) - ours[k]).norm();
      if (d < bd) bd = d, best = static_cast<int>(m);
    }
    if (best >= 0) dots.push_back({ij.first, ij.second, ours[k], {kp[best].pt.x, kp[best].pt.y}});
  }
  return dots;
}

double homography_rms(const std::vector<Dot>& dots, bool use_ours) {
  std::vector<cv::Point2f> obj, img;
  for (const auto& d : dots) {
    obj.emplace_back(static_cast<float>(d.i * 3.5), static_cast<float>(d.j * 3.5));
    const Eigen::Vector2d& c = use_ours ? d.ours : d.sbd;
    img.emplace_back(static_cast<float>(c.x()), static_cast<float>(c.y()));
  }
  const cv::Mat H = cv::findHomography(obj, img, 0);
  std::vector<cv::Point2f> proj;
  cv::perspectiveTransform(obj, proj, H);
  double s = 0;
  for (size_t k = 0; k < img.size(); ++k) s += std::pow(cv::norm(proj[k] - img[k]), 2);
  return std::sqrt(s / img.size());
}
}  // namespace

TEST(DiceRealImages, RefinedDotCentresFitTheTargetGeometryBetterThanSimpleBlobDetector) {
  if (!fs::exists(kDir)) GTEST_FAIL() << "missing real images in " << kDir;  // a missing data set is a failure, not a skip
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> ours, sbd;
  cv::Size size;
  int fails = 0, total = 0;
  for (int n : {1, 3, 5, 7, 9, 11, 13}) {
    char name[64];
    std::snprintf(name, sizeof name, "CalB-sys2-%04d_0.jpeg", n);
    const auto dots = measure(kDir / name, &fails);
    ASSERT_GE(dots.size(), 40u) << name << ": too few dots labelled";
    total += static_cast<int>(dots.size());
    const double h_ours = homography_rms(dots, true), h_sbd = homography_rms(dots, false);
    std::printf("%s: %zu dots, homography RMS residual: ours %.4f px, SimpleBlobDetector %.4f px\n", name, dots.size(), h_ours, h_sbd);
    EXPECT_LT(h_ours, h_sbd) << name;
    std::vector<cv::Point3f> o;
    std::vector<cv::Point2f> a, b;
    for (const auto& d : dots) {
      o.emplace_back(static_cast<float>(d.i * 3.5), static_cast<float>(d.j * 3.5), 0.f);
      a.emplace_back(static_cast<float>(d.ours.x()), static_cast<float>(d.ours.y()));
      b.emplace_back(static_cast<float>(d.sbd.x()), static_cast<float>(d.sbd.y()));
    }
    obj.push_back(o), ours.push_back(a), sbd.push_back(b);
    size = cv::Size(2448, 2048);
  }
  EXPECT_LE(fails, total / 20) << "refinement failed on too many dots";
  // Camera calibration (pinhole + k1 k2 p1 p2 k3) from the same 7 views: reprojection RMS.
  cv::Mat K, D;
  std::vector<cv::Mat> rv, tv;
  const double rms_ours = cv::calibrateCamera(obj, ours, size, K, D, rv, tv);
  const double rms_sbd = cv::calibrateCamera(obj, sbd, size, K, D, rv, tv);
  std::printf("calibration over 7 views, %d dots: reprojection RMS ours %.4f px, SimpleBlobDetector %.4f px "
              "(SimpleBlobDetector's extra error in quadrature: %.3f px)\n",
              total, rms_ours, rms_sbd, std::sqrt(std::max(0.0, rms_sbd * rms_sbd - rms_ours * rms_ours)));
  // Both share a floor of ~0.4 px (~6 um on the print: the printed dots' own placement errors), so the
  // margin is modest; measured 0.412 vs 0.453 px.
  EXPECT_LT(rms_ours, 0.95 * rms_sbd);
}
