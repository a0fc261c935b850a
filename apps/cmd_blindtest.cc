// stiffscope blindtest: draws a truth per trial (nothing, one or two library effects, or a perturbation outside the
// library), simulates the campaign, keeps the key in this process (and a separate keys file), and has the campaign
// diagnosed by a separate `stiffscope diagnose` process that gets only the campaign file; then scores its verdict.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>

#include "command.hpp"
#include "options.hpp"
#include "progress.hpp"
#include "stiffscope/analysis/blindtest.hpp"
#include "stiffscope/analysis/hiphad.hpp"
#include "stiffscope/core/parallel.hpp"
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
  std::string shard_text;            // --shard K/N
  Shard shard;                       // 1/1: every trial
  std::vector<std::string> merge;    // --merge FILE...: the shards' outputs to combine
  void check() const {
    if (merge.empty()) return;
    if (json_out.empty() || json_out == "-") throw std::invalid_argument("--merge needs --json FILE (the merged output)");
    if (!shard_text.empty()) throw std::invalid_argument("--merge and --shard cannot be given together");
  }
};
// The truth keys go to --keys, or beside --json FILE as FILE.keys.json, or nowhere (no file output asked for).
std::string keys_path(const Options& o) {
  if (!o.keys_out.empty()) return o.keys_out;
  return o.json_out.empty() || o.json_out == "-" ? std::string() : o.json_out + ".keys.json";
}

// Runs `stiffscope diagnose` on `campaign` in a child process (this executable) and reads its JSON. The child sees
// the campaign file and the device file only.
BlindVerdict diagnose_in_child(const std::filesystem::path& dir, const std::string& device) {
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
  return read_verdict(json::parse(stiffscope::recordings::read_text_file(out)));
}

// What every trial shares: the plan's noise-free nominal campaign, its model and its audit.
struct Shared {
  Campaign base;
  std::unique_ptr<CampaignModel> model;
  Identifiability audit;
  EquivalenceClasses classes;
};

json run_trial(int t, const Options& o, const Shared& sh, const std::filesystem::path& work, std::string& key_out) {
  std::mt19937_64 rng(o.seed * 1000003ULL + static_cast<std::uint64_t>(t));
  const double sigma = o.sigma_mm * 1e-3;
  TruthOptions topt;
  topt.sigma_m = sigma;
  std::vector<Vec3> clean;
  const BlindTruth tr = draw_truth(*sh.model, sh.audit, sh.audit.candidates, topt, rng, &clean);
  Campaign measured = noisy_campaign(sh.base, clean, sigma, rng);
  // The key stays here (and goes to a separate file at the end); the diagnosis below sees only the campaign text.
  const json key = truth_key(sh.model->table(), t, tr);
  key_out = key.dump();
  measured.source = "trial " + std::to_string(t);
  const std::filesystem::path dir = work / ("trial_" + std::to_string(t));
  std::filesystem::create_directories(dir);
  stiffscope::recordings::write_file_atomically((dir / "campaign.json").string(), campaign_to_json(measured));
  const BlindVerdict d = diagnose_in_child(dir, o.device);
  if (!o.keep) std::filesystem::remove_all(dir);
  json found = json::array();
  for (const std::string& n : d.found) found.push_back(n);
  return {{"trial", t}, {"truth", key}, {"verdict", d.text}, {"found", found}, {"explained", d.explained},
          {"scores", score_trial(*sh.model, sh.classes, tr, clean, d, sigma)}};
}

int run(const Options& o, bool quiet) {
  const DeviceModel m = stiffscope::app::load_device_option(o.device);
  const Plan plan = load_plan(o.plan, m);
  Shared sh;
  {
    Effects none;
    none.noise_sigma_m = o.sigma_mm * 1e-3;
    sh.base = simulate(ModelKind::Vjm, m, m.joint_set("thesis"), none, plan, 0);
    sh.model = std::make_unique<CampaignModel>(DiagnosisContext{ModelKind::Vjm, &m, m.joint_set("thesis"), &sh.base});
    sh.audit = audit_identifiability(*sh.model);
    sh.classes = EquivalenceClasses(sh.audit);
  }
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
  std::vector<int> mine;  // this shard's trials (every trial unsharded)
  for (int t = 0; t < o.trials; ++t)
    if (o.shard.holds(t)) mine.push_back(t);
  std::vector<json> records(mine.size());
  std::vector<std::string> keys(mine.size());
  std::string err;
  try {
    stiffscope::core::parallel_for(
        mine.size(), o.threads,
        [&](std::size_t i) {
          try {
            records[i] = run_trial(mine[i], o, sh, work, keys[i]);
          } catch (const std::exception& e) {
            throw stiffscope::app::RunError("trial " + std::to_string(mine[i]) + ": " + e.what());
          }
        },
        [&](std::size_t done, std::size_t total) { progress.update(done, total); });
  } catch (const std::exception& e) {
    err = e.what();
  }
  progress.finish();
  if (!o.keep && o.work_dir.empty()) std::filesystem::remove_all(work);
  if (o.keep && o.work_dir.empty() && !quiet) std::cout << "per-trial files kept in " << work.string() << "\n";
  if (!err.empty()) throw stiffscope::app::RunError(err);

  json out;
  out["plan"] = plan.name;
  out["trials"] = o.trials;
  out["seed"] = o.seed;
  out["sigma_mm"] = o.sigma_mm;
  out["definitions"] = blindtest_definitions();
  out["summary"] = blindtest_summary(records);
  // What this plan cannot separate at all (the truth draw never combines such a pair; a single truth attributed to
  // its exact equivalent counts as found, and the verdict names the pair).
  out["not_separable_with_this_plan"] = json::array();
  for (const auto& p : sh.audit.not_separable) out["not_separable_with_this_plan"].push_back({{"a", p.a}, {"b", p.b}, {"add", p.advice}});
  out["summary"]["not_separable_pairs"] = sh.audit.not_separable.size();
  out["records"] = records;
  if (o.shard.n > 1) out["shard"] = o.shard_text;
  json keyfile = json::array();
  for (const auto& k : keys) keyfile.push_back(json::parse(k));
  if (!keys_path(o).empty()) stiffscope::recordings::write_file_atomically(keys_path(o), keyfile.dump(1) + "\n");
  if (!o.json_out.empty()) stiffscope::recordings::write_file_atomically(o.json_out, out.dump(1) + "\n");
  if (!quiet) std::cout << out["summary"].dump(1) << "\n";
  return 0;
}

// --merge: the shards' outputs (and their keys files beside them, when every shard has one) combined into what one
// unsharded run writes.
int merge(const Options& o, bool quiet) {
  std::vector<json> shards, keys;
  bool all_keys = true;
  for (const std::string& f : o.merge) {
    try {
      shards.push_back(json::parse(stiffscope::recordings::read_text_file(f)));
    } catch (const json::exception&) {
      throw stiffscope::app::RunError(f + " (--merge) is not a blind test's JSON output");
    }
    if (!shards.back().contains("records") || !shards.back().contains("trials"))
      throw stiffscope::app::RunError(f + " (--merge) is not a blind test's JSON output (no records or trials)");
    const std::string k = f + ".keys.json";
    all_keys = all_keys && std::filesystem::is_regular_file(k);
    if (all_keys) keys.push_back(json::parse(stiffscope::recordings::read_text_file(k)));
  }
  json merged_keys;
  json out;
  try {
    out = merge_blindtest_shards(shards, o.merge, all_keys ? &keys : nullptr, all_keys ? &merged_keys : nullptr);
  } catch (const std::runtime_error& e) {
    throw stiffscope::app::RunError(e.what());
  }
  if (all_keys && !keys_path(o).empty()) stiffscope::recordings::write_file_atomically(keys_path(o), merged_keys.dump(1) + "\n");
  stiffscope::recordings::write_file_atomically(o.json_out, out.dump(1) + "\n");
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
      a::add_integer(app, "--threads", o->threads, 1, stiffscope::core::hardware_threads(), "worker threads (default 2)");
      a::add_device(app, io, o->device);
      a::add_json(app, io, o->json_out, "the summary and per-trial records");
      a::add_output(app, io, "--keys", o->keys_out, "where the truth keys go (default: beside --json FILE as FILE.keys.json)");
      io.output_file("--json", [o] { return std::vector<std::string>{o->keys_out.empty() ? keys_path(*o) : std::string()}; }, false);
      a::add_output_dir(app, io, "--work", o->work_dir,
                        "folder for the per-trial campaign and diagnosis files (default: a fresh temporary folder)");
      app.add_flag("--keep", o->keep, "keep the per-trial files (campaign.json, diagnosis.json)");
      app.add_option("--shard", o->shard_text,
                     "run only the K-th of N disjoint slices of the trial set (trial t in slice t mod N + 1; the same seed "
                     "gives the same trials however it is sliced)")
          ->type_name("K/N")
          ->check([o](const std::string& v) {
            try {
              o->shard = parse_shard(v);
            } catch (const std::invalid_argument& e) {
              return std::string(e.what());
            }
            return std::string();
          });
      app.add_option("--merge", o->merge, "combine the JSON outputs of the shards of one trial set into the "
                               "output one run gives (their FILE.keys.json too, when every shard has one); needs --json")
                    ->type_name("FILE...")
                    ->expected(1, -1);
      io.input("--merge", "shard output", [o] { return o->merge; });
      app.footer(a::examples({"stiffscope blindtest --trials 200 --seed 7 --plan extended --json blind.json",
                              "stiffscope blindtest --merge shard1.json shard2.json shard3.json shard4.json --json blind.json"},
                             "Shards on one machine with GNU parallel: parallel stiffscope blindtest --trials 10000 --seed 7 "
                             "--shard {}/4 --json shard{}.json ::: 1 2 3 4 (then --merge as above); on a cluster, a Slurm job "
                             "array (README). --keep --work DIR keeps each trial's campaign and diagnosis."));
      return [o, &io] {
        stiffscope::app::check_usage(*o);
        return o->merge.empty() ? run(*o, io.stdout_taken()) : merge(*o, io.stdout_taken());
      };
    });

}  // namespace
