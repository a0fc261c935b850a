// acquisition/capture_plan.hpp - the captures a measurement plan asks for, in the order a session records them: before
// each run of consecutive measurements at one node and load direction an unloaded reference capture, then the loaded
// captures, each naming its reference (the thesis's before/after per measurement). The twin's simulated session and the
// lab's capture driver both walk this list.
#pragma once
#include <vector>

#include "stiffscope/analysis/campaign.hpp"
#include "stiffscope/recordings/session.hpp"

namespace stiffscope::acquisition {

struct PlannedCapture {
  recordings::CaptureState state;  // what the session records (time_s: the plan's time stamp)
  int plan_item = -1;              // index into the numbered plan's items (loaded captures), -1 for a reference
};

// `plan` renumbered with a reference before every run at one node and direction
// (analysis::ReferencePolicy::per_node_and_direction): its items' capture_index, reference_capture and time stamps are
// those of the session's captures.
analysis::Plan session_plan(const analysis::Plan& plan);

// The session's captures of a plan numbered by session_plan(), in capture order (capture k = list index k). A reference
// names the axis and sign it is the reference for and has level 0; time_s = the plan's time stamp (NaN when the plan
// has none: the writer then stamps the time of the capture).
std::vector<PlannedCapture> planned_captures(const analysis::Plan& numbered_plan);

}  // namespace stiffscope::acquisition
