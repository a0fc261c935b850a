// The effect gravity_preload (EFFECTS.md: gravity_preload, preload_mass_scale): displacements measured from the state
// under the device's weight, which decides on which side of each gap the device rests before the test load.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class GravityPreload final : public EffectType {
 public:
  std::string name() const override { return "gravity_preload"; }
  std::vector<std::string> yaml_keys() const override { return {"gravity_preload", "preload_mass_scale"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    if (k == "preload_mass_scale") {
      e.preload_mass_scale = scalar(v, path, k);
      if (!(e.preload_mass_scale >= 0 && e.preload_mass_scale <= 10)) refuse(path, k, "must be within 0-10");
      return;
    }
    try {
      e.gravity_preload = v.as<bool>();
    } catch (const YAML::Exception&) {
      refuse(path, k, "must be true or false");
    }
  }
  bool active(const Effects& e) const override { return e.gravity_preload; }
};

}  // namespace

std::shared_ptr<const EffectType> gravity_preload_effect() { return std::make_shared<GravityPreload>(); }

}  // namespace stiffscope::analysis::effects
