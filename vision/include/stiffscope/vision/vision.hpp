// vision: targets, the sub-pixel dot detector, and the camera geometry (lens model, stereo rig, triangulation).
// Depends on none of ours.
#pragma once
#include "stiffscope/vision/blobs.hpp"
#include "stiffscope/vision/camera.hpp"
#include "stiffscope/vision/detector.hpp"
#include "stiffscope/vision/dot_refine.hpp"
#include "stiffscope/vision/image_io.hpp"
#include "stiffscope/vision/rig.hpp"
#include "stiffscope/vision/target.hpp"
