// acquisition: cameras (GigE via Aravis, simulated camera rendering the twin) and capture sessions.
#pragma once
#include "stiffscope/acquisition/frame_source.hpp"
#include "stiffscope/acquisition/sim_camera.hpp"
#include "stiffscope/acquisition/sim_stereo.hpp"
