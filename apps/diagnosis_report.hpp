// apps/diagnosis_report.hpp - turns a campaign and its diagnosis into the HTML report's figures and tables
// (thesis layout: compliance maps per plane and load direction, model against measurement, error surfaces).
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/recordings/report.hpp"

namespace stiffscope::app {

recordings::Report diagnosis_report(const analysis::DiagnosisContext& ctx, const analysis::Diagnosis& d,
                                    const std::string& title);

// The short text summary (noise floor, RMSE before/after per axis, verdict) printed by diagnose and demo.
std::vector<std::string> diagnosis_summary(const analysis::DiagnosisContext& ctx, const analysis::Diagnosis& d);

}  // namespace stiffscope::app
