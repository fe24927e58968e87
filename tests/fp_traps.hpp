// Floating-point traps for the GoogleTest suite (docs/reliability.md): FE_INVALID, FE_DIVBYZERO
// and FE_OVERFLOW raise SIGFPE at the instruction that makes a NaN or an Inf, instead of a test
// noticing it later, or not at all. tests/test_main.cpp turns them on for every test.
#pragma once

#include <cfenv>

namespace taut_test {

inline constexpr int kTrappedExceptions = FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW;

// Sets the traps of the calling thread and of every OpenMP worker (each thread has its own
// MXCSR/x87 control word; a thread made later copies its creator's).
void set_fp_traps(bool on);

// Traps off for one scope, for code that makes an Inf or NaN on purpose (a test of the
// non-finite checks, or a library that relies on IEEE infinities); restored on exit.
class FpTrapsOff {
 public:
  FpTrapsOff() : was_on_(fegetexcept() & kTrappedExceptions) {
    if (was_on_) set_fp_traps(false);
  }
  ~FpTrapsOff() {
    std::feclearexcept(FE_ALL_EXCEPT);  // flags raised meanwhile must not trap afterwards
    if (was_on_) set_fp_traps(true);
  }
  FpTrapsOff(const FpTrapsOff&) = delete;
  FpTrapsOff& operator=(const FpTrapsOff&) = delete;

 private:
  bool was_on_;
};

}  // namespace taut_test
