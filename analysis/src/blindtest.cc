// analysis/blindtest.cc - truth generator, out-of-library shapes, scoring and summary of the blind test (blindtest.hpp).
#include "stiffscope/analysis/blindtest.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>

#include "stiffscope/analysis/statistics.hpp"

namespace stiffscope::analysis {
namespace {

using nlohmann::json;

double rms_diff(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]).squaredNorm();
  return std::sqrt(s / (3.0 * static_cast<double>(a.size())));
}

}  // namespace

std::vector<Vec3> out_of_library_shape(int shape, int axis, const Campaign& c, std::string* name) {
  if (shape < 0 || shape >= kOutOfLibraryShapes || axis < 0 || axis > 2) throw std::invalid_argument("no such out-of-library shape");
  static const char* kName[kOutOfLibraryShapes] = {"load-independent bowl offset",
                                                   "position-dependent compliance (quadratic in the node coordinates)",
                                                   "displacement growing with the cube of the load (softening)"};
  if (name) *name = kName[shape];
  std::vector<Vec3> add(c.measurements.size(), Vec3::Zero());
  for (size_t i = 0; i < add.size(); ++i) {
    const auto& x = c.measurements[i];
    const double a = (x.node_m.x() - 0.22) / 0.06, b = (x.node_m.y() - 0.22) / 0.06, z = (x.node_m.z() - 0.22) / 0.06;
    if (shape == 0) add[i][axis] = a * a - z * z + a * z;
    else if (shape == 1) add[i] = (a * z + b * b - 0.5) * x.load_n / 6.867;
    else add[i] = x.load_n * std::pow(x.load_n.norm() / 6.867, 2) * (1 + 0.5 * a);
  }
  double s = 0;
  for (const Vec3& v : add) s += v.squaredNorm();
  const double r = std::sqrt(s / (3.0 * static_cast<double>(add.size())));
  for (Vec3& v : add) v /= r;
  return add;
}

EquivalenceClasses::EquivalenceClasses(const Identifiability& audit) {
  std::map<std::string, std::string> parent;
  std::function<std::string(const std::string&)> root = [&](const std::string& n) -> std::string {
    auto it = parent.find(n);
    if (it == parent.end() || it->second == n) return n;
    return it->second = root(it->second);
  };
  for (const std::string& n : audit.names) parent[n] = n;
  for (const auto& p : audit.not_separable) {
    const std::string a = root(p.a), b = root(p.b);
    if (a == b) continue;
    // the representative is the one earlier in the audit's (table) order
    const auto ia = std::find(audit.names.begin(), audit.names.end(), a), ib = std::find(audit.names.begin(), audit.names.end(), b);
    if (ia < ib) parent[b] = a;
    else parent[a] = b;
  }
  for (const std::string& n : audit.names) rep_[n] = root(n);
}

std::string EquivalenceClasses::of(const std::string& name) const {
  const auto it = rep_.find(name);
  return it == rep_.end() ? name : it->second;
}

void TruthOptions::check() const {
  if (!(sigma_m > 0)) throw std::invalid_argument("sigma_m must be positive");
  if (!(min_sigma > 0 && max_sigma >= min_sigma)) throw std::invalid_argument("min_sigma/max_sigma must satisfy 0 < min <= max");
  if (!(p_null >= 0 && p_one >= 0 && p_two >= 0 && p_null + p_one + p_two <= 1))
    throw std::invalid_argument("p_null, p_one, p_two must be shares summing to at most 1");
}

BlindTruth draw_truth(const CampaignModel& base, const Identifiability& audit, const std::vector<int>& pool_in,
                      const TruthOptions& opt, std::mt19937_64& rng, std::vector<Vec3>* clean_out) {
  opt.check();
  const CandidateTable& table = base.table();
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> n01(0, 1);
  const double sigma = opt.sigma_m;
  const std::vector<Vec3>& nominal = base.nominal();
  std::vector<int> pool;
  for (int c : pool_in)
    if (base.applicable(c) && audit.index_of(c) >= 0 && !audit.is_insensitive(table[c].name)) pool.push_back(c);
  BlindTruth tr;
  const double r = u01(rng);
  tr.kind = r < opt.p_null ? "null" : r < opt.p_null + opt.p_one ? "library1" : r < opt.p_null + opt.p_one + opt.p_two ? "library2" : "outside";
  std::vector<Vec3> clean = nominal;
  if ((tr.kind == "library1" || tr.kind == "library2") && !pool.empty()) {
    const size_t n = tr.kind == "library1" ? 1 : 2;
    for (int attempt = 0; tr.set.size() < n && attempt < 1000; ++attempt) {
      const int c = pool[static_cast<size_t>(u01(rng) * pool.size()) % pool.size()];
      if (std::find(tr.set.begin(), tr.set.end(), c) != tr.set.end()) continue;
      bool clash = false;  // never two effects that this plan cannot separate
      for (int x : tr.set) clash = clash || audit.cos(x, c) > kNotSeparableCos;
      if (clash) continue;
      const Candidate& cand = table[c];
      std::vector<double> p(cand.params.size());
      // stiffness candidates soften (the thesis's device was stiffer than its model), bounded ones are >= 0
      for (double& x : p) x = cand.draw_positive ? std::abs(n01(rng)) + 0.2 : n01(rng);
      double mag = opt.min_sigma + (opt.max_sigma - opt.min_sigma) * u01(rng);
      try {
        const double r1 = rms_diff(base.predict({c}, p.data()), nominal);
        if (!(r1 > 0)) continue;
        for (double& x : p) x *= mag * sigma / r1;  // to the target magnitude (one correction step for the non-linear ones)
        const double r2 = rms_diff(base.predict({c}, p.data()), nominal);
        if (!(r2 > 0)) continue;
        for (double& x : p) x *= mag * sigma / r2;
        double pmax = 0;
        for (double x : p) pmax = std::max(pmax, std::abs(x));
        if (pmax > cand.draw_cap) {  // keep it physical (encoder offsets barely change the compliance)
          for (double& x : p) x *= cand.draw_cap / pmax;
          mag = rms_diff(base.predict({c}, p.data()), nominal) / sigma;
        }
      } catch (const std::exception&) {
        continue;  // the value that would show at this magnitude leaves no model (a link with almost no stiffness)
      }
      bool inside = true;  // a truth the fit cannot reach, or no device would have, is drawn again
      for (size_t q = 0; q < p.size(); ++q) {
        const CandidateParam& cp = cand.params[q];
        inside = inside && p[q] >= std::max(cp.lower, cp.plausible_lower) && p[q] <= std::min(cp.upper, cp.plausible_upper);
      }
      if (!inside) continue;
      tr.set.push_back(c);
      tr.params.insert(tr.params.end(), p.begin(), p.end());
      tr.magnitude_sigma.push_back(mag);
    }
    if (tr.set.size() < n) throw std::runtime_error("blindtest: no drawable candidate in the pool for this plan");
    clean = base.predict(tr.set, tr.params.data());
  } else if (tr.kind == "outside") {
    const int shape = static_cast<int>(u01(rng) * kOutOfLibraryShapes) % kOutOfLibraryShapes;
    const int axis = static_cast<int>(u01(rng) * 3) % 3;
    const std::vector<Vec3> add = out_of_library_shape(shape, axis, base.campaign(), &tr.outside);
    const double mag = opt.min_sigma + (opt.max_sigma - opt.min_sigma) * u01(rng);
    for (size_t i = 0; i < add.size(); ++i) clean[i] += mag * sigma * add[i];
    tr.magnitude_sigma.push_back(mag);
  }
  if (clean_out) *clean_out = clean;
  return tr;
}

Campaign noisy_campaign(const Campaign& base, const std::vector<Vec3>& clean, double sigma_m, std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0, 1);
  Campaign c = base;
  for (size_t i = 0; i < clean.size(); ++i) {
    Measurement& x = c.measurements[i];
    x.displacement_m = clean[i];
    for (int a = 0; a < 3; ++a) x.displacement_m[a] += sigma_m * n01(rng);
    x.has_rotation = false;  // the diagnosis reads translations; the key hides nothing in the rotations
    x.rotation_rad = Vec3::Zero();
    Mat6 cov = Mat6::Identity() * sigma_m * sigma_m;
    x.covariance = cov;
  }
  c.cross_covariances.clear();
  return c;
}

json truth_key(const CandidateTable& table, int trial, const BlindTruth& t) {
  json key{{"trial", trial}, {"kind", t.kind}, {"magnitude_sigma", t.magnitude_sigma}, {"effects", json::array()}};
  for (size_t k = 0, o = 0; k < t.set.size(); ++k) {
    const Candidate& c = table[t.set[k]];
    std::vector<double> p(t.params.begin() + o, t.params.begin() + o + c.params.size());
    o += c.params.size();
    key["effects"].push_back({{"name", c.name}, {"location", c.location}, {"params", p}});
  }
  if (!t.outside.empty()) key["outside"] = t.outside;
  return key;
}

BlindVerdict read_verdict(const json& d) {
  BlindVerdict v;
  for (const json& e : d.at("fit").at("effects")) {
    v.found.push_back(e.at("name"));
    v.params.emplace_back();
    v.sigma.emplace_back();
    for (const json& p : e.at("params")) {
      v.params.back().push_back(p.at("value"));
      v.sigma.back().push_back(p.at("sigma").is_number() ? p.at("sigma").get<double>() : std::nan(""));
    }
  }
  v.explained = d.at("explained");
  v.not_white = d.at("residual_whiteness").at("state") == "not white";
  v.heldout_after_m = d.at("how_far").at("heldout_rmse_after_mm").get<double>() * 1e-3;
  v.gap_closed = d.at("how_far").at("gap_closed");
  v.text = d.at("verdict").at("text");
  if (d.contains("accounts"))
    for (const json& a : d.at("accounts").at("reported")) {
      BlindVerdict::ReportedAccount r;
      r.probability = a.at("probability");
      r.sets.emplace_back();
      for (const json& e : a.at("effects")) r.sets.back().push_back(e.at("name"));
      for (const json& eq : a.at("equivalents")) r.sets.push_back(eq.get<std::vector<std::string>>());
      v.accounts.push_back(r);
    }
  return v;
}

json score_trial(const CampaignModel& base, const EquivalenceClasses& eq, const BlindTruth& tr, const std::vector<Vec3>& clean,
                 const BlindVerdict& d, double sigma_m) {
  const CandidateTable& table = base.table();
  std::vector<std::string> truth_classes, found_classes;
  for (int c : tr.set) truth_classes.push_back(eq.of(table[c].name));
  for (const std::string& n : d.found) found_classes.push_back(eq.of(n));
  std::vector<std::string> ts = truth_classes, fs = found_classes;
  std::sort(ts.begin(), ts.end());
  std::sort(fs.begin(), fs.end());
  const bool library = tr.kind == "library1" || tr.kind == "library2";
  const bool attributed = library && ts == fs && d.explained;
  const bool top1 = library && !found_classes.empty() &&
                    std::find(truth_classes.begin(), truth_classes.end(), found_classes[0]) != truth_classes.end();
  json cover = json::array();
  if (attributed) {
    // The true values in the found candidates' own parameters: the found set fitted to the noise-free truth (the
    // truth itself when the same candidates were found; an exact equivalent's values otherwise).
    std::vector<int> found;
    for (const std::string& n : d.found) found.push_back(table.find(n));
    bool known = true;
    for (int c : found) known = known && c >= 0;
    if (known) {
      Campaign exact = base.campaign();
      for (size_t i = 0; i < clean.size(); ++i) exact.measurements[i].displacement_m = clean[i];
      DiagnosisContext ctx = base.context();
      ctx.campaign = &exact;
      const CampaignModel m(ctx);
      std::vector<double> warm;
      for (const auto& p : d.params) warm.insert(warm.end(), p.begin(), p.end());
      const FitResult f = fit_candidates(m, found, {}, warm, false);
      size_t o = 0;
      for (size_t k = 0; k < found.size(); ++k)
        for (size_t i = 0; i < d.params[k].size(); ++i, ++o) {
          const double est = d.params[k][i], s = d.sigma[k][i], truth = f.params[o];
          cover.push_back({{"effect", d.found[k]}, {"truth", truth}, {"estimate", est},
                           {"sigma", std::isfinite(s) ? json(s) : json(nullptr)},
                           {"inside_90", std::isfinite(s) && std::abs(est - truth) <= 1.6449 * s}});
        }
    }
  }
  // The truth's account among the reported ones (library and null truths): one of the sets an account stands for
  // has the truth's classes (the null truth's account is the empty one).
  json accounts = json::array();
  bool truth_reported = false;
  auto classes_of = [&](const std::vector<std::string>& names) {
    std::vector<std::string> c;
    for (const std::string& n : names) c.push_back(eq.of(n));
    std::sort(c.begin(), c.end());
    return c;
  };
  for (const auto& a : d.accounts) {
    bool is_truth = false;
    for (const auto& set : a.sets) is_truth = is_truth || classes_of(set) == ts;
    truth_reported = truth_reported || is_truth;
    accounts.push_back({{"probability", a.probability}, {"truth", is_truth}});
  }
  return {{"attributed", attributed},
          {"truth_account_reported", (library || tr.kind == "null") && truth_reported},
          {"accounts", accounts},
          {"location_top1", top1},
          {"false_alarm", tr.kind == "null" && (!d.found.empty() || !d.explained)},
          {"outside_left_unexplained", tr.kind == "outside" && !d.explained},
          {"residual_not_white", d.not_white},
          {"heldout_rmse_over_sigma", d.heldout_after_m / sigma_m},
          {"gap_closed", d.gap_closed},
          {"params", cover}};
}

json blindtest_definitions() {
  return {{"truth_account_reported_rate", "library trials whose truth's account (up to exact equivalents) is among the verdict's reported accounts (or their equivalents)"},
          {"truth_account_reported_rate_null", "null trials whose reported accounts include the nominal account (no effect)"},
          {"accounts_reported_median", "median number of reported accounts over library trials"},
          {"account_probability_reliability", "library and null trials: every reported account binned by its stated probability; per bin the share that is the truth's account (calibrated: the share matches the stated probability)"},
          {"attribution_rate_1sigma", "library trials whose smallest effect is >= 1 sigma (rms over the campaign): found set == truth set up to exact equivalents (pairs the plan's audit calls not separable, which the verdict names) and explained"},
          {"attribution_rate_2sigma", "the same for >= 2 sigma"},
          {"false_alarm_rate", "null trials with any effect attributed or the residual called unexplained"},
          {"location_top1_rate", "library trials whose first selected candidate is a true one (up to exact equivalents)"},
          {"heldout_rmse_over_sigma", "median leave-one-node-out RMSE / sigma over correctly attributed library trials"},
          {"interval_coverage_90", "share of true parameters (in the found candidates' own parameters) inside estimate +- 1.645 sigma, correctly attributed trials"},
          {"out_of_library_unexplained_rate", "out-of-library trials whose verdict is 'not explained by any candidate'"},
          {"bands_95", "per rate: the Wilson 95 % score interval of the rate behind its count over its trials (or parameters), i.e. how far a figure from this many trials is known; a target inside the band is not missed beyond sampling noise"},
          {"residual_not_white_rate", "per truth kind: trials whose final residual the whiteness tests call not white (family-wise level 0.01); not used by the other rates"},
          {"diagnosis_isolation", "each campaign is diagnosed by a separate `stiffscope diagnose` process that is given only the campaign file; the keys stay in the blind-test process and go to a separate file at the end"}};
}

json blindtest_summary(const std::vector<json>& records) {
  int n_lib = 0, n_1 = 0, ok_1 = 0, n_2 = 0, ok_2 = 0, n_null = 0, fa = 0, top1 = 0, n_out = 0, out_ok = 0, cov_n = 0, cov_in = 0;
  int nw_null = 0, nw_out = 0, nw_lib = 0, acc_lib = 0, acc_null = 0;
  std::vector<double> heldout, n_accounts;
  // Reliability of the accounts' probabilities (library and null trials): per bin of stated probability, how many
  // accounts, their mean stated probability and how many were the truth's.
  const std::vector<double> edges{0, 0.2, 0.4, 0.6, 0.8, 0.95, 1.0000001};
  std::vector<int> bin_n(edges.size() - 1, 0), bin_true(edges.size() - 1, 0);
  std::vector<double> bin_p(edges.size() - 1, 0);
  auto tally_accounts = [&](const json& s) {
    if (!s.contains("accounts")) return;
    for (const json& a : s.at("accounts")) {
      const double p = a.at("probability");
      for (size_t b = 0; b + 1 < edges.size(); ++b)
        if (p >= edges[b] && p < edges[b + 1]) ++bin_n[b], bin_p[b] += p, bin_true[b] += a.at("truth").get<bool>();
    }
  };
  for (const json& r : records) {
    const std::string kind = r.at("truth").at("kind");
    const json& s = r.at("scores");
    if (kind == "null") {
      ++n_null;
      fa += s.at("false_alarm").get<bool>();
      acc_null += s.value("truth_account_reported", false);
      tally_accounts(s);
      nw_null += s.at("residual_not_white").get<bool>();
    } else if (kind == "outside") {
      ++n_out;
      out_ok += s.at("outside_left_unexplained").get<bool>();
      nw_out += s.at("residual_not_white").get<bool>();
    } else {
      ++n_lib;
      double mmin = 1e9;
      for (double x : r.at("truth").at("magnitude_sigma")) mmin = std::min(mmin, x);
      const bool a = s.at("attributed").get<bool>();
      if (mmin >= 1) ++n_1, ok_1 += a;
      if (mmin >= 2) ++n_2, ok_2 += a;
      top1 += s.at("location_top1").get<bool>();
      acc_lib += s.value("truth_account_reported", false);
      if (s.contains("accounts")) n_accounts.push_back(static_cast<double>(s.at("accounts").size()));
      tally_accounts(s);
      nw_lib += s.at("residual_not_white").get<bool>();
      if (a) heldout.push_back(s.at("heldout_rmse_over_sigma").get<double>());
      for (const json& p : s.at("params")) ++cov_n, cov_in += p.at("inside_90").get<bool>();
    }
  }
  auto rate = [](int k, int n) { return n ? json(static_cast<double>(k) / n) : json(nullptr); };
  auto band = [](int k, int n) {
    if (!n) return json(nullptr);
    const auto [lo, hi] = wilson_interval(k, n, 1.959964);
    return json::array({lo, hi});
  };
  std::sort(heldout.begin(), heldout.end());
  std::sort(n_accounts.begin(), n_accounts.end());
  json reliability = json::array();
  for (size_t b = 0; b + 1 < edges.size(); ++b)
    reliability.push_back({{"stated_probability", {edges[b], std::min(1.0, edges[b + 1])}}, {"accounts", bin_n[b]},
                           {"mean_stated", bin_n[b] ? json(bin_p[b] / bin_n[b]) : json(nullptr)},
                           {"truth_share", rate(bin_true[b], bin_n[b])}, {"truth_share_band_95", band(bin_true[b], bin_n[b])}});
  return {{"truth_account_reported_rate", rate(acc_lib, n_lib)},
          {"truth_account_reported_rate_null", rate(acc_null, n_null)},
          {"accounts_reported_median", n_accounts.empty() ? json(nullptr) : json(n_accounts[n_accounts.size() / 2])},
          {"account_probability_reliability", reliability},
          {"attribution_rate_1sigma", rate(ok_1, n_1)},
          {"attribution_rate_2sigma", rate(ok_2, n_2)},
          {"false_alarm_rate", rate(fa, n_null)},
          {"location_top1_rate", rate(top1, n_lib)},
          {"heldout_rmse_over_sigma", heldout.empty() ? json(nullptr) : json(heldout[heldout.size() / 2])},
          {"interval_coverage_90", rate(cov_in, cov_n)},
          {"out_of_library_unexplained_rate", rate(out_ok, n_out)},
          {"residual_not_white_rate", {{"null", rate(nw_null, n_null)}, {"library", rate(nw_lib, n_lib)}, {"outside", rate(nw_out, n_out)}}},
          {"bands_95", {{"truth_account_reported_rate", band(acc_lib, n_lib)},
                        {"truth_account_reported_rate_null", band(acc_null, n_null)},
                        {"attribution_rate_1sigma", band(ok_1, n_1)},
                        {"attribution_rate_2sigma", band(ok_2, n_2)},
                        {"false_alarm_rate", band(fa, n_null)},
                        {"location_top1_rate", band(top1, n_lib)},
                        {"interval_coverage_90", band(cov_in, cov_n)},
                        {"out_of_library_unexplained_rate", band(out_ok, n_out)}}},
          {"counts", {{"library", n_lib}, {"library_ge_1sigma", n_1}, {"library_ge_2sigma", n_2}, {"null", n_null},
                      {"outside", n_out}, {"parameters", cov_n}}}};
}

void Shard::check() const {
  if (n < 1 || n > 100000) throw std::invalid_argument("the number of shards N must be 1-100000");
  if (k < 1 || k > n) throw std::invalid_argument("the shard K must be 1-" + std::to_string(n));
}

Shard parse_shard(const std::string& text) {
  const size_t slash = text.find('/');
  auto whole = [&](const std::string& part, const char* what) {
    if (part.empty() || part.size() > 6 || part.find_first_not_of("0123456789") != std::string::npos)
      throw std::invalid_argument(std::string("'") + text + "' is not K/N (" + what + " must be a whole number)");
    return std::stoi(part);
  };
  if (slash == std::string::npos) throw std::invalid_argument("'" + text + "' is not K/N (for example 3/8)");
  Shard s{whole(text.substr(0, slash), "K"), whole(text.substr(slash + 1), "N")};
  s.check();
  return s;
}

json merge_blindtest_shards(const std::vector<json>& shards, const std::vector<std::string>& sources, const std::vector<json>* keys,
                            json* merged_keys) {
  if (shards.empty()) throw std::runtime_error("no shard to merge");
  const json& first = shards.front();
  const int trials = first.at("trials");
  std::vector<json> records(static_cast<size_t>(trials)), key_of(static_cast<size_t>(trials));
  std::vector<int> from(static_cast<size_t>(trials), -1);
  for (size_t i = 0; i < shards.size(); ++i) {
    const json& s = shards[i];
    for (const char* f : {"plan", "trials", "seed", "sigma_mm"})
      if (s.at(f) != first.at(f))
        throw std::runtime_error(sources[i] + " belongs to another trial set (its " + f + " is " + s.at(f).dump() + ", " +
                                 sources[0] + "'s is " + first.at(f).dump() + ")");
    for (const json& r : s.at("records")) {
      const int t = r.at("trial");
      if (t < 0 || t >= trials) throw std::runtime_error(sources[i] + " holds trial " + std::to_string(t) + ", outside 0-" + std::to_string(trials - 1));
      if (from[t] >= 0)
        throw std::runtime_error("trial " + std::to_string(t) + " is in both " + sources[from[t]] + " and " + sources[i]);
      from[t] = static_cast<int>(i);
      records[t] = r;
    }
    if (keys)
      for (const json& k : (*keys)[i]) key_of[k.at("trial").get<int>()] = k;
  }
  for (int t = 0; t < trials; ++t)
    if (from[t] < 0) throw std::runtime_error("trial " + std::to_string(t) + " of " + std::to_string(trials) + " is in none of the shards");
  json out;
  for (const char* f : {"plan", "trials", "seed", "sigma_mm"}) out[f] = first.at(f);
  out["definitions"] = blindtest_definitions();
  out["summary"] = blindtest_summary(records);
  out["not_separable_with_this_plan"] = first.at("not_separable_with_this_plan");
  out["summary"]["not_separable_pairs"] = first.at("summary").at("not_separable_pairs");
  out["records"] = records;
  if (merged_keys) *merged_keys = key_of;
  return out;
}

}  // namespace stiffscope::analysis
