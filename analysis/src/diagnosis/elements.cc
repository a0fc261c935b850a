// analysis/diagnosis/elements.cc - stage 7: element projections (diagnosis/elements.hpp).
#include "stiffscope/analysis/diagnosis/elements.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace stiffscope::analysis {

std::vector<std::vector<Vec3>> element_sensitivities(const CampaignModel& model, std::vector<int>* elements) {
  std::vector<int> el;
  for (int c : model.table().elements())
    if (model.applicable(c)) el.push_back(c);
  if (elements) *elements = el;
  std::vector<std::vector<Vec3>> out;
  for (int c : el) {
    const Eigen::MatrixXd j = model.raw_jacobian({c}, {0.0});
    std::vector<Vec3> s(model.size());
    for (size_t i = 0; i < model.size(); ++i) s[i] = j.block<3, 1>(3 * i, 0);
    out.push_back(s);
  }
  return out;
}

ElementEvidence element_projections(const CampaignModel& model, const std::vector<Vec3>& residual) {
  ElementEvidence ev;
  if (model.context().kind == ModelKind::VjmThesis) return ev;  // no per-leg elements in the reduced model
  const CandidateTable& table = model.table();
  const StatementContext sc = model.statement_context();
  std::vector<int> el;
  const auto sens = element_sensitivities(model, &el);
  const Eigen::VectorXd r = model.whiten(residual);
  const double rr = r.squaredNorm();
  std::vector<Eigen::VectorXd> white(el.size());
  for (size_t x = 0; x < el.size(); ++x) white[x] = model.whiten(sens[x]);
  std::vector<bool> seen(el.size());
  for (size_t x = 0; x < el.size(); ++x) {
    const CandidateParam& q = table[el[x]].params[0];
    const double reach = std::max(std::abs(q.plausible_lower), std::abs(q.plausible_upper));
    seen[x] = white[x].norm() * (std::isfinite(reach) ? reach : 1.0) >= 1;
  }
  for (size_t x = 0; x < el.size(); ++x) {
    const Candidate& c = table[el[x]];
    const Eigen::VectorXd& s = white[x];
    const double ss = s.squaredNorm(), sr = s.dot(r);
    if (!seen[x]) {
      ev.unseen.push_back(c.name);
      continue;
    }
    ElementProjection e;
    e.candidate = el[x];
    e.name = c.name;
    e.kind = c.effect == "joint_stiffness" ? "joint" : "link";
    e.element = c.element;
    e.location = c.location;
    e.leg = c.leg;
    e.cos2 = ss > 0 && rr > 0 ? sr * sr / (ss * rr) : 0;
    e.magnitude = ss > 0 ? sr / ss : 0;
    e.sigma = ss > 0 ? 1 / std::sqrt(ss) : std::numeric_limits<double>::infinity();
    e.plausible_lower = c.params[0].plausible_lower;
    e.plausible_upper = c.params[0].plausible_upper;
    e.plausible_magnitude = std::clamp(e.magnitude, e.plausible_lower, e.plausible_upper);
    e.plausible_share = rr > 0 ? (2 * e.plausible_magnitude * sr - e.plausible_magnitude * e.plausible_magnitude * ss) / rr : 0;
    e.offered = ss > 0 && e.magnitude >= e.plausible_lower && e.magnitude <= e.plausible_upper;
    e.physically_possible = e.magnitude > -1;
    const double p = e.offered ? e.magnitude : e.plausible_magnitude;
    const double none = std::nan("");
    const std::vector<DeviceStatement> st = c.state(&p, e.offered ? &e.sigma : &none, {false}, sc);
    if (!st.empty()) e.statement = st[0];
    for (size_t y = 0; y < el.size(); ++y) {
      const double ny = white[y].norm();
      if (y == x || !seen[y] || !(ss > 0) || !(ny > 0)) continue;
      if (std::abs(s.dot(white[y])) / (std::sqrt(ss) * ny) > 0.999) e.equivalents.push_back(table[el[y]].name);
    }
    ev.ranked.push_back(e);
  }
  // By the plausible share; equal shares (exact equivalents) list a link element before a joint, then table order.
  auto key = [&](const ElementProjection& e) { return std::round(e.plausible_share * 1e6); };
  std::stable_sort(ev.ranked.begin(), ev.ranked.end(), [&](const ElementProjection& a, const ElementProjection& b) {
    if (key(a) != key(b)) return key(a) > key(b);
    return (a.kind == "link") > (b.kind == "link");
  });
  // The best account: the first offered; prefer the grouped element when it does nearly as well as a per-leg one.
  for (size_t i = 0; i < ev.ranked.size(); ++i)
    if (ev.ranked[i].offered) {
      ev.best_offered = static_cast<int>(i);
      break;
    }
  if (ev.best_offered >= 0 && ev.ranked[ev.best_offered].leg >= 0)
    for (size_t i = 0; i < ev.ranked.size(); ++i)
      if (ev.ranked[i].offered && ev.ranked[i].leg < 0 && ev.ranked[i].element == ev.ranked[ev.best_offered].element &&
          ev.ranked[i].plausible_share >= 0.9 * ev.ranked[ev.best_offered].plausible_share) {
        ev.best_offered = static_cast<int>(i);
        break;
      }
  // Too soft: nothing offered, and what the plausible ranges can do is stiffen.
  if (ev.best_offered < 0 && !ev.ranked.empty()) {
    for (size_t i = 0; i < ev.ranked.size() && ev.stiffen.size() < 5; ++i)
      if (ev.ranked[i].plausible_magnitude < 0 && ev.ranked[i].plausible_share > 0) ev.stiffen.push_back(static_cast<int>(i));
    ev.model_too_soft = !ev.stiffen.empty() && ev.ranked[0].plausible_magnitude < 0;
  }
  return ev;
}

}  // namespace stiffscope::analysis
