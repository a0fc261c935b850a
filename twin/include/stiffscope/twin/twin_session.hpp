// twin/twin_session.hpp - sessions of images from the twin: for each capture of a plan the
// plate's 6-DoF pose follows from the node, the twin's compliance under the load (analysis::twin_plan_motions: the
// translation and rotation at W_r with every effect of the effects file) and the rig's truth, placed by the twin's one
// plate placement (twin_states, twin_bench.hpp); the simulated cameras (SimStereoSource, behind the frame-source
// interface) render it through the rig's camera models, with distortion and noise; the images go to a session folder
// through the one session writer (recordings::SessionWriter), the truth to a separate folder.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "stiffscope/acquisition/capture_plan.hpp"
#include "stiffscope/analysis/twin.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope::twin {

using acquisition::PlannedCapture;

// Where the plate really is at one capture (the twin's truth).
struct CaptureTruth {
  int index = 0;
  Eigen::Vector3d wrist_m = Eigen::Vector3d::Zero();         // W_r, device frame
  Eigen::Vector3d rotation_rad = Eigen::Vector3d::Zero();    // the platform's rotation about W_r (from unloaded)
  vision::Rigid3 device_from_plate;                          // the plate's pose the cameras image
  analysis::WristMotion motion;                              // loaded: the twin's motion from its reference; 0 else
  std::vector<int64_t> encoder_counts;                       // what the joint encoders read
};

// The twin as the cameras see it, capture by capture.
//   reference capture at time t:  W = true node + drift t, no rotation;
//   loaded capture:                W = W(reference) + measured translation, rotation = measured rotation,
// where "measured" is twin_wrist_motion's (the physical motion as the cameras report it: camera scale and rotation,
// drift between the two captures). The camera effects are thereby rendered as the rig recorded in the session sees them
// (an ideal measurement with that rig reports `measured`); the image noise replaces the effects' noise_sigma.
// The encoders read the commanded (believed) node: counts = round(theta1 / 2 pi x kEncoderCountsPerTurn), per leg.
class TwinScene {
 public:
  static constexpr double kEncoderCountsPerTurn = 4096;  // thesis 3.1.1: Quanser Q8, 4096 counts per turn

  // `plan` as loaded; it is renumbered with session_plan(). The rig must know its device axes and the plate's mount
  // with the plate's axes (the twin's truth). Throws std::invalid_argument (one sentence) otherwise, or for a node the
  // device cannot reach.
  TwinScene(analysis::ModelKind kind, const analysis::DeviceModel& device, const analysis::JointSet& joints,
            const analysis::Effects& effects, const analysis::Plan& plan, const vision::StereoRig& rig);

  const analysis::Plan& plan() const { return plan_; }  // numbered as the session is
  const std::vector<PlannedCapture>& captures() const { return captures_; }
  const std::vector<CaptureTruth>& truth() const { return truth_; }
  const vision::StereoRig& rig() const { return rig_; }
  // The twin's true displacement-level campaign (version 2) of the session's captures: displacement_mm and
  // rotation_mrad are the noise-free measured motions; the covariances state the effects' noise (as simulate does).
  analysis::Campaign true_campaign() const;

 private:
  analysis::Plan plan_;
  analysis::Effects effects_;
  vision::StereoRig rig_;
  std::vector<PlannedCapture> captures_;
  std::vector<CaptureTruth> truth_;
  std::vector<analysis::WristMotion> motions_;  // per plan item
  std::string device_source_;
};

// How the simulated cameras take their images (recorded with each image).
struct SimCameraSettings {
  double exposure_s = 0.010;  // chosen: 10 ms, the exposure at which the imaging's white and contrast levels hold
  double gain_db = 0;
  // Frames averaged into each image (the lab's practice to cut the noise; recorded as averaged_frames). Chosen: 4,
  // which halves the noise: one frame at the rig's 473-627 mm leaves the plate's tilts at a floor of ~100 urad, i.e.
  // ~3 um at W_r, 30 mm behind the plate. The simulation renders the mean of N frames in one image, with the read noise
  // / sqrt(N) and the shot noise of N x the full well (the mean's distribution for independent frames; rounded once).
  int averaged_frames = 4;
};

// The noise seed of capture `capture`'s images in a session simulated with `seed` (the simulated source mixes in the
// camera), independent of the order captures are taken in, so any number of threads gives the same images.
std::uint64_t image_seed(std::uint64_t seed, int capture);

// Capture k of the scene taken by the simulated cameras behind the frame-source interface (SimStereoSource on the
// scene's rig, the plate at the capture's device_from_plate, one synchronised set through grab_set), as the session
// writer records the images: Mono8 (imaging.bits 8) or Mono16, the exposure and gain of `camera`.
std::vector<recordings::CameraShot> twin_shots(const TwinScene& scene, const vision::Target& target, int k,
                                               const RenderOptions& imaging, const SimCameraSettings& camera,
                                               std::uint64_t seed);

// Capture k of the scene as SessionWriter::append takes it: the planned state, the encoder counts and the images. The
// simulated camera's clock is the session's: frame_id = k (one frame per capture), timestamp_ns = the capture's time.
recordings::Capture twin_capture(const TwinScene& scene, int k, std::vector<recordings::CameraShot> shots);

struct TwinSessionOptions {
  std::filesystem::path device_file;   // the device the twin is built on (copied into the session)
  std::filesystem::path rig_file;      // the rig's truth: rendered with, and recorded in the session
  std::filesystem::path plan_file;
  std::filesystem::path effects_file;  // empty: the nominal model (copied into the truth folder, never the session)
  analysis::ModelKind model = analysis::ModelKind::Vjm;
  std::string joints = "thesis";
  std::uint64_t seed = 1;
  int threads = 1;                     // rendering threads (>= 1); the images do not depend on it
  vision::Target target = vision::hiphad_four_circle_target();
  RenderOptions imaging;               // at camera.exposure_s; seed ignored (image_seed); bits 8 (Mono8) or 16 (Mono16)
  SimCameraSettings camera;
  std::filesystem::path session_dir;   // must not exist (its parent must) or be empty
  std::filesystem::path truth_dir;     // empty: no truth written; else created if missing; never inside the session
  std::string operator_name = "stiffscope simulate (the twin)";
  std::function<void(size_t done, size_t total)> progress;
  // Empty when usable, else one sentence naming the option at fault.
  std::string check() const;
};

struct TwinSessionResult {
  int captures = 0;
  int loaded = 0;
  std::vector<CaptureTruth> truth;
  analysis::Campaign true_campaign;
};

// Writes the session (recordings::SessionWriter) and, with truth_dir, the truth: truth.json (format
// stiffscope-twin-truth-1: per capture where W_r and the plate were, the twin's physical and measured motions, the
// encoder counts, the imaging, the seed), campaign.json (true_campaign) and effects.yaml (a copy of the effects file).
// Throws std::runtime_error (one sentence) for bad inputs, recordings::SessionError for the session folder.
TwinSessionResult simulate_session(const TwinSessionOptions& o);

}  // namespace stiffscope::twin
