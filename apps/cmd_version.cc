// stiffscope version: the version of this build.
#include <iostream>

#include "command.hpp"
#include "options.hpp"

namespace {
stiffscope::app::Register reg("version", "Print the stiffscope version", [](CLI::App& app, stiffscope::app::Files&) {
  app.footer(stiffscope::app::examples({"stiffscope version"}));
  return [] {
    std::cout << "stiffscope " << STIFFSCOPE_VERSION << "\n";
    return 0;
  };
});
}  // namespace
