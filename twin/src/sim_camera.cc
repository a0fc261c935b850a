#include "stiffscope/twin/sim_camera.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace stiffscope::twin {

Pose make_pose(const vision::Target& t, double distance_m, double rx, double ry, double rz, double ox, double oy) {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const auto& c : t.circles) centroid += c.center_m;
  centroid /= std::max<size_t>(1, t.circles.size());
  Pose p;
  p.R = (Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
  p.t_m = Eigen::Vector3d(ox, oy, distance_m) - p.R * Eigen::Vector3d(centroid.x(), centroid.y(), 0);
  return p;
}

namespace {

struct Conic {
  Eigen::Vector2d center;
  double a, b, angle;
};

// Ellipse parameters of a conic x^T A x + 2 b^T x + c = 0.
Conic conic_params(const Eigen::Matrix3d& C) {
  const Eigen::Matrix2d A = C.topLeftCorner<2, 2>();
  const Eigen::Vector2d b = C.topRightCorner<2, 1>();
  Conic k;
  k.center = -A.ldlt().solve(b);
  const double F0 = C(2, 2) + b.dot(k.center);
  Eigen::Matrix2d M = A / (-F0);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(M);
  k.a = 1 / std::sqrt(es.eigenvalues()[0]);
  k.b = 1 / std::sqrt(es.eigenvalues()[1]);
  const Eigen::Vector2d v = es.eigenvectors().col(0);
  k.angle = std::atan2(v.y(), v.x());
  if (k.angle > M_PI / 2) k.angle -= M_PI;
  if (k.angle <= -M_PI / 2) k.angle += M_PI;
  return k;
}

// Algebraic conic through many exact points (normalised for conditioning).
Conic fit_conic(const std::vector<Eigen::Vector2d>& pts) {
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (const auto& p : pts) m += p;
  m /= pts.size();
  double s = 0;
  for (const auto& p : pts) s += (p - m).norm();
  s = s / pts.size();
  Eigen::MatrixXd D(pts.size(), 6);
  for (size_t i = 0; i < pts.size(); ++i) {
    const double x = (pts[i].x() - m.x()) / s, y = (pts[i].y() - m.y()) / s;
    D.row(i) << x * x, x * y, y * y, x, y, 1;
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(D, Eigen::ComputeThinV);
  const Eigen::VectorXd q = svd.matrixV().col(5);
  Eigen::Matrix3d C;
  C << q[0], q[1] / 2, q[3] / 2, q[1] / 2, q[2], q[4] / 2, q[3] / 2, q[4] / 2, q[5];
  // undo normalisation: x_n = (x - m)/s  ->  C_px = T^T C T, T = [1/s 0 -mx/s; 0 1/s -my/s; 0 0 1]
  Eigen::Matrix3d T;
  T << 1 / s, 0, -m.x() / s, 0, 1 / s, -m.y() / s, 0, 0, 1;
  return conic_params(T.transpose() * C * T);
}

Eigen::Matrix3d plate_to_normalised(const Pose& pose) {
  Eigen::Matrix3d H;
  H.col(0) = pose.R.col(0);
  H.col(1) = pose.R.col(1);
  H.col(2) = pose.t_m;
  return H;
}

// Adds the darkness of one shape, given its signed distance (px, > 0 outside) on pixels [x0,x1]x[y0,y1].
void add_shape(cv::Mat& dark, int x0, int x1, int y0, int y1, double darkness, int ss, double sigma,
               const std::function<double(double, double)>& sd) {
  x0 = std::max(x0, 0), y0 = std::max(y0, 0);
  x1 = std::min(x1, dark.cols - 1), y1 = std::min(y1, dark.rows - 1);
  if (x1 < x0 || y1 < y0) return;
  const int nx = x1 - x0 + 1, ny = y1 - y0 + 1, W = nx * ss, H = ny * ss;
  std::vector<float> cov(static_cast<size_t>(W) * H, 0.f);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double dc = sd(x0 + i, y0 + j);
      float fill = -1;
      if (dc > 0.8) fill = 0.f;
      else if (dc < -0.8) fill = 1.f;
      for (int b = 0; b < ss; ++b) {
        float* row = &cov[static_cast<size_t>(j * ss + b) * W + i * ss];
        if (fill >= 0) {
          std::fill(row, row + ss, fill);
          continue;
        }
        const double y = y0 + j - 0.5 + (b + 0.5) / ss;
        for (int a = 0; a < ss; ++a) {
          const double x = x0 + i - 0.5 + (a + 0.5) / ss;
          // area of the sub-cell inside, for a straight edge through it (exact to O(h^2 curvature))
          row[a] = static_cast<float>(std::clamp(0.5 - sd(x, y) * ss, 0.0, 1.0));
        }
      }
    }
  }
  // Separable kernel: pixel box (width 1) convolved with the Gaussian blur, sampled at the sub-cells.
  const double s = std::max(sigma, 1e-3);
  const int ext = static_cast<int>(std::ceil(4 * s * ss));
  std::vector<double> w;
  double wsum = 0;
  for (int m = -ext; m < ss + ext; ++m) {
    const double t = (m + 0.5) / ss - 0.5;
    const double k = 0.5 * (std::erfc(-(t + 0.5) / (s * M_SQRT2)) - std::erfc(-(t - 0.5) / (s * M_SQRT2)));
    w.push_back(k);
    wsum += k;
  }
  for (auto& k : w) k /= wsum;
  std::vector<double> tmp(static_cast<size_t>(H) * nx, 0.0);
  for (int fy = 0; fy < H; ++fy) {
    const float* row = &cov[static_cast<size_t>(fy) * W];
    for (int i = 0; i < nx; ++i) {
      double acc = 0;
      for (size_t m = 0; m < w.size(); ++m) {
        const int fx = i * ss + static_cast<int>(m) - ext;
        if (fx >= 0 && fx < W) acc += w[m] * row[fx];
      }
      tmp[static_cast<size_t>(fy) * nx + i] = acc;
    }
  }
  for (int j = 0; j < ny; ++j) {
    float* out = dark.ptr<float>(y0 + j) + x0;
    for (int i = 0; i < nx; ++i) {
      double acc = 0;
      for (size_t m = 0; m < w.size(); ++m) {
        const int fy = j * ss + static_cast<int>(m) - ext;
        if (fy >= 0 && fy < H) acc += w[m] * tmp[static_cast<size_t>(fy) * nx + i];
      }
      const double v = acc * darkness;
      out[i] = static_cast<float>(1 - (1 - out[i]) * (1 - v));
    }
  }
}

}  // namespace

Eigen::Vector2d conic_center_px(const vision::TargetCircle& c, const Pose& pose, const CameraModel& cam) {
  Eigen::Matrix3d K;
  K << cam.fx(), 0, cam.cx(), 0, cam.fy(), cam.cy(), 0, 0, 1;
  const Eigen::Matrix3d H = K * plate_to_normalised(pose);
  const double cx = c.center_m.x(), cy = c.center_m.y(), r = c.diameter_m / 2;
  Eigen::Matrix3d C;
  C << 1, 0, -cx, 0, 1, -cy, -cx, -cy, cx * cx + cy * cy - r * r;
  const Eigen::Matrix3d Hi = H.inverse();
  const Eigen::Matrix3d Ci = Hi.transpose() * C * Hi;
  return -Ci.topLeftCorner<2, 2>().ldlt().solve(Ci.topRightCorner<2, 1>());
}

std::vector<CircleTruth> project_truth(const vision::Target& target, const Pose& pose, const CameraModel& cam) {
  std::vector<CircleTruth> out;
  for (const auto& c : target.circles) {
    CircleTruth t;
    t.id = c.id;
    t.center_px = cam.project(pose.R * Eigen::Vector3d(c.center_m.x(), c.center_m.y(), 0) + pose.t_m);
    std::vector<Eigen::Vector2d> pts;
    const int n = 720;
    for (int k = 0; k < n; ++k) {
      const double a = 2 * M_PI * k / n;
      const Eigen::Vector2d p = c.center_m + 0.5 * c.diameter_m * Eigen::Vector2d(std::cos(a), std::sin(a));
      pts.push_back(cam.project(pose.R * Eigen::Vector3d(p.x(), p.y(), 0) + pose.t_m));
    }
    const Conic k = fit_conic(pts);
    t.ellipse_center_px = k.center;
    t.a_px = k.a, t.b_px = k.b, t.angle_rad = k.angle;
    t.diameter_px = 2 * std::sqrt(k.a * k.b);
    out.push_back(t);
  }
  return out;
}

namespace {

void check_render_options(const CameraModel& cam, const RenderOptions& opt) {
  if (opt.bits != 8 && opt.bits != 12 && opt.bits != 16) throw std::invalid_argument("render: bits must be 8, 12 or 16.");
  if (cam.width_px < 1 || cam.height_px < 1) throw std::invalid_argument("render: the image size must be positive.");
  if (opt.supersampling < 1 || opt.supersampling > 64) throw std::invalid_argument("render: supersampling must be 1..64.");
  if (!(opt.blur_sigma_px >= 0)) throw std::invalid_argument("render: blur must be >= 0.");
  if (!(opt.surround_darkness >= 0 && opt.surround_darkness <= 1)) throw std::invalid_argument("render: surround_darkness must be 0 to 1.");
  if (!(opt.card_margin_m >= 0 && opt.card_margin_m < 1)) throw std::invalid_argument("render: card_margin_m must be 0 to 1 m.");
}

// Adds the darkness of printed discs (with their truth, from project_truth) to the darkness map; a disc with a hole
// (a donut marker) is the ring between the two radii.
void add_discs(cv::Mat& dark, const vision::Target& target, const std::vector<double>& hole_diameters_m,
               const std::vector<CircleTruth>& truth, const Pose& pose, const CameraModel& cam, const RenderOptions& opt) {
  const double margin = 4 * opt.blur_sigma_px + 2.5;
  const Eigen::Matrix3d Hinv = plate_to_normalised(pose).inverse();
  const int ss = opt.supersampling;
  for (size_t i = 0; i < target.circles.size(); ++i) {
    const auto& c = target.circles[i];
    const auto& t = truth[i];
    const double r = c.diameter_m / 2;
    const double r_hole = i < hole_diameters_m.size() ? hole_diameters_m[i] / 2 : 0.0;
    const double m_per_px = c.diameter_m / t.diameter_px;
    auto sd = [&](double u, double v) {
      const Eigen::Vector2d xn = cam.normalized_from_pixel({u, v});
      const Eigen::Vector3d ph = Hinv * Eigen::Vector3d(xn.x(), xn.y(), 1);
      const double d = (ph.head<2>() / ph.z() - c.center_m).norm();
      return (r_hole > 0 ? std::max(d - r, r_hole - d) : d - r) / m_per_px;
    };
    const double reach = t.a_px * 1.02 + margin;
    add_shape(dark, static_cast<int>(std::floor(t.ellipse_center_px.x() - reach)),
              static_cast<int>(std::ceil(t.ellipse_center_px.x() + reach)),
              static_cast<int>(std::floor(t.ellipse_center_px.y() - reach)),
              static_cast<int>(std::ceil(t.ellipse_center_px.y() + reach)), 1.0, ss, opt.blur_sigma_px, sd);
  }
}

// The surround beyond the card's edge (RenderOptions::surround_darkness): the card is the rectangle [lo, hi] of the
// plate plane. Its signed distance (px, > 0 outside the card) is taken on every 4th pixel and interpolated (it is
// smooth), the pixel's area coverage comes from it as for the discs, and the optics blur it like everything else.
void add_surround(cv::Mat& dark, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, const Pose& pose,
                  const CameraModel& cam, const RenderOptions& opt) {
  const Eigen::Matrix3d Hinv = plate_to_normalised(pose).inverse();
  // grid node (i, j) at pixel (i, j) step + (step - 1) / 2: where cv::resize's INTER_LINEAR puts it
  const int step = 4, gw = (dark.cols + step - 1) / step, gh = (dark.rows + step - 1) / step;
  const double c0 = (step - 1) / 2.0;
  cv::Mat sd_grid(gh, gw, CV_32F);
  for (int j = 0; j < gh; ++j)
    for (int i = 0; i < gw; ++i) {
      const Eigen::Vector2d xn = cam.normalized_from_pixel({i * step + c0, j * step + c0});
      const Eigen::Vector3d ph = Hinv * Eigen::Vector3d(xn.x(), xn.y(), 1);
      float sd = 1e4f;  // behind the camera or beyond the horizon: the surround
      if (ph.z() > 1e-9) {
        const Eigen::Vector2d q = ph.head<2>() / ph.z();
        const Eigen::Vector2d d = (lo - q).cwiseMax(q - hi);  // > 0 outside along that axis
        const double sd_m = d.maxCoeff() > 0 ? d.cwiseMax(0.0).norm() : d.maxCoeff();
        sd = static_cast<float>(std::clamp(sd_m * ph.z() * cam.fx(), -1e4, 1e4));  // ph.z = 1 / depth: m -> px
      }
      sd_grid.at<float>(j, i) = sd;
    }
  cv::Mat sd_px, cover;
  cv::resize(sd_grid, sd_px, cv::Size(gw * step, gh * step), 0, 0, cv::INTER_LINEAR);
  sd_px = sd_px(cv::Rect(0, 0, dark.cols, dark.rows));
  cv::Mat(cv::min(cv::max(sd_px + 0.5, 0.0), 1.0)).copyTo(cover);
  if (opt.blur_sigma_px > 0) cv::GaussianBlur(cover, cover, cv::Size(0, 0), opt.blur_sigma_px);
  dark += cover * opt.surround_darkness;
}

// Specks, motion blur, illumination, noise and quantisation: the darkness map becomes the camera's image.
cv::Mat finish_image(cv::Mat& dark, const CameraModel& cam, const RenderOptions& opt, double* full_scale) {
  const double margin = 4 * opt.blur_sigma_px + 2.5;
  const int ss = opt.supersampling;
  for (const auto& sp : opt.specks) {
    const double rr = sp.diameter_px / 2, reach = rr + margin;
    auto sd = [&](double u, double v) { return (Eigen::Vector2d(u, v) - sp.center_px).norm() - rr; };
    add_shape(dark, static_cast<int>(std::floor(sp.center_px.x() - reach)), static_cast<int>(std::ceil(sp.center_px.x() + reach)),
              static_cast<int>(std::floor(sp.center_px.y() - reach)), static_cast<int>(std::ceil(sp.center_px.y() + reach)),
              sp.darkness, ss, opt.blur_sigma_px, sd);
  }
  const double mlen = opt.motion_px.norm();
  if (mlen > 1e-6) {
    const int half = static_cast<int>(std::ceil(mlen / 2)) + 1;
    cv::Mat k(2 * half + 1, 2 * half + 1, CV_32F, cv::Scalar(0));
    const int steps = static_cast<int>(std::ceil(mlen * 16)) + 1;
    for (int s = 0; s < steps; ++s) {  // bilinear splat of points along the segment
      const Eigen::Vector2d p = opt.motion_px * ((s + 0.5) / steps - 0.5) + Eigen::Vector2d(half, half);
      const int ix = static_cast<int>(std::floor(p.x())), iy = static_cast<int>(std::floor(p.y()));
      const double fx = p.x() - ix, fy = p.y() - iy;
      k.at<float>(iy, ix) += static_cast<float>((1 - fx) * (1 - fy));
      k.at<float>(iy, ix + 1) += static_cast<float>(fx * (1 - fy));
      k.at<float>(iy + 1, ix) += static_cast<float>((1 - fx) * fy);
      k.at<float>(iy + 1, ix + 1) += static_cast<float>(fx * fy);
    }
    k /= cv::sum(k)[0];
    cv::filter2D(dark, dark, -1, k, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  }
  // Illumination, noise, quantisation.
  const double fs = std::pow(2.0, opt.bits) - 1;
  const double s8 = fs / 255.0;
  const double white = opt.white_dn8 * s8, contrast = opt.contrast_dn8 * s8, read = opt.read_noise_dn8 * s8;
  const double gain = opt.full_well_e > 0 ? opt.full_well_e / fs : 0;  // e- per DN
  const double f2 = cam.fx() * cam.fy();
  *full_scale = fs;
  cv::Mat image(cam.height_px, cam.width_px, opt.bits == 8 ? CV_8U : CV_16U);
  cv::RNG rng(opt.seed);
  for (int y = 0; y < cam.height_px; ++y) {
    const float* d = dark.ptr<float>(y);
    uint8_t* o8 = opt.bits == 8 ? image.ptr<uint8_t>(y) : nullptr;
    uint16_t* o16 = opt.bits == 8 ? nullptr : image.ptr<uint16_t>(y);
    const double dy = y - cam.cy();
    for (int x = 0; x < cam.width_px; ++x) {
      const double dx = x - cam.cx();
      double L = 1 + opt.illumination_gradient.x() * dx / cam.width_px + opt.illumination_gradient.y() * dy / cam.height_px;
      if (opt.vignetting == 1) {  // the default, without pow() (a seventh of the render's time)
        const double q = 1 + (dx * dx + dy * dy) / f2;
        L /= q * q;
      } else if (opt.vignetting != 0) {
        L *= std::pow(1 + (dx * dx + dy * dy) / f2, -2 * opt.vignetting);
      }
      double S = std::max(0.0, L * (white - contrast * d[x]));
      if (opt.noise) {
        const double var = read * read + (gain > 0 ? S / gain : 0);
        S += std::sqrt(var) * rng.gaussian(1.0);
      }
      const double q = std::clamp(std::round(S), 0.0, fs);
      if (o8) o8[x] = static_cast<uint8_t>(q);
      else o16[x] = static_cast<uint16_t>(q);
    }
  }
  return image;
}

}  // namespace

Rendered render(const vision::Target& target, const Pose& pose, const CameraModel& cam, const RenderOptions& opt) {
  check_render_options(cam, opt);
  for (const auto& c : target.circles) {
    const Eigen::Vector3d pc = pose.R * Eigen::Vector3d(c.center_m.x(), c.center_m.y(), 0) + pose.t_m;
    if (!(pc.z() > 0.01)) throw std::invalid_argument("render: the target must be at least 10 mm in front of the camera.");
  }
  Rendered out;
  out.truth = project_truth(target, pose, cam);
  cv::Mat dark(cam.height_px, cam.width_px, CV_32F, cv::Scalar(0));
  add_discs(dark, target, {}, out.truth, pose, cam, opt);
  out.image = finish_image(dark, cam, opt, &out.full_scale);
  return out;
}

CalibrationRendered render_calibration_target(const calibration::TargetSpec& spec, const Pose& pose, const CameraModel& cam,
                                              const RenderOptions& opt) {
  check_render_options(cam, opt);
  const calibration::PrintedLayout layout = calibration::printed_layout(spec);
  if (!layout.squares.empty()) throw std::invalid_argument("render_calibration_target: chessboards are not rendered (dot grids only).");
  CalibrationRendered out;
  vision::Target discs;
  std::vector<double> holes;
  const double margin_px = 4 * opt.blur_sigma_px + 4;
  for (size_t k = 0; k < layout.discs.size(); ++k) {
    const auto& d = layout.discs[k];
    const Eigen::Vector3d pc = pose.R * Eigen::Vector3d(d.center_m.x(), d.center_m.y(), 0) + pose.t_m;
    if (!(pc.z() > 0.01)) throw std::invalid_argument("render_calibration_target: the target must be at least 10 mm in front of the camera.");
    // only discs whose centre projects near the image (the rest cannot touch it)
    const Eigen::Vector2d uv = cam.project(pc);
    const double r_px = 0.6 * cam.fx() * d.diameter_m / pc.z();  // a little more than its radius (distortion)
    if (uv.x() < -r_px - margin_px || uv.y() < -r_px - margin_px || uv.x() > cam.width_px + r_px + margin_px ||
        uv.y() > cam.height_px + r_px + margin_px)
      continue;
    discs.circles.push_back({static_cast<int>(discs.circles.size()), d.center_m, d.diameter_m});
    holes.push_back(d.hole_diameter_m);
    out.ids.push_back(layout.disc_ids[k]);
  }
  out.truth = project_truth(discs, pose, cam);
  cv::Mat dark(cam.height_px, cam.width_px, CV_32F, cv::Scalar(0));
  add_discs(dark, discs, holes, out.truth, pose, cam, opt);
  if (opt.surround_darkness > 0) {
    Eigen::Vector2d lo = layout.discs[0].center_m, hi = lo;
    for (const auto& d : layout.discs) lo = lo.cwiseMin(d.center_m), hi = hi.cwiseMax(d.center_m);
    const Eigen::Vector2d m(opt.card_margin_m, opt.card_margin_m);
    add_surround(dark, lo - m, hi + m, pose, cam, opt);
  }
  out.image = finish_image(dark, cam, opt, &out.full_scale);
  return out;
}

}  // namespace stiffscope::twin
