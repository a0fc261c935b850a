// The effect modulus_scale (EFFECTS.md): the links' Young's and shear moduli multiplied by one factor.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class Modulus final : public EffectType {
 public:
  std::string name() const override { return "modulus_scale"; }
  std::vector<std::string> yaml_keys() const override { return {"modulus_scale"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    e.modulus_scale = scalar(v, path, k);
    if (!(e.modulus_scale > 0.1 && e.modulus_scale < 10)) refuse(path, k, "must be within 0.1-10");
  }
  bool active(const Effects& e) const override { return e.modulus_scale != 1; }
  bool device_file_can_hold(const Effects&) const override { return true; }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "modulus";
    c.location = "all links";
    c.meaning = "the links' Young's and shear moduli differ from the device file's (material)";
    c.effect = "modulus_scale";
    c.drives = "modulus_scale x 1/(1+p)";
    c.structural = true;
    c.draw_positive = true;
    c.params = {compliance_increase(0.9, 1.1, "aluminium's modulus is known to a few per cent")};
    c.params[0].prior = CandidateParam::Prior::Normal;
    c.params[0].prior_sd = 0.03;
    c.separation = "add nodes where the links' share of the compliance differs from the joints' (all three directions)";
    c.apply = [](const double* p, Effects& e) { e.modulus_scale /= 1 + p[0]; };
    c.state = [](const double* p, const double* s, const std::vector<bool>& b, const StatementContext& ctx) {
      return std::vector<DeviceStatement>{stiffness_statement("links' Young's modulus E", ctx.device->material.youngs_modulus_pa * 1e-9,
                                                              p[0], s[0], b[0], "GPa", "device file")};
    };
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> modulus_effect() { return std::make_shared<Modulus>(); }

}  // namespace stiffscope::analysis::effects
