// The base spring's rotation (EFFECTS.md: base_rotation_mrad_per_nm): the base turns under the load's moment about
// the bracket centroid. It shares Effects::base_compliance with base_translation.cc, which checks the whole spring.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class BaseRotation final : public EffectType {
 public:
  std::string name() const override { return "base_rotation"; }
  std::vector<std::string> yaml_keys() const override { return {"base_rotation_mrad_per_nm"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    const Vec3 c = vec3(v, path, k) * 1e-3;  // the rotational diagonal of the base spring
    if (c.minCoeff() < 0) refuse(path, k, "must not be negative");
    e.base_compliance.diagonal().tail<3>() += c;
  }
  bool active(const Effects& e) const override { return !e.base_compliance.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "base_rotation";
    c.location = "base / fixture rotation (at the bracket centroid, base axes)";
    c.meaning = "the base turns under the load's moment about the bracket centroid";
    c.effect = "base_rotation_mrad_per_nm";
    c.drives = "base spring rotational diagonal += p (urad/(N m))";
    c.draw_positive = true;
    c.params = three("c", "urad/(N m)", 1e-6, 0, kUnbounded, 0, 1000);
    c.separation = "add nodes at several distances from the base (the lever of the base rotation changes)";
    c.apply = [](const double* p, Effects& e) { e.base_compliance.diagonal().tail<3>() += Vec3(p[0], p[1], p[2]) * 1e-6; };
    c.state = per_axis("base rotation compliance about", "urad/(N m)", 1);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> base_rotation_effect() { return std::make_shared<BaseRotation>(); }

}  // namespace stiffscope::analysis::effects
