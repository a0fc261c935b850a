// The stiffscope command line with the test-only effect of tests/common/hook_hinge_effect.hpp added: one registration
// line. TestOnlyEffect.* (tests/apps/test_only_effect_test.cc) runs simulate, diagnose, --device-out and blindtest
// through it (blindtest's diagnosing child is this executable too).
#include "command.hpp"
#include "common/hook_hinge_effect.hpp"

int main(int argc, char** argv) {
  stiffscope::analysis::register_effect(stiffscope_test::hook_hinge_effect());
  return stiffscope::app::run_cli(argc, argv);
}
