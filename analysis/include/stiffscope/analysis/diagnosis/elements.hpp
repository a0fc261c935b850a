// analysis/diagnosis/elements.hpp - stage 7 (EFFECTS.md): element projections. The nominal residual projected on the
// sensitivity of each structural element candidate of the table (every finite joint DoF and every link's axial,
// bending (E I about each section axis) and torsion (G J) stiffness; per leg and grouped over the legs): s =
// d(whitened prediction)/dp with p the relative compliance increase (stiffness x 1/(1+p)). Unconstrained, cos2 =
// (s.r)^2 / (|s|^2 |r|^2) and p* = s.r / s.s; within the element's plausible range [lo, hi] of the candidate table the
// best p is clamp(p*, lo, hi) and the share of the residual it explains is (2 p s.r - p^2 s.s) / r.r. Elements are
// ranked by that plausible share, so an element that explains the residual with a plausible value comes first; an
// account needing a value outside the range (a negative compliance, a link 4.6 x softer) is not offered. Where the
// model is too soft, the elements whose plausible stiffening closes most of the gap are named. Elements the plan
// cannot see (below the noise over their whole plausible range) are left out of the ranking and listed as unseen.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/model.hpp"

namespace stiffscope::analysis {

struct ElementProjection {
  int candidate = -1;
  std::string name;      // "l3_GJ_all", "j1_rz_leg2"
  std::string kind;      // "joint" or "link"
  std::string element;   // "l3 GJ", "j1 rz"
  std::string location;
  int leg = -1;          // 0..2, -1 = all legs
  double cos2 = 0;       // unconstrained share of the whitened nominal residual
  double magnitude = 0;  // unconstrained least-squares p
  double sigma = 0;      // its sigma, 1 / |s|
  double plausible_lower = 0, plausible_upper = 0;  // the table's range of p
  double plausible_magnitude = 0;  // p clamped to the range
  double plausible_share = 0;      // share of r.r explained with it
  bool offered = false;            // p* lies within the plausible range (an account)
  bool physically_possible = false;  // p* > -1 (a positive compliance), whatever the range
  DeviceStatement statement;       // the element's value at p* (offered) or at its plausible limit (not offered)
  // Other element candidates this plan cannot tell from it (principal cosine of the sensitivities > 0.999), e.g. the
  // elbow's rx tilt and link 4's torsion: the data rank them equal, so the ranking lists a link before a joint.
  std::vector<std::string> equivalents;
};

struct ElementEvidence {
  std::vector<ElementProjection> ranked;  // by plausible_share, best first
  // Elements the plan cannot see: over their whole plausible range they move the whitened predictions by less than
  // one sigma in all (|s| max(|lo|, |hi|) < 1), e.g. a section property in series with a free joint. Not ranked.
  std::vector<std::string> unseen;
  bool model_too_soft = false;  // no element offers an account and the best plausible changes all stiffen
  std::vector<int> stiffen;     // (too soft) indices into ranked: the elements whose plausible stiffening helps most
  // The best offered account, grouped over the legs if one is and explains at least 90 % of the best per-leg share.
  int best_offered = -1;        // index into ranked, -1: none
};
ElementEvidence element_projections(const CampaignModel& model, const std::vector<Vec3>& residual);
// The unwhitened sensitivities behind it: per element candidate (table order), per measurement d(prediction)/dp at
// p = 0 (m); `elements` receives the candidate indices.
std::vector<std::vector<Vec3>> element_sensitivities(const CampaignModel& model, std::vector<int>* elements);

}  // namespace stiffscope::analysis
