// The effect joint_compliance_slope (EFFECTS.md): a joint DoF whose compliance varies with its leg's crank angle.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

Candidate joint_slope_candidate(int joint, std::vector<int> dofs, int leg, const std::string& stem) {
  Candidate c;
  c.name = stem + "_slope" + leg_suffix(leg);
  c.location = leg_text(leg) + " j" + std::to_string(joint + 1) + " " + dofs_text(dofs) + " (varies with the crank angle)";
  c.meaning = "the stiffness of j" + std::to_string(joint + 1) + " " + dofs_text(dofs) + " on " + leg_text(leg) +
              " changes with where the leg's crank stands (compliance x exp(q s), s = -1..1 over the workspace, 0 at home)";
  c.effect = "joint_compliance_slope";
  c.drives = "joint_compliance_slope j" + std::to_string(joint + 1) + " " + dofs_text(dofs) + " of " + leg_text(leg) + ", at_edge q";
  c.structural = true;
  c.needs_per_leg_model = true;
  c.params = {{"q", "1", 1, -5, 5, -2, 2}};  // fit as load_effects (a factor e^5 at the edge); plausible e^+-2
  c.separation = "add nodes across the workspace along the leg's axis (the slope changes sign through home)";
  c.apply = [joint, dofs, leg](const double* p, Effects& e) {
    for (int d : dofs) e.joint_slopes.push_back({joint, d, leg, p[0]});
  };
  const std::string q = "j" + std::to_string(joint + 1) + " " + dofs_text(dofs) + " stiffness at the far workspace face against home (" +
                        leg_text(leg) + ")";
  c.state = [q](const double* p, const double* s, const std::vector<bool>& b, const StatementContext&) {
    DeviceStatement x;
    x.quantity = q;
    x.value = 100 * (std::exp(-p[0]) - 1);  // the stiffness divides by exp(q) at s = 1
    x.sigma = 100 * std::exp(-p[0]) * s[0];
    x.unit = "%";
    x.at_bound = b[0];
    return std::vector<DeviceStatement>{x};
  };
  return c;
}

class JointSlopes final : public EffectType {
 public:
  std::string name() const override { return "joint_compliance_slope"; }
  std::vector<std::string> yaml_keys() const override { return {"joint_compliance_slope"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    need_list(v, path, k);
    for (const auto& js : v) {
      JointSlope s;
      joint_dof_leg(js, path, k, s.joint, s.dof, s.leg);
      s.at_edge = scalar(js["at_edge"], path, "joint_compliance_slope.at_edge");
      if (!(std::abs(s.at_edge) <= 5)) refuse(path, "joint_compliance_slope.at_edge", "must be within -5..5 (a factor e^5 at the edge)");
      e.joint_slopes.push_back(s);
    }
  }
  bool active(const Effects& e) const override { return !e.joint_slopes.empty(); }
  void add_candidates(CandidateTable& t) const override {
    for (int leg = -1; leg < 3; ++leg) {
      t.add(joint_slope_candidate(0, {5}, leg, "j1_rz"));
      t.add(joint_slope_candidate(4, {3, 4}, leg, "j5_tilt"));
      t.add(joint_slope_candidate(5, {3, 4}, leg, "j6_tilt"));
    }
  }
};

}  // namespace

std::shared_ptr<const EffectType> joint_slopes_effect() { return std::make_shared<JointSlopes>(); }

}  // namespace stiffscope::analysis::effects
