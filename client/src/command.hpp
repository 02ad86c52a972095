#pragma once

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>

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

// Flushes standard output and throws std::runtime_error if anything written to it was lost (a
// full disk, a closed pipe): a command whose summary never arrived has not succeeded.
inline void CheckStandardOutput() {
  errno = 0;
  if (std::fflush(stdout) == 0 && std::ferror(stdout) == 0) return;
  const int error = errno;
  throw std::runtime_error(std::string("writing standard output failed: ") +
                           (error != 0 ? std::strerror(error) : "an earlier write failed"));
}

}  // namespace fcmi::cli
