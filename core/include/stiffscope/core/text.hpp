// core/text.hpp - the one number formatter and the one way to quote a file's value in a message.
#pragma once
#include <string>

namespace stiffscope::core {

// printf's %.*g with `significant` digits (what an ostream with precision(significant) prints). A non-finite value
// gives `nonfinite` when that is given, else printf's "nan" / "inf".
std::string general(double v, int significant = 6, const char* nonfinite = nullptr);
// printf's %.*f with `decimals` digits after the point.
std::string fixed(double v, int decimals, const char* nonfinite = nullptr);
// %.17g: reads back to the same double.
std::string exact(double v);
// At most `digits` significant digits, never an exponent (1234.5 -> "1230", 0.012345 -> "0.0123"); "-" if not finite.
std::string rounded(double v, int digits = 3);
// A value of an input file as a message shows it: printable ASCII only (others as '?'), at most `max` characters
// ("..." after a cut), in single quotes unless `quote` is false.
std::string quoted(const std::string& s, std::size_t max = 40, bool quote = true);

}  // namespace stiffscope::core
