// analysis/diagnosis/where.hpp - stage 2 (EFFECTS.md): where the gap is - the nominal residual per u2 plane and load
// direction (the maps), per axis, against the load (the load dimension) and its correlation with position, time and
// crank angles.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis/model.hpp"

namespace stiffscope::analysis {

struct PlaneAxisRmse {
  std::string direction;  // load direction label
  int plane = 0;          // 1, 2, 3 = u2 160 / 220 / 280 mm (0: another u2)
  double rmse_m = 0;      // of the displacement component along the load axis
  int n = 0;
};

// The load dimension at one node and axis: the nominal residual along the axis against the signed force F, fitted
// as r = intercept + slope F + step sign(F) + curvature F^2 with whichever terms the levels there can support
// (step needs both signs, curvature three distinct |F| on one side or four in all). A clearance shows as a step, a
// compliance error as a slope, a drift or zero shift as an intercept. Where both branches hold a common level, a term
// "hysteresis_m" (the unloading branch minus the loading branch along the load, i.e. times sign(F)) is fitted with
// them; joint friction shows as a positive hysteresis.
struct LoadSeries {
  Vec3 node_m;
  int axis = 0;
  int n = 0;
  std::vector<std::string> terms;  // "intercept_m", "slope_m_per_n", "step_m", "curvature_m_per_n2", "hysteresis_m"
  std::vector<double> value, sigma;
};

struct Where {
  std::vector<Vec3> residual_nominal;        // measured - nominal model, per measurement
  std::vector<PlaneAxisRmse> rmse_nominal;   // along the load, per plane and direction
  Vec3 rmse_axis_nominal = Vec3::Zero();     // per displacement axis (known components; NaN where none)
  double rmse_nominal_m = 0;                 // over every known component
  std::vector<LoadSeries> load_series;       // every node/axis with at least two load levels
  // Pearson correlation of the nominal residual (rows: displacement axes x, y, z) with, in columns, the node
  // coordinates u1, u2, u3, the time since the reference capture (0 without time stamps) and the crank angles theta1
  // of legs 1-3.
  Eigen::Matrix<double, 3, 7> residual_correlation = Eigen::Matrix<double, 3, 7>::Zero();
};
Where where_is_the_gap(const CampaignModel& model);

// Tables of any residual (measured - predicted): per plane and direction along the load; per axis; overall.
std::vector<PlaneAxisRmse> rmse_table(const Campaign& c, const std::vector<Vec3>& residual);
Vec3 rmse_per_axis(const Campaign& c, const std::vector<Vec3>& residual);
double rmse_known(const Campaign& c, const std::vector<Vec3>& residual);
std::vector<LoadSeries> load_dimension(const CampaignModel& model, const std::vector<Vec3>& residual);

}  // namespace stiffscope::analysis
