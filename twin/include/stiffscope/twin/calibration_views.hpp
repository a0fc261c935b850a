// twin/calibration_views.hpp - rendered calibration views of a simulated rig: a dot target (a donut-marked dot
// grid with its markers' layout) placed where every camera of the rig sees it, tilted and turned at random, and
// rendered by each camera through the rig's true model (render_calibration_target). What the demo calibrates the
// simulated rig from (calibration::calibrate_image_set), with the true target poses to compare against.
#pragma once
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/twin/sim_camera.hpp"
#include "stiffscope/vision/rig.hpp"

namespace stiffscope::twin {

struct CalibrationViewOptions {
  // The renderer's defaults with 4 x 4 sub-samples per edge pixel (half the time of its 8 x 8).
  static RenderOptions default_optics() {
    RenderOptions o;
    o.supersampling = 4;
    return o;
  }
  int views = 12;
  uint64_t seed = 1;
  double max_tilt_rad = 0.70;            // largest tilt of the target from facing the rig (about 40 deg)
  double distance_spread = 0.12;         // the target's distance varies by this fraction about the rig's focus
  double min_visible_fraction = 0.6;     // of the grid's dots, inside every camera's image (else the pose is redrawn)
  RenderOptions optics = default_optics();  // noise, blur, bits (seeded per image from `seed`)
  std::string Check() const;             // empty when usable, else one phrase naming the field
};

struct CalibrationViews {
  std::vector<vision::Rigid3> rig_from_target;  // per view: the target's true pose in the rig frame (camera 0)
  std::vector<std::vector<cv::Mat>> images;     // [view][camera]
  std::vector<std::string> names;               // per view: "view 01" ...
  Eigen::Vector3d focus_m{0, 0, 0};              // where the poses are centred (the cameras' axes' nearest point)
};

// Renders `options.views` views of `target` (a dot grid; donut targets need their markers' layout) seen by every
// camera of `rig`. Reproducible from options.seed. Throws std::invalid_argument naming the field at fault (a
// chessboard, a rig whose cameras see no common point, a target no pose keeps in view of every camera).
CalibrationViews simulate_calibration_views(const vision::StereoRig& rig, const calibration::TargetSpec& target,
                                            const CalibrationViewOptions& options);

}  // namespace stiffscope::twin
