// compensation/contact_scenario.cc - see contact_scenario.hpp.
#include "stiffscope/compensation/contact_scenario.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace stiffscope::compensation {

namespace an = analysis;

void ContactScenarioOptions::check() const {
  if (paths < 1 || paths > 100000) throw std::invalid_argument("ContactScenarioOptions::paths must be 1 to 100000");
  if (samples_per_path < 2 || samples_per_path > 1000000)
    throw std::invalid_argument("ContactScenarioOptions::samples_per_path must be 2 to 1000000");
  if (!(std::isfinite(wall_stiffness_n_per_m) && wall_stiffness_n_per_m > 0))
    throw std::invalid_argument("ContactScenarioOptions::wall_stiffness_n_per_m must be a finite stiffness above 0 N/m");
  if (!(std::isfinite(min_depth_m) && std::isfinite(max_depth_m) && min_depth_m >= 0 && max_depth_m > min_depth_m &&
        max_depth_m < 0.05))
    throw std::invalid_argument("ContactScenarioOptions::min_depth_m and max_depth_m must satisfy 0 <= min < max < 0.05 m");
  if (!(std::isfinite(contact_force_n) && contact_force_n >= 0))
    throw std::invalid_argument("ContactScenarioOptions::contact_force_n must be a finite force of at least 0 N");
}

// Random straight paths with a wiggle through the box (5 mm inside its faces); a wall per path with a random normal,
// placed so that the path's deepest point is min_depth..max_depth inside it.
std::vector<ContactSample> contact_scenario(const an::DeviceModel& m, const ContactScenarioOptions& o) {
  o.check();
  const auto& g = m.geometry;
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> pos(g.workspace_min_m + 0.005, g.workspace_max_m - 0.005),
      depth(o.min_depth_m, o.max_depth_m);
  std::normal_distribution<double> nd(0, 1);
  std::vector<ContactSample> out;
  const int n = o.samples_per_path;
  for (int p = 0; p < o.paths; ++p) {
    const Vec3 a(pos(rng), pos(rng), pos(rng)), b(pos(rng), pos(rng), pos(rng));
    const Vec3 normal = Vec3(nd(rng), nd(rng), nd(rng)).normalized(), wig = Vec3(nd(rng), nd(rng), nd(rng)) * 2e-3;
    std::vector<Vec3> x(static_cast<std::size_t>(n));
    double deepest = -1e9;
    for (int i = 0; i < n; ++i) {
      const double s = i / (n - 1.0);
      x[i] = a + s * (b - a) + std::sin(6.283 * 3 * s) * wig;
      deepest = std::max(deepest, x[i].dot(normal));
    }
    const double wall = deepest - depth(rng);
    for (const Vec3& w : x) {
      ContactSample smp;
      smp.path = p;
      smp.node_m = w.cwiseMax(g.workspace_min_m).cwiseMin(g.workspace_max_m);
      for (int i = 0; i < 3; ++i)
        smp.crank_rad[i] = std::asin((smp.node_m[i] + g.platform_offset_e_m - g.s_m[i]) / g.crank_length_m);  // eq 3.1
      smp.load_n = o.wall_stiffness_n_per_m * std::max(0.0, smp.node_m.dot(normal) - wall) * normal;
      if (smp.load_n.norm() > o.contact_force_n) out.push_back(smp);  // the wall's force is what deforms the device
    }
  }
  return out;
}

TwinTruth::TwinTruth(an::ModelKind kind, const an::DeviceModel& nominal, const an::JointSet& joint_set, const an::Effects& e)
    : model(kind), device(an::apply_modulus(nominal, e.modulus_scale)), joints(joint_set), effects(e) {}

std::vector<Vec3> TwinTruth::translations_m(const std::vector<ContactSample>& samples) const {
  std::vector<Vec3> t;
  t.reserve(samples.size());
  for (const ContactSample& s : samples)
    t.push_back(an::twin_wrist_motion(model, device, joints, effects, s.node_m, s.load_n).physical.head<3>());
  return t;
}

AxisError axis_error(const std::vector<Vec3>& error_m) {
  AxisError s;
  if (error_m.empty()) return s;
  for (const Vec3& e : error_m) {
    s.rms_um += (e * 1e6).cwiseAbs2();
    s.max_um = s.max_um.cwiseMax((e * 1e6).cwiseAbs());
  }
  s.rms_um = (s.rms_um / static_cast<double>(error_m.size())).cwiseSqrt();
  return s;
}

ContactResult tracking_error(const Compensator& c, const std::vector<ContactSample>& samples, const std::vector<Vec3>& truth,
                             bool use_map) {
  if (truth.size() != samples.size())
    throw std::invalid_argument("tracking_error: the truth has " + std::to_string(truth.size()) + " translations for " +
                                std::to_string(samples.size()) + " samples");
  ContactResult r;
  r.samples = samples.size();
  r.uncompensated = axis_error(truth);
  std::vector<Vec3> err;
  err.reserve(samples.size());
  std::vector<int> per_path;  // the plotted path: the one longest in contact
  for (const ContactSample& s : samples) {
    if (s.path >= static_cast<int>(per_path.size())) per_path.resize(static_cast<std::size_t>(s.path) + 1, 0);
    ++per_path[static_cast<std::size_t>(s.path)];
  }
  r.plotted_path = static_cast<int>(std::max_element(per_path.begin(), per_path.end()) - per_path.begin());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    Vec6 w = Vec6::Zero();
    w.head<3>() = samples[i].load_n;
    r.max_force_n = std::max(r.max_force_n, samples[i].load_n.norm());
    const Compensation k = use_map ? c.compensate_map(samples[i].crank_rad, w) : c.compensate_exact(samples[i].crank_rad, w);
    if (k.flags & (kUnreachable | kInvalidInput | kOutsideMap)) ++r.flagged;
    // Where the handle is (the commanded node plus the twin's motion) minus where the compensator says it is.
    err.push_back((samples[i].node_m + truth[i]) - k.corrected_wrist_m);
    if (samples[i].path == r.plotted_path) {
      r.path_before_um.push_back(truth[i].norm() * 1e6);
      r.path_after_um.push_back(err.back().norm() * 1e6);
    }
  }
  r.compensated = axis_error(err);
  return r;
}

ContactResult run_contact_scenario(const Compensator& c, const TwinTruth& twin, const ContactScenarioOptions& o, bool use_map) {
  const std::vector<ContactSample> samples = contact_scenario(twin.device, o);
  return tracking_error(c, samples, twin.translations_m(samples), use_map);
}

std::vector<ContactResult> compare_on_contact_scenario(const TwinTruth& twin, const std::vector<const Compensator*>& compensators,
                                                       const ContactScenarioOptions& o) {
  const std::vector<ContactSample> samples = contact_scenario(twin.device, o);
  const std::vector<Vec3> truth = twin.translations_m(samples);
  std::vector<ContactResult> r;
  for (const Compensator* c : compensators) r.push_back(tracking_error(*c, samples, truth));
  return r;
}

Vec3 fitted_clearance_m(const an::CandidateTable& table, const an::FitResult& fit) {
  an::Effects fitted;
  int o = 0;
  for (int ci : fit.candidates) {
    const an::Candidate& cand = table[ci];
    if (cand.name == "clearance") cand.apply(fit.params.data() + o, fitted);
    o += cand.nparams();
  }
  return fitted.clearance_m;
}

}  // namespace stiffscope::compensation
