// Network namespaces for fake GigE cameras in the tests: a fake camera listens on 127.0.0.1 at the fixed GVCP port, so
// each camera gets its own namespace (its own loopback). Created per test process with unique names and always
// deleted; without root the test FAILS with a message saying so (never skipped as a pass).
#pragma once
#include <gtest/gtest.h>
#include <unistd.h>

#include <string>
#include <vector>

#include "stiffscope/acquisition/fake_gige.hpp"

namespace stiffscope::test {

class GigENamespaces {
 public:
  explicit GigENamespaces(int count = 2, const std::string& tag = "") {
    if (::geteuid() != 0) {
      error_ = "the fake GigE camera tests need root to create network namespaces (ip netns add); run them as root, as .ci/run does";
      return;
    }
    for (int k = 0; k < count; ++k) {
      const std::string name = "stiffscope-" + std::to_string(::getpid()) + tag + "-" + std::to_string(k);
      try {
        acquisition::create_network_namespace(name);
        names_.push_back(name);
      } catch (const std::exception& e) {
        error_ = e.what();
        return;
      }
    }
  }
  ~GigENamespaces() {
    for (const std::string& n : names_) acquisition::delete_network_namespace(n);
  }
  GigENamespaces(const GigENamespaces&) = delete;
  GigENamespaces& operator=(const GigENamespaces&) = delete;
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  const std::vector<std::string>& names() const { return names_; }
  const std::string& operator[](size_t k) const { return names_.at(k); }

 private:
  std::vector<std::string> names_;
  std::string error_;
};

}  // namespace stiffscope::test
