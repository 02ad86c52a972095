// How outputs are resolved, checked and written (fcmi/io/output_files.hpp), with the system
// calls observed directly.

#include "fcmi/io/output_files.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/inotify.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace fcmi::io {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

constexpr uid_t kNobody = 65534;

// The message of the IoError `resolve` throws; empty when it throws none.
template <typename F>
std::string IoErrorOf(F resolve) {
  try {
    resolve();
  } catch (const IoError& error) {
    return error.what();
  }
  return "";
}

class OutputFilesTest : public ::testing::Test {
 protected:
  TempDir dir_;
};

// A link planted in a sticky, world-writable directory by another user is not followed (as the
// kernel's fs.protected_symlinks would refuse), one of the caller's own or the directory
// owner's is.
TEST_F(OutputFilesTest, LinksInStickyDirectoriesFollowTheKernelRule) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to give files to another user";
  const fs::path shared = dir_ / "shared";
  fs::create_directory(shared);
  ASSERT_EQ(::chmod(shared.c_str(), 01777), 0);
  const fs::path victim = dir_ / "victim.txt";
  testing::WriteFile(victim, "precious");

  const fs::path planted = shared / "planted.npy";
  fs::create_symlink(victim, planted);
  ASSERT_EQ(::lchown(planted.c_str(), kNobody, kNobody), 0);
  const std::string message = IoErrorOf([&] { (void)ResolveOutput(planted); });
  EXPECT_NE(message.find("refusing to follow link"), std::string::npos) << message;
  EXPECT_NE(message.find("sticky world-writable"), std::string::npos) << message;

  const fs::path mine = shared / "mine.npy";
  fs::create_symlink(victim, mine);
  EXPECT_EQ(ResolveOutput(mine).path, victim);

  // The directory's owner's links are trusted too; a third user's are not.
  ASSERT_EQ(::chown(shared.c_str(), kNobody, kNobody), 0);
  EXPECT_EQ(ResolveOutput(planted).path, victim);
  ASSERT_EQ(::chown(shared.c_str(), kNobody - 1, kNobody - 1), 0);
  EXPECT_NE(IoErrorOf([&] { (void)ResolveOutput(planted); }), "");
  EXPECT_EQ(ResolveOutput(mine).path, victim);
  // Sticky without world write, or world-writable without sticky: links are followed.
  ASSERT_EQ(::chmod(shared.c_str(), 01775), 0);
  EXPECT_EQ(ResolveOutput(planted).path, victim);
  ASSERT_EQ(::chmod(shared.c_str(), 0777), 0);
  EXPECT_EQ(ResolveOutput(planted).path, victim);

  // Each link of a chain is judged in its own directory.
  ASSERT_EQ(::chmod(shared.c_str(), 01777), 0);
  const fs::path first = dir_ / "first.npy";
  fs::create_symlink(planted, first);
  EXPECT_NE(IoErrorOf([&] { (void)ResolveOutput(first); }), "");
  EXPECT_EQ(testing::ReadFile(victim), "precious");
}

// Sets the file mode creation mask for one test, restored after.
class ScopedUmask {
 public:
  explicit ScopedUmask(mode_t mask) : saved_(::umask(mask)) {}
  ~ScopedUmask() { ::umask(saved_); }
  ScopedUmask(const ScopedUmask&) = delete;
  ScopedUmask& operator=(const ScopedUmask&) = delete;

 private:
  mode_t saved_;
};

// What happens to the temporaries (".fcmi-*") in a directory, in order: 'a' for a change of
// permissions, 'w' for a write.
class TemporaryEvents {
 public:
  explicit TemporaryEvents(const fs::path& directory)
      : fd_(::inotify_init1(IN_NONBLOCK | IN_CLOEXEC)) {
    if (fd_ < 0 || ::inotify_add_watch(fd_, directory.c_str(), IN_ATTRIB | IN_MODIFY) < 0) {
      ADD_FAILURE() << "inotify: " << std::strerror(errno);
    }
  }
  ~TemporaryEvents() {
    if (fd_ >= 0) ::close(fd_);
  }
  TemporaryEvents(const TemporaryEvents&) = delete;
  TemporaryEvents& operator=(const TemporaryEvents&) = delete;

  [[nodiscard]] std::string Read() const {
    std::string events;
    alignas(inotify_event) std::array<char, 4096> buffer{};
    ssize_t n = 0;
    while ((n = ::read(fd_, buffer.data(), buffer.size())) > 0) {
      for (ssize_t at = 0; at < n;) {
        inotify_event event{};
        std::memcpy(&event, buffer.data() + at, sizeof event);
        const std::string name =
            event.len > 0 ? std::string(buffer.data() + at + sizeof event) : "";
        if (name.rfind(".fcmi-", 0) == 0) {
          if ((event.mask & IN_ATTRIB) != 0) events += 'a';
          if ((event.mask & IN_MODIFY) != 0) events += 'w';
        }
        at += static_cast<ssize_t>(sizeof event + event.len);
      }
    }
    return events;
  }

 private:
  int fd_;
};

mode_t ModeOf(const fs::path& path) {
  struct stat st {};
  EXPECT_EQ(::stat(path.c_str(), &st), 0) << path;
  return st.st_mode & 07777;
}

// A temporary gets its final permissions before any data, so no one they shut out can open it
// and read what is written: a replaced file's, or for a new file those the umask leaves.
TEST_F(OutputFilesTest, TemporaryHasItsFinalPermissionsBeforeTheData) {
  const ScopedUmask mask(027);
  const fs::path replaced = dir_ / "replaced.npy";
  testing::WriteFile(replaced, "old");
  ASSERT_EQ(::chmod(replaced.c_str(), 0600), 0);
  const fs::path shared = dir_ / "shared.npy";
  testing::WriteFile(shared, "old");
  ASSERT_EQ(::chmod(shared.c_str(), 0666), 0);  // wider than the umask allows a new file
  const fs::path created = dir_ / "created.npy";
  for (const fs::path& path : {replaced, shared, created}) {
    SCOPED_TRACE(path.filename().string());
    const mode_t expected = path == replaced ? 0600 : path == shared ? 0666 : 0640;
    TemporaryEvents events(dir_.path());
    OutputSet outputs;
    outputs.Stage(ResolveOutput(path), std::string(1000, 'x'));
    const std::string seen = events.Read();
    ASSERT_NE(seen.find('w'), std::string::npos) << seen;
    EXPECT_EQ(seen.front(), 'a') << seen;                     // permissions first
    EXPECT_EQ(seen.find('a', 1), std::string::npos) << seen;  // and never changed after
    for (const fs::directory_entry& entry : fs::directory_iterator(dir_.path())) {
      if (entry.path().filename().string().rfind(".fcmi-", 0) == 0) {
        EXPECT_EQ(ModeOf(entry.path()), expected) << entry.path();
      }
    }
    outputs.Commit();
    EXPECT_EQ(ModeOf(path), expected);
    EXPECT_EQ(testing::ReadFile(path), std::string(1000, 'x'));
  }
}

// A device, FIFO or socket the caller may not write is refused when it is resolved, before
// anything is computed, not when it is written.
TEST_F(OutputFilesTest, UnwritableDeviceIsRefusedUpFront) {
  const fs::path fifo = dir_ / "fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0444), 0);
  // The superuser may write anything: the check runs as another user in a child process.
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    if (::geteuid() == 0 && ::setresuid(kNobody, kNobody, kNobody) != 0) ::_exit(3);
    const std::string message = IoErrorOf([&] { (void)ResolveOutput(fifo); });
    ::_exit(message.find("Permission denied") != std::string::npos ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "1: not refused, 3: cannot change user";
}

// Standard input is never an output, even when it is open for writing (a terminal is, and so
// is `<>` in the shell): writing there is no one's intent.
TEST_F(OutputFilesTest, StandardInputIsNoOutput) {
  const fs::path file = dir_ / "stdin.txt";
  testing::WriteFile(file, "input");
  const int saved = ::dup(0);
  ASSERT_GE(saved, 0);
  const int rw = ::open(file.c_str(), O_RDWR | O_CLOEXEC);
  ASSERT_GE(rw, 0);
  ASSERT_EQ(::dup2(rw, 0), 0);
  ::close(rw);
  for (const char* name : {"/dev/stdin", "/dev/fd/0", "/proc/self/fd/0"}) {
    const std::string message = IoErrorOf([&] { (void)ResolveOutput(name); });
    EXPECT_NE(message.find("is standard input"), std::string::npos) << name << ": " << message;
  }
  ASSERT_EQ(::dup2(saved, 0), 0);
  ::close(saved);
  EXPECT_EQ(testing::ReadFile(file), "input");
}

}  // namespace
}  // namespace fcmi::io
