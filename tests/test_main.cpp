// The GoogleTest main of taut_tests: floating-point traps on (tests/fp_traps.hpp), and a SIGFPE
// handler that names the test and prints a backtrace before the process dies, so a NaN or Inf
// is reported where it was made. TAUT_FP_TRAPS=0 in the environment turns the traps off, =1 on
// (the default with GCC; with clang they are off by default, see main).
#include "fp_traps.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <csignal>
#include <cstdlib>
#include <cstring>
#include <execinfo.h>
#include <unistd.h>

namespace taut_test {

void set_fp_traps(bool on) {
  auto apply = [on] {
    std::feclearexcept(FE_ALL_EXCEPT);
    if (on) feenableexcept(kTrappedExceptions);
    else fedisableexcept(kTrappedExceptions);
  };
  apply();
  // One parallel region as wide as any solver's reaches every pooled worker thread.
#pragma omp parallel num_threads(omp_get_num_procs())
  apply();
}

}  // namespace taut_test

namespace {

const char* fpe_kind(int code) {
  switch (code) {
    case FPE_FLTINV: return "invalid operation (a NaN was made)";
    case FPE_FLTDIV: return "division by zero";
    case FPE_FLTOVF: return "overflow";
    default: return "floating-point exception";
  }
}

// Async-signal-safe: write(2) and backtrace_symbols_fd only.
void on_sigfpe(int, siginfo_t* info, void*) {
  auto say = [](const char* s) { (void)!write(STDERR_FILENO, s, std::strlen(s)); };
  say("\nSIGFPE: ");
  say(fpe_kind(info->si_code));
  if (const auto* t = testing::UnitTest::GetInstance()->current_test_info()) {
    say(" in test ");
    say(t->test_suite_name());
    say(".");
    say(t->name());
  }
  say("\n");
  void* frames[64];
  backtrace_symbols_fd(frames, backtrace(frames, 64), STDERR_FILENO);
  std::signal(SIGFPE, SIG_DFL);
  std::raise(SIGFPE);
}

// Every test starts with the traps on and clean flags, whatever the test before it did; GoogleTest's
// own reporting between tests runs without them.
class FpTrapListener : public testing::EmptyTestEventListener {
  void OnTestStart(const testing::TestInfo&) override { taut_test::set_fp_traps(true); }
  void OnTestEnd(const testing::TestInfo&) override { taut_test::set_fp_traps(false); }
};

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  // On by default with GCC. Clang compiles with -ffp-exception-behavior=ignore: it may compute
  // a division or square root on both sides of a select and keep one (measured: the lane
  // kernels' dead lanes trap under clang 14 and not under GCC 12), so there the traps are off
  // unless TAUT_FP_TRAPS=1 asks for them.
#if defined(__clang__)
  constexpr bool traps_by_default = false;
#else
  constexpr bool traps_by_default = true;
#endif
  const char* env = std::getenv("TAUT_FP_TRAPS");
  const bool traps = env ? std::strcmp(env, "0") != 0 : traps_by_default;
  if (traps) {
    struct sigaction sa {};
    sa.sa_sigaction = on_sigfpe;
    sa.sa_flags = SA_SIGINFO;
    sigaction(SIGFPE, &sa, nullptr);
    testing::UnitTest::GetInstance()->listeners().Append(new FpTrapListener);
  }
  return RUN_ALL_TESTS();
}
