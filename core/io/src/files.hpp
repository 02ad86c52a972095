#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace fcmi::io::detail {

// "path: problem" as one printable line; control characters, which a corrupt file can put
// into the problem text, become '?'.
[[nodiscard]] std::string Message(const std::filesystem::path& path, std::string_view problem);

// Writes `bytes` to a temporary file beside `requested` and renames it into place, so readers
// never see a half-written file (a link's target is replaced, the link kept). A device or pipe
// (/dev/stdout) is written in place. Throws IoError with the system's reason.
void WriteFileAtomically(const std::filesystem::path& requested, std::string_view bytes);

}  // namespace fcmi::io::detail
