#pragma once

#include <CLI/CLI.hpp>
#include <stdexcept>

#include "fcmi/support/number_options.hpp"

namespace fcmi::cli {

// Options that parse but do not fit together: reported like a parse error (exit status 2).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

using support::AtLeast;
using support::ClosedRange;
using support::OpenClosedRange;
using support::Positive;

}  // namespace fcmi::cli
