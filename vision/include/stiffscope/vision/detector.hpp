// vision/detector.hpp - finds and identifies the circles of a target in one image, with sub-pixel ellipses.
#pragma once
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "stiffscope/vision/blobs.hpp"
#include "stiffscope/vision/dot_refine.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::vision {

struct DetectorOptions {
  BlobOptions blobs;
  RefineOptions refine;
  double geometry_tolerance = 0.03;   // RMS misfit of an affine plate->image map, fraction of the target's size
  double diameter_tolerance = 0.06;   // each circle's size vs the others', relative (3.08 vs 3.5 mm: 14 %)
  double max_residual_px = 0.03;      // edge offset RMS above which an edge is "not an ellipse"
  double max_blur_anisotropy = 1.25;  // sigma_max / sigma_min of the edges above which we call it motion blur
  double max_blur_px = 4.0;           // edge blur above which the image is out of focus
  double max_clipped_fraction = 0.01; // clipped pixels allowed in one circle's fit window
  double stray_blob_min_fraction = 0.5;  // extra blobs at least this x the smallest circle are "circle-like"
  int max_candidates = 16;
  // Where to look first, in image pixels (e.g. search_region_around the previous detection, or the circles' projection
  // from the expected pose); empty: the whole image. The coarse search runs inside it; if the target is not found
  // there, the whole image is searched, so a wrong region costs time, never a detection.
  cv::Rect search_region_px;
  // Throws std::invalid_argument (one sentence naming the field) when a field, or one of blobs and refine, is out of
  // its range.
  void check() const;
};

struct DetectedCircle {
  int id = 0;
  double nominal_diameter_m = 0;
  DotFit fit;                          // ellipse, centre covariance, residual ...
};

struct Detection {
  bool ok = false;
  std::string error;                   // one sentence when !ok
  std::vector<DetectedCircle> circles; // by id, when ok
  double scale_m_per_px = 0;           // sum of the rectangle's nominal side lengths / sum of measured ones
  std::vector<Blob> blobs;             // the coarse blobs found (for diagnostics)
};

// Image-level checks (empty, uniform/black, saturated); returns "" if the image is usable.
std::string check_image_usable(const cv::Mat& grey, double full_scale);

// Detects the target in an 8- or 16-bit grey image. Never throws for a bad image: returns !ok with a reason.
Detection detect_target(const cv::Mat& grey, const Target& target, const DetectorOptions& opt = {});

// The bounding box of a detection's circles grown by margin_px on every side (empty if it is not ok).
cv::Rect search_region_around(const Detection& d, double margin_px);

// Per-circle displacement between two detections of the same target (after - before) and its covariance.
struct CircleDisplacement {
  int id = 0;
  Eigen::Vector2d displacement_px{0, 0};
  Eigen::Matrix2d cov_px2 = Eigen::Matrix2d::Zero();
};
std::vector<CircleDisplacement> displacements(const Detection& before, const Detection& after);

}  // namespace stiffscope::vision
