#include <iostream>

#include "command.hpp"

namespace {
stiffscope::app::Register reg("version", "Print the stiffscope version", [](CLI::App&) {
  return [] {
    std::cout << "stiffscope 0.1.0\n";
    return 0;
  };
});
}  // namespace
