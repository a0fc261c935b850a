// analysis/thesis_extremes.hpp - the thesis's measured extremes (../shared/data/thesis/measured_extremes.csv, thesis
// section 5.1) as a campaign: only the rows at measured nodes (on_grid = yes) and only the component along the load,
// which is signed as printed; the two other components are flagged unmeasured (Measurement::unknown_axis). The rows
// carry no time stamps, so the campaign has no time order; their capture index is the row order.
#pragma once
#include <string>

#include "stiffscope/analysis/campaign.hpp"

namespace stiffscope::analysis {

// `sigma_m` is the assumed sigma of the along-load values (the thesis gives none). Throws std::runtime_error naming the
// file and the row or column at fault.
Campaign load_thesis_extremes(const std::string& path, double sigma_m, const DeviceModel& m);

}  // namespace stiffscope::analysis
