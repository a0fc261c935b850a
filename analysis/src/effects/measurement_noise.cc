// The measurement noise of the twin's displacements (EFFECTS.md: noise_sigma_mm, noise_sigma_mrad,
// reference_noise_share). Not a property of the device: never active, and a device file needs none of it.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class MeasurementNoise final : public EffectType {
 public:
  std::string name() const override { return "measurement_noise"; }
  std::vector<std::string> yaml_keys() const override { return {"noise_sigma_mm", "noise_sigma_mrad", "reference_noise_share"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    if (k == "noise_sigma_mm") {
      e.noise_sigma_m = scalar(v, path, k) * 1e-3;
      if (!(e.noise_sigma_m > 0 && e.noise_sigma_m < 1e-3)) refuse(path, k, "must be positive and below 1 mm");
    } else if (k == "noise_sigma_mrad") {
      e.noise_sigma_rad = scalar(v, path, k) * 1e-3;
      if (!(e.noise_sigma_rad > 0 && e.noise_sigma_rad < 0.1)) refuse(path, k, "must be positive and below 100 mrad");
    } else {
      e.reference_noise_share = scalar(v, path, k);
      if (!(e.reference_noise_share >= 0 && e.reference_noise_share < 1))
        refuse(path, k, "must be within 0 (independent) and 1 (excluded)");
    }
  }
  bool active(const Effects&) const override { return false; }
};

}  // namespace

std::shared_ptr<const EffectType> measurement_noise_effect() { return std::make_shared<MeasurementNoise>(); }

}  // namespace stiffscope::analysis::effects
