// vision/blobs.hpp - coarse dark-blob finder: decimate, median filter, threshold against the local
// background, connected components, moments. Positions are good to ~1 px; refine with refine_dot.
#pragma once
#include <opencv2/core.hpp>
#include <vector>

#include "stiffscope/vision/dot_refine.hpp"

namespace stiffscope::vision {

struct BlobOptions {
  double min_diameter_px = 10;     // blobs of smaller equivalent diameter are ignored (specks)
  double max_diameter_px = 160;    // larger ones are ignored (shadows, the plate's edge)
  double threshold_fraction = 0.6; // dark = below this fraction of the local background
  double min_contrast_fraction = 0.15;  // ... and darker than the background by this fraction of full scale x
  int decimation = 0;              // 0: choose from min_diameter_px (2 if it is >= 8, else 1)
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

struct Blob {
  Ellipse ellipse;                 // from the second moments of the binary blob (full-resolution px)
  double area_px2 = 0;
  double diameter_px = 0;          // 2 sqrt(a b)
  double roundness = 0;            // b / a
  double fill = 0;                 // area / (pi a b): ~1 for a filled ellipse, < 1 for a ring or a blob with holes
  cv::Rect bbox;                   // full resolution
  bool touches_border = false;
  bool has_hole = false;           // a white region inside (e.g. a "donut" marker)
};

// Finds dark blobs in an 8- or 16-bit grey image. `full_scale` is the clipping value (255 for 8-bit).
std::vector<Blob> find_dark_blobs(const cv::Mat& grey, double full_scale, const BlobOptions& opt = {});

}  // namespace stiffscope::vision
