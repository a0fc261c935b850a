// apps/options.hpp - the command-line vocabulary shared by every subcommand (README "Commands"): typed options that
// validate themselves where they are parsed, named plans and effect sets, and the files a command reads and writes,
// checked before the work starts.
//
// Rules (each has a test in tests/apps/):
// - a number is finite and inside its range, and the message names the option and the unit; an integer refuses a
//   sign, a fraction and overflow; an option that is not given is std::nullopt, never a magic value;
// - `--plan NAME|FILE` and `--effects NAME|FILE`: a value without '/' or '.' is a name in config/plans or config/effects;
// - an input file that is missing, a folder, empty or unreadable is one sentence naming the option and the path;
// - an output is never one of the command's inputs (same path, another path, a hard link or a symlink), its folder
//   must exist (no folder is created except the ones `--out DIR`/`--work DIR` ask for, and a report's figure folder),
//   and it must be writable: all of that is checked before the work;
// - `-` as an output means standard output; then the human-readable summary is not printed (stdout_taken()).
// Usage errors (a bad option value) throw CLI::ValidationError (exit 2); file problems throw RunError (exit 1).
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "command.hpp"
#include "stiffscope/analysis/device.hpp"
#include "stiffscope/analysis/stiffness.hpp"

namespace stiffscope::app {

// The option-check convention: an option struct's `void check() const` throws std::invalid_argument, one sentence
// naming the option at fault, for what the parse cannot see alone (options that go together or exclude each other);
// check_usage makes that sentence a usage error (exit 2).
template <class Options>
void check_usage(const Options& o) {
  try {
    o.check();
  } catch (const std::invalid_argument& e) {
    throw CLI::ValidationError(e.what());
  }
}

// ---- numbers ---------------------------------------------------------------------------------------------------

// The range of a real option: [min, max], either end open; `unit` is written in messages and help ("mm", "N").
struct RealRange {
  double min, max;
  bool min_open = false, max_open = false;
  std::string unit;  // empty for a dimensionless number
};
// Parses `text` as a finite real inside `r`; throws CLI::ValidationError naming `option` and the unit.
double parse_real(const std::string& text, const std::string& option, const RealRange& r);
// Parses `text` as a decimal integer in [min, max] (no sign unless min < 0, no fraction, no overflow).
std::int64_t parse_integer(const std::string& text, const std::string& option, std::int64_t min, std::int64_t max);
// Three comma-separated finite reals ("220,220,220"), any value / each inside `r`.
std::array<double, 3> parse_triple(const std::string& text, const std::string& option, const std::string& unit);
std::array<double, 3> parse_triple(const std::string& text, const std::string& option, const RealRange& r);

// Adds a three-number option "A,B,C" (type X,Y,Z), each finite and inside `r`.
CLI::Option* add_triple(CLI::App& app, const std::string& name, std::array<double, 3>& value, const RealRange& r,
                        const std::string& help);

// Adds a real option (type X). The help text gets the range and unit appended.
CLI::Option* add_real(CLI::App& app, const std::string& name, double& value, const RealRange& r, const std::string& help);
CLI::Option* add_real(CLI::App& app, const std::string& name, std::optional<double>& value, const RealRange& r,
                      const std::string& help);
// Adds an integer option (type N).
CLI::Option* add_integer(CLI::App& app, const std::string& name, int& value, int min, int max, const std::string& help);
CLI::Option* add_integer(CLI::App& app, const std::string& name, std::uint64_t& value, std::uint64_t max,
                         const std::string& help);
// --seed N: a non-negative 64-bit integer.
CLI::Option* add_seed(CLI::App& app, std::uint64_t& seed, const std::string& help = "noise seed");
// --sigma-mm X: an isotropic displacement noise sigma in mm, in (0, max_mm].
CLI::Option* add_sigma_mm(CLI::App& app, double& sigma_mm, double max_mm, const std::string& help);
CLI::Option* add_sigma_mm(CLI::App& app, std::optional<double>& sigma_mm, double max_mm, const std::string& help);

// An enumeration: the value must be one of `choices` (type "a|b|c").
CLI::Option* add_choice(CLI::App& app, const std::string& name, std::string& value, const std::vector<std::string>& choices,
                        const std::string& help);

// --model vjm|sma (full = true: the twin and the diagnosis) or vjm|sma|vjm-thesis (predict).
CLI::Option* add_model(CLI::App& app, analysis::ModelKind& kind, bool full);
// --joints NAME: a joint stiffness set of the device file (checked when the device is loaded).
CLI::Option* add_joints(CLI::App& app, std::string& joints);

// --candidates LIST: comma-separated candidate names of the diagnosis library; no empty, unknown or repeated name.
std::vector<int> parse_candidates(const std::string& text, const std::string& option);
CLI::Option* add_candidates(CLI::App& app, std::vector<int>& set, const std::string& help);
// The candidate names in one line, for --help footers.
std::string candidate_names();

// ---- files ---------------------------------------------------------------------------------------------------

// The files one command reads and writes. Options register themselves here when they are declared; the command
// runner (main) calls check() after parsing and before the work.
class Files {
 public:
  // `paths` is read after parsing (an empty string or list: not given).
  void input(std::string option, std::string role, std::function<std::vector<std::string>()> paths);
  // An input that the command checks itself per file (detect's image batch: a bad image is reported and the others
  // are processed). It still may not be overwritten by an output.
  void batch_input(std::string option, std::function<std::vector<std::string>()> paths);
  void output_file(std::string option, std::function<std::vector<std::string>()> paths, bool stdout_ok);
  // A folder the command creates when it is missing (its parent must exist); `inside` lists the files it writes
  // there (paths relative to the folder), which are checked like output files.
  void output_dir(std::string option, std::function<std::string()> path,
                  std::function<std::vector<std::string>()> inside = {});
  // An HTML report FILE and its figure folder FILE-stem_figures/ beside it (created if missing).
  void report(std::string option, std::function<std::string()> path);

  void check() const;          // throws RunError (one sentence) on the first problem
  bool stdout_taken() const;   // an output is "-"

 private:
  using Paths = std::function<std::vector<std::string>()>;
  struct Entry {
    enum Kind { Input, BatchInput, OutputFile, OutputDir, Report };
    std::string option, role;
    Paths paths;
    Kind kind = Input;
    bool stdout_ok = false;
    Paths inside;  // OutputDir: the files written there
  };
  void add(std::string option, std::string role, Paths paths, Entry::Kind kind, bool stdout_ok = false, Paths inside = {});
  std::vector<Entry> entries_;
};

// Checks an input file: exists, is not a folder, is a regular file, can be read, is not empty. Throws RunError
// "<role> <path> (<option>) does not exist" etc. (`option` may be empty).
void check_input_file(const std::string& path, const std::string& role, const std::string& option);

// Creates the folder an output_dir option names (one level: its parent exists, checked before).
void make_output_dir(const std::string& path, const std::string& option);

// --device FILE (default config/hiphad.yaml of the sources).
CLI::Option* add_device(CLI::App& app, Files& io, std::string& path);
analysis::DeviceModel load_device_option(const std::string& path);
// --plan NAME|FILE / --effects NAME|FILE: `path` receives the resolved file.
CLI::Option* add_plan(CLI::App& app, Files& io, std::string& path, const std::string& help);
CLI::Option* add_effects(CLI::App& app, Files& io, std::string& path, const std::string& help);
// Resolves a NAME|FILE value against config/<folder>/NAME.yaml; throws CLI::ValidationError for an unknown name.
std::string resolve_named(const std::string& value, const std::string& folder, const std::string& option);
// --target SPEC|FILE: a target file, or the name of one in config/ (four_circle); `path` receives the file.
CLI::Option* add_target(CLI::App& app, Files& io, std::string& path);
// The path of a file in config/ of the sources.
std::string config_path(const std::string& relative);
// A generic input file option (type FILE).
CLI::Option* add_input(CLI::App& app, Files& io, const std::string& name, std::string& path, const std::string& role,
                       const std::string& help);
// --json FILE (`-` = standard output) and other output files (type FILE).
CLI::Option* add_json(CLI::App& app, Files& io, std::string& path, const std::string& help);
CLI::Option* add_output(CLI::App& app, Files& io, const std::string& name, std::string& path, const std::string& help,
                        bool stdout_ok = false);
// A folder of several outputs (type DIR), created if missing (its parent must exist); `inside`: the files written there.
CLI::Option* add_output_dir(CLI::App& app, Files& io, const std::string& name, std::string& dir, const std::string& help,
                            std::function<std::vector<std::string>()> inside = {});
// --out DIR.
CLI::Option* add_out_dir(CLI::App& app, Files& io, std::string& dir, const std::string& help, std::vector<std::string> inside);
// --report FILE: the HTML report (and its figure folder beside it).
CLI::Option* add_report(CLI::App& app, Files& io, std::string& path);

// The --help footer: a line "Examples:" and each example on its own line, then optional notes.
std::string examples(const std::vector<std::string>& lines, const std::string& notes = "");

}  // namespace stiffscope::app
