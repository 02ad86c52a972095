// OutputSet syncs each file's data to disk before renaming it over the old one, and the
// directory after the rename. A separate binary: it replaces fsync to watch and fail it.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <filesystem>
#include <string>

#include "fcmi/io/error.hpp"
#include "fcmi/io/output_files.hpp"
#include "test_util.hpp"

namespace {

std::atomic<int> g_file_syncs{0};
std::atomic<int> g_directory_syncs{0};
std::atomic<bool> g_fail_syncs{false};

}  // namespace

// Takes the place of the C library's fsync for the code linked into this binary.
extern "C" int fsync(int fd) {
  struct stat st {};
  if (::fstat(fd, &st) == 0) {
    (S_ISDIR(st.st_mode) ? g_directory_syncs : g_file_syncs)++;
  }
  if (g_fail_syncs) {
    errno = EIO;
    return -1;
  }
  return static_cast<int>(::syscall(SYS_fsync, fd));
}

namespace fcmi::io {
namespace {

namespace fs = std::filesystem;

class OutputSyncTest : public ::testing::Test {
 protected:
  void SetUp() override {
    g_file_syncs = 0;
    g_directory_syncs = 0;
    g_fail_syncs = false;
  }
  void TearDown() override { g_fail_syncs = false; }
  testing::TempDir dir_;
};

TEST_F(OutputSyncTest, EachFileIsSyncedBeforeItsRenameAndTheDirectoryAfter) {
  testing::WriteFile(dir_ / "a.npy", "old");
  OutputSet outputs;
  outputs.Stage(ResolveOutput(dir_ / "a.npy"), "new a");
  outputs.Stage(ResolveOutput(dir_ / "b.png"), "new b");
  EXPECT_EQ(g_file_syncs, 2);
  EXPECT_EQ(g_directory_syncs, 0);
  EXPECT_EQ(testing::ReadFile(dir_ / "a.npy"), "old");
  outputs.Commit();
  EXPECT_EQ(g_file_syncs, 2);
  EXPECT_EQ(g_directory_syncs, 2);
  EXPECT_EQ(testing::ReadFile(dir_ / "a.npy"), "new a");
  EXPECT_EQ(testing::ReadFile(dir_ / "b.png"), "new b");
}

TEST_F(OutputSyncTest, AFileThatCannotBeSyncedReplacesNothing) {
  testing::WriteFile(dir_ / "a.npy", "old");
  const OutputTarget target = ResolveOutput(dir_ / "a.npy");
  g_fail_syncs = true;
  OutputSet outputs;
  try {
    outputs.Stage(target, "new");
    ADD_FAILURE() << "staged although the data could not be synced";
  } catch (const IoError& error) {
    EXPECT_NE(std::string(error.what()).find("write failed: Input/output error"), std::string::npos)
        << error.what();
  }
  EXPECT_EQ(testing::ReadFile(dir_ / "a.npy"), "old");
  for (const fs::directory_entry& entry : fs::directory_iterator(dir_.path())) {
    EXPECT_EQ(entry.path().filename(), "a.npy") << "left behind: " << entry.path();
  }
}

}  // namespace
}  // namespace fcmi::io
