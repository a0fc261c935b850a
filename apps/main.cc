// stiffscope: one binary, many subcommands (predict, detect, render, track, ...).
// Exit codes: 0 success, 1 failed run, 2 bad usage. Errors go to stderr as one sentence.
#include <algorithm>
#include <exception>
#include <iostream>
#include <map>

#include "command.hpp"

namespace stiffscope::app {
std::vector<Command>& command_table() {
  static std::vector<Command> table;
  return table;
}
}  // namespace stiffscope::app

int main(int argc, char** argv) {
  using namespace stiffscope::app;
  CLI::App cli{"stiffscope: measure, model and explain the compliance of the HIPHAD haptic device"};
  cli.require_subcommand(1);
  auto& table = command_table();
  std::sort(table.begin(), table.end(), [](const Command& a, const Command& b) { return a.name < b.name; });
  std::map<CLI::App*, std::function<int()>> runners;
  for (const auto& cmd : table) {
    CLI::App* sub = cli.add_subcommand(cmd.name, cmd.help);
    runners[sub] = cmd.setup(*sub);
  }
  try {
    cli.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return cli.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return cli.exit(e);
  } catch (const CLI::ParseError& e) {
    cli.exit(e);
    return 2;
  }
  for (auto& [sub, run] : runners) {
    if (!sub->parsed()) continue;
    try {
      return run();
    } catch (const CLI::ParseError& e) {
      std::cerr << "stiffscope " << sub->get_name() << ": " << e.what() << "\n";
      return 2;
    } catch (const std::exception& e) {
      std::cerr << "stiffscope " << sub->get_name() << ": " << e.what() << "\n";
      return 1;
    }
  }
  return 2;
}
