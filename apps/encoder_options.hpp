// apps/encoder_options.hpp - number options of the encoder commands: a finite real in a range, and three of them
// ("0.5,-0.8,0.3"), refused where parsed with the option's name and unit (a usage error, exit 2).
#pragma once
#include <Eigen/Core>
#include <cmath>
#include <sstream>
#include <string>

#include "command.hpp"

namespace stiffscope::app {

// A CLI11 validator: the text is one finite real (or, with count 3, three comma-separated ones) in [lo, hi].
inline CLI::Validator finite_in(double lo, double hi, const std::string& unit, int count = 1) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        std::stringstream ss(text);
        std::string item;
        int n = 0;
        while (std::getline(ss, item, ',')) {
          size_t used = 0;
          double v = 0;
          try {
            v = std::stod(item, &used);
          } catch (const std::exception&) {
            used = 0;
          }
          if (used == 0 || used != item.size() || !std::isfinite(v))
            return "'" + item + "' is not a finite number" + (unit.empty() ? "" : " (" + unit + ")");
          if (v < lo || v > hi) {
            std::ostringstream o;
            o << item << " is outside " << lo << " .. " << hi << (unit.empty() ? "" : " " + unit);
            return o.str();
          }
          ++n;
        }
        if (n != count) return "needs " + std::to_string(count) + " comma-separated numbers, got " + std::to_string(n);
        return "";
      },
      count == 1 ? "REAL" : "X,Y,Z");
}

// The three numbers of a validated "x,y,z" text.
inline Eigen::Vector3d triple(const std::string& text) {
  std::stringstream ss(text);
  std::string item;
  Eigen::Vector3d v;
  for (int i = 0; i < 3 && std::getline(ss, item, ','); ++i) v[i] = std::stod(item);
  return v;
}

}  // namespace stiffscope::app
