#pragma once

// The subcommands that talk to a server, one file each.

#include <CLI/CLI.hpp>
#include <memory>

#include "command.hpp"

namespace fcmi::cli {

std::unique_ptr<Command> MakeHealthCommand(CLI::App& app);
std::unique_ptr<Command> MakeInfoCommand(CLI::App& app);
std::unique_ptr<Command> MakeListCommand(CLI::App& app);
std::unique_ptr<Command> MakeGetCommand(CLI::App& app);
std::unique_ptr<Command> MakeDeleteCommand(CLI::App& app);
std::unique_ptr<Command> MakeCreateCommand(CLI::App& app);
std::unique_ptr<Command> MakeUpdateCommand(CLI::App& app);
std::unique_ptr<Command> MakeSurfaceCommand(CLI::App& app);
std::unique_ptr<Command> MakeViewpointsCommand(CLI::App& app);
std::unique_ptr<Command> MakeEvalCommand(CLI::App& app);
std::unique_ptr<Command> MakeWatchCommand(CLI::App& app);

}  // namespace fcmi::cli
