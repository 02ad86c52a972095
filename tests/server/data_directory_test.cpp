// The real fcmi-server binary on a data directory that fills up or cannot be written: changes
// are refused with a status that says why, reads go on, nothing refused is half-applied, and
// the server takes writes again once space returns.
//
// A full disk is a real one where the kernel allows private mounts: a small tmpfs in a mount
// namespace of its own, filled to the last byte. The server's file-size limit, lowered while it
// runs, fails its writes with EFBIG in the same places, and needs no privileges.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "fcmi/v1/fcmi.grpc.pb.h"
#include "log_layout.hpp"
#include "server_process.hpp"
#include "test_files.hpp"

namespace fcmi::server {
namespace {

namespace fs = std::filesystem;
using testing::FreePort;
using testing::ServerProcess;

constexpr int kSide = 96;

bool Shell(const std::string& command) { return std::system(command.c_str()) == 0; }

bool PrivateMountsWork() {
  static const bool works = Shell("unshare -m --propagation private true 2>/dev/null");
  return works;
}

// A process that holds a mount namespace in which `setup` (shell commands) has run; other
// processes join it through nsenter.
class MountNamespace {
 public:
  explicit MountNamespace(const std::string& setup) {
    const fs::path ready = fs::temp_directory_path() /
                           ("fcmi-ns-" + std::to_string(getpid()) + "-" + std::to_string(Serial()));
    pid_ = fork();
    if (pid_ == 0) {
      const std::string script = setup + " && touch " + ready.string() + " && exec sleep 100000";
      execlp("unshare", "unshare", "-m", "--propagation", "private", "sh", "-c", script.c_str(),
             nullptr);
      _exit(127);
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!fs::exists(ready) && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ready_ = fs::remove(ready);
  }
  ~MountNamespace() {
    kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
  }
  MountNamespace(const MountNamespace&) = delete;
  MountNamespace& operator=(const MountNamespace&) = delete;

  [[nodiscard]] bool ready() const { return ready_; }
  [[nodiscard]] std::vector<std::string> Launcher() const {
    return {"nsenter", "-t", std::to_string(pid_), "-m", "--"};
  }
  bool Sh(const std::string& command) const {
    return Shell("nsenter -t " + std::to_string(pid_) + " -m -- sh -c '" + command + "'");
  }

 private:
  static int Serial() {
    static int serial = 0;
    return ++serial;
  }
  pid_t pid_ = -1;
  bool ready_ = false;
};

grpc::Status CreateMap(v1::Fcmi::Stub& stub, const std::string& id, int side) {
  grpc::ClientContext context;
  v1::CreateMapRequest request;
  request.set_map_id(id);
  request.mutable_geometry()->set_width(side);
  request.mutable_geometry()->set_height(side);
  request.mutable_geometry()->set_resolution(0.1);
  request.mutable_settings()->mutable_sensor()->set_beams(16);
  v1::MapInfo reply;
  return stub.CreateMap(&context, request, &reply);
}

// A random 32x32 patch of map `id`.
v1::UpdateMapRequest RandomPatch(std::mt19937& rng, const std::string& id) {
  v1::UpdateMapRequest request;
  request.set_map_id(id);
  v1::Patch* patch = request.add_patches();
  constexpr int kPatch = 32;
  patch->set_x(static_cast<int>(rng() % (kSide - kPatch + 1)));
  patch->set_y(static_cast<int>(rng() % (kSide - kPatch + 1)));
  patch->set_width(kPatch);
  patch->set_height(kPatch);
  for (int i = 0; i < kPatch * kPatch; ++i) {
    patch->mutable_cells()->mutable_occupancy()->add_values(static_cast<float>(rng() % 101) /
                                                            100.0F);
  }
  return request;
}

void ApplyPatch(const v1::UpdateMapRequest& request, std::vector<float>& cells) {
  const v1::Patch& patch = request.patches(0);
  const int width = static_cast<int>(patch.width());
  for (int r = 0; r < static_cast<int>(patch.height()); ++r) {
    for (int c = 0; c < width; ++c) {
      cells[static_cast<std::size_t>(patch.y() + r) * kSide + (patch.x() + c)] =
          patch.cells().occupancy().values(r * width + c);
    }
  }
}

grpc::Status Update(v1::Fcmi::Stub& stub, const v1::UpdateMapRequest& request) {
  grpc::ClientContext context;
  v1::UpdateMapResponse reply;
  return stub.UpdateMap(&context, request, &reply);
}

struct StoredMap {
  grpc::Status status;
  std::vector<float> cells;
  std::uint64_t version = 0;
};

StoredMap GetMap(v1::Fcmi::Stub& stub, const std::string& id) {
  grpc::ClientContext context;
  v1::GetMapRequest request;
  request.set_map_id(id);
  request.set_include_cells(true);
  v1::GetMapResponse reply;
  StoredMap out;
  out.status = stub.GetMap(&context, request, &reply);
  out.cells.assign(reply.cells().values().begin(), reply.cells().values().end());
  out.version = reply.info().version();
  return out;
}

// The first surface chunk arrives: the map is served for reading.
bool SurfaceServed(v1::Fcmi::Stub& stub, const std::string& id) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::GetSurfaceRequest request;
  request.set_map_id(id);
  auto reader = stub.GetSurface(&context, request);
  v1::SurfaceChunk chunk;
  bool any = false;
  while (reader->Read(&chunk)) any = true;
  return reader->Finish().ok() && any;
}

// What a client knows: the state after each acknowledged update.
struct Record {
  std::vector<float> cells = std::vector<float>(kSide * kSide, -1.0F);  // unknown on the wire
  std::uint64_t version = 0;
};

void ExpectStored(v1::Fcmi::Stub& stub, const std::string& id, const Record& record) {
  const StoredMap stored = GetMap(stub, id);
  ASSERT_TRUE(stored.status.ok()) << stored.status.error_message();
  EXPECT_EQ(stored.version, record.version) << id;
  EXPECT_EQ(stored.cells, record.cells) << id << ": the map differs from what was acknowledged";
}

// Starts a server on `dir`, creates map "kept", sends it `updates` random patches (seeded)
// and stops it with `stop_signal`. `acknowledged` gets the map after each version, indexed by
// version.
void WriteKeptMap(const fs::path& dir, int port, int updates, unsigned seed, int stop_signal,
                  std::vector<Record>& acknowledged) {
  acknowledged.assign(1, Record{});
  ServerProcess server(dir, port);
  ASSERT_TRUE(server.started());
  ASSERT_TRUE(CreateMap(server.stub(), "kept", kSide).ok());
  std::mt19937 rng(seed);
  for (int i = 0; i < updates; ++i) {
    const v1::UpdateMapRequest update = RandomPatch(rng, "kept");
    ASSERT_TRUE(Update(server.stub(), update).ok());
    Record next = acknowledged.back();
    ApplyPatch(update, next.cells);
    ++next.version;
    acknowledged.push_back(std::move(next));
  }
  server.Signal(stop_signal);
}

// How the disk is made full and given space again.
class FullDisk {
 public:
  virtual ~FullDisk() = default;
  [[nodiscard]] virtual std::vector<std::string> Launcher() const = 0;
  virtual void Fill(pid_t server) = 0;
  virtual void Free(pid_t server) = 0;
};

// A 4 MiB tmpfs over the data directory, filled by a file that takes every free byte.
class FullTmpfs final : public FullDisk {
 public:
  explicit FullTmpfs(const fs::path& dir)
      : dir_(dir), mount_("mount -t tmpfs -o size=4m tmpfs " + dir.string()) {}
  [[nodiscard]] bool ready() const { return mount_.ready(); }
  [[nodiscard]] std::vector<std::string> Launcher() const override { return mount_.Launcher(); }
  void Fill(pid_t /*server*/) override {
    mount_.Sh("dd if=/dev/zero of=" + (dir_ / "filler").string() + " bs=4k 2>/dev/null; true");
  }
  void Free(pid_t /*server*/) override { mount_.Sh("rm -f " + (dir_ / "filler").string()); }

 private:
  fs::path dir_;
  MountNamespace mount_;
};

// The server's file-size limit lowered below its files' sizes: every write fails with EFBIG.
class FileSizeLimit final : public FullDisk {
 public:
  [[nodiscard]] std::vector<std::string> Launcher() const override { return {}; }
  void Fill(pid_t server) override {
    Shell("prlimit --pid " + std::to_string(server) + " --fsize=4096:unlimited");
  }
  void Free(pid_t server) override {
    Shell("prlimit --pid " + std::to_string(server) + " --fsize=unlimited:unlimited");
  }
};

class DataDirectory : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("fcmi-data-" + std::to_string(getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    Shell("chmod -R u+w " + dir_.string() + " 2>/dev/null");
    fs::remove_all(dir_);
  }
  fs::path dir_;
};

// A run of the server that is expected to end by itself: its exit status and output.
struct ServerExit {
  int status = -1;
  std::string output;
};
ServerExit RunServerToExit(const fs::path& data_dir, int port, const std::string& extra = "") {
  const std::string command = "timeout 30 " + testing::kServer.string() +
                              " --listen 127.0.0.1:" + std::to_string(port) + " --data-dir " +
                              data_dir.string() + " --threads 1 " + extra + " 2>&1";
  ServerExit run;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return run;
  char buffer[4096];
  for (std::size_t n = 0; (n = fread(buffer, 1, sizeof(buffer), pipe)) > 0;) {
    run.output.append(buffer, n);
  }
  run.status = pclose(pipe);
  return run;
}

// A start refused with `message`, not one that ran until the timeout.
void ExpectRefusedToStart(const ServerExit& run, const std::string& message,
                          const std::string& context = "") {
  ASSERT_TRUE(WIFEXITED(run.status)) << context << run.output;
  EXPECT_NE(WEXITSTATUS(run.status), 0) << context << run.output;
  EXPECT_NE(WEXITSTATUS(run.status), 124) << context << "it ran instead: " << run.output;
  EXPECT_NE(run.output.find(message), std::string::npos) << context << run.output;
}

// A second server on a data directory in use, or on an address in use, refuses to start: two
// servers would split the clients and take each other's updates for damage.
TEST_F(DataDirectory, ASecondServerOnTheSameDirectoryOrPortRefusesToStart) {
  const int port = FreePort();
  ServerProcess first(dir_, port);
  ASSERT_TRUE(first.started());
  ASSERT_TRUE(CreateMap(first.stub(), "kept", kSide).ok());

  const ServerExit same_dir = RunServerToExit(dir_, FreePort());
  ASSERT_NO_FATAL_FAILURE(ExpectRefusedToStart(same_dir, "is in use by another fcmi-server"));

  const fs::path other = dir_.string() + "-other";
  const ServerExit same_port = RunServerToExit(other, port);
  fs::remove_all(other);
  ASSERT_NO_FATAL_FAILURE(ExpectRefusedToStart(same_port, "cannot listen"));

  // The first is untouched, and once it is gone the directory opens again.
  grpc::ClientContext context;
  v1::ListMapsResponse maps;
  ASSERT_TRUE(first.stub().ListMaps(&context, v1::ListMapsRequest{}, &maps).ok());
  EXPECT_EQ(maps.maps_size(), 1);
  first.Signal(SIGTERM);
  ServerProcess again(dir_, port);
  EXPECT_TRUE(again.started());
}

// Bad flags are refused before anything starts, each with a message that names its bounds
// readably: addresses that would wrap or cannot be served, and limits out of range.
TEST_F(DataDirectory, BadFlagsAreRefusedAtTheCommandLine) {
  const std::pair<const char*, const char*> cases[] = {
      {"--listen 127.0.0.1:99999", "is not host:port"},
      {"--listen nonsense", "is not host:port"},
      {"--listen :", "is not host:port"},
      {"--metrics garbage", "is not host:port"},
      {"--metrics 127.0.0.1:70000", "is not host:port"},
      {"--max-maps 0", "--max-maps: value 0 is outside [1, inf)"},
      {"--max-calls-per-client 0", "--max-calls-per-client: value 0 is outside [1, inf)"},
      {"--keepalive-time 5", "--keepalive-time: value 5 is outside [10, 86400]"},
      {"--max-message-bytes 1024", "value 1024 is outside [65536, 1073741824]"},
      {"--threads nan", "'nan' is not a number"},
  };
  for (const auto& [extra, message] : cases) {
    const ServerExit run = RunServerToExit(dir_, FreePort(), extra);
    ASSERT_NO_FATAL_FAILURE(ExpectRefusedToStart(run, message, std::string(extra) + ": "));
  }
}

enum class Fullness { kTmpfs, kFileSizeLimit };

class FullDataDirectory : public DataDirectory, public ::testing::WithParamInterface<Fullness> {};

TEST_P(FullDataDirectory, RefusesChangesServesReadsAndRecoversWhenSpaceReturns) {
  std::unique_ptr<FullDisk> disk;
  if (GetParam() == Fullness::kTmpfs) {
    if (!PrivateMountsWork())
      GTEST_SKIP() << "no private mounts here; the file-size limit stands in";
    auto tmpfs = std::make_unique<FullTmpfs>(dir_);
    ASSERT_TRUE(tmpfs->ready()) << "the private tmpfs did not come up";
    disk = std::move(tmpfs);
  } else {
    disk = std::make_unique<FileSizeLimit>();
  }
  const int port = FreePort();
  Record filling;
  Record bystander;
  {
    ServerProcess server(dir_, port, {}, disk->Launcher());
    ASSERT_TRUE(server.started());
    ASSERT_TRUE(CreateMap(server.stub(), "filling", kSide).ok());
    ASSERT_TRUE(CreateMap(server.stub(), "bystander", kSide).ok());
    std::mt19937 rng(11);
    for (int i = 0; i < 5; ++i) {
      const v1::UpdateMapRequest update = RandomPatch(rng, "bystander");
      ASSERT_TRUE(Update(server.stub(), update).ok());
      ApplyPatch(update, bystander.cells);
      ++bystander.version;
    }

    disk->Fill(server.pid());
    // Writes may still fit in space the store already holds; keep writing until one fails.
    grpc::Status refused;
    for (int i = 0; i < 2000 && refused.ok(); ++i) {
      const v1::UpdateMapRequest update = RandomPatch(rng, "filling");
      refused = Update(server.stub(), update);
      if (refused.ok()) {
        ApplyPatch(update, filling.cells);
        ++filling.version;
      }
    }
    ASSERT_FALSE(refused.ok()) << "2000 updates fitted on a full disk";
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
        << refused.error_message();
    EXPECT_NE(refused.error_message().find("data directory is full"), std::string::npos)
        << refused.error_message();
    const grpc::Status create = CreateMap(server.stub(), "newcomer", kSide);
    EXPECT_EQ(create.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << create.error_message();

    // Reads go on, and the refused update left no trace.
    ExpectStored(server.stub(), "filling", filling);
    ExpectStored(server.stub(), "bystander", bystander);
    EXPECT_TRUE(SurfaceServed(server.stub(), "filling"));
    EXPECT_EQ(GetMap(server.stub(), "newcomer").status.error_code(), grpc::StatusCode::NOT_FOUND);

    disk->Free(server.pid());
    const v1::UpdateMapRequest update = RandomPatch(rng, "filling");
    const grpc::Status accepted = Update(server.stub(), update);
    ASSERT_TRUE(accepted.ok()) << "still refused after space returned: "
                               << accepted.error_message();
    ApplyPatch(update, filling.cells);
    ++filling.version;
    EXPECT_TRUE(CreateMap(server.stub(), "newcomer", kSide).ok());
    const int status = server.Signal(SIGTERM);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  // What was acknowledged, and only that, is there after a restart.
  ServerProcess server(dir_, port, {}, disk->Launcher());
  ASSERT_TRUE(server.started());
  ExpectStored(server.stub(), "filling", filling);
  ExpectStored(server.stub(), "bystander", bystander);
  EXPECT_TRUE(GetMap(server.stub(), "newcomer").status.ok());
}

INSTANTIATE_TEST_SUITE_P(TmpfsAndFileSizeLimit, FullDataDirectory,
                         ::testing::Values(Fullness::kTmpfs, Fullness::kFileSizeLimit),
                         [](const auto& info) {
                           return std::string(info.param == Fullness::kTmpfs ? "Tmpfs"
                                                                             : "FileSizeLimit");
                         });

// A crash leaves the log, and the log is damaged in the middle: SQLite would drop the updates
// after the damage without an error. The server refuses to start, says where, and changes
// nothing; with --drop-damaged-log it serves the map as one of the acknowledged versions, keeps
// the damaged log beside the store, and takes updates again.
TEST_F(DataDirectory, ADamagedLogStopsTheStartUnlessTheLossIsAccepted) {
  const int port = FreePort();
  std::vector<Record> acknowledged;
  ASSERT_NO_FATAL_FAILURE(WriteKeptMap(dir_, port, 12, 11, SIGKILL, acknowledged));
  const fs::path log = dir_ / "fcmi.sqlite3-wal";
  std::string bytes = testing::ReadBytes(log);
  const testing::LogLayout layout = testing::LayoutOf(bytes);
  ASSERT_GE(layout.frames, 12U);
  testing::DamageFrame(bytes, layout, layout.frames / 3);
  testing::WriteBytes(log, bytes);

  const ServerExit refused = RunServerToExit(dir_, FreePort());
  ASSERT_NO_FATAL_FAILURE(ExpectRefusedToStart(refused, "fcmi.sqlite3-wal is damaged at frame"));
  EXPECT_NE(refused.output.find("--drop-damaged-log"), std::string::npos) << refused.output;
  EXPECT_EQ(testing::ReadBytes(log), bytes) << "the refused start changed the log";

  ServerProcess server(dir_, port, {"--drop-damaged-log"});
  ASSERT_TRUE(server.started());
  const StoredMap stored = GetMap(server.stub(), "kept");
  ASSERT_TRUE(stored.status.ok()) << stored.status.error_message();
  ASSERT_LT(stored.version, 12U) << "nothing was lost: the damage was not where it was meant";
  ExpectStored(server.stub(), "kept", acknowledged[stored.version]);
  const std::vector<fs::path> kept = testing::DamagedLogCopies(dir_);
  ASSERT_EQ(kept.size(), 1U);
  EXPECT_EQ(testing::ReadBytes(kept[0]), bytes);
  std::mt19937 rng(12);
  EXPECT_TRUE(Update(server.stub(), RandomPatch(rng, "kept")).ok());
}

// Makes the data directory read-only for the processes of a mount namespace (a read-only bind
// mount), or for everyone when the tests do not run as root (permissions). Null if neither
// works here.
std::unique_ptr<MountNamespace> ReadOnly(const fs::path& dir, bool& read_only) {
  read_only = false;
  if (geteuid() != 0) {
    read_only = Shell("chmod -R a-w " + dir.string());
    return nullptr;
  }
  if (!PrivateMountsWork()) return nullptr;
  auto mount =
      std::make_unique<MountNamespace>("mount --bind " + dir.string() + " " + dir.string() +
                                       " && mount -o remount,bind,ro " + dir.string());
  read_only = mount->ready();
  return mount;
}

void ExpectReadOnlyService(v1::Fcmi::Stub& stub, const Record& record) {
  ExpectStored(stub, "kept", record);
  EXPECT_TRUE(SurfaceServed(stub, "kept"));
  std::mt19937 rng(5);
  const grpc::Status update = Update(stub, RandomPatch(rng, "kept"));
  EXPECT_EQ(update.error_code(), grpc::StatusCode::UNAVAILABLE) << update.error_message();
  EXPECT_NE(update.error_message().find("read-only"), std::string::npos) << update.error_message();
  EXPECT_EQ(CreateMap(stub, "another", kSide).error_code(), grpc::StatusCode::UNAVAILABLE);
  grpc::ClientContext context;
  v1::DeleteMapRequest request;
  request.set_map_id("kept");
  v1::DeleteMapResponse reply;
  EXPECT_EQ(stub.DeleteMap(&context, request, &reply).error_code(), grpc::StatusCode::UNAVAILABLE);
  ExpectStored(stub, "kept", record);
}

// The store as a clean shutdown leaves it (one file) and as a crash does (with its log).
class ReadOnlyDataDirectory : public DataDirectory, public ::testing::WithParamInterface<int> {};

TEST_P(ReadOnlyDataDirectory, ServesStoredMapsAndRefusesChanges) {
  const int stop_signal = GetParam();
  const int port = FreePort();
  std::vector<Record> acknowledged;
  ASSERT_NO_FATAL_FAILURE(WriteKeptMap(dir_, port, 20, 3, stop_signal, acknowledged));
  const Record& record = acknowledged.back();
  EXPECT_EQ(fs::exists(dir_ / "fcmi.sqlite3-wal"), stop_signal == SIGKILL);
  bool read_only = false;
  const std::unique_ptr<MountNamespace> mount = ReadOnly(dir_, read_only);
  if (!read_only) GTEST_SKIP() << "cannot make a directory read-only here";
  {
    ServerProcess server(dir_, port, {}, mount ? mount->Launcher() : std::vector<std::string>{});
    ASSERT_TRUE(server.started()) << "the server did not start on a read-only data directory";
    ExpectReadOnlyService(server.stub(), record);
  }
  // Writable again: the same store takes changes.
  Shell("chmod -R u+w " + dir_.string());
  ServerProcess server(dir_, port);
  ASSERT_TRUE(server.started());
  ExpectStored(server.stub(), "kept", record);
  std::mt19937 rng(9);
  EXPECT_TRUE(Update(server.stub(), RandomPatch(rng, "kept")).ok());
}

INSTANTIATE_TEST_SUITE_P(AfterShutdownAndCrash, ReadOnlyDataDirectory,
                         ::testing::Values(SIGTERM, SIGKILL), [](const auto& info) {
                           return std::string(info.param == SIGKILL ? "AfterCrash"
                                                                    : "AfterShutdown");
                         });

}  // namespace
}  // namespace fcmi::server
