// twin/verify_twin.hpp - the twin's side of `stiffscope verify` (calibration/verify.hpp): the unloaded plate
// moved by the device to positions spread over the measuring volume (the centre node and the cube around it: its six
// face centres and eight corners, in opposite pairs, so the moves have several lengths and directions), each position
// read by the twin's encoders (whole counts, SimulatedEncoderSource) and seen by the twin's cameras (rendered through
// the truth rig, detected). What the lab's files say (its rig file, its target file) is judged afterwards against
// these captures by calibration::verify_captures; the twin's truth (its rig, its plate) renders them.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "stiffscope/analysis/device.hpp"
#include "stiffscope/calibration/verify.hpp"
#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::twin {

struct TwinVerifyOptions {
  Eigen::Vector3d centre_m{0.22, 0.22, 0.22};  // W_r at the centre node (the thesis's 27 nodes span 160-280 mm)
  double half_span_m = 0.05;                    // the cube's half side: moves of 50-173 mm
  RenderOptions render;                         // seed ignored (each capture and camera has its own)
  std::uint64_t seed = 1;
  // The encoders' resolution (counts): the quantisation a reading carries, sd = step / sqrt(12) per axis.
  double count_step = 1;
  Eigen::Vector3d encoder_zero_counts{795, 768, 798};  // as TwinBenchOptions (the nominal calibration's zeros)
  int threads = 1;                                      // rendering threads; the captures do not depend on it
  std::string check() const;                            // empty when usable, else one sentence naming the field
};

// W_r at each position (device frame): the centre, then seven positions (three face centres, four corners), then their
// opposites through the centre, each moved off the cube's grid by up to 8 % of the half side (a fixed pattern).
std::vector<Eigen::Vector3d> verify_wrist_positions(const TwinVerifyOptions& o);

struct TwinVerifyCaptures {
  std::vector<calibration::VerifyCapture> captures;
  std::vector<Eigen::Vector3d> true_wrist_m;  // the twin's truth of W_r at each position
};

// Moves the twin's wrist to each position, reads its encoders through the nominal calibration (the encoder
// covariance from the counts' resolution through eq 3.1's Jacobian) and renders and detects the plate in every
// camera of `truth_rig` (the twin's cameras as they really stand) with `truth_target` (the plate as it really is).
// Throws std::invalid_argument (one sentence) for bad options, a rig without device axes and plate mount, a position
// out of reach or a plate not found in a camera.
TwinVerifyCaptures twin_verify_captures(const analysis::DeviceModel& device, const vision::StereoRig& truth_rig,
                                        const vision::Target& truth_target, const TwinVerifyOptions& o);

}  // namespace stiffscope::twin
