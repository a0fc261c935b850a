// acquisition/capture_session.hpp - a whole capture session as `stiffscope capture` runs it: the plan's captures, the
// session folder (created, or resumed), the cameras (the rig's GigE cameras through Aravis, or a simulated bench's),
// the encoders (counts from a file / pipe / stdin through an encoder calibration, or the simulated bench's), and the
// capture driver. The twin's bench comes in through a BenchFactory (twin/twin_capture.hpp); the app parses options
// into CaptureSessionOptions and prints what comes back.
#pragma once
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "stiffscope/acquisition/aravis_source.hpp"
#include "stiffscope/acquisition/capture_driver.hpp"
#include "stiffscope/acquisition/encoder_source.hpp"
#include "stiffscope/analysis/device.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::acquisition {

enum class CameraBackend { sim, aravis };

// A bench that is not the lab's (the twin's): its cameras, its clock, its encoders and the operator's hands, and
// whatever they use (kept alive for the session).
struct CaptureBench {
  std::unique_ptr<FrameSource> cameras;
  std::unique_ptr<Clock> clock;
  std::function<EncoderSample(double timeout_s)> read_encoders;
  std::function<void(int capture, double t_s)> act;
  std::shared_ptr<void> keep;
};
// What a simulated bench is built from: the device, the plan's captures in order, the rig and the target.
struct BenchSetup {
  const analysis::DeviceModel& device;
  const std::vector<recordings::CaptureState>& steps;
  const vision::StereoRig& rig;
  const vision::Target& target;
};
using BenchFactory = std::function<CaptureBench(const BenchSetup&)>;

struct CaptureSessionOptions {
  std::filesystem::path plan_file, session_dir;
  std::filesystem::path rig_file;     // empty: config/rig_sim.yaml (the twin's rig)
  std::filesystem::path device_file;  // empty: config/hiphad.yaml
  std::filesystem::path target_file;  // empty: the four-circle plate
  CameraBackend camera = CameraBackend::sim;
  bool resume = false;
  std::string operator_name;
  std::string notes;
  CaptureOptions capture;             // camera settings (exposure, gain, pixel format, averaging), settle, guidance
  // Camera sim: the simulated bench (twin::run_capture_session sets the twin's).
  BenchFactory simulated_bench;
  // Camera aravis: how the cameras are reached, and the encoders: a file, a named pipe or "-" (stdin) of counts read
  // through an encoder calibration file; none: no guidance (the operator is asked to move to each node).
  AravisOptions aravis;
  std::vector<std::string> netns;     // per rig camera (tests with fake cameras; STIFFSCOPE_GIGE_NETNS)
  std::string encoders;
  std::filesystem::path encoder_calibration;
  // Empty when usable, else one sentence naming the option.
  std::string check() const;
};

struct CaptureSessionResult {
  CaptureResult run;
  recordings::ResumeReport resume;  // when resumed
  std::filesystem::path session_dir;
  int total = 0;
};

struct CaptureCallbacks {
  std::function<bool(const std::string& prompt)> confirm;  // empty: --yes
  std::function<void(const CaptureStatus&)> on_status;
  std::function<void(const std::vector<Frame>&, const CaptureStatus&)> on_frames;
  // Called once the session is open and the cameras are ready (the live view starts showing).
  std::function<void(const CaptureEnvironment&)> on_ready;
};

// Throws std::invalid_argument for camera sim without a simulated bench, std::runtime_error (one sentence) for bad inputs: files, a plan node outside the workspace, a rig naming one
// camera twice, a session folder of another plan (recordings::SessionError), a camera that does not answer
// (AcquisitionError). A run that stops (camera lost, encoders stopped) returns with run.stopped set.
CaptureSessionResult run_capture_session(const CaptureSessionOptions& options, const CaptureCallbacks& callbacks = {});

}  // namespace stiffscope::acquisition
