// report/verify_report.hpp - the acceptance test's page (`stiffscope verify --report`): the verdict and its causes
// first, then every figure with its stated uncertainty and limit, then the length measurement error of each move and
// each circle distance against its length, with error bars (inline SVG) and the limit. Plain data in (the command
// fills it from calibration::VerifyResult), so report/ stays independent of calibration/.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/report/html.hpp"

namespace stiffscope::report {

struct VerifyFigureRow {
  std::string name, unit;
  double value = 0, sigma = 0, limit = 0;
  bool exceeded = false;
};

struct VerifyPoint {
  double length_mm = 0, error_um = 0, sigma_um = 0;
};

struct VerifyReportData {
  std::string rig, target;
  bool pass = false;
  std::vector<std::string> causes;
  std::vector<VerifyFigureRow> figures;
  std::vector<VerifyPoint> moves;    // against the encoders
  std::vector<VerifyPoint> circles;  // circle distances against the target file
  double length_limit_um = 0;        // the moves' length error limit
  double circle_limit_um = 0;        // the circle distances' error limit
};

Report verify_report(const VerifyReportData& d);

}  // namespace stiffscope::report
