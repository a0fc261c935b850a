// report/compensation_section.hpp - the report's section "Compensation": the tracking error of W_r on the
// twin's haptic-contact scenario (held-out poses and forces, compensation/contact_scenario.hpp), without compensation
// and with each device file, per axis, and the error along one path before and after. Plain data in (the caller fills
// it from compensation::ContactResult), a ReportSection out.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "stiffscope/report/html.hpp"

namespace stiffscope::report {

struct CompensationLine {
  std::string name;                  // "none", "thesis device file", ...
  std::array<double, 3> rms_um{}, max_um{};  // per base axis u1 u2 u3
};

struct CompensationSummary {
  std::size_t samples = 0;
  int paths = 0;
  double max_force_n = 0, thesis_load_n = 0;
  std::vector<CompensationLine> lines;  // the first is the uncompensated error
  // The error's magnitude along one path (1 ms apart), before and after the best compensation, um; empty: no plot.
  std::vector<double> path_before_um, path_after_um;
  std::string after_name;  // which compensation path_after_um is
  std::string note;        // what the numbers rest on (device files, dead band), one or two sentences
};

// The section (id "compensation"): a paragraph of the scenario, the table of RMS and max per axis, the plot.
ReportSection compensation_section(const CompensationSummary& s);

}  // namespace stiffscope::report
