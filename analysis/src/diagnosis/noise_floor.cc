// analysis/diagnosis/noise_floor.cc - stage 1: the noise floor (diagnosis/noise_floor.hpp).
#include "stiffscope/analysis/diagnosis/noise_floor.hpp"

#include <cmath>
#include <map>
#include <tuple>

namespace stiffscope::analysis {

NoiseFloor noise_floor(const CampaignModel& model) {
  const auto& ms = model.measurements();
  NoiseFloor n;
  // rms of each measurement's best-measured axis (= sigma for isotropic noise; ignores axes entered as unknown)
  double tr = 0;
  for (const auto& x : ms) tr += x.translation_covariance().diagonal().minCoeff();
  n.sigma_m = std::sqrt(tr / static_cast<double>(ms.size()));
  std::map<std::tuple<long, long, long, std::string, long, std::string>, std::vector<Vec3>> groups;
  for (const auto& x : ms)
    groups[{std::lround(x.node_m.x() * 1e6), std::lround(x.node_m.y() * 1e6), std::lround(x.node_m.z() * 1e6), x.direction,
            std::lround(x.load_level_n * 1e4), x.branch}]
        .push_back(x.displacement_m);
  double ss = 0;
  int dof = 0;
  for (const auto& [k, v] : groups) {
    if (v.size() < 2) continue;
    Vec3 mean = Vec3::Zero();
    for (const Vec3& x : v) mean += x;
    mean /= static_cast<double>(v.size());
    for (const Vec3& x : v) ss += (x - mean).squaredNorm();
    dof += 3 * static_cast<int>(v.size() - 1);
  }
  if (dof > 0) n.sigma_repeat_m = std::sqrt(ss / dof);
  n.repeat_dof = dof;
  return n;
}

}  // namespace stiffscope::analysis
