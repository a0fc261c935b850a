// analysis/diagnosis/verdict.hpp - stage 9 (EFFECTS.md): the verdict, in the device's terms. Each named effect with
// its value, sigma and ratio to the nominal; the held-out RMSE before and after and the share of the gap closed per
// axis; every confounded pair that involves a named effect (whatever its BIC difference) with the cheapest
// measurement that separates it; parameters at a fit bound; the whiteness state; the element account (or, where the
// nominal model is too soft, where stiffening would close the gap); what to measure next where the data cannot decide.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/design.hpp"
#include "stiffscope/analysis/diagnosis/elements.hpp"
#include "stiffscope/analysis/diagnosis/uncertainty.hpp"
#include "stiffscope/analysis/diagnosis/whiteness.hpp"

namespace stiffscope::analysis {

enum class VerdictState { NoEffect, Explained, NotExplained };
const char* verdict_state_name(VerdictState s);  // "no effect", "explained", "not explained"

struct ConfoundedNote {
  std::string a, b;        // candidate names (a: a named effect, or any pair when nothing is named)
  double cos = 1;
  std::string what_separates;  // the cheapest addition of the design help, else the audit's advice
};

struct Verdict {
  VerdictState state = VerdictState::NotExplained;
  std::vector<NamedEffect> effects;
  std::vector<ConfoundedNote> confounded;
  // The accounts the data allow (stage 4b), most probable first, one line each: effects, probability, fit, held out.
  std::vector<std::string> accounts;
  // Every reported account but the most probable: (its effects, "a + b"; how much less its ln evidence is than the
  // most probable account's, >= 0). Each account once.
  std::vector<std::pair<std::string, double>> equally_good;
  std::vector<std::string> warnings;           // one explained sentence each
  std::string element_account;                 // one sentence ("" when there are no element candidates)
  std::vector<std::string> next_measurements;  // what to measure next (design help), most useful first
  std::string text;                            // the paragraph
};

struct DiagnosisStages;  // diagnosis.hpp
Verdict make_verdict(const CampaignModel& model, const DiagnosisStages& d);

}  // namespace stiffscope::analysis
