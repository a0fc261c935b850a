// The acceptance test's page (report/verify_report.hpp).
#include "stiffscope/report/verify_report.hpp"

#include <algorithm>

namespace stiffscope::report {

namespace {

LinePlot::Series points(const std::string& name, const std::vector<VerifyPoint>& pts) {
  LinePlot::Series s;
  s.name = name;
  s.points_only = true;
  for (const auto& p : pts) s.x.push_back(p.length_mm), s.y.push_back(p.error_um), s.y_err.push_back(p.sigma_um);
  return s;
}

LinePlot::Series level(const std::string& name, double x0, double x1, double y) {
  LinePlot::Series s;
  s.name = name;
  s.x = {x0, x1};
  s.y = {y, y};
  return s;
}

}  // namespace

Report verify_report(const VerifyReportData& d) {
  Report r;
  r.title = std::string("stiffscope verify: ") + (d.pass ? "PASS" : "FAIL");
  r.summary.push_back(d.pass ? "The rig measures as it states: every figure is within its limit." : d.causes.front());
  r.summary.push_back("Rig file " + d.rig + ", target file " + d.target + ".");
  ReportSection verdict{"Verdict", {}, "verdict"};
  verdict.items.push_back(Paragraph{d.pass ? "PASS" : "FAIL: " + d.causes.front(), d.pass ? "verdict" : "warning"});
  if (d.causes.size() > 1) verdict.items.push_back(List{"Also seen", {d.causes.begin() + 1, d.causes.end()}, "note"});
  verdict.items.push_back(Paragraph{"Each figure is given with its stated standard uncertainty u (the detector's covariance through the "
                                    "pose fit or the triangulation, the encoders' resolution, and the rig's calibration covariance when "
                                    "the rig file has one). A limit not set by the lab is 4 u.",
                                    "note"});
  r.sections.push_back(verdict);
  Table t{"Figures", {"figure", "value", "u", "limit", "unit", "judged"}, {}};
  for (const auto& f : d.figures)
    t.rows.push_back({f.name, shown_number(f.value), shown_number(f.sigma), shown_number(f.limit), f.unit, f.exceeded ? "exceeded" : "ok"});
  r.sections.push_back({"Figures", {t}, "figures"});
  double x1 = 1;
  for (const auto& p : d.moves) x1 = std::max(x1, p.length_mm);
  LinePlot moves{"Length measurement error of each move against the encoders", "length moved (mm)", "error (um)", {}};
  moves.series.push_back(points("moves, +- u", d.moves));
  moves.series.push_back(level("+ limit", 0, x1, d.length_limit_um));
  moves.series.push_back(level("- limit", 0, x1, -d.length_limit_um));
  double c1 = 1;
  for (const auto& p : d.circles) c1 = std::max(c1, p.length_mm);
  LinePlot circles{"Circle distances against the target file", "distance (mm)", "error (um)", {points("distances, +- u", d.circles)}};
  circles.series.push_back(level("+ limit", 0, c1, d.circle_limit_um));
  circles.series.push_back(level("- limit", 0, c1, -d.circle_limit_um));
  r.sections.push_back({"Length error against length", {moves, circles}, "lengths"});
  return r;
}

}  // namespace stiffscope::report
