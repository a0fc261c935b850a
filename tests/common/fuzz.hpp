// tests/common/fuzz.hpp - mutation fuzzing of the file readers, shared by the modules' fuzz tests: a mutator that
// turns a valid file into broken variants (byte flips, truncations, insertions, duplicated and removed keys, type
// swaps, huge and NaN numbers, deep nesting), and the check that a refusal is one sentence naming the file, with no
// library's exception text in it.
#pragma once
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <regex>
#include <string>
#include <vector>

namespace stiffscope::test::fuzz {

enum class Syntax { json, yaml };

class Mutator {
 public:
  explicit Mutator(uint64_t seed) : rng_(seed) {}

  // One mutant of `text`: one to three mutations applied in turn.
  std::string mutate(const std::string& text, Syntax syntax) {
    std::string s = text;
    const int n = 1 + pick(3) / 2 + (pick(4) == 0);  // mostly one, sometimes two or three
    for (int i = 0; i < n; ++i) s = once(s, syntax);
    return s;
  }

  size_t pick(size_t n) { return n ? std::uniform_int_distribution<size_t>(0, n - 1)(rng_) : 0; }

 private:
  std::string once(const std::string& s, Syntax syntax) {
    switch (pick(11)) {
      case 0: return flip_bit(s);
      case 1: return set_byte(s);
      case 2: return s.substr(0, pick(s.size() + 1));  // truncation
      case 3: return insert(s, pick(s.size() + 1), random_bytes());
      case 4: return duplicate_line(s);  // duplicated key / entry
      case 5: return remove_line(s);     // removed key / entry
      case 6: return replace_scalar(s, syntax, type_swap(syntax));
      case 7: return replace_scalar(s, syntax, extreme_number(syntax));
      case 8: return replace_scalar(s, syntax, deep_nesting(syntax));
      case 9: return erase_range(s);
      default: return swap_lines(s);
    }
  }

  std::string flip_bit(std::string s) {
    if (!s.empty()) s[pick(s.size())] ^= static_cast<char>(1 << pick(8));
    return s;
  }
  std::string set_byte(std::string s) {
    static const char bytes[] = {'\0', '\xff', '"', '\'', ':', '{', '}', '[', ']', ',', '\n', '-', '#', '&', '*', '!', '|', '\t', ' ', '\\'};
    if (!s.empty()) s[pick(s.size())] = bytes[pick(sizeof bytes)];
    return s;
  }
  static std::string insert(const std::string& s, size_t at, const std::string& what) {
    return s.substr(0, at) + what + s.substr(at);
  }
  std::string random_bytes() {
    std::string b(1 + pick(8), '\0');
    for (char& c : b) c = static_cast<char>(pick(256));
    return b;
  }
  std::string erase_range(const std::string& s) {
    if (s.empty()) return s;
    const size_t a = pick(s.size()), n = 1 + pick(std::min<size_t>(64, s.size() - a));
    return s.substr(0, a) + s.substr(a + n);
  }
  std::vector<std::string> lines(const std::string& s) {
    std::vector<std::string> l;
    size_t a = 0;
    for (size_t b; (b = s.find('\n', a)) != std::string::npos; a = b + 1) l.push_back(s.substr(a, b - a + 1));
    if (a < s.size()) l.push_back(s.substr(a));
    return l;
  }
  static std::string join(const std::vector<std::string>& l) {
    std::string s;
    for (const auto& x : l) s += x;
    return s;
  }
  std::string duplicate_line(const std::string& s) {
    auto l = lines(s);
    if (l.empty()) return s;
    const size_t i = pick(l.size());
    l.insert(l.begin() + static_cast<long>(i), l[i]);
    return join(l);
  }
  std::string remove_line(const std::string& s) {
    auto l = lines(s);
    if (l.empty()) return s;
    l.erase(l.begin() + static_cast<long>(pick(l.size())));
    return join(l);
  }
  std::string swap_lines(const std::string& s) {
    auto l = lines(s);
    if (l.size() < 2) return s;
    std::swap(l[pick(l.size())], l[pick(l.size())]);
    return join(l);
  }

  // A scalar of the file: a JSON string, number or literal; in YAML the value after "key: " or "- ".
  std::string replace_scalar(const std::string& s, Syntax syntax, const std::string& with) {
    static const std::regex json_scalar(R"("(?:[^"\\]|\\.)*"|-?[0-9][0-9.eE+\-]*|true|false|null)");
    static const std::regex yaml_scalar(R"((?::|- ) *([^\n\[\]{},#]+))");
    std::vector<std::pair<size_t, size_t>> spans;
    const std::regex& re = syntax == Syntax::json ? json_scalar : yaml_scalar;
    for (auto it = std::sregex_iterator(s.begin(), s.end(), re); it != std::sregex_iterator(); ++it) {
      const int g = syntax == Syntax::json ? 0 : 1;
      spans.emplace_back(static_cast<size_t>(it->position(g)), static_cast<size_t>(it->length(g)));
    }
    if (spans.empty()) return insert(s, pick(s.size() + 1), with);
    const auto [at, n] = spans[pick(spans.size())];
    return s.substr(0, at) + with + s.substr(at + n);
  }
  std::string type_swap(Syntax syntax) {
    static const std::vector<std::string> json = {"\"text\"", "\"\"", "[1, 2]", "[]", "{\"a\": 1}", "{}", "true", "null",
                                                  "0", "-1", "3.5", "\"1.5\"", "\"+u1\"", "[[1], [2]]", "\"\\u0000\\n\""};
    static const std::vector<std::string> yaml = {"text", "\"\"", "[1, 2]", "[]", "{a: 1}", "{}", "true", "~", "0", "-1",
                                                  "3.5", "'1.5'", "+u1", "[[1], [2]]", "!!binary aGk=", "&a 1", "*a",
                                                  "|\n  block", "? x", "\"\\x00\\n\""};
    const auto& bank = syntax == Syntax::json ? json : yaml;
    return bank[pick(bank.size())];
  }
  std::string extreme_number(Syntax syntax) {
    static const std::vector<std::string> json = {"1e308", "-1e308", "1e999", "-1e999", "1e-320", "-0", "0.0",
                                                  "9223372036854775807", "9223372036854775808", "18446744073709551616",
                                                  "-9223372036854775809", "123456789012345678901234567890", "NaN", "Infinity",
                                                  "1.7976931348623157e308", "2147483648", "-2147483649", "4.9e-324"};
    static const std::vector<std::string> yaml = {"1e308", "-1e308", "1e999", "-1e999", "1e-320", "-0", ".nan", ".NaN",
                                                  ".inf", "-.inf", "nan", "inf", "9223372036854775808", "2147483648",
                                                  "-2147483649", "123456789012345678901234567890", "0x7fffffff", "0o777",
                                                  "1_000", "4.9e-324"};
    const auto& bank = syntax == Syntax::json ? json : yaml;
    return bank[pick(bank.size())];
  }
  std::string deep_nesting(Syntax syntax) {
    // Around the parsers' depth limits, and rarely far beyond (a 100000-deep input costs yaml-cpp about 0.1 s).
    static const size_t depths[] = {10, 100, 500, 1500, 5000};
    const size_t d = pick(200) == 0 ? 100000 : depths[pick(5)];
    if (pick(2)) return std::string(d, '[') + "1" + std::string(d, ']');
    std::string open, close;
    for (size_t i = 0; i < d; ++i) open += syntax == Syntax::json ? "{\"a\": " : "{a: ", close += "}";
    return open + "1" + close;
  }

  std::mt19937_64 rng_;
};

// Text of a library's exception that must never reach a user (the reader should have said what is wrong instead).
inline const char* leaked_library_text(const std::string& msg) {
  static const char* markers[] = {"basic_filebuf", "bad conversion", "bad file", "yaml-cpp", "json.exception", "[json",
                                  "invalid node", "bad subscript", "std::", "stoi", "stod", "stol", "bad_alloc",
                                  "vector::", "basic_string", "map::at", "_M_", "filesystem error", "what()",
                                  "key not found", "operator[]", "end of map not found", "end of sequence not found",
                                  "illegal map value", "unknown escape", "cv::", "terminate called", "BadConversion",
                                  "InvalidNode", "type must be", "out_of_range", "invalid_argument"};
  for (const char* m : markers)
    if (msg.find(m) != std::string::npos) return m;
  return nullptr;
}

// One sentence naming `name`: not empty, one line without control characters, no sentence break outside quoted
// values, at most 1000 characters, and no library text.
inline ::testing::AssertionResult is_one_sentence(const std::string& msg, const std::string& name) {
  if (msg.empty()) return ::testing::AssertionFailure() << "an empty message";
  if (msg.size() > 1000) return ::testing::AssertionFailure() << "a message of " << msg.size() << " characters";
  for (char c : msg)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
      return ::testing::AssertionFailure() << "a control character in: " << msg;
  if (!name.empty() && msg.find(name) == std::string::npos)
    return ::testing::AssertionFailure() << "does not name " << name << ": " << msg;
  if (const char* m = leaked_library_text(msg)) return ::testing::AssertionFailure() << "library text '" << m << "' in: " << msg;
  static const std::regex quoted("'[^']{0,50}'|\"[^\"]{0,50}\""), sentence_break(R"([.!?] +[A-Z])");
  if (std::regex_search(std::regex_replace(msg, quoted, "''"), sentence_break))
    return ::testing::AssertionFailure() << "more than one sentence: " << msg;
  return ::testing::AssertionSuccess();
}

struct Tally {
  int inputs = 0, accepted = 0, refused = 0;
  double slowest_s = 0;
  void print(const std::string& what) const {
    std::cout << what << ": " << inputs << " mutated inputs, " << refused << " refused with one sentence, " << accepted
              << " accepted, slowest " << slowest_s * 1e3 << " ms\n";
  }
};

// Feeds `count` mutants of `seed_text` to `read` (which reads the file at `path`; `write` puts a mutant there).
// Every call must return or throw a std::exception whose message is one sentence naming `name`; nothing else may be
// thrown, and no input may take longer than `max_s`.
inline Tally run(const std::string& seed_text, Syntax syntax, int count, uint64_t seed,
                 const std::function<void(const std::string&)>& write, const std::function<void()>& read,
                 const std::string& name, double max_s = 5.0) {
  Mutator m(seed);
  Tally t;
  int failures = 0;
  for (int i = 0; i < count && failures < 20; ++i) {
    const std::string mutant = m.mutate(seed_text, syntax);
    write(mutant);
    const auto t0 = std::chrono::steady_clock::now();
    try {
      read();
      ++t.accepted;
    } catch (const std::exception& e) {
      ++t.refused;
      const auto ok = is_one_sentence(e.what(), name);
      failures += !ok;
      EXPECT_TRUE(ok) << "mutant " << i << " (seed " << seed << ")";
    } catch (...) {
      ++failures;
      ADD_FAILURE() << "mutant " << i << " (seed " << seed << ") threw something that is not a std::exception";
    }
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    t.slowest_s = std::max(t.slowest_s, s);
    failures += s >= max_s;
    EXPECT_LT(s, max_s) << "mutant " << i << " (seed " << seed << ") took " << s << " s";
    ++t.inputs;
  }
  return t;
}

// The same for a reader of a file: mutants are written to `path`.
inline Tally run_file(const std::filesystem::path& path, const std::string& seed_text, Syntax syntax, int count, uint64_t seed,
                      const std::function<void()>& read, double max_s = 5.0) {
  // A new file each time: ext4 flushes a file that is truncated and rewritten when it is closed (auto_da_alloc).
  auto write = [&](const std::string& s) {
    std::filesystem::remove(path);
    std::ofstream(path, std::ios::binary) << s;
  };
  return run(seed_text, syntax, count, seed, write, read, path.string(), max_s);
}

// Inputs that are not files at all: a missing path, a folder, and (unless `empty_is_valid`) an empty file. Each must be
// refused with one sentence naming `path`.
inline void expect_non_files_refused(const std::filesystem::path& path, const std::function<void()>& read,
                                     bool empty_is_valid = false) {
  namespace fs = std::filesystem;
  fs::remove_all(path);
  auto check = [&](const char* what) {
    try {
      read();
      ADD_FAILURE() << what << " was accepted";
    } catch (const std::exception& e) {
      EXPECT_TRUE(is_one_sentence(e.what(), path.string())) << what;
    }
  };
  check("a missing file");
  fs::create_directories(path);
  check("a folder");
  fs::remove_all(path);
  std::ofstream(path).close();
  if (!empty_is_valid) check("an empty file");
  fs::remove(path);
}

}  // namespace stiffscope::test::fuzz
