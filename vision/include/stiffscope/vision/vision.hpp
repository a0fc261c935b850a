// vision: target definitions and the sub-pixel four-circle detector. Depends on none of ours.
#pragma once
#include "stiffscope/vision/blobs.hpp"
#include "stiffscope/vision/detector.hpp"
#include "stiffscope/vision/dot_refine.hpp"
#include "stiffscope/vision/image_io.hpp"
#include "stiffscope/vision/target.hpp"
