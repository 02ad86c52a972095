#pragma once

// Range checks for numeric command-line options, shared by fcmi and fcmi-server. Unlike
// CLI11's CLI::Range they reject NaN and text that is not wholly a number, and they print
// their bounds readably (CLI::Range prints an unbounded one as 309 digits).
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string>

#include "fcmi/number_text.hpp"

namespace fcmi::support {

namespace detail {

inline std::optional<double> ParseNumber(const std::string& text) {
  if (text.empty()) return std::nullopt;
  char* end = nullptr;
  // strtod's ERANGE also flags underflow (1e-320), whose tiny result is still the number
  // meant; an overflow comes back as inf, which the range check refuses.
  const double value = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || std::isnan(value)) return std::nullopt;
  return value;
}

inline CLI::Validator Interval(double lo, double hi, bool open_lo) {
  std::string description = (open_lo ? "(" : "[") + NumberText(lo) + ", ";
  description += std::isinf(hi) ? "inf)" : NumberText(hi) + "]";
  return {[=](std::string& text) -> std::string {
            const std::optional<double> value = ParseNumber(text);
            if (!value) return "'" + text + "' is not a number";
            const bool above = open_lo ? *value > lo : *value >= lo;
            // An unbounded range is open at infinity: inf is no usable distance or rate.
            const bool below = std::isinf(hi) ? *value < hi : *value <= hi;
            if (!above || !below) return "value " + text + " is outside " + description;
            return "";
          },
          "in " + description};
}

}  // namespace detail

[[nodiscard]] inline CLI::Validator ClosedRange(double lo, double hi) {
  return detail::Interval(lo, hi, false);
}
// (lo, hi]
[[nodiscard]] inline CLI::Validator OpenClosedRange(double lo, double hi) {
  return detail::Interval(lo, hi, true);
}
[[nodiscard]] inline CLI::Validator AtLeast(double lo) {
  return detail::Interval(lo, std::numeric_limits<double>::infinity(), false);
}
[[nodiscard]] inline CLI::Validator Positive() {
  return detail::Interval(0.0, std::numeric_limits<double>::infinity(), true);
}

}  // namespace fcmi::support
