#pragma once

#include <gtest/gtest.h>

#include <exception>
#include <string>

#include "fcmi/io/error.hpp"

namespace fcmi::io::testing {

// The message of the MapError thrown by `load`, or a failure if none is thrown.
template <typename F>
std::string MapErrorOf(F load) {
  try {
    static_cast<void>(load());
  } catch (const MapError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected a MapError, got: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected a MapError, nothing was thrown";
  return "";
}

}  // namespace fcmi::io::testing
