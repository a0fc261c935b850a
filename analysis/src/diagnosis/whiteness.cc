// analysis/diagnosis/whiteness.cc - stage 6: residual whiteness tests (diagnosis/whiteness.hpp).
#include "stiffscope/analysis/diagnosis/whiteness.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "stiffscope/analysis/diagnosis/fit.hpp"
#include "stiffscope/analysis/statistics.hpp"
#include "stiffscope/core/text.hpp"

namespace stiffscope::analysis {

const char* whiteness_state_name(WhitenessState s) {
  return s == WhitenessState::White ? "white" : s == WhitenessState::NotWhite ? "not white" : "not tested";
}

namespace {

const char* kAx[3] = {"u1", "u2", "u3"};

// Capture order: lag-1 autocorrelation (with Durbin-Watson) and a runs test of the signs, per axis; returns the number
// of known residual components.
int capture_order_tests(const std::vector<Measurement>& ms, const std::vector<Vec3>& e, Whiteness& w) {
  const size_t n = ms.size();
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return ms[a].capture_index < ms[b].capture_index; });
  int n_known = 0;
  for (int a = 0; a < 3; ++a) {
    std::vector<double> s;
    for (size_t i : order)
      if (component_known(ms[i], a)) s.push_back(e[i][a]);
    n_known += static_cast<int>(s.size());
    const int m = static_cast<int>(s.size());
    if (m < 10) continue;
    double ss = 0, lag = 0, dd = 0;
    int runs = 1, pos = 0;
    for (int t = 0; t < m; ++t) {
      ss += s[t] * s[t];
      pos += s[t] > 0;
      if (t > 0) {
        lag += s[t] * s[t - 1];
        dd += (s[t] - s[t - 1]) * (s[t] - s[t - 1]);
        runs += (s[t] > 0) != (s[t - 1] > 0);
      }
    }
    WhitenessTest lt;
    lt.test = "lag1_capture_order";
    lt.where = std::string("capture order, ") + kAx[a];
    lt.n = m - 1;
    lt.statistic = ss > 0 ? (lag / (m - 1)) / (ss / m) : 0;
    lt.durbin_watson = ss > 0 ? dd / ss : 2;
    lt.z = lt.statistic * std::sqrt(m - 1.0);
    lt.p_value = normal_two_sided_p(lt.z);
    w.tests.push_back(lt);
    const double np = pos, nn = m - pos;
    if (np > 0 && nn > 0) {
      WhitenessTest rt;
      rt.test = "runs_capture_order";
      rt.where = lt.where;
      rt.n = m;
      rt.statistic = runs;
      rt.expected = 2 * np * nn / m + 1;
      const double var = (rt.expected - 1) * (rt.expected - 2) / (m - 1);
      rt.z = var > 0 ? (runs - rt.expected) / std::sqrt(var) : 0;
      rt.p_value = normal_two_sided_p(rt.z);
      w.tests.push_back(rt);
    }
  }
  return n_known;
}

// Neighbouring nodes: same direction, load level and repetition at nodes no farther apart than 1.01 x the nearer
// one's nearest-neighbour distance.
void neighbour_tests(const CampaignModel& eng, const std::vector<Vec3>& e, Whiteness& w) {
  const auto& ms = eng.measurements();
  const size_t n = ms.size();
  const auto& nodes = eng.nodes();
  std::vector<double> nn(nodes.size(), std::numeric_limits<double>::infinity());
  for (size_t a = 0; a < nodes.size(); ++a)
    for (size_t b = 0; b < nodes.size(); ++b)
      if (a != b) nn[a] = std::min(nn[a], (nodes[a] - nodes[b]).norm());
  for (int a = 0; a < 3; ++a) {
    double lag = 0, ss = 0;
    int pairs = 0, cnt = 0;
    for (size_t i = 0; i < n; ++i) {
      if (!component_known(ms[i], a)) continue;
      ss += e[i][a] * e[i][a];
      ++cnt;
      for (size_t j = i + 1; j < n; ++j) {
        const int ni = eng.node_of()[i], nj = eng.node_of()[j];
        if (ni == nj || !component_known(ms[j], a) || ms[i].direction != ms[j].direction || ms[i].repetition != ms[j].repetition ||
            std::abs(ms[i].load_level_n - ms[j].load_level_n) > 1e-6)
          continue;
        if ((nodes[ni] - nodes[nj]).norm() > 1.01 * std::min(nn[ni], nn[nj])) continue;
        lag += e[i][a] * e[j][a];
        ++pairs;
      }
    }
    if (pairs < 10) continue;
    WhitenessTest t;
    t.test = "lag1_neighbouring_nodes";
    t.where = std::string("neighbouring nodes, ") + kAx[a];
    t.n = pairs;
    t.statistic = ss > 0 ? (lag / pairs) / (ss / cnt) : 0;
    t.z = t.statistic * std::sqrt(static_cast<double>(pairs));  // distinct pairs of iid terms: var(sum) = pairs
    t.p_value = normal_two_sided_p(t.z);
    w.tests.push_back(t);
  }
}

// chi2 per u2 plane and axis (upper tail, Wilson-Hilferty), dof shared out pro rata for the k fitted parameters.
void plane_chi2_tests(const std::vector<Measurement>& ms, const std::vector<Vec3>& e, int k, int n_known, Whiteness& w) {
  std::map<std::pair<int, int>, std::pair<double, int>> acc;
  for (size_t i = 0; i < ms.size(); ++i)
    for (int a = 0; a < 3; ++a)
      if (component_known(ms[i], a)) {
        auto& g = acc[{plane_of(ms[i].node_m), a}];
        g.first += e[i][a] * e[i][a];
        g.second++;
      }
  const double keep = n_known > 0 ? std::max(0.0, 1.0 - static_cast<double>(k) / n_known) : 1.0;
  static const char* kPlane[4] = {"nodes off the u2 planes", "plane u2 = 160 mm", "plane u2 = 220 mm", "plane u2 = 280 mm"};
  for (const auto& [key, v] : acc) {
    if (v.second < 3) continue;
    WhitenessTest t;
    t.test = "chi2_plane_axis";
    t.where = std::string(kPlane[key.first]) + ", " + kAx[key.second];
    t.n = v.second;
    t.statistic = v.first;
    t.expected = std::max(1.0, v.second * keep);
    t.z = chi2_upper_z(v.first, t.expected);
    t.p_value = normal_upper_p(t.z);
    w.tests.push_back(t);
  }
}

}  // namespace

Whiteness residual_whiteness(const CampaignModel& eng, const std::vector<Vec3>& pred, int k, double alpha) {
  const auto& ms = eng.measurements();
  const Eigen::VectorXd we = eng.whitened_residual(pred);
  std::vector<Vec3> e(ms.size());
  for (size_t i = 0; i < ms.size(); ++i) e[i] = we.segment<3>(3 * i);
  Whiteness w;
  w.alpha_family = alpha;
  const int n_known = capture_order_tests(ms, e, w);
  neighbour_tests(eng, e, w);
  plane_chi2_tests(ms, e, k, n_known, w);
  w.alpha_each = w.tests.empty() ? alpha : alpha / static_cast<double>(w.tests.size());
  bool white = true;
  for (auto& t : w.tests) {
    t.passed = t.p_value >= w.alpha_each;
    white = white && t.passed;
  }
  if (w.tests.empty()) {
    w.state = WhitenessState::NotTested;
    w.explanation = "not tested: too few residual components per test (a lag-1 or runs test needs 10, a chi2 per plane 3)";
  } else {
    w.state = white ? WhitenessState::White : WhitenessState::NotWhite;
    w.explanation = std::to_string(w.tests.size()) + " tests, each at p < " + core::fixed(w.alpha_each, 6).substr(0, 8) +
                    (white ? ": none finds structure in capture order, between neighbouring nodes or per plane and axis"
                           : ": structure is left that the selected effects do not absorb");
  }
  return w;
}

Whiteness residual_whiteness(const DiagnosisContext& ctx, const std::vector<int>& set, const std::vector<double>& params,
                             double alpha_family) {
  const CampaignModel model(ctx);
  return residual_whiteness(model, model.predict(set, params.data()), model.nparams(set), alpha_family);
}

}  // namespace stiffscope::analysis
