// processing/process.hpp - a recorded session of stereo images -> the campaign the diagnosis reads:
// detect the four circles in every image, fit each capture's plate pose over both cameras
// (calibration::estimate_plate_pose), subtract the capture's reference pose (calibration::plate_displacement: the
// translation and rotation at W_r along u1 u2 u3 with their 6x6 covariance from the detector and the calibration), and
// correlate the measurements that share a reference capture (calibration::cross_covariance). Every capture gets quality
// flags; a flagged capture (or one whose reference is flagged) is reported and left out, never used.
//
// measure_capture() and measure_displacement() are the per-capture steps; the live capture driver calls them for its
// immediate feedback, process_session() runs them over a whole session in parallel. (calibration::measure_capture is
// the same first step for image files, for `track --rig`: it throws where this one flags, since a session's capture
// is reported and left out, never the end of the processing.)
//
// Reprocessing years later: the campaign's provenance records the session's and the rig's SHA-256, the algorithm's
// version (kAlgorithmVersion, raised whenever a change can move a result) and every option it ran with
// (processing_provenance()), so that two campaigns of one session can be told apart and either be reproduced.
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/calibration/plate_pose.hpp"
#include "stiffscope/recordings/session.hpp"
#include "stiffscope/vision/detector.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"

namespace stiffscope::processing {

// The processing algorithm's version, recorded in the campaign (provenance.processing.algorithm).
inline constexpr const char* kAlgorithmVersion =
    "stiffscope-process-1: vision::detect_target (dot_refine, noise-weighted), calibration::estimate_plate_pose (Ceres on "
    "the ellipse centres through BrownConrady), calibration::plate_displacement at W_r in the device axes, "
    "calibration::cross_covariance for shared references";

// The limits of the quality flags (each flag's name is its field name in the campaign's "flags" and in the report).
struct QualityOptions {
  // "blur": an edge blur above this (px, optics + pixel) in any circle = out of focus...
  double max_blur_px = 4.0;
  // ... or edges more blurred along one direction than across (sigma_max / sigma_min, mean over the circles): the
  // plate moved during the exposure (motion blur).
  double max_blur_anisotropy = 1.25;
  // "edge_not_elliptic": a circle's edge offsets from its fitted ellipse (RMS, px) above
  // max(max_edge_residual_px, edge_residual_noise_factor x what the image noise alone gives): covered, dirty, damaged.
  double max_edge_residual_px = 0.03;
  double edge_residual_noise_factor = 4;
  // "scale": the circles triangulated one by one (vision::triangulate, no knowledge of the target) must be as far
  // apart as the target says: |sum of measured distances / sum of nominal - 1| <= scale_tolerance. A rig whose
  // baseline or focal lengths are off, a wrong target file, a plate printed at another scale. Chosen: 0.2 % (the
  // triangulated spacing scatters by ~1e-4 at 550 mm; a 0.2 % rig scale error moves a 5 mm displacement by 10 um).
  double scale_tolerance = 0.002;
  // "not_settled": the cameras disagree about the plate (the pose fit's chi-square, in standard deviations of its
  // distribution by the Wilson-Hilferty transform, above this): it moved between the two exposures (a swinging weight).
  double max_pose_chi2_sigmas = 5;
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

struct ProcessOptions {
  vision::DetectorOptions detector;  // its own blur / residual limits are not used: QualityOptions flags them instead
  calibration::PlatePoseOptions pose;
  QualityOptions quality;
  int threads = 1;  // captures processed at once (>= 1); the result does not depend on it
  std::function<void(size_t done, size_t total)> progress;  // after each capture (called from one thread at a time)
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

// One quality flag of a capture: its name (see QualityOptions) and one sentence naming the capture, the camera and the
// measured value against its limit.
struct QualityFlag {
  std::string name;     // "target_not_found", "blur", "edge_not_elliptic", "scale", "not_settled", "reference_flagged"
  std::string message;
};

// One capture, measured: the detections (one per rig camera), the plate's pose, and its flags.
struct CaptureResult {
  int capture = -1;
  std::vector<vision::Detection> detections;
  std::optional<calibration::PlatePose> pose;  // absent when the target was not found in enough cameras
  double scale_ratio = 0;                      // triangulated spacing / nominal (0: not measured)
  std::vector<QualityFlag> flags;
  bool usable() const { return pose.has_value() && flags.empty(); }
  bool has_flag(const std::string& name) const;
};

// Measures one capture from its images (one per camera of `rig`, in the rig's order; 8- or 16-bit grey, the full
// scale from the pixel format: vision::full_scale_of). Never throws for bad images: a camera whose target is not found gets "target_not_found".
// Throws std::invalid_argument when the number of images does not match the rig.
CaptureResult measure_capture(const vision::StereoRig& rig, const vision::Target& target, const std::vector<cv::Mat>& images,
                              int capture, const ProcessOptions& options = {});

// A loaded capture measured against its reference: the displacement at W_r (device axes) with its covariance, or the
// reason it is left out (a flag of either capture; "reference_flagged" names the reference's).
struct MeasuredDisplacement {
  int capture = -1, reference_capture = -1;
  std::optional<calibration::PlateDisplacement> displacement;  // with .wrist when the rig knows the device and plate
  std::vector<QualityFlag> flags;                              // empty when the displacement is used
  bool usable() const { return displacement.has_value() && displacement->wrist.has_value() && flags.empty(); }
};
// Throws std::invalid_argument (one sentence) when the rig does not give the device axes and the plate mount.
MeasuredDisplacement measure_displacement(const vision::StereoRig& rig, const CaptureResult& reference,
                                          const CaptureResult& loaded);

// Which of the session's cameras is which camera of the rig (by name), after checking that the rig can process the
// session: every session camera is in the rig, and every capture's image size is the rig camera's. Throws
// std::runtime_error naming the capture and field (e.g. "S/captures/00003/capture.json: capture 3 field 'cameras[1]' is
// 1600 x 1200 px, but camera 'right' of the rig rig.yaml is 1280 x 1024 px.").
std::vector<int> rig_cameras_of_session(const recordings::SessionReader& session, const vision::StereoRig& rig);

struct ProcessResult {
  analysis::Campaign campaign;                  // the usable measurements (validated)
  std::vector<CaptureResult> captures;          // every capture of the session, by index
  std::vector<MeasuredDisplacement> measured;   // every loaded capture, in capture order (used or left out)
  std::vector<int> left_out;                    // loaded captures left out (indices into the session's captures)
  bool rig_as_recorded = true;                  // the rig given is byte for byte the one the session recorded
  std::vector<std::string> notes;               // sentences for the user (rig differs, directions without data, ...)
};

// What the campaign records of how it was made: "algorithm" (kAlgorithmVersion), "target" (name and SHA-256 of its
// circles), and every option of `options` but the threads and the progress callback (names as in the structs:
// "detector.refine.band_sigmas", "pose.rim_points", "quality.scale_tolerance", ...; numbers with 17 digits).
std::map<std::string, std::string> processing_provenance(const ProcessOptions& options, const vision::Target& target);

// Processes a whole session; the session is only read. `rig_file` is the rig to measure with (recorded in the
// provenance; may differ from the session's copy: reprocessing with a better calibration), `device` validates the
// campaign (the session's device copy when empty). Throws recordings::SessionError for a session that does not
// validate (including an image whose checksum or decoding fails when it is read) and std::runtime_error (one
// sentence) for a rig that does not fit the session.
ProcessResult process_session(const std::filesystem::path& session_dir, const std::filesystem::path& rig_file,
                              const vision::Target& target, const ProcessOptions& options = {},
                              const std::filesystem::path& device_file = {});

}  // namespace stiffscope::processing
