// twin/twin_device.hpp - the twin as a device on the bench, for the capture driver: the operator's hands (moving
// the wrist to a node, hanging and removing weights) act on it over time, the plate swings after a load change (a
// damped oscillation along the load, so that the settle wait has something to wait for), and its cameras (TwinCameras, a frame source) see the plate through a TwinImager. Time is a Clock: the
// simulated one advances with each frame (fast, deterministic), or the steady clock when fake GigE cameras serve the
// twin's images in real time.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <vector>

#include "stiffscope/acquisition/clock.hpp"
#include "stiffscope/acquisition/frame_source.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/twin/sim_faults.hpp"
#include "stiffscope/twin/twin_imager.hpp"

namespace stiffscope::twin {

using acquisition::Clock;

// Time that passes only when told to (sleep_s, or each simulated frame). Thread-safe.
class SimulatedClock : public Clock {
 public:
  double now_s() const override;
  void sleep_s(double s) override;

 private:
  mutable std::mutex mu_;
  double t_ = 0;
};

// Where the twin's plate and wrist are at rest for one capture of a session (device frame).
struct TwinState {
  vision::Rigid3 device_from_plate;
  Eigen::Vector3d wrist_m = Eigen::Vector3d::Zero();
  // Where the crank encoders put the wrist: the node the operator brought it to. A load deflects the links and joints
  // downstream of the encoders, which do not see it (that is why the cameras measure the compliance, thesis ch. 4):
  // for a loaded capture the reference's wrist, for a reference its own.
  Eigen::Vector3d sensed_wrist_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d load_direction = Eigen::Vector3d::Zero();  // unit, device axes; zero for a reference (no load)
  analysis::WristMotion motion;  // a loaded capture's: the twin's motion at W_r from its reference; zero for a reference
};

struct TwinMotionOptions {
  // chosen: a 700 g weight hung on its string sets the platform oscillating along the load, ~0.2 mm at first, dying
  // out within about a second.
  double swing_amplitude_m = 2e-4;
  double swing_decay_s = 0.12;      // the envelope's time constant
  double swing_frequency_hz = 1.7;
  double swing_stop_m = 1e-7;       // below this the swing has stopped (exactly at rest afterwards)
  // chosen: the operator moves the wrist to a new node along a smooth path in this time (exactly there afterwards).
  double approach_s = 0.6;
  // The cameras' slow drift (an effects file's drift, device axes): the plate the cameras see at time t is moved by
  // drift x t. Not the operator's choice: TwinBench sets it from the effects.
  Eigen::Vector3d drift_m_per_s = Eigen::Vector3d::Zero();
  std::string check() const;
};

class TwinDevice {
 public:
  // `states[k]`: capture k at rest. The wrist starts at `start_wrist_m`, unloaded, with the plate where states[0] has
  // it shifted by the difference.
  TwinDevice(std::vector<TwinState> states, const Eigen::Vector3d& start_wrist_m, const TwinMotionOptions& options = {});
  int capture_count() const { return static_cast<int>(states_.size()); }
  const TwinState& state(int capture) const { return states_.at(static_cast<size_t>(capture)); }

  // The operator's hands: go to capture k's state from time t on. A change of node moves the wrist there over
  // approach_s; a change of load (hung, changed or removed) makes the plate swing along the load.
  void go_to(int capture, double t_s);
  int current() const;
  PlateView plate(double t_s) const;    // where the cameras see the plate at t
  Eigen::Vector3d wrist(double t_s) const;
  // What the encoders see at time t (TwinState::sensed_wrist_m, along the same approach path).
  Eigen::Vector3d sensed_wrist(double t_s) const;
  double swing_m(double t_s) const;     // the swing's envelope at t (0 when at rest)

 private:
  // Where the field `to` of the current state's approach path is at t, from `from` (a raised cosine over approach_s).
  Eigen::Vector3d approach(double t_s, const Eigen::Vector3d& from, Eigen::Vector3d TwinState::*to) const;
  mutable std::mutex mu_;
  std::vector<TwinState> states_;
  TwinMotionOptions opt_;
  int current_ = -1;
  Eigen::Vector3d from_wrist_m_, from_sensed_m_, start_wrist_m_;
  double move_start_s_ = -1e9;
  double swing_start_s_ = -1e9;
  Eigen::Vector3d swing_dir_ = Eigen::Vector3d::Zero();
  vision::Rigid3 plate_at_start_;
};

// The twin's simulated stereo pair behind the frame-source interface (the one simulated camera source: `capture
// --camera sim` runs it on the twin's device, `simulate --session` through SimStereoSource on a plate set per
// capture): a trigger takes the plate where its plate source has it at the clock's time and (simulated clock) lets
// one frame period pass; each camera's frame is drawn by the TwinImager. Frames carry the camera's frame id and the
// clock's time as timestamp; the noise of a frame depends on the seed, the trigger and the camera only. Faults can be
// injected (SimulatedFaults: incomplete frames, a camera that dies).
struct TwinCamerasOptions {
  double frame_period_s = 1.0 / 15;  // the cameras' frame rate (simulated clock: each trigger advances it)
  uint64_t seed = 1;
  SimulatedFaults faults;
};

// Where the cameras see the plate at time t.
using PlateSource = std::function<PlateView(double t_s)>;

class TwinCameras : public SimulatedCameras {
 public:
  TwinCameras(TwinImager& imager, PlateSource plate, Clock& clock, const TwinCamerasOptions& options = {});
  // The plate where the twin's device has it (TwinDevice::plate).
  TwinCameras(TwinImager& imager, const TwinDevice& device, Clock& clock, const TwinCamerasOptions& options = {});
  uint64_t trigger() override;
  Frame grab(int camera, uint64_t trigger_id, double timeout_s) override;

 private:
  TwinImager& imager_;
  PlateSource plate_;
  Clock& clock_;
  TwinCamerasOptions opt_;
  struct Pending {
    PlateView view;
    double time_s = 0;
    int grabbed = 0;
  };
  std::map<uint64_t, Pending> pending_;
  uint64_t next_trigger_ = 1;
};

// splitmix64's finaliser: a well-mixed 64-bit number from any other (the twin's noise seeds are made of it).
uint64_t mix_seed(uint64_t x);
// The noise seed of a twin frame (seed, trigger, camera; independent of the order of the calls).
uint64_t twin_frame_seed(uint64_t seed, uint64_t trigger, int camera);

}  // namespace stiffscope::twin
