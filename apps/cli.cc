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
