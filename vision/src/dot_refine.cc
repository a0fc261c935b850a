#include "stiffscope/vision/dot_refine.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace stiffscope::vision {
namespace {

constexpr int NP = 10;  // cx, cy, m11, m12, m22, sigma, b0, bx, by, k
using Vec = Eigen::Matrix<double, NP, 1>;
using Mat = Eigen::Matrix<double, NP, NP>;
constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;
constexpr double kGradScale = 0.05;  // illumination-gradient parameters are per 20 px (keeps H well scaled)

struct Pixel {
  double x, y, v;
  double u = 0, w = 0;  // kGradScale (x - x0, y - y0): the illumination gradient's regressors
};

// The model at one pixel; J (if given) receives dI/dp. Returns false where the distance is undefined.
struct Model {
  const Vec& p;
  double x0, y0;
  double R, D, cR, s;
  explicit Model(const Vec& pp, double x0_, double y0_) : p(pp), x0(x0_), y0(y0_) {
    D = p[2] * p[4] - p[3] * p[3];
    R = std::pow(D, -0.25);
    s = p[5];
    cR = -s * s / (2 * R * R);
  }
  // signed distance with curvature correction; also the edge normal (g1, g2)
  bool distance(double x, double y, double& de, double& g1, double& g2) const {
    const double dx = x - p[0], dy = y - p[1];
    g1 = p[2] * dx + p[3] * dy;
    g2 = p[3] * dx + p[4] * dy;
    const double F = dx * g1 + dy * g2;
    const double N2 = g1 * g1 + g2 * g2;
    if (F <= 1e-8 || N2 <= 1e-16) return false;
    de = (F - std::sqrt(F)) / std::sqrt(N2) + s * s / (2 * R);
    return true;
  }
  bool eval(double x, double y, double& I, double* J, double* dI_dde_out = nullptr, double* g = nullptr) const {
    const double dx = x - p[0], dy = y - p[1];
    const double m11 = p[2], m12 = p[3], m22 = p[4];
    const double g1 = m11 * dx + m12 * dy, g2 = m12 * dx + m22 * dy;
    const double F = dx * g1 + dy * g2;
    const double N2 = g1 * g1 + g2 * g2;
    if (F <= 1e-8 || N2 <= 1e-16) return false;
    const double rho = std::sqrt(F), N = std::sqrt(N2);
    const double d = (F - rho) / N;
    const double de = d + s * s / (2 * R);
    const double t = de / s;
    const double Phic = 0.5 * std::erfc(t * kInvSqrt2);
    const double bxr = (x - x0) * kGradScale, byr = (y - y0) * kGradScale;
    const double Bg = p[6] + p[7] * bxr + p[8] * byr;
    const double k = p[9];
    const double refl = 1 - k * Phic;
    I = Bg * refl;
    if (g) g[0] = g1, g[1] = g2;
    if (!J) return true;
    const double phi = kInvSqrt2Pi * std::exp(-0.5 * t * t);
    const double dI_dde = Bg * k * phi / s;
    if (dI_dde_out) *dI_dde_out = dI_dde;
    auto dd = [&](double dF, double dg1, double dg2) {
      const double dN = (g1 * dg1 + g2 * dg2) / N;
      return (dF - dF / (2 * rho)) / N - d * dN / N;
    };
    J[0] = dI_dde * dd(-2 * g1, -m11, -m12);
    J[1] = dI_dde * dd(-2 * g2, -m12, -m22);
    J[2] = dI_dde * (dd(dx * dx, dx, 0) + cR * (-R * m22 / (4 * D)));
    J[3] = dI_dde * (dd(2 * dx * dy, dy, dx) + cR * (R * m12 / (2 * D)));
    J[4] = dI_dde * (dd(dy * dy, 0, dy) + cR * (-R * m11 / (4 * D)));
    J[5] = -Bg * k * phi * de / (s * s) + dI_dde * (s / R);
    J[6] = refl;
    J[7] = refl * bxr;
    J[8] = refl * byr;
    J[9] = -Bg * Phic;
    return true;
  }
};

bool params_valid(const Vec& p) {
  return p.allFinite() && p[2] > 0 && p[4] > 0 && p[2] * p[4] - p[3] * p[3] > 0 && p[5] > 0.05 && p[5] < 50 &&
         p[6] > 0;
}

Ellipse ellipse_of(const Vec& p) {
  Eigen::Matrix2d M;
  M << p[2], p[3], p[3], p[4];
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(M);
  Ellipse e;
  e.center_px = {p[0], p[1]};
  e.a_px = 1 / std::sqrt(es.eigenvalues()[0]);  // smallest eigenvalue -> major axis
  e.b_px = 1 / std::sqrt(es.eigenvalues()[1]);
  Eigen::Vector2d v = es.eigenvectors().col(0);
  double ang = std::atan2(v.y(), v.x());
  if (ang > M_PI / 2) ang -= M_PI;
  if (ang <= -M_PI / 2) ang += M_PI;
  e.angle_rad = ang;
  return e;
}


// H += w j j^T on the upper triangle (column by column, as Eigen's rankUpdate, without its dynamic-size kernel).
void add_outer_upper(Mat& H, const double* j, double w) {
  for (int c = 0; c < NP; ++c) {
    const double wj = w * j[c];
    for (int r = 0; r <= c; ++r) H(r, c) += wj * j[r];
  }
}

// The pixels a dot's fit may use: the inner window (the dot and its edge band, which must lie inside the image) and the
// background ring beyond it (clipped to the image), less the neighbours' keep-out regions (see RefineOptions).
struct Window {
  int x_lo = 0, x_hi = 0, y_lo = 0, y_hi = 0;  // the inner window
  double band0 = 0;                            // the edge band's half-width at the initial blur
  double ring = 0;                             // the background ring's width
  std::vector<Pixel> px;
  bool inner(double x, double y) const { return x >= x_lo && x <= x_hi && y >= y_lo && y <= y_hi; }
};

// A neighbour's ellipse grown by the band's width, as (centre, unit major axis, 1/a^2, 1/b^2).
struct Keepout {
  Eigen::Vector2d c, u;
  double ia2, ib2;
  bool covers(double x, double y) const {
    const Eigen::Vector2d d(x - c.x(), y - c.y());
    const double along = d.dot(u), across = u.x() * d.y() - u.y() * d.x();
    return along * along * ia2 + across * across * ib2 <= 1;
  }
};

// The window around the seed; false (with out.error) when its inner part leaves the image.
bool make_window(const cv::Mat& grey, const Ellipse& seed, const RefineOptions& opt, Window& w, DotFit& out) {
  w.band0 = std::max(opt.band_min_px, opt.band_sigmas * opt.initial_blur_px + 1.0);
  const double reach = std::max(seed.a_px, seed.b_px) * 1.15 + w.band0 + 3.0;
  w.x_lo = static_cast<int>(std::floor(seed.center_px.x() - reach));
  w.x_hi = static_cast<int>(std::ceil(seed.center_px.x() + reach));
  w.y_lo = static_cast<int>(std::floor(seed.center_px.y() - reach));
  w.y_hi = static_cast<int>(std::ceil(seed.center_px.y() + reach));
  if (w.x_lo < 0 || w.y_lo < 0 || w.x_hi >= grey.cols || w.y_hi >= grey.rows) {
    out.failure = DotFit::Failure::border;
    out.error = "is too close to the image border for a complete edge";
    return false;
  }
  const double ring = std::max({0.0, opt.background_ring_min_px, opt.background_ring_radii * std::sqrt(seed.a_px * seed.b_px)});
  w.ring = ring;
  const int X_lo = std::max(0, static_cast<int>(std::floor(w.x_lo - ring)));
  const int X_hi = std::min(grey.cols - 1, static_cast<int>(std::ceil(w.x_hi + ring)));
  const int Y_lo = std::max(0, static_cast<int>(std::floor(w.y_lo - ring)));
  const int Y_hi = std::min(grey.rows - 1, static_cast<int>(std::ceil(w.y_hi + ring)));
  std::vector<Keepout> keepout;
  for (const Ellipse& n : opt.neighbours) {
    const double a = n.a_px + w.band0, b = n.b_px + w.band0;
    const Eigen::Vector2d d = n.center_px - seed.center_px;
    if (d.norm() > reach + ring + a) continue;  // cannot reach the window
    keepout.push_back({n.center_px, {std::cos(n.angle_rad), std::sin(n.angle_rad)}, 1 / (a * a), 1 / (b * b)});
  }
  w.px.reserve(static_cast<size_t>(X_hi - X_lo + 1) * (Y_hi - Y_lo + 1));
  int clipped = 0, inner_count = 0;
  const bool is8 = grey.depth() == CV_8U;
  for (int y = Y_lo; y <= Y_hi; ++y) {
    const uint8_t* row8 = grey.ptr<uint8_t>(y);
    const uint16_t* row16 = grey.ptr<uint16_t>(y);
    for (int x = X_lo; x <= X_hi; ++x) {
      const double v = is8 ? row8[x] : row16[x];
      if (w.inner(x, y)) {
        ++inner_count;
        if (v >= opt.full_scale - 0.5) ++clipped;
      }
      if (std::any_of(keepout.begin(), keepout.end(), [&](const Keepout& k) { return k.covers(x, y); })) continue;
      w.px.push_back({static_cast<double>(x), static_cast<double>(y), v, (x - seed.center_px.x()) * kGradScale,
                      (y - seed.center_px.y()) * kGradScale});
    }
  }
  out.clipped_fraction = static_cast<double>(clipped) / inner_count;
  return true;
}

// The starting parameters: the seed's ellipse and blur, the grey levels outside and inside it.
bool initial_params(const Window& w, const Ellipse& seed, const RefineOptions& opt, Vec& p, DotFit& out) {
  const double x0 = seed.center_px.x(), y0 = seed.center_px.y();
  const double c = std::cos(seed.angle_rad), s = std::sin(seed.angle_rad);
  const double ia = 1 / (seed.a_px * seed.a_px), ib = 1 / (seed.b_px * seed.b_px);
  p << x0, y0, c * c * ia + s * s * ib, c * s * (ia - ib), s * s * ia + c * c * ib, opt.initial_blur_px, 0, 0, 0, 0;
  double so = 0, si = 0;
  int no = 0, ni = 0;
  for (const auto& px : w.px) {
    if (!w.inner(px.x, px.y)) continue;
    const double dx = px.x - x0, dy = px.y - y0;
    const double F = p[2] * dx * dx + 2 * p[3] * dx * dy + p[4] * dy * dy;
    if (F > 1.45 * 1.45) so += px.v, ++no;
    else if (F < 0.6 * 0.6) si += px.v, ++ni;
  }
  if (no < 10 || ni < 3) {
    out.failure = DotFit::Failure::too_small;
    out.error = "is too small to refine";
    return false;
  }
  p[6] = so / no;
  p[9] = 1 - (si / ni) / std::max(p[6], 1e-9);
  if (!(p[6] > 0) || p[9] < 0.02) {
    out.failure = DotFit::Failure::no_contrast;
    out.error = "has no contrast against its surroundings";
    return false;
  }
  return true;
}

// A plateau beyond the edge band, where the model is exactly linear in the background: outside I = B(x), inside
// I = (1 - k) B(x), with B = b0 + bx u + by w. It enters the normal equations through its weighted moments.
struct Plateau {
  bool inside = false;
  std::vector<Pixel> px;
  std::vector<double> w;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();  // sum w a a^T, a = (1, u, w)
  Eigen::Vector3d m = Eigen::Vector3d::Zero();  // sum w a v
  double c = 0;                                  // sum w v^2
  void clear() {
    px.clear(), w.clear();
    M.setZero(), m.setZero(), c = 0;
  }
  double level(const Vec& q, const Eigen::Vector3d& a) const { return (inside ? 1 - q[9] : 1.0) * a.dot(q.segment<3>(6)); }
};

Eigen::Vector3d regressor(const Pixel& px) { return Eigen::Vector3d(1, px.u, px.w); }
// The noise model var(I) = ab[0] + ab[1] I.
double variance(const Eigen::Vector2d& ab, double I) { return ab[0] + ab[1] * std::max(I, 0.0); }
double sq(double x) { return x * x; }

// The intensity-model fit of one dot on its window: the edge band (the full model) and the two plateaus.
struct EdgeFit {
  const Window& win;
  const RefineOptions& opt;
  double x0, y0;                 // the seed centre (the illumination gradient's origin)
  std::vector<Pixel> band;
  std::vector<double> wts;       // per band pixel weights 1 / var(I) of the noise model (empty: unweighted)
  Plateau plateaus[2];
  int total_it = 0;

  EdgeFit(const Window& w, const RefineOptions& o, double x0_, double y0_) : win(w), opt(o), x0(x0_), y0(y0_) {
    plateaus[1].inside = true;
  }
  void select_band(const Vec& q, const Eigen::Vector2d* noise);
  double pass(const Vec& q, Mat* H, Vec* g) const;
  void levenberg_marquardt(Vec& p);
  bool estimate_noise(const Vec& p, Eigen::Vector2d* ab) const;
  void weight_band(const Vec& p, const Eigen::Vector2d& ab);
};

// Picks the band and the plateaus' pixels at q. noise: the variance model for the plateaus' outlier test and weights
// (nullptr: unweighted, no test).
void EdgeFit::select_band(const Vec& q, const Eigen::Vector2d* noise) {
  band.clear();
  Model m(q, x0, y0);
  const double W = std::max(opt.band_min_px, opt.band_sigmas * q[5] + 1.0);
  for (auto& pl : plateaus) pl.clear();
  // Classify by the normalised radius rho = sqrt(F) first (no square root): a point on rho E lies between (rho - 1) b
  // and (rho - 1) a from the ellipse E (semi-axes a >= b), so only the band's candidates need the exact distance.
  const double ia = std::sqrt(0.5 * (q[2] + q[4]) - std::hypot(0.5 * (q[2] - q[4]), q[3]));  // 1 / a
  const double ib = std::sqrt(0.5 * (q[2] + q[4]) + std::hypot(0.5 * (q[2] - q[4]), q[3]));  // 1 / b
  const double ring = win.ring;
  const double band_lo = sq(std::max(0.0, 1 - (W + 0.5) * ib)), band_hi = sq(1 + (W + 0.5) * ib);
  const double out_lo = sq(1 + (W + 1) * ib), out_hi = sq(1 + (W + ring) * ia);
  const double in_hi = 1 - (W + 1) * ib > 0 ? sq(1 - (W + 1) * ib) : -1.0;
  double de, g1, g2;
  for (const auto& px : win.px) {
    const double dx = px.x - q[0], dy = px.y - q[1];
    const double F = dx * (q[2] * dx + q[3] * dy) + dy * (q[3] * dx + q[4] * dy);
    if (F >= band_lo && F <= band_hi) {
      if (win.inner(px.x, px.y) && m.distance(px.x, px.y, de, g1, g2) && std::abs(de) <= W) band.push_back(px);
      continue;
    }
    const bool inside = F < in_hi;
    if (ring <= 0 || !(inside || (F > out_lo && F <= out_hi))) continue;
    if (px.v >= opt.full_scale - 0.5 || px.v <= 0) continue;  // clipped: not on the linear model
    Plateau& pl = plateaus[inside ? 1 : 0];
    const Eigen::Vector3d a = regressor(px);
    double w = 1;
    if (noise) {
      const double I = pl.level(q, a), var = variance(*noise, I);
      if (sq(px.v - I) > 25 * var) continue;  // a speck, a neighbour, a mark: not background
      w = 1 / var;
    }
    pl.px.push_back(px);
    pl.w.push_back(w);
    pl.M += w * a * a.transpose();
    pl.m += w * px.v * a;
    pl.c += w * px.v * px.v;
  }
}

// One pass: cost and (optionally) normal equations, weighted by `wts` when it is set.
double EdgeFit::pass(const Vec& q, Mat* H, Vec* g) const {
  Model m(q, x0, y0);
  double cost = 0;
  double J[NP];
  if (H) H->setZero(), g->setZero();
  for (size_t i = 0; i < band.size(); ++i) {
    const auto& px = band[i];
    double I;
    if (!m.eval(px.x, px.y, I, H ? J : nullptr)) return std::numeric_limits<double>::infinity();
    const double r = px.v - I, w = wts.empty() ? 1.0 : wts[i];
    cost += w * r * r;
    if (H) {
      add_outer_upper(*H, J, w);
      *g += Eigen::Map<const Vec>(J) * (w * r);
    }
  }
  if (H) *H = H->selfadjointView<Eigen::Upper>();
  const Eigen::Vector3d beta = q.segment<3>(6);
  for (const auto& pl : plateaus) {
    if (pl.px.empty()) continue;
    const double f = pl.inside ? 1 - q[9] : 1.0;
    const Eigen::Vector3d Mb = pl.M * beta;
    cost += pl.c - 2 * f * beta.dot(pl.m) + f * f * beta.dot(Mb);
    if (!H) continue;
    H->block<3, 3>(6, 6) += f * f * pl.M;
    g->segment<3>(6) += f * (pl.m - f * Mb);
    if (pl.inside) {  // dI/dk = -a.beta
      H->block<3, 1>(6, 9) -= f * Mb;
      H->block<1, 3>(9, 6) -= f * Mb.transpose();
      (*H)(9, 9) += beta.dot(Mb);
      (*g)[9] -= beta.dot(pl.m) - f * beta.dot(Mb);
    }
  }
  return cost;
}

// Levenberg-Marquardt on the current band (and weights) from p.
void EdgeFit::levenberg_marquardt(Vec& p) {
  double lambda = 1e-3;
  Mat H;
  Vec g;
  double cost = pass(p, &H, &g);
  for (int it = 0; it < opt.max_iterations; ++it) {
    ++total_it;
    bool accepted = false;
    Vec step;
    for (int tries = 0; tries < 12; ++tries) {
      Mat A = H;
      A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12);
      step = A.ldlt().solve(g);
      Vec q = p + step;
      if (!params_valid(q)) {
        lambda *= 10;
        continue;
      }
      const double cn = pass(q, nullptr, nullptr);  // the normal equations only where the step is taken
      if (cn <= cost) {
        pass(q, &H, &g);
        p = q;
        const double rel = (cost - cn) / std::max(cn, 1e-30);
        cost = cn;
        lambda = std::max(lambda * 0.2, 1e-9);
        accepted = true;
        if (step.head<2>().norm() < 1e-6 && rel < 1e-10) it = opt.max_iterations;  // converged
        break;
      }
      lambda *= 10;
    }
    if (!accepted) break;  // no downhill step: at the minimum (to numerical precision)
  }
}

// The noise model var(I) = a + b I at p, from the residuals: with weight_by_noise a regression of r^2 on the model's
// grey level over the band and the plateaus (which span the dark inside and the bright outside, so shot noise, which
// grows with intensity, shows as the slope b); otherwise flat (b = 0). False when there is too little to estimate it.
bool EdgeFit::estimate_noise(const Vec& p, Eigen::Vector2d* ab) const {
  Model m(p, x0, y0);
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  auto add = [&](double v, double I) {
    const Eigen::Vector2d row(1, I);
    A += row * row.transpose();
    b += row * (v - I) * (v - I);
  };
  for (const auto& px : band) {
    double I;
    if (m.eval(px.x, px.y, I, nullptr)) add(px.v, I);
  }
  if (opt.weight_by_noise)
    for (const auto& pl : plateaus)
      for (const auto& px : pl.px) add(px.v, pl.level(p, regressor(px)));
  const double n = A(0, 0);
  if (n < 30) return false;
  const double dof = n / std::max(n - NP, 1.0), mean_var = b[0] / n * dof;
  *ab = {mean_var, 0.0};
  if (opt.weight_by_noise) {
    const Eigen::Vector2d fit = A.ldlt().solve(b) * dof;
    // Kept positive: a negative slope (no shot noise, or a poor estimate) is flattened.
    if (fit.allFinite()) *ab = {std::max(fit[0], 0.05 * mean_var), std::max(fit[1], 0.0)};
  }
  return (*ab)[0] > 0;
}

// The band's weights 1 / var(I) at p.
void EdgeFit::weight_band(const Vec& p, const Eigen::Vector2d& ab) {
  Model m(p, x0, y0);
  wts.assign(band.size(), 1.0 / ab[0]);
  for (size_t i = 0; i < band.size(); ++i) {
    double I;
    if (m.eval(band[i].x, band[i].y, I, nullptr)) wts[i] = 1.0 / variance(ab, I);
  }
}

// Rounds of band selection and Levenberg-Marquardt. From the second on, the pixels are weighted by 1 / var(I) of the
// noise model estimated from the previous round's residuals, and plateau pixels far off the model (specks, marks,
// a neighbour) are left out.
bool fit_rounds(EdgeFit& fit, Vec& p, DotFit& out) {
  Vec prev = p;
  bool converged = false;
  for (int outer = 0; outer < 6 && !converged; ++outer) {
    Eigen::Vector2d ab;
    if (outer > 0 && fit.estimate_noise(p, &ab)) {
      fit.select_band(p, &ab);
      fit.weight_band(p, ab);
      if (fit.opt.weight_by_noise) out.noise_variance_dn2 = ab[0], out.noise_variance_per_dn = ab[1];
    } else {
      fit.select_band(p, nullptr);
      fit.wts.clear();
    }
    if (fit.band.size() < 30) {
      out.failure = DotFit::Failure::few_edge_pixels;
      out.error = "has too few edge pixels to refine";
      return false;
    }
    fit.levenberg_marquardt(p);
    const double moved = (p.head<2>() - prev.head<2>()).norm();
    const double shape = std::abs(p[2] - prev[2]) / p[2] + std::abs(p[4] - prev[4]) / p[4];
    converged = outer > 0 && moved < 1e-4 && shape < 1e-4;
    prev = p;
  }
  out.iterations = fit.total_it;
  return true;
}

// Per-sector sums of the edge pixels' linearised offset and blur equations.
struct Sectors {
  std::vector<Eigen::Matrix2d> A;
  std::vector<Eigen::Vector2d> b;
  std::vector<int> n;
  explicit Sectors(int s) : A(s, Eigen::Matrix2d::Zero()), b(s, Eigen::Vector2d::Zero()), n(s, 0) {}
};

// Per sector: edge offset and blur from a linear least-squares step on the residuals; their RMS offset against what
// noise alone would give, and the blur's anisotropy.
void sector_statistics(const Sectors& sec, const Vec& p, double robust_noise, DotFit& out) {
  const int S = static_cast<int>(sec.n.size());
  double sum_d2 = 0, sum_var = 0;
  int used = 0;
  Eigen::Matrix3d An = Eigen::Matrix3d::Zero();
  Eigen::Vector3d bn = Eigen::Vector3d::Zero();
  for (int k = 0; k < S; ++k) {
    if (sec.n[k] < 8 || std::abs(sec.A[k].determinant()) < 1e-12 * sec.A[k].trace() * sec.A[k].trace()) continue;
    const Eigen::Matrix2d Ai = sec.A[k].inverse();
    const Eigen::Vector2d x = Ai * sec.b[k];
    sum_d2 += x[0] * x[0];
    sum_var += robust_noise * robust_noise * Ai(0, 0);
    ++used;
    const double phi = -M_PI + (k + 0.5) * 2 * M_PI / S;
    const double sig = p[5] + x[1];
    const Eigen::Vector3d row(1, std::cos(2 * phi), std::sin(2 * phi));
    An += row * row.transpose();
    bn += row * sig * sig;
  }
  if (used < 4) return;
  out.residual_px = std::sqrt(sum_d2 / used);
  out.residual_noise_px = std::sqrt(sum_var / used);
  const Eigen::Vector3d c = An.ldlt().solve(bn);
  const double amp = std::hypot(c[1], c[2]);
  const double smax = std::sqrt(std::max(c[0] + amp, 1e-6)), smin = std::sqrt(std::max(c[0] - amp, 1e-6));
  out.blur_anisotropy = smax / smin;
  out.blur_direction_rad = 0.5 * std::atan2(c[2], c[1]);
}

// The final pass on the converged band: covariance (HC1 sandwich of the weighted fit), noise, diameter, and the
// per-sector offsets and blurs. False (with out.error) when the fit is degenerate.
bool final_statistics(const EdgeFit& fit, const Vec& p, DotFit& out) {
  Model m(p, fit.x0, fit.y0);
  Mat H = Mat::Zero(), meat = Mat::Zero();
  Sectors sec(std::max(fit.opt.sectors, 4));
  const int S = static_cast<int>(sec.n.size());
  double rss = 0;
  std::vector<double> absres;
  absres.reserve(fit.band.size());
  for (size_t i = 0; i < fit.band.size(); ++i) {
    const auto& px = fit.band[i];
    double I, J[NP], dIde, gg[2];
    if (!m.eval(px.x, px.y, I, J, &dIde, gg)) continue;
    const double r = px.v - I, w = fit.wts.empty() ? 1.0 : fit.wts[i];
    rss += r * r;
    absres.push_back(std::abs(r));
    add_outer_upper(H, J, w);
    add_outer_upper(meat, J, w * w * r * r);
    const double ang = std::atan2(gg[1], gg[0]);
    const int k = std::clamp(static_cast<int>(std::floor((ang + M_PI) / (2 * M_PI) * S)), 0, S - 1);
    const Eigen::Vector2d js(-dIde, J[5]);  // d I / d(edge offset outward), d I / d sigma
    sec.A[k] += js * js.transpose();
    sec.b[k] += js * r;
    ++sec.n[k];
  }
  H = H.selfadjointView<Eigen::Upper>();
  meat = meat.selfadjointView<Eigen::Upper>();
  int plateau_pixels = 0;
  for (const auto& pl : fit.plateaus) {
    const double f = pl.inside ? 1 - p[9] : 1.0;
    for (size_t i = 0; i < pl.px.size(); ++i) {  // a plateau pixel's Jacobian is zero but for b0, bx, by, k
      const Eigen::Vector3d a = regressor(pl.px[i]);
      Eigen::Vector4d j;
      j.head<3>() = f * a;
      j[3] = pl.inside ? -a.dot(p.segment<3>(6)) : 0.0;
      const double r = pl.px[i].v - f * a.dot(p.segment<3>(6)), w = pl.w[i];
      H.bottomRightCorner<4, 4>() += w * j * j.transpose();
      meat.bottomRightCorner<4, 4>() += w * w * r * r * j * j.transpose();
    }
    plateau_pixels += static_cast<int>(pl.px.size());
  }
  const int N = static_cast<int>(fit.band.size());
  out.pixels = N;
  out.noise = std::sqrt(rss / std::max(N - NP, 1));
  // Robust noise level (median absolute residual), so a local defect does not hide itself by raising it.
  std::nth_element(absres.begin(), absres.begin() + absres.size() / 2, absres.end());
  const double robust_noise = std::min(out.noise, 1.4826 * absres[absres.size() / 2] * std::sqrt(double(N) / std::max(N - NP, 1)));
  // Invert with Jacobi scaling (the parameters differ by many orders of magnitude).
  const Vec dsc = H.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const Mat Hs = dsc.asDiagonal() * H * dsc.asDiagonal();
  Eigen::LDLT<Mat> ldlt(Hs);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || ldlt.vectorD().minCoeff() < 1e-12) {
    out.failure = DotFit::Failure::degenerate;
    out.error = "fit is degenerate";
    return false;
  }
  const Mat Hi = dsc.asDiagonal() * ldlt.solve(Mat::Identity()) * dsc.asDiagonal();
  const int Nall = N + plateau_pixels;
  const Mat cov = Hi * meat * Hi * (static_cast<double>(Nall) / std::max(Nall - NP, 1));
  out.center_cov_px2 = cov.topLeftCorner<2, 2>();
  // diameter 2 R = 2 D^(-1/4)
  Vec gd = Vec::Zero();
  gd[2] = 2 * (-m.R * p[4] / (4 * m.D));
  gd[3] = 2 * (m.R * p[3] / (2 * m.D));
  gd[4] = 2 * (-m.R * p[2] / (4 * m.D));
  out.diameter_px = 2 * m.R;
  out.diameter_sigma_px = std::sqrt(std::max(0.0, gd.dot(cov * gd)));
  out.blur_px = p[5];
  out.background = p[6];
  out.contrast = p[6] * p[9];
  sector_statistics(sec, p, robust_noise, out);
  return true;
}

}  // namespace

void RefineOptions::check() const {
  auto fail = [](const std::string& why) { throw std::invalid_argument("dot refinement options: " + why + "."); };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto not_negative = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!positive(initial_blur_px)) fail("initial_blur_px must be a positive number of pixels");
  if (!positive(band_min_px)) fail("band_min_px must be a positive number of pixels");
  if (!positive(band_sigmas)) fail("band_sigmas must be positive");
  if (!not_negative(background_ring_min_px)) fail("background_ring_min_px must be 0 or a positive number of pixels");
  if (!not_negative(background_ring_radii)) fail("background_ring_radii must be 0 or positive");
  if (max_iterations < 1) fail("max_iterations must be at least 1");
  if (sectors < 1) fail("sectors must be at least 1");
  if (!positive(full_scale)) fail("full_scale must be positive");
}

DotFit refine_dot(const cv::Mat& grey, const Ellipse& seed, const RefineOptions& opt) {
  DotFit out;
  if (grey.empty() || grey.channels() != 1) {
    out.failure = DotFit::Failure::bad_input;
    out.error = "needs a non-empty grey image";
    return out;
  }
  if (!(seed.a_px > 1) || !(seed.b_px > 1) || !seed.center_px.allFinite()) {
    out.failure = DotFit::Failure::bad_input;
    out.error = "seed ellipse is too small or invalid";
    return out;
  }
  Window win;
  Vec p;
  if (!make_window(grey, seed, opt, win, out) || !initial_params(win, seed, opt, p, out)) return out;
  EdgeFit fit(win, opt, seed.center_px.x(), seed.center_px.y());
  if (!fit_rounds(fit, p, out)) return out;
  if (!params_valid(p) || p[9] <= 0.02) {
    out.failure = DotFit::Failure::not_converged;
    out.error = "fit did not converge to a dark dot";
    return out;
  }
  out.ellipse = ellipse_of(p);
  if ((out.ellipse.center_px - seed.center_px).norm() > 0.5 * seed.a_px + 2 ||
      std::abs(std::sqrt(out.ellipse.a_px * out.ellipse.b_px) / std::sqrt(seed.a_px * seed.b_px) - 1) > 0.5) {
    out.failure = DotFit::Failure::moved_far;
    out.error = "fit moved far from the coarse blob";
    return out;
  }
  out.ok = true;
  if (!final_statistics(fit, p, out)) out.ok = false;
  return out;
}

}  // namespace stiffscope::vision
