// How outputs are resolved, checked and written (fcmi/io/output_files.hpp), with the system
// calls observed directly.

#include "fcmi/io/output_files.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <string>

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

}  // namespace
}  // namespace fcmi::io
