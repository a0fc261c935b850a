// analysis: HIPHAD kinematics and stiffness models (VJM, SMA, the thesis's reduced VJM). Needs none of ours.
#pragma once
#include "stiffscope/analysis/beam.hpp"
#include "stiffscope/analysis/device.hpp"
#include "stiffscope/analysis/kinematics.hpp"
#include "stiffscope/analysis/lie.hpp"
#include "stiffscope/analysis/stiffness.hpp"
#include "stiffscope/analysis/structure.hpp"
