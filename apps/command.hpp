// apps/command.hpp - the subcommand table of the `stiffscope` binary.
// Each cmd_*.cc registers one subcommand with a static Register object; main.cc builds the CLI from the table.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace stiffscope::app {

// A failed run (exit code 1): the message is one plain sentence naming the file, field or image at fault.
struct RunError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// setup() adds the subcommand's options and returns the function that runs it (returns the exit code).
using Setup = std::function<std::function<int()>(CLI::App&)>;

struct Command {
  std::string name;
  std::string help;
  Setup setup;
};

std::vector<Command>& command_table();

struct Register {
  Register(std::string name, std::string help, Setup setup) {
    command_table().push_back({std::move(name), std::move(help), std::move(setup)});
  }
};

}  // namespace stiffscope::app
