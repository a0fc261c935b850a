// A test-only effect, written as a new effect is (analysis/effect.hpp): a compliant hook under the platform that turns
// a vertical load into a sideways displacement, dx = k F_z along u1 (nothing in the shipped library has this shape:
// the base spring is diagonal there). Its effects-file field, its range check, its state, its physics (a capture
// hook), whether a device file can hold it (no: it is not a joint or link of the device file) and its candidate.
// A program adds it with one line: stiffscope::analysis::register_effect(stiffscope_test::hook_hinge_effect());
#pragma once
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "stiffscope/analysis/candidates.hpp"
#include "stiffscope/analysis/effect.hpp"

namespace stiffscope_test {

class HookHinge final : public stiffscope::analysis::EffectType {
 public:
  using Effects = stiffscope::analysis::Effects;
  std::string name() const override { return "hook_hinge"; }
  std::vector<std::string> yaml_keys() const override { return {"hook_hinge_um_per_n"}; }
  void parse(const std::string& k, const YAML::Node& v, const std::string& path, Effects& e) const override {
    const double x = v.as<double>();
    if (!(std::isfinite(x) && std::abs(x) <= 1000)) throw std::runtime_error(path + ": field '" + k + "' must be within -1000..1000 um/N");
    e.extra["hook_hinge"] = {x * 1e-6};
  }
  bool active(const Effects& e) const override {
    const auto it = e.extra.find("hook_hinge");
    return it != e.extra.end() && it->second.at(0) != 0;
  }
  void add_candidates(stiffscope::analysis::CandidateTable& t) const override {
    using namespace stiffscope::analysis;
    Candidate c;
    c.name = "hook_hinge";
    c.meaning = "a compliant hook under the platform turns vertical loads into a sideways displacement";
    c.location = "load hook (u1 per u3 load)";
    c.effect = "hook_hinge_um_per_n";
    c.drives = "hook_hinge: dx = k F_z";
    c.params = {{"k", "um/N", 1e-6, -kUnbounded, kUnbounded, -100, 100}};
    c.separation = "add u3 loads of both signs";
    c.apply = [](const double* p, Effects& e) {
      std::vector<double>& k = e.extra["hook_hinge"];
      k.resize(1);
      k[0] += p[0] * 1e-6;
    };
    c.state = [](const double* p, const double* s, const std::vector<bool>& b, const StatementContext&) {
      return std::vector<DeviceStatement>{{"hook coupling", p[0], s[0], "um/N", std::nan(""), "", b[0]}};
    };
    t.add(c);
  }
  bool has_capture_hooks() const override { return true; }
  void add_physical(const stiffscope::analysis::CaptureContext& c, const Effects& e, stiffscope::analysis::Vec6& twist) const override {
    twist[0] += e.extra.at("hook_hinge")[0] * c.nominal_load_n.z();
  }
};

inline std::shared_ptr<const stiffscope::analysis::EffectType> hook_hinge_effect() { return std::make_shared<HookHinge>(); }

}  // namespace stiffscope_test
