// analysis/candidates.cc - the candidate table (candidates.hpp, analysis/EFFECTS.md "Candidate library"): its checks, priors
// and statements; its entries come from the registry of effects (effect.hpp, analysis/src/effects/).
#include "stiffscope/analysis/candidates.hpp"

#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>
#include <stdexcept>

#include "stiffscope/analysis/effect.hpp"
#include "stiffscope/core/text.hpp"

namespace stiffscope::analysis {
namespace {
// The soft edges of a flat prior: normal tails of this share of the range's width outside it.
constexpr double kPriorTail = 0.05;
double flat_with_tails(double u, double a, double b, double* curvature) {
  const double w = b - a, tau = kPriorTail * w, d = u < a ? a - u : u > b ? u - b : 0;
  if (curvature) *curvature = d > 0 ? 1 / (tau * tau) : 0;
  return -std::log(w + std::sqrt(2 * M_PI) * tau) - 0.5 * (d / tau) * (d / tau);
}
}  // namespace

double log_prior_density(const CandidateParam& q, double v, double* curvature) {
  double a = q.plausible_lower, b = q.plausible_upper;
  if (!(std::isfinite(a) && std::isfinite(b))) a = q.lower, b = q.upper;
  const bool normal = q.prior == CandidateParam::Prior::Normal || !(std::isfinite(a) && std::isfinite(b) && b > a);
  if (normal) {
    const double sd = q.prior == CandidateParam::Prior::Normal && q.prior_sd > 0 ? q.prior_sd : 10;
    if (curvature) *curvature = 1 / (sd * sd);
    return -0.5 * (v / sd) * (v / sd) - std::log(sd * std::sqrt(2 * M_PI));
  }
  if (q.prior == CandidateParam::Prior::LogStiffness) {
    // u = log(1 + p) flat over [log(1 + a), log(1 + b)]; p(v) = p_u(u) / (1 + v)
    const double x = std::max(v, -1 + 1e-9), u = std::log1p(x);
    double cu = 0;
    const double lu = flat_with_tails(u, std::log1p(a), std::log1p(b), &cu);
    // curvature -d2/dv2 [lu(u(v)) - log(1+v)] = (-lu'' + lu' - 1) / (1+v)^2; lu' = +-d/tau^2 in the tails, 0 inside
    const double la = std::log1p(a), lb = std::log1p(b), tau = kPriorTail * (lb - la);
    const double dlu = u < la ? (la - u) / (tau * tau) : u > lb ? -(u - lb) / (tau * tau) : 0;
    if (curvature) *curvature = std::max(0.0, (cu + dlu - 1) / ((1 + x) * (1 + x)));
    return lu - std::log1p(x);
  }
  return flat_with_tails(v, a, b, curvature);
}

std::string prior_text(const CandidateParam& q) {
  char b[160];
  double lo = q.plausible_lower, hi = q.plausible_upper;
  if (!(std::isfinite(lo) && std::isfinite(hi))) lo = q.lower, hi = q.upper;
  std::string what;
  if (q.prior == CandidateParam::Prior::Normal && q.prior_sd > 0) {
    std::snprintf(b, sizeof b, "normal, mean 0, sd %.3g %s", q.prior_sd, q.unit.c_str());
    what = b;
  } else if (!(std::isfinite(lo) && std::isfinite(hi) && hi > lo)) {
    std::snprintf(b, sizeof b, "normal, mean 0, sd 10 %s (no plausible range in the table)", q.unit.c_str());
    what = b;
  } else if (q.prior == CandidateParam::Prior::LogStiffness) {
    std::snprintf(b, sizeof b, "stiffness factor log-uniform over %.3g-%.3g x", 1 / (1 + hi), 1 / (1 + lo));
    what = b;
  } else {
    std::snprintf(b, sizeof b, "uniform over %.3g to %.3g %s", lo, hi, q.unit.c_str());
    what = b;
  }
  return q.prior_reason.empty() ? what : what + " (" + q.prior_reason + ")";
}

std::string DeviceStatement::text() const {
  std::string s = quantity + " ";
  if (at_bound || !std::isfinite(sigma) || sigma <= 0) {
    const int digits = value == 0 ? 2 : std::max(0, 2 - static_cast<int>(std::floor(std::log10(std::abs(value)))));
    s += core::fixed(value, std::max(0, digits)) + " " + unit + (at_bound ? " (at its fit bound: no interior uncertainty)" : " (uncertainty not identifiable)");
  } else {
    const int digits = std::max(0, 1 - static_cast<int>(std::floor(std::log10(sigma))));  // two significant digits of sigma
    s += core::fixed(value, std::max(0, digits)) + " \u00b1 " + core::fixed(sigma, std::max(0, digits)) + " " + unit;
  }
  if (std::isfinite(nominal) && nominal != 0) {
    const double r = value / nominal;
    char b[96];
    std::snprintf(b, sizeof b, ", %.3g \u00d7 the %s value %.4g", r, nominal_source.c_str(), nominal);
    s += b;
  }
  return s;
}

int CandidateTable::find(const std::string& name) const {
  for (size_t i = 0; i < entries.size(); ++i)
    if (entries[i].name == name) return static_cast<int>(i);
  return -1;
}

int CandidateTable::add(Candidate c) {
  if (c.name.empty() || find(c.name) >= 0) throw std::invalid_argument("candidate '" + c.name + "' is unnamed or already in the table");
  if (!c.apply || !c.state || c.params.empty())
    throw std::invalid_argument("candidate '" + c.name + "' needs parameters, an apply and a state function");
  entries.push_back(std::move(c));
  return static_cast<int>(entries.size() - 1);
}

std::vector<int> CandidateTable::selection_pool() const {
  std::vector<int> v;
  for (size_t i = 0; i < entries.size(); ++i)
    if (entries[i].in_selection) v.push_back(static_cast<int>(i));
  return v;
}

std::vector<int> CandidateTable::elements() const {
  std::vector<int> v;
  for (size_t i = 0; i < entries.size(); ++i)
    if (!entries[i].element.empty()) v.push_back(static_cast<int>(i));
  return v;
}

// The registry's table (effect.hpp): every registered effect's candidates, in registry order.
const CandidateTable& candidate_library() { return registered_candidates(); }

int find_candidate(const std::string& name) { return candidate_library().find(name); }

void check_candidate_set(const CandidateTable& table, const std::vector<int>& set, const char* where, bool allow_empty) {
  if (set.empty() && !allow_empty) throw std::invalid_argument(std::string(where) + ": the candidate list is empty");
  std::set<int> seen;
  for (int c : set) {
    if (c < 0 || c >= static_cast<int>(table.size()))
      throw std::invalid_argument(std::string(where) + ": candidate index " + std::to_string(c) + " is not in the library");
    if (!seen.insert(c).second)
      throw std::invalid_argument(std::string(where) + ": candidate " + table[c].name + " appears twice in the list");
  }
}

std::vector<int> parse_candidate_list(const CandidateTable& table, const std::string& list) {
  std::vector<int> out;
  std::string item;
  std::istringstream in(list);
  while (std::getline(in, item, ',')) {
    if (item.empty()) continue;
    const int c = table.find(item);
    if (c < 0) {
      std::string names;
      for (const auto& k : table.entries)
        if (k.in_selection) names += (names.empty() ? "" : ", ") + k.name;
      throw std::invalid_argument("unknown candidate '" + item + "' (known: " + names + ", and per-leg link elements such as l3_GJ_leg2)");
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace stiffscope::analysis
