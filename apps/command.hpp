// apps/command.hpp - the subcommand table of the `stiffscope` binary.
// Each cmd_*.cc registers one subcommand with a static Register object; cli.cc builds the command line from the table.
// A command declares its options through apps/options.hpp, which registers its input and output files in `Files`;
// the runner checks those files (inputs readable, outputs writable and never an input) before the work starts.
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

class Files;

// setup() adds the subcommand's options (and its --help footer with examples) and returns the function that runs it
// (returns the exit code).
using Setup = std::function<std::function<int()>(CLI::App&, Files&)>;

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

// The whole command line: parses argv, checks the command's files, runs it. Exit codes: 0 ok, 1 failed run, 2 bad
// usage; every error is one line "stiffscope COMMAND: sentence." on stderr.
int run_cli(int argc, char** argv);

// One sentence from an exception's text: a library message turned into what the user reads (no library jargon).
std::string user_sentence(const std::exception& e);

}  // namespace stiffscope::app
