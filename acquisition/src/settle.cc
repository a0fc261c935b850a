// acquisition/settle.cc - frame differencing for the settle wait (settle.hpp).
#include "stiffscope/acquisition/settle.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace stiffscope::acquisition {

namespace {

// The mean of each whole block x block tile (one pass over the pixels, no converted copy of the image).
template <typename T>
cv::Mat block_means_of(const cv::Mat& img, int block) {
  const int w = std::max(1, img.cols / block), h = std::max(1, img.rows / block);
  const int bw = std::min(block, img.cols), bh = std::min(block, img.rows);
  cv::Mat out(h, w, CV_32F, cv::Scalar(0));
  std::vector<double> row(static_cast<size_t>(w));
  for (int by = 0; by < h; ++by) {
    std::fill(row.begin(), row.end(), 0.0);
    for (int y = by * bh; y < (by + 1) * bh; ++y) {
      const T* p = img.ptr<T>(y);
      for (int bx = 0; bx < w; ++bx) {
        uint64_t sum = 0;
        for (int x = bx * bw; x < (bx + 1) * bw; ++x) sum += p[x];
        row[static_cast<size_t>(bx)] += static_cast<double>(sum);
      }
    }
    for (int bx = 0; bx < w; ++bx) out.at<float>(by, bx) = static_cast<float>(row[static_cast<size_t>(bx)] / (bw * bh));
  }
  return out;
}

cv::Mat block_means(const cv::Mat& img, int block) {
  if (img.type() == CV_8U) return block_means_of<uint8_t>(img, block);
  if (img.type() == CV_16U) return block_means_of<uint16_t>(img, block);
  cv::Mat f;
  img.convertTo(f, CV_16U);
  return block_means_of<uint16_t>(f, block);
}

double median_of(std::vector<float>& v) {
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  return v[m];
}

// Largest |change - median change| / (1.4826 x median absolute deviation), with a floor on the spread so that
// noise-free images do not divide by zero.
double motion_sigma(const cv::Mat& a, const cv::Mat& b, double floor) {
  cv::Mat d = b - a;
  std::vector<float> v(d.begin<float>(), d.end<float>());
  if (v.empty()) return 0;
  const double med = median_of(v);
  for (float& x : v) x = std::abs(x - static_cast<float>(med));
  std::vector<float> dev = v;
  const double sigma = std::max(1.4826 * median_of(dev), floor);
  return *std::max_element(v.begin(), v.end()) / sigma;
}

double full_scale_of(const cv::Mat& m) { return m.depth() == CV_8U ? 255.0 : 4095.0; }

}  // namespace

std::string SettleOptions::check() const {
  if (block_px < 2 || block_px > 256) return "settle block_px must be 2 to 256";
  if (!(threshold_sigma >= 3 && threshold_sigma <= 1000)) return "settle threshold_sigma must be 3 to 1000";
  if (still_frames < 1 || still_frames > 1000) return "settle still_frames must be 1 to 1000";
  if (!(timeout_s > 0 && timeout_s <= 3600)) return "settle timeout_s must be within 0 and 3600 s";
  return "";
}

double block_motion_sigma(const cv::Mat& a, const cv::Mat& b, int block_px) {
  if (a.size() != b.size() || a.type() != b.type()) throw std::invalid_argument("block_motion_sigma: the two images differ in size or type");
  // The floor: a 1/50 DN spread at 8-bit scale (quantised noise-free images).
  return motion_sigma(block_means(a, block_px), block_means(b, block_px), 0.02 * full_scale_of(a) / 255 / block_px);
}

SettleDetector::SettleDetector(const SettleOptions& options) : opt_(options) {
  const std::string why = opt_.check();
  if (!why.empty()) throw std::invalid_argument(why);
}

void SettleDetector::reset() {
  previous_.clear();
  last_ = {};
}

SettleReading SettleDetector::update(const std::vector<cv::Mat>& images) {
  std::vector<cv::Mat> means;
  for (const cv::Mat& m : images) means.push_back(block_means(m, opt_.block_px));
  SettleReading r;
  if (previous_.size() == means.size()) {
    for (size_t k = 0; k < means.size(); ++k) {
      if (means[k].size() != previous_[k].size()) continue;
      const double s = motion_sigma(previous_[k], means[k], 0.02 * full_scale_of(images[k]) / 255 / opt_.block_px);
      if (s > r.motion_sigma) {
        r.motion_sigma = s;
        if (s > opt_.threshold_sigma) r.moving_camera = static_cast<int>(k);
      }
    }
    r.still_count = r.moving_camera < 0 ? last_.still_count + 1 : 0;
  }
  r.settled = r.still_count >= opt_.still_frames;
  previous_ = std::move(means);
  last_ = r;
  return r;
}

}  // namespace stiffscope::acquisition
