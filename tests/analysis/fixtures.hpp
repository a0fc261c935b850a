// tests/analysis/fixtures.hpp - what many analysis tests share: the shipped device file (loaded once per test
// executable), its thesis joint set, the shipped plans, a campaign simulated on the VJM twin with the thesis joints,
// and the matching diagnosis context.
#pragma once
#include <algorithm>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "stiffscope/analysis/blindtest.hpp"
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
// The blind test's cubic-load response (out_of_library_shape 2, unit rms) at `mag_sigma` x 10 um, added to `clean`.
inline std::vector<stiffscope::analysis::Vec3> plus_cubic_response(const stiffscope::analysis::Campaign& base,
                                                                   std::vector<stiffscope::analysis::Vec3> clean, double mag_sigma) {
  const std::vector<stiffscope::analysis::Vec3> shape = stiffscope::analysis::out_of_library_shape(2, 0, base, nullptr);
  for (size_t i = 0; i < clean.size(); ++i) clean[i] += mag_sigma * 10e-6 * shape[i];
  return clean;
}
// `base` (noise_free_campaign) with that response added to its displacements, still noise-free.
inline stiffscope::analysis::Campaign with_cubic_response(stiffscope::analysis::Campaign base, double mag_sigma) {
  const std::vector<stiffscope::analysis::Vec3> shape = stiffscope::analysis::out_of_library_shape(2, 0, base, nullptr);
  for (size_t i = 0; i < base.measurements.size(); ++i) base.measurements[i].displacement_m += mag_sigma * 10e-6 * shape[i];
  return base;
}
// A campaign of `base`'s plan whose truth is `nominal` (the campaign model's nominal prediction) plus that response,
// with 10 um of noise drawn from `seed`.
inline stiffscope::analysis::Campaign noisy_cubic_campaign(const stiffscope::analysis::Campaign& base,
                                                           const std::vector<stiffscope::analysis::Vec3>& nominal, double mag_sigma,
                                                           std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  return stiffscope::analysis::noisy_campaign(base, plus_cubic_response(base, nominal, mag_sigma), 10e-6, rng);
}

// The candidate library's indices of `names` (-1 for an unknown name).
inline std::vector<int> candidate_indices(const std::vector<std::string>& names) {
  std::vector<int> s;
  for (const auto& n : names) s.push_back(stiffscope::analysis::find_candidate(n));
  return s;
}

// Whether `v` holds the name `n`.
inline bool has(const std::vector<std::string>& v, const std::string& n) { return std::find(v.begin(), v.end(), n) != v.end(); }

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
