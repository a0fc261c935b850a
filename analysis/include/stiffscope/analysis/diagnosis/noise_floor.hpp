// analysis/diagnosis/noise_floor.hpp - stage 1 of the diagnosis (EFFECTS.md): the noise floor the gap is measured
// against, from the campaign's covariances and, where a measurement was repeated, from the scatter of the repeats.
#pragma once
#include "stiffscope/analysis/diagnosis/model.hpp"

namespace stiffscope::analysis {

struct NoiseFloor {
  double sigma_m = 0;          // rms over the measurements of each one's smallest translation variance (its best axis)
  double sigma_repeat_m = -1;  // pooled sd of repetitions (same node, direction, level, branch); -1: none
  int repeat_dof = 0;
};
NoiseFloor noise_floor(const CampaignModel& model);

}  // namespace stiffscope::analysis
