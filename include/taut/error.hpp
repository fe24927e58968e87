#pragma once
// Errors at the boundary (INTERFACE.md "Exit status and errors").
//   InputError      -> exit 2: bad usage or bad input, nothing written.
//   SimulationError -> exit 1: the simulation failed (NaN/Inf), earlier frames kept.
#include <stdexcept>
#include <string>

namespace taut {

/// Bad input: `where` is the file and JSON path (or line), `what` says what is wrong.
class InputError : public std::runtime_error {
 public:
  InputError(std::string where, std::string what)
      : std::runtime_error(where.empty() ? what : where + ": " + what),
        where_(std::move(where)), what_(std::move(what)) {}
  const std::string& where() const { return where_; }
  const std::string& message() const { return what_; }

 private:
  std::string where_, what_;
};

/// Numerical failure detected during a step: names the frame and the object.
class SimulationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace taut
