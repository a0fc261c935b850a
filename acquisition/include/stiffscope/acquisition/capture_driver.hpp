// acquisition/capture_driver.hpp - the one capture driver (thesis ch. 4, Fig. 4.5): for each capture of a plan, guide
// the operator to the node with the encoders, grab the unloaded reference, ask for the load ("hang 700 g on the +u1
// pulley, then press Enter"), wait until the images settle, grab the loaded set, show the displacement at once with
// its quality flags, next. Every capture goes through the one session writer (crash-safe, resumable).
// `stiffscope capture` (the lab's cameras, or the twin's with --camera sim) and the demo run it; what differs (the
// cameras, the encoders, who moves the device, who answers the prompts) is the environment handed to it.
// (`simulate --session` does not: it renders each capture's images directly, twin/twin_session.hpp.)
#pragma once
#include <Eigen/Core>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "stiffscope/acquisition/clock.hpp"
#include "stiffscope/acquisition/feedback.hpp"
#include "stiffscope/acquisition/frame_source.hpp"
#include "stiffscope/acquisition/settle.hpp"
#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/recordings/session.hpp"

namespace stiffscope::acquisition {

// The captures a numbered plan asks for, in capture order (capture k = element k): each run's unloaded reference
// (plan items' reference_capture) and the loaded captures that refer to it. Throws std::invalid_argument naming the
// plan when its numbering has a gap or a loaded capture without an earlier reference.
std::vector<recordings::CaptureState> capture_steps(const analysis::Plan& numbered_plan);

// One encoder reading: the raw counts (recorded with the capture) and the wrist they put (device frame).
struct EncoderSample {
  std::vector<int64_t> counts;
  Eigen::Vector3d wrist_m = Eigen::Vector3d::Zero();
};

struct CaptureOptions {
  CameraConfig camera;                  // every camera's settings (averaging = frames per state)
  GrabOptions grab;
  SettleOptions settle;
  double position_tolerance_m = 5e-4;   // the wrist within this of the node (every axis) before the reference
  int position_readings = 2;            // consecutive readings within tolerance
  double guidance_period_s = 0.1;       // between two encoder readings while guiding
  double guidance_timeout_s = 900;      // the operator has this long to reach a node
  double encoder_timeout_s = 2;         // an encoder source silent this long has stopped
  double gravity_m_per_s2 = 9.81;       // the weight to hang for a load level: level / g
  std::string check() const;            // empty when usable, else one phrase naming the field
};

// What the operator is shown while the session runs (the terminal and the live view).
struct CaptureStatus {
  enum class Phase { positioning, waiting, settling, grabbing, captured, measured, done };
  Phase phase = Phase::positioning;
  int capture = 0;                      // the capture being taken
  int total = 0;                        // the plan's captures
  int done = 0;                         // captures in the session
  recordings::CaptureState state;
  std::optional<Eigen::Vector3d> wrist_m;  // from the encoders
  double distance_m = 0;                // wrist to node, largest axis
  bool within_tolerance = false;
  SettleReading settle;
  int settle_needed = 0;                // still frames in a row the settle wait asks for
  std::optional<Feedback> last;         // the latest loaded capture's displacement
  int last_capture = -1;                // its index
  int64_t frames_dropped = 0;           // incomplete sets dropped so far (this run)
  std::string line;                     // one line for a terminal
};
const char* phase_name(CaptureStatus::Phase p);

// The world the driver acts in.
struct CaptureEnvironment {
  FrameSource* cameras = nullptr;
  Clock* clock = nullptr;
  vision::StereoRig rig;                // the rig given (names, and the feedback's triangulation)
  vision::Target target;
  // The encoders, or empty (no guidance: the operator is asked to move to the node). Throws on a source that stopped.
  std::function<EncoderSample(double timeout_s)> read_encoders;
  // The operator's hands in a simulation (the twin goes to capture k's state at time t); empty for a real device.
  std::function<void(int capture, double t_s)> act;
  // Asks the operator; returns when they confirm (true) or want to stop (false). --yes: true at once.
  std::function<bool(const std::string& prompt)> confirm;
  std::function<void(const CaptureStatus&)> on_status;
  // Every set of frames grabbed (the live view shows the latest).
  std::function<void(const std::vector<Frame>&, const CaptureStatus&)> on_frames;
  // The displacement of loaded capture `loaded` from its reference capture (default: session_displacement of the
  // files written, on `rig`: the plate pose of calibration::measure_capture).
  std::function<Feedback(int reference, int loaded)> measure;
};

struct CaptureResult {
  int first = 0;                 // the first capture taken in this run (after a resume: where it went on)
  int captured = 0;              // captures written in this run
  int total = 0;
  bool complete = false;         // the session holds every capture of the plan
  int64_t frames_dropped = 0;    // incomplete sets dropped and grabbed again
  int64_t missing_packets = 0, resent_packets = 0;
  std::vector<std::pair<int, Feedback>> feedback;  // per loaded capture taken in this run
  std::string stopped;           // why it stopped early (one sentence), empty when it did not
};

// Takes captures writer.next_index() .. steps.size()-1. A lost camera, an encoder source that stops, images that
// never settle or an operator who says stop end the run cleanly: every capture written stays intact, result.stopped
// says why, and resuming the session (SessionWriter::resume) continues where it stopped. Throws
// std::invalid_argument for unusable options or an environment without cameras or clock.
CaptureResult run_capture(recordings::SessionWriter& writer, const std::vector<recordings::CaptureState>& steps,
                          CaptureEnvironment& env, const CaptureOptions& options);

// "hang 700 g on the +u1 pulley" / "add 200 g ..." / "remove ..." for the step from `previous` (null: none) to `next`.
std::string load_instruction(const recordings::CaptureState* previous, const recordings::CaptureState& next, double gravity_m_per_s2);

}  // namespace stiffscope::acquisition
