// The effect joint_gaps (EFFECTS.md): dead zones (backlash) in joint DoFs, solved exactly (twin.hpp node_response).
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

Candidate gap_candidate(int leg, bool preloaded) {
  Candidate c;
  c.name = std::string(preloaded ? "gravity_backlash_j1" : "backlash_j1") + "_leg" + std::to_string(leg + 1);
  c.location = leg_text(leg) + " j1 rz (braked actuator dead zone" + (preloaded ? ", gravity-preloaded)" : ")");
  c.meaning = "backlash in the braked actuator of " + leg_text(leg) +
              (preloaded ? ", measured from the state under the device's weight" : ", centred at zero load");
  c.effect = "joint_gaps";
  c.drives = std::string("joint_gaps j1 rz of ") + leg_text(leg) + ", half_gap" + (preloaded ? ", preloaded" : "");
  c.needs_per_leg_model = true;
  c.draw_positive = true;
  c.params = {{"half-gap", "mrad", 1e-3, 0, kUnbounded, 0, 20}};
  c.separation = "add nodes at several u_i levels (a backlash step follows cos theta_i1 over the workspace) and both load signs";
  c.apply = [leg, preloaded](const double* p, Effects& e) { e.joint_gaps.push_back({0, 5, leg, p[0] * 1e-3, preloaded}); };
  c.state = [leg](const double* p, const double* s, const std::vector<bool>& b, const StatementContext& ctx) {
    DeviceStatement a;
    a.quantity = "j1 backlash half-gap (" + leg_text(leg) + ")";
    a.value = p[0];
    a.sigma = s[0];
    a.unit = "mrad";
    a.at_bound = b[0];
    DeviceStatement t = a;  // the same at the crank tip (l = crank length)
    t.quantity = "j1 backlash half-gap at the crank tip (" + leg_text(leg) + ")";
    t.value = p[0] * ctx.device->geometry.crank_length_m * 1e3;  // p mrad x l m = p l 1e-3 m = p l 1e3 um
    t.sigma = s[0] * ctx.device->geometry.crank_length_m * 1e3;
    t.unit = "um";
    return std::vector<DeviceStatement>{a, t};
  };
  return c;
}

class JointGaps final : public EffectType {
 public:
  std::string name() const override { return "joint_gaps"; }
  std::vector<std::string> yaml_keys() const override { return {"joint_gaps"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    need_list(v, path, k);
    for (const auto& js : v) {
      JointGap g;
      joint_dof_leg(js, path, k, g.joint, g.dof, g.leg);
      if (g.leg < 0) refuse(path, "joint_gaps.leg", "must be given (1, 2 or 3)");
      const bool rot = g.dof >= 3;
      const std::string unit = rot ? "half_gap_mrad" : "half_gap_mm";
      if (!js[unit]) refuse(path, "joint_gaps." + unit, std::string("must be given for dof ") + kDofName[g.dof]);
      g.half_gap = scalar(js[unit], path, "joint_gaps." + unit) * 1e-3;
      if (g.half_gap < 0) refuse(path, "joint_gaps." + unit, "must not be negative");
      e.joint_gaps.push_back(g);
    }
  }
  bool active(const Effects& e) const override { return !e.joint_gaps.empty(); }
  void add_candidates(CandidateTable& t) const override {
    for (int leg = 0; leg < 3; ++leg) t.add(gap_candidate(leg, false));
    for (int leg = 0; leg < 3; ++leg) t.add(gap_candidate(leg, true));
  }
};

}  // namespace

std::shared_ptr<const EffectType> joint_gaps_effect() { return std::make_shared<JointGaps>(); }

}  // namespace stiffscope::analysis::effects
