// A store's write-ahead log damaged in the middle: SQLite alone would drop the committed updates
// after the damage without an error. The store refuses it, or, when asked, keeps a copy and
// opens what precedes the damage. Logs cut short by a crash open as before.
//
// The logs are real ones: a store is written, and its files are copied while it is open, as a
// crash would leave them. What SQLite keeps of a damaged log is read with SQLite itself, never
// with the code under test.
#include "write_ahead_log.hpp"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "log_layout.hpp"
#include "store.hpp"
#include "test_files.hpp"

namespace fcmi::server {
namespace {

namespace fs = std::filesystem;
using testing::LayoutOf;
using testing::LogLayout;
using testing::ReadBytes;
using testing::TempDir;
using testing::WriteBytes;

constexpr int kSide = 24;
constexpr std::uint64_t kUpdates = 12;

MapUpdate Patch(std::uint64_t version) {
  CellPatch patch;
  patch.x = static_cast<int>(version % 8);
  patch.y = 2;
  patch.width = 4;
  patch.height = 4;
  patch.values.assign(16, static_cast<float>(version) / 100.0F);
  MapUpdate update;
  update.patches.push_back(patch);
  return update;
}

// The store's files as a crash would leave them, when `from` is open.
void CopyStoreFiles(const fs::path& from, const fs::path& to) {
  fs::create_directories(to);
  for (const char* name : {"fcmi.sqlite3", "fcmi.sqlite3-wal"})
    fs::copy_file(from / name, to / name);
}

// A store with one map and kUpdates updates, copied into `crash` while it is open: its main
// file and a log that holds every update.
void WriteCrashImage(const fs::path& live, const fs::path& crash) {
  {
    MapConfig config;
    config.geometry = GridGeometry{kSide, kSide, 0.05, {}};
    config.params.beams = 16;
    auto store = Store::Open(live.string());
    store->PutMap(
        "m", config,
        OccupancyGrid(config.geometry, std::vector<float>(std::size_t{kSide} * kSide, 0.5F)), 0);
    for (std::uint64_t v = 1; v <= kUpdates; ++v) store->AppendUpdate("m", v, Patch(v));
    CopyStoreFiles(live, crash);
  }
  fs::remove_all(live);
}

// The version of map "m" after its updates, as SQLite itself reads the files in `dir`: a copy
// of them is opened, so that SQLite's recovery leaves the originals as they are.
std::int64_t VersionSqliteSees(const fs::path& dir) {
  TempDir copy;
  CopyStoreFiles(dir, copy.path);
  sqlite3* db = nullptr;
  const std::string path = (copy.path / "fcmi.sqlite3").string();
  std::int64_t version = -1;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE, nullptr) == SQLITE_OK) {
    sqlite3_stmt* query = nullptr;
    if (sqlite3_prepare_v2(db, "SELECT MAX(version) FROM updates WHERE id = 'm'", -1, &query,
                           nullptr) == SQLITE_OK &&
        sqlite3_step(query) == SQLITE_ROW) {
      version = sqlite3_column_int64(query, 0);
    }
    sqlite3_finalize(query);
  }
  sqlite3_close(db);
  return version;
}

std::uint64_t LoadedVersion(Store& store) {
  std::uint64_t loaded = 0;
  store.LoadAll([&](const std::string&, const MapConfig&, const OccupancyGrid&,
                    std::uint64_t version, std::uint64_t) { loaded = version; });
  return loaded;
}

class WriteAheadLog : public ::testing::Test {
 protected:
  void SetUp() override {
    WriteCrashImage(root_.path / "live", crash_);
    log_ = ReadBytes(crash_ / "fcmi.sqlite3-wal");
    layout_ = LayoutOf(log_);
    ASSERT_GE(layout_.frames, kUpdates) << "each update commits at least one frame";
    ASSERT_EQ(VersionSqliteSees(crash_), static_cast<std::int64_t>(kUpdates));
  }
  // The frames that end a transaction, in order.
  [[nodiscard]] std::vector<std::size_t> Commits() const {
    std::vector<std::size_t> commits;
    for (std::size_t f = 1; f <= layout_.frames; ++f) {
      if (testing::IsCommit(log_, layout_, f)) commits.push_back(f);
    }
    return commits;
  }
  // Flips one byte of a frame's page.
  void DamageFrame(std::size_t frame) {
    testing::DamageFrame(log_, layout_, frame);
    WriteBytes(crash_ / "fcmi.sqlite3-wal", log_);
  }

  TempDir root_;
  fs::path crash_ = root_.path / "crash";
  std::string log_;
  LogLayout layout_;
};

TEST_F(WriteAheadLog, AnIntactLogOpensWithEveryUpdate) {
  EXPECT_FALSE(FindLogDamage((crash_ / "fcmi.sqlite3-wal").string()).has_value());
  auto store = Store::Open(crash_.string());
  EXPECT_EQ(LoadedVersion(*store), kUpdates);
}

TEST_F(WriteAheadLog, DamageBeforeCommittedUpdatesIsRefusedAndNothingChanges) {
  const std::size_t frame = layout_.frames / 3;
  DamageFrame(frame);
  // Without the check, these updates would be gone.
  const std::int64_t kept_by_sqlite = VersionSqliteSees(crash_);
  ASSERT_LT(kept_by_sqlite, static_cast<std::int64_t>(kUpdates) - 1);

  const auto damage = FindLogDamage((crash_ / "fcmi.sqlite3-wal").string());
  ASSERT_TRUE(damage.has_value());
  EXPECT_EQ(damage->frame, static_cast<std::int64_t>(frame));
  EXPECT_EQ(damage->frames, static_cast<std::int64_t>(layout_.frames));
  EXPECT_GE(damage->later_commits, static_cast<std::int64_t>(kUpdates) - kept_by_sqlite - 1);

  const std::string main_file = ReadBytes(crash_ / "fcmi.sqlite3");
  try {
    (void)Store::Open(crash_.string());
    FAIL() << "a store with a damaged log opened";
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("fcmi.sqlite3-wal is damaged at frame " + std::to_string(frame) +
                           " of " + std::to_string(layout_.frames)),
              std::string::npos)
        << message;
    EXPECT_NE(message.find("--drop-damaged-log"), std::string::npos) << message;
  }
  EXPECT_EQ(ReadBytes(crash_ / "fcmi.sqlite3-wal"), log_);
  EXPECT_EQ(ReadBytes(crash_ / "fcmi.sqlite3"), main_file);
  EXPECT_TRUE(testing::DamagedLogCopies(crash_).empty());
}

TEST_F(WriteAheadLog, DroppingTheDamagedPartKeepsTheLogAndWhatPrecedesIt) {
  DamageFrame(layout_.frames / 2);
  const std::int64_t kept_by_sqlite = VersionSqliteSees(crash_);
  {
    auto store = Store::Open(crash_.string(), {.drop_damaged_log = true});
    EXPECT_EQ(static_cast<std::int64_t>(LoadedVersion(*store)), kept_by_sqlite);
    // The store takes writes again, and a crash now leaves no trace of the damage behind the
    // new frames: the next start needs no flag.
    store->AppendUpdate("m", static_cast<std::uint64_t>(kept_by_sqlite) + 1, Patch(99));
    CopyStoreFiles(crash_, root_.path / "second-crash");
  }
  const std::vector<fs::path> kept = testing::DamagedLogCopies(crash_);
  ASSERT_EQ(kept.size(), 1U);
  EXPECT_EQ(ReadBytes(kept[0]), log_);
  auto reopened = Store::Open((root_.path / "second-crash").string());
  EXPECT_EQ(static_cast<std::int64_t>(LoadedVersion(*reopened)), kept_by_sqlite + 1);
}

// The bounds of what is told from a torn write: damage before one commit only may be the last
// transaction torn by a crash; damage before two is not.
TEST_F(WriteAheadLog, DamageIsToldFromATornWriteByTheCommitsAfterIt) {
  const std::vector<std::size_t> commits = Commits();
  ASSERT_GE(commits.size(), 4U);
  const std::size_t last = commits[commits.size() - 1];
  const std::size_t before_last = commits[commits.size() - 2];
  ASSERT_GE(last - before_last, 2U) << "the last update should write more than one frame";
  const std::string whole = log_;
  // In the last transaction, before its intact commit: a torn write, no damage.
  DamageFrame(before_last + 1);
  EXPECT_FALSE(FindLogDamage((crash_ / "fcmi.sqlite3-wal").string()).has_value());
  auto store = Store::Open(crash_.string());
  EXPECT_EQ(LoadedVersion(*store), kUpdates - 1);
  store.reset();
  // The commit of the third transaction from the end: the two after it were acknowledged.
  fs::remove_all(crash_);
  WriteCrashImage(root_.path / "live", crash_);
  log_ = ReadBytes(crash_ / "fcmi.sqlite3-wal");
  ASSERT_EQ(log_.size(), whole.size());
  DamageFrame(commits[commits.size() - 3]);
  const auto damage = FindLogDamage((crash_ / "fcmi.sqlite3-wal").string());
  ASSERT_TRUE(damage.has_value());
  EXPECT_EQ(damage->later_commits, 2);
}

// What a crash leaves at the end of the log is no damage: the last transaction was never
// acknowledged.
TEST_F(WriteAheadLog, ALogCutShortOrTornInItsLastTransactionOpens) {
  const std::string whole = log_;
  const auto last = layout_.FrameOffset(layout_.frames);
  const std::vector<std::string> tails = {
      whole.substr(0, last + 24 + layout_.page_size / 2),  // the last frame half written
      whole.substr(0, last + 10),                          // its header cut
  };
  for (const std::string& tail : tails) {
    WriteBytes(crash_ / "fcmi.sqlite3-wal", tail);
    EXPECT_FALSE(FindLogDamage((crash_ / "fcmi.sqlite3-wal").string()).has_value());
  }
  log_ = whole;
  DamageFrame(layout_.frames);
  EXPECT_FALSE(FindLogDamage((crash_ / "fcmi.sqlite3-wal").string()).has_value());
  const std::int64_t kept_by_sqlite = VersionSqliteSees(crash_);
  auto store = Store::Open(crash_.string());
  EXPECT_EQ(static_cast<std::int64_t>(LoadedVersion(*store)), kept_by_sqlite);
  EXPECT_GE(kept_by_sqlite, static_cast<std::int64_t>(kUpdates) - 1);
}

TEST(FindLogDamage, ReadsAnyFileWithoutFailing) {
  TempDir dir;
  const fs::path path = dir.path / "log";
  EXPECT_FALSE(FindLogDamage(path.string()).has_value());  // missing
  std::mt19937 rng(7);
  for (const std::size_t size : {0, 1, 31, 32, 33, 4096, 70000}) {
    std::string bytes(size, '\0');
    for (char& c : bytes) c = static_cast<char>(rng());
    WriteBytes(path, bytes);
    EXPECT_FALSE(FindLogDamage(path.string()).has_value()) << size;
  }
  EXPECT_FALSE(FindLogDamage(dir.path.string()).has_value());  // a directory
}

}  // namespace
}  // namespace fcmi::server
