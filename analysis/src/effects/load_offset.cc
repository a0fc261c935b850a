// The effect load_offset_mm (EFFECTS.md): the load acts at W_r + r and adds the moment r x F.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class LoadOffset final : public EffectType {
 public:
  std::string name() const override { return "load_offset"; }
  std::vector<std::string> yaml_keys() const override { return {"load_offset_mm"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    e.load_offset_m = vec3(v, path, k) * 1e-3;
  }
  bool active(const Effects& e) const override { return !e.load_offset_m.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "load_offset";
    c.location = "load attachment point (offset from W_r, base axes)";
    c.meaning = "the load line is attached beside W_r: it adds a moment r x F";
    c.effect = "load_offset_mm";
    c.drives = "load_offset_m += p (mm)";
    c.params = three("r", "mm", 1e-3, -kUnbounded, kUnbounded, -30, 30);
    c.separation = "add loads along all three directions with both signs (the moment arm shows in the cross terms)";
    c.apply = [](const double* p, Effects& e) { e.load_offset_m += Vec3(p[0], p[1], p[2]) * 1e-3; };
    c.state = per_axis("load attachment offset", "mm", 1);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> load_offset_effect() { return std::make_shared<LoadOffset>(); }

}  // namespace stiffscope::analysis::effects
