// analysis/diagnosis/uncertainty.hpp - stage 5 (EFFECTS.md): the chosen effects with their uncertainty, stated in the
// device's own terms (parameters at a fit bound flagged, without an interior sigma), and how far the gap shrinks:
// the nominal model's RMSE (it fits nothing, so in-sample and held out are the same) against the corrected model's
// held-out RMSE (leave one node out; leave one u2 plane out beside it), per axis, with the share of the gap closed.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/noise_floor.hpp"
#include "stiffscope/analysis/diagnosis/selection.hpp"
#include "stiffscope/analysis/diagnosis/where.hpp"

namespace stiffscope::analysis {

struct NamedEffect {
  int candidate = -1;
  std::string name, meaning, location;
  std::vector<double> params, sigma;  // fitted units (sigma NaN at a bound)
  std::vector<bool> at_bound;
  std::vector<DeviceStatement> statements;  // in the device's terms
};

struct Uncertainty {
  FitResult fit;                      // the final fit with sigmas
  std::vector<NamedEffect> effects;   // in selection order
  bool any_at_bound = false;
  double reduced_chi2 = 0;
  bool chi2_consistent = false;       // reduced chi2 < 1 + 4 sqrt(2 / dof); "explained" also needs stage 6b (DiagnosisStages)
  double nominal_rmse_m = 0;          // the nominal model (fits nothing)
  Vec3 nominal_rmse_axis_m = Vec3::Zero();
  double insample_rmse_after_m = 0;   // the corrected model on the data it was fitted to
  double heldout_rmse_after_m = 0;    // leave-one-node-out
  Vec3 heldout_rmse_axis_after_m = Vec3::Zero();
  double heldout_plane_rmse_after_m = 0;  // leave-one-plane-out (u2 planes)
  double gap_closed = 0;              // (nominal - held out) / (nominal - sigma), over every known component
  Vec3 gap_closed_axis = Vec3::Zero();
  std::vector<PlaneAxisRmse> rmse_heldout_after;  // per plane and direction
  std::vector<Vec3> heldout_prediction;           // leave-one-node-out, per measurement
};
Uncertainty quantify(const CampaignModel& model, const Selection& selection, const NoiseFloor& noise, const Where& where,
                     bool cross_validate, bool exact_held_out = false);

// The effects of a fit in the device's terms (shared with identify).
std::vector<NamedEffect> named_effects(const CampaignModel& model, const FitResult& fit);
// A known truth in the terms of the candidates that were found: those candidates fitted to the truth's noise-free
// displacements `clean` (one per measurement). For the same candidates it returns the truth's own values; for an exact
// equivalent, the values that reproduce the truth. No sigmas.
std::vector<NamedEffect> restate_truth(const CampaignModel& model, const FitResult& found, const std::vector<Vec3>& clean);

}  // namespace stiffscope::analysis
