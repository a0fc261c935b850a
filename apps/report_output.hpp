// apps/report_output.hpp - the commands write a report's files with report::write_report (report/html.hpp).
#pragma once
#include "stiffscope/report/html.hpp"

namespace stiffscope::app {

using report::write_report;

}  // namespace stiffscope::app
