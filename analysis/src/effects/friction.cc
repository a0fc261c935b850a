// The effect friction_n (EFFECTS.md): joint friction lumped at W_r, a Coulomb slider per base axis (twin.hpp
// friction_step, friction_forces).
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class Friction final : public EffectType {
 public:
  std::string name() const override { return "friction"; }
  std::vector<std::string> yaml_keys() const override { return {"friction_n"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    e.friction_n = vec3(v, path, k);
    if (e.friction_n.minCoeff() < 0) refuse(path, k, "must not be negative");
    if (e.friction_n.maxCoeff() > 100) refuse(path, k, "exceeds 100 N: the units cannot be right (N expected)");
  }
  bool active(const Effects& e) const override { return !e.friction_n.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "friction";
    c.location = "joint friction (at W_r, base axes)";
    c.meaning = "joint friction: a Coulomb slider in parallel with the device, so loading and unloading differ";
    c.effect = "friction_n";
    c.drives = "friction_n += p (0.01 N)";
    c.draw_positive = true;
    c.params = three("f", "0.01 N", 1e-2, 0, kUnbounded, 0, 100);
    c.separation = "add loading/unloading series (`unloading: true`): friction is the gap between the branches";
    c.apply = [](const double* p, Effects& e) { e.friction_n += Vec3(p[0], p[1], p[2]) * 1e-2; };
    c.state = per_axis("friction force (lumped at W_r)", "N", 0.01);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> friction_effect() { return std::make_shared<Friction>(); }

}  // namespace stiffscope::analysis::effects
