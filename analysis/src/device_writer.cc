// analysis/device_writer.cc - the corrected model as a device file (device_writer.hpp).
#include "stiffscope/analysis/device_writer.hpp"
#include "stiffscope/analysis/effect.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <stdexcept>

namespace stiffscope::analysis {

bool device_file_can_hold(const Candidate& c) {
  Effects e;
  std::vector<double> p(c.params.size(), 0.5);  // a value that changes every kind of effect
  c.apply(p.data(), e);
  return device_file_can_hold(e);  // the registry's (effect.hpp)
}

CorrectedDevice corrected_device_file(const DeviceModel& m, const JointSet& nominal, const CandidateTable& table,
                                      const FitResult& fit, const std::string& program) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(m.source);
  } catch (const YAML::Exception&) {
    throw std::runtime_error(m.source + ": the device file cannot be read back to write the corrected model");
  }
  CorrectedDevice out;
  Effects e;
  int o = 0;
  for (int ci : fit.candidates) {
    const Candidate& c = table[ci];
    if (device_file_can_hold(c)) c.apply(fit.params.data() + o, e);
    else out.left_out.push_back(c.name);
    o += c.nparams();
  }
  JointSet j = scaled_joints(nominal, e, 0);
  double modulus = e.modulus_scale;
  if (e.compliance_scale != 1) {  // all springs softer by the same factor = compliance x factor (exact)
    for (auto& jj : j)
      for (int q = 0; q < 6; ++q)
        if (std::isfinite(jj[q]) && jj[q] > 0) jj[q] /= e.compliance_scale;
    modulus /= e.compliance_scale;
  }
  static const char* kDof[6] = {"tx", "ty", "tz", "rx", "ry", "rz"};
  YAML::Node set;
  for (int k = 0; k < kJointsPerLeg; ++k)
    for (int q = 0; q < 6; ++q) {
      const double v = j[k][q];
      const std::string jn = "j" + std::to_string(k + 1);
      if (std::isinf(v)) set[jn][kDof[q]] = "rigid";
      else if (v == 0) set[jn][kDof[q]] = "free";
      else set[jn][kDof[q]] = v;
    }
  root["joint_sets"]["identified"] = set;
  root["material"]["E"] = root["material"]["E"].as<double>() * modulus;
  root["material"]["G"] = root["material"]["G"].as<double>() * modulus;
  // link section scales shared by every leg: the section constants themselves
  const std::array<DeviceModel, 3> legs = leg_models(m, e);
  static const char* kKey[4] = {"A", "Iy", "Iz", "J"};
  for (const LinkScale& s : e.link_scales) {
    const Section& sec = legs[0].sections[s.link];
    const double v[4] = {sec.area_m2, sec.iy_m4, sec.iz_m4, sec.j_m4};
    const int q = static_cast<int>(s.property);
    root["sections"][link_name(static_cast<Link>(s.link))][kKey[q]] = v[q];
  }
  root["name"] = root["name"].as<std::string>() + " (corrected by " + program + ")";
  YAML::Emitter em;
  em.SetDoublePrecision(12);
  em << root;
  std::string head = "# Written by " + program + " from " + portable_path(m.source) +
                     ": joint set 'identified', the material and the sections carry the fitted shared joint / link /\n"
                     "# modulus / global-scale effects. Use: stiffscope predict --device THIS --joints identified\n";
  if (!out.left_out.empty()) {
    head += "# Not representable in a device file and left out:";
    for (const auto& n : out.left_out) head += " " + n;
    head += "\n";
  }
  out.yaml = head + em.c_str() + "\n";
  return out;
}

}  // namespace stiffscope::analysis
