// analysis/diagnosis/identifiability.hpp - stage 3 (EFFECTS.md): the identifiability audit. The whitened sensitivity
// of every candidate at the nominal model; for each pair the cosine of the smallest principal angle between their
// sensitivity subspaces (> 0.999: not separable with this plan); candidates the plan cannot see at all; the
// condition number of the column-normalised stack.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/model.hpp"

namespace stiffscope::analysis {

inline constexpr double kNotSeparableCos = 0.999;

struct Identifiability {
  std::vector<int> candidates;     // audited (table indices)
  std::vector<std::string> names;  // their names
  double condition_number = 0;     // of the column-normalised stacked sensitivities (inf: exactly degenerate)
  std::string condition_explained; // one sentence on what the number means here
  Eigen::MatrixXd principal_cos;   // per candidate pair, in `candidates` order
  struct Pair {
    std::string a, b;
    double cos = 0;
    std::string advice;  // what measurement would separate them
  };
  std::vector<Pair> not_separable;       // cos > kNotSeparableCos
  std::vector<Pair> closest;             // the 15 most similar separable pairs, most similar first
  std::vector<std::string> insensitive;  // candidates this plan cannot see at all
  Eigen::MatrixXd jacobian;              // whitened sensitivities at the nominal model (columns stacked in order)
  std::vector<int> first_column;         // per audited candidate, its first column in `jacobian`
  int index_of(int candidate) const;     // position in `candidates`, -1 if not audited
  bool is_insensitive(const std::string& name) const;
  double cos(int candidate_a, int candidate_b) const;  // 0 if either is not audited
};
// Audits `set` (table indices; the model's applicable selection pool when empty).
Identifiability audit_identifiability(const CampaignModel& model, const std::vector<int>& set = {});
Identifiability audit_identifiability(const DiagnosisContext& ctx, const std::vector<int>& set);
// The principal cosine between two column blocks (orthonormal bases computed inside; 0 if either has no rank).
double principal_cosine(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b);

}  // namespace stiffscope::analysis
