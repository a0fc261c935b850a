// The effect drift_um_per_min (EFFECTS.md): the cameras (or the base) drift slowly between a reference capture and
// its loaded capture.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

class Drift final : public EffectType {
 public:
  std::string name() const override { return "drift"; }
  std::vector<std::string> yaml_keys() const override { return {"drift_um_per_min", "drift_mm_per_capture"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    if (k == "drift_mm_per_capture")
      throw std::runtime_error(path + ": field 'drift_mm_per_capture' is no longer read: drift is seen between a measurement's "
                               "reference and loaded captures, give 'drift_um_per_min' instead");
    e.drift_m_per_s = vec3(v, path, k) * 1e-6 / 60.0;
  }
  bool active(const Effects& e) const override { return !e.drift_m_per_s.isZero(); }
  void add_candidates(CandidateTable& t) const override {
    Candidate c;
    c.name = "drift";
    c.location = "cameras (between each reference and loaded capture)";
    c.meaning = "the cameras (or the base) drift slowly: each displacement carries drift x the time since its reference capture";
    c.effect = "drift_um_per_min";
    c.drives = "drift_m_per_s += p (um/min)";
    c.needs_time = true;
    c.params = three("d", "um/min", 1e-6 / 60, -kUnbounded, kUnbounded, -20, 20);
    c.separation = "repeat nodes in a different capture order, or re-take the reference after the loaded capture";
    c.apply = [](const double* p, Effects& e) { e.drift_m_per_s += Vec3(p[0], p[1], p[2]) * (1e-6 / 60); };
    c.state = per_axis("camera drift", "um/min", 1);
    t.add(c);
  }
};

}  // namespace

std::shared_ptr<const EffectType> drift_effect() { return std::make_shared<Drift>(); }

}  // namespace stiffscope::analysis::effects
