#pragma once

#include <filesystem>
#include <string_view>

namespace fcmi::io::detail {

// Writes `bytes` to a temporary file beside `path` and renames it into place, so readers
// never see a half-written file. Throws IoError.
void WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes);

}  // namespace fcmi::io::detail
