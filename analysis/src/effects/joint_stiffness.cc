// The effect joint_stiffness (EFFECTS.md): the stiffness of joint DoFs of one leg or all legs multiplied by a factor.
#include "fields.hpp"

namespace stiffscope::analysis {
namespace effects {
namespace {

class JointStiffness final : public EffectType {
 public:
  std::string name() const override { return "joint_stiffness"; }
  std::vector<std::string> yaml_keys() const override { return {"joint_stiffness"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    need_list(v, path, k);
    for (const auto& js : v) {
      JointScale s;
      joint_dof_leg(js, path, k, s.joint, s.dof, s.leg);
      s.scale = scalar(js["scale"], path, "joint_stiffness.scale");
      if (!(s.scale > 0)) refuse(path, "joint_stiffness.scale", "must be positive");
      e.joint_scales.push_back(s);
    }
  }
  bool active(const Effects& e) const override { return !e.joint_scales.empty(); }
  // A device file holds one joint set for all legs.
  bool device_file_can_hold(const Effects& e) const override {
    for (const JointScale& s : e.joint_scales)
      if (s.leg >= 0) return false;
    return true;
  }
  // The thesis set's finite DoFs (j1 rz, j5 and j6 tilts), per axis and as the tilt pair, per leg and for all legs.
  // The single-DoF ones are also element evidence.
  void add_candidates(CandidateTable& t) const override {
    struct J {
      const char* stem;
      int joint;
      std::vector<int> dofs;
    };
    const std::vector<J> joints = {{"j1_rz", 0, {5}}, {"j5_tilt", 4, {3, 4}}, {"j6_tilt", 5, {3, 4}}, {"j5_rx", 4, {3}},
                                   {"j5_ry", 4, {4}}, {"j6_rx", 5, {3}},      {"j6_ry", 5, {4}}};
    for (int leg = -1; leg < 3; ++leg)
      for (const J& j : joints) t.add(joint_stiffness_candidate(j.stem + leg_suffix(leg), j.joint, j.dofs, leg));
  }
};

}  // namespace

std::shared_ptr<const EffectType> joint_stiffness_effect() { return std::make_shared<JointStiffness>(); }

}  // namespace effects

Candidate joint_stiffness_candidate(const std::string& name, int joint, std::vector<int> dofs, int leg, CandidateRole role) {
  using namespace effects;
  Candidate c;
  const std::string jn = "j" + std::to_string(joint + 1);
  c.name = name;
  c.role = role;
  c.location = leg_text(leg) + " " + jn + " " + dofs_text(dofs);
  c.meaning = "the stiffness of joint " + jn + " about " + dofs_text(dofs) + " on " + leg_text(leg) + " differs from the nominal";
  c.effect = "joint_stiffness";
  c.drives = "joint_stiffness " + jn + " " + dofs_text(dofs) + " of " + leg_text(leg) + " x 1/(1+p)";
  c.structural = true;
  c.needs_per_leg_model = leg >= 0;
  c.draw_positive = true;  // the thesis's device was stiffer than its model; truths soften
  c.params = {compliance_increase(0.1, 10.0, "a joint's stiffness is uncertain within decades (0.1-10 x)")};
  c.separation = "add nodes where the joints' levers differ (more planes, both load signs, all three directions)";
  if (dofs.size() == 1) {
    c.element = jn + " " + kDofName[dofs[0]];
    c.leg = leg;
  }
  c.apply = [joint, dofs, leg](const double* p, Effects& e) {
    for (int d : dofs) e.joint_scales.push_back({joint, d, leg, 1 / (1 + p[0])});
  };
  const std::string q = jn + " " + (dofs.size() == 2 ? std::string("tilt (rx and ry)") : std::string(kDofName[dofs[0]])) +
                        " stiffness (" + leg_text(leg) + ")";
  c.state = [q, joint, dofs](const double* p, const double* s, const std::vector<bool>& b, const StatementContext& ctx) {
    const double k0 = ctx.joints[joint][dofs[0]];
    const std::string unit = dofs[0] < 3 ? "N/m" : "N m/rad";
    return std::vector<DeviceStatement>{stiffness_statement(q, k0, p[0], s[0], b[0], unit, ctx.thesis_joints ? "thesis" : "nominal")};
  };
  return c;
}

}  // namespace stiffscope::analysis
