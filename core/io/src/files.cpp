#include "files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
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

namespace {

std::string SystemError(const std::string& what) { return what + ": " + std::strerror(errno); }

// Writes all bytes to an open descriptor and closes it; false with errno set on failure.
bool WriteAllAndClose(int fd, std::string_view bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int saved = n < 0 ? errno : ENOSPC;
      ::close(fd);
      errno = saved;
      return false;
    }
    done += static_cast<std::size_t>(n);
  }
  return ::close(fd) == 0;
}

// A device, a pipe or the like (/dev/stdout, a FIFO) is written in place: replacing it by a
// file would break it, and it has no contents to keep whole.
void WriteInPlace(const fs::path& path, std::string_view bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw IoError(Message(path, SystemError("cannot open for writing")));
  if (!WriteAllAndClose(fd, bytes)) throw IoError(Message(path, SystemError("write failed")));
}

}  // namespace

void WriteFileAtomically(const fs::path& requested, std::string_view bytes) {
  std::error_code error;
  // A link is followed: its target gets the new contents, and the link stays.
  fs::path path = requested;
  if (fs::is_symlink(fs::symlink_status(requested, error))) {
    const fs::path target = fs::weakly_canonical(requested, error);
    if (!error) path = target;
  }
  const fs::file_status status = fs::status(path, error);
  if (fs::exists(status) && !fs::is_regular_file(status)) {
    if (fs::is_directory(status)) throw IoError(Message(requested, "is a directory"));
    WriteInPlace(path, bytes);
    return;
  }
  fs::path temporary = path;
  temporary += ".tmp";
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) {
    throw IoError(
        Message(requested, SystemError("cannot create " + temporary.filename().string())));
  }
  if (!WriteAllAndClose(fd, bytes)) {
    FailAndClean(requested, temporary, SystemError("write failed"));
  }
  // A file written anew keeps the permissions of the one it replaces.
  if (fs::exists(status)) fs::permissions(temporary, status.permissions(), error);
  fs::rename(temporary, path, error);
  if (error) {
    FailAndClean(requested, temporary, "cannot write: " + error.message());
  }
}

}  // namespace fcmi::io::detail
