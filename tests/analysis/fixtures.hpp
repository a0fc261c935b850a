// tests/analysis/fixtures.hpp - what many analysis tests share: the shipped device file (loaded once per test
// executable), its thesis joint set, the shipped plans, a campaign simulated on the VJM twin with the thesis joints,
// and the matching diagnosis context.
#pragma once
#include <cstdint>
#include <string>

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
