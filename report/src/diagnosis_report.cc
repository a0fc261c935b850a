// report/diagnosis_report.cc - a diagnosis as the report and the summary (diagnosis_report.hpp).
#include "stiffscope/report/diagnosis_report.hpp"

#include "stiffscope/core/text.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <tuple>

namespace stiffscope::report {

using namespace stiffscope::analysis;

namespace {

// The report's general numbers: core's %.*g, "-" where not finite.
std::string fmt(double v, int digits = 4) { return core::general(v, digits, "-"); }

std::string um(double m) { return shown_number(m * 1e6); }  // metres -> micrometres, at most 3 significant digits
std::string share(double v) { return std::isfinite(v) ? shown_number(100 * v) + " %" : "-"; }

// "What to measure next" as one list of distinct measurements. The verdict writes one line per confounded pair
// ("to tell A from B: MEASUREMENT"), and when no load addition separates a pair, MEASUREMENT is one general sentence
// followed by each effect's own advice ("GENERAL - A: advice; B: advice"), so the same sentences repeat for every
// pair that shares an effect. Here each measurement is listed once, with the pairs it tells apart: the general
// sentence once with all its pairs, each distinct advice once with the effects it is for. Other lines are kept once
// each, in their order.
std::vector<std::string> distinct_measurements(const std::vector<std::string>& lines) {
  std::vector<std::string> order;                           // measurements in first-seen order
  std::map<std::string, std::vector<std::string>> told;    // measurement -> what it tells apart (pairs or effects)
  auto add = [&](const std::string& what, const std::string& who) {
    if (!told.count(what)) order.push_back(what), told[what];
    auto& w = told[what];
    if (!who.empty() && std::find(w.begin(), w.end(), who) == w.end()) w.push_back(who);
  };
  for (const std::string& l : lines) {
    const size_t colon = l.find(": ");
    const size_t from = l.find(" from ");
    if (l.rfind("to tell ", 0) != 0 || colon == std::string::npos || from > colon) {
      add(l, "");
      continue;
    }
    const std::string pair = l.substr(8, colon - 8), m = l.substr(colon + 2);
    const size_t dash = m.find(" - ");
    if (dash == std::string::npos) {
      add(m, pair);
      continue;
    }
    add(m.substr(0, dash), pair);
    std::string rest = m.substr(dash + 3);  // "A: advice; B: advice"
    for (size_t start = 0; start < rest.size();) {
      size_t semi = rest.find("; ", start);
      if (semi == std::string::npos) semi = rest.size();
      const std::string item = rest.substr(start, semi - start);
      const size_t c = item.find(": ");
      if (c == std::string::npos) add(item, pair);
      else add(item.substr(c + 2), item.substr(0, c));
      start = semi + 2;
    }
  }
  auto join = [](const std::vector<std::string>& v, const std::string& last) {
    std::string t;
    for (size_t i = 0; i < v.size(); ++i) t += (i == 0 ? "" : i + 1 == v.size() ? last : ", ") + v[i];
    return t;
  };
  std::vector<std::string> out;
  for (const std::string& k : order) {
    const auto& w = told[k];
    if (w.empty()) out.push_back(k);
    else if (w[0].find(" from ") != std::string::npos) out.push_back(k + " (to tell " + join(w, " and ") + ")");
    else out.push_back(join(w, " and ") + ": " + k);
  }
  return out;
}

long key01(double m) { return std::lround(m * 1e4); }  // 0.1 mm bins

// Along-load component (signed as the load) of a displacement, for a direction label.
double along(const Measurement& x, const Vec3& d) {
  const auto [axis, sign] = parse_direction(x.direction);
  return sign * d[axis];
}

std::string statements_text(const NamedEffect& e) {
  std::string s;
  for (const DeviceStatement& x : e.statements) s += (s.empty() ? "" : "; ") + x.text();
  return s;
}

std::string value_text(const DeviceStatement& s) {
  DeviceStatement x = s;
  x.quantity = "";
  x.nominal = std::nan("");
  std::string t = x.text();
  while (!t.empty() && t.front() == ' ') t.erase(t.begin());
  return t;
}

// One effect's values in one phrase: "j1 rz stiffness (all legs) 55.65 ± 0.29 N m/rad, 5.01 × the thesis value 11.1",
// several per-axis values as "clearance (half-width) 26.8 ± 3.6 / 25.6 ± 3.6 / 27.2 ± 3.4 um along u1/u2/u3".
std::string compact(const NamedEffect& e) {
  if (e.statements.size() == 3) {
    const std::string stem = e.statements[0].quantity;
    const size_t k = stem.rfind(" along u1");
    bool axes = k != std::string::npos;
    for (const auto& x : e.statements) axes = axes && x.unit == e.statements[0].unit && !std::isfinite(x.nominal);
    if (axes) {
      std::string v;
      for (const auto& x : e.statements) {
        std::string t = value_text(x);
        const size_t u = t.rfind(" " + x.unit);
        v += (v.empty() ? "" : " / ") + (u == std::string::npos ? t : t.substr(0, u) + t.substr(u + x.unit.size() + 1));
      }
      return stem.substr(0, k) + " " + v + " " + e.statements[0].unit + " along u1/u2/u3";
    }
  }
  return statements_text(e);
}

const char* plane_name(int p) {
  static const char* n[4] = {"other", "u2 = 160 mm", "u2 = 220 mm", "u2 = 280 mm"};
  return n[std::clamp(p, 0, 3)];
}

std::string why_not_offered(const ElementProjection& e) {
  if (e.offered) return "yes";
  if (!e.physically_possible) return "no: needs a negative compliance (p = " + fmt(e.magnitude, 3) + ")";
  const double f = 1 / (1 + e.magnitude);
  return "no: needs the stiffness x" + fmt(f, 3) + ", outside the plausible x" + fmt(1 / (1 + e.plausible_upper), 3) + " to x" +
         fmt(1 / (1 + e.plausible_lower), 3);
}

}  // namespace

std::vector<std::string> diagnosis_summary(const CampaignModel& model, const Diagnosis& d) {
  (void)model;
  const Verdict& v = d.verdict;
  const Uncertainty& u = d.result;
  std::vector<std::string> s;
  std::string head = std::string("verdict: ") + verdict_state_name(v.state);
  if (!v.effects.empty()) {
    head += v.state == VerdictState::Explained ? " by " : " (best partial account: ";
    for (size_t k = 0; k < v.effects.size(); ++k) head += (k ? ", " : "") + v.effects[k].name;
    if (v.state != VerdictState::Explained) head += ")";
  }
  head += " - chi2/dof " + fmt(u.reduced_chi2, 3) + ", residual " + whiteness_state_name(d.whiteness.state) + ", load dependence " +
          linearity_state_name(d.linearity.state) + ", across the workspace: " + trend_state_name(d.trend.state);
  s.push_back(head);
  for (const NamedEffect& e : v.effects) s.push_back("  " + e.name + ": " + statements_text(e));
  if (d.accounts.reported.size() > 1) {
    std::string list;
    for (const Account& a : d.accounts.reported) list += (list.empty() ? "" : "; ") + a.names() + " " + fmt(100 * a.probability, 2) + " %";
    s.push_back("accounts the data allow: " + list);
  }
  auto axes = [](const Vec3& x) {
    std::string t;
    for (int a = 0; a < 3; ++a) t += (a ? "/" : "") + (std::isfinite(x[a]) ? fmt(x[a] * 1e3, 3) : std::string("-"));
    return t;
  };
  std::string closed;
  for (int a = 0; a < 3; ++a) closed += (a ? "/" : "") + (std::isfinite(u.gap_closed_axis[a]) ? fmt(100 * u.gap_closed_axis[a], 3) : std::string("-"));
  s.push_back("held-out RMSE u1/u2/u3 (leave one node out): " + axes(u.nominal_rmse_axis_m) + " -> " + axes(u.heldout_rmse_axis_after_m) +
              " mm (noise floor " + fmt(d.noise.sigma_m * 1e3, 3) + " mm); share of the gap closed " + closed + " %");
  if (!v.confounded.empty()) {
    std::string pairs;
    for (const auto& c : v.confounded) pairs += (pairs.empty() ? "" : "; ") + c.a + " / " + c.b;
    s.push_back("cannot be told apart with this plan: " + pairs);
  }
  if (!v.next_measurements.empty()) s.push_back("next: " + v.next_measurements.front());
  return s;
}

namespace {

// The verdict and its numbers.
ReportSection verdict_section(const Diagnosis& d) {
  const Verdict& v = d.verdict;
  const Uncertainty& u = d.result;
  ReportSection s{"Verdict", {}, "verdict"};
  std::string headline = std::string(v.state == VerdictState::Explained ? "Explained" : v.state == VerdictState::NoEffect ? "No effect detected"
                                                                                                                            : "Not explained by any candidate");
  if (!v.effects.empty()) {
    headline += v.state == VerdictState::Explained ? ": " : " - the best partial account: ";
    for (size_t k = 0; k < v.effects.size(); ++k) headline += (k ? "; " : "") + compact(v.effects[k]);
  }
  if (v.state == VerdictState::NotExplained && !v.next_measurements.empty()) headline += ". Measure next: " + v.next_measurements.front();
  headline += ". Residual " + std::string(whiteness_state_name(d.whiteness.state)) + ", chi2/dof " + fmt(u.reduced_chi2, 3) +
              ", load dependence " + linearity_state_name(d.linearity.state) + ", across the workspace: " + trend_state_name(d.trend.state) + ".";
  s.items.push_back(Paragraph{headline, "verdict"});
  if (!v.accounts.empty())
    s.items.push_back(List{"The accounts the data allow, most probable first (probability given the candidate table's priors)",
                           v.accounts, "accounts"});
  if (!v.effects.empty()) {
    Table t;
    t.title = "The named effects in the device's terms";
    t.header = {"effect", "quantity", "value", "nominal", "ratio to nominal"};
    for (const NamedEffect& e : v.effects)
      for (const DeviceStatement& x : e.statements)
        t.rows.push_back({e.name, x.quantity, value_text(x),
                          std::isfinite(x.nominal) ? fmt(x.nominal, 3) + " " + x.unit + " (" + x.nominal_source + ")" : "-",
                          std::isfinite(x.nominal) ? fmt(x.ratio(), 3) : "-"});
    s.items.push_back(t);
  }
  Table f;
  f.title = "How far the gap shrinks (µm; the nominal model fits nothing, the corrected one is held out: leave one node out)";
  f.header = {"axis", "nominal model RMSE (µm)", "corrected, held-out RMSE (µm)", "share of the gap closed"};
  const char* ax[3] = {"u1", "u2", "u3"};
  for (int a = 0; a < 3; ++a)
    f.rows.push_back({ax[a], um(u.nominal_rmse_axis_m[a]), um(u.heldout_rmse_axis_after_m[a]), share(u.gap_closed_axis[a])});
  f.rows.push_back({"all", um(u.nominal_rmse_m), um(u.heldout_rmse_after_m), share(u.gap_closed)});
  f.rows.push_back({"all, leave one u2 plane out", um(u.nominal_rmse_m), um(u.heldout_plane_rmse_after_m), "-"});
  f.rows.push_back({"noise floor (sigma)", um(d.noise.sigma_m), "", ""});
  s.items.push_back(f);
  if (!v.confounded.empty()) {
    Table t;
    t.title = "What this plan cannot tell apart (every such pair, whatever the BIC said)";
    t.header = {"named", "cannot be told from", "principal cosine", "what separates them"};
    for (const auto& x : v.confounded) t.rows.push_back({x.a, x.b, fmt(x.cos, 7), x.what_separates});
    s.items.push_back(t);
  }
  if (!v.warnings.empty()) s.items.push_back(List{"Warnings", v.warnings, "warning"});
  if (!v.element_account.empty()) s.items.push_back(Paragraph{v.element_account + ".", ""});
  if (!v.next_measurements.empty()) s.items.push_back(List{"What to measure next", distinct_measurements(v.next_measurements), ""});
  return s;
}

// Where the gap is: one figure.
ReportSection where_section(const Diagnosis& d) {
  const Uncertainty& u = d.result;
  ReportSection s{"Where the gap is", {}, "where"};
  std::set<std::string> dirs;
  std::set<int> planes;
  for (const auto& x : d.where.rmse_nominal) dirs.insert(x.direction), planes.insert(x.plane);
  double top = 0;
  for (const auto& x : d.where.rmse_nominal) top = std::max(top, x.rmse_m * 1e6);
  auto grid = [&](const std::vector<PlaneAxisRmse>& t, const std::string& what) {
    Heatmap h;
    h.title = what;
    h.x_label = "plane";
    h.y_label = "load";
    for (int p : planes) h.x_ticks.push_back(plane_name(p));
    for (const auto& dname : dirs) {
      h.y_ticks.push_back(dname);
      std::vector<double> row;
      for (int p : planes) {
        double val = NAN;
        for (const auto& x : t)
          if (x.direction == dname && x.plane == p) val = x.rmse_m * 1e6;
        row.push_back(val);
      }
      h.values.push_back(row);
    }
    h.unit = "µm rms";
    h.vmin = 0;
    h.vmax = top > 0 ? top : 1;
    return h;
  };
  s.items.push_back(grid(d.where.rmse_nominal, "Nominal model: RMSE along the load per plane and direction"));
  if (!u.fit.candidates.empty()) s.items.push_back(grid(u.rmse_heldout_after, "Corrected model, held out: the same on the same scale"));
  s.items.push_back(Paragraph{"Each cell is the RMSE of the measured-minus-model displacement along the load, for one load direction and "
                              "one u2 plane; the two panels share one colour scale, so what the correction removes shows as the colour "
                              "that goes. Noise floor " + um(d.noise.sigma_m) + " µm.", "note"});
  return s;
}

// Evidence: compliance maps on shared scales.
ReportSection maps_section(const CampaignModel& model, const Diagnosis& d, const std::vector<Vec3>& fitted) {
  const auto& ms = model.campaign().measurements;
  double top_level = 0;
  for (const auto& m : ms) top_level = std::max(top_level, m.load_level_n);
  struct Cell {
    double meas = 0, nominal = 0, fit = 0;
    int n = 0;
  };
  std::map<std::string, std::map<long, std::map<std::pair<long, long>, Cell>>> grid;  // dir -> u2 -> (u1, u3)
  for (size_t i = 0; i < ms.size(); ++i) {
    const auto& m = ms[i];
    if (std::abs(m.load_level_n - top_level) > 1e-9) continue;
    Cell& cell = grid[m.direction][key01(m.node_m.y())][{key01(m.node_m.x()), key01(m.node_m.z())}];
    cell.meas += along(m, m.displacement_m);
    cell.nominal += along(m, m.displacement_m - d.where.residual_nominal[i]);
    cell.fit += fitted.empty() ? NAN : along(m, fitted[i]);
    ++cell.n;
  }
  ReportSection maps{"Evidence: compliance maps at " + fmt(top_level, 4) + " N (thesis Figures 5.4-5.24, 5.34-5.36)", {}, "maps"};
  maps.items.push_back(Paragraph{"Per load direction and u2 plane: the measured displacement along the load, the nominal model's, and the "
                                 "error of the nominal and of the corrected model. Measured and nominal share one colour scale per "
                                 "direction, and so do the two errors (symmetric about zero), so panels are compared by colour; grey "
                                 "cells were not measured.", "note"});
  for (const auto& [dir, planes] : grid) {
    std::set<long> xs, zs;
    double lo = INFINITY, hi = -INFINITY, err = 0;
    for (const auto& [u2, cells] : planes)
      for (const auto& [k, cl] : cells) {
        xs.insert(k.first), zs.insert(k.second);
        for (double x : {cl.meas / cl.n, cl.nominal / cl.n}) lo = std::min(lo, x * 1e3), hi = std::max(hi, x * 1e3);
        err = std::max(err, std::abs(cl.nominal - cl.meas) / cl.n * 1e3);
        if (!fitted.empty()) err = std::max(err, std::abs(cl.fit - cl.meas) / cl.n * 1e3);
      }
    if (hi <= lo) hi = lo + 1e-3;
    if (err <= 0) err = 1e-3;
    for (const auto& [u2, cells] : planes) {
      auto make = [&](const std::string& what, auto value, bool diverging) {
        Heatmap h;
        h.title = dir + ", u2 = " + fmt(u2 / 10.0, 4) + " mm: " + what;
        h.x_label = "u1 (mm)";
        h.y_label = "u3 (mm)";
        for (long x : xs) h.x_ticks.push_back(fmt(x / 10.0, 4));
        for (long z : zs) h.y_ticks.push_back(fmt(z / 10.0, 4));
        h.unit = "mm";
        h.diverging = diverging;
        h.vmin = diverging ? -err : lo;
        h.vmax = diverging ? err : hi;
        for (long z : zs) {
          std::vector<double> row;
          for (long x : xs) {
            auto it = cells.find({x, z});
            row.push_back(it == cells.end() ? NAN : value(it->second) / it->second.n * 1e3);
          }
          h.values.push_back(row);
        }
        return h;
      };
      Row row;
      row.panels.push_back(make("measured", [](const Cell& k) { return k.meas; }, false));
      row.panels.push_back(make("nominal", [](const Cell& k) { return k.nominal; }, false));
      row.panels.push_back(make("nominal - measured", [](const Cell& k) { return k.nominal - k.meas; }, true));
      if (!fitted.empty()) row.panels.push_back(make("corrected - measured", [](const Cell& k) { return k.fit - k.meas; }, true));
      maps.items.push_back(row);
    }
  }
  if (grid.empty()) maps.items.push_back(Paragraph{"The campaign has no measurement at its largest load level; no maps.", "note"});
  return maps;
}

// Evidence: the load dimension.
ReportSection load_section(const CampaignModel& model, const Diagnosis& d) {
  const auto& ms = model.campaign().measurements;
  std::map<std::string, std::map<double, std::pair<double, int>>> series;  // "dir @ node" -> level -> (sum, n)
  for (size_t i = 0; i < ms.size(); ++i) {
    const auto& m = ms[i];
    char key[96];
    std::snprintf(key, sizeof key, "%s at (%.0f, %.0f, %.0f)", m.direction.c_str(), m.node_m.x() * 1e3, m.node_m.y() * 1e3,
                  m.node_m.z() * 1e3);
    auto& p = series[key][m.load_level_n];
    p.first += along(m, d.where.residual_nominal[i]);
    p.second++;
  }
  LinePlot load;
  load.title = "Residual (measured - nominal) against load level";
  load.x_label = "load (N)";
  load.y_label = "residual along the load (mm)";
  for (const auto& [name, levels] : series) {
    if (levels.size() < 2 || load.series.size() >= 6) continue;
    LinePlot::Series s;
    s.name = name;
    for (const auto& [level, acc] : levels) {
      s.x.push_back(level);
      s.y.push_back(acc.first / acc.second * 1e3);
      s.y_err.push_back(d.noise.sigma_m * 1e3 / std::sqrt(acc.second));
    }
    load.series.push_back(s);
  }
  ReportSection loads{"Evidence: the load dimension (slope, step, intercept, curvature, hysteresis)", {}, "load"};
  if (load.series.empty()) loads.items.push_back(Paragraph{"No node was measured at more than one load level.", "note"});
  else loads.items.push_back(load);
  if (!d.where.load_series.empty()) {
    Table terms;
    terms.title = "Fitted load-dimension terms of the nominal residual (value +- sigma; mm, mm/N, mm/N^2)";
    terms.header = {"node (mm)", "axis", "n", "term", "value", "sigma"};
    for (const auto& ls : d.where.load_series)
      for (size_t t = 0; t < ls.terms.size(); ++t) {
        char node[64];
        std::snprintf(node, sizeof node, "(%.0f, %.0f, %.0f)", ls.node_m.x() * 1e3, ls.node_m.y() * 1e3, ls.node_m.z() * 1e3);
        terms.rows.push_back({node, "u" + std::to_string(ls.axis + 1), std::to_string(ls.n), ls.terms[t], fmt(ls.value[t] * 1e3, 4),
                              fmt(ls.sigma[t] * 1e3, 3)});
      }
    loads.items.push_back(terms);
  }
  return loads;
}

// Evidence: identifiability.
ReportSection identifiability_section(const Diagnosis& d) {
  ReportSection s{"Evidence: what this plan can tell apart", {}, "identifiability"};
  s.items.push_back(Paragraph{std::to_string(d.audit.names.size()) + " candidates audited. Condition number " +
                                  (std::isfinite(d.audit.condition_number) ? fmt(d.audit.condition_number, 3) : std::string("infinite")) +
                                  ": " + d.audit.condition_explained + ". Two candidates count as not separable when the "
                                  "principal cosine of their whitened sensitivities exceeds 0.999.", "note"});
  BarChart b;
  b.title = "The most similar candidate pairs (principal cosine of their sensitivities)";
  b.value_label = "principal cosine";
  b.vmin = std::min(0.9, d.audit.closest.empty() ? 0.9 : std::floor(d.audit.closest.back().cos * 100) / 100);
  b.vmax = 1;
  b.mark = kNotSeparableCos;
  b.mark_label = "0.999, not separable beyond";
  for (const auto& p : d.audit.not_separable) b.labels.push_back(p.a + " / " + p.b), b.values.push_back(p.cos);
  for (const auto& p : d.audit.closest) b.labels.push_back(p.a + " / " + p.b), b.values.push_back(p.cos);
  if (b.values.size() > 30) b.values.resize(30), b.labels.resize(30);
  if (!b.values.empty()) s.items.push_back(b);
  Table sep;
  sep.title = "Not separable with this plan, and candidates it does not see";
  sep.header = {"candidate", "candidate", "cos", "what would separate them"};
  for (const auto& p : d.audit.not_separable) sep.rows.push_back({p.a, p.b, fmt(p.cos, 7), p.advice});
  if (!d.audit.insensitive.empty()) {
    std::string all;
    for (const auto& n : d.audit.insensitive) all += (all.empty() ? "" : ", ") + n;
    sep.rows.push_back({"not seen at all (" + std::to_string(d.audit.insensitive.size()) + ")", all, "", "this plan does not move them "
                        "(section properties the ideal mechanism does not load, or effects its loads never reach)"});
  }
  if (!sep.rows.empty()) s.items.push_back(sep);
  return s;
}

// Evidence: selection and the fitted parameters.
ReportSection selection_section(const CampaignModel& model, const Diagnosis& d) {
  const Uncertainty& u = d.result;
  const CandidateTable& table = model.table();
  ReportSection s{"Evidence: selection and the fitted parameters", {}, "selection"};
  Table steps;
  steps.title = "Forward selection (BIC; whitened held-out rms, leave one node out and leave one u2 plane out)";
  steps.header = {"step", "BIC", "leave-one-node-out", "leave-one-plane-out"};
  for (const auto& x : d.selection.steps) steps.rows.push_back({x.added, fmt(x.bic, 6), fmt(x.cv_rms, 4), fmt(x.cv_plane_rms, 4)});
  s.items.push_back(steps);
  Table params;
  params.title = "Fitted parameters (the candidates' own units)";
  params.header = {"candidate", "parameter", "value", "sigma", "fit bounds", "plausible range"};
  size_t k = 0;
  for (int ci : u.fit.candidates)
    for (const CandidateParam& q : table[ci].params) {
      const bool at = u.fit.at_bound[k];
      params.rows.push_back({table[ci].name, q.name + " (" + q.unit + ")", fmt(u.fit.params[k], 5),
                             at ? "at its bound: none" : fmt(u.fit.sigma[k], 3), fmt(q.lower, 3) + " to " + fmt(q.upper, 3),
                             fmt(q.plausible_lower, 3) + " to " + fmt(q.plausible_upper, 3)});
      ++k;
    }
  if (!params.rows.empty()) s.items.push_back(params);
  Table rm;
  rm.title = "RMSE along the load per plane and direction, mm";
  rm.header = {"direction", "plane", "n", "nominal model", "corrected model, held out"};
  for (const auto& b : d.where.rmse_nominal) {
    std::string after;
    for (const auto& a : u.rmse_heldout_after)
      if (a.direction == b.direction && a.plane == b.plane) after = fmt(a.rmse_m * 1e3, 4);
    rm.rows.push_back({b.direction, plane_name(b.plane), std::to_string(b.n), fmt(b.rmse_m * 1e3, 4), after});
  }
  s.items.push_back(rm);
  return s;
}

// Evidence: what the corrected model leaves (whiteness, load linearity, workspace trend).
ReportSection whiteness_section(const Diagnosis& d) {
  ReportSection w{"Evidence: is the corrected model's residual white, linear in the load as modelled, and flat across the workspace?",
                  {}, "whiteness"};
  w.items.push_back(Paragraph{std::string("Residual ") + whiteness_state_name(d.whiteness.state) + ": " + d.whiteness.explanation +
                                  " (Bonferroni: a white residual is flagged at most at " + fmt(d.whiteness.alpha_family, 3) + ").",
                              d.whiteness.state == WhitenessState::White ? "note" : "warning"});
  const LoadLinearity& l = d.linearity;
  w.items.push_back(Paragraph{std::string("Load dependence ") + linearity_state_name(l.state) + ": " + l.explanation +
                                  (l.failed() ? "; so the verdict is 'not explained', however small the residual" : "") +
                                  " (family-wise false-alarm level " + fmt(l.alpha_family, 3) + ").",
                              l.state == LinearityState::AsModelled ? "note" : "warning"});
  const WorkspaceTrend& tr = d.trend;
  w.items.push_back(Paragraph{std::string("Workspace trend: ") + trend_state_name(tr.state) + ": " + tr.explanation +
                                  (tr.failed() ? "; so the verdict is 'not explained', however small the residual" : "") +
                                  (tr.state == TrendState::NotTested ? "" : " (false-alarm level " + fmt(tr.alpha, 3) + ")") + ".",
                              tr.state == TrendState::NoTrend ? "note" : "warning"});
  // One table of every test of the final residual, each at its own level (whiteness and linearity: Bonferroni
  // shares of their family-wise levels). Whiteness failures are reported; linearity and trend failures make the
  // verdict "not explained".
  Table t;
  t.title = "Tests of the final residual (lag-1: autocorrelation, z = rho sqrt(pairs); runs: sign runs; chi2: per plane "
            "and axis; curvature: residual along the load = beta f + gamma f (f / f_top)^2, pooled gamma in m/N and chi2 "
            "of gamma / sigma; trend: chi2 of the offset + linear trend per load class and axis, the fitted directions "
            "taken out)";
  t.header = {"stage", "test", "where", "n", "statistic", "expected if as modelled", "Durbin-Watson", "z", "p", "level", "passed"};
  auto row = [&](const char* stage, const WhitenessTest& x, double level) {
    t.rows.push_back({stage, x.test, x.where, std::to_string(x.n), fmt(x.statistic, 4), fmt(x.expected, 4),
                      x.durbin_watson >= 0 ? fmt(x.durbin_watson, 4) : "", fmt(x.z, 3), fmt(x.p_value, 3), fmt(level, 3),
                      x.passed ? "yes" : "NO"});
  };
  for (const auto& x : d.whiteness.tests) row("whiteness", x, d.whiteness.alpha_each);
  for (const auto& x : l.tests) row("load linearity", x, l.alpha_each);
  if (tr.state != TrendState::NotTested) row("workspace trend", tr.test, tr.alpha);
  if (!t.rows.empty()) w.items.push_back(t);
  return w;
}

// Evidence: elements.
ReportSection elements_section(const Diagnosis& d) {
  ReportSection el{"Evidence: which joints and links could carry the nominal residual", {}, "elements"};
  if (d.elements.ranked.empty()) {
    el.items.push_back(Paragraph{"Not computed for this model (the thesis's reduced VJM has no per-leg elements).", "note"});
  } else {
    el.items.push_back(Paragraph{"Each element's sensitivity (its stiffness x 1/(1+p)) against the whitened nominal residual: the share "
                                 "it explains alone with a value inside its plausible range (candidate table), grouped over the legs "
                                 "and per leg. Elements that would need an implausible value are not offered as accounts.", "note"});
    std::vector<std::string> rows;
    std::map<std::pair<std::string, int>, double> share;
    for (const auto& e : d.elements.ranked) {
      if (std::find(rows.begin(), rows.end(), e.element) == rows.end()) rows.push_back(e.element);
      share[{e.element, e.leg}] = e.plausible_share;
    }
    std::sort(rows.begin(), rows.end());
    Heatmap h;
    h.title = "Share of the whitened nominal residual each element explains with a plausible value";
    h.x_label = "legs";
    h.y_label = "element";
    h.x_ticks = {"all legs", "leg 1", "leg 2", "leg 3"};
    for (auto it = rows.rbegin(); it != rows.rend(); ++it) {  // row 0 at the bottom: alphabetical from the top
      h.y_ticks.push_back(*it);
      std::vector<double> row;
      for (int leg = -1; leg < 3; ++leg) {
        auto x = share.find({*it, leg});
        row.push_back(x == share.end() ? NAN : std::max(0.0, x->second));
      }
      h.values.push_back(row);
    }
    h.unit = "share";
    h.vmin = 0;
    h.vmax = 1;
    h.decimals = 2;
    el.items.push_back(h);
    Table t;
    t.title = "Ranked by the share explained with a plausible value (first 15)";
    t.header = {"rank", "element", "share (plausible)", "cos^2 (unconstrained)", "its value in the device's terms", "offered as an account"};
    for (size_t i = 0; i < d.elements.ranked.size() && i < 15; ++i) {
      const auto& e = d.elements.ranked[i];
      std::string value = e.offered ? e.statement.text()
                                    : "at its plausible limit (x" + fmt(1 / (1 + e.plausible_magnitude), 3) + "): " + e.statement.text();
      if (!e.equivalents.empty()) value += " - equal on this plan to " + e.equivalents.front() + (e.equivalents.size() > 1 ? " and others" : "");
      t.rows.push_back({std::to_string(i + 1), e.location, fmt(e.plausible_share, 3), fmt(e.cos2, 3), value, why_not_offered(e)});
    }
    el.items.push_back(t);
  }
  return el;
}

// Design help.
ReportSection design_section(const Diagnosis& d) {
  const DesignReport& g = d.design;
  ReportSection ds{"Design help: what this plan can tell apart and what to add", {}, "design"};
  ds.items.push_back(Paragraph{"This plan (" + std::to_string(g.n_measurements) + " measurements) separates " + std::to_string(g.n_separable) +
                                   " of " + std::to_string(g.n_pairs) + " candidate pairs (principal cosine <= 0.999).", "note"});
  ds.items.push_back(Paragraph{
      std::string("Curvature in the load: ") +
          (g.curvature_observable ? "observable" : "NOT observable") + " (" + std::to_string(g.curvature_series) + " of " +
          std::to_string(g.load_series) + " node/axis series have three load levels on one side; a curvature probe has principal cosine " +
          fmt(g.curvature_cos, 7) + " with compliance and clearance)" +
          (g.curvature_observable ? "." : g.curvature_cheapest >= 0 ? "; add " + g.additions[g.curvature_cheapest].description + "."
                                                                     : "; none of the additions tried makes it observable."),
      g.curvature_observable ? "note" : "warning"});
  if (!g.confounded.empty()) {
    Table t;
    t.title = "Confounded pairs and the cheapest addition that separates them";
    t.header = {"candidate", "candidate", "cos now", "cheapest addition", "extra measurements", "cos after it"};
    for (const auto& p : g.confounded)
      t.rows.push_back({p.a, p.b, fmt(p.cos, 7), p.cheapest >= 0 ? g.additions[p.cheapest].description : "none of these (no load plan)",
                        p.cheapest >= 0 ? std::to_string(g.additions[p.cheapest].extra_measurements) : "",
                        p.cheapest >= 0 ? fmt(p.cos_after[p.cheapest], 7) : ""});
    ds.items.push_back(t);
  }
  if (!g.weak.empty()) {
    Table w;
    w.title = "Separable with this plan, but barely (principal cosine 0.99-0.999)";
    w.header = {"candidate", "candidate", "cos"};
    for (const auto& p : g.weak) w.rows.push_back({p.a, p.b, fmt(p.cos, 6)});
    ds.items.push_back(w);
  }
  Table a;
  a.title = "Additions tried (cheapest first)";
  a.header = {"name", "adds", "extra measurements"};
  for (const auto& x : g.additions) a.rows.push_back({x.name, x.description, std::to_string(x.extra_measurements)});
  ds.items.push_back(a);
  return ds;
}

// The truth kept apart (simulated campaigns).
ReportSection truth_section(const CampaignModel& model, const Diagnosis& d, const KeptTruth& truth) {
  const Verdict& v = d.verdict;
  const Uncertainty& u = d.result;
  ReportSection s{"The truth the demo kept apart, beside what was found", {}, "truth"};
  s.items.push_back(Paragraph{"The campaign was simulated with " + truth.source + ", which the diagnosis never read. Below, that truth is "
                              "restated in the terms of the candidates that were found (those candidates fitted to the truth's "
                              "noise-free displacements), beside the diagnosis's values.", "note"});
  const std::vector<NamedEffect> restated = restate_truth(model, u.fit, truth.clean);
  Table t;
  t.title = "Found against the truth";
  t.header = {"effect", "quantity", "found (from the measurements)", "truth (restated)", "difference / sigma"};
  for (size_t k = 0; k < v.effects.size() && k < restated.size(); ++k)
    for (size_t q = 0; q < v.effects[k].statements.size() && q < restated[k].statements.size(); ++q) {
      const DeviceStatement &f = v.effects[k].statements[q], &tr = restated[k].statements[q];
      t.rows.push_back({v.effects[k].name, f.quantity, value_text(f), fmt(tr.value, 5) + " " + tr.unit,
                        f.sigma > 0 && std::isfinite(f.sigma) ? fmt((f.value - tr.value) / f.sigma, 2) : "-"});
    }
  if (t.rows.empty()) t.rows.push_back({"(nothing found)", "", "", "", ""});
  s.items.push_back(t);
  s.items.push_back(List{"The effects file (" + truth.source + ")", {truth.text}, "note"});
  return s;
}

}  // namespace

Report diagnosis_report(const CampaignModel& model, const Diagnosis& d, const std::string& title, const KeptTruth* truth) {
  const Uncertainty& u = d.result;
  const std::vector<Vec3> fitted = u.fit.candidates.empty() ? std::vector<Vec3>() : model.predict(u.fit.candidates, u.fit.params.data());
  Report r;
  r.title = title;
  r.sections = {verdict_section(d),
                where_section(d),
                maps_section(model, d, fitted),
                load_section(model, d),
                identifiability_section(d),
                selection_section(model, d),
                whiteness_section(d),
                elements_section(d)};
  if (d.has_design) r.sections.push_back(design_section(d));
  if (truth) r.sections.push_back(truth_section(model, d, *truth));
  return r;
}

}  // namespace stiffscope::report
