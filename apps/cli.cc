// apps/cli.cc - the command line of the `stiffscope` binary: parse, check the command's files, run, and turn every
// error into one line on stderr. Exit codes: 0 success, 1 failed run, 2 bad usage.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <exception>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "command.hpp"
#include "options.hpp"

namespace stiffscope::app {

std::vector<Command>& command_table() {
  static std::vector<Command> table;
  return table;
}

namespace {

std::string one_line(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  while (!s.empty() && s.back() == ' ') s.pop_back();
  if (s.empty()) s = "failed for an unknown reason";
  if (s.back() != '.' && s.back() != '?' && s.back() != '!') s += '.';
  return s;
}

// Option names of earlier versions, and what the one vocabulary calls them now (README "Commands").
std::string retired_name(const std::string& command, const std::string& arg) {
  const std::string opt = arg.substr(0, arg.find('='));
  static const std::map<std::string, std::string> renamed = {{"--library", "--candidates"},
                                                             {"--noise-sigma-mm", "--sigma-mm"},
                                                             {"--thesis-sigma-mm", "--sigma-mm"},
                                                             {"--write-device", "--device-out"}};
  if (command == "identify" && opt == "--effects")
    return "--effects names an effects file; identify takes its candidate list as --candidates";
  const auto it = renamed.find(opt);
  return it == renamed.end() ? "" : opt + " is now called " + it->second;
}

}  // namespace

std::string user_sentence(const std::exception& e) {
  // Library exceptions that were not translated where they were thrown: say what failed without their jargon.
  if (const auto* f = dynamic_cast<const std::filesystem::filesystem_error*>(&e)) {
    std::string s = "cannot access " + f->path1().string();
    if (!f->path2().empty()) s += " or " + f->path2().string();
    return one_line(s + " (" + f->code().message() + ")");
  }
  if (const auto* y = dynamic_cast<const YAML::Exception*>(&e))
    return one_line("a YAML file holds a value of the wrong kind (line " + std::to_string(y->mark.line + 1) + ")");
  if (dynamic_cast<const nlohmann::json::exception*>(&e)) return one_line("a JSON file holds a value of the wrong kind");
  if (const auto* c = dynamic_cast<const cv::Exception*>(&e))
    return one_line("the image library could not process an image (in " + c->func + ")");
  if (dynamic_cast<const std::bad_alloc*>(&e)) return one_line("out of memory");
  return one_line(e.what());
}

namespace {

// Edit distance between two command names (insertions, deletions, substitutions).
size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// The sentence for a first word that is no command (whatever follows it, even --help): the nearest command by
// name when one is near (a prefix of it, or at most a third of its letters apart), else a pointer to the list.
std::string unknown_command(const std::string& word, const std::vector<Command>& table) {
  std::string best;
  size_t best_d = std::string::npos;
  for (const auto& cmd : table) {
    const bool prefix = word.size() >= 3 && (word.rfind(cmd.name, 0) == 0 || cmd.name.rfind(word, 0) == 0);
    const size_t d = prefix ? 0 : edit_distance(word, cmd.name);
    if (d <= std::max<size_t>(2, cmd.name.size() / 3) && (d < best_d || (d == best_d && cmd.name.size() > best.size()))) best = cmd.name, best_d = d;
  }
  return "'" + word + "' is not a stiffscope command" + (best.empty() ? "" : " (did you mean " + best + "?)") +
         "; stiffscope --help lists the commands.";
}

}  // namespace

int run_cli(int argc, char** argv) {
  CLI::App cli{"stiffscope: measure, model and explain the compliance of the HIPHAD haptic device"};
  cli.require_subcommand(1);
  cli.footer("\nEvery command: stiffscope COMMAND --help (options and examples). Exit codes: 0 ok, 1 failed run, 2 bad usage.");
  auto& table = command_table();
  std::sort(table.begin(), table.end(), [](const Command& a, const Command& b) { return a.name < b.name; });
  struct Sub {
    std::function<int()> run;
    std::unique_ptr<Files> files;
  };
  std::map<CLI::App*, Sub> subs;
  for (const auto& cmd : table) {
    CLI::App* sub = cli.add_subcommand(cmd.name, cmd.help);
    auto files = std::make_unique<Files>();
    auto run = cmd.setup(*sub, *files);
    subs[sub] = {std::move(run), std::move(files)};
  }
  // The command named on the line (for messages), or none.
  std::string name;
  if (argc > 1)
    for (const auto& cmd : table)
      if (cmd.name == argv[1]) name = cmd.name;
  const std::string who = name.empty() ? "stiffscope: " : "stiffscope " + name + ": ";
  if (argc > 1 && name.empty() && argv[1][0] != '-') {  // an unknown command is an error, even before --help
    std::cerr << "stiffscope: " << unknown_command(argv[1], table) << "\n";
    return 2;
  }
  try {
    cli.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return cli.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return cli.exit(e);
  } catch (const CLI::ValidationError& e) {  // an option value (options.cc): the sentence says what is wrong
    std::cerr << who << one_line(e.what()) << "\n";
    return 2;
  } catch (const CLI::ParseError& e) {
    std::string msg = e.what();
    for (int i = 2; dynamic_cast<const CLI::ExtrasError*>(&e) && i < argc; ++i) {
      const std::string renamed = retired_name(name, argv[i]);
      if (!renamed.empty()) msg = renamed;
    }
    std::cerr << who << one_line(msg + (name.empty() ? " (see stiffscope --help)" : " (see stiffscope " + name + " --help)"))
              << "\n";
    return 2;
  }
  for (auto& [sub, s] : subs) {
    if (!sub->parsed()) continue;
    try {
      s.files->check();
      const int rc = s.run();
      std::cout.flush();
      return rc;
    } catch (const CLI::ParseError& e) {
      std::cerr << who << one_line(e.what()) << "\n";
      return 2;
    } catch (const std::exception& e) {
      std::cout.flush();
      std::cerr << who << user_sentence(e) << "\n";
      return 1;
    }
  }
  return 2;
}

}  // namespace stiffscope::app
