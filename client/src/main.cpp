// fcmi: mutual-information surfaces over occupancy grids, from the command line.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <new>
#include <string>

#include "compute_command.hpp"
#include "validators.hpp"

namespace {

constexpr int kRuntimeError = 1;
constexpr int kUsageError = 2;

// Every failure is one line on stderr, whatever the message looked like.
void PrintError(const std::string& message) {
  std::string line = message;
  for (char& c : line) {
    if (c == '\n' || c == '\r') {
      c = ' ';
    }
  }
  while (!line.empty() && line.back() == ' ') {
    line.pop_back();
  }
  std::fprintf(stderr, "fcmi: error: %s\n", line.c_str());
}

int Parse(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
    return -1;
  } catch (const CLI::ParseError& e) {
    // --help and --version arrive as "errors" with a zero exit code.
    if (e.get_exit_code() == 0) {
      return app.exit(e);
    }
    PrintError(std::string(e.what()) + " (see --help)");
    return kUsageError;
  }
}

}  // namespace

int main(int argc, char** argv) {
  try {
    CLI::App app{"Mutual-information surfaces over occupancy grids for robot exploration.", "fcmi"};
    app.set_version_flag("--version", FCMI_VERSION);
    app.require_subcommand(1);
    fcmi::cli::ComputeCommand compute(app);

    if (const int status = Parse(app, argc, argv); status >= 0) {
      return status;
    }
    if (compute.selected()) {
      try {
        return compute.Run();
      } catch (const fcmi::cli::UsageError& e) {
        PrintError(std::string(e.what()) + " (see --help)");
        return kUsageError;
      }
    }
    PrintError("no command given (see --help)");
    return kUsageError;
  } catch (const std::bad_alloc&) {
    PrintError("out of memory");
  } catch (const std::exception& e) {
    PrintError(e.what());
  }
  return kRuntimeError;
}
