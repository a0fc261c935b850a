#include "stiffscope/acquisition/capture_plan.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace stiffscope::acquisition {

analysis::Plan session_plan(const analysis::Plan& plan) {
  analysis::Plan p = plan;
  analysis::number_captures(p, analysis::ReferencePolicy::per_node_and_direction);
  return p;
}

std::vector<PlannedCapture> planned_captures(const analysis::Plan& plan) {
  std::vector<PlannedCapture> out;
  for (size_t i = 0; i < plan.items.size(); ++i) {
    const analysis::PlannedMeasurement& x = plan.items[i];
    const auto [axis, sign] = analysis::parse_direction(x.direction);
    recordings::CaptureState s;
    for (int a = 0; a < 3; ++a) s.node_mm[a] = x.node_m[a] * 1e3;
    s.load_axis = axis + 1;
    s.load_sign = sign > 0 ? 1 : -1;
    s.repetition = x.repetition;
    if (x.reference_capture == static_cast<int>(out.size())) {  // a new reference comes first
      recordings::CaptureState r = s;
      r.role = recordings::Role::reference;
      r.reference_capture = -1;
      r.load_level_n = 0;
      r.branch = "loading";
      r.plan_item = -1;
      r.time_s = std::isfinite(x.reference_time_s) ? x.reference_time_s : std::nan("");
      out.push_back({r, -1});
    }
    if (x.capture_index != static_cast<int>(out.size()) || x.reference_capture < 0 ||
        x.reference_capture >= static_cast<int>(out.size()))
      throw std::invalid_argument("plan " + plan.name + " item " + std::to_string(i) +
                                  " is not numbered in capture order (number it with session_plan first).");
    s.role = recordings::Role::loaded;
    s.reference_capture = x.reference_capture;
    s.load_level_n = x.load_level_n;
    s.branch = x.branch;
    s.plan_item = static_cast<int>(i);
    s.time_s = std::isfinite(x.time_s) ? x.time_s : std::nan("");
    out.push_back({s, static_cast<int>(i)});
  }
  return out;
}

}  // namespace stiffscope::acquisition
