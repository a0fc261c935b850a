// stiffscope: one binary, many subcommands (predict, simulate, diagnose, ..., see `stiffscope --help`).
#include "command.hpp"

int main(int argc, char** argv) { return stiffscope::app::run_cli(argc, argv); }
