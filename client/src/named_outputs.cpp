#include "named_outputs.hpp"

#include <algorithm>
#include <cstdio>

#include "validators.hpp"

namespace fcmi::cli {

std::vector<NamedOutput> ResolveNamedOutputs(
    const std::vector<std::pair<const char*, const std::string*>>& options) {
  std::vector<NamedOutput> outputs;
  for (const auto& [option, path] : options) {
    if (!path->empty()) outputs.push_back({option, io::ResolveOutput(*path)});
  }
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      if (io::SameFile(outputs[j].target, outputs[i].target)) {
        throw UsageError(std::string(outputs[j].option) + " and " + outputs[i].option +
                         " name the same file");
      }
    }
  }
  return outputs;
}

void CheckNotInput(const std::vector<NamedOutput>& outputs, const std::filesystem::path& input,
                   const char* what) {
  for (const NamedOutput& output : outputs) {
    if (io::WritesTo(output.target, input)) {
      throw UsageError(std::string(output.option) + " would overwrite " + what + " " +
                       input.string());
    }
  }
}

std::FILE* SummaryStream(const std::vector<NamedOutput>& outputs) {
  const bool taken = std::any_of(outputs.begin(), outputs.end(),
                                 [](const NamedOutput& o) { return o.target.IsStandardOutput(); });
  return taken ? stderr : stdout;
}

}  // namespace fcmi::cli
