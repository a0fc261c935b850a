#include "stiffscope/vision/blobs.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace stiffscope::vision {

std::vector<Blob> find_dark_blobs(const cv::Mat& grey, double full_scale, const BlobOptions& opt) {
  std::vector<Blob> out;
  if (grey.empty()) return out;
  cv::Mat g8;
  if (grey.depth() == CV_8U) g8 = grey;
  else grey.convertTo(g8, CV_8U, 255.0 / full_scale);
  const int f = opt.decimation > 0 ? opt.decimation : (opt.min_diameter_px >= 8 ? 2 : 1);
  cv::Mat small;
  if (f > 1) cv::resize(g8, small, cv::Size(g8.cols / f, g8.rows / f), 0, 0, cv::INTER_AREA);
  else small = g8;
  cv::Mat med;
  cv::medianBlur(small, med, 3);
  // Local background: max filter (removes dark blobs up to max_diameter) on a 4x smaller image, smoothed.
  cv::Mat tiny, bg_tiny, bg;
  const int f2 = 4;
  cv::resize(med, tiny, cv::Size(std::max(1, med.cols / f2), std::max(1, med.rows / f2)), 0, 0, cv::INTER_AREA);
  const int ksize = static_cast<int>(std::ceil(opt.max_diameter_px / (f * f2))) * 2 + 3;
  cv::dilate(tiny, bg_tiny, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(ksize, ksize)));
  cv::blur(bg_tiny, bg_tiny, cv::Size(ksize, ksize));
  cv::resize(bg_tiny, bg, med.size(), 0, 0, cv::INTER_LINEAR);
  // mask: dark relative to background
  cv::Mat mask(med.size(), CV_8U);
  const int min_c = static_cast<int>(opt.min_contrast_fraction * 255);
  for (int y = 0; y < med.rows; ++y) {
    const uint8_t* m = med.ptr<uint8_t>(y);
    const uint8_t* b = bg.ptr<uint8_t>(y);
    uint8_t* o = mask.ptr<uint8_t>(y);
    for (int x = 0; x < med.cols; ++x) o[x] = (m[x] < opt.threshold_fraction * b[x] && b[x] - m[x] > min_c) ? 255 : 0;
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  const double min_area = M_PI / 4 * std::pow(opt.min_diameter_px / f, 2);
  const double max_area = M_PI / 4 * std::pow(opt.max_diameter_px / f, 2);
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area < min_area || area > max_area) continue;
    const int bx = stats.at<int>(i, cv::CC_STAT_LEFT), by = stats.at<int>(i, cv::CC_STAT_TOP);
    const int bw = stats.at<int>(i, cv::CC_STAT_WIDTH), bh = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    // moments of this label
    double m00 = 0, m10 = 0, m01 = 0, m20 = 0, m11 = 0, m02 = 0;
    for (int y = by; y < by + bh; ++y) {
      const int* l = labels.ptr<int>(y);
      for (int x = bx; x < bx + bw; ++x)
        if (l[x] == i) m00 += 1, m10 += x, m01 += y, m20 += double(x) * x, m11 += double(x) * y, m02 += double(y) * y;
    }
    const double cx = m10 / m00, cy = m01 / m00;
    // +1/12: each pixel is a unit square, not a point
    const double mu20 = m20 / m00 - cx * cx + 1.0 / 12, mu02 = m02 / m00 - cy * cy + 1.0 / 12,
                 mu11 = m11 / m00 - cx * cy;
    const double tr = mu20 + mu02, det = mu20 * mu02 - mu11 * mu11;
    const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
    const double l1 = tr / 2 + disc, l2 = std::max(tr / 2 - disc, 1e-6);
    Blob b;
    // filled ellipse: variance along an axis = (semi-axis)^2 / 4
    b.ellipse.a_px = 2 * std::sqrt(l1) * f;
    b.ellipse.b_px = 2 * std::sqrt(l2) * f;
    b.ellipse.angle_rad = 0.5 * std::atan2(2 * mu11, mu20 - mu02);
    b.ellipse.center_px = {(cx + 0.5) * f - 0.5, (cy + 0.5) * f - 0.5};
    b.area_px2 = area * double(f) * f;
    b.diameter_px = 2 * std::sqrt(b.ellipse.a_px * b.ellipse.b_px);
    b.roundness = b.ellipse.b_px / b.ellipse.a_px;
    b.fill = b.area_px2 / (M_PI * b.ellipse.a_px * b.ellipse.b_px);
    b.bbox = cv::Rect(bx * f, by * f, bw * f, bh * f);
    b.touches_border = bx <= 0 || by <= 0 || bx + bw >= mask.cols || by + bh >= mask.rows;
    // a hole: background pixels inside the bounding box not connected to the outside are approximated by
    // comparing the filled area of the outer contour with the blob area
    b.has_hole = b.fill < 0.85;
    out.push_back(b);
  }
  return out;
}

}  // namespace stiffscope::vision
