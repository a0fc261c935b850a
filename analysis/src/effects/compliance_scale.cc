// The effect compliance_scale (EFFECTS.md): the model's whole compliance K^-1 multiplied by one factor.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class ComplianceScale final : public EffectType {
 public:
  std::string name() const override { return "compliance_scale"; }
  std::vector<std::string> yaml_keys() const override { return {"compliance_scale"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    e.compliance_scale = scalar(v, path, k);
    if (!(e.compliance_scale > 0.1 && e.compliance_scale < 10)) refuse(path, k, "must be within 0.1-10");
  }
  bool active(const Effects& e) const override { return e.compliance_scale != 1; }
  bool device_file_can_hold(const Effects&) const override { return true; }  // every spring and the modulus softer
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "compliance_scale";
    c.location = "whole device";
    c.meaning = "the whole model is softer or stiffer by one factor (every joint and link together)";
    c.effect = "compliance_scale";
    c.drives = "compliance_scale x (1+p)";
    c.draw_positive = true;
    c.mimics_load_curvature = true;
    // One factor on every joint and link at once has no structural cause; what scales the whole response is the load
    // itself (hung weights, weighed to about 1 g in 700 g) or a unit slip, which the loaders refuse.
    c.params = {{"p", "1", 1, -0.95, kUnbounded, -0.1, 0.1}};
    c.params[0].prior = CandidateParam::Prior::Normal;
    c.params[0].prior_sd = 0.0015;
    c.draw_cap = 0.0045;  // blind-test truths stay within 3 prior sd
    c.params[0].prior_reason = "nothing structural scales every joint and link by one factor; the load does, and the hung weights are weighed to about 0.15 %";
    c.separation = "no load plan separates it from the camera scale: calibrate the camera-rig scale against a length reference";
    c.apply = [](const double* p, Effects& e) { e.compliance_scale *= 1 + p[0]; };
    c.state = scalar_statement("whole-device compliance change", "%", 100);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> compliance_scale_effect() { return std::make_shared<ComplianceScale>(); }

}  // namespace stiffscope::analysis::effects
