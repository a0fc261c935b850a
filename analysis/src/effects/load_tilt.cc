// The effect load_tilt_mrad (EFFECTS.md): the hung load pulls at a small angle to the planned direction.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class LoadTilt final : public EffectType {
 public:
  std::string name() const override { return "load_tilt"; }
  std::vector<std::string> yaml_keys() const override { return {"load_tilt_mrad"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    e.load_tilt_rad = vec3(v, path, k) * 1e-3;
  }
  bool active(const Effects& e) const override { return !e.load_tilt_rad.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "load_tilt";
    c.location = "pulley / load line";
    c.meaning = "the hung load pulls at a small angle to the planned direction (pulley misalignment)";
    c.effect = "load_tilt_mrad";
    c.drives = "load_tilt_rad += p";
    c.params = three("r", "mrad", 1e-3, -50, 50, -30, 30);
    c.separation = "add both load signs and rotations (or a second load line)";
    c.apply = [](const double* p, Effects& e) { e.load_tilt_rad += Vec3(p[0], p[1], p[2]) * 1e-3; };
    c.state = per_axis("load line tilt about", "mrad", 1);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> load_tilt_effect() { return std::make_shared<LoadTilt>(); }

}  // namespace stiffscope::analysis::effects
