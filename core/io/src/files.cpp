#include "files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <optional>
#include <random>
#include <string>
#include <system_error>
#include <utility>

#include "fcmi/io/error.hpp"
#include "fcmi/io/map_io.hpp"
#include "fcmi/io/output_files.hpp"

namespace fcmi::io {

namespace fs = std::filesystem;

namespace detail {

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

std::optional<std::string> UnreadableFileProblem(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    return errno == ENOENT ? std::string("file not found") : std::string(std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) return "is a directory";
  if (!S_ISREG(st.st_mode)) return "not a regular file";
  if (::access(path.c_str(), R_OK) != 0) return std::string(std::strerror(errno));
  return std::nullopt;
}

void WriteFileAtomically(const fs::path& requested, std::string_view bytes) {
  OutputSet outputs;
  outputs.Stage(ResolveOutput(requested), std::string(bytes));
  outputs.Commit();
}

void FailMap(const fs::path& path, std::string_view problem) {
  throw MapError(Message(path, problem));
}

void RequireMapCells(const fs::path& path, std::uint64_t cells, const std::string& what) {
  if (cells <= kMaxMapCells) return;
  FailMap(path, what + "; the most this loader takes is " + std::to_string(kMaxMapCells) +
                    " cells (8192 x 8192)");
}

}  // namespace detail

namespace {

using detail::Message;

[[noreturn]] void Fail(const fs::path& path, const std::string& problem) {
  throw IoError(Message(path, problem));
}

std::string ErrnoText(int error) { return std::strerror(error); }

// Writes all bytes to an open descriptor; the errno value on failure, 0 when done.
int WriteAll(int fd, std::string_view bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return errno;
    if (n == 0) return ENOSPC;
    done += static_cast<std::size_t>(n);
  }
  return 0;
}

// The descriptor a name stands for: "-" and /dev/stdout are 1, /dev/stdin 0 (to be refused,
// not opened), /dev/fd/N and /proc/self/fd/N are N. Such a name is written through the descriptor
// this process already has, never opened again: reopening a redirected standard output would lose
// its append mode and its offset, and replacing the file behind it would lose what it held.
std::optional<int> DescriptorNamed(const std::string& name) {
  if (name == "-" || name == "/dev/stdout") return 1;
  if (name == "/dev/stderr") return 2;
  if (name == "/dev/stdin") return 0;
  for (const std::string_view prefix : {"/dev/fd/", "/proc/self/fd/"}) {
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
    int fd = -1;
    const char* first = name.data() + prefix.size();
    const char* last = name.data() + name.size();
    const auto [end, error] = std::from_chars(first, last, fd);
    if (error == std::errc{} && end == last && fd >= 0) return fd;
  }
  return std::nullopt;
}

// The directory a path's last name is in.
fs::path DirectoryOf(const fs::path& path) {
  return path.has_parent_path() ? path.parent_path() : fs::path(".");
}

// The kernel's fs.protected_symlinks rule, which following a link by hand would bypass: a link
// in a sticky, world-writable directory (/tmp) is followed only when it belongs to the caller
// or to the directory's owner, so that another user's planted link cannot redirect the write.
void CheckLinkMayBeFollowed(const fs::path& requested, const fs::path& link,
                            const struct stat& link_st) {
  const fs::path directory = DirectoryOf(link);
  struct stat dir_st {};
  if (::stat(directory.c_str(), &dir_st) != 0) {
    Fail(requested, "cannot read link's directory " + directory.string() + ": " + ErrnoText(errno));
  }
  constexpr mode_t kShared = S_ISVTX | S_IWOTH;
  if ((dir_st.st_mode & kShared) != kShared) return;
  if (link_st.st_uid == ::geteuid() || link_st.st_uid == dir_st.st_uid) return;
  Fail(requested, "refusing to follow link " + link.string() +
                      ": it is in a sticky world-writable directory and owned by neither you "
                      "nor the directory's owner");
}

// Follows a chain of links, each target relative to its link's directory, to the first name
// that is not a link; that name need not exist (a dangling link's target is created).
fs::path FollowLinks(const fs::path& requested) {
  constexpr int kMaxLinks = 40;  // as the kernel's own limit
  fs::path path = requested;
  for (int hops = 0; hops < kMaxLinks; ++hops) {
    struct stat link_st {};
    if (::lstat(path.c_str(), &link_st) != 0 || !S_ISLNK(link_st.st_mode)) return path;
    CheckLinkMayBeFollowed(requested, path, link_st);
    std::error_code error;
    const fs::path target = fs::read_symlink(path, error);
    if (error) Fail(requested, "cannot read link: " + error.message());
    path = target.is_absolute() ? target : path.parent_path() / target;
  }
  Fail(requested, ErrnoText(ELOOP));
}

void SetInode(OutputTarget& target, const struct stat& st) {
  target.has_inode = true;
  target.device_id = static_cast<std::uint64_t>(st.st_dev);
  target.inode = static_cast<std::uint64_t>(st.st_ino);
}

OutputTarget ResolveDescriptor(const fs::path& requested, int fd) {
  OutputTarget target;
  target.requested = requested;
  target.path = requested;
  target.kind = OutputTarget::Kind::kDescriptor;
  target.descriptor = fd;
  // Often open for writing too (a terminal is), but never where output is meant to go.
  if (fd == 0) Fail(requested, "descriptor 0 is standard input");
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags < 0) Fail(requested, "descriptor " + std::to_string(fd) + " is not open");
  if ((flags & O_ACCMODE) == O_RDONLY) {
    Fail(requested, "descriptor " + std::to_string(fd) + " is not open for writing");
  }
  struct stat st {};
  if (::fstat(fd, &st) == 0) SetInode(target, st);
  return target;
}

void CheckDirectory(const fs::path& requested, const fs::path& directory) {
  struct stat st {};
  if (::stat(directory.c_str(), &st) != 0) {
    Fail(requested, "cannot write in " + directory.string() + ": " + ErrnoText(errno));
  }
  if (!S_ISDIR(st.st_mode)) {
    Fail(requested, "cannot write in " + directory.string() + ": " + ErrnoText(ENOTDIR));
  }
  if (::access(directory.c_str(), W_OK | X_OK) != 0) {
    Fail(requested, "cannot write in " + directory.string() + ": " + ErrnoText(errno));
  }
}

// The process's file mode creation mask. Read from /proc where it can be: setting it to read
// it back would, for that moment, let files another thread creates be made without it.
mode_t CurrentUmask() {
  if (std::FILE* status = std::fopen("/proc/self/status", "re")) {
    std::array<char, 256> line{};
    unsigned int mask = 0;
    bool found = false;
    while (!found && std::fgets(line.data(), static_cast<int>(line.size()), status) != nullptr) {
      found = std::sscanf(line.data(), "Umask: %o", &mask) == 1;
    }
    std::fclose(status);
    if (found) return static_cast<mode_t>(mask);
  }
  const mode_t mask = ::umask(0);
  ::umask(mask);
  return mask;
}

// The permissions a staged file ends with: those of the file it replaces, or those of any
// new file.
mode_t FinalMode(const fs::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode)) return st.st_mode & 0777;
  return 0666 & ~CurrentUmask();
}

// Closes a descriptor on every way out.
class Descriptor {
 public:
  explicit Descriptor(int fd) : fd_(fd) {}
  Descriptor(const Descriptor&) = delete;
  Descriptor& operator=(const Descriptor&) = delete;
  Descriptor(Descriptor&&) = delete;
  Descriptor& operator=(Descriptor&&) = delete;
  ~Descriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  [[nodiscard]] int get() const { return fd_; }
  // The errno value of close, 0 when it succeeded.
  int Close() {
    const int result = ::close(std::exchange(fd_, -1));
    return result == 0 ? 0 : errno;
  }

 private:
  int fd_;
};

// The errno value of fsync, 0 when it succeeded or the file system cannot sync (EINVAL):
// a file renamed over the old one before its data reaches the disk can come back empty after
// a crash.
int SyncToDisk(int fd) {
  if (::fsync(fd) == 0 || errno == EINVAL) return 0;
  return errno;
}

// Makes a rename into the directory survive a crash. Best effort: the file is already in
// place, and a directory that cannot be synced loses nothing that is not lost already.
void SyncDirectory(const fs::path& directory) noexcept {
  const Descriptor handle(::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (handle.get() >= 0) ::fsync(handle.get());
}

void RemoveQuietly(const fs::path& path) {
  std::error_code ignored;
  fs::remove(path, ignored);
}

// A staged file's temporary, closed and removed on every way out unless Keep hands its name
// over: nothing that throws between its creation and its hand-over can leak it.
class Temporary {
 public:
  Temporary(fs::path path, int fd) noexcept : path_(std::move(path)), file_(fd) {}
  Temporary(const Temporary&) = delete;
  Temporary& operator=(const Temporary&) = delete;
  Temporary(Temporary&&) = delete;
  Temporary& operator=(Temporary&&) = delete;
  ~Temporary() {
    if (!path_.empty()) RemoveQuietly(path_);
  }
  [[nodiscard]] const fs::path& path() const { return path_; }
  [[nodiscard]] Descriptor& file() { return file_; }
  void Keep() noexcept { path_.clear(); }

 private:
  fs::path path_;
  Descriptor file_;
};

// A new name in `directory`, created exclusively so that nothing already there (a file, or a
// link planted to redirect the write) is ever opened. Mode 0600, as mkstemp: only the caller
// may open it until its final permissions are set.
Temporary CreateTemporary(const fs::path& requested, const fs::path& directory) {
  static constexpr std::string_view kAlphabet =
      "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
  std::random_device seed;
  std::mt19937 random(seed());
  std::uniform_int_distribution<std::size_t> pick(0, kAlphabet.size() - 1);
  constexpr int kTries = 100;
  for (int attempt = 0; attempt < kTries; ++attempt) {
    std::string name = ".fcmi-";
    for (int i = 0; i < 6; ++i) name.push_back(kAlphabet[pick(random)]);
    fs::path path = directory / name;
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0600);
    if (fd >= 0) return {std::move(path), fd};  // owned from the start
    if (errno != EEXIST) {
      Fail(requested, "cannot create a file in " + directory.string() + ": " + ErrnoText(errno));
    }
  }
  Fail(requested, "cannot create a file in " + directory.string() + ": " + ErrnoText(EEXIST));
}

}  // namespace

void CheckOutputDirectory(const fs::path& requested) {
  std::error_code error;
  fs::path nearest = requested.empty() ? fs::path(".") : requested;
  // The nearest directory that exists is where the missing ones would be made.
  while (!fs::exists(nearest, error) && nearest.has_relative_path()) {
    nearest = nearest.has_parent_path() ? nearest.parent_path() : fs::path(".");
  }
  CheckDirectory(requested, nearest);
}

OutputTarget ResolveOutput(const fs::path& requested) {
  if (requested.empty()) Fail(requested, "empty output name");
  if (const std::optional<int> fd = DescriptorNamed(requested.string())) {
    return ResolveDescriptor(requested, *fd);
  }
  OutputTarget target;
  target.requested = requested;
  target.path = FollowLinks(requested);
  const fs::path directory = DirectoryOf(target.path);
  struct stat st {};
  if (::stat(target.path.c_str(), &st) == 0) {
    SetInode(target, st);
    if (S_ISDIR(st.st_mode)) Fail(requested, "is a directory");
    if (!S_ISREG(st.st_mode)) {
      // Written in place at Commit, but refused now if it could not be opened for writing,
      // before anything is computed. (Not opened here: opening a FIFO would wait for a reader.)
      if (::access(target.path.c_str(), W_OK) != 0) {
        Fail(requested, "cannot write: " + ErrnoText(errno));
      }
      target.kind = OutputTarget::Kind::kDevice;
      return target;
    }
    // Replacing is writing the file: refused where opening it for writing would be, and for
    // a file its owner has made read-only.
    if (::access(target.path.c_str(), W_OK) != 0 ||
        (st.st_mode & (S_IWUSR | S_IWGRP | S_IWOTH)) == 0) {
      Fail(requested, "cannot replace: " + ErrnoText(EACCES));
    }
  } else if (errno != ENOENT) {
    Fail(requested, ErrnoText(errno));
  }
  CheckDirectory(requested, directory);
  std::error_code error;
  target.absolute = fs::weakly_canonical(fs::absolute(target.path, error), error);
  return target;
}

bool SameFile(const OutputTarget& a, const OutputTarget& b) {
  if (a.kind == OutputTarget::Kind::kDevice || b.kind == OutputTarget::Kind::kDevice) return false;
  if (a.has_inode && b.has_inode) return a.device_id == b.device_id && a.inode == b.inode;
  if (a.has_inode || b.has_inode) return false;
  return a.absolute == b.absolute;
}

bool WritesTo(const OutputTarget& output, const fs::path& input) {
  struct stat st {};
  if (!output.has_inode || ::stat(input.c_str(), &st) != 0) return false;
  return output.device_id == static_cast<std::uint64_t>(st.st_dev) &&
         output.inode == static_cast<std::uint64_t>(st.st_ino);
}

OutputSet::~OutputSet() {
  for (const Staged& staged : staged_) {
    if (!staged.temporary.empty()) RemoveQuietly(staged.temporary);
  }
}

void OutputSet::Stage(const OutputTarget& target, std::string bytes) {
  if (target.kind != OutputTarget::Kind::kFile) {
    staged_.push_back({target, {}, {}, std::move(bytes)});
    return;
  }
  const fs::path directory = DirectoryOf(target.path);
  Temporary temporary = CreateTemporary(target.requested, directory);
  Descriptor& file = temporary.file();
  // The final permissions before any byte is written, so that no one the final mode shuts out
  // can read the data: a file written anew keeps those of the one it replaces.
  if (::fchmod(file.get(), FinalMode(target.path)) != 0) {
    Fail(target.requested, "cannot set permissions: " + ErrnoText(errno));
  }
  int error = WriteAll(file.get(), bytes);
  if (error == 0) error = SyncToDisk(file.get());
  const int closed = file.Close();
  if (error == 0) error = closed;
  if (error != 0) Fail(target.requested, "write failed: " + ErrnoText(error));
  staged_.push_back({target, temporary.path(), directory, {}});
  temporary.Keep();  // removed by the destructor from here on unless committed
}

void OutputSet::Commit() {
  // Descriptors and devices first: their writes cannot be taken back, but a failing one must
  // leave every file as it was, which the renames after it would not.
  for (const Staged& staged : staged_) {
    const OutputTarget& target = staged.target;
    if (target.kind == OutputTarget::Kind::kDescriptor) {
      // Text already printed through stdio comes first.
      if (target.descriptor == 1) std::fflush(stdout);
      if (target.descriptor == 2) std::fflush(stderr);
      if (const int error = WriteAll(target.descriptor, staged.bytes); error != 0) {
        Fail(target.requested, "write failed: " + ErrnoText(error));
      }
    } else if (target.kind == OutputTarget::Kind::kDevice) {
      Descriptor device(::open(target.path.c_str(), O_WRONLY | O_CLOEXEC));
      if (device.get() < 0) Fail(target.requested, "cannot open for writing: " + ErrnoText(errno));
      int error = WriteAll(device.get(), staged.bytes);
      const int closed = device.Close();
      if (error == 0) error = closed;
      if (error != 0) Fail(target.requested, "write failed: " + ErrnoText(error));
    }
  }
  for (Staged& staged : staged_) {
    if (staged.temporary.empty()) continue;
    if (::rename(staged.temporary.c_str(), staged.target.path.c_str()) != 0) {
      Fail(staged.target.requested, "cannot write: " + ErrnoText(errno));
    }
    staged.temporary.clear();
    SyncDirectory(staged.directory);
  }
}

}  // namespace fcmi::io
