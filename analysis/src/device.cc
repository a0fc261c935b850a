#include "stiffscope/analysis/device.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <stdexcept>

#include "stiffscope/core/text.hpp"
#include "stiffscope/core/yaml.hpp"

#ifndef STIFFSCOPE_SOURCE_DIR
#define STIFFSCOPE_SOURCE_DIR "."
#endif

namespace stiffscope::analysis {

namespace {

const char* kLinkNames[kLinksPerLeg] = {"Wb1", "Wb2", "l11", "l12", "l21", "l22",
                                        "l31", "l32", "l41", "l42", "l43", "l44"};

struct Reader {
  std::string file;
  [[noreturn]] void fail(const std::string& field, const std::string& why) const {
    // Field names may hold the file's own keys: shown without control characters and cut to a sane length.
    throw std::runtime_error(file + ": field " + core::quoted(field, 80) + " " + why);
  }
  YAML::Node child(const YAML::Node& n, const std::string& key, const std::string& field) const {
    if (!n.IsMap() || !n[key]) fail(field, "is missing");
    return n[key];
  }
  double number(const YAML::Node& n, const std::string& field) const {
    double v;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(field, "is not a number");
    }
    if (!std::isfinite(v)) fail(field, "is not a finite number");
    return v;
  }
  // A value with a plausible SI range; `hint` names the likely unit slip.
  double ranged(const YAML::Node& parent, const std::string& key, const std::string& field, double lo,
                double hi, const std::string& unit, const std::string& hint) const {
    double v = number(child(parent, key, field), field);
    if (!(v >= lo && v <= hi)) {
      fail(field, "= " + core::general(v) + " " + unit + " is outside the plausible range " + core::general(lo) + " to " +
                      core::general(hi) + " " + unit + " (" + hint + ")");
    }
    return v;
  }
};

double parse_joint_value(const Reader& r, const YAML::Node& n, const std::string& field) {
  if (n.IsScalar()) {
    const std::string s = n.Scalar();
    if (s == "rigid") return kRigid;
    if (s == "free") return kFree;
  }
  double v = r.number(n, field);
  if (!(v > 0)) r.fail(field, "must be a positive stiffness, 'rigid' or 'free'");
  return v;
}

}  // namespace

const char* link_name(Link l) { return kLinkNames[static_cast<int>(l)]; }

double DeviceModel::link3_length() const {
  return section(Link::l31).length_m + section(Link::l32).length_m;
}
double DeviceModel::link4_length() const {
  return section(Link::l41).length_m + section(Link::l42).length_m + section(Link::l43).length_m +
         section(Link::l44).length_m;
}

const std::array<JointStiffness, kJointsPerLeg>& DeviceModel::joint_set(const std::string& n) const {
  if (n == "rigid") return joints_rigid;
  auto it = joint_sets.find(n);
  if (it == joint_sets.end())
    throw std::runtime_error(source + ": no joint stiffness set '" + n + "' (field 'joint_sets')");
  return it->second;
}

std::string default_device_path() { return std::string(STIFFSCOPE_SOURCE_DIR) + "/config/hiphad.yaml"; }

DeviceModel device_from_yaml(const std::string& path, const YAML::Node& root);

DeviceModel load_device(const std::string& path) {
  const YAML::Node root = core::load_yaml_file(path, "device file");
  try {
    return device_from_yaml(path, root);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(core::yaml_value_error(path, e));
  }
}

// load_device's fields (yaml-cpp's exceptions are worded by load_device).
namespace {

// The geometry block: lengths in m with plausible ranges, angles in degrees.
void read_geometry(const Reader& r, const YAML::Node& root, DeviceModel& d) {
  const std::string mm_hint = "lengths are in metres, not mm";
  auto g = r.child(root, "geometry", "geometry");
  auto& G = d.geometry;
  G.crank_length_m = r.ranged(g, "crank_length", "geometry.crank_length", 1e-3, 1.0, "m", mm_hint);
  G.platform_offset_e_m = r.ranged(g, "E", "geometry.E", 0.0, 1.0, "m", mm_hint);
  G.pivot_separation_m = r.ranged(g, "pivot_separation", "geometry.pivot_separation", 1e-3, 1.0, "m", mm_hint);
  G.coupler_extension_m = r.ranged(g, "coupler_extension", "geometry.coupler_extension", 0.0, 1.0, "m", mm_hint);
  for (const char* key : {"S", "P"}) {
    auto n = r.child(g, key, std::string("geometry.") + key);
    if (!n.IsSequence() || n.size() != 3) r.fail(std::string("geometry.") + key, "must be a list of 3 lengths");
    for (int i = 0; i < 3; ++i) {
      const std::string f = std::string("geometry.") + key + "[" + std::to_string(i) + "]";
      double v = r.number(n[i], f);
      if (!(std::abs(v) <= 2.0)) r.fail(f, "= " + core::fixed(v, 6) + " m is implausible (" + mm_hint + ")");
      (key[0] == 'S' ? G.s_m : G.p_m)[i] = v;
    }
  }
  G.elbow_sign = g["elbow_sign"] ? g["elbow_sign"].as<int>() : 1;
  if (G.elbow_sign != 1 && G.elbow_sign != -1) r.fail("geometry.elbow_sign", "must be +1 or -1");
  G.crank_limit_rad =
      r.ranged(g, "crank_limit_deg", "geometry.crank_limit_deg", 1, 89.9, "deg", "degrees") * M_PI / 180;
  G.singularity_margin_rad = r.ranged(g, "singularity_margin_deg", "geometry.singularity_margin_deg", 0.01, 45,
                                      "deg", "degrees") * M_PI / 180;
  G.workspace_min_m = r.ranged(g, "workspace_min", "geometry.workspace_min", 0.0, 2.0, "m", mm_hint);
  G.workspace_max_m = r.ranged(g, "workspace_max", "geometry.workspace_max", 0.0, 2.0, "m", mm_hint);
  G.home_m = r.ranged(g, "home", "geometry.home", 0.0, 2.0, "m", mm_hint);
  if (!(G.workspace_min_m < G.home_m && G.home_m < G.workspace_max_m))
    r.fail("geometry.home", "must lie between workspace_min and workspace_max");
}

// The material block and the links' sections (with the optional shear coefficient), the sections' lengths checked
// against the geometry.
void read_material_and_sections(const Reader& r, const YAML::Node& root, DeviceModel& d) {
  const std::string mm_hint = "lengths are in metres, not mm";
  const auto& G = d.geometry;
  auto m = r.child(root, "material", "material");
  const std::string pa_hint = "moduli are in Pa; a value in MPa or GPa is a units slip";
  d.material.youngs_modulus_pa = r.ranged(m, "E", "material.E", 1e9, 1e12, "Pa", pa_hint);
  d.material.shear_modulus_pa = r.ranged(m, "G", "material.G", 1e8, 1e12, "Pa", pa_hint);
  d.material.density_kg_m3 = r.ranged(m, "density", "material.density", 100, 30000, "kg/m^3", "SI units");
  auto secs = r.child(root, "sections", "sections");
  for (int i = 0; i < kLinksPerLeg; ++i) {
    const std::string n = kLinkNames[i], f = "sections." + n;
    auto s = r.child(secs, n, f);
    Section& S = d.sections[i];
    S.length_m = r.ranged(s, "L", f + ".L", 1e-4, 2.0, "m", mm_hint);
    S.area_m2 = r.ranged(s, "A", f + ".A", 1e-8, 1e-2, "m^2", "areas are in m^2, not mm^2");
    S.iy_m4 = r.ranged(s, "Iy", f + ".Iy", 1e-15, 1e-4, "m^4", "second moments are in m^4, not mm^4");
    S.iz_m4 = r.ranged(s, "Iz", f + ".Iz", 1e-15, 1e-4, "m^4", "second moments are in m^4, not mm^4");
    S.j_m4 = r.ranged(s, "J", f + ".J", 1e-15, 1e-4, "m^4", "torsion constants are in m^4, not mm^4");
  }
  // Optional: the shear coefficient kappa of every section (A_s = kappa A, Timoshenko links); absent or 0: none.
  if (root["shear_coefficient"]) {
    const double kappa = r.ranged(root, "shear_coefficient", "shear_coefficient", 0.0, 1.0, "1",
                                  "a dimensionless factor of the area (5/6 for a solid rectangle)");
    for (Section& S : d.sections) S.shear_area_m2 = kappa * S.area_m2;
  }
  // The crank length in the geometry is the section length of l11 (both are the thesis's 65 mm).
  if (std::abs(d.section(Link::l11).length_m - G.crank_length_m) > 1e-9 ||
      std::abs(d.section(Link::l12).length_m - G.crank_length_m) > 1e-9)
    r.fail("sections.l11.L", "must equal geometry.crank_length (the parallelogram cranks are the driving link)");
  if (std::abs(d.section(Link::l21).length_m - G.pivot_separation_m) > 1e-9)
    r.fail("sections.l21.L", "must equal geometry.pivot_separation (the coupler of a parallelogram)");
  if (std::abs(d.section(Link::l22).length_m - G.coupler_extension_m) > 1e-9)
    r.fail("sections.l22.L", "must equal geometry.coupler_extension");
}

// Joints: rigid everywhere, passive about the axis except the braked actuator j1; then the file's joint sets.
void read_joint_sets(const Reader& r, const YAML::Node& root, DeviceModel& d) {
  for (int j = 0; j < kJointsPerLeg; ++j) {
    JointStiffness k = JointStiffness::Constant(kRigid);
    k[5] = (j == 0) ? kRigid : kFree;
    d.joints_rigid[j] = k;
  }
  if (auto sets = root["joint_sets"]) {
    if (!sets.IsMap()) r.fail("joint_sets", "must be a mapping of set names");
    static const char* comp[6] = {"tx", "ty", "tz", "rx", "ry", "rz"};
    for (auto it = sets.begin(); it != sets.end(); ++it) {
      const std::string set = it->first.as<std::string>();
      if (set == "rigid") r.fail("joint_sets.rigid", "is reserved for the links-only model");
      auto joints = d.joints_rigid;
      if (!it->second.IsMap() && !it->second.IsNull()) r.fail("joint_sets." + set, "must be a mapping j1..j7");
      for (auto jt = it->second.begin(); it->second.IsMap() && jt != it->second.end(); ++jt) {
        const std::string jn = jt->first.as<std::string>();
        const std::string f = "joint_sets." + set + "." + jn;
        int idx = (jn.size() == 2 && jn[0] == 'j') ? jn[1] - '1' : -1;
        if (idx < 0 || idx >= kJointsPerLeg) r.fail(f, "is not a joint name j1..j7");
        if (!jt->second.IsMap()) r.fail(f, "must map components tx..rz to stiffness values");
        for (auto ct = jt->second.begin(); ct != jt->second.end(); ++ct) {
          const std::string cn = ct->first.as<std::string>();
          int c = -1;
          for (int q = 0; q < 6; ++q)
            if (cn == comp[q]) c = q;
          if (c < 0) r.fail(f + "." + cn, "is not one of tx, ty, tz, rx, ry, rz");
          joints[idx][c] = parse_joint_value(r, ct->second, f + "." + cn);
        }
      }
      d.joint_sets[set] = joints;
    }
  }
}

}  // namespace

DeviceModel device_from_yaml(const std::string& path, const YAML::Node& root) {
  Reader r{path};
  if (!root.IsMap()) throw std::runtime_error(path + ": the device file is not a YAML mapping");
  DeviceModel d;
  d.source = path;
  d.name = root["name"] ? root["name"].as<std::string>() : "device";
  read_geometry(r, root, d);
  read_material_and_sections(r, root, d);
  read_joint_sets(r, root, d);
  if (auto grav = root["gravity"]) {
    if (!grav.IsSequence() || grav.size() != 3) r.fail("gravity", "must be a list of 3 accelerations in m/s^2");
    for (int i = 0; i < 3; ++i) d.gravity_m_s2[i] = r.number(grav[i], "gravity");
    if (d.gravity_m_s2.norm() > 20) r.fail("gravity", "is not a plausible acceleration in m/s^2");
  }
  if (root["platform_mass"])
    d.platform_mass_kg = r.ranged(root, "platform_mass", "platform_mass", 0, 50, "kg", "mass in kg");
  if (root["load"] && root["load"]["force_n"])
    d.default_force_n = r.ranged(root["load"], "force_n", "load.force_n", 1e-6, 1e4, "N", "force in newtons");
  return d;
}

}  // namespace stiffscope::analysis
