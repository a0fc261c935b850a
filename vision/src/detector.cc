#include "stiffscope/vision/detector.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <stdexcept>
#include <opencv2/imgproc.hpp>

#include "stiffscope/core/text.hpp"
#include "stiffscope/vision/image_io.hpp"

namespace stiffscope::vision {
namespace {

std::string at(const Eigen::Vector2d& c) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "(%.0f, %.0f)", c.x(), c.y());
  return buf;
}
std::string circle_name(const TargetCircle& c) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "circle id %d (%.2f mm)", c.id, c.diameter_m * 1e3);
  return buf;
}

struct Match {
  std::vector<int> pick;  // candidate index for each target circle
  Eigen::Matrix<double, 2, 3> A;  // plate (m) -> image (px), affine
  double geo_rel = 0, diam_dev = 0, ratio = 0, score = 0;
};

// Sides of the target polygon: consecutive circles around the centroid.
std::vector<std::pair<int, int>> polygon_sides(const Target& t) {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& tc : t.circles) c += tc.center_m;
  c /= t.circles.size();
  std::vector<int> order(t.circles.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const Eigen::Vector2d da = t.circles[a].center_m - c, db = t.circles[b].center_m - c;
    return std::atan2(da.y(), da.x()) < std::atan2(db.y(), db.x());
  });
  std::vector<std::pair<int, int>> sides;
  for (size_t i = 0; i < order.size(); ++i) sides.emplace_back(order[i], order[(i + 1) % order.size()]);
  return sides;
}

}  // namespace

std::string check_image_usable(const cv::Mat& grey, double full_scale) {
  if (grey.empty() || grey.total() == 0) return "the image is empty (no pixels)";
  if (grey.rows < 16 || grey.cols < 16) return "the image is too small (" + std::to_string(grey.cols) + "x" +
                                               std::to_string(grey.rows) + " px)";
  cv::Mat g8, small;
  if (grey.depth() == CV_8U) g8 = grey;
  else grey.convertTo(g8, CV_8U, 255.0 / full_scale);
  cv::resize(g8, small, cv::Size(std::max(1, g8.cols / 4), std::max(1, g8.rows / 4)), 0, 0, cv::INTER_NEAREST);
  int hist[256] = {0};
  for (int y = 0; y < small.rows; ++y)
    for (int x = 0; x < small.cols; ++x) ++hist[small.at<uint8_t>(y, x)];
  const double n = static_cast<double>(small.total());
  auto pct = [&](double q) {
    double acc = 0;
    for (int i = 0; i < 256; ++i)
      if ((acc += hist[i]) >= q * n) return i;
    return 255;
  };
  const int p01 = pct(0.001), p999 = pct(0.999);
  const double sat_frac = hist[255] / n;  // (every 4th pixel in each direction)
  if (p999 < 0.08 * 255)
    return "the image is black (its brightest pixels are at " + core::fixed(p999 * 100.0 / 255, 0) +
           " % of full scale): no light reaches the sensor";
  if (sat_frac > 0.10)
    return "the image is saturated (" + core::fixed(sat_frac * 100, 0) + " % of its pixels at full scale): reduce exposure";
  if (p999 - p01 < 0.06 * 255) return "the image is nearly uniform (no contrast): nothing dark in view, or far out of focus";
  return "";
}

namespace {

// The candidate blobs: circle-like ones away from the border, and those the border cuts.
struct Candidates {
  std::vector<int> cand, border;
  std::vector<Eigen::Vector2d> centres;  // of every blob
  std::vector<double> diam;
};

Candidates sort_blobs(const std::vector<Blob>& blobs) {
  Candidates c;
  for (int i = 0; i < static_cast<int>(blobs.size()); ++i) {
    const auto& b = blobs[i];
    c.centres.push_back(b.ellipse.center_px);
    c.diam.push_back(b.diameter_px);
    if (b.touches_border) c.border.push_back(i);
    else if (b.roundness > 0.6 && b.fill > 0.8 && b.fill < 1.2) c.cand.push_back(i);
  }
  return c;
}

std::string border_error(const Candidates& c) {
  return "a circle is cut by the image border near " + at(c.centres[c.border[0]]) +
         ": move the target into the field of view.";
}

// Too many or too few candidates for the target; "" when their number can hold it.
std::string count_error(const Candidates& c, int nt, int max_candidates) {
  const int n = static_cast<int>(c.cand.size());
  if (n > max_candidates)
    return "too many circle-like blobs in view (" + std::to_string(n) + "): the target cannot be identified.";
  if (n >= nt) return "";
  if (!c.border.empty()) return border_error(c);
  if (n == 0) return "the target pattern is missing: no circle-like blob found.";
  return "only " + std::to_string(n) + " circle-like blob" + (n == 1 ? "" : "s") + " found, the target has " +
         std::to_string(nt) + " circles.";
}

// Scores an assignment of image points to the target's circles by an affine least-squares map plate -> image:
// A^T = P * Y with P = (X^T X)^-1 X^T for the fixed plate points X.
struct Layout {
  const Target& target;
  const DetectorOptions& opt;
  int nt;
  Eigen::MatrixXd X, P;
  double size_m = 0;

  Layout(const Target& t, const DetectorOptions& o) : target(t), opt(o), nt(static_cast<int>(t.circles.size())), X(nt, 3) {
    for (int i = 0; i < nt; ++i) X.row(i) << t.circles[i].center_m.x(), t.circles[i].center_m.y(), 1;
    P = (X.transpose() * X).ldlt().solve(X.transpose());
    for (int i = 0; i < nt; ++i)
      for (int j = 0; j < i; ++j) size_m = std::max(size_m, (t.circles[i].center_m - t.circles[j].center_m).norm());
  }
  bool evaluate(const std::vector<int>& pick, const std::vector<Eigen::Vector2d>& centres,
                const std::vector<double>& diam, Match& m) const {
    Eigen::MatrixXd Y(nt, 2);
    for (int i = 0; i < nt; ++i) Y.row(i) = centres[pick[i]].transpose();
    const Eigen::MatrixXd At = P * Y;  // 3 x 2
    m.A = At.transpose();
    const double det2 = m.A(0, 0) * m.A(1, 1) - m.A(0, 1) * m.A(1, 0);
    if (!(det2 > 0)) return false;
    const double s = std::sqrt(det2);  // px per m
    const double rms = std::sqrt((Y - X * At).squaredNorm() / nt);
    m.geo_rel = rms / (s * size_m);
    double mean = 0;
    std::vector<double> r(nt);
    for (int i = 0; i < nt; ++i) mean += (r[i] = diam[pick[i]] / (target.circles[i].diameter_m * s)) / nt;
    m.diam_dev = 0;
    for (int i = 0; i < nt; ++i) m.diam_dev = std::max(m.diam_dev, std::abs(r[i] / mean - 1));
    m.ratio = mean;
    m.pick = pick;
    m.score = m.geo_rel / opt.geometry_tolerance + m.diam_dev / opt.diameter_tolerance;
    return m.geo_rel <= opt.geometry_tolerance && m.diam_dev <= opt.diameter_tolerance && mean > 0.6 && mean < 1.6;
  }
};

// Every assignment of distinct candidates to the target's circles: the passing ones, and the best failing one.
void enumerate_matches(const Layout& lay, const Candidates& c, std::vector<Match>& passing, Match& best_fail) {
  best_fail.score = std::numeric_limits<double>::infinity();
  std::vector<int> pick(lay.nt);
  std::vector<char> used(c.centres.size(), 0);
  std::function<void(int)> rec = [&](int level) {
    if (level == lay.nt) {
      Match m;
      if (lay.evaluate(pick, c.centres, c.diam, m)) passing.push_back(m);
      else if (m.pick.size() == static_cast<size_t>(lay.nt) && m.score < best_fail.score) best_fail = m;
      return;
    }
    for (int k : c.cand) {
      if (used[k]) continue;
      used[k] = 1;
      pick[level] = k;
      rec(level + 1);
      used[k] = 0;
    }
  };
  rec(0);
}

std::string no_match_error(const Candidates& c, int nt, const Match& best_fail) {
  if (!c.border.empty()) return border_error(c);
  const std::string head = "no " + std::to_string(nt) + " of the " + std::to_string(c.cand.size()) + " circle-like blobs";
  if (!std::isfinite(best_fail.score)) return head + " match the target's layout (all arrangements are mirrored).";
  return head + " match the target's layout and diameters (best: layout off by " + core::fixed(best_fail.geo_rel * 100, 1) +
         " %, sizes off by " + core::fixed(best_fail.diam_dev * 100, 1) + " %).";
}

// Another acceptable arrangement with a different blob for some id, or a candidate outside the best arrangement
// near where a circle is expected, or one of about a circle's size: "" when there is none.
std::string ambiguity_error(const Layout& lay, const Candidates& c, const std::vector<Match>& passing) {
  const Target& target = lay.target;
  const Match& best = passing.front();
  auto in_best = [&](int k) { return std::find(best.pick.begin(), best.pick.end(), k) != best.pick.end(); };
  auto two = [&](int i, int other) {
    return "two candidates for " + circle_name(target.circles[i]) + ": blobs at " + at(c.centres[best.pick[i]]) +
           " and " + at(c.centres[other]) + ".";
  };
  for (size_t k = 1; k < passing.size(); ++k)
    for (int i = 0; i < lay.nt; ++i)
      if (passing[k].pick[i] != best.pick[i] && !in_best(passing[k].pick[i])) return two(i, passing[k].pick[i]);
  const double s_best = std::sqrt(best.A(0, 0) * best.A(1, 1) - best.A(0, 1) * best.A(1, 0));
  double min_short = std::numeric_limits<double>::infinity();
  for (auto [i, j] : polygon_sides(target))
    min_short = std::min(min_short, (target.circles[i].center_m - target.circles[j].center_m).norm());
  double smallest_d = std::numeric_limits<double>::infinity();
  for (int i = 0; i < lay.nt; ++i) smallest_d = std::min(smallest_d, c.diam[best.pick[i]]);
  for (int k : c.cand) {
    if (in_best(k)) continue;
    for (int i = 0; i < lay.nt; ++i) {  // near where some circle is expected, with about its size?
      const Eigen::Vector2d pred = best.A * target.circles[i].center_m.homogeneous();
      const double dpred = target.circles[i].diameter_m * s_best * best.ratio;
      if ((c.centres[k] - pred).norm() < 0.3 * min_short * s_best &&
          std::abs(c.diam[k] / dpred - 1) < 2 * lay.opt.diameter_tolerance)
        return two(i, k);
    }
    if (c.diam[k] >= lay.opt.stray_blob_min_fraction * smallest_d)
      return "an extra circle-like blob at " + at(c.centres[k]) + ", " + core::fixed(c.diam[k], 0) +
             " px across, is not part of the target (dust or a stray mark?).";
  }
  return "";
}

// Refines the matched circles and checks each fit (saturation, focus) and the motion blur over all; "" when good.
std::string refine_circles(const cv::Mat& grey, const Target& target, const DetectorOptions& opt, double fs,
                           const Match& best, Detection& det) {
  const int nt = static_cast<int>(target.circles.size());
  RefineOptions ro = opt.refine;
  ro.full_scale = fs;
  det.circles.resize(nt);
  double aniso_sum = 0;
  Eigen::Vector2d aniso_dir = Eigen::Vector2d::Zero();
  for (int i = 0; i < nt; ++i) {
    const Blob& b = det.blobs[best.pick[i]];
    DetectedCircle& dc = det.circles[i];
    dc.id = target.circles[i].id;
    dc.nominal_diameter_m = target.circles[i].diameter_m;
    dc.fit = refine_dot(grey, b.ellipse, ro);
    const std::string who = circle_name(target.circles[i]) + " at " + at(b.ellipse.center_px);
    if (!dc.fit.ok) return who + " " + dc.fit.error + ".";
    if (dc.fit.clipped_fraction > opt.max_clipped_fraction)
      return who + " is saturated (" + core::fixed(dc.fit.clipped_fraction * 100, 1) +
             " % of its pixels at full scale): reduce exposure.";
    if (dc.fit.blur_px > opt.max_blur_px)
      return "the image is out of focus (" + who + " has an edge blur of " + core::fixed(dc.fit.blur_px, 1) + " px).";
    aniso_sum += dc.fit.blur_anisotropy;
    aniso_dir += Eigen::Vector2d(std::cos(2 * dc.fit.blur_direction_rad), std::sin(2 * dc.fit.blur_direction_rad));
  }
  const double aniso = aniso_sum / nt;
  if (aniso > opt.max_blur_anisotropy) {
    const double dir = 0.5 * std::atan2(aniso_dir.y(), aniso_dir.x()) * 180 / M_PI;
    return "the image has motion blur (edges are " + core::fixed(aniso, 2) + " times more blurred along " +
           core::fixed(dir, 0) + " deg than across): the plate or camera moved during the exposure.";
  }
  return "";
}

// Each refined circle's edge residual, and the identification again with the refined centres and diameters.
std::string check_refined(const Layout& lay, const Detection& det) {
  const int nt = lay.nt;
  for (int i = 0; i < nt; ++i) {
    const auto& f = det.circles[i].fit;
    if (f.residual_px > std::max(lay.opt.max_residual_px, 4 * f.residual_noise_px))
      return circle_name(lay.target.circles[i]) + " at " + at(f.ellipse.center_px) + " is not an ellipse (edge residual " +
             core::fixed(f.residual_px, 3) + " px): part of its edge is covered, dirty or damaged.";
  }
  std::vector<Eigen::Vector2d> rc(nt);
  std::vector<double> rd(nt);
  std::vector<int> id(nt);
  for (int i = 0; i < nt; ++i) rc[i] = det.circles[i].fit.ellipse.center_px, rd[i] = det.circles[i].fit.diameter_px, id[i] = i;
  Match m;
  if (!lay.evaluate(id, rc, rd, m))
    return "the refined circles no longer match the target's layout and diameters (layout off by " +
           core::fixed(m.geo_rel * 100, 1) + " %, sizes by " + core::fixed(m.diam_dev * 100, 1) + " %).";
  return "";
}

// The image-level checks; "" when the image can hold a detection.
std::string check_input(const cv::Mat& grey, const Target& target, double* fs) {
  if (grey.empty()) return "the image is empty (no pixels).";
  if (grey.channels() != 1 || (grey.depth() != CV_8U && grey.depth() != CV_16U))
    return "the image must be 8- or 16-bit grey.";
  *fs = full_scale_of(grey);
  if (auto why = check_image_usable(grey, *fs); !why.empty()) return why + ".";
  if (target.circles.size() < 3) return "the target has fewer than 3 circles.";
  return "";
}

// The coarse blobs of the image inside `region` (full-image coordinates; touching the region's edge counts as
// touching the border).
std::vector<Blob> blobs_in(const cv::Mat& grey, double fs, const BlobOptions& opt, const cv::Rect& region) {
  if (region == cv::Rect(0, 0, grey.cols, grey.rows)) return find_dark_blobs(grey, fs, opt);
  std::vector<Blob> blobs = find_dark_blobs(grey(region), fs, opt);
  for (Blob& b : blobs) {
    b.ellipse.center_px += Eigen::Vector2d(region.x, region.y);
    b.bbox += region.tl();
  }
  return blobs;
}

// The detection with the coarse search inside `region`.
Detection detect_in(const cv::Mat& grey, const Target& target, const DetectorOptions& opt, double fs,
                    const cv::Rect& region) {
  Detection det;
  det.blobs = blobs_in(grey, fs, opt.blobs, region);
  const Candidates c = sort_blobs(det.blobs);
  const int nt = static_cast<int>(target.circles.size());
  if (det.error = count_error(c, nt, opt.max_candidates); !det.error.empty()) return det;
  const Layout lay(target, opt);
  std::vector<Match> passing;
  Match best_fail;
  enumerate_matches(lay, c, passing, best_fail);
  if (passing.empty()) {
    det.error = no_match_error(c, nt, best_fail);
    return det;
  }
  std::sort(passing.begin(), passing.end(), [](const Match& a, const Match& b) { return a.score < b.score; });
  if (det.error = ambiguity_error(lay, c, passing); !det.error.empty()) return det;
  const Match& best = passing.front();
  if (det.error = refine_circles(grey, target, opt, fs, best, det); !det.error.empty()) return det;
  if (det.error = check_refined(lay, det); !det.error.empty()) return det;
  // Scale from the polygon's sides.
  double sum_m = 0, sum_px = 0;
  for (auto [i, j] : polygon_sides(target)) {
    sum_m += (target.circles[i].center_m - target.circles[j].center_m).norm();
    sum_px += (det.circles[i].fit.ellipse.center_px - det.circles[j].fit.ellipse.center_px).norm();
  }
  det.scale_m_per_px = sum_m / sum_px;
  det.ok = true;
  return det;
}

}  // namespace

void DetectorOptions::check() const {
  blobs.check();
  refine.check();
  auto fail = [](const std::string& why) { throw std::invalid_argument("detector options: " + why + "."); };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(geometry_tolerance)) fail("geometry_tolerance must be positive");
  if (!positive(diameter_tolerance)) fail("diameter_tolerance must be positive");
  // the limits may be infinite (no limit: the processing flags these itself)
  if (!(max_residual_px > 0)) fail("max_residual_px must be a positive number of pixels");
  if (!(max_blur_anisotropy >= 1)) fail("max_blur_anisotropy must be at least 1");
  if (!(max_blur_px > 0)) fail("max_blur_px must be a positive number of pixels");
  if (!(max_clipped_fraction >= 0 && max_clipped_fraction <= 1)) fail("max_clipped_fraction must be in [0, 1]");
  if (!(std::isfinite(stray_blob_min_fraction) && stray_blob_min_fraction >= 0)) fail("stray_blob_min_fraction must be 0 or positive");
  if (max_candidates < 1) fail("max_candidates must be at least 1");
}

Detection detect_target(const cv::Mat& grey, const Target& target, const DetectorOptions& opt) {
  opt.check();
  Detection det;
  double fs = 0;
  if (det.error = check_input(grey, target, &fs); !det.error.empty()) return det;
  const cv::Rect image(0, 0, grey.cols, grey.rows);
  const cv::Rect region = opt.search_region_px & image;
  if (region.area() > 0 && region != image) {
    Detection d = detect_in(grey, target, opt, fs, region);
    if (d.ok) return d;
  }
  return detect_in(grey, target, opt, fs, image);
}

cv::Rect search_region_around(const Detection& d, double margin_px) {
  if (!d.ok || d.circles.empty()) return {};
  double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
  for (const auto& c : d.circles) {
    const Eigen::Vector2d& p = c.fit.ellipse.center_px;
    const double r = c.fit.ellipse.a_px + margin_px;
    x0 = std::min(x0, p.x() - r), y0 = std::min(y0, p.y() - r);
    x1 = std::max(x1, p.x() + r), y1 = std::max(y1, p.y() + r);
  }
  const int xi = static_cast<int>(std::floor(x0)), yi = static_cast<int>(std::floor(y0));
  return cv::Rect(xi, yi, static_cast<int>(std::ceil(x1)) - xi + 1, static_cast<int>(std::ceil(y1)) - yi + 1);
}

std::vector<CircleDisplacement> displacements(const Detection& before, const Detection& after) {
  std::vector<CircleDisplacement> out;
  for (const auto& b : before.circles)
    for (const auto& a : after.circles)
      if (a.id == b.id) {
        CircleDisplacement d;
        d.id = a.id;
        d.displacement_px = a.fit.ellipse.center_px - b.fit.ellipse.center_px;
        d.cov_px2 = a.fit.center_cov_px2 + b.fit.center_cov_px2;
        out.push_back(d);
      }
  return out;
}

}  // namespace stiffscope::vision
