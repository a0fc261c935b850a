// twin/twin_device.cc - the twin on the bench: clocks, hands, swing, cameras (twin_device.hpp).
#include "stiffscope/twin/twin_device.hpp"

#include "stiffscope/twin/sim_faults.hpp"

#include <cmath>
#include <stdexcept>
#include <thread>

namespace stiffscope::twin {

double SimulatedClock::now_s() const {
  std::lock_guard<std::mutex> lock(mu_);
  return t_;
}
void SimulatedClock::sleep_s(double s) {
  std::lock_guard<std::mutex> lock(mu_);
  if (s > 0) t_ += s;
}

std::string TwinMotionOptions::check() const {
  if (!(swing_amplitude_m >= 0 && swing_amplitude_m <= 0.01)) return "swing_amplitude_m must be 0 to 10 mm";
  if (!(swing_decay_s > 0 && swing_decay_s <= 60)) return "swing_decay_s must be within 0 and 60 s";
  if (!(swing_frequency_hz >= 0 && swing_frequency_hz <= 100)) return "swing_frequency_hz must be 0 to 100 Hz";
  if (!(swing_stop_m > 0)) return "swing_stop_m must be positive";
  if (!(approach_s >= 0 && approach_s <= 60)) return "approach_s must be 0 to 60 s";
  if (!drift_m_per_s.allFinite()) return "drift_m_per_s must be finite";
  return "";
}

TwinDevice::TwinDevice(std::vector<TwinState> states, const Eigen::Vector3d& start_wrist_m, const TwinMotionOptions& options)
    : states_(std::move(states)), opt_(options), from_wrist_m_(start_wrist_m), from_sensed_m_(start_wrist_m), start_wrist_m_(start_wrist_m) {
  const std::string why = opt_.check();
  if (!why.empty()) throw std::invalid_argument("TwinMotionOptions: " + why);
  if (states_.empty()) throw std::invalid_argument("TwinDevice: no captures");
  plate_at_start_ = states_[0].device_from_plate;
  plate_at_start_.t_m += start_wrist_m - states_[0].wrist_m;
}

int TwinDevice::current() const {
  std::lock_guard<std::mutex> lock(mu_);
  return current_;
}

void TwinDevice::go_to(int capture, double t_s) {
  std::lock_guard<std::mutex> lock(mu_);
  const TwinState& next = states_.at(static_cast<size_t>(capture));
  const TwinState* prev = current_ >= 0 ? &states_[static_cast<size_t>(current_)] : nullptr;
  // Where the wrist is now (mid-move or at rest).
  Eigen::Vector3d here = start_wrist_m_, here_sensed = start_wrist_m_;
  if (prev) {
    const double u = opt_.approach_s > 0 ? std::clamp((t_s - move_start_s_) / opt_.approach_s, 0.0, 1.0) : 1.0;
    here = from_wrist_m_ + (prev->wrist_m - from_wrist_m_) * (0.5 - 0.5 * std::cos(M_PI * u));
    here_sensed = from_sensed_m_ + (prev->sensed_wrist_m - from_sensed_m_) * (0.5 - 0.5 * std::cos(M_PI * u));
  }
  if (!prev || (next.wrist_m - prev->wrist_m).norm() > 1e-4) {  // another node: the hand moves the wrist there
    from_wrist_m_ = here;
    from_sensed_m_ = here_sensed;
    move_start_s_ = t_s;
  }
  const Eigen::Vector3d load_prev = prev ? prev->load_direction : Eigen::Vector3d::Zero();
  const bool same_node = prev && (next.wrist_m - prev->wrist_m).norm() <= 1e-3;
  if (same_node && (next.load_direction != load_prev || next.device_from_plate.t_m != prev->device_from_plate.t_m)) {
    // A load hung, changed or removed: the plate swings along the load (or the removed load's direction).
    const Eigen::Vector3d d = next.load_direction.isZero() ? load_prev : next.load_direction;
    if (!d.isZero()) {
      swing_dir_ = d.normalized();
      swing_start_s_ = t_s;
    }
  }
  current_ = capture;
}

double TwinDevice::swing_m(double t_s) const {
  std::lock_guard<std::mutex> lock(mu_);
  const double dt = t_s - swing_start_s_;
  if (dt < 0) return 0;
  const double a = opt_.swing_amplitude_m * std::exp(-dt / opt_.swing_decay_s);
  return a < opt_.swing_stop_m ? 0 : a;
}

Eigen::Vector3d TwinDevice::approach(double t_s, const Eigen::Vector3d& from, Eigen::Vector3d TwinState::*to) const {
  std::lock_guard<std::mutex> lock(mu_);
  if (current_ < 0) return start_wrist_m_;
  const Eigen::Vector3d& target = states_[static_cast<size_t>(current_)].*to;
  const double u = opt_.approach_s > 0 ? std::clamp((t_s - move_start_s_) / opt_.approach_s, 0.0, 1.0) : 1.0;
  return from + (target - from) * (0.5 - 0.5 * std::cos(M_PI * u));
}

Eigen::Vector3d TwinDevice::wrist(double t_s) const { return approach(t_s, from_wrist_m_, &TwinState::wrist_m); }

Eigen::Vector3d TwinDevice::sensed_wrist(double t_s) const { return approach(t_s, from_sensed_m_, &TwinState::sensed_wrist_m); }

PlateView TwinDevice::plate(double t_s) const {
  PlateView v;
  const Eigen::Vector3d w = wrist(t_s);
  const double a = swing_m(t_s);
  std::lock_guard<std::mutex> lock(mu_);
  if (current_ < 0) {
    v.settled = plate_at_start_;
    v.offset_m = opt_.drift_m_per_s * t_s;
    return v;
  }
  const TwinState& s = states_[static_cast<size_t>(current_)];
  v.settled = s.device_from_plate;
  v.offset_m = w - s.wrist_m + opt_.drift_m_per_s * t_s;
  if (a > 0) v.offset_m += swing_dir_ * a * std::cos(2 * M_PI * opt_.swing_frequency_hz * (t_s - swing_start_s_));
  return v;
}

// ---- the twin's cameras ----

uint64_t mix_seed(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

uint64_t twin_frame_seed(uint64_t seed, uint64_t trigger, int camera) {
  return mix_seed(mix_seed(mix_seed(seed) ^ trigger) ^ static_cast<uint64_t>(camera + 1));
}

TwinCameras::TwinCameras(TwinImager& imager, PlateSource plate, Clock& clock, const TwinCamerasOptions& options)
    : SimulatedCameras(imager.rig().camera_names(), "the twin"), imager_(imager), plate_(std::move(plate)), clock_(clock), opt_(options) {
  if (!(opt_.frame_period_s > 0)) throw std::invalid_argument("TwinCamerasOptions: frame_period_s must be positive");
  if (!plate_) throw std::invalid_argument("TwinCameras: no plate source");
}

TwinCameras::TwinCameras(TwinImager& imager, const TwinDevice& device, Clock& clock, const TwinCamerasOptions& options)
    : TwinCameras(imager, [&device](double t_s) { return device.plate(t_s); }, clock, options) {}

uint64_t TwinCameras::trigger() {
  const uint64_t id = next_trigger_++;
  Pending p;
  p.time_s = clock_.now_s();
  p.view = plate_(p.time_s);
  pending_[id] = p;
  while (pending_.size() > 16) pending_.erase(pending_.begin());
  if (dynamic_cast<SimulatedClock*>(&clock_)) clock_.sleep_s(opt_.frame_period_s);  // a frame takes its period
  return id;
}

Frame TwinCameras::grab(int camera, uint64_t trigger_id, double) {
  Frame f;
  const auto it = pending_.find(trigger_id);
  const bool known = it != pending_.end();
  const bool draw = begin_frame(f, camera, trigger_id, known, opt_.faults, twin_frame_seed(opt_.seed ^ 0x5bd1e995ULL, trigger_id, camera));
  if (!known || f.status == FrameStatus::lost) return f;
  f.timestamp_ns = std::llround(it->second.time_s * 1e9);
  if (draw) {
    const CameraConfig& c = configured(camera);
    f.image = imager_.frame(camera, it->second.view, c.pixel_format, c.exposure_s, c.gain_db, twin_frame_seed(opt_.seed, trigger_id, camera));
  }
  if (++it->second.grabbed == camera_count()) pending_.erase(it);
  return f;
}

}  // namespace stiffscope::twin
