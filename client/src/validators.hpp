#pragma once

#include <CLI/CLI.hpp>
#include <stdexcept>

namespace fcmi::cli {

// Options that parse but do not fit together: reported like a parse error (exit status 2).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Range checks that also reject NaN and text that is not wholly a number, which CLI11's
// built-in CLI::Range lets through.
[[nodiscard]] CLI::Validator ClosedRange(double lo, double hi);
[[nodiscard]] CLI::Validator OpenClosedRange(double lo, double hi);  // (lo, hi]
[[nodiscard]] CLI::Validator AtLeast(double lo);
[[nodiscard]] CLI::Validator Positive();

}  // namespace fcmi::cli
