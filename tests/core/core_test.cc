// The formatter against printf and an ostream, the quoting of a file's value, and the pool against a serial loop.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "stiffscope/core/parallel.hpp"
#include "stiffscope/core/text.hpp"

namespace core = stiffscope::core;

TEST(CoreText, GeneralIsWhatAnOstreamWithThatPrecisionPrints) {
  for (double v : {0.0, 1.0, -2.5, 1234567.891, 1e-9, 3.14159265358979, 6.02e23, 999.9996})
    for (int p : {1, 3, 4, 6, 10, 17}) {
      std::ostringstream s;
      s.precision(p);
      s << v;
      EXPECT_EQ(core::general(v, p), s.str()) << v << " " << p;
    }
  EXPECT_EQ(core::general(std::nan(""), 4, "-"), "-");
  EXPECT_EQ(core::general(std::numeric_limits<double>::infinity(), 4), "inf");
}

TEST(CoreText, FixedExactAndRounded) {
  EXPECT_EQ(core::fixed(2.345678, 2), "2.35");
  EXPECT_EQ(core::fixed(-0.5, 0), "-0");
  for (double v : {0.1, 1.0 / 3, 2.718281828459045, 1e300, -7.25e-310}) EXPECT_EQ(std::strtod(core::exact(v).c_str(), nullptr), v);
  EXPECT_EQ(core::rounded(1234.5, 3), "1230");
  EXPECT_EQ(core::rounded(0.012345, 3), "0.0123");
  EXPECT_EQ(core::rounded(999.7, 3), "1000");
  EXPECT_EQ(core::rounded(-2.0, 3), "-2.00");
  EXPECT_EQ(core::rounded(std::nan(""), 3), "-");
}

TEST(CoreText, QuotedShowsPrintableAsciiOnlyAndCutsLongValues) {
  EXPECT_EQ(core::quoted("abc"), "'abc'");
  EXPECT_EQ(core::quoted("a\x01" "b\xc3\xa9"), "'a?b?" "?'");
  EXPECT_EQ(core::quoted(std::string(50, 'x')), "'" + std::string(40, 'x') + "...'");
  EXPECT_EQ(core::quoted("abcdef", 3, false), "abc...");
}

TEST(CoreParallel, ResultsDoNotDependOnTheThreadCount) {
  const size_t n = 1000;
  std::vector<double> serial(n);
  for (size_t i = 0; i < n; ++i) serial[i] = std::sin(0.01 * static_cast<double>(i)) * static_cast<double>(i);
  for (int threads : {1, 2, 3, 8}) {
    std::vector<double> out(n, -1);
    size_t last_done = 0, calls = 0;
    core::parallel_for(n, threads, [&](size_t i) { out[i] = std::sin(0.01 * static_cast<double>(i)) * static_cast<double>(i); },
                       [&](size_t done, size_t total) {
                         EXPECT_EQ(total, n);
                         EXPECT_EQ(done, last_done + 1);
                         last_done = done;
                         ++calls;
                       });
    EXPECT_EQ(out, serial) << threads << " threads";
    EXPECT_EQ(calls, n);
  }
  core::parallel_for(0, 4, [](size_t) { FAIL() << "no item to run"; });
}

TEST(CoreParallel, TheFirstFailureStopsTheHandOutAndIsRethrown) {
  for (int threads : {1, 2, 4}) {
    std::atomic<int> ran{0};
    try {
      core::parallel_for(100000, threads, [&](size_t i) {
        ++ran;
        if (i == 10) throw std::runtime_error("item 10 failed");
      });
      FAIL() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "item 10 failed");
    }
    EXPECT_LT(ran.load(), 1000) << threads << " threads";
  }
}
