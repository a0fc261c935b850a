#include "stiffscope/vision/blobs.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace stiffscope::vision {

void BlobOptions::check() const {
  auto fail = [](const std::string& why) { throw std::invalid_argument("blob options: " + why + "."); };
  if (!(min_diameter_px > 0) || !std::isfinite(min_diameter_px)) fail("min_diameter_px must be a positive number of pixels");
  if (!(max_diameter_px >= min_diameter_px) || !std::isfinite(max_diameter_px)) fail("max_diameter_px must be at least min_diameter_px");
  if (!(threshold_fraction > 0 && threshold_fraction <= 1)) fail("threshold_fraction must be in (0, 1]");
  if (!(min_contrast_fraction >= 0 && min_contrast_fraction < 1)) fail("min_contrast_fraction must be in [0, 1)");
  if (decimation < 0) fail("decimation must be 0 (chosen from min_diameter_px) or positive");
}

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
  cv::Mat thr, diff, mask, mask2;
  bg.convertTo(thr, CV_8U, opt.threshold_fraction);
  cv::compare(med, thr, mask, cv::CMP_LT);
  cv::subtract(bg, med, diff);  // saturates at 0
  cv::compare(diff, static_cast<int>(opt.min_contrast_fraction * 255), mask2, cv::CMP_GT);
  cv::bitwise_and(mask, mask2, mask);
  // The outer boundary of every component; the moments are then taken over the blob's pixels. Not only the
  // outermost ones (RETR_EXTERNAL): a dark region that encloses light ones (the dark surround of a white card wholly
  // in view, a frame, a ring of shadow) would hide every blob inside them. With RETR_CCOMP the outer boundaries of
  // all components are the contours without a parent; the others are the boundaries of holes.
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;
  cv::findContours(mask, contours, hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_SIMPLE);
  const double min_area = M_PI / 4 * std::pow(opt.min_diameter_px / f, 2);
  const double max_area = M_PI / 4 * std::pow(opt.max_diameter_px / f, 2);
  for (size_t ci = 0; ci < contours.size(); ++ci) {
    if (hierarchy[ci][3] >= 0) continue;  // a hole's boundary
    const auto& contour = contours[ci];
    const cv::Rect r = cv::boundingRect(contour);
    if (r.width * r.height < min_area || r.area() > 4 * max_area) continue;
    const int bx = r.x, by = r.y, bw = r.width, bh = r.height;
    const cv::Moments mo = cv::moments(mask(r), true);
    const double area = mo.m00;
    if (area < min_area || area > max_area) continue;
    const double m00 = mo.m00, m10 = mo.m10 + bx * m00, m01 = mo.m01 + by * m00;
    const double m20 = mo.m20 + 2 * bx * mo.m10 + double(bx) * bx * m00;
    const double m02 = mo.m02 + 2 * by * mo.m01 + double(by) * by * m00;
    const double m11 = mo.m11 + bx * mo.m01 + by * mo.m10 + double(bx) * by * m00;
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
