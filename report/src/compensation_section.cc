// report/compensation_section.cc - see compensation_section.hpp.
#include "stiffscope/report/compensation_section.hpp"

#include <algorithm>

namespace stiffscope::report {

ReportSection compensation_section(const CompensationSummary& s) {
  ReportSection sec{"Compensation", {}, "compensation"};
  sec.items.push_back(Paragraph{
      "In a haptic device the position sensors sit in the joints, so under a displayed force the handle is not where direct "
      "kinematics says (thesis §1, objective 3). On the twin's haptic-contact scenario, " + std::to_string(s.paths) +
          " random paths at 1 kHz against a stiff virtual wall, " + std::to_string(s.samples) +
          " samples in contact with forces up to " + shown_number(s.max_force_n) + " N (thesis load " +
          shown_number(s.thesis_load_n) + " N), on poses and forces no identification saw, the controller's estimate of W_r "
          "is compared with the twin's true position.",
      ""});
  Table t{"Tracking error of W_r on the held-out contact scenario (um)",
          {"compensation", "RMS u1", "RMS u2", "RMS u3", "max u1", "max u2", "max u3"}, {}};
  for (const CompensationLine& l : s.lines) {
    std::vector<std::string> row{l.name};
    for (double v : l.rms_um) row.push_back(shown_number(v));
    for (double v : l.max_um) row.push_back(shown_number(v));
    t.rows.push_back(row);
  }
  sec.items.push_back(t);
  if (!s.path_before_um.empty() && s.path_before_um.size() == s.path_after_um.size()) {
    LinePlot p{"Error of W_r along one path in contact", "time in contact (ms)", "|error| (um)", {}};
    LinePlot::Series before{s.lines.empty() ? "none" : s.lines.front().name, {}, {}, {}, false};
    LinePlot::Series after{s.after_name, {}, {}, {}, false};
    // At most about 60 points per line (every point is drawn), 1 ms apart before thinning.
    const std::size_t step = std::max<std::size_t>(1, s.path_before_um.size() / 60);
    for (std::size_t i = 0; i < s.path_before_um.size(); i += step) {
      before.x.push_back(static_cast<double>(i));
      before.y.push_back(s.path_before_um[i]);
      after.y.push_back(s.path_after_um[i]);
    }
    after.x = before.x;
    p.series = {before, after};
    sec.items.push_back(p);
  }
  if (!s.note.empty()) sec.items.push_back(Paragraph{s.note, "note"});
  return sec;
}

}  // namespace stiffscope::report
