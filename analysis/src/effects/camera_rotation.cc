// The effect camera_rotation_mrad (EFFECTS.md): the camera rig's axes turned against the device's.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class CameraRotation final : public EffectType {
 public:
  std::string name() const override { return "camera_rotation"; }
  std::vector<std::string> yaml_keys() const override { return {"camera_rotation_mrad"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    e.camera_rotation_rad = vec3(v, path, k) * 1e-3;
  }
  bool active(const Effects& e) const override { return !e.camera_rotation_rad.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "camera_rotation";
    c.location = "camera rig";
    c.meaning = "the camera rig's axes are turned against the device's (rig-to-device calibration)";
    c.effect = "camera_rotation_mrad";
    c.drives = "camera_rotation_rad += p";
    c.params = three("r", "mrad", 1e-3, -50, 50, -20, 20);
    c.separation = "add both load signs and all three directions (or calibrate the rig-to-device rotation)";
    c.apply = [](const double* p, Effects& e) { e.camera_rotation_rad += Vec3(p[0], p[1], p[2]) * 1e-3; };
    c.state = per_axis("camera-rig axis error about", "mrad", 1);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> camera_rotation_effect() { return std::make_shared<CameraRotation>(); }

}  // namespace stiffscope::analysis::effects
