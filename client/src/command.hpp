#pragma once

#include <CLI/CLI.hpp>

namespace fcmi::cli {

// Exit statuses of the fcmi command.
inline constexpr int kOk = 0;
inline constexpr int kFailed = 1;       // bad input, or the server refused the request
inline constexpr int kUsage = 2;        // bad options
inline constexpr int kUnreachable = 3;  // no server answered
inline constexpr int kNotServing = 4;   // `health`: the server answered but is not serving

// A subcommand: registers its options on construction, runs when the user picked it.
class Command {
 public:
  virtual ~Command() = default;
  [[nodiscard]] virtual bool selected() const = 0;
  // Throws on failure; the caller turns exceptions into an exit status.
  [[nodiscard]] virtual int Run() = 0;
};

}  // namespace fcmi::cli
