#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "fcmi/support/number_options.hpp"

namespace fcmi::cli {

// Options that parse but do not fit together: reported like a parse error (exit status 2).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A cell index or count as given on the command line: a whole number that fits the protocol,
// never truncated or wrapped onto another cell. The server says whether it lies in the map.
inline std::uint32_t CellIndex(double value, const std::string& what) {
  // Far past the longest side a map may have (65536), and within an int.
  constexpr std::uint32_t kMaxIndex = 1U << 30;
  if (!(value >= 0.0 && value <= kMaxIndex) || value != std::floor(value)) {
    throw UsageError(what + ": cell numbers must be whole numbers in 0.." +
                     std::to_string(kMaxIndex));
  }
  return static_cast<std::uint32_t>(value);
}

using support::AtLeast;
using support::ClosedRange;
using support::OpenClosedRange;
using support::Positive;

}  // namespace fcmi::cli
