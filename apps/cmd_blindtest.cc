// stiffscope blindtest: draws a truth per trial (nothing, one or two library effects, or a perturbation outside the
// library), simulates the campaign, keeps the key in this process (and a separate keys file), and has the campaign
// diagnosed by a separate `stiffscope diagnose` process that gets only the campaign file; then scores its verdict.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>
#include <thread>

#include "command.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;
using nlohmann::json;

struct Options {
  std::string device, plan = stiffscope::app::config_path("plans/extended.yaml"), json_out, keys_out, work_dir;
  bool keep = false;
  int trials = 20, threads = 2;
  std::uint64_t seed = 1;
  double sigma_mm = 0.01;
};
// The truth keys go to --keys, or beside --json FILE as FILE.keys.json, or nowhere (no file output asked for).
std::string keys_path(const Options& o) {
  if (!o.keys_out.empty()) return o.keys_out;
  return o.json_out.empty() || o.json_out == "-" ? std::string() : o.json_out + ".keys.json";
}
int max_threads() { return static_cast<int>(std::max(1u, std::thread::hardware_concurrency())); }

// Candidates a truth may be drawn from; compliance_scale and camera_scale form one class (exactly confounded).
std::string equivalence(const std::string& n) { return n == "compliance_scale" ? "camera_scale" : n; }

struct Truth {
  std::string kind;  // null | library1 | library2 | outside
  std::vector<int> set;
  std::vector<double> params;
  std::vector<double> magnitude_sigma;  // per effect, rms displacement change / sigma
  std::string outside;                  // name of the out-of-library perturbation
};

double rms_diff(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]).squaredNorm();
  return std::sqrt(s / (3.0 * a.size()));
}

// What the diagnosing process said about one campaign (read back from its JSON).
struct Verdict {
  std::vector<std::string> found;        // candidate names, in selection order
  std::vector<std::vector<double>> params, sigma;  // per found effect (sigma NaN where not identifiable)
  bool explained = false;
  bool white = true;  // the diagnosing process's residual whiteness verdict
  double heldout_after_m = 0, gap_closed = 0;
  std::string text;
};

// Runs `stiffscope diagnose` on `campaign` in a child process (this executable) and reads its JSON. The child sees
// the campaign file and the device file only.
Verdict diagnose_in_child(const std::filesystem::path& dir, const std::string& device) {
  const std::string camp = (dir / "campaign.json").string(), out = (dir / "diagnosis.json").string(),
                    err = (dir / "stderr.txt").string();
  std::vector<std::string> args{"stiffscope", "diagnose", "--measured", camp, "--json", out, "--model", "vjm", "--joints", "thesis"};
  if (!device.empty()) args.insert(args.end(), {"--device", device});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, "/proc/self/exe", &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw stiffscope::app::RunError("cannot start the diagnosing process (" + std::string(std::strerror(rc)) + ")");
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::ifstream e(err);
    std::string line;
    std::getline(e, line);
    throw stiffscope::app::RunError("the diagnosing process failed on " + camp + ": " + line);
  }
  const json d = json::parse(stiffscope::recordings::read_text_file(out));
  Verdict v;
  for (const json& e : d["fit"]["effects"]) {
    v.found.push_back(e["name"]);
    v.params.emplace_back();
    v.sigma.emplace_back();
    for (const json& p : e["params"]) {
      v.params.back().push_back(p["value"]);
      v.sigma.back().push_back(p["sigma"].is_number() ? p["sigma"].get<double>() : std::nan(""));
    }
  }
  v.explained = d["explained"];
  if (d.contains("residual_whiteness")) v.white = d["residual_whiteness"]["white"];
  v.heldout_after_m = d["heldout"]["rmse_after_mm"].get<double>() * 1e-3;
  v.gap_closed = d["heldout"]["gap_closed"];
  v.text = d["verdict"];
  return v;
}

json run_trial(int t, const Options& o, const DeviceModel& m, const Plan& plan, const std::filesystem::path& work,
               std::string& key_out) {
  std::mt19937_64 rng(o.seed * 1000003ULL + static_cast<std::uint64_t>(t));
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> n01(0, 1);
  const double sigma = o.sigma_mm * 1e-3;
  Effects noise_only;
  noise_only.noise_sigma_m = sigma;
  const JointSet& joints = m.joint_set("thesis");
  Campaign base = simulate(ModelKind::Vjm, m, joints, noise_only, plan, 0);
  const DiagnosisContext ctx0{ModelKind::Vjm, &m, joints, &base};
  const auto& lib = candidate_library();
  std::vector<int> drawable;
  for (size_t i = 0; i < lib.size(); ++i)
    if (lib[i].name != "compliance_scale") drawable.push_back(static_cast<int>(i));
  const std::vector<Vec3> nominal = predict_with(ctx0, {}, {});

  Truth tr;
  const double r = u01(rng);
  tr.kind = r < 0.2 ? "null" : r < 0.6 ? "library1" : r < 0.8 ? "library2" : "outside";
  std::vector<Vec3> clean = nominal;
  if (tr.kind == "library1" || tr.kind == "library2") {
    const int n = tr.kind == "library1" ? 1 : 2;
    while (static_cast<int>(tr.set.size()) < n) {
      const int c = drawable[static_cast<size_t>(u01(rng) * drawable.size()) % drawable.size()];
      if (std::find(tr.set.begin(), tr.set.end(), c) != tr.set.end()) continue;
      // a candidate this plan cannot see at all has no magnitude to scale to
      if (!(rms_diff(predict_with(ctx0, {c}, std::vector<double>(lib[c].params.size(), 1.0)), nominal) > 0)) continue;
      // no two effects that this plan cannot separate
      bool clash = false;
      for (int x : tr.set) {
        const Identifiability a = audit_identifiability(ctx0, {x, c});
        clash = clash || !a.not_separable.empty();
      }
      if (clash) continue;
      tr.set.push_back(c);
    }
    for (int c : tr.set) {
      const Candidate& cand = lib[c];
      std::vector<double> p(cand.params.size());
      // stiffness candidates soften (p > 0, the thesis's device was softer than its model), bounded ones are >= 0
      const bool positive = cand.lower_zero || (cand.touches_stiffness && cand.effect != "encoder_error");
      for (double& x : p) x = positive ? std::abs(n01(rng)) + 0.2 : n01(rng);
      double mag = 0.5 + 3.5 * u01(rng);
      const double r1 = rms_diff(predict_with(ctx0, {c}, p), nominal);
      if (!(r1 > 0)) throw std::logic_error("blindtest: drawn candidate " + cand.name + " changes nothing");
      // scale to the target magnitude (one correction step for the non-linear effects)
      for (double& x : p) x *= mag * sigma / r1;
      const double r2 = rms_diff(predict_with(ctx0, {c}, p), nominal);
      for (double& x : p) x *= mag * sigma / r2;
      if (cand.effect == "encoder_error") {
        // encoder offsets barely change the compliance: keep them physical (<= 15 mrad) and record what that gives
        double pmax = 0;
        for (double x : p) pmax = std::max(pmax, std::abs(x));
        if (pmax > 15) {
          for (double& x : p) x *= 15 / pmax;
          mag = rms_diff(predict_with(ctx0, {c}, p), nominal) / sigma;
        }
      }
      tr.params.insert(tr.params.end(), p.begin(), p.end());
      tr.magnitude_sigma.push_back(mag);
    }
    clean = predict_with(ctx0, tr.set, tr.params);
  } else if (tr.kind == "outside") {
    const int type = static_cast<int>(u01(rng) * 3) % 3;
    const int axis = static_cast<int>(u01(rng) * 3) % 3;
    std::vector<Vec3> add(base.measurements.size(), Vec3::Zero());
    for (size_t i = 0; i < add.size(); ++i) {
      const auto& x = base.measurements[i];
      const double a = (x.node_m.x() - 0.22) / 0.06, b = (x.node_m.y() - 0.22) / 0.06, c = (x.node_m.z() - 0.22) / 0.06;
      if (type == 0) {
        tr.outside = "load-independent bowl offset";
        add[i][axis] = a * a - c * c + a * c;
      } else if (type == 1) {
        tr.outside = "position-dependent compliance (quadratic in the node coordinates)";
        add[i] = (a * c + b * b - 0.5) * x.load_n / 6.867;
      } else {
        tr.outside = "displacement growing with the cube of the load (softening)";
        add[i] = x.load_n * std::pow(x.load_n.norm() / 6.867, 2) * (1 + 0.5 * a);
      }
    }
    double s = 0;
    for (const Vec3& v : add) s += v.squaredNorm();
    const double mag = 0.5 + 3.5 * u01(rng);
    const double k = mag * sigma / std::sqrt(s / (3.0 * add.size()));
    for (size_t i = 0; i < add.size(); ++i) clean[i] += k * add[i];
    tr.magnitude_sigma.push_back(mag);
  }
  Campaign measured = base;
  for (size_t i = 0; i < clean.size(); ++i) {
    measured.measurements[i].displacement_m = clean[i];
    for (int a = 0; a < 3; ++a) measured.measurements[i].displacement_m[a] += sigma * n01(rng);
  }
  // The key: written separately; the diagnosis below sees only the campaign text.
  json key{{"trial", t}, {"kind", tr.kind}, {"magnitude_sigma", tr.magnitude_sigma}};
  for (size_t k = 0, o2 = 0; k < tr.set.size(); ++k) {
    const Candidate& c = lib[tr.set[k]];
    std::vector<double> p(tr.params.begin() + o2, tr.params.begin() + o2 + c.params.size());
    o2 += c.params.size();
    key["effects"].push_back({{"name", c.name}, {"location", c.location}, {"params", p}});
  }
  if (!tr.outside.empty()) key["outside"] = tr.outside;
  key_out = key.dump();

  measured.source = "trial " + std::to_string(t);
  const std::filesystem::path dir = work / ("trial_" + std::to_string(t));
  std::filesystem::create_directories(dir);
  stiffscope::recordings::write_file_atomically((dir / "campaign.json").string(), campaign_to_json(measured));
  const Verdict d = diagnose_in_child(dir, o.device);
  if (!o.keep) std::filesystem::remove_all(dir);

  // Scores.
  std::vector<std::string> truth_names, found_names;
  for (int c : tr.set) truth_names.push_back(equivalence(lib[c].name));
  for (const std::string& n : d.found) found_names.push_back(equivalence(n));
  std::vector<std::string> ts = truth_names, fs = found_names;
  std::sort(ts.begin(), ts.end());
  std::sort(fs.begin(), fs.end());
  const bool library = tr.kind == "library1" || tr.kind == "library2";
  const bool attributed = library && ts == fs && d.explained;
  const bool top1 = library && !found_names.empty() &&
                    std::find(truth_names.begin(), truth_names.end(), found_names[0]) != truth_names.end();
  json cover = json::array();
  if (attributed) {
    size_t ot = 0;
    for (size_t k = 0; k < tr.set.size(); ++k) {
      const Candidate& c = lib[tr.set[k]];
      size_t q = 0;
      while (equivalence(d.found[q]) != equivalence(c.name)) ++q;
      for (size_t i = 0; i < c.params.size(); ++i) {
        // camera_scale found for a compliance_scale truth (or back) is the same number to first order
        const double est = d.params[q][i], s = d.sigma[q][i], truth = tr.params[ot + i];
        cover.push_back({{"truth", truth}, {"estimate", est}, {"sigma", std::isfinite(s) ? json(s) : json(nullptr)},
                         {"inside_90", std::isfinite(s) && std::abs(est - truth) <= 1.6449 * s}});
      }
      ot += c.params.size();
    }
  }
  return {{"trial", t},
          {"truth", key},
          {"verdict", d.text},
          {"found", found_names},
          {"explained", d.explained},
          {"scores",
           {{"attributed", attributed},
            {"location_top1", top1},
            {"false_alarm", tr.kind == "null" && (!found_names.empty() || !d.explained)},
            {"outside_left_unexplained", tr.kind == "outside" && !d.explained},
            {"residual_not_white", !d.white},
            {"heldout_rmse_over_sigma", d.heldout_after_m / sigma},
            {"gap_closed", d.gap_closed},
            {"params", cover}}}};
}

int run(const Options& o, bool quiet) {
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const Plan plan = load_plan(o.plan, m);
  // Per-trial campaign files for the diagnosing processes: a fresh folder that holds no keys.
  std::filesystem::path work = o.work_dir;
  if (work.empty()) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "stiffscope-blindtest-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw stiffscope::app::RunError("cannot create a scratch folder in " + std::filesystem::temp_directory_path().string());
    work = tmpl;
  } else {
    stiffscope::app::make_output_dir(o.work_dir, "--work");
  }
  stiffscope::app::Progress progress = stiffscope::app::Progress::on_stderr("blindtest", "trials");
  std::atomic<int> finished{0};
  std::vector<json> records(o.trials);
  std::vector<std::string> keys(o.trials);
  std::atomic<int> next{0};
  std::mutex err_mu;
  std::string err;
  auto worker = [&] {
    for (int t; (t = next++) < o.trials;) {
      try {
        records[t] = run_trial(t, o, m, plan, work, keys[t]);
        progress.update(static_cast<size_t>(++finished), static_cast<size_t>(o.trials));
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> l(err_mu);
        err = "trial " + std::to_string(t) + ": " + e.what();
      }
    }
  };
  std::vector<std::thread> th;
  for (int i = 0; i < o.threads; ++i) th.emplace_back(worker);
  for (auto& x : th) x.join();
  progress.finish();
  if (!o.keep && o.work_dir.empty()) std::filesystem::remove_all(work);
  if (o.keep && o.work_dir.empty() && !quiet) std::cout << "per-trial files kept in " << work.string() << "\n";
  if (!err.empty()) throw stiffscope::app::RunError(err);

  int n_lib = 0, n_1 = 0, ok_1 = 0, n_2 = 0, ok_2 = 0, n_null = 0, fa = 0, top1 = 0, n_out = 0, out_ok = 0, cov_n = 0, cov_in = 0;
  int nw_null = 0, nw_out = 0, nw_lib = 0;  // final residual called not white
  std::vector<double> heldout;
  for (const json& r : records) {
    const std::string kind = r["truth"]["kind"];
    const json& s = r["scores"];
    if (kind == "null") {
      ++n_null;
      fa += s["false_alarm"].get<bool>();
      nw_null += s["residual_not_white"].get<bool>();
    } else if (kind == "outside") {
      ++n_out;
      out_ok += s["outside_left_unexplained"].get<bool>();
      nw_out += s["residual_not_white"].get<bool>();
    } else {
      ++n_lib;
      double mmin = 1e9;
      for (double x : r["truth"]["magnitude_sigma"]) mmin = std::min(mmin, x);
      const bool a = s["attributed"].get<bool>();
      if (mmin >= 1) ++n_1, ok_1 += a;
      if (mmin >= 2) ++n_2, ok_2 += a;
      top1 += s["location_top1"].get<bool>();
      nw_lib += s["residual_not_white"].get<bool>();
      if (a) heldout.push_back(s["heldout_rmse_over_sigma"].get<double>());
      for (const json& p : s["params"]) ++cov_n, cov_in += p["inside_90"].get<bool>();
    }
  }
  auto rate = [](int k, int n) { return n ? json(static_cast<double>(k) / n) : json(nullptr); };
  std::sort(heldout.begin(), heldout.end());
  json out;
  out["plan"] = plan.name;
  out["trials"] = o.trials;
  out["seed"] = o.seed;
  out["sigma_mm"] = o.sigma_mm;
  out["definitions"] = {
      {"attribution_rate_1sigma", "library trials whose smallest effect is >= 1 sigma (rms over the campaign): found set == truth set (camera_scale == compliance_scale) and explained"},
      {"attribution_rate_2sigma", "the same for >= 2 sigma"},
      {"false_alarm_rate", "null trials with any effect attributed or the residual called unexplained"},
      {"location_top1_rate", "library trials whose first selected candidate (name = joint, DoF, leg) is a true one"},
      {"heldout_rmse_over_sigma", "median leave-one-node-out RMSE / sigma over correctly attributed library trials"},
      {"interval_coverage_90", "share of true parameters inside estimate +- 1.645 sigma, correctly attributed trials"},
      {"out_of_library_unexplained_rate", "out-of-library trials whose verdict is 'not explained by any candidate'"},
      {"residual_not_white_rate", "per truth kind: trials whose final residual the whiteness tests call not white (family-wise level 0.01); not used by the other rates"},
      {"diagnosis_isolation", "each campaign is diagnosed by a separate `stiffscope diagnose` process that is given only the campaign file; the keys stay in this process and go to a separate file at the end"}};
  out["summary"] = {{"attribution_rate_1sigma", rate(ok_1, n_1)},
                    {"attribution_rate_2sigma", rate(ok_2, n_2)},
                    {"false_alarm_rate", rate(fa, n_null)},
                    {"location_top1_rate", rate(top1, n_lib)},
                    {"heldout_rmse_over_sigma", heldout.empty() ? json(nullptr) : json(heldout[heldout.size() / 2])},
                    {"interval_coverage_90", rate(cov_in, cov_n)},
                    {"out_of_library_unexplained_rate", rate(out_ok, n_out)},
                    {"residual_not_white_rate", {{"null", rate(nw_null, n_null)}, {"library", rate(nw_lib, n_lib)}, {"outside", rate(nw_out, n_out)}}},
                    {"counts", {{"library", n_lib}, {"library_ge_1sigma", n_1}, {"library_ge_2sigma", n_2}, {"null", n_null},
                                {"outside", n_out}, {"parameters", cov_n}}}};
  {
    // What this plan cannot separate at all (the truth draw never combines such a pair; a single truth may still
    // be attributed to its twin, which the rates above count as a miss).
    Effects e;
    e.noise_sigma_m = o.sigma_mm * 1e-3;
    const Campaign c = simulate(ModelKind::Vjm, m, m.joint_set("thesis"), e, plan, 0);
    const DiagnosisContext ctx{ModelKind::Vjm, &m, m.joint_set("thesis"), &c};
    std::vector<int> all;
    for (size_t i = 0; i < candidate_library().size(); ++i) all.push_back(static_cast<int>(i));
    const Identifiability a = audit_identifiability(ctx, all);
    out["not_separable_with_this_plan"] = json::array();
    for (const auto& p : a.not_separable) out["not_separable_with_this_plan"].push_back({{"a", p.a}, {"b", p.b}, {"add", p.advice}});
    out["summary"]["not_separable_pairs"] = a.not_separable.size();
  }
  out["records"] = records;
  json keyfile = json::array();
  for (const auto& k : keys) keyfile.push_back(json::parse(k));
  if (!keys_path(o).empty()) stiffscope::recordings::write_file_atomically(keys_path(o), keyfile.dump(1) + "\n");
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, out.dump(1) + "\n");
  if (!quiet) std::cout << out["summary"].dump(1) << "\n";
  return 0;
}

stiffscope::app::Register reg(
    "blindtest", "Blind test: diagnose simulated campaigns whose effect is withheld, and score",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto o = std::make_shared<Options>();
      a::add_integer(app, "--trials", o->trials, 1, 10000, "number of trials (default 20)");
      a::add_seed(app, o->seed, "seed of the truths and the noise");
      a::add_plan(app, io, o->plan, "measurement plan (default extended)");
      a::add_sigma_mm(app, o->sigma_mm, 0.999, "measurement noise of the simulated campaigns");
      a::add_integer(app, "--threads", o->threads, 1, max_threads(), "worker threads (default 2)");
      a::add_device(app, io, o->device);
      a::add_json(app, io, o->json_out, "the summary and per-trial records");
      a::add_output(app, io, "--keys", o->keys_out, "where the truth keys go (default: beside --json FILE as FILE.keys.json)");
      io.output_file("--json", [o] { return std::vector<std::string>{o->keys_out.empty() ? keys_path(*o) : std::string()}; }, false);
      a::add_output_dir(app, io, "--work", o->work_dir,
                        "folder for the per-trial campaign and diagnosis files (default: a fresh temporary folder)");
      app.add_flag("--keep", o->keep, "keep the per-trial files (campaign.json, diagnosis.json)");
      app.footer(a::examples({"stiffscope blindtest --trials 200 --seed 7 --plan extended --json blind.json",
                              "stiffscope blindtest --trials 4 --plan thesis --keep --work trials --json blind.json"}));
      return [o, &io] { return run(*o, io.stdout_taken()); };
    });

}  // namespace
