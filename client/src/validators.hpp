#pragma once

#include <CLI/CLI.hpp>

namespace fcmi::cli {

// Range checks that also reject NaN and text that is not wholly a number, which CLI11's
// built-in CLI::Range lets through.
[[nodiscard]] CLI::Validator ClosedRange(double lo, double hi);
[[nodiscard]] CLI::Validator OpenClosedRange(double lo, double hi);  // (lo, hi]
[[nodiscard]] CLI::Validator AtLeast(double lo);
[[nodiscard]] CLI::Validator Positive();

}  // namespace fcmi::cli
