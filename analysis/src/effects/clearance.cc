// The effect clearance (EFFECTS.md: clearance_mm, clearance_breakaway_n, clearance_contact_n_per_mm): play at the
// wrist, a dead zone per base axis in series with the device.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class Clearance final : public EffectType {
 public:
  std::string name() const override { return "clearance"; }
  std::vector<std::string> yaml_keys() const override { return {"clearance_mm", "clearance_breakaway_n", "clearance_contact_n_per_mm"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    if (k == "clearance_mm") {
      e.clearance_m = vec3(v, path, k) * 1e-3;
      if (e.clearance_m.minCoeff() < 0) refuse(path, k, "must not be negative");
    } else if (k == "clearance_breakaway_n") {
      e.clearance_breakaway_n = scalar(v, path, k);
      if (!(e.clearance_breakaway_n > 0)) refuse(path, k, "must be positive");
    } else {
      e.clearance_contact_n_per_m = scalar(v, path, k) * 1e3;
      if (!(e.clearance_contact_n_per_m > 0)) refuse(path, k, "must be positive");
    }
  }
  bool active(const Effects& e) const override { return !e.clearance_m.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "clearance";
    c.location = "gap at W_r (base axes)";
    c.meaning = "play at the wrist: a dead zone in series with the device, crossed with the load's sign";
    c.effect = "clearance_mm";
    c.drives = "clearance half-width += p (0.01 mm)";
    c.draw_positive = true;
    c.mimics_load_curvature = true;
    c.params = three("c", "0.01 mm", 1e-5, 0, kUnbounded, 0, 50);
    c.separation = "add both load signs and a second load level at every node (the gap is a force-independent step)";
    c.apply = [](const double* p, Effects& e) { e.clearance_m += Vec3(p[0], p[1], p[2]) * 1e-5; };
    c.state = per_axis("clearance (half-width)", "um", 10);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> clearance_effect() { return std::make_shared<Clearance>(); }

}  // namespace stiffscope::analysis::effects
