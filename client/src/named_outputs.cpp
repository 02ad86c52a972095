#include "named_outputs.hpp"

#include <sys/stat.h>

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

namespace {

// Whether descriptor `fd` cannot take the summary: it is closed, or an output writes to what it
// is open on (by name, "-" or /dev/stderr, or by path, /dev/fd/3 3>&1 or the terminal's
// device), where the summary would land inside that output's bytes. /dev/null takes anything.
bool StreamTaken(int fd, const std::vector<NamedOutput>& outputs) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) return true;
  struct stat null {};
  if (::stat("/dev/null", &null) == 0 && st.st_dev == null.st_dev && st.st_ino == null.st_ino) {
    return false;
  }
  return std::any_of(outputs.begin(), outputs.end(), [&](const NamedOutput& output) {
    const io::OutputTarget& t = output.target;
    const bool by_descriptor = t.kind == io::OutputTarget::Kind::kDescriptor && t.descriptor == fd;
    return by_descriptor || (t.has_inode && t.device_id == static_cast<std::uint64_t>(st.st_dev) &&
                             t.inode == static_cast<std::uint64_t>(st.st_ino));
  });
}

}  // namespace

std::FILE* SummaryStream(const std::vector<NamedOutput>& outputs) {
  if (!StreamTaken(1, outputs)) return stdout;
  if (!StreamTaken(2, outputs)) return stderr;
  return nullptr;
}

void PrintSummary(const std::vector<NamedOutput>& outputs, const std::string& text) {
  if (std::FILE* stream = SummaryStream(outputs)) std::fputs(text.c_str(), stream);
}

}  // namespace fcmi::cli
