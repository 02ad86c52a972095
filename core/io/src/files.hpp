#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace fcmi::io::detail {

// "path: problem" as one printable line; control characters, which a corrupt file can put
// into the problem text, become '?'.
[[nodiscard]] std::string Message(const std::filesystem::path& path, std::string_view problem);

// Throws MapError with Message(path, problem).
[[noreturn]] void FailMap(const std::filesystem::path& path, std::string_view problem);

// Throws MapError unless `cells` is at most kMaxMapCells; `what` says what was counted, as in
// "map image is 9000 x 9000 pixels".
void RequireMapCells(const std::filesystem::path& path, std::uint64_t cells,
                     const std::string& what);

// Why `path` cannot be read as a regular file: "file not found", "is a directory", "not a
// regular file" or the system's reason (e.g. "Permission denied" for a directory on the way
// that may not be searched); nullopt when it can.
[[nodiscard]] std::optional<std::string> UnreadableFileProblem(const std::filesystem::path& path);

// One output written whole (see OutputSet in fcmi/io/output_files.hpp): a file through a
// temporary renamed into place (a link's target is replaced, the link kept), a descriptor or
// device in place. Throws IoError with the system's reason.
void WriteFileAtomically(const std::filesystem::path& requested, std::string_view bytes);

}  // namespace fcmi::io::detail
