// acquisition/twin_imager.cc - fast frames of the twin's plate (twin_imager.hpp).
#include "stiffscope/acquisition/twin_imager.hpp"

#include <atomic>
#include <cmath>
#include <cstring>
#include <deque>
#include <map>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace stiffscope::acquisition {

struct TwinImager::CameraCache {
  std::mutex mu;
  std::deque<std::pair<std::string, std::shared_ptr<const cv::Mat>>> entries;  // pose bytes -> clean CV_32F (8-bit DN)
  std::atomic<int64_t> misses{0};
};

namespace {

std::string pose_key(const vision::Rigid3& p) {
  std::string k(sizeof(double) * 12, '\0');
  double v[12];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) v[r * 3 + c] = p.R(r, c);
  for (int i = 0; i < 3; ++i) v[9 + i] = p.t_m[i];
  std::memcpy(k.data(), v, sizeof(v));
  return k;
}

// Unit Gaussian noise for one frame: one of a few fields drawn once per image size, cyclically shifted by an offset
// drawn from the seed (drawing 2 Mpx of fresh normals for every frame would cost more than the rest of a frame).
cv::Mat unit_noise(cv::Size size, uint64_t seed) {
  constexpr int kFields = 4;
  static std::mutex mu;
  static std::map<std::pair<int, int>, std::vector<cv::Mat>> bank;
  std::vector<cv::Mat>* fields;
  {
    std::lock_guard<std::mutex> lock(mu);
    fields = &bank[{size.width, size.height}];
    if (fields->empty())
      for (int i = 0; i < kFields; ++i) {
        cv::Mat f(size.height, size.width, CV_32F);
        cv::RNG rng(0x9e3779b9u + static_cast<unsigned>(i));
        rng.fill(f, cv::RNG::NORMAL, 0.0, 1.0);
        fields->push_back(f);
      }
  }
  cv::RNG rng(seed);
  const cv::Mat& f = (*fields)[rng.uniform(0, kFields)];
  const int dx = rng.uniform(0, size.width), dy = rng.uniform(0, size.height);
  cv::Mat out(size, CV_32F);
  // out(x, y) = f((x + dx) mod w, (y + dy) mod h): four rectangles.
  const int w1 = size.width - dx, h1 = size.height - dy;
  f(cv::Rect(dx, dy, w1, h1)).copyTo(out(cv::Rect(0, 0, w1, h1)));
  if (dx > 0) f(cv::Rect(0, dy, dx, h1)).copyTo(out(cv::Rect(w1, 0, dx, h1)));
  if (dy > 0) f(cv::Rect(dx, 0, w1, dy)).copyTo(out(cv::Rect(0, h1, w1, dy)));
  if (dx > 0 && dy > 0) f(cv::Rect(0, 0, dx, dy)).copyTo(out(cv::Rect(w1, h1, dx, dy)));
  return out;
}

}  // namespace

TwinImager::TwinImager(const vision::StereoRig& rig, const vision::Target& target, const TwinImagingOptions& options)
    : rig_(rig), target_(target), opt_(options) {
  if (rig_.cameras.empty()) throw std::invalid_argument(rig_.source + ": the rig has no cameras to simulate");
  if (!rig_.device) throw std::invalid_argument(rig_.source + ": the twin's cameras need the rig's device axes (field 'device')");
  if (!(opt_.nominal_exposure_s > 0)) throw std::invalid_argument("TwinImagingOptions: nominal_exposure_s must be positive");
  for (size_t k = 0; k < rig_.cameras.size(); ++k) caches_.push_back(std::make_unique<CameraCache>());
}

TwinImager::~TwinImager() = default;

int64_t TwinImager::exact_renders() const {
  int64_t n = 0;
  for (const auto& c : caches_) n += c->misses.load();
  return n;
}

std::shared_ptr<const cv::Mat> TwinImager::clean(int camera, const vision::Rigid3& device_from_plate) {
  CameraCache& c = *caches_.at(static_cast<size_t>(camera));
  const std::string key = pose_key(device_from_plate);
  {
    std::lock_guard<std::mutex> lock(c.mu);
    for (const auto& e : c.entries)
      if (e.first == key) return e.second;
  }
  RenderOptions o = opt_.render;
  o.noise = false;
  o.bits = 16;  // quantised at 16 bits: the clean signal to 1/257 of an 8-bit DN
  const Rendered r = render(target_, vision::cam_from_plate(rig_, camera, device_from_plate), rig_.cameras[static_cast<size_t>(camera)].model, o);
  auto img = std::make_shared<cv::Mat>();
  r.image.convertTo(*img, CV_32F, 1.0 / 257.0);  // 8-bit DN
  ++c.misses;
  std::lock_guard<std::mutex> lock(c.mu);
  c.entries.emplace_back(key, img);
  while (static_cast<int>(c.entries.size()) > opt_.cache_poses) c.entries.pop_front();
  return img;
}

Eigen::Vector2d TwinImager::offset_px(int camera, const PlateView& view) const {
  if (view.offset_m.isZero()) return Eigen::Vector2d::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const vision::TargetCircle& t : target_.circles) centroid += Eigen::Vector3d(t.center_m.x(), t.center_m.y(), 0);
  centroid /= std::max<size_t>(1, target_.circles.size());
  const vision::Rigid3 rig_from_device = rig_.device->device_from_rig.inverse();
  const Eigen::Vector3d p = view.settled * centroid;  // device frame
  return vision::project_in_rig(rig_, camera, rig_from_device * (p + view.offset_m)) - vision::project_in_rig(rig_, camera, rig_from_device * p);
}

cv::Mat TwinImager::frame(int camera, const PlateView& view, PixelFormat format, double exposure_s, double gain_db, uint64_t seed) {
  const vision::CameraModel& m = rig_.cameras.at(static_cast<size_t>(camera)).model;
  cv::Mat out(m.height_px, m.width_px, format == PixelFormat::Mono8 ? CV_8U : CV_16U);
  frame_into(out, camera, view, format, exposure_s, gain_db, seed);
  return out;
}

void TwinImager::frame_into(cv::Mat& out, int camera, const PlateView& view, PixelFormat format, double exposure_s, double gain_db,
                            uint64_t seed) {
  const std::shared_ptr<const cv::Mat> base = clean(camera, view.settled);
  if (out.size() != base->size()) throw std::invalid_argument("TwinImager: the buffer is not the camera's image size");
  cv::Mat signal;
  const Eigen::Vector2d d = offset_px(camera, view);
  if (d.isZero()) {
    signal = base->clone();
  } else {
    const cv::Matx23d shift(1, 0, d.x(), 0, 1, d.y());
    cv::warpAffine(*base, signal, shift, base->size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  }
  const double fs = full_scale_dn(format);
  const double s8 = fs / 255.0;
  const double g = std::pow(10.0, gain_db / 20);
  signal *= s8 * exposure_s / opt_.nominal_exposure_s * g;  // the format's DN
  const RenderOptions& r = opt_.render;
  if (r.noise) {
    const double read = r.read_noise_dn8 * s8 * g;
    const double gain_e = r.full_well_e > 0 ? r.full_well_e / fs : 0;  // e- per DN
    cv::Mat sigma;
    if (gain_e > 0) {
      cv::Mat var = cv::max(signal, 0.0) / gain_e + read * read;
      cv::sqrt(var, sigma);
    }
    const cv::Mat n = unit_noise(signal.size(), seed);
    if (gain_e > 0)
      signal += n.mul(sigma);
    else
      signal += n * read;
  }
  signal.convertTo(out, out.type());  // rounds and saturates to 0 .. 255 / 65535
  if (format == PixelFormat::Mono12 || format == PixelFormat::Mono12Packed) cv::min(out, 4095, out);
}

}  // namespace stiffscope::acquisition
