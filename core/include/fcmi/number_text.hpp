#pragma once

#include <array>
#include <charconv>
#include <string>

namespace fcmi {

// The shortest text that reads back as exactly `value`, for messages: 1.0000001 does not
// print as 1, and 1e308 does not print as 309 digits (as std::to_string would).
[[nodiscard]] inline std::string NumberText(double value) {
  std::array<char, 32> text{};
  const auto result = std::to_chars(text.data(), text.data() + text.size(), value);
  return {text.data(), result.ptr};
}

}  // namespace fcmi
