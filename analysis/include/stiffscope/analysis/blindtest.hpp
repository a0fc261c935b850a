// analysis/blindtest.hpp - the blind test's library: the truth generator (nothing, one or two library effects, or a
// perturbation outside the library), the out-of-library shapes, the noisy campaign, the reading of a diagnosing
// process's JSON, the scoring of one trial against its truth and the summary over trials. The app (`stiffscope
// blindtest`) only runs the trials: it writes each campaign, has it diagnosed by a separate process that sees only
// that file, and passes the JSON back here.
#pragma once
#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "stiffscope/analysis/diagnosis.hpp"

namespace stiffscope::analysis {

// What a trial hides: kind "null", "library1", "library2" or "outside".
struct BlindTruth {
  std::string kind;
  std::vector<int> set;                 // table indices
  std::vector<double> params;           // stacked, fitted units
  std::vector<double> magnitude_sigma;  // per effect (or for the outside shape): rms displacement change / sigma
  std::string outside;                  // name of the out-of-library shape
};

// The out-of-library shapes: a load-independent bowl offset, a compliance quadratic in the node coordinates, and a
// displacement growing with the cube of the load. Each is returned per measurement with unit rms over the components.
inline constexpr int kOutOfLibraryShapes = 3;
std::vector<Vec3> out_of_library_shape(int shape, int axis, const Campaign& c, std::string* name);

// Classes of candidates the plan cannot tell apart (the audit's not-separable pairs, joined transitively): two
// candidates count as the same attribution when they share a class. Candidates in no pair are their own class.
class EquivalenceClasses {
 public:
  EquivalenceClasses() = default;
  explicit EquivalenceClasses(const Identifiability& audit);
  std::string of(const std::string& name) const;  // the class representative (the first name in table order)
 private:
  std::map<std::string, std::string> rep_;
};

struct TruthOptions {
  double sigma_m = 1e-5;                // the noise the magnitudes are measured in
  double min_sigma = 0.5, max_sigma = 4;  // magnitude range (rms over the campaign, in sigma)
  double p_null = 0.2, p_one = 0.4, p_two = 0.2;  // the rest is outside the library
  void check() const;                   // throws std::invalid_argument naming the field
};

// Draws one truth for the plan of `base` (a noise-free nominal campaign) and returns its noise-free displacements in
// `clean`. Library truths are drawn from `pool` (applicable, seen by the plan, never two the audit cannot separate,
// each parameter of the sign its table entry asks for, capped at draw_cap, scaled to the magnitude, inside the fit
// bounds and the plausible range).
BlindTruth draw_truth(const CampaignModel& base, const Identifiability& audit, const std::vector<int>& pool,
                      const TruthOptions& opt, std::mt19937_64& rng, std::vector<Vec3>* clean);
// The campaign the diagnosis is given: `base` with the clean displacements plus independent noise of sigma.
Campaign noisy_campaign(const Campaign& base, const std::vector<Vec3>& clean, double sigma_m, std::mt19937_64& rng);
nlohmann::json truth_key(const CandidateTable& table, int trial, const BlindTruth& t);

// What the diagnosing process said (read back from `stiffscope diagnose --json`).
struct BlindVerdict {
  std::vector<std::string> found;                   // candidate names, in selection order
  std::vector<std::vector<double>> params, sigma;   // per found effect (sigma NaN where none)
  bool explained = false;
  bool not_white = false;  // the whiteness state was "not white"
  double heldout_after_m = 0, gap_closed = 0;
  std::string text;
  // The reported accounts (most probable first): each the sets of names it stands for (itself, then its equivalents),
  // and its probability.
  struct ReportedAccount {
    std::vector<std::vector<std::string>> sets;
    double probability = 0;
  };
  std::vector<ReportedAccount> accounts;
};
BlindVerdict read_verdict(const nlohmann::json& diagnosis);

// One trial's scores (definitions in blindtest_definitions()).
nlohmann::json score_trial(const CampaignModel& base, const EquivalenceClasses& eq, const BlindTruth& truth,
                           const std::vector<Vec3>& clean, const BlindVerdict& v, double sigma_m);
// Slices of one trial set (blindtest --shard K/N): trial t belongs to shard t mod N + 1. Each trial draws from its own
// generator (seed and trial index), so the trials are the same however the set is sliced.
struct Shard {
  int k = 1, n = 1;  // the K-th (1-based) of N
  bool holds(int trial) const { return trial % n == k - 1; }
  void check() const;  // throws std::invalid_argument: 1 <= K <= N <= 100000
};
Shard parse_shard(const std::string& text);  // "K/N"; throws std::invalid_argument naming what is wrong
// Combines the outputs of the shards of one trial set (each a blindtest JSON) into the output one unsharded run gives:
// the records in trial order and the summary over them. Throws std::runtime_error naming `sources[i]` when a shard
// belongs to another trial set (plan, seed, sigma, trials), repeats a trial, or when a trial is missing. `keys` (one
// per shard, each an array of truth keys) are merged the same way into *merged_keys when given.
nlohmann::json merge_blindtest_shards(const std::vector<nlohmann::json>& shards, const std::vector<std::string>& sources,
                                      const std::vector<nlohmann::json>* keys = nullptr, nlohmann::json* merged_keys = nullptr);

// The summary rates over the trial records ({"truth": key, "scores": ...}).
nlohmann::json blindtest_summary(const std::vector<nlohmann::json>& records);
nlohmann::json blindtest_definitions();

}  // namespace stiffscope::analysis
