// The effect encoder_mrad (EFFECTS.md): the crank encoders' zero is off, so the device stands elsewhere than it believes.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class Encoder final : public EffectType {
 public:
  std::string name() const override { return "encoder"; }
  std::vector<std::string> yaml_keys() const override { return {"encoder_mrad"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    e.encoder_rad = vec3(v, path, k) * 1e-3;
  }
  bool active(const Effects& e) const override { return !e.encoder_rad.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "encoder";
    c.location = "crank encoders";
    c.meaning = "the crank encoders' zero is off: the device stands elsewhere than it believes";
    c.effect = "encoder_mrad";
    c.drives = "encoder_rad += p";
    c.structural = true;
    c.draw_cap = 15;  // encoder offsets barely change the compliance: truths stay physical
    c.params = three("leg", "mrad", 1e-3, -20, 20, -10, 10);
    c.separation = "add nodes far from home on each leg's axis (the pose error grows with the crank angle)";
    c.apply = [](const double* p, Effects& e) { e.encoder_rad += Vec3(p[0], p[1], p[2]) * 1e-3; };
    c.state = [](const double* p, const double* s, const std::vector<bool>& b, const StatementContext&) {
      std::vector<DeviceStatement> v;
      for (int a = 0; a < 3; ++a) v.push_back({"crank encoder offset, leg " + std::to_string(a + 1), p[a], s[a], "mrad",
                                                std::numeric_limits<double>::quiet_NaN(), "", b[a]});
      return v;
    };
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> encoder_effect() { return std::make_shared<Encoder>(); }

}  // namespace stiffscope::analysis::effects
