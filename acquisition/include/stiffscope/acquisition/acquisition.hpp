// acquisition: what a lab runs to capture a session: cameras (the frame-source interface, GigE via Aravis), encoders,
// the capture driver and session, settle detection and the live view. The twin's simulated bench is in twin/.
#pragma once
#include "stiffscope/acquisition/aravis_source.hpp"
#include "stiffscope/acquisition/capture_session.hpp"
#include "stiffscope/acquisition/frame_source.hpp"
