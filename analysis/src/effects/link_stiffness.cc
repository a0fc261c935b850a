// The effect link_stiffness (EFFECTS.md): one section property (EA, EI_y, EI_z, GJ) of a link of one leg or all legs
// multiplied by a factor; the diagnosis's element candidates.
#include "fields.hpp"

namespace stiffscope::analysis::effects {
namespace {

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

LinkScale link_scale(const YAML::Node& ls, const std::string& path) {
  LinkScale x;
  const std::string ln = ls["link"] ? ls["link"].as<std::string>() : "";
  x.link = -1;
  for (int l = 0; l < kLinksPerLeg; ++l)
    if (ln == link_name(static_cast<Link>(l))) x.link = l;
  if (x.link < 0) refuse(path, "link_stiffness.link", "must be a link name (Wb1, Wb2, l11, ... l44)");
  const std::string pr = ls["property"] ? ls["property"].as<std::string>() : "";
  int q = -1;
  for (int i = 0; i < 4; ++i)
    if (pr == kProperty[i]) q = i;
  if (q < 0) refuse(path, "link_stiffness.property", "must be EA, EIy, EIz or GJ");
  x.property = static_cast<SectionProperty>(q);
  x.leg = ls["leg"] ? ls["leg"].as<int>() - 1 : -1;
  if (x.leg < -1 || x.leg > 2) refuse(path, "link_stiffness.leg", "must be 1, 2 or 3");
  x.scale = scalar(ls["scale"], path, "link_stiffness.scale");
  if (!(x.scale > 0.01 && x.scale < 100)) refuse(path, "link_stiffness.scale", "must be within 0.01-100");
  return x;
}

class LinkStiffness final : public EffectType {
 public:
  std::string name() const override { return "link_stiffness"; }
  std::vector<std::string> yaml_keys() const override { return {"link_stiffness"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    need_list(v, path, k);
    for (const auto& ls : v) e.link_scales.push_back(link_scale(ls, path));
  }
  bool active(const Effects& e) const override { return !e.link_scales.empty(); }
  // A device file holds one section per link for all legs.
  bool device_file_can_hold(const Effects& e) const override {
    for (const LinkScale& s : e.link_scales)
      if (s.leg >= 0) return false;
    return true;
  }
  // Each link's axial, bending (each axis) and torsion stiffness, for all legs and per leg.
  void add_candidates(CandidateTable& t) const override {
    for (const LinkGroup& g : link_groups())
      for (int prop = 0; prop < 4; ++prop)
        for (int leg = -1; leg < 3; ++leg) t.add(link_candidate(g, prop, leg));
  }
};

}  // namespace

std::shared_ptr<const EffectType> link_stiffness_effect() { return std::make_shared<LinkStiffness>(); }

}  // namespace stiffscope::analysis::effects
