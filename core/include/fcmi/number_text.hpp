#pragma once

#include <array>
#include <charconv>
#include <string>

namespace fcmi {

// The shortest text that reads back as exactly `value`, for messages: 1.0000001 does not
// print as 1, and 1e308 does not print as 309 digits (as std::to_string would).
template <typename T>
[[nodiscard]] std::string NumberText(T value) {
  std::array<char, 32> text{};
  const auto result = std::to_chars(text.data(), text.data() + text.size(), value);
  return {text.data(), result.ptr};
}
// A float as the float it is (0.1F, not 0.10000000149011612).
[[nodiscard]] inline std::string NumberText(float value) { return NumberText<float>(value); }
[[nodiscard]] inline std::string NumberText(double value) { return NumberText<double>(value); }

}  // namespace fcmi
