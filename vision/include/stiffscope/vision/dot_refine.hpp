// vision/dot_refine.hpp - sub-pixel refinement of one dark elliptical dot by an intensity-model fit.
//
// Works for any dark-on-light dot (the four-circle plate, calibration dot grids). Pixel coordinates follow
// OpenCV: pixel (i, j) has its centre at x = i, y = j and covers [i-1/2, i+1/2] x [j-1/2, j+1/2].
#pragma once
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace stiffscope::vision {

// An ellipse in the image: centre, semi-axes a >= b and the angle of the a axis from +x towards +y.
struct Ellipse {
  Eigen::Vector2d center_px{0, 0};
  double a_px = 0;
  double b_px = 0;
  double angle_rad = 0;
};

struct RefineOptions {
  double initial_blur_px = 1.0;    // starting value of the fitted edge blur (Gaussian sigma incl. pixel)
  double band_min_px = 3.0;        // the fit uses pixels within max(band_min, band_sigmas * blur + 1) of the edge
  double band_sigmas = 3.0;
  // Beyond the band, a ring of background (and the dot's dark inside) where the model is linear in the illumination:
  // it pins the illumination gradient, which otherwise trades off against the centre. Its width is
  // max(background_ring_min_px, background_ring_radii * the dot's radius) (0 and 0: no ring, the band alone).
  double background_ring_min_px = 12.0;
  double background_ring_radii = 1.0;
  int max_iterations = 40;
  int sectors = 16;                // angular sectors for the edge-offset residual and blur anisotropy
  double full_scale = 255;         // pixel value at which the sensor clips
  // Weight the pixels by a noise model that grows with intensity, var(I) = a + b I (read noise + shot noise: b is
  // 1 / gain in DN per electron), estimated from the unweighted fit's residuals. Off: ordinary least squares.
  bool weight_by_noise = true;
  // Other dark shapes near this dot (the neighbours of a dot grid). The window's pixels inside a neighbour's ellipse
  // grown by the edge band's width are left out, so that no neighbour's edge enters the band or the background ring:
  // on a grid whose gaps are narrower than the ring, the neighbours pulled each centre towards the nearer side
  // (0.016 px at a 6 px wide dot, a bias that follows the target's tilt and that a calibration absorbs).
  std::vector<Ellipse> neighbours;
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

struct DotFit {
  // What stopped the fit (none when ok): what a caller branches on; `error` says it in words.
  enum class Failure { none, bad_input, border, too_small, no_contrast, few_edge_pixels, not_converged, moved_far, degenerate };
  bool ok = false;
  Failure failure = Failure::none;
  std::string error;               // why not ok: one phrase ("is too close to the image border for a complete edge", ...)
  Ellipse ellipse;
  Eigen::Matrix2d center_cov_px2 = Eigen::Matrix2d::Zero();  // from the fit (heteroscedasticity-robust)
  double diameter_px = 0;          // 2 sqrt(a b): the diameter of the circle of equal area
  double diameter_sigma_px = 0;
  double residual_px = 0;          // RMS over sectors of the edge's radial offset from the fitted ellipse
  double residual_noise_px = 0;    // what residual_px would be from image noise alone (robust noise level)
  double blur_px = 0;              // fitted edge sigma (optics + pixel)
  double blur_anisotropy = 1;      // sigma_max / sigma_min over edge directions (motion blur -> > 1)
  double blur_direction_rad = 0;   // edge-normal direction of sigma_max
  double background = 0;           // grey level around the dot (at the seed centre)
  double contrast = 0;             // background - dot grey level
  double noise = 0;                // RMS fit residual, grey levels
  double noise_variance_dn2 = 0;   // the estimated noise model var(I) = noise_variance_dn2 + noise_variance_per_dn * I
  double noise_variance_per_dn = 0;//   (zero when weight_by_noise is off)
  double clipped_fraction = 0;     // fraction of the window's pixels at full scale
  int pixels = 0;
  int iterations = 0;
};

// Refines a dot whose rough position and size are known (e.g. from blob moments: within ~1 px, ~10 %).
// Model: I = B(x) (1 - k Phi(-(d + s^2/2R)/s)), B linear in x (illumination), d the signed distance to the
// ellipse, s the blur, R = sqrt(ab) (curvature correction of a blurred disc), fitted by Levenberg-Marquardt
// on a band of pixels around the edge, plus a ring of background beyond it (and the dot's dark inside) where the model
// is linear in B; weighted by the noise model var(I) = a + b I estimated from the residuals (read + shot noise).
DotFit refine_dot(const cv::Mat& grey, const Ellipse& seed, const RefineOptions& opt = {});

}  // namespace stiffscope::vision
