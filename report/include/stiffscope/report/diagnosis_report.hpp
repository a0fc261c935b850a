// report/diagnosis_report.hpp - a campaign's diagnosis as the report a lab engineer reads top down: the verdict and
// its numbers in the device's terms first, then one figure of where the gap lies, then the evidence (compliance maps
// on shared colour scales, the load dimension, identifiability as a ranked list, selection, whiteness, element
// projections, design help), and, for a simulated campaign whose truth was kept apart, that truth beside what was
// found. Also the short summary the commands print.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/report/html.hpp"

namespace stiffscope::report {

// What a demo kept apart from the diagnosis: the effects file it simulated with, and the noise-free displacements
// of every measurement (to restate the truth in the found candidates' terms).
struct KeptTruth {
  std::string source;  // the effects file's name
  std::string text;    // its content
  std::vector<analysis::Vec3> clean;
};

Report diagnosis_report(const analysis::CampaignModel& model, const analysis::Diagnosis& d, const std::string& title,
                        const KeptTruth* truth = nullptr);

// The verdict in a few lines (state and named effects, one line each in the device's terms; the held-out RMSE per
// axis; the accounts the data allow when there are several; what cannot be told apart; the first thing to measure
// next). At most 4 + number of effects + 1 lines.
std::vector<std::string> diagnosis_summary(const analysis::CampaignModel& model, const analysis::Diagnosis& d);

}  // namespace stiffscope::report
