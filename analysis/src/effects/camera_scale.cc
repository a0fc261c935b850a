// The effect camera_scale (EFFECTS.md): the cameras report lengths multiplied by one factor.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class CameraScale final : public EffectType {
 public:
  std::string name() const override { return "camera_scale"; }
  std::vector<std::string> yaml_keys() const override { return {"camera_scale"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    e.camera_scale = scalar(v, path, k);
    if (!(e.camera_scale > 0.5 && e.camera_scale < 2)) refuse(path, k, "must be within 0.5-2");
  }
  bool active(const Effects& e) const override { return e.camera_scale != 1; }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "camera_scale";
    c.location = "camera rig";
    c.meaning = "the camera rig measures lengths too long or too short by one factor (rig calibration scale)";
    c.effect = "camera_scale";
    c.drives = "camera_scale x (1+p)";
    c.params = {{"p", "1", 1, -0.5, 0.5, -0.05, 0.05}};
    c.params[0].prior = CandidateParam::Prior::Normal;
    c.params[0].prior_sd = 0.001;
    c.params[0].prior_reason = "the rig's scale is calibrated against the target and checked against the plate's circle spacing to about 0.1 %";
    c.draw_cap = 0.003;  // blind-test truths stay within 3 prior sd
    c.separation = "calibrate the camera-rig scale against an independent length reference";
    c.apply = [](const double* p, Effects& e) { e.camera_scale *= 1 + p[0]; };
    c.state = scalar_statement("camera-rig scale error", "%", 100);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> camera_scale_effect() { return std::make_shared<CameraScale>(); }

}  // namespace stiffscope::analysis::effects
