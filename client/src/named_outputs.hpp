#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "fcmi/io/output_files.hpp"

namespace fcmi::cli {

// An output file named by an option, resolved and checked before anything is computed or
// fetched.
struct NamedOutput {
  const char* option;
  io::OutputTarget target;
};

// The outputs given (empty paths are left out), each checked to be writable, no two of them
// one file (a UsageError names both options).
[[nodiscard]] std::vector<NamedOutput> ResolveNamedOutputs(
    const std::vector<std::pair<const char*, const std::string*>>& options);

// Refuses (UsageError) an output that would overwrite `input`; `what` names it.
void CheckNotInput(const std::vector<NamedOutput>& outputs, const std::filesystem::path& input,
                   const char* what);

// Where a command's summary goes: standard output, or standard error when an output is
// written to what standard output is open on, or nowhere (nullptr) when both are.
[[nodiscard]] std::FILE* SummaryStream(const std::vector<NamedOutput>& outputs);
// Prints `text` on SummaryStream(outputs), if there is one.
void PrintSummary(const std::vector<NamedOutput>& outputs, const std::string& text);

}  // namespace fcmi::cli
