// analysis/diagnosis/design.cc - stage 8: design help (diagnosis/design.hpp).
#include "stiffscope/analysis/diagnosis/design.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

#include "stiffscope/analysis/kinematics.hpp"

namespace stiffscope::analysis {
namespace {

std::string opposite(const std::string& dir) { return (dir[0] == '+' ? "-" : "+") + dir.substr(1); }

bool same_item(const Measurement& a, const PlannedMeasurement& b) {
  return (a.node_m - b.node_m).norm() < 1e-9 && a.direction == b.direction && std::abs(a.load_level_n - b.load_level_n) < 1e-9 &&
         a.repetition == b.repetition;
}

// The campaign with `extra` appended (captured after it, on the nominal model, isotropic sigma); items it already
// holds are skipped.
Campaign augmented(const CampaignModel& base, const std::vector<PlannedMeasurement>& extra, double sigma, int* added) {
  const DiagnosisContext& ctx = base.context();
  Campaign c = base.campaign();
  Plan p;
  p.timed = c.has_time();
  for (const PlannedMeasurement& x : extra) {
    bool dup = false;
    for (const Measurement& m : c.measurements) dup = dup || same_item(m, x);
    for (const PlannedMeasurement& y : p.items)
      dup = dup || ((y.node_m - x.node_m).norm() < 1e-9 && y.direction == x.direction && std::abs(y.load_level_n - x.load_level_n) < 1e-9 &&
                    y.repetition == x.repetition);
    if (!dup) p.items.push_back(x);
  }
  *added = static_cast<int>(p.items.size());
  if (p.items.empty()) return c;
  number_captures(p);
  int next = 0;
  double t0 = 0;
  for (const Measurement& m : c.measurements) {
    next = std::max(next, m.capture_index + 1);
    if (std::isfinite(m.time_s)) t0 = std::max(t0, m.time_s + p.capture_interval_s);
  }
  for (PlannedMeasurement& x : p.items) {
    x.capture_index += next;
    x.reference_capture += next;
    if (p.timed) x.time_s += t0, x.reference_time_s += t0;
  }
  for (const auto& x : p.items)
    if (std::find(p.directions.begin(), p.directions.end(), x.direction) == p.directions.end()) p.directions.push_back(x.direction);
  Effects none;
  none.noise_sigma_m = sigma;
  const Campaign sim = simulate(ctx.kind, *ctx.device, ctx.joints, none, p, 1);
  for (const Measurement& m : sim.measurements) c.measurements.push_back(m);
  return c;
}

// Curvature: node/axis series and how many can fit a curvature term.
std::pair<int, int> curvature_series(const Campaign& c) {
  std::map<std::tuple<long, long, long, int>, std::pair<std::set<long>, std::set<long>>> lv;
  for (const Measurement& x : c.measurements) {
    const auto [axis, sign] = parse_direction(x.direction);
    auto& s = lv[{std::lround(x.node_m.x() * 1e6), std::lround(x.node_m.y() * 1e6), std::lround(x.node_m.z() * 1e6), axis}];
    (sign > 0 ? s.first : s.second).insert(std::lround(x.load_level_n * 1e4));
  }
  int series = 0, curv = 0;
  for (const auto& [k, s] : lv) {
    ++series;
    curv += s.first.size() >= 3 || s.second.size() >= 3;  // an odd curvature (F |F|) needs three levels on one side
  }
  return {series, curv};
}

// The principal cosine of the load-curvature probe - a contact at the wrist that stiffens with load, d ~ F^(2/3)
// along the load - with what absorbs it (whatever of compliance_scale, base_compliance, clearance the table holds).
double curvature_cosine(const CampaignModel& model) {
  const CandidateTable& t = model.table();
  double top = 0;
  for (const Measurement& x : model.measurements()) top = std::max(top, x.load_level_n);
  std::vector<Vec3> probe(model.size());
  for (size_t i = 0; i < model.size(); ++i) {
    const Vec3& f = model.measurements()[i].load_n;
    probe[i] = 1e-5 * f / f.norm() * std::pow(f.norm() / top, 2.0 / 3.0);
  }
  const Eigen::VectorXd p = model.whiten(probe);
  std::vector<Eigen::MatrixXd> cols;
  int k = 0;
  for (int c = 0; c < static_cast<int>(t.size()); ++c) {
    if (!t[c].mimics_load_curvature) continue;
    cols.push_back(model.extension_jacobian({}, {}, c));
    k += static_cast<int>(cols.back().cols());
  }
  if (k == 0) return 0;
  Eigen::MatrixXd a(p.size(), k);
  int o = 0;
  for (const auto& m : cols) a.middleCols(o, m.cols()) = m, o += static_cast<int>(m.cols());
  return principal_cosine(Eigen::MatrixXd(p), a);
}

// If account a were true, the chi2 that account b leaves on `m` fitted to a's predictions: one Gauss-Newton step from
// b's own fit (b's sensitivities on m at its parameters).
double one_way_separation(const CampaignModel& m, const Account& a, const Account& b) {
  const std::vector<Vec3> pa = m.predict(a.fit.candidates, a.fit.params.data());
  const std::vector<Vec3> pb = m.predict(b.fit.candidates, b.fit.params.data());
  std::vector<Vec3> diff(pa.size());
  for (size_t i = 0; i < pa.size(); ++i) diff[i] = pa[i] - pb[i];
  const Eigen::VectorXd r = m.whiten(diff);
  if (b.fit.params.empty()) return r.squaredNorm();
  const Eigen::MatrixXd j = m.jacobian(b.fit.candidates, b.fit.params);
  const Eigen::VectorXd step = j.colPivHouseholderQr().solve(r);
  return (r - j * step).squaredNorm();
}

// The larger of the two ways (an account nested in the other fits the other's predictions only one way round).
double account_separation(const CampaignModel& m, const Account& a, const Account& b) {
  return std::max(one_way_separation(m, a, b), one_way_separation(m, b, a));
}

using Additions = std::vector<std::pair<DesignAddition, std::vector<PlannedMeasurement>>>;

// The node of the campaign nearest the mean of its nodes.
Vec3 centre_node(const std::vector<Vec3>& nodes) {
  Vec3 mean = Vec3::Zero();
  for (const Vec3& n : nodes) mean += n;
  mean /= static_cast<double>(nodes.size());
  Vec3 centre = nodes[0];
  for (const Vec3& n : nodes)
    if ((n - mean).norm() < (centre - mean).norm()) centre = n;
  return centre;
}

// More nodes: the midpoints between the campaign's distinct coordinates (cell centres of a grid), reachable ones only,
// each with every planned direction at the largest load.
std::vector<PlannedMeasurement> cell_centre_items(const CampaignModel& model, const std::vector<std::string>& directions,
                                                  double top) {
  std::array<std::set<long>, 3> coord;
  for (const Vec3& n : model.nodes())
    for (int a = 0; a < 3; ++a) coord[a].insert(std::lround(n[a] * 1e6));
  std::array<std::vector<double>, 3> mid;
  for (int a = 0; a < 3; ++a)
    for (auto it = coord[a].begin(); it != coord[a].end() && std::next(it) != coord[a].end(); ++it)
      mid[a].push_back(0.5 * (*it + *std::next(it)) * 1e-6);
  std::vector<PlannedMeasurement> v;
  for (double x : mid[0])
    for (double y : mid[1])
      for (double z : mid[2]) {
        const Vec3 n(x, y, z);
        try {
          inverse_kinematics(*model.context().device, n);
        } catch (const std::exception&) {
          continue;
        }
        for (const auto& d : directions) v.push_back({n, d, top, 0, 0});
      }
  return v;
}

// The candidate additions, each built from the campaign's own nodes, directions and levels.
Additions candidate_additions(const CampaignModel& model) {
  const Campaign& camp = model.campaign();
  double top = 0;
  for (const auto& x : camp.measurements) top = std::max(top, x.load_level_n);
  const Vec3 centre = centre_node(model.nodes());
  std::vector<std::string> directions;
  for (const auto& x : camp.measurements)
    if (std::find(directions.begin(), directions.end(), x.direction) == directions.end()) directions.push_back(x.direction);
  std::vector<size_t> order = capture_order(camp);
  auto item = [](const Measurement& x) { return PlannedMeasurement{x.node_m, x.direction, x.load_level_n, x.repetition, 0}; };
  auto where = [&](bool centre_only) {
    std::vector<const Measurement*> v;
    for (size_t i : order)
      if (!centre_only || (camp.measurements[i].node_m - centre).norm() < 1e-9) v.push_back(&camp.measurements[i]);
    return v;
  };
  auto flipped = [&](bool centre_only) {
    std::vector<PlannedMeasurement> v;
    for (const Measurement* x : where(centre_only)) v.push_back({x->node_m, opposite(x->direction), x->load_level_n, x->repetition, 0});
    return v;
  };
  auto levels = [&](bool centre_only, std::vector<double> fractions) {
    std::vector<PlannedMeasurement> v;
    for (const Measurement* x : where(centre_only))
      for (double f : fractions) v.push_back({x->node_m, x->direction, f * top, x->repetition, 0});
    return v;
  };
  Additions cands;
  cands.push_back({{"opposite_sign_centre", "the opposite load sign of every measurement at the centre node", 0}, flipped(true)});
  cands.push_back({{"second_level_centre", "a second load level (half the largest) for every measurement at the centre node", 0},
                   levels(true, {0.5})});
  cands.push_back({{"third_level_centre",
                    "two more load levels (a third and two thirds of the largest) for every measurement at the centre node", 0},
                   levels(true, {1.0 / 3, 2.0 / 3})});
  cands.push_back({{"opposite_sign_all", "the opposite load sign of every measurement", 0}, flipped(false)});
  cands.push_back({{"second_level_all", "a second load level (half the largest) for every measurement", 0}, levels(false, {0.5})});
  cands.push_back({{"third_level_all", "two more load levels (a third and two thirds of the largest) for every measurement", 0},
                   levels(false, {1.0 / 3, 2.0 / 3})});
  cands.push_back({{"more_nodes", "the cell-centre nodes between the plan's nodes, each with every planned direction at the largest load", 0},
                   cell_centre_items(model, directions, top)});
  {
    std::vector<PlannedMeasurement> v;
    int rep = 0;
    for (const auto& x : camp.measurements) rep = std::max(rep, x.repetition + 1);
    for (auto it = order.rbegin(); it != order.rend(); ++it) {
      PlannedMeasurement p = item(camp.measurements[*it]);
      p.repetition = rep;
      v.push_back(p);
    }
    cands.push_back({{"reversed_repeat", "a second pass over every measurement in reversed capture order", 0}, v});
  }
  {
    std::vector<PlannedMeasurement> v = flipped(false), h = levels(false, {0.5});
    v.insert(v.end(), h.begin(), h.end());
    for (const auto& x : h) v.push_back({x.node_m, opposite(x.direction), x.load_level_n, x.repetition, 0});
    cands.push_back({{"both_signs_two_levels_all", "both load signs and a second load level (half the largest) for every measurement", 0}, v});
  }
  return cands;
}

// One addition audited on its augmented campaign.
struct Augmented {
  DesignAddition info;
  Identifiability audit;
  double curvature_cos = 1;
  std::pair<int, int> curvature_series;
  double account_chi2 = 0;
};

// Each addition that adds something, audited on the campaign with it (only what the report needs: the confounded
// pairs' candidates, the curvature probe, the two most probable accounts' separation), cheapest first.
std::vector<Augmented> audit_additions(const CampaignModel& model, const Identifiability& base, double sigma,
                                       const Accounts* accounts, Additions cands) {
  const CandidateTable& table = model.table();
  std::vector<int> needed;
  for (const auto& pr : base.not_separable)
    for (const std::string& n : {pr.a, pr.b}) {
      const int c = table.find(n);
      if (c >= 0 && std::find(needed.begin(), needed.end(), c) == needed.end()) needed.push_back(c);
    }
  const bool two = accounts && accounts->reported.size() >= 2;
  std::vector<Augmented> aug;
  for (auto& [info, extra] : cands) {
    int added = 0;
    const Campaign c = augmented(model, extra, sigma, &added);
    if (added == 0) continue;
    info.extra_measurements = added;
    DiagnosisContext actx = model.context();
    actx.campaign = &c;
    const CampaignModel am(actx);
    Augmented a{info, needed.empty() ? Identifiability{} : audit_identifiability(am, needed), curvature_cosine(am),
                curvature_series(c), two ? account_separation(am, accounts->reported[0], accounts->reported[1]) : 0.0};
    aug.push_back(std::move(a));
  }
  std::stable_sort(aug.begin(), aug.end(),
                   [](const Augmented& a, const Augmented& b) { return a.info.extra_measurements < b.info.extra_measurements; });
  return aug;
}

// What the additions do: per confounded pair, per the two most probable accounts and for the curvature, the cheapest
// one that separates.
void judge_additions(const CampaignModel& model, const Identifiability& base, const Accounts* accounts,
                     const std::vector<Augmented>& aug, DesignReport& r) {
  const CandidateTable& table = model.table();
  for (const auto& a : aug) r.additions.push_back(a.info);
  for (const auto& pr : base.not_separable) {
    DesignReport::PairHelp h;
    h.a = pr.a;
    h.b = pr.b;
    h.cos = pr.cos;
    h.advice = pr.advice;
    for (size_t k = 0; k < aug.size(); ++k) {
      const double c = aug[k].audit.cos(table.find(pr.a), table.find(pr.b));
      h.cos_after.push_back(c);
      if (h.cheapest < 0 && c <= kNotSeparableCos) h.cheapest = static_cast<int>(k);
    }
    r.confounded.push_back(h);
  }
  if (accounts && accounts->reported.size() >= 2) {
    r.has_accounts = true;
    r.accounts.a = accounts->reported[0].names();
    r.accounts.b = accounts->reported[1].names();
    r.accounts.delta_chi2_now = account_separation(model, accounts->reported[0], accounts->reported[1]);
    for (size_t k = 0; k < aug.size(); ++k) {
      r.accounts.delta_chi2_after.push_back(aug[k].account_chi2);
      if (r.accounts.cheapest < 0 && aug[k].account_chi2 >= kSeparatingChi2) r.accounts.cheapest = static_cast<int>(k);
    }
  }
  std::tie(r.load_series, r.curvature_series) = curvature_series(model.campaign());
  r.curvature_cos = curvature_cosine(model);
  r.curvature_observable = r.curvature_series > 0 && r.curvature_cos <= kNotSeparableCos;
  for (size_t k = 0; k < aug.size(); ++k) {
    r.curvature_cos_after.push_back(aug[k].curvature_cos);
    if (!r.curvature_observable && r.curvature_cheapest < 0 && aug[k].curvature_series.second > 0 &&
        aug[k].curvature_cos <= kNotSeparableCos)
      r.curvature_cheapest = static_cast<int>(k);
  }
}

DesignReport design_core(const CampaignModel& model, const Identifiability& base, double sigma, const std::string& name,
                         const Accounts* accounts) {
  DesignReport r;
  r.plan = name;
  r.n_measurements = static_cast<int>(model.campaign().measurements.size());
  r.insensitive = base.insensitive;
  const int seen = static_cast<int>(base.names.size() - base.insensitive.size());
  r.n_pairs = seen * (seen - 1) / 2;
  r.n_separable = r.n_pairs - static_cast<int>(base.not_separable.size());
  for (size_t x = 0; x < base.names.size(); ++x)
    for (size_t y = x + 1; y < base.names.size(); ++y) {
      const double c = base.principal_cos(x, y);
      if (c > 0.99 && c <= kNotSeparableCos) r.weak.push_back({base.names[x], base.names[y], c, ""});
    }
  judge_additions(model, base, accounts, audit_additions(model, base, sigma, accounts, candidate_additions(model)), r);
  return r;
}

}  // namespace

Plan plan_of_campaign(const Campaign& c) {
  Plan p;
  p.name = p.source = c.source;
  p.directions = c.directions;
  p.timed = c.has_time();
  for (size_t i : capture_order(c)) {
    const Measurement& x = c.measurements[i];
    p.items.push_back({x.node_m, x.direction, x.load_level_n, x.repetition, x.capture_index, x.branch});
    if (std::find(p.directions.begin(), p.directions.end(), x.direction) == p.directions.end()) p.directions.push_back(x.direction);
  }
  number_captures(p);
  return p;
}

DesignReport design_plan(ModelKind kind, const DeviceModel& m, const JointSet& joints, const Plan& plan,
                         const std::vector<int>& library, double noise_sigma_m, const CandidateTable* table) {
  check_candidate_set(table ? *table : candidate_library(), library, "design_plan", true);
  if (plan.items.empty()) throw std::runtime_error(plan.source + ": the plan has no measurements");
  Effects none;
  none.noise_sigma_m = noise_sigma_m;
  Campaign c = simulate(kind, m, joints, none, plan, 1);
  c.source = plan.name.empty() ? plan.source : plan.name;
  const DiagnosisContext ctx{kind, &m, joints, &c, table};
  const CampaignModel model(ctx);
  const Identifiability base = audit_identifiability(model, library.empty() ? model.applicable_of({}) : library);
  return design_core(model, base, noise_sigma_m, c.source, nullptr);
}

DesignReport design_for_campaign(const CampaignModel& model, const Identifiability& audit, double noise_sigma_m,
                                 const Accounts* accounts) {
  return design_core(model, audit, noise_sigma_m, model.campaign().source, accounts);
}

std::string design_to_json(const DesignReport& r) {
  nlohmann::json j;
  j["plan"] = r.plan;
  j["measurements"] = r.n_measurements;
  j["candidate_pairs"] = r.n_pairs;
  j["separable_pairs"] = r.n_separable;
  j["insensitive"] = r.insensitive;
  j["weakly_separable"] = nlohmann::json::array();
  for (const auto& w : r.weak) j["weakly_separable"].push_back({{"a", w.a}, {"b", w.b}, {"principal_cos", w.cos}});
  j["separated_when"] = "principal cosine of the two sensitivity subspaces <= 0.999 (nominal model, whitened)";
  j["additions"] = nlohmann::json::array();
  for (const auto& a : r.additions)
    j["additions"].push_back({{"name", a.name}, {"adds", a.description}, {"extra_measurements", a.extra_measurements}});
  j["confounded"] = nlohmann::json::array();
  for (const auto& h : r.confounded) {
    nlohmann::json e{{"a", h.a}, {"b", h.b}, {"principal_cos", h.cos}, {"advice", h.advice}};
    nlohmann::json after = nlohmann::json::object();
    for (size_t k = 0; k < h.cos_after.size(); ++k) after[r.additions[k].name] = h.cos_after[k];
    e["principal_cos_after"] = after;
    if (h.cheapest >= 0)
      e["cheapest_addition"] = {{"name", r.additions[h.cheapest].name},
                                {"adds", r.additions[h.cheapest].description},
                                {"extra_measurements", r.additions[h.cheapest].extra_measurements}};
    else
      e["cheapest_addition"] = nullptr;
    e["separable_by_these_additions"] = h.cheapest >= 0;
    j["confounded"].push_back(e);
  }
  nlohmann::json cv{{"load_series", r.load_series}, {"series_with_curvature_term", r.curvature_series},
                    {"principal_cos_with_compliance_and_clearance", r.curvature_cos}, {"observable", r.curvature_observable},
                    {"rule", "a node/axis series can show a curvature odd in the load with >= 3 load levels on one side; the probe "
                             "is a contact at the wrist stiffening with load, d ~ F^(2/3) along the load"}};
  nlohmann::json after = nlohmann::json::object();
  for (size_t k = 0; k < r.curvature_cos_after.size(); ++k) after[r.additions[k].name] = r.curvature_cos_after[k];
  cv["principal_cos_after"] = after;
  cv["cheapest_addition"] = r.curvature_cheapest >= 0 ? nlohmann::json(r.additions[r.curvature_cheapest].name) : nlohmann::json(nullptr);
  j["curvature_in_load"] = cv;
  if (r.has_accounts) {
    nlohmann::json ac{{"a", r.accounts.a}, {"b", r.accounts.b}, {"delta_chi2_now", r.accounts.delta_chi2_now},
                      {"rule", "if one were true, the chi2 the other leaves fitted to its predictions (one Gauss-Newton step from "
                               "its own fit; the larger way round); an addition separates them at delta_chi2 >= 25"}};
    nlohmann::json after = nlohmann::json::object();
    for (size_t k = 0; k < r.accounts.delta_chi2_after.size(); ++k) after[r.additions[k].name] = r.accounts.delta_chi2_after[k];
    ac["delta_chi2_after"] = after;
    ac["cheapest_addition"] = r.accounts.cheapest >= 0 ? nlohmann::json(r.additions[r.accounts.cheapest].name) : nlohmann::json(nullptr);
    j["accounts"] = ac;
  }
  return j.dump(1) + "\n";
}

}  // namespace stiffscope::analysis
