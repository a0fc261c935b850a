#include "stiffscope/vision/detector.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "stiffscope/vision/image_io.hpp"

namespace stiffscope::vision {
namespace {

std::string fmt(const char* f, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, a);
  return buf;
}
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
    return "the image is black (its brightest pixels are at " + fmt("%.0f", p999 * 100.0 / 255) +
           " % of full scale): no light reaches the sensor";
  if (sat_frac > 0.10)
    return "the image is saturated (" + fmt("%.0f", sat_frac * 100) + " % of its pixels at full scale): reduce exposure";
  if (p999 - p01 < 0.06 * 255) return "the image is nearly uniform (no contrast): nothing dark in view, or far out of focus";
  return "";
}

Detection detect_target(const cv::Mat& grey, const Target& target, const DetectorOptions& opt) {
  Detection det;
  if (grey.empty()) {
    det.error = "the image is empty (no pixels).";
    return det;
  }
  if (grey.channels() != 1 || (grey.depth() != CV_8U && grey.depth() != CV_16U)) {
    det.error = "the image must be 8- or 16-bit grey.";
    return det;
  }
  const double fs = full_scale_of(grey);
  if (auto why = check_image_usable(grey, fs); !why.empty()) {
    det.error = why + ".";
    return det;
  }
  const int nt = static_cast<int>(target.circles.size());
  if (nt < 3) {
    det.error = "the target has fewer than 3 circles.";
    return det;
  }
  det.blobs = find_dark_blobs(grey, fs, opt.blobs);
  std::vector<int> cand, border;
  for (int i = 0; i < static_cast<int>(det.blobs.size()); ++i) {
    const auto& b = det.blobs[i];
    if (b.touches_border) {
      border.push_back(i);
      continue;
    }
    if (b.roundness > 0.6 && b.fill > 0.8 && b.fill < 1.2) cand.push_back(i);
  }
  const int n = static_cast<int>(cand.size());
  auto border_error = [&]() {
    return "a circle is cut by the image border near " + at(det.blobs[border[0]].ellipse.center_px) +
           ": move the target into the field of view.";
  };
  if (n > opt.max_candidates) {
    det.error = "too many circle-like blobs in view (" + std::to_string(n) + "): the target cannot be identified.";
    return det;
  }
  if (n < nt) {
    if (!border.empty()) det.error = border_error();
    else if (n == 0) det.error = "the target pattern is missing: no circle-like blob found.";
    else
      det.error = "only " + std::to_string(n) + " circle-like blob" + (n == 1 ? "" : "s") + " found, the target has " +
                  std::to_string(nt) + " circles.";
    return det;
  }

  // Affine least squares plate -> image for a fixed set of plate points: A^T = P * Y with P = (X^T X)^-1 X^T.
  Eigen::MatrixXd X(nt, 3);
  for (int i = 0; i < nt; ++i) X.row(i) << target.circles[i].center_m.x(), target.circles[i].center_m.y(), 1;
  const Eigen::MatrixXd P = (X.transpose() * X).ldlt().solve(X.transpose());
  double size_m = 0;
  for (int i = 0; i < nt; ++i)
    for (int j = 0; j < i; ++j) size_m = std::max(size_m, (target.circles[i].center_m - target.circles[j].center_m).norm());
  auto evaluate = [&](const std::vector<int>& pick, const std::vector<Eigen::Vector2d>& centres,
                      const std::vector<double>& diam, Match& m) {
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
  };
  std::vector<Eigen::Vector2d> centres(det.blobs.size());
  std::vector<double> diam(det.blobs.size());
  for (size_t i = 0; i < det.blobs.size(); ++i) centres[i] = det.blobs[i].ellipse.center_px, diam[i] = det.blobs[i].diameter_px;

  std::vector<Match> passing;
  Match best_fail;
  best_fail.score = std::numeric_limits<double>::infinity();
  std::vector<int> pick(nt);
  std::vector<char> used(det.blobs.size(), 0);
  std::function<void(int)> rec = [&](int level) {
    if (level == nt) {
      Match m;
      if (evaluate(pick, centres, diam, m)) passing.push_back(m);
      else if (m.pick.size() == static_cast<size_t>(nt) && m.score < best_fail.score) best_fail = m;
      return;
    }
    for (int c : cand) {
      if (used[c]) continue;
      used[c] = 1;
      pick[level] = c;
      rec(level + 1);
      used[c] = 0;
    }
  };
  rec(0);
  if (passing.empty()) {
    if (!border.empty()) det.error = border_error();
    else if (std::isfinite(best_fail.score))
      det.error = "no " + std::to_string(nt) + " of the " + std::to_string(n) +
                  " circle-like blobs match the target's layout and diameters (best: layout off by " +
                  fmt("%.1f", best_fail.geo_rel * 100) + " %, sizes off by " + fmt("%.1f", best_fail.diam_dev * 100) +
                  " %).";
    else det.error = "no " + std::to_string(nt) + " of the " + std::to_string(n) +
                     " circle-like blobs match the target's layout (all arrangements are mirrored).";
    return det;
  }
  std::sort(passing.begin(), passing.end(), [](const Match& a, const Match& b) { return a.score < b.score; });
  const Match& best = passing.front();
  // Another acceptable arrangement with a different blob for some id: ambiguous.
  for (size_t k = 1; k < passing.size(); ++k) {
    for (int i = 0; i < nt; ++i) {
      if (passing[k].pick[i] != best.pick[i]) {
        const int other = passing[k].pick[i];
        const bool other_in_best = std::find(best.pick.begin(), best.pick.end(), other) != best.pick.end();
        if (other_in_best) continue;  // a relabelling of the same blobs, not a second candidate
        det.error = "two candidates for " + circle_name(target.circles[i]) + ": blobs at " +
                    at(centres[best.pick[i]]) + " and " + at(centres[other]) + ".";
        return det;
      }
    }
  }
  const double s_best = std::sqrt(best.A(0, 0) * best.A(1, 1) - best.A(0, 1) * best.A(1, 0));
  double min_short = std::numeric_limits<double>::infinity();
  for (auto [i, j] : polygon_sides(target))
    min_short = std::min(min_short, (target.circles[i].center_m - target.circles[j].center_m).norm());
  double smallest_d = std::numeric_limits<double>::infinity();
  for (int i = 0; i < nt; ++i) smallest_d = std::min(smallest_d, diam[best.pick[i]]);
  for (int c : cand) {
    if (std::find(best.pick.begin(), best.pick.end(), c) != best.pick.end()) continue;
    // near where some circle is expected, with about its size?
    for (int i = 0; i < nt; ++i) {
      const Eigen::Vector2d pred = best.A * target.circles[i].center_m.homogeneous();
      const double dpred = target.circles[i].diameter_m * s_best * best.ratio;
      if ((centres[c] - pred).norm() < 0.3 * min_short * s_best &&
          std::abs(diam[c] / dpred - 1) < 2 * opt.diameter_tolerance) {
        det.error = "two candidates for " + circle_name(target.circles[i]) + ": blobs at " +
                    at(centres[best.pick[i]]) + " and " + at(centres[c]) + ".";
        return det;
      }
    }
    if (diam[c] >= opt.stray_blob_min_fraction * smallest_d) {
      det.error = "an extra circle-like blob at " + at(centres[c]) + ", " + fmt("%.0f", diam[c]) +
                  " px across, is not part of the target (dust or a stray mark?).";
      return det;
    }
  }

  // Refine.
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
    if (!dc.fit.ok) {
      det.error = who + " " + dc.fit.error + ".";
      return det;
    }
    if (dc.fit.clipped_fraction > opt.max_clipped_fraction) {
      det.error = who + " is saturated (" + fmt("%.1f", dc.fit.clipped_fraction * 100) +
                  " % of its pixels at full scale): reduce exposure.";
      return det;
    }
    if (dc.fit.blur_px > opt.max_blur_px) {
      det.error = "the image is out of focus (" + who + " has an edge blur of " + fmt("%.1f", dc.fit.blur_px) + " px).";
      return det;
    }
    aniso_sum += dc.fit.blur_anisotropy;
    aniso_dir += Eigen::Vector2d(std::cos(2 * dc.fit.blur_direction_rad), std::sin(2 * dc.fit.blur_direction_rad));
  }
  const double aniso = aniso_sum / nt;
  if (aniso > opt.max_blur_anisotropy) {
    const double dir = 0.5 * std::atan2(aniso_dir.y(), aniso_dir.x()) * 180 / M_PI;
    det.error = "the image has motion blur (edges are " + fmt("%.2f", aniso) + " times more blurred along " +
                fmt("%.0f", dir) + " deg than across): the plate or camera moved during the exposure.";
    return det;
  }
  for (int i = 0; i < nt; ++i) {
    const auto& f = det.circles[i].fit;
    if (f.residual_px > std::max(opt.max_residual_px, 4 * f.residual_noise_px)) {
      det.error = circle_name(target.circles[i]) + " at " + at(f.ellipse.center_px) +
                  " is not an ellipse (edge residual " + fmt("%.3f", f.residual_px) +
                  " px): part of its edge is covered, dirty or damaged.";
      return det;
    }
  }
  // Re-check the identification with the refined centres and diameters.
  {
    std::vector<Eigen::Vector2d> rc(nt);
    std::vector<double> rd(nt);
    std::vector<int> id(nt);
    for (int i = 0; i < nt; ++i) rc[i] = det.circles[i].fit.ellipse.center_px, rd[i] = det.circles[i].fit.diameter_px, id[i] = i;
    Match m;
    if (!evaluate(id, rc, rd, m)) {
      det.error = "the refined circles no longer match the target's layout and diameters (layout off by " +
                  fmt("%.1f", m.geo_rel * 100) + " %, sizes by " + fmt("%.1f", m.diam_dev * 100) + " %).";
      return det;
    }
  }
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
