// apps/options.cc - the shared command-line vocabulary (see options.hpp).
#include "options.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/core/text.hpp"

namespace stiffscope::app {
namespace fs = std::filesystem;

namespace {

std::string num(double v) { return core::general(v, 10); }

std::string with_unit(double v, const std::string& unit) { return num(v) + (unit.empty() ? "" : " " + unit); }

// "greater than 0 mm and at most 1 mm"
std::string range_words(const RealRange& r) {
  const bool lo = std::isfinite(r.min), hi = std::isfinite(r.max);
  std::string s;
  if (lo) s += (r.min_open ? "greater than " : "at least ") + with_unit(r.min, r.unit);
  if (lo && hi) s += " and ";
  if (hi) s += (r.max_open ? "less than " : "at most ") + with_unit(r.max, r.unit);
  return s;
}

// "mm, > 0 and <= 1" for the help text
std::string range_help(const RealRange& r) {
  std::string s;
  if (!r.unit.empty()) s += r.unit + ", ";
  if (std::isfinite(r.min)) s += (r.min_open ? "> " : ">= ") + num(r.min);
  if (std::isfinite(r.min) && std::isfinite(r.max)) s += " and ";
  if (std::isfinite(r.max)) s += (r.max_open ? "< " : "<= ") + num(r.max);
  return s;
}

// "help (note)", or "help (its own; note)" when the help already ends with a parenthesis
std::string with_note(const std::string& help, const std::string& note) {
  if (!help.empty() && help.back() == ')') return help.substr(0, help.size() - 1) + "; " + note + ")";
  return help + " (" + note + ")";
}

CLI::ValidationError usage(const std::string& msg) { return CLI::ValidationError(msg); }

std::string in_quotes(const std::string& s) { return "'" + s + "'"; }

}  // namespace

// ---- numbers ---------------------------------------------------------------------------------------------------

namespace {

// `text` as a finite number (plain decimal notation only); throws naming `option` and `unit`.
double parse_finite(const std::string& text, const std::string& option, const std::string& unit) {
  const std::string what = unit.empty() ? "a number" : "a number in " + unit;
  // Only plain decimal notation: no "nan", "inf", hexadecimal or trailing text.
  const bool plain = !text.empty() && text.find_first_not_of("0123456789+-.eE") == std::string::npos;
  double v = 0;
  if (plain) {
    errno = 0;
    char* end = nullptr;
    v = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size()) v = std::numeric_limits<double>::quiet_NaN();
    if (errno == ERANGE && std::abs(v) > 1) v = std::numeric_limits<double>::infinity();
  }
  if (!plain || std::isnan(v)) throw usage(option + " must be " + what + ", not " + in_quotes(text));
  if (!std::isfinite(v)) throw usage(option + " must be a finite number in " + (unit.empty() ? "range" : unit) + ", not " + in_quotes(text));
  return v;
}

// `v` (read from `text`) inside `r`; throws naming `option` and the range otherwise.
double check_range(double v, const std::string& text, const std::string& option, const RealRange& r) {
  const bool below = r.min_open ? !(v > r.min) : !(v >= r.min);
  const bool above = r.max_open ? !(v < r.max) : !(v <= r.max);
  if (below || above) throw usage(option + " must be " + range_words(r) + ", not " + text + (r.unit.empty() ? "" : " " + r.unit));
  return v;
}

}  // namespace

double parse_real(const std::string& text, const std::string& option, const RealRange& r) {
  return check_range(parse_finite(text, option, r.unit), text, option, r);
}

std::int64_t parse_integer(const std::string& text, const std::string& option, std::int64_t min, std::int64_t max) {
  const std::string range = "a whole number from " + std::to_string(min) + " to " + std::to_string(max);
  std::int64_t v = 0;
  const char* b = text.data();
  const char* e = text.data() + text.size();
  const bool digits = !text.empty() && text.find_first_not_of("0123456789-") == std::string::npos &&
                      text.find('-', 1) == std::string::npos;
  const auto [p, ec] = std::from_chars(b, e, v);
  if (!digits || p != e || (ec != std::errc() && ec != std::errc::result_out_of_range))
    throw usage(option + " must be " + range + ", not " + in_quotes(text));
  if (ec == std::errc::result_out_of_range || v < min || v > max) throw usage(option + " must be " + range + ", not " + text);
  return v;
}

std::array<double, 3> parse_triple(const std::string& text, const std::string& option, const std::string& unit) {
  return parse_triple(text, option, RealRange{-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(), false, false, unit});
}

std::array<double, 3> parse_triple(const std::string& text, const std::string& option, const RealRange& r) {
  const std::string& unit = r.unit;
  std::array<double, 3> out{};
  std::vector<std::string> f;
  std::string item;
  std::istringstream in(text);
  while (std::getline(in, item, ',')) f.push_back(item);
  if (f.size() != 3 || text.empty() || text.back() == ',')
    throw usage(option + " must be three numbers in " + unit + " separated by commas (e.g. 220,220,220), not " + in_quotes(text));
  for (int k = 0; k < 3; ++k) {
    try {
      out[k] = parse_finite(f[k], option, unit);
    } catch (const CLI::ValidationError&) {
      throw usage(option + " must be three finite numbers in " + unit + " separated by commas (e.g. 220,220,220), not " +
                  in_quotes(text));
    }
  }
  for (int k = 0; k < 3; ++k) check_range(out[k], f[k], option, r);  // each in range
  return out;
}

CLI::Option* add_triple(CLI::App& app, const std::string& name, std::array<double, 3>& value, const RealRange& r,
                        const std::string& help) {
  const std::string deflt = num(value[0]) + "," + num(value[1]) + "," + num(value[2]);
  return app
      .add_option_function<std::string>(
          name,
          [&value, name, r](const std::string& s) { value = parse_triple(s, name, r); },
          with_note(help, range_help(r) + " each; default " + deflt))
      ->type_name("X,Y,Z");
}

CLI::Option* add_real(CLI::App& app, const std::string& name, double& value, const RealRange& r, const std::string& help) {
  return app
      .add_option_function<std::string>(
          name, [&value, name, r](const std::string& s) { value = parse_real(s, name, r); }, with_note(help, range_help(r)))
      ->type_name("X");
}

CLI::Option* add_real(CLI::App& app, const std::string& name, std::optional<double>& value, const RealRange& r,
                      const std::string& help) {
  return app
      .add_option_function<std::string>(
          name, [&value, name, r](const std::string& s) { value = parse_real(s, name, r); }, with_note(help, range_help(r)))
      ->type_name("X");
}

CLI::Option* add_integer(CLI::App& app, const std::string& name, int& value, int min, int max, const std::string& help) {
  return app
      .add_option_function<std::string>(
          name, [&value, name, min, max](const std::string& s) { value = static_cast<int>(parse_integer(s, name, min, max)); },
          with_note(help, std::to_string(min) + " to " + std::to_string(max)))
      ->type_name("N");
}

CLI::Option* add_integer(CLI::App& app, const std::string& name, std::uint64_t& value, std::uint64_t max,
                         const std::string& help) {
  return app
      .add_option_function<std::string>(
          name,
          [&value, name, max](const std::string& s) {
            // unsigned: parse the digits as uint64 so that the whole range is reachable; a sign is refused
            const std::string range = "a whole number from 0 to " + std::to_string(max);
            std::uint64_t v = 0;
            const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
            const bool digits = !s.empty() && s.find_first_not_of("0123456789") == std::string::npos;
            if (!digits || p != s.data() + s.size()) throw usage(name + " must be " + range + ", not " + in_quotes(s));
            if (ec != std::errc() || v > max) throw usage(name + " must be " + range + ", not " + s);
            value = v;
          },
          with_note(help, "0 to " + std::to_string(max)))
      ->type_name("N");
}

CLI::Option* add_seed(CLI::App& app, std::uint64_t& seed, const std::string& help) {
  return add_integer(app, "--seed", seed, std::numeric_limits<std::uint64_t>::max(),
                     with_note(help, "default " + std::to_string(seed)));
}

CLI::Option* add_sigma_mm(CLI::App& app, double& sigma_mm, double max_mm, const std::string& help) {
  return add_real(app, "--sigma-mm", sigma_mm, {0, max_mm, true, false, "mm"}, with_note(help, "default " + num(sigma_mm) + " mm"));
}

CLI::Option* add_sigma_mm(CLI::App& app, std::optional<double>& sigma_mm, double max_mm, const std::string& help) {
  return add_real(app, "--sigma-mm", sigma_mm, {0, max_mm, true, false, "mm"}, help);
}

CLI::Option* add_choice(CLI::App& app, const std::string& name, std::string& value, const std::vector<std::string>& choices,
                        const std::string& help) {
  std::string type;
  for (const auto& c : choices) type += (type.empty() ? "" : "|") + c;
  return app
      .add_option_function<std::string>(
          name,
          [&value, name, choices, type](const std::string& s) {
            if (std::find(choices.begin(), choices.end(), s) == choices.end())
              throw usage(name + " must be one of " + type + ", not " + in_quotes(s));
            value = s;
          },
          help)
      ->type_name(type);
}

CLI::Option* add_model(CLI::App& app, analysis::ModelKind& kind, bool full) {
  const std::string help = full ? "stiffness model: vjm or sma (default " + std::string(analysis::model_name(kind)) + ")"
                                : "stiffness model: vjm, sma or vjm-thesis (the thesis's reduced VJM, for comparisons; default " +
                                      std::string(analysis::model_name(kind)) + ")";
  const std::string type = full ? "vjm|sma" : "vjm|sma|vjm-thesis";
  return app
      .add_option_function<std::string>(
          "--model",
          [&kind, full, type](const std::string& s) {
            if (s == "vjm-thesis" && full)
              throw usage("--model vjm-thesis is the thesis's reduced model for comparisons in predict; use vjm or sma here");
            if (s != "vjm" && s != "sma" && s != "vjm-thesis") throw usage("--model must be one of " + type + ", not " + in_quotes(s));
            kind = analysis::parse_model_kind(s);
          },
          help)
      ->type_name(type);
}

CLI::Option* add_joints(CLI::App& app, std::string& joints) {
  return app
      .add_option_function<std::string>(
          "--joints",
          [&joints](const std::string& s) {
            if (s.empty()) throw usage("--joints must name a joint stiffness set (rigid, thesis or one of the device file)");
            joints = s;
          },
          "joint stiffness set: rigid (links only), thesis, or a set of the device file (default " + joints + ")")
      ->type_name("NAME");
}

std::vector<int> parse_candidates(const std::string& text, const std::string& option) {
  std::vector<int> out;
  std::set<std::string> seen;
  std::string item;
  std::istringstream in(text);
  if (text.empty()) throw usage(option + " must list at least one candidate (see stiffscope candidates)");
  while (std::getline(in, item, ',')) {
    if (item.empty()) throw usage(option + " holds an empty name in " + in_quotes(text) + " (names are separated by single commas)");
    const int c = analysis::find_candidate(item);
    if (c < 0) throw usage(option + ": there is no candidate " + in_quotes(item) + " (stiffscope candidates lists them)");
    if (!seen.insert(item).second) throw usage(option + " names " + in_quotes(item) + " twice");
    out.push_back(c);
  }
  if (text.back() == ',') throw usage(option + " holds an empty name in " + in_quotes(text) + " (names are separated by single commas)");
  return out;
}

CLI::Option* add_candidates(CLI::App& app, std::vector<int>& set, const std::string& help) {
  return app
      .add_option_function<std::string>(
          "--candidates", [&set](const std::string& s) { set = parse_candidates(s, "--candidates"); }, help)
      ->type_name("LIST");
}

std::string candidate_names() {
  std::string s;
  for (const auto& c : analysis::candidate_library().entries)
    if (c.in_selection) s += (s.empty() ? "" : ", ") + c.name;
  return s + "; element candidates per leg such as l3_GJ_leg2 (stiffscope candidates lists every one)";
}

// ---- files ---------------------------------------------------------------------------------------------------

void Files::add(std::string option, std::string role, Paths paths, Entry::Kind kind, bool stdout_ok, Paths inside) {
  Entry e;
  e.option = std::move(option);
  e.role = std::move(role);
  e.paths = std::move(paths);
  e.kind = kind;
  e.stdout_ok = stdout_ok;
  e.inside = std::move(inside);
  entries_.push_back(std::move(e));
}
void Files::input(std::string option, std::string role, Paths paths) { add(std::move(option), std::move(role), std::move(paths), Entry::Input); }
void Files::batch_input(std::string option, Paths paths) { add(std::move(option), "", std::move(paths), Entry::BatchInput); }
void Files::output_file(std::string option, Paths paths, bool stdout_ok) {
  add(std::move(option), "", std::move(paths), Entry::OutputFile, stdout_ok);
}
void Files::output_dir(std::string option, std::function<std::string()> path, Paths inside) {
  add(std::move(option), "", [path] { return std::vector<std::string>{path()}; }, Entry::OutputDir, false, std::move(inside));
}
void Files::report(std::string option, std::function<std::string()> path) {
  add(std::move(option), "", [path] { return std::vector<std::string>{path()}; }, Entry::Report);
}

void check_input_file(const std::string& path, const std::string& role, const std::string& option) {
  const std::string who = role + " " + path + (option.empty() ? "" : " (" + option + ")");
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) {
    if (fs::is_symlink(fs::symlink_status(path, ec))) throw RunError(who + " is a broken symbolic link");
    throw RunError(who + " does not exist");
  }
  if (fs::is_directory(st)) throw RunError(who + " is a folder, not a file");
  if (!fs::is_regular_file(st)) throw RunError(who + " is not a regular file");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw RunError(who + " cannot be read (" + std::strerror(errno) + ")");
  char byte = 0;
  const ssize_t n = ::read(fd, &byte, 1);
  const int err = errno;
  ::close(fd);
  if (n < 0) throw RunError(who + " cannot be read (" + std::strerror(err) + ")");
  if (n == 0) throw RunError(who + " is empty");
}

namespace {

std::string folder_of(const std::string& path) {
  const fs::path p(path);
  return p.has_parent_path() ? p.parent_path().string() : std::string(".");
}

// Creates and removes a probe file: the only sure test of "writable" (permissions, read-only mounts, root).
bool folder_writable(const std::string& dir) {
  std::string probe = (fs::path(dir) / ".stiffscope-probe-XXXXXX").string();
  const int fd = ::mkstemp(probe.data());
  if (fd < 0) return false;
  ::close(fd);
  ::unlink(probe.c_str());
  return true;
}

void check_folder_writable(const std::string& dir, const std::string& what) {
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (!fs::exists(st)) throw RunError(what + ": the folder " + dir + " does not exist (no folder is created for it)");
  if (!fs::is_directory(st)) throw RunError(what + ": " + dir + " is not a folder");
  if (!folder_writable(dir)) throw RunError(what + ": the folder " + dir + " is not writable");
}

// The same file (st_dev and st_ino), whichever path, hard link or symbolic link names it.
bool same_file(const std::string& a, const std::string& b) {
  std::error_code ec;
  if (!fs::exists(a, ec) || !fs::exists(b, ec)) return false;
  const bool eq = fs::equivalent(a, b, ec);
  return !ec && eq;
}

}  // namespace

void Files::check() const {
  struct In {
    std::string option, path;
  };
  std::vector<In> inputs;
  for (const Entry& e : entries_) {
    if (e.kind != Entry::Input && e.kind != Entry::BatchInput) continue;
    for (const std::string& p : e.paths()) {
      if (p.empty()) continue;
      if (e.kind == Entry::Input) check_input_file(p, e.role, e.option);
      inputs.push_back({e.option, p});
    }
  }
  auto not_an_input = [&](const std::string& out, const std::string& option) {
    for (const In& in : inputs)
      if (same_file(out, in.path))
        throw RunError(option + " " + out + " is the input " + in.path + (in.option.empty() ? "" : " (" + in.option + ")") +
                       "; an input is never overwritten");
  };
  // the files this run writes, by canonical path and (if they exist) by device and inode -> the option
  std::map<std::string, std::string> written;
  int to_stdout = 0;
  auto output_file = [&](const std::string& p, const std::string& option, bool check_folder) {
    std::error_code ec;
    const fs::file_status st = fs::status(p, ec);
    if (fs::is_directory(st)) throw RunError(option + " " + p + " is a folder; give a file name");
    if (fs::exists(st) && !fs::is_regular_file(st)) throw RunError(option + " " + p + " is not a regular file");
    not_an_input(p, option);
    if (check_folder) check_folder_writable(folder_of(p), option + " " + p);
    std::vector<std::string> keys{"path " + fs::weakly_canonical(p, ec).string()};
    struct stat sb {};
    if (::stat(p.c_str(), &sb) == 0) keys.push_back("inode " + std::to_string(sb.st_dev) + ":" + std::to_string(sb.st_ino));
    for (const std::string& k : keys) {
      const auto [it, fresh] = written.emplace(k, option);
      if (!fresh) throw RunError(option + " " + p + " is also the output of " + it->second + "; give two different files");
    }
  };
  for (const Entry& e : entries_) {
    if (e.kind == Entry::Input || e.kind == Entry::BatchInput) continue;
    for (const std::string& p : e.paths()) {
      if (p.empty()) continue;
      if (p == "-") {
        if (e.kind != Entry::OutputFile || !e.stdout_ok) throw RunError(e.option + " cannot be standard output (-); give a " +
                                                                        (e.kind == Entry::OutputDir ? "folder" : "file"));
        if (++to_stdout > 1) throw RunError(e.option + " -: only one output can go to standard output");
        continue;
      }
      if (e.kind == Entry::OutputFile) {
        output_file(p, e.option, true);
      } else if (e.kind == Entry::Report) {
        output_file(p, e.option, true);
        const fs::path figures = fs::path(folder_of(p)) / (fs::path(p).stem().string() + "_figures");
        std::error_code ec;
        if (fs::exists(figures, ec) && !fs::is_directory(figures, ec))
          throw RunError(e.option + " " + p + ": its figure folder " + figures.string() + " is a file");
        if (fs::is_directory(figures, ec)) check_folder_writable(figures.string(), e.option + " " + p);
      } else {  // OutputDir
        std::error_code ec;
        const fs::file_status st = fs::status(p, ec);
        if (fs::exists(st) && !fs::is_directory(st)) throw RunError(e.option + " " + p + " is a file, not a folder");
        if (fs::exists(st)) check_folder_writable(p, e.option);
        else check_folder_writable(folder_of(p), e.option + " " + p);
        if (e.inside)
          for (const std::string& rel : e.inside()) output_file((fs::path(p) / rel).string(), e.option + " " + p, false);
      }
    }
  }
}

bool Files::stdout_taken() const {
  for (const Entry& e : entries_)
    if (e.kind == Entry::OutputFile)
      for (const std::string& p : e.paths())
        if (p == "-") return true;
  return false;
}

void make_output_dir(const std::string& path, const std::string& option) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return;
  fs::create_directory(path, ec);
  if (ec) throw RunError(option + " " + path + ": the folder cannot be created (" + ec.message() + ")");
}

std::string config_path(const std::string& relative) { return std::string(STIFFSCOPE_SOURCE_DIR) + "/config/" + relative; }

std::string resolve_named(const std::string& value, const std::string& folder, const std::string& option) {
  if (value.empty()) throw usage(option + " must name a file or one of config/" + folder);
  if (value.find('/') != std::string::npos || value.find('.') != std::string::npos) return value;  // a file
  const std::string path = config_path(folder + "/" + value + ".yaml");
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) return path;
  std::vector<std::string> names;
  for (const auto& f : fs::directory_iterator(config_path(folder), ec))
    if (f.path().extension() == ".yaml") names.push_back(f.path().stem().string());
  std::sort(names.begin(), names.end());
  std::string known;
  for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
  throw usage(option + ": there is no " + in_quotes(value) + " in config/" + folder + " (known: " + known +
              "; a file name needs a '/' or an extension)");
}

namespace {

// An option that takes one path (type FILE or DIR); an empty value is refused.
CLI::Option* path_option(CLI::App& app, const std::string& name, std::string& path, const std::string& type,
                         const std::string& help) {
  return app
      .add_option_function<std::string>(
          name,
          [&path, name, type](const std::string& s) {
            if (s.empty()) throw usage(name + " must name a " + (type == "DIR" ? "folder" : "file"));
            path = s;
          },
          help)
      ->type_name(type);
}

// An input option whose value is resolved to a path when it is parsed (a name in config/, or a file).
CLI::Option* resolved_input(CLI::App& app, Files& io, const std::string& name, std::string& path, const std::string& role,
                            const std::string& type, const std::string& help,
                            std::function<std::string(const std::string&)> resolve) {
  io.input(name, role, [&path] { return std::vector<std::string>{path}; });
  return app.add_option_function<std::string>(name, [&path, resolve](const std::string& s) { path = resolve(s); }, help)
      ->type_name(type);
}

}  // namespace

CLI::Option* add_input(CLI::App& app, Files& io, const std::string& name, std::string& path, const std::string& role,
                       const std::string& help) {
  io.input(name, role, [&path] { return std::vector<std::string>{path}; });
  return path_option(app, name, path, "FILE", help);
}

CLI::Option* add_device(CLI::App& app, Files& io, std::string& path) {
  if (path.empty()) path = analysis::default_device_path();
  return add_input(app, io, "--device", path, "device file", "device file (default config/hiphad.yaml)");
}

analysis::DeviceModel load_device_option(const std::string& path) { return analysis::load_device(path); }

CLI::Option* add_plan(CLI::App& app, Files& io, std::string& path, const std::string& help) {
  return resolved_input(app, io, "--plan", path, "plan file", "NAME|FILE",
                        with_note(help, "a name in config/plans, e.g. thesis, or a file"),
                        [](const std::string& s) { return resolve_named(s, "plans", "--plan"); });
}

CLI::Option* add_effects(CLI::App& app, Files& io, std::string& path, const std::string& help) {
  return resolved_input(app, io, "--effects", path, "effects file", "NAME|FILE",
                        with_note(help, "a name in config/effects, e.g. realistic, or a file"),
                        [](const std::string& s) { return resolve_named(s, "effects", "--effects"); });
}

CLI::Option* add_target(CLI::App& app, Files& io, std::string& path) {
  if (path.empty()) path = config_path("four_circle.yaml");
  return resolved_input(app, io, "--target", path, "target file", "SPEC|FILE",
                        "target: a file, or a name in config/ (default four_circle)", [](const std::string& s) {
                          if (s.empty()) throw usage("--target must name a target file or a target in config/ (four_circle)");
                          if (s.find('/') != std::string::npos || s.find('.') != std::string::npos) return s;
                          const std::string file = config_path(s + ".yaml");
                          std::error_code ec;
                          if (!fs::is_regular_file(file, ec) || s == "hiphad")
                            throw usage("--target: there is no target " + in_quotes(s) +
                                        " in config/ (known: four_circle; a file name needs a '/' or an extension)");
                          return file;
                        });
}

CLI::Option* add_output(CLI::App& app, Files& io, const std::string& name, std::string& path, const std::string& help,
                        bool stdout_ok) {
  io.output_file(name, [&path] { return std::vector<std::string>{path}; }, stdout_ok);
  return path_option(app, name, path, "FILE", help);
}

CLI::Option* add_json(CLI::App& app, Files& io, std::string& path, const std::string& help) {
  return add_output(app, io, "--json", path, help + " ('-' = standard output)", true);
}

CLI::Option* add_output_dir(CLI::App& app, Files& io, const std::string& name, std::string& dir, const std::string& help,
                            std::function<std::vector<std::string>()> inside) {
  io.output_dir(name, [&dir] { return dir; }, std::move(inside));
  return path_option(app, name, dir, "DIR", with_note(help, "created if missing; its parent folder must exist"));
}

CLI::Option* add_out_dir(CLI::App& app, Files& io, std::string& dir, const std::string& help, std::vector<std::string> inside) {
  return add_output_dir(app, io, "--out", dir, help, [inside] { return inside; });
}

CLI::Option* add_report(CLI::App& app, Files& io, std::string& path) {
  io.report("--report", [&path] { return path; });
  return path_option(app, "--report", path, "FILE",
                     "self-contained HTML report to write (its figures as CSV in NAME_figures/ beside it)");
}

std::string examples(const std::vector<std::string>& lines, const std::string& notes) {
  std::string s = "\nExamples:\n";
  for (const auto& l : lines) s += "  " + l + "\n";
  if (!notes.empty()) s += "\n" + notes + "\n";
  return s;
}

}  // namespace stiffscope::app
