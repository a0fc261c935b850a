#include <algorithm>
#include "diagnosis_report.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <tuple>

namespace stiffscope::app {

using namespace stiffscope::analysis;
using recordings::Heatmap;
using recordings::LinePlot;
using recordings::Report;
using recordings::ReportSection;
using recordings::Table;

namespace {

std::string fmt(double v, int digits = 4) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

long mm_key(double m) { return std::lround(m * 1e4); }  // 0.1 mm bins

// Along-load component (signed as the load) of a displacement, for a direction label.
double along(const Measurement& x, const Vec3& d) {
  const auto [axis, sign] = parse_direction(x.direction);
  return sign * d[axis];
}

}  // namespace

std::vector<std::string> diagnosis_summary(const DiagnosisContext& ctx, const Diagnosis& d) {
  std::vector<std::string> s;
  s.push_back("campaign: " + ctx.campaign->source + " (" + std::to_string(ctx.campaign->measurements.size()) +
              " measurements), model " + model_name(ctx.kind));
  std::string noise = "noise floor " + fmt(d.noise_sigma_m * 1e3, 3) + " mm (covariances)";
  if (d.noise_sigma_repeat_m >= 0) noise += ", " + fmt(d.noise_sigma_repeat_m * 1e3, 3) + " mm (repetitions)";
  s.push_back(noise);
  s.push_back("RMSE of the nominal model per axis u1/u2/u3: " + fmt(d.rmse_axis_nominal.x() * 1e3, 3) + " / " +
              fmt(d.rmse_axis_nominal.y() * 1e3, 3) + " / " + fmt(d.rmse_axis_nominal.z() * 1e3, 3) + " mm");
  s.push_back("held-out RMSE before -> after: " + fmt(d.heldout_rmse_before_m * 1e3, 3) + " -> " +
              fmt(d.heldout_rmse_after_m * 1e3, 3) + " mm; share of the gap closed " + fmt(100 * d.gap_closed, 3) + " %");
  if (!d.audit.not_separable.empty()) {
    std::string pairs;
    for (const auto& p : d.audit.not_separable) pairs += (pairs.empty() ? "" : "; ") + p.a + " / " + p.b;
    s.push_back("not separable with this plan: " + pairs);
  }
  s.push_back(std::string("final residual ") + (d.whiteness.white ? "white" : "NOT white") + " (" +
              std::to_string(d.whiteness.tests.size()) + " tests, family-wise false-alarm level " + fmt(d.whiteness.alpha_family, 2) + ")");
  // the best-ranked element whose least-squares change is physically possible (a compliance cannot fall below zero)
  const auto e = std::find_if(d.elements.begin(), d.elements.end(), [](const ElementProjection& x) { return x.magnitude > -1; });
  if (e != d.elements.end())
    s.push_back("element that best absorbs the nominal residual alone (physically possible): " + e->location + " (cos^2 " +
                fmt(e->cos2, 3) + ", p " + fmt(e->magnitude, 3) + ")");
  s.push_back("verdict: " + d.verdict);
  return s;
}

Report diagnosis_report(const DiagnosisContext& ctx, const Diagnosis& d, const std::string& title) {
  const Campaign& c = *ctx.campaign;
  const auto& ms = c.measurements;
  const std::vector<Vec3> fitted =
      d.final_fit.candidates.empty() ? std::vector<Vec3>() : predict_with(ctx, d.final_fit.candidates, d.final_fit.params);
  Report r;
  r.title = title;
  r.summary = diagnosis_summary(ctx, d);

  // ---- compliance maps: per direction and plane u2, the largest load level, repetitions averaged -------------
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
    Cell& cell = grid[m.direction][mm_key(m.node_m.y())][{mm_key(m.node_m.x()), mm_key(m.node_m.z())}];
    cell.meas += along(m, m.displacement_m);
    cell.nominal += along(m, m.displacement_m - d.residual_nominal[i]);
    cell.fit += fitted.empty() ? NAN : along(m, fitted[i]);
    ++cell.n;
  }
  ReportSection maps{"Compliance maps at " + fmt(top_level, 4) + " N: measured, nominal model, error (model - measured), "
                     "and the corrected model (thesis Figures 5.4-5.24, 5.34-5.36)", {}};
  for (const auto& [dir, planes] : grid)
    for (const auto& [u2, cells] : planes) {
      std::set<long> xs, zs;
      for (const auto& [k, v] : cells) xs.insert(k.first), zs.insert(k.second);
      if (xs.size() < 2 || zs.size() < 2) continue;  // not a plane map
      auto make = [&](const std::string& what, auto value, bool diverging) {
        Heatmap h;
        h.title = dir + ", u2 = " + fmt(u2 / 10.0, 4) + ": " + what;
        h.x_label = "u1 (mm)";
        h.y_label = "u3 (mm)";
        for (long x : xs) h.x_ticks.push_back(fmt(x / 10.0, 4));
        for (long z : zs) h.y_ticks.push_back(fmt(z / 10.0, 4));
        h.unit = "mm";
        h.diverging = diverging;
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
      maps.items.push_back(make("measured", [](const Cell& k) { return k.meas; }, false));
      maps.items.push_back(make("nominal model", [](const Cell& k) { return k.nominal; }, false));
      maps.items.push_back(make("error, nominal - measured", [](const Cell& k) { return k.nominal - k.meas; }, true));
      if (!fitted.empty())
        maps.items.push_back(make("error, corrected - measured", [](const Cell& k) { return k.fit - k.meas; }, true));
    }
  if (maps.items.empty())
    maps.items.push_back(recordings::Paragraph{"The campaign has no full plane of nodes at one load level; no maps."});
  r.sections.push_back(maps);

  // ---- residual against load at nodes measured with several levels ---------------------------------------
  std::map<std::string, std::map<double, std::pair<double, int>>> series;  // "dir @ node" -> level -> (sum, n)
  for (size_t i = 0; i < ms.size(); ++i) {
    const auto& m = ms[i];
    char key[96];
    std::snprintf(key, sizeof key, "%s at (%.0f, %.0f, %.0f)", m.direction.c_str(), m.node_m.x() * 1e3,
                  m.node_m.y() * 1e3, m.node_m.z() * 1e3);
    auto& p = series[key][m.load_level_n];
    p.first += along(m, d.residual_nominal[i]);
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
      s.y_err.push_back(d.noise_sigma_m * 1e3 / std::sqrt(acc.second));
    }
    load.series.push_back(s);
  }
  ReportSection loads{"Load dimension: slope, force-independent intercept, step, curvature, hysteresis", {}};
  if (load.series.empty())
    loads.items.push_back(recordings::Paragraph{"No node was measured at more than one load level."});
  else
    loads.items.push_back(load);
  if (!d.load_series.empty()) {
    // the fitted terms (slope, step, intercept, curvature, hysteresis) per node and axis, in mm and N
    Table terms;
    terms.title = "Fitted load-dimension terms of the nominal residual (value +- sigma; mm, mm/N, mm/N^2)";
    terms.header = {"node (mm)", "axis", "n", "term", "value", "sigma"};
    for (const auto& ls : d.load_series)
      for (size_t t = 0; t < ls.terms.size(); ++t) {
        char node[64];
        std::snprintf(node, sizeof node, "(%.0f, %.0f, %.0f)", ls.node_m.x() * 1e3, ls.node_m.y() * 1e3, ls.node_m.z() * 1e3);
        terms.rows.push_back({node, "u" + std::to_string(ls.axis + 1), std::to_string(ls.n), ls.terms[t],
                              fmt(ls.value[t] * 1e3, 4), fmt(ls.sigma[t] * 1e3, 3)});
      }
    loads.items.push_back(terms);
  }
  r.sections.push_back(loads);

  // ---- identifiability -----------------------------------------------------------------------------------------
  ReportSection ident{"Identifiability of the candidates with this plan (condition number " +
                          fmt(d.audit.condition_number, 3) + ")", {}};
  if (!d.audit.names.empty()) {
    Heatmap h;
    h.title = "cosine of the smallest principal angle between sensitivities";
    h.x_label = "candidate";
    h.y_label = "candidate";
    const int n = static_cast<int>(d.audit.names.size());
    for (int i = 0; i < n; ++i) h.x_ticks.push_back(d.audit.names[i]);
    h.y_ticks = h.x_ticks;
    for (int i = 0; i < n; ++i) {
      std::vector<double> row;
      for (int j = 0; j < n; ++j)
        row.push_back(i < d.audit.principal_cos.rows() && j < d.audit.principal_cos.cols() ? d.audit.principal_cos(i, j) : NAN);
      h.values.push_back(row);
    }
    h.unit = "1 = confounded";
    h.vmin = 0;
    h.vmax = 1;
    ident.items.push_back(h);
  }
  Table sep;
  sep.title = "Not separable with this plan";
  sep.header = {"candidate", "candidate", "cos", "what would separate them"};
  for (const auto& p : d.audit.not_separable) sep.rows.push_back({p.a, p.b, fmt(p.cos, 6), p.advice});
  for (const auto& s : d.audit.insensitive) sep.rows.push_back({s, "", "", "this plan does not see it at all"});
  ident.items.push_back(sep);
  r.sections.push_back(ident);

  // ---- verdict ---------------------------------------------------------------------------------------------------
  ReportSection verdict{"Verdict", {recordings::Paragraph{d.verdict}}};
  Table steps;
  steps.title = "Forward selection";
  steps.header = {"added", "BIC", "leave-one-node-out whitened RMS", "leave-one-plane-out whitened RMS"};
  for (const auto& s : d.steps) steps.rows.push_back({s.added, fmt(s.bic, 6), fmt(s.cv_rms, 4), fmt(s.cv_plane_rms, 4)});
  verdict.items.push_back(steps);
  Table params;
  params.title = "Fitted parameters (candidate units)";
  params.header = {"candidate", "location", "parameter", "value", "sigma"};
  const auto& lib = candidate_library();
  size_t k = 0;
  for (int ci : d.final_fit.candidates) {
    const Candidate& cand = lib[ci];
    for (size_t p = 0; p < cand.params.size() && k < d.final_fit.params.size(); ++p, ++k)
      params.rows.push_back({cand.name, cand.location, cand.params[p], fmt(d.final_fit.params[k], 5),
                             k < d.final_fit.sigma.size() ? fmt(d.final_fit.sigma[k], 3) : ""});
  }
  verdict.items.push_back(params);
  r.sections.push_back(verdict);

  // ---- RMSE tables ----------------------------------------------------------------------------------------------
  Table rm;
  rm.title = "RMSE along the load per plane (u2 = 160 / 220 / 280 mm) and direction, mm";
  rm.header = {"direction", "plane", "n", "nominal model", "corrected model, held out"};
  for (const auto& b : d.rmse_nominal) {
    std::string after;
    for (const auto& a : d.rmse_heldout_after)
      if (a.direction == b.direction && a.plane == b.plane) after = fmt(a.rmse_m * 1e3, 4);
    rm.rows.push_back({b.direction, b.plane ? std::to_string(b.plane) : "other", std::to_string(b.n),
                       fmt(b.rmse_m * 1e3, 4), after});
  }
  r.sections.push_back({"How far the gap shrinks", {rm}});

  // ---- residual whiteness ---------------------------------------------------------------------------------------
  {
    ReportSection w{"Is the final residual white? (whitened residual of the final fit)", {}};
    int failed = 0;
    for (const auto& t : d.whiteness.tests) failed += !t.passed;
    w.items.push_back(recordings::Paragraph{
        std::to_string(d.whiteness.tests.size()) + " tests, each at p < " + fmt(d.whiteness.alpha_each, 3) +
        " (Bonferroni: a white residual is flagged at most at " + fmt(d.whiteness.alpha_family, 3) + "). " +
        (failed ? std::to_string(failed) + " failed: structure is left that the selected effects do not absorb."
                : "All passed: no structure left in capture order, between neighbouring nodes or per plane and axis.")});
    Table t;
    t.title = "Whiteness tests (lag-1: autocorrelation, z = rho sqrt(pairs); runs: sign runs; chi2: per plane and axis)";
    t.header = {"test", "where", "n", "statistic", "expected if white", "Durbin-Watson", "z", "p", "passed"};
    for (const auto& x : d.whiteness.tests)
      t.rows.push_back({x.test, x.where, std::to_string(x.n), fmt(x.statistic, 4), fmt(x.expected, 4),
                        x.durbin_watson >= 0 ? fmt(x.durbin_watson, 4) : "", fmt(x.z, 3), fmt(x.p_value, 3), x.passed ? "yes" : "NO"});
    w.items.push_back(t);
    r.sections.push_back(w);
  }

  // ---- which elements could absorb the nominal residual ---------------------------------------------------------
  {
    ReportSection el{"Which legs, joints and links could absorb the nominal residual (projection on each element's sensitivity)", {}};
    if (d.elements.empty()) {
      el.items.push_back(recordings::Paragraph{"Not computed for this model (the thesis's reduced VJM has no per-leg elements)."});
    } else {
      // rows: the element (joint DoF or link) in structural order; columns: the legs
      std::map<std::tuple<int, int, int>, std::string> label;
      std::map<std::pair<std::string, int>, double> cos2;
      for (const auto& e : d.elements) {
        const std::string l = e.name.substr(e.name.find('_') + 1);
        label[{e.kind == "link", e.index, e.dof}] = l;
        cos2[{l, e.leg}] = e.cos2;
      }
      Heatmap h;
      h.title = "share of the whitened nominal residual each element explains alone (cos^2)";
      h.x_label = "leg";
      h.y_label = "element";
      h.x_ticks = {"leg 1", "leg 2", "leg 3"};
      for (const auto& [k, l] : label) {
        h.y_ticks.push_back(l);
        std::vector<double> row;
        for (int leg = 0; leg < 3; ++leg) {
          auto it = cos2.find({l, leg});
          row.push_back(it == cos2.end() ? NAN : it->second);
        }
        h.values.push_back(row);
      }
      h.unit = "cos^2";
      h.vmin = 0;
      h.vmax = 1;
      el.items.push_back(h);
      Table t;
      t.title = "Ranked (first 15): p is the least-squares relative compliance increase (stiffness x 1/(1+p)) it would need alone";
      t.header = {"rank", "element", "location", "cos^2", "p", "sigma of p", "possible (p > -1)"};
      for (size_t i = 0; i < d.elements.size() && i < 15; ++i) {
        const auto& e = d.elements[i];
        t.rows.push_back({std::to_string(i + 1), e.name, e.location, fmt(e.cos2, 4), fmt(e.magnitude, 4), fmt(e.sigma, 3),
                    e.magnitude > -1 ? "yes" : "no: needs a negative compliance"});
      }
      el.items.push_back(t);
    }
    r.sections.push_back(el);
  }

  // ---- design help ---------------------------------------------------------------------------------------------
  if (d.has_design) {
    const DesignReport& g = d.design;
    ReportSection ds{"Design help: what this plan can tell apart and what to add", {}};
    ds.items.push_back(recordings::Paragraph{"This plan (" + std::to_string(g.n_measurements) + " measurements) separates " +
                                             std::to_string(g.n_separable) + " of " + std::to_string(g.n_pairs) +
                                             " candidate pairs (principal cosine <= 0.999). Loading/unloading is not offered: "
                                             "the twin has no hysteresis effect yet."});
    Table t;
    t.title = "Confounded pairs and the cheapest addition that separates them";
    t.header = {"candidate", "candidate", "cos now", "cheapest addition", "extra measurements", "cos after it"};
    for (const auto& p : g.confounded)
      t.rows.push_back({p.a, p.b, fmt(p.cos, 6), p.cheapest >= 0 ? g.additions[p.cheapest].description : "none of these (no load plan)",
                        p.cheapest >= 0 ? std::to_string(g.additions[p.cheapest].extra_measurements) : "",
                        p.cheapest >= 0 ? fmt(p.cos_after[p.cheapest], 6) : ""});
    ds.items.push_back(t);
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
    r.sections.push_back(ds);
  }
  return r;
}

}  // namespace stiffscope::app
