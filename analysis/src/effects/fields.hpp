// analysis/src/effects/fields.hpp - private: what the effect files share: reading an effects file's fields (every
// refusal one sentence naming the file and field) and building their candidates (parameters, priors, statements).
#pragma once
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "stiffscope/analysis/candidates.hpp"
#include "stiffscope/analysis/effect.hpp"

namespace stiffscope::analysis::effects {

inline const char* kDofName[6] = {"tx", "ty", "tz", "rx", "ry", "rz"};
inline const char* kAxisName[3] = {"u1", "u2", "u3"};

[[noreturn]] inline void refuse(const std::string& path, const std::string& field, const std::string& why) {
  throw std::runtime_error(path + ": field '" + field + "' " + why);
}

inline Vec3 vec3(const YAML::Node& n, const std::string& path, const std::string& field) {
  try {
    const auto v = n.as<std::vector<double>>();
    if (v.size() != 3) refuse(path, field, "needs three numbers");
    Vec3 r(v[0], v[1], v[2]);
    if (!r.allFinite()) refuse(path, field, "holds a non-finite number");
    return r;
  } catch (const YAML::Exception&) {
    refuse(path, field, "must be a list of three numbers");
  }
}

inline double scalar(const YAML::Node& n, const std::string& path, const std::string& field) {
  try {
    const double v = n.as<double>();
    if (!std::isfinite(v)) refuse(path, field, "is not finite");
    return v;
  } catch (const YAML::Exception&) {
    refuse(path, field, "must be a number");
  }
}

inline void need_list(const YAML::Node& v, const std::string& path, const std::string& field) {
  if (!v.IsSequence()) refuse(path, field, "must be a list");
}

// joint: j1..j7, dof: tx..rz, leg: 1..3 (omitted = all) of one entry of a joint list `field`.
inline void joint_dof_leg(const YAML::Node& js, const std::string& path, const std::string& field, int& joint, int& dof, int& leg) {
  const std::string j = js["joint"] ? js["joint"].as<std::string>() : "";
  if (j.size() != 2 || j[0] != 'j' || j[1] < '1' || j[1] > '7') refuse(path, field + ".joint", "must be j1..j7");
  joint = j[1] - '1';
  const std::string d = js["dof"] ? js["dof"].as<std::string>() : "";
  dof = -1;
  for (int q = 0; q < 6; ++q)
    if (d == kDofName[q]) dof = q;
  if (dof < 0) refuse(path, field + ".dof", "must be one of tx ty tz rx ry rz");
  leg = js["leg"] ? js["leg"].as<int>() - 1 : -1;
  if (leg < -1 || leg > 2) refuse(path, field + ".leg", "must be 1, 2 or 3");
}

// ---- candidates ----
inline std::string leg_text(int leg) { return leg < 0 ? "all legs" : "leg " + std::to_string(leg + 1); }
inline std::string leg_suffix(int leg) { return leg < 0 ? "_all" : "_leg" + std::to_string(leg + 1); }
inline std::string dofs_text(const std::vector<int>& dofs) {
  std::string s;
  for (int d : dofs) s += (s.empty() ? "" : "+") + std::string(kDofName[d]);
  return s;
}

// A parameter p of a relative compliance increase (stiffness x 1/(1+p)): fit bound p >= -0.9 (ten times stiffer);
// plausible stiffness factors f = 1/(1+p) in [lo, hi] <=> p in [1/hi - 1, 1/lo - 1], log-uniform.
inline CandidateParam compliance_increase(double plausible_factor_lo, double plausible_factor_hi, const std::string& reason) {
  CandidateParam q{"p", "1", 1, -0.9, kUnbounded, 1 / plausible_factor_hi - 1, 1 / plausible_factor_lo - 1};
  q.prior = CandidateParam::Prior::LogStiffness;
  q.prior_reason = reason;
  return q;
}

// Three parameters of one kind along u1, u2, u3.
inline std::vector<CandidateParam> three(const std::string& stem, const std::string& unit, double si, double lo, double hi,
                                         double plo = -kUnbounded, double phi = kUnbounded) {
  std::vector<CandidateParam> v;
  for (int a = 0; a < 3; ++a) v.push_back({stem + std::to_string(a + 1), unit, si, lo, hi, plo, phi});
  return v;
}

// Statements of three per-axis parameters: value = p x per_unit in `unit`.
inline auto per_axis(const std::string& what, const std::string& unit, double per_unit) {
  return [what, unit, per_unit](const double* p, const double* s, const std::vector<bool>& b, const StatementContext&) {
    std::vector<DeviceStatement> v;
    for (int a = 0; a < 3; ++a) {
      DeviceStatement x;
      x.quantity = what + " along " + kAxisName[a];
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
inline auto scalar_statement(const std::string& what, const std::string& unit, double per_unit) {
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
inline DeviceStatement stiffness_statement(const std::string& quantity, double k0, double p, double sp, bool at_bound,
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

// The shipped effects (one file each), in the order registry.cc lists them.
std::shared_ptr<const EffectType> joint_stiffness_effect();
std::shared_ptr<const EffectType> modulus_effect();
std::shared_ptr<const EffectType> compliance_scale_effect();
std::shared_ptr<const EffectType> camera_scale_effect();
std::shared_ptr<const EffectType> camera_rotation_effect();
std::shared_ptr<const EffectType> base_translation_effect();
std::shared_ptr<const EffectType> load_tilt_effect();
std::shared_ptr<const EffectType> clearance_effect();
std::shared_ptr<const EffectType> encoder_effect();
std::shared_ptr<const EffectType> joint_gaps_effect();
std::shared_ptr<const EffectType> drift_effect();
std::shared_ptr<const EffectType> joint_slopes_effect();
std::shared_ptr<const EffectType> load_offset_effect();
std::shared_ptr<const EffectType> base_rotation_effect();
std::shared_ptr<const EffectType> friction_effect();
std::shared_ptr<const EffectType> link_stiffness_effect();
std::shared_ptr<const EffectType> gravity_preload_effect();
std::shared_ptr<const EffectType> measurement_noise_effect();

}  // namespace stiffscope::analysis::effects
