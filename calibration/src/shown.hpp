// calibration/src/shown.hpp - a value of an input file as a message shows it: printable characters only, at most 40.
#pragma once
#include <string>

namespace stiffscope::calibration::detail {

inline std::string shown(const std::string& v) {
  std::string out;
  for (char c : v.substr(0, 40)) out += (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f) ? '?' : c;
  return v.size() > 40 ? out + "..." : out;
}

}  // namespace stiffscope::calibration::detail
