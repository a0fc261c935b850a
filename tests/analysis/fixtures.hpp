// tests/analysis/fixtures.hpp - what many analysis tests share: the shipped device file (loaded once per test
// executable), its thesis joint set, the shipped plans, a campaign simulated on the VJM twin with the thesis joints,
// and the matching diagnosis context.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"

namespace stiffscope_test {

inline const stiffscope::analysis::DeviceModel& dev() {
  static const stiffscope::analysis::DeviceModel m = stiffscope::analysis::load_device(stiffscope::analysis::default_device_path());
  return m;
}
inline const stiffscope::analysis::JointSet& thesis() { return dev().joint_set("thesis"); }
inline std::string plan_path(const std::string& name) {
  return std::string(STIFFSCOPE_SOURCE_DIR) + "/config/plans/" + name + ".yaml";
}

inline stiffscope::analysis::Plan plan(const std::string& name) { return stiffscope::analysis::load_plan(plan_path(name), dev()); }
inline stiffscope::analysis::Campaign sim(const stiffscope::analysis::Effects& e, const std::string& plan_name, std::uint64_t seed) {
  return stiffscope::analysis::simulate(stiffscope::analysis::ModelKind::Vjm, dev(), thesis(), e, plan(plan_name), seed);
}
inline stiffscope::analysis::DiagnosisContext ctx(const stiffscope::analysis::Campaign& c) {
  return {stiffscope::analysis::ModelKind::Vjm, &dev(), thesis(), &c};
}

// Noise-free displacements with the covariance of 10 um noise (the twin gives a noise-free campaign no covariance).
inline stiffscope::analysis::Campaign with_sigma_10um(stiffscope::analysis::Campaign c) {
  for (auto& x : c.measurements) x.set_translation_covariance(stiffscope::analysis::Mat3::Identity() * 1e-10);
  return c;
}
// The nominal model's campaign of a shipped plan, noise-free, with that covariance.
inline stiffscope::analysis::Campaign noise_free_campaign(const std::string& plan_name) {
  stiffscope::analysis::Effects none;
  none.noise_sigma_m = 0;
  return with_sigma_10um(sim(none, plan_name, 0));
}
// The candidate library's indices of `names` (-1 for an unknown name).
inline std::vector<int> candidate_indices(const std::vector<std::string>& names) {
  std::vector<int> s;
  for (const auto& n : names) s.push_back(stiffscope::analysis::find_candidate(n));
  return s;
}

// The loader's message for campaign text `text` named `source` ("" if it loads).
inline std::string campaign_error(const std::string& text, const std::string& source) {
  try {
    stiffscope::analysis::parse_campaign(text, source, dev());
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace stiffscope_test
