#include "validators.hpp"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <optional>
#include <sstream>
#include <string>

namespace fcmi::cli {

namespace {

std::optional<double> ParseNumber(const std::string& text) {
  if (text.empty()) {
    return std::nullopt;
  }
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  // ERANGE also flags underflow (1e-320), whose tiny result is still the number meant; an
  // overflow comes back as inf, which the range check refuses.
  if (end != text.c_str() + text.size() || std::isnan(value)) {
    return std::nullopt;
  }
  return value;
}

std::string Describe(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

CLI::Validator Interval(double lo, double hi, bool open_lo) {
  std::string description = (open_lo ? "(" : "[") + Describe(lo) + ", ";
  description += std::isinf(hi) ? "inf)" : Describe(hi) + "]";
  return {[=](std::string& text) -> std::string {
            const std::optional<double> value = ParseNumber(text);
            if (!value) {
              return "'" + text + "' is not a number";
            }
            const bool above = open_lo ? *value > lo : *value >= lo;
            // An unbounded range is open at infinity: inf is no usable distance or rate.
            const bool below = std::isinf(hi) ? *value < hi : *value <= hi;
            if (!above || !below) {
              return "value " + text + " is outside " + description;
            }
            return "";
          },
          "in " + description};
}

}  // namespace

CLI::Validator ClosedRange(double lo, double hi) { return Interval(lo, hi, false); }

CLI::Validator OpenClosedRange(double lo, double hi) { return Interval(lo, hi, true); }

CLI::Validator AtLeast(double lo) {
  return Interval(lo, std::numeric_limits<double>::infinity(), false);
}

CLI::Validator Positive() { return Interval(0.0, std::numeric_limits<double>::infinity(), true); }

}  // namespace fcmi::cli
