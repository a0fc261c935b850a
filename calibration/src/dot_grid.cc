// The dot-grid detector: dark blobs (vision::find_dark_blobs), the lattice they form (grown from the best-shaped
// seed with local lattice vectors, so perspective, steep tilts, in-plane rotation and lens distortion do not matter),
// the three donut markers' L (or the whole grid when there are no markers), and each dot's sub-pixel ellipse
// (vision::refine_dot).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <set>
#include <opencv2/imgproc.hpp>
#include <queue>

#include "stiffscope/analysis/statistics.hpp"
#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/vision/blobs.hpp"
#include "stiffscope/vision/dot_refine.hpp"
#include "stiffscope/vision/image_io.hpp"

namespace stiffscope::calibration {
namespace {

using vision::Blob;

struct Node {
  int blob = -1;
  Eigen::Vector2d a = Eigen::Vector2d::Zero(), b = Eigen::Vector2d::Zero();  // local lattice vectors (i, j)
};

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

// The lattice the candidates form: (i, j) -> candidate index. Grown breadth-first from `seed` with the basis (e1, e2);
// each new dot's position is predicted from its labelled neighbour's local lattice vectors.
std::map<std::pair<int, int>, Node> grow_lattice(const std::vector<Blob>& c, int seed, Eigen::Vector2d e1,
                                                 Eigen::Vector2d e2) {
  std::map<std::pair<int, int>, Node> lab;
  std::vector<char> taken(c.size(), 0);
  auto nearest = [&](const Eigen::Vector2d& p, double tol, const Blob& from) {
    int best = -1;
    double bd = tol;
    for (size_t k = 0; k < c.size(); ++k) {
      if (taken[k]) continue;
      const double d = (c[k].ellipse.center_px - p).norm();
      const double size_ratio = c[k].diameter_px / from.diameter_px;
      if (d < bd && size_ratio > 0.6 && size_ratio < 1.67) bd = d, best = static_cast<int>(k);
    }
    return best;
  };
  std::queue<std::pair<int, int>> q;
  lab[{0, 0}] = {seed, e1, e2};
  taken[seed] = 1;
  q.push({0, 0});
  while (!q.empty()) {
    const auto [i, j] = q.front();
    q.pop();
    Node& n = lab[{i, j}];
    const Eigen::Vector2d p = c[n.blob].ellipse.center_px;
    auto local = [&](int di, int dj, const Eigen::Vector2d& dflt) {
      auto it = lab.find({i + di, j + dj});
      if (it != lab.end()) return Eigen::Vector2d(c[it->second.blob].ellipse.center_px - p);
      it = lab.find({i - di, j - dj});
      if (it != lab.end()) return Eigen::Vector2d(p - c[it->second.blob].ellipse.center_px);
      return dflt;
    };
    n.a = local(1, 0, n.a);
    n.b = local(0, 1, n.b);
    const Eigen::Vector2d a = n.a, b = n.b;
    const double tol = 0.3 * std::min(a.norm(), b.norm());
    const std::pair<int, int> nb[4] = {{i + 1, j}, {i - 1, j}, {i, j + 1}, {i, j - 1}};
    const Eigen::Vector2d pr[4] = {p + a, p - a, p + b, p - b};
    for (int k = 0; k < 4; ++k) {
      if (lab.count(nb[k])) continue;
      const int m = nearest(pr[k], tol, c[n.blob]);
      if (m < 0) continue;
      taken[m] = 1;
      lab[nb[k]] = {m, a, b};
      q.push(nb[k]);
    }
  }
  // Local lattice vectors of every node from its final neighbours (for the size estimate).
  for (auto& [ij, n] : lab) {
    const Eigen::Vector2d p = c[n.blob].ellipse.center_px;
    auto vec = [&](int di, int dj, const Eigen::Vector2d& dflt) {
      auto f = lab.find({ij.first + di, ij.second + dj});
      auto r = lab.find({ij.first - di, ij.second - dj});
      if (f != lab.end() && r != lab.end())
        return Eigen::Vector2d((c[f->second.blob].ellipse.center_px - c[r->second.blob].ellipse.center_px) / 2);
      if (f != lab.end()) return Eigen::Vector2d(c[f->second.blob].ellipse.center_px - p);
      if (r != lab.end()) return Eigen::Vector2d(p - c[r->second.blob].ellipse.center_px);
      return dflt;
    };
    n.a = vec(1, 0, n.a);
    n.b = vec(0, 1, n.b);
  }
  return lab;
}

// The seed: a candidate whose four nearest neighbours form a parallelogram cross (two opposite pairs), the one
// nearest the candidates' centroid. Returns -1 when there is none; sets the basis.
int find_seed(const std::vector<Blob>& c, Eigen::Vector2d* e1, Eigen::Vector2d* e2) {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const auto& b : c) centroid += b.ellipse.center_px;
  centroid /= std::max<size_t>(1, c.size());
  std::vector<int> order(c.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int x, int y) {
    return (c[x].ellipse.center_px - centroid).squaredNorm() < (c[y].ellipse.center_px - centroid).squaredNorm();
  });
  for (int s : order) {
    const Eigen::Vector2d p = c[s].ellipse.center_px;
    std::vector<std::pair<double, int>> d;
    for (size_t k = 0; k < c.size(); ++k)
      if (static_cast<int>(k) != s) d.push_back({(c[k].ellipse.center_px - p).norm(), static_cast<int>(k)});
    if (d.size() < 4) return -1;
    std::partial_sort(d.begin(), d.begin() + 4, d.end());
    Eigen::Vector2d v[4];
    for (int k = 0; k < 4; ++k) v[k] = c[d[k].second].ellipse.center_px - p;
    // pair each vector with its most opposite partner
    int partner = -1;
    double best = 1;
    for (int k = 1; k < 4; ++k) {
      const double cosang = v[0].normalized().dot(v[k].normalized());
      if (cosang < best) best = cosang, partner = k;
    }
    if (best > -0.85) continue;
    int o1 = -1, o2 = -1;
    for (int k = 1; k < 4; ++k)
      if (k != partner) (o1 < 0 ? o1 : o2) = k;
    if (v[o1].normalized().dot(v[o2].normalized()) > -0.85) continue;
    const Eigen::Vector2d a = (v[0] - v[partner]) / 2, b = (v[o1] - v[o2]) / 2;
    if ((v[0] + v[partner]).norm() > 0.35 * a.norm() || (v[o1] + v[o2]).norm() > 0.35 * b.norm()) continue;
    if (std::abs(cross2(a.normalized(), b.normalized())) < 0.3) continue;  // not a lattice cross
    *e1 = a;
    *e2 = cross2(a, b) > 0 ? b : Eigen::Vector2d(-b);
    return s;
  }
  return -1;
}

// Whether a dark blob has a light hole at its centre (a donut marker): the brightest level near the centre
// (rho < 0.2 of the blob's ellipse, at least the nearest pixel) is nearer the background (median at rho 1.4-1.6)
// than the dark ring (median at rho 0.55-0.75).
bool has_light_centre(const cv::Mat& grey, const Blob& b) {
  const vision::Ellipse& e = b.ellipse;
  const double ca = std::cos(e.angle_rad), sa = std::sin(e.angle_rad);
  std::vector<double> centre, ring, bg;
  const int reach = static_cast<int>(std::ceil(1.6 * e.a_px)) + 1;
  const int x0 = std::max(0, static_cast<int>(e.center_px.x()) - reach), x1 = std::min(grey.cols - 1, static_cast<int>(e.center_px.x()) + reach);
  const int y0 = std::max(0, static_cast<int>(e.center_px.y()) - reach), y1 = std::min(grey.rows - 1, static_cast<int>(e.center_px.y()) + reach);
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const double dx = x - e.center_px.x(), dy = y - e.center_px.y();
      const double u = (ca * dx + sa * dy) / e.a_px, v = (-sa * dx + ca * dy) / e.b_px;
      const double rho = std::sqrt(u * u + v * v);
      const double level = grey.depth() == CV_8U ? grey.at<uint8_t>(y, x) : grey.at<uint16_t>(y, x);
      if (rho < 0.2 || (std::abs(dx) <= 0.5 && std::abs(dy) <= 0.5)) centre.push_back(level);
      else if (rho > 0.55 && rho < 0.75) ring.push_back(level);
      else if (rho > 1.4 && rho < 1.6) bg.push_back(level);
    }
  if (centre.empty() || ring.empty() || bg.empty()) return false;
  return *std::max_element(centre.begin(), centre.end()) > 0.5 * (analysis::median(ring, 0) + analysis::median(bg, 0));
}

// What the search for the dots' size saw (for the message of a refusal): the dark blobs, their sizes, the largest
// group of round ones of similar size.
struct SizeSurvey {
  double diameter_px = 0;  // the dots' diameter; 0 when there is no group of at least 6 similar round blobs
  int blobs = 0, round = 0, group = 0;
  double min_px = 0, max_px = 0;
};

// "5 dark blobs (12-70 px across, 4 round)": what a refusal says it saw.
std::string blobs_seen(int blobs, double min_px, double max_px, int round) {
  if (blobs == 0) return "no dark blobs";
  char b[160];
  if (blobs == 1) std::snprintf(b, sizeof b, "1 dark blob (%.0f px across, %s)", min_px, round ? "round" : "not round");
  else std::snprintf(b, sizeof b, "%d dark blobs (%.0f-%.0f px across, %d round)", blobs, min_px, max_px, round);
  return b;
}

std::string blobs_seen(const std::vector<Blob>& bl) {
  double lo = 1e300, hi = 0;
  int round = 0;
  for (const auto& b : bl) lo = std::min(lo, b.diameter_px), hi = std::max(hi, b.diameter_px), round += b.roundness > 0.4;
  return blobs_seen(static_cast<int>(bl.size()), lo, hi, round);
}

// The diameter of the dots: the most common size among round, filled dark blobs, found on an image reduced to
// ~480 px (so paper texture and specks vanish and the local background covers big dots), or at full size when the
// dots are too small for that.
SizeSurvey dominant_dot_diameter_px(const cv::Mat& grey, double fs, double min_diameter_px) {
  auto mode_of = [](const std::vector<Blob>& bl, double scale) {
    SizeSurvey sv;
    sv.blobs = static_cast<int>(bl.size());
    sv.min_px = 1e300;
    std::vector<double> logd;
    for (const auto& b : bl) {
      sv.min_px = std::min(sv.min_px, b.diameter_px / scale), sv.max_px = std::max(sv.max_px, b.diameter_px / scale);
      if (b.roundness > 0.4 && !b.touches_border) logd.push_back(std::log(b.diameter_px / scale));
    }
    sv.round = static_cast<int>(logd.size());
    std::sort(logd.begin(), logd.end());
    // the densest window of +-15 % in diameter
    size_t best = 0, lo = 0, at = 0;
    for (size_t hi = 0; hi < logd.size(); ++hi) {
      while (logd[hi] - logd[lo] > 0.3) ++lo;
      if (hi - lo + 1 > best) best = hi - lo + 1, at = (lo + hi) / 2;
    }
    sv.group = static_cast<int>(best);
    sv.diameter_px = best >= 6 ? std::exp(logd[at]) : 0.0;
    return sv;
  };
  const double s = std::min(1.0, 480.0 / std::min(grey.cols, grey.rows));
  if (s < 1) {
    cv::Mat small;
    cv::resize(grey, small, cv::Size(), s, s, cv::INTER_AREA);
    vision::BlobOptions bo;
    bo.min_diameter_px = 5;
    bo.max_diameter_px = std::min(small.cols, small.rows) / 4.0;
    bo.decimation = 1;
    const SizeSurvey sv = mode_of(vision::find_dark_blobs(small, fs, bo), s);
    if (sv.diameter_px > 0 && sv.diameter_px * s >= 8) return sv;
  }
  vision::BlobOptions bo;
  bo.min_diameter_px = min_diameter_px;
  return mode_of(vision::find_dark_blobs(grey, fs, bo), 1.0);
}

int sign(int v) { return (v > 0) - (v < 0); }

class DotGridTarget final : public CalibrationTarget {
 public:
  explicit DotGridTarget(TargetSpec s) : CalibrationTarget(std::move(s)) {}

  double dot_radius_m() const override { return spec_.dot_diameter_m / 2; }

  TargetDetection detect(const cv::Mat& grey, const DetectOptions& opt) const override {
    TargetDetection out;
    auto none = [&](const std::string& why) {
      out.found = false;
      out.reason = why;
      out.points.clear();
      return out;
    };
    if (grey.empty()) return none("the image is empty");
    const double fs = opt.full_scale > 0 ? opt.full_scale : vision::full_scale_of(grey);
    const SizeSurvey survey = dominant_dot_diameter_px(grey, fs, opt.min_dot_diameter_px);
    const double typical = survey.diameter_px;
    if (typical <= 0)
      return none("no grid of dots found: " + blobs_seen(survey.blobs, survey.min_px, survey.max_px, survey.round) + ", at most " +
                  std::to_string(survey.group) + " round ones of similar size (within +-15 %), and a grid needs 6");
    vision::BlobOptions bo;
    bo.min_diameter_px = std::max(opt.min_dot_diameter_px, 0.4 * typical);
    bo.max_diameter_px = 2.5 * typical;
    bo.decimation = std::clamp(static_cast<int>(typical / 12), 1, 8);
    const std::vector<Blob> blobs = vision::find_dark_blobs(grey, fs, bo);
    // Candidates: round enough for a circle seen at up to ~70 degrees.
    std::vector<Blob> cand;
    for (const auto& b : blobs) {
      if (b.roundness <= 0.3) {
        ++out.ignored_blobs;
        continue;
      }
      cand.push_back(b);
    }
    char dots[64];
    std::snprintf(dots, sizeof dots, "dots of about %.0f px", typical);
    const std::string seen = blobs_seen(blobs) + " near the size of " + dots;
    if (cand.size() < 5) return none("no grid of dots found: " + seen + ", " + std::to_string(cand.size()) + " of them round enough for a dot, and a grid needs 5");
    Eigen::Vector2d e1, e2;
    const int seed = find_seed(cand, &e1, &e2);
    if (seed < 0) return none("no grid of dots found: " + seen + ", but no dot has four neighbours on a lattice");
    auto lab = grow_lattice(cand, seed, e1, e2);
    if (static_cast<int>(lab.size()) < opt.min_points)
      return none("only " + std::to_string(lab.size()) + " dots form a grid (of " + seen + "; at least " + std::to_string(opt.min_points) + " needed)");
    out.ignored_blobs += static_cast<int>(cand.size() - lab.size());

    // Lattice (i, j) -> target (x, y): a 2x2 signed permutation T and an origin o: xy = T (ij - o).
    Eigen::Matrix2i T = Eigen::Matrix2i::Identity();
    Eigen::Vector2i o(0, 0);
    std::vector<std::pair<int, int>> markers;
    std::vector<char> is_marker(cand.size(), 0);
    for (const auto& [ij, n] : lab)
      if (has_light_centre(grey, cand[n.blob])) markers.push_back(ij), is_marker[n.blob] = 1;
    if (spec_.donut) {
      std::string why;
      if (!find_l(markers, &T, &o, &why)) return none(why);
    } else {
      if (!orient_full_grid(lab, &T, &o, &out.reason)) return none(out.reason);
    }

    std::vector<double> diam, ratio;
    refine_dots(grey, fs, typical, blobs, cand, lab, is_marker, T, o, out, diam, ratio);
    if (static_cast<int>(out.points.size()) < opt.min_points)
      return none("only " + std::to_string(out.points.size()) + " dots could be measured (" +
                  std::to_string(out.dropped_at_border) + " cut by the image border, " +
                  std::to_string(out.failed_refinements) + " failed fits)");
    out.dot_diameter_px = analysis::median(diam, 0);
    out.dot_diameter_per_pitch = analysis::median(ratio, 0);
    out.found = true;
    return out;
  }

 private:
  // The sub-pixel ellipses of the lattice's dots (not the markers, not dots outside the printed grid) into
  // out.points, counting those cut by the border and the failed fits; their diameters and diameters per lattice cell.
  void refine_dots(const cv::Mat& grey, double fs, double typical, const std::vector<Blob>& blobs, const std::vector<Blob>& cand,
                   const std::map<std::pair<int, int>, Node>& lab, const std::vector<char>& is_marker, const Eigen::Matrix2i& T,
                   const Eigen::Vector2i& o, TargetDetection& out, std::vector<double>& diam, std::vector<double>& ratio) const {
    // Sub-pixel ellipses. Dots much larger than needed are refined on an image reduced by an integer factor (area
    // average, so the pixel model holds): dots stay >= 20 px across.
    const int f = std::clamp(static_cast<int>(std::floor(typical / 20)), 1, 8);
    cv::Mat work = grey;
    if (f > 1) cv::resize(grey(cv::Rect(0, 0, grey.cols / f * f, grey.rows / f * f)), work, cv::Size(grey.cols / f, grey.rows / f), 0, 0, cv::INTER_AREA);
    vision::RefineOptions ro;
    ro.full_scale = fs;
    ro.max_iterations = 10;
    // An ellipse in the refinement image's pixels (pixel centres at integers in both images).
    auto to_work = [f](vision::Ellipse e) {
      e.center_px = (e.center_px + Eigen::Vector2d(0.5, 0.5)) / f - Eigen::Vector2d(0.5, 0.5);
      e.a_px /= f, e.b_px /= f;
      return e;
    };
    // Every dark blob there: the neighbours each dot's fit keeps out of its window.
    std::vector<vision::Ellipse> dark;
    for (const Blob& d : blobs) dark.push_back(to_work(d.ellipse));
    std::vector<double> blurs;
    for (const auto& [ij, n] : lab) {
      const Blob& b = cand[n.blob];
      if (is_marker[n.blob]) continue;  // the donut markers anchor the frame; their centres are not measured
      const Eigen::Vector2i xy = T * (Eigen::Vector2i(ij.first, ij.second) - o);
      if (spec_.markers && !inside_grid(xy)) {
        ++out.ignored_blobs;
        continue;
      }
      if (b.touches_border) {
        ++out.dropped_at_border;
        continue;
      }
      const vision::Ellipse seed = to_work(b.ellipse);
      ro.neighbours.clear();
      for (const vision::Ellipse& e : dark)  // every other blob: refine_dot keeps those that reach its window
        if ((e.center_px - seed.center_px).norm() > 1e-9) ro.neighbours.push_back(e);
      if (blurs.size() >= 5) ro.initial_blur_px = analysis::median(blurs, 0);  // later dots start at the blur of the first ones
      vision::DotFit fit = vision::refine_dot(work, seed, ro);
      if (!fit.ok) {
        if (fit.failure == vision::DotFit::Failure::border) ++out.dropped_at_border;
        else ++out.failed_refinements;
        continue;
      }
      if (blurs.size() < 5) blurs.push_back(fit.blur_px);
      vision::Ellipse e = fit.ellipse;
      e.center_px = (e.center_px + Eigen::Vector2d(0.5, 0.5)) * f - Eigen::Vector2d(0.5, 0.5);
      e.a_px *= f, e.b_px *= f;
      const double fit_diameter_px = fit.diameter_px * f;
      // The fit must describe the blob it started from (not a neighbour, not a merged shape).
      if ((e.center_px - b.ellipse.center_px).norm() > 0.25 * b.diameter_px || std::abs(fit_diameter_px / b.diameter_px - 1) > 0.3) {
        ++out.failed_refinements;
        continue;
      }
      out.points.push_back({point_id(xy.x(), xy.y()), e.center_px, fit.center_cov_px2 * double(f * f)});
      diam.push_back(fit_diameter_px);
      const double cell = std::abs(cross2(n.a, n.b));
      if (cell > 0) ratio.push_back(2 * std::sqrt(e.a_px * e.b_px / cell));
    }
  }

  bool inside_grid(const Eigen::Vector2i& xy) const {
    const MarkerLayout& L = *spec_.markers;
    const Eigen::Vector2i a = L.x_end - L.corner, b = L.y_end - L.corner;
    const Eigen::Vector2i ex(sign(a.x()), sign(a.y())), ey(sign(b.x()), sign(b.y()));
    const Eigen::Vector2i g = L.corner + ex * xy.x() + ey * xy.y();
    return g.x() >= 0 && g.y() >= 0 && g.x() < spec_.cols && g.y() < spec_.rows;
  }

  // The donut markers' L. The lattice was grown in some basis of the image's lattice (under steep tilts the nearest
  // neighbours can be diagonals), so an arm is any multiple of a primitive lattice vector: the corner C is the
  // marker from which the others lie at la u and lb v with u, v primitive and [u v] unimodular (a basis of the
  // printed grid's rows and columns); x along the longer arm. T = [u v]^-1 maps lattice offsets to the L frame.
  bool find_l(const std::vector<std::pair<int, int>>& m, Eigen::Matrix2i* T, Eigen::Vector2i* o, std::string* why) const {
    if (m.size() < 3) {
      *why = "only " + std::to_string(m.size()) + " of the 3 donut markers found on the dot grid";
      return false;
    }
    struct Candidate {
      Eigen::Matrix2i T;
      Eigen::Vector2i o;
      int la, lb;
      bool axis_aligned;  // u and v are axes of the basis the lattice was grown in
    };
    std::vector<Candidate> cands;
    for (size_t c = 0; c < m.size(); ++c)
      for (size_t p = 0; p < m.size(); ++p)
        for (size_t q = 0; q < m.size(); ++q) {
          if (c == p || c == q || p == q) continue;
          const Eigen::Vector2i C(m[c].first, m[c].second);
          const Eigen::Vector2i a = Eigen::Vector2i(m[p].first, m[p].second) - C;
          const Eigen::Vector2i b = Eigen::Vector2i(m[q].first, m[q].second) - C;
          const int la = std::gcd(std::abs(a.x()), std::abs(a.y())), lb = std::gcd(std::abs(b.x()), std::abs(b.y()));
          if (la == 0 || lb == 0 || la <= lb) continue;  // x is the longer arm
          const Eigen::Vector2i u = a / la, v = b / lb;
          const int det = u.x() * v.y() - u.y() * v.x();
          if (det != 1 && det != -1) continue;
          Eigen::Matrix2i inv;  // [u v]^-1 = adj / det
          inv << v.y(), -v.x(), -u.y(), u.x();
          cands.push_back({inv * det, C, la, lb, u.cwiseAbs().sum() == 1 && v.cwiseAbs().sum() == 1});
        }
    // When the short arm divides the long one, the triangle of markers also reads as an L in a sheared basis; the
    // one along the lattice's own axes is then taken (the nearest neighbours are the grid's rows and columns unless
    // the view is very steep).
    if (cands.size() > 1) {
      std::vector<Candidate> aligned;
      for (const auto& k : cands)
        if (k.axis_aligned) aligned.push_back(k);
      if (aligned.size() == 1) cands = aligned;
    }
    if (cands.empty()) {
      *why = m.size() == 3 ? "the 3 donut markers do not form an L with arms of different lengths"
                           : "no 3 of the " + std::to_string(m.size()) + " donut-like blobs form an L";
      return false;
    }
    if (cands.size() > 1) {
      *why = std::to_string(m.size()) + " donut-like blobs form more than one L";
      return false;
    }
    const Candidate& k = cands[0];
    *T = k.T;
    *o = k.o;
    if (spec_.markers) {
      const MarkerLayout& L = *spec_.markers;
      const int sa = (L.x_end - L.corner).cwiseAbs().sum(), sb = (L.y_end - L.corner).cwiseAbs().sum();
      if (sa != k.la || sb != k.lb) {
        *why = "the donut markers' arms are " + std::to_string(k.la) + " and " + std::to_string(k.lb) + " pitches long, the target's " +
               std::to_string(sa) + " and " + std::to_string(sb);
        return false;
      }
    } else if (k.la >= spec_.cols || k.lb >= spec_.rows) {
      *why = "the donut markers' arms (" + std::to_string(k.la) + " and " + std::to_string(k.lb) + " pitches) do not fit a grid of " +
             std::to_string(spec_.cols) + "x" + std::to_string(spec_.rows) + " dots";
      return false;
    }
    return true;
  }

  // A grid without markers: the lattice must be exactly COLS x ROWS. The lattice was grown in some basis (see
  // find_l), so the grid's axes are found as the unimodular change of basis M (entries -2..2) under which the dots
  // fill a COLS x ROWS rectangle; of those, x along COLS signed to point along +u (or +v when it is nearly
  // vertical), y likewise along +v (or +u); the origin at the corner where x and y are smallest.
  bool orient_full_grid(const std::map<std::pair<int, int>, Node>& lab, Eigen::Matrix2i* T, Eigen::Vector2i* o,
                        std::string* why) const {
    const std::string grid = std::to_string(spec_.cols) + "x" + std::to_string(spec_.rows);
    if (static_cast<int>(lab.size()) != spec_.cols * spec_.rows) {
      *why = std::to_string(lab.size()) + " dots form a lattice, not the " + std::to_string(spec_.cols * spec_.rows) +
             " of the " + grid + " grid (a grid without markers must be seen whole)";
      return false;
    }
    Eigen::Vector2d sum_a = Eigen::Vector2d::Zero(), sum_b = Eigen::Vector2d::Zero();
    for (const auto& [ij, n] : lab) sum_a += n.a, sum_b += n.b;
    double best = -2;
    for (int m00 = -2; m00 <= 2; ++m00)
      for (int m01 = -2; m01 <= 2; ++m01)
        for (int m10 = -2; m10 <= 2; ++m10)
          for (int m11 = -2; m11 <= 2; ++m11) {
            const int det = m00 * m11 - m01 * m10;
            if (det != 1 && det != -1) continue;
            Eigen::Matrix2i M;
            M << m00, m01, m10, m11;
            Eigen::Vector2i lo(1 << 20, 1 << 20), hi(-(1 << 20), -(1 << 20));
            for (const auto& [ij, n] : lab) {
              const Eigen::Vector2i q = M * Eigen::Vector2i(ij.first, ij.second);
              lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
            }
            if (hi.x() - lo.x() + 1 != spec_.cols || hi.y() - lo.y() + 1 != spec_.rows) continue;
            Eigen::Matrix2i Minv;
            Minv << m11, -m01, -m10, m00;
            Minv *= det;
            const Eigen::Vector2d X = Minv(0, 0) * sum_a + Minv(1, 0) * sum_b, Y = Minv(0, 1) * sum_a + Minv(1, 1) * sum_b;
            const bool sx = (std::abs(X.x()) >= std::abs(X.y()) ? X.x() : X.y()) > 0;
            const bool sy = (std::abs(Y.y()) >= std::abs(Y.x()) ? Y.y() : Y.x()) > 0;
            if (!sx || !sy) continue;
            const double score = X.normalized().x() + Y.normalized().y();
            if (score <= best) continue;
            best = score;
            *T = M;
            *o = Minv * lo;
          }
    if (best < -1) {
      *why = "the dots do not form the " + grid + " grid (a grid without markers must be seen whole)";
      return false;
    }
    return true;
  }
};

}  // namespace

std::unique_ptr<CalibrationTarget> make_dot_grid_target(const TargetSpec& spec);
std::unique_ptr<CalibrationTarget> make_dot_grid_target(const TargetSpec& spec) {
  return std::make_unique<DotGridTarget>(spec);
}

}  // namespace stiffscope::calibration
