// tests/common/refusal.hpp - the helpers of the tests that feed a reader broken text: the sentence a call refuses with,
// and a text with one part replaced (a test that names a part the text does not have fails).
#pragma once
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace stiffscope::test {

// What `call` throws (an E), or "" when it does not throw.
template <class E = std::runtime_error, class F>
std::string refusal_of(F&& call) {
  try {
    call();
  } catch (const E& e) {
    return e.what();
  }
  return "";
}

// `s` with its first `from` replaced by `to`; a failure of the test when `s` has no `from`.
inline std::string replace_once(std::string s, const std::string& from, const std::string& to) {
  const size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

}  // namespace stiffscope::test
