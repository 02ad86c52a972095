#pragma once

#include <numbers>

namespace fcmi::cli {

// The command line speaks degrees; the engine and the protocol radians.
inline constexpr double kRadiansPerDegree = std::numbers::pi / 180.0;
inline constexpr double kDegreesPerRadian = 180.0 / std::numbers::pi;

}  // namespace fcmi::cli
