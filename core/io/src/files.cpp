#include "files.hpp"

#include <fstream>
#include <string>
#include <system_error>

#include "fcmi/io/error.hpp"

namespace fcmi::io::detail {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void FailAndClean(const fs::path& path, const fs::path& temporary,
                               const std::string& problem) {
  std::error_code ignored;
  fs::remove(temporary, ignored);
  throw IoError(Message(path, problem));
}

}  // namespace

std::string Message(const fs::path& path, std::string_view problem) {
  std::string text = path.string() + ": ";
  text += problem;
  for (char& c : text) {
    const auto byte = static_cast<unsigned char>(c);
    if (byte < 0x20 || byte == 0x7F) {
      c = '?';
    }
  }
  return text;
}

void WriteFileAtomically(const fs::path& path, std::string_view bytes) {
  fs::path temporary = path;
  temporary += ".tmp";
  std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
  if (!out) {
    throw IoError(Message(path, "cannot open for writing (does the directory exist?)"));
  }
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) {
    FailAndClean(path, temporary, "write failed (is the disk full?)");
  }
  std::error_code error;
  fs::rename(temporary, path, error);
  if (error) {
    FailAndClean(path, temporary, "cannot write: " + error.message());
  }
}

}  // namespace fcmi::io::detail
