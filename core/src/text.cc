#include "stiffscope/core/text.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace stiffscope::core {

std::string general(double v, int significant, const char* nonfinite) {
  if (nonfinite && !std::isfinite(v)) return nonfinite;
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", std::clamp(significant, 1, 17), v);
  return b;
}

std::string fixed(double v, int decimals, const char* nonfinite) {
  if (nonfinite && !std::isfinite(v)) return nonfinite;
  char b[400];
  std::snprintf(b, sizeof b, "%.*f", std::clamp(decimals, 0, 30), v);
  return b;
}

std::string exact(double v) { return general(v, 17); }

std::string rounded(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  if (v == 0) return "0";
  digits = std::clamp(digits, 1, 15);
  const int e = static_cast<int>(std::floor(std::log10(std::abs(v))));
  const double unit = std::pow(10.0, e - digits + 1);
  const double r = std::round(v / unit) * unit;
  const int e2 = static_cast<int>(std::floor(std::log10(std::abs(r))));  // 999.7 rounds up to 1000
  return fixed(r, std::max(0, digits - 1 - e2));
}

std::string quoted(const std::string& s, std::size_t max, bool quote) {
  std::string o = quote ? "'" : "";
  for (std::size_t i = 0; i < s.size() && i < max; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    o += (c < 0x20 || c >= 0x7f) ? '?' : static_cast<char>(c);
  }
  if (s.size() > max) o += "...";
  return quote ? o + "'" : o;
}

}  // namespace stiffscope::core
