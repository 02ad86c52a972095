// fcmi: mutual-information surfaces over occupancy grids, from the command line.

#include <grpc/support/log.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <new>
#include <string>
#include <vector>

#include "compute_command.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "validators.hpp"

namespace {

constexpr int kRuntimeError = fcmi::cli::kFailed;
constexpr int kUsageError = fcmi::cli::kUsage;

// `compute` as a command like the others.
class ComputeAdapter final : public fcmi::cli::Command {
 public:
  explicit ComputeAdapter(CLI::App& app) : compute_(app) {}
  [[nodiscard]] bool selected() const override { return compute_.selected(); }
  int Run() override { return compute_.Run(); }

 private:
  fcmi::cli::ComputeCommand compute_;
};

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

// gRPC logs what it sees (a failed TLS handshake, say) on stderr in its own format, beside
// the one line that says what failed. Set GRPC_VERBOSITY to see those lines again.
void QuietGrpcLog() {
  if (std::getenv("GRPC_VERBOSITY") != nullptr || std::getenv("GRPC_TRACE") != nullptr) return;
  gpr_set_log_function([](gpr_log_func_args* /*args*/) {});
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
  QuietGrpcLog();
  // A reader that goes away (`| head`) makes writes fail with EPIPE instead of killing the
  // process, so that temporaries are removed and the failure is reported.
  std::signal(SIGPIPE, SIG_IGN);
  try {
    CLI::App app{"Mutual-information surfaces over occupancy grids for robot exploration.", "fcmi"};
    app.set_version_flag("--version", FCMI_VERSION);
    app.require_subcommand(1);
    std::vector<std::unique_ptr<fcmi::cli::Command>> commands;
    commands.push_back(std::make_unique<ComputeAdapter>(app));
    for (auto* make :
         {fcmi::cli::MakeHealthCommand, fcmi::cli::MakeInfoCommand, fcmi::cli::MakeListCommand,
          fcmi::cli::MakeGetCommand, fcmi::cli::MakeCreateCommand, fcmi::cli::MakeDeleteCommand,
          fcmi::cli::MakeUpdateCommand, fcmi::cli::MakeSurfaceCommand,
          fcmi::cli::MakeViewpointsCommand, fcmi::cli::MakeEvalCommand,
          fcmi::cli::MakeWatchCommand}) {
      commands.push_back(make(app));
    }

    if (const int status = Parse(app, argc, argv); status >= 0) {
      return status;
    }
    for (const auto& command : commands) {
      if (!command->selected()) continue;
      try {
        const int status = command->Run();
        fcmi::cli::CheckStandardOutput();
        return status;
      } catch (const fcmi::cli::UsageError& e) {
        PrintError(std::string(e.what()) + " (see --help)");
        return kUsageError;
      } catch (const fcmi::cli::RemoteError& e) {
        PrintError(e.what());
        return e.status();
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
