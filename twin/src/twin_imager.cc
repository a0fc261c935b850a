// twin/twin_imager.cc - fast frames of the twin's plate (twin_imager.hpp).
#include "stiffscope/twin/twin_imager.hpp"

#include <atomic>
#include <cmath>
#include <cstring>
#include <deque>
#include <map>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace stiffscope::twin {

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
// drawn from the seed (drawing 2 Mpx of fresh normals for every frame would cost more than the rest of a frame):
// noise(x, y) = field((x + dx) mod w, (y + dy) mod h).
struct NoiseField {
  const cv::Mat* field;
  int dx, dy;
};
NoiseField unit_noise(cv::Size size, uint64_t seed) {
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
  const cv::Mat* f = &(*fields)[rng.uniform(0, kFields)];
  const int dx = rng.uniform(0, size.width), dy = rng.uniform(0, size.height);
  return {f, dx, dy};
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

cv::Mat TwinImager::exact_frame(int camera, const PlateView& view, PixelFormat format, double exposure_s, double gain_db,
                                uint64_t seed) const {
  RenderOptions o = opt_.render;
  o.bits = format == PixelFormat::Mono8 ? 8 : format == PixelFormat::Mono16 ? 16 : 12;
  // The signal grows with the exposure and the gain; the read noise with the gain.
  const double g = std::pow(10.0, gain_db / 20);
  o.white_dn8 *= exposure_s / opt_.nominal_exposure_s * g;
  o.contrast_dn8 *= exposure_s / opt_.nominal_exposure_s * g;
  o.read_noise_dn8 *= g;
  o.seed = seed;
  vision::Rigid3 plate = view.settled;
  plate.t_m += view.offset_m;
  return render(target_, vision::cam_from_plate(rig_, camera, plate), rig_.cameras.at(static_cast<size_t>(camera)).model, o).image;
}

cv::Mat TwinImager::frame(int camera, const PlateView& view, PixelFormat format, double exposure_s, double gain_db, uint64_t seed) {
  if (opt_.exact_frames) return exact_frame(camera, view, format, exposure_s, gain_db, seed);
  const vision::CameraModel& m = rig_.cameras.at(static_cast<size_t>(camera)).model;
  cv::Mat out(m.height_px, m.width_px, format == PixelFormat::Mono8 ? CV_8U : CV_16U);
  frame_into(out, camera, view, format, exposure_s, gain_db, seed);
  return out;
}

void TwinImager::frame_into(cv::Mat& out, int camera, const PlateView& view, PixelFormat format, double exposure_s, double gain_db,
                            uint64_t seed) {
  if (opt_.exact_frames) {
    const cv::Mat f = exact_frame(camera, view, format, exposure_s, gain_db, seed);
    if (out.size() != f.size() || out.type() != f.type()) throw std::invalid_argument("TwinImager: the buffer is not the camera's image size and format");
    f.copyTo(out);
    return;
  }
  const std::shared_ptr<const cv::Mat> base = clean(camera, view.settled);
  if (out.size() != base->size()) throw std::invalid_argument("TwinImager: the buffer is not the camera's image size");
  const cv::Mat* signal = base.get();
  thread_local cv::Mat shifted;  // reused: a frame allocates nothing of its size
  const Eigen::Vector2d d = offset_px(camera, view);
  if (!d.isZero()) {
    const cv::Matx23d shift(1, 0, d.x(), 0, 1, d.y());
    cv::warpAffine(*base, shifted, shift, base->size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    signal = &shifted;
  }
  const double fs = full_scale_dn(format);
  const double s8 = fs / 255.0;
  const double g = std::pow(10.0, gain_db / 20);
  const float scale = static_cast<float>(s8 * exposure_s / opt_.nominal_exposure_s * g);  // clean 8-bit DN -> the format's DN
  const RenderOptions& r = opt_.render;
  const float read = static_cast<float>(r.noise ? r.read_noise_dn8 * s8 * g : 0.0);
  const float inv_gain_e = static_cast<float>(r.noise && r.full_well_e > 0 ? fs / r.full_well_e : 0.0);  // DN per e-
  const float top = static_cast<float>(format == PixelFormat::Mono12 || format == PixelFormat::Mono12Packed ? 4095.0 : fs);
  const NoiseField n = unit_noise(signal->size(), seed);
  const int w = signal->cols, h = signal->rows;
  const bool eight = out.type() == CV_8U;
  // One pass: signal, shot noise (variance signal / gain) and read noise, rounded and clipped to the format.
  for (int y = 0; y < h; ++y) {
    const float* sp = signal->ptr<float>(y);
    const float* np = n.field->ptr<float>((y + n.dy) % h);
    uint8_t* o8 = eight ? out.ptr<uint8_t>(y) : nullptr;
    uint16_t* o16 = eight ? nullptr : out.ptr<uint16_t>(y);
    for (int x = 0; x < w; ++x) {
      int nx = x + n.dx;
      if (nx >= w) nx -= w;
      float v = sp[x] * scale;
      if (r.noise) v += np[nx] * std::sqrt(std::max(v, 0.0f) * inv_gain_e + read * read);
      v = std::min(std::max(std::nearbyint(v), 0.0f), top);
      if (eight) o8[x] = static_cast<uint8_t>(v);
      else o16[x] = static_cast<uint16_t>(v);
    }
  }
}

}  // namespace stiffscope::twin
