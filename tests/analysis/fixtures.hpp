// tests/analysis/fixtures.hpp - what many analysis tests share: the shipped device file (loaded once per test
// executable), its thesis joint set, and the path of a shipped plan.
#pragma once
#include <string>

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

}  // namespace stiffscope_test
