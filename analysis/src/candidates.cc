// analysis/candidates.cc - the shipped candidate table (candidates.hpp, analysis/EFFECTS.md "Candidate library").
#include "stiffscope/analysis/candidates.hpp"

#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>
#include <stdexcept>

namespace stiffscope::analysis {
namespace {

const char* kDof[6] = {"tx", "ty", "tz", "rx", "ry", "rz"};
const char* kAxis[3] = {"u1", "u2", "u3"};

std::string leg_text(int leg) { return leg < 0 ? "all legs" : "leg " + std::to_string(leg + 1); }
std::string leg_suffix(int leg) { return leg < 0 ? "_all" : "_leg" + std::to_string(leg + 1); }

std::string dofs_text(const std::vector<int>& dofs) {
  std::string s;
  for (int d : dofs) s += (s.empty() ? "" : "+") + std::string(kDof[d]);
  return s;
}

// A parameter p of a relative compliance increase (stiffness x 1/(1+p)): fit bound p >= -0.9 (ten times stiffer).
CandidateParam compliance_increase(double plausible_factor_lo, double plausible_factor_hi, const std::string& reason) {
  // a stiffness factor f = 1/(1+p): plausible f in [lo, hi] <=> p in [1/hi - 1, 1/lo - 1]
  CandidateParam q{"p", "1", 1, -0.9, kUnbounded, 1 / plausible_factor_hi - 1, 1 / plausible_factor_lo - 1};
  q.prior = CandidateParam::Prior::LogStiffness;
  q.prior_reason = reason;
  return q;
}

// Three parameters of one kind along u1, u2, u3.
std::vector<CandidateParam> three(const std::string& stem, const std::string& unit, double si, double lo, double hi,
                                  double plo = -kUnbounded, double phi = kUnbounded) {
  std::vector<CandidateParam> v;
  for (int a = 0; a < 3; ++a) v.push_back({stem + std::to_string(a + 1), unit, si, lo, hi, plo, phi});
  return v;
}

// Statements of three per-axis parameters: value = p x per_unit in `unit`.
auto per_axis(const std::string& what, const std::string& unit, double per_unit) {
  return [what, unit, per_unit](const double* p, const double* s, const std::vector<bool>& b, const StatementContext&) {
    std::vector<DeviceStatement> v;
    for (int a = 0; a < 3; ++a) {
      DeviceStatement x;
      x.quantity = what + " along " + kAxis[a];
      x.value = p[a] * per_unit;
      x.sigma = s[a] * per_unit;
      x.unit = unit;
      x.at_bound = b[a];
      v.push_back(x);
    }
    return v;
  };
}
// One scalar statement: value = p x per_unit.
auto scalar(const std::string& what, const std::string& unit, double per_unit) {
  return [what, unit, per_unit](const double* p, const double* s, const std::vector<bool>& b, const StatementContext&) {
    DeviceStatement x;
    x.quantity = what;
    x.value = p[0] * per_unit;
    x.sigma = s[0] * per_unit;
    x.unit = unit;
    x.at_bound = b[0];
    return std::vector<DeviceStatement>{x};
  };
}

// k = k0 / (1 + p), sigma_k = k0 sigma_p / (1 + p)^2, against the nominal k0.
DeviceStatement stiffness_statement(const std::string& quantity, double k0, double p, double sp, bool at_bound,
                                    const std::string& unit, const std::string& source) {
  DeviceStatement x;
  x.quantity = quantity;
  x.value = k0 / (1 + p);
  x.sigma = k0 * sp / ((1 + p) * (1 + p));
  x.unit = unit;
  x.nominal = k0;
  x.nominal_source = source;
  x.at_bound = at_bound;
  return x;
}

struct LinkGroup {
  const char* name;
  std::vector<Link> segments;
};
const std::vector<LinkGroup>& link_groups() {
  static const std::vector<LinkGroup> g = {
      {"Wb1", {Link::Wb1}}, {"Wb2", {Link::Wb2}}, {"l11", {Link::l11}}, {"l12", {Link::l12}},
      {"l21", {Link::l21}}, {"l22", {Link::l22}}, {"l3", {Link::l31, Link::l32}},
      {"l4", {Link::l41, Link::l42, Link::l43, Link::l44}}};
  return g;
}
const char* kProperty[4] = {"EA", "EIy", "EIz", "GJ"};
const char* kPropertyText[4] = {"axial stiffness E A", "bending stiffness E I_y", "bending stiffness E I_z",
                                "torsion stiffness G J"};
const char* kPropertyUnit[4] = {"N", "N m^2", "N m^2", "N m^2"};

double property_value(const DeviceModel& m, Link l, int prop) {
  const Section& s = m.section(l);
  const Material& mat = m.material;
  switch (prop) {
    case 0: return mat.youngs_modulus_pa * s.area_m2;
    case 1: return mat.youngs_modulus_pa * s.iy_m4;
    case 2: return mat.youngs_modulus_pa * s.iz_m4;
    default: return mat.shear_modulus_pa * s.j_m4;
  }
}

Candidate link_candidate(const LinkGroup& g, int prop, int leg) {
  Candidate c;
  c.name = std::string(g.name) + "_" + kProperty[prop] + leg_suffix(leg);
  c.role = CandidateRole::Element;
  c.in_selection = leg < 0;  // the grouped ones join the selection pool; per leg they are element evidence
  c.element = std::string(g.name) + " " + kProperty[prop];
  c.leg = leg;
  c.location = leg_text(leg) + " link " + g.name + " (" + kPropertyText[prop] + ")";
  c.meaning = std::string("the ") + kPropertyText[prop] + " of link " + g.name + " on " + leg_text(leg) +
              " differs from the device file (section constant or modulus)";
  c.effect = "link_stiffness";
  c.drives = std::string("link_stiffness ") + g.name + " " + kProperty[prop] + " of " + leg_text(leg) + " x 1/(1+p)";
  c.structural = true;
  c.needs_per_leg_model = true;
  c.draw_positive = true;
  // Plausible ranges: the base brackets' clamps are uncertain by factors; a torsion constant of a non-circular
  // section by a factor ~2; axial and bending constants of a known section by ~20-25 % (modulus, fillets).
  const bool clamp = g.segments[0] == Link::Wb1 || g.segments[0] == Link::Wb2;
  c.params = {clamp ? compliance_increase(0.2, 5.0, "a clamped bracket's stiffness is uncertain by factors")
              : prop == 3 ? compliance_increase(0.5, 2.0, "the torsion constant of a non-circular section is known to a factor ~2")
                          : compliance_increase(0.8, 1.25, "a known section's axial and bending constants are known to ~20-25 %")};
  c.separation = "add nodes where this element's bending or torsion lever changes (more planes, all three directions)";
  const std::vector<Link> segs = g.segments;
  c.apply = [segs, prop, leg](const double* p, Effects& e) {
    for (Link l : segs) e.link_scales.push_back({static_cast<int>(l), static_cast<SectionProperty>(prop), leg, 1 / (1 + p[0])});
  };
  const std::string q = std::string("link ") + g.name + " " + kPropertyText[prop] + " (" + leg_text(leg) + ")";
  c.state = [q, segs, prop](const double* p, const double* s, const std::vector<bool>& b, const StatementContext& ctx) {
    return std::vector<DeviceStatement>{
        stiffness_statement(q, property_value(*ctx.device, segs[0], prop), p[0], s[0], b[0], kPropertyUnit[prop], "device file")};
  };
  return c;
}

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

CandidateTable make_library() {
  CandidateTable t;
  auto add = [&](Candidate c) { t.add(std::move(c)); };
  // Joint stiffness: the thesis set's finite DoFs (j1 rz, j5 and j6 tilts), per axis and as the tilt pair, per leg
  // and for all legs. The single-DoF ones are also element evidence.
  struct J {
    const char* stem;
    int joint;
    std::vector<int> dofs;
  };
  const std::vector<J> joints = {{"j1_rz", 0, {5}},       {"j5_tilt", 4, {3, 4}}, {"j6_tilt", 5, {3, 4}},
                                 {"j5_rx", 4, {3}},       {"j5_ry", 4, {4}},      {"j6_rx", 5, {3}},
                                 {"j6_ry", 5, {4}}};
  for (int leg = -1; leg < 3; ++leg)
    for (const J& j : joints) add(joint_stiffness_candidate(j.stem + leg_suffix(leg), j.joint, j.dofs, leg));
  {
    Candidate c;
    c.name = "modulus";
    c.location = "all links";
    c.meaning = "the links' Young's and shear moduli differ from the device file's (material)";
    c.effect = "modulus_scale";
    c.drives = "modulus_scale x 1/(1+p)";
    c.structural = true;
    c.draw_positive = true;
    c.params = {compliance_increase(0.9, 1.1, "aluminium's modulus is known to a few per cent")};
    c.params[0].prior = CandidateParam::Prior::Normal;
    c.params[0].prior_sd = 0.03;
    c.separation = "add nodes where the links' share of the compliance differs from the joints' (all three directions)";
    c.apply = [](const double* p, Effects& e) { e.modulus_scale /= 1 + p[0]; };
    c.state = [](const double* p, const double* s, const std::vector<bool>& b, const StatementContext& ctx) {
      return std::vector<DeviceStatement>{stiffness_statement("links' Young's modulus E", ctx.device->material.youngs_modulus_pa * 1e-9,
                                                              p[0], s[0], b[0], "GPa", "device file")};
    };
    add(c);
  }
  {
    Candidate c;
    c.name = "compliance_scale";
    c.location = "whole device";
    c.meaning = "the whole model is softer or stiffer by one factor (every joint and link together)";
    c.effect = "compliance_scale";
    c.drives = "compliance_scale x (1+p)";
    c.draw_positive = true;
    // One factor on every joint and link at once has no structural cause; what scales the whole response is the load
    // itself (hung weights, weighed to about 1 g in 700 g) or a unit slip, which the loaders refuse.
    c.params = {{"p", "1", 1, -0.95, kUnbounded, -0.1, 0.1}};
    c.params[0].prior = CandidateParam::Prior::Normal;
    c.params[0].prior_sd = 0.0015;
    c.draw_cap = 0.0045;  // blind-test truths stay within 3 prior sd
    c.params[0].prior_reason = "nothing structural scales every joint and link by one factor; the load does, and the hung weights are weighed to about 0.15 %";
    c.separation = "no load plan separates it from the camera scale: calibrate the camera-rig scale against a length reference";
    c.apply = [](const double* p, Effects& e) { e.compliance_scale *= 1 + p[0]; };
    c.state = scalar("whole-device compliance change", "%", 100);
    add(c);
  }
  {
    Candidate c;
    c.name = "camera_scale";
    c.location = "camera rig";
    c.meaning = "the camera rig measures lengths too long or too short by one factor (rig calibration scale)";
    c.effect = "camera_scale";
    c.drives = "camera_scale x (1+p)";
    c.params = {{"p", "1", 1, -0.5, 0.5, -0.05, 0.05}};
    c.params[0].prior = CandidateParam::Prior::Normal;
    c.params[0].prior_sd = 0.001;
    c.params[0].prior_reason = "the rig's scale is calibrated against the target and checked against the plate's circle spacing to about 0.1 %";
    c.draw_cap = 0.003;  // blind-test truths stay within 3 prior sd
    c.separation = "calibrate the camera-rig scale against an independent length reference";
    c.apply = [](const double* p, Effects& e) { e.camera_scale *= 1 + p[0]; };
    c.state = scalar("camera-rig scale error", "%", 100);
    add(c);
  }
  {
    Candidate c;
    c.name = "camera_rotation";
    c.location = "camera rig";
    c.meaning = "the camera rig's axes are turned against the device's (rig-to-device calibration)";
    c.effect = "camera_rotation_mrad";
    c.drives = "camera_rotation_rad += p";
    c.params = three("r", "mrad", 1e-3, -50, 50, -20, 20);
    c.separation = "add both load signs and all three directions (or calibrate the rig-to-device rotation)";
    c.apply = [](const double* p, Effects& e) { e.camera_rotation_rad += Vec3(p[0], p[1], p[2]) * 1e-3; };
    c.state = per_axis("camera-rig axis error about", "mrad", 1);
    add(c);
  }
  {
    Candidate c;
    c.name = "base_compliance";
    c.location = "base / fixture (translation, base axes)";
    c.meaning = "the base or fixture gives way under the load (a translational spring between the device and ground)";
    c.effect = "base_compliance_mm_per_n";
    c.drives = "base spring translational diagonal += p (0.01 mm/N)";
    c.draw_positive = true;
    c.params = three("c", "0.01 mm/N", 1e-5, 0, kUnbounded, 0, 10);
    c.separation = "add both load signs and a second load level at every node (a clearance is a force-independent step)";
    c.apply = [](const double* p, Effects& e) { e.base_compliance.diagonal().head<3>() += Vec3(p[0], p[1], p[2]) * 1e-5; };
    c.state = per_axis("base / fixture compliance", "um/N", 10);
    add(c);
  }
  {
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
    add(c);
  }
  {
    Candidate c;
    c.name = "clearance";
    c.location = "gap at W_r (base axes)";
    c.meaning = "play at the wrist: a dead zone in series with the device, crossed with the load's sign";
    c.effect = "clearance_mm";
    c.drives = "clearance half-width += p (0.01 mm)";
    c.draw_positive = true;
    c.params = three("c", "0.01 mm", 1e-5, 0, kUnbounded, 0, 50);
    c.separation = "add both load signs and a second load level at every node (the gap is a force-independent step)";
    c.apply = [](const double* p, Effects& e) { e.clearance_m += Vec3(p[0], p[1], p[2]) * 1e-5; };
    c.state = per_axis("clearance (half-width)", "um", 10);
    add(c);
  }
  {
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
    add(c);
  }
  for (int leg = 0; leg < 3; ++leg) add(gap_candidate(leg, false));
  for (int leg = 0; leg < 3; ++leg) add(gap_candidate(leg, true));
  {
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
    add(c);
  }
  for (int leg = -1; leg < 3; ++leg) {
    add(joint_slope_candidate(0, {5}, leg, "j1_rz"));
    add(joint_slope_candidate(4, {3, 4}, leg, "j5_tilt"));
    add(joint_slope_candidate(5, {3, 4}, leg, "j6_tilt"));
  }
  {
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
    add(c);
  }
  {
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
    add(c);
  }
  {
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
    add(c);
  }
  // Link elements: each link's axial, bending (each axis) and torsion stiffness, for all legs and per leg.
  for (const LinkGroup& g : link_groups())
    for (int prop = 0; prop < 4; ++prop)
      for (int leg = -1; leg < 3; ++leg) add(link_candidate(g, prop, leg));
  return t;
}

std::string number(double v, int digits) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", std::max(0, digits), v);
  return b;
}

}  // namespace

Candidate joint_stiffness_candidate(const std::string& name, int joint, std::vector<int> dofs, int leg, CandidateRole role) {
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
    c.element = jn + " " + kDof[dofs[0]];
    c.leg = leg;
  }
  c.apply = [joint, dofs, leg](const double* p, Effects& e) {
    for (int d : dofs) e.joint_scales.push_back({joint, d, leg, 1 / (1 + p[0])});
  };
  const std::string q = jn + " " + (dofs.size() == 2 ? std::string("tilt (rx and ry)") : std::string(kDof[dofs[0]])) +
                        " stiffness (" + leg_text(leg) + ")";
  c.state = [q, joint, dofs](const double* p, const double* s, const std::vector<bool>& b, const StatementContext& ctx) {
    const double k0 = ctx.joints[joint][dofs[0]];
    const std::string unit = dofs[0] < 3 ? "N/m" : "N m/rad";
    return std::vector<DeviceStatement>{stiffness_statement(q, k0, p[0], s[0], b[0], unit, ctx.thesis_joints ? "thesis" : "nominal")};
  };
  return c;
}

namespace {
// The soft edges of a flat prior: normal tails of this share of the range's width outside it.
constexpr double kPriorTail = 0.05;
double flat_with_tails(double u, double a, double b, double* curvature) {
  const double w = b - a, tau = kPriorTail * w, d = u < a ? a - u : u > b ? u - b : 0;
  if (curvature) *curvature = d > 0 ? 1 / (tau * tau) : 0;
  return -std::log(w + std::sqrt(2 * M_PI) * tau) - 0.5 * (d / tau) * (d / tau);
}
}  // namespace

double log_prior_density(const CandidateParam& q, double v, double* curvature) {
  double a = q.plausible_lower, b = q.plausible_upper;
  if (!(std::isfinite(a) && std::isfinite(b))) a = q.lower, b = q.upper;
  const bool normal = q.prior == CandidateParam::Prior::Normal || !(std::isfinite(a) && std::isfinite(b) && b > a);
  if (normal) {
    const double sd = q.prior == CandidateParam::Prior::Normal && q.prior_sd > 0 ? q.prior_sd : 10;
    if (curvature) *curvature = 1 / (sd * sd);
    return -0.5 * (v / sd) * (v / sd) - std::log(sd * std::sqrt(2 * M_PI));
  }
  if (q.prior == CandidateParam::Prior::LogStiffness) {
    // u = log(1 + p) flat over [log(1 + a), log(1 + b)]; p(v) = p_u(u) / (1 + v)
    const double x = std::max(v, -1 + 1e-9), u = std::log1p(x);
    double cu = 0;
    const double lu = flat_with_tails(u, std::log1p(a), std::log1p(b), &cu);
    // curvature -d2/dv2 [lu(u(v)) - log(1+v)] = (-lu'' + lu' - 1) / (1+v)^2; lu' = +-d/tau^2 in the tails, 0 inside
    const double la = std::log1p(a), lb = std::log1p(b), tau = kPriorTail * (lb - la);
    const double dlu = u < la ? (la - u) / (tau * tau) : u > lb ? -(u - lb) / (tau * tau) : 0;
    if (curvature) *curvature = std::max(0.0, (cu + dlu - 1) / ((1 + x) * (1 + x)));
    return lu - std::log1p(x);
  }
  return flat_with_tails(v, a, b, curvature);
}

std::string prior_text(const CandidateParam& q) {
  char b[160];
  double lo = q.plausible_lower, hi = q.plausible_upper;
  if (!(std::isfinite(lo) && std::isfinite(hi))) lo = q.lower, hi = q.upper;
  std::string what;
  if (q.prior == CandidateParam::Prior::Normal && q.prior_sd > 0) {
    std::snprintf(b, sizeof b, "normal, mean 0, sd %.3g %s", q.prior_sd, q.unit.c_str());
    what = b;
  } else if (!(std::isfinite(lo) && std::isfinite(hi) && hi > lo)) {
    std::snprintf(b, sizeof b, "normal, mean 0, sd 10 %s (no plausible range in the table)", q.unit.c_str());
    what = b;
  } else if (q.prior == CandidateParam::Prior::LogStiffness) {
    std::snprintf(b, sizeof b, "stiffness factor log-uniform over %.3g-%.3g x", 1 / (1 + hi), 1 / (1 + lo));
    what = b;
  } else {
    std::snprintf(b, sizeof b, "uniform over %.3g to %.3g %s", lo, hi, q.unit.c_str());
    what = b;
  }
  return q.prior_reason.empty() ? what : what + " (" + q.prior_reason + ")";
}

std::string DeviceStatement::text() const {
  std::string s = quantity + " ";
  if (at_bound || !std::isfinite(sigma) || sigma <= 0) {
    const int digits = value == 0 ? 2 : std::max(0, 2 - static_cast<int>(std::floor(std::log10(std::abs(value)))));
    s += number(value, digits) + " " + unit + (at_bound ? " (at its fit bound: no interior uncertainty)" : " (uncertainty not identifiable)");
  } else {
    const int digits = std::max(0, 1 - static_cast<int>(std::floor(std::log10(sigma))));  // two significant digits of sigma
    s += number(value, digits) + " \u00b1 " + number(sigma, digits) + " " + unit;
  }
  if (std::isfinite(nominal) && nominal != 0) {
    const double r = value / nominal;
    char b[96];
    std::snprintf(b, sizeof b, ", %.3g \u00d7 the %s value %.4g", r, nominal_source.c_str(), nominal);
    s += b;
  }
  return s;
}

int CandidateTable::find(const std::string& name) const {
  for (size_t i = 0; i < entries.size(); ++i)
    if (entries[i].name == name) return static_cast<int>(i);
  return -1;
}

int CandidateTable::add(Candidate c) {
  if (c.name.empty() || find(c.name) >= 0) throw std::invalid_argument("candidate '" + c.name + "' is unnamed or already in the table");
  if (!c.apply || !c.state || c.params.empty())
    throw std::invalid_argument("candidate '" + c.name + "' needs parameters, an apply and a state function");
  entries.push_back(std::move(c));
  return static_cast<int>(entries.size() - 1);
}

std::vector<int> CandidateTable::selection_pool() const {
  std::vector<int> v;
  for (size_t i = 0; i < entries.size(); ++i)
    if (entries[i].in_selection) v.push_back(static_cast<int>(i));
  return v;
}

std::vector<int> CandidateTable::elements() const {
  std::vector<int> v;
  for (size_t i = 0; i < entries.size(); ++i)
    if (!entries[i].element.empty()) v.push_back(static_cast<int>(i));
  return v;
}

const CandidateTable& candidate_library() {
  static const CandidateTable t = make_library();
  return t;
}

int find_candidate(const std::string& name) { return candidate_library().find(name); }

void check_candidate_set(const CandidateTable& table, const std::vector<int>& set, const char* where, bool allow_empty) {
  if (set.empty() && !allow_empty) throw std::invalid_argument(std::string(where) + ": the candidate list is empty");
  std::set<int> seen;
  for (int c : set) {
    if (c < 0 || c >= static_cast<int>(table.size()))
      throw std::invalid_argument(std::string(where) + ": candidate index " + std::to_string(c) + " is not in the library");
    if (!seen.insert(c).second)
      throw std::invalid_argument(std::string(where) + ": candidate " + table[c].name + " appears twice in the list");
  }
}

std::vector<int> parse_candidate_list(const CandidateTable& table, const std::string& list) {
  std::vector<int> out;
  std::string item;
  std::istringstream in(list);
  while (std::getline(in, item, ',')) {
    if (item.empty()) continue;
    const int c = table.find(item);
    if (c < 0) {
      std::string names;
      for (const auto& k : table.entries)
        if (k.in_selection) names += (names.empty() ? "" : ", ") + k.name;
      throw std::invalid_argument("unknown candidate '" + item + "' (known: " + names + ", and per-leg link elements such as l3_GJ_leg2)");
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace stiffscope::analysis
