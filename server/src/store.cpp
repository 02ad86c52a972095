#include "store.hpp"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sqlite3.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/statvfs.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <vector>

#include "write_ahead_log.hpp"

namespace fcmi::server {

namespace {

// Little-endian fixed-width encoding of the stored records; the first byte is the format.
class Writer {
 public:
  template <typename T>
  void Put(T value) {
    const auto* bytes = reinterpret_cast<const char*>(&value);
    out_.append(bytes, sizeof(T));
  }
  void PutFloats(std::span<const float> values) {
    Put<std::uint64_t>(values.size());
    out_.append(reinterpret_cast<const char*>(values.data()), values.size_bytes());
  }
  [[nodiscard]] const std::string& str() const { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  explicit Reader(std::string_view data) : data_(data) {}
  template <typename T>
  T Get() {
    if (data_.size() < sizeof(T)) throw std::runtime_error("stored record is truncated");
    T value;
    std::memcpy(&value, data_.data(), sizeof(T));
    data_.remove_prefix(sizeof(T));
    return value;
  }
  std::vector<float> GetFloats() {
    const auto count = Get<std::uint64_t>();
    if (count > data_.size() / sizeof(float))
      throw std::runtime_error("stored record is truncated");
    std::vector<float> values(count);
    std::memcpy(values.data(), data_.data(), count * sizeof(float));
    data_.remove_prefix(count * sizeof(float));
    return values;
  }

 private:
  std::string_view data_;
};

constexpr std::uint8_t kFormat = 1;

// Every stored blob ends in the CRC-32 of what precedes it, so that a damaged record is found
// at start-up and reported, never loaded.
std::uint32_t Crc(std::string_view bytes) {
  return static_cast<std::uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size())));
}

std::string Sealed(std::string bytes) {
  const std::uint32_t crc = Crc(bytes);
  bytes.append(reinterpret_cast<const char*>(&crc), sizeof(crc));
  return bytes;
}

std::string Unsealed(const std::string& blob, const std::string& what) {
  std::uint32_t stored = 0;
  if (blob.size() < sizeof(stored)) throw std::runtime_error(what + " is truncated");
  const std::string_view body(blob.data(), blob.size() - sizeof(stored));
  std::memcpy(&stored, blob.data() + body.size(), sizeof(stored));
  if (stored != Crc(body)) throw std::runtime_error(what + " fails its checksum");
  return std::string(body);
}

std::string EncodeConfig(const MapConfig& c) {
  Writer w;
  w.Put(kFormat);
  w.Put<std::int32_t>(c.geometry.width);
  w.Put<std::int32_t>(c.geometry.height);
  w.Put(c.geometry.resolution);
  w.Put(c.geometry.origin.x);
  w.Put(c.geometry.origin.y);
  w.Put(c.geometry.origin.yaw);
  w.Put<std::int32_t>(c.params.beams);
  w.Put(c.params.ln_lambda);
  w.Put(c.params.p_unknown);
  w.Put<std::uint8_t>(c.params.semantics == Semantics::kPerMetre ? 1 : 0);
  w.Put(c.fov);
  w.Put(c.created_unix_ms);
  return w.str();
}

MapConfig DecodeConfig(std::string_view data) {
  Reader r(data);
  if (r.Get<std::uint8_t>() != kFormat) throw std::runtime_error("unknown map record format");
  MapConfig c;
  c.geometry.width = r.Get<std::int32_t>();
  c.geometry.height = r.Get<std::int32_t>();
  c.geometry.resolution = r.Get<double>();
  c.geometry.origin.x = r.Get<double>();
  c.geometry.origin.y = r.Get<double>();
  c.geometry.origin.yaw = r.Get<double>();
  c.params.beams = r.Get<std::int32_t>();
  c.params.ln_lambda = r.Get<double>();
  c.params.p_unknown = r.Get<double>();
  c.params.semantics = r.Get<std::uint8_t>() == 1 ? Semantics::kPerMetre : Semantics::kPerCell;
  c.fov = r.Get<double>();
  c.created_unix_ms = r.Get<std::int64_t>();
  return c;
}

std::string EncodeUpdate(const MapUpdate& u) {
  Writer w;
  w.Put(kFormat);
  w.Put<std::uint64_t>(u.patches.size());
  for (const CellPatch& p : u.patches) {
    w.Put<std::int32_t>(p.x);
    w.Put<std::int32_t>(p.y);
    w.Put<std::int32_t>(p.width);
    w.Put<std::int32_t>(p.height);
    w.PutFloats(p.values);
  }
  w.Put<std::uint64_t>(u.cells.size());
  for (const CellValue& c : u.cells) {
    w.Put<std::int32_t>(c.x);
    w.Put<std::int32_t>(c.y);
    w.Put(c.value);
  }
  return w.str();
}

MapUpdate DecodeUpdate(std::string_view data) {
  Reader r(data);
  if (r.Get<std::uint8_t>() != kFormat) throw std::runtime_error("unknown update record format");
  MapUpdate u;
  const auto patches = r.Get<std::uint64_t>();
  for (std::uint64_t i = 0; i < patches; ++i) {
    CellPatch p;
    p.x = r.Get<std::int32_t>();
    p.y = r.Get<std::int32_t>();
    p.width = r.Get<std::int32_t>();
    p.height = r.Get<std::int32_t>();
    p.values = r.GetFloats();
    u.patches.push_back(std::move(p));
  }
  const auto cells = r.Get<std::uint64_t>();
  for (std::uint64_t i = 0; i < cells; ++i) {
    CellValue c;
    c.x = r.Get<std::int32_t>();
    c.y = r.Get<std::int32_t>();
    c.value = r.Get<float>();
    u.cells.push_back(c);
  }
  return u;
}

std::string Blob(sqlite3_stmt* statement, int column) {
  const auto* data = static_cast<const char*>(sqlite3_column_blob(statement, column));
  return {data == nullptr ? "" : data,
          static_cast<std::size_t>(sqlite3_column_bytes(statement, column))};
}

// What a failed SQLite call means for the operator: ENOSPC and its kin are a full disk, EROFS
// and refused permissions a read-only one.
StoreFailure ClassifyFailure(int rc, int system_errno) {
  switch (rc & 0xff) {
    case SQLITE_FULL:
      return StoreFailure::kFull;
    case SQLITE_READONLY:
      return StoreFailure::kReadOnly;
    case SQLITE_TOOBIG:
      return StoreFailure::kTooLarge;
    case SQLITE_NOMEM:
      return StoreFailure::kOutOfMemory;
    case SQLITE_IOERR:
      if (rc == SQLITE_IOERR_NOMEM) return StoreFailure::kOutOfMemory;
      [[fallthrough]];
    case SQLITE_CANTOPEN:
      if (system_errno == ENOSPC || system_errno == EDQUOT || system_errno == EFBIG) {
        return StoreFailure::kFull;
      }
      if (system_errno == EROFS || system_errno == EACCES || system_errno == EPERM) {
        return StoreFailure::kReadOnly;
      }
      return StoreFailure::kOther;
    default:
      return StoreFailure::kOther;
  }
}

// SQLite often reports a failed write without the errno behind it: look at the directory
// itself. Returns kOther, with `why` empty, when nothing there explains the failure.
StoreFailure ProbeDirectory(const std::string& path, std::string& why) {
  const std::filesystem::path file(path);
  const std::string dir = file.parent_path().string();
  struct statvfs stats {};
  if (statvfs(dir.c_str(), &stats) == 0) {
    if ((stats.f_flag & ST_RDONLY) != 0) {
      why = "its file system is mounted read-only";
      return StoreFailure::kReadOnly;
    }
    const auto free_bytes = static_cast<std::uint64_t>(stats.f_bavail) * stats.f_frsize;
    constexpr std::uint64_t kLowSpace = 1U << 20;
    if (free_bytes < kLowSpace) {
      why = std::to_string(free_bytes) + " bytes are free there";
      return StoreFailure::kFull;
    }
  }
  if (access(dir.c_str(), W_OK) != 0) {
    why = "the directory cannot be written";
    return StoreFailure::kReadOnly;
  }
  rlimit limit{};
  if (getrlimit(RLIMIT_FSIZE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY) {
    for (const char* suffix : {"", "-wal"}) {
      std::error_code error;
      const std::uintmax_t size = std::filesystem::file_size(path + suffix, error);
      if (!error && size + (1U << 16) >= limit.rlim_cur) {
        why = "the server's file-size limit of " + std::to_string(limit.rlim_cur) +
              " bytes is reached";
        return StoreFailure::kFull;
      }
    }
  }
  return StoreFailure::kOther;
}

[[noreturn]] void ThrowFailure(sqlite3* db, const std::string& path, int rc,
                               const std::string& doing) {
  const int system_errno = sqlite3_system_errno(db);
  std::string what = "store " + path + ": " + doing + ": " + sqlite3_errstr(rc);
  const std::string detail = sqlite3_errmsg(db);
  if (detail != sqlite3_errstr(rc)) what += " (" + detail + ")";
  if (system_errno != 0) what += ": " + std::string(std::strerror(system_errno));
  StoreFailure failure = ClassifyFailure(rc, system_errno);
  if (failure == StoreFailure::kOther && (rc & 0xff) == SQLITE_IOERR) {
    std::string why;
    failure = ProbeDirectory(path, why);
    if (!why.empty()) what += " (" + why + ")";
  }
  throw StoreError(failure, what);
}

// SQLite URI for a path, for the open flags a plain filename cannot carry.
std::string FileUri(const std::string& path, const char* query) {
  std::string uri = "file:";
  for (const char c : path) {
    if (c == '%' || c == '?' || c == '#') {
      constexpr const char* kHex = "0123456789ABCDEF";
      uri += '%';
      uri += kHex[(static_cast<unsigned char>(c) >> 4) & 0xF];
      uri += kHex[static_cast<unsigned char>(c) & 0xF];
    } else {
      uri += c;
    }
  }
  return uri + "?" + query;
}

// An exclusive lock on the data directory for as long as a store has it open: two servers on
// one store would each take the other's updates for damage.
class DataDirectoryLock {
 public:
  explicit DataDirectoryLock(const std::string& data_dir) {
    const std::string path = data_dir + "/fcmi.lock";
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    // A read-only directory may not hold the file; its store only reads, and a writer elsewhere
    // could not write there either.
    if (fd_ < 0) fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) return;
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int reason = errno;
      ::close(fd_);
      fd_ = -1;
      throw std::runtime_error("data directory " + data_dir +
                               (reason == EWOULDBLOCK
                                    ? std::string(" is in use by another fcmi-server (it holds ") +
                                          path + "); stop that one or use another --data-dir"
                                    : " cannot be locked: " + std::string(std::strerror(reason))));
    }
  }
  ~DataDirectoryLock() {
    if (fd_ >= 0) ::close(fd_);  // closing releases the lock
  }
  DataDirectoryLock(const DataDirectoryLock&) = delete;
  DataDirectoryLock& operator=(const DataDirectoryLock&) = delete;

 private:
  int fd_ = -1;
};

std::int64_t UnixMillis() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// fsync of a file just written (or of a directory, for the entries in it), so that a kept
// copy survives a crash as the original would.
std::error_code SyncFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return {errno, std::generic_category()};
  const int rc = ::fsync(fd);
  const int reason = errno;
  ::close(fd);
  if (rc != 0) return {reason, std::generic_category()};
  return {};
}

std::string CreatedDirectory(const std::string& data_dir) {
  std::error_code error;
  std::filesystem::create_directories(data_dir, error);
  if (error) {
    throw std::runtime_error("cannot create data directory " + data_dir + ": " + error.message());
  }
  return data_dir;
}

class SqliteStore final : public Store {
 public:
  SqliteStore(const std::string& data_dir, const StoreOptions& options)
      : lock_(CreatedDirectory(data_dir)), path_(data_dir + "/fcmi.sqlite3") {
    CreateIfMissing(data_dir);
    RefuseEmptyFile();
    // Before SQLite opens the log: it would drop what follows the damage and, on closing,
    // fold the rest into the main file and delete the log.
    CheckLog(options);
    Connect(path_.c_str(), SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
    // SQLite falls back to reading when the file cannot be written. Without a write-ahead log
    // left behind, everything is in the main file: read it as immutable, which needs no shared
    // memory file beside it (a read-only directory cannot hold one).
    read_only_ = sqlite3_db_readonly(db_, "main") == 1;
    if (read_only_ && !std::filesystem::exists(path_ + "-wal")) {
      sqlite3_close(db_);
      db_ = nullptr;
      Connect(FileUri(path_, "immutable=1").c_str(), SQLITE_OPEN_READONLY | SQLITE_OPEN_URI);
    }
    // WAL with full sync: a committed update survives a crash or power loss.
    try {
      CheckIntegrity();
      if (read_only_) return;
      Exec("PRAGMA journal_mode=WAL");
      Exec("PRAGMA synchronous=FULL");
      CreateTables();
      EmptyLog();
    } catch (...) {
      // A refused store must not keep its handle: the destructor does not run for it.
      sqlite3_close(db_);
      throw;
    }
  }

  ~SqliteStore() override { sqlite3_close(db_); }
  SqliteStore(const SqliteStore&) = delete;
  SqliteStore& operator=(const SqliteStore&) = delete;

  [[nodiscard]] bool read_only() const override { return read_only_; }
  [[nodiscard]] const std::string& path() const override { return path_; }

  void PutMap(const std::string& id, const MapConfig& config, const OccupancyGrid& grid,
              std::uint64_t version) override {
    const std::scoped_lock lock(mutex_);
    RequireWritable();
    Writer cells;
    cells.PutFloats(grid.cells());
    Transaction transaction(*this);
    // A new map starts its log afresh, whatever a map of that ID once left behind.
    Statement(db_, "DELETE FROM updates WHERE id = ?").Text(1, id).Run(path_);
    Statement insert(db_, "INSERT INTO maps (id, config, cells, version) VALUES (?, ?, ?, ?)");
    insert.Text(1, id)
        .Bytes(2, Sealed(EncodeConfig(config)))
        .Bytes(3, Sealed(cells.str()))
        .Int(4, version)
        .Run(path_);
    transaction.Commit();
  }

  void AppendUpdate(const std::string& id, std::uint64_t version,
                    const MapUpdate& update) override {
    const std::scoped_lock lock(mutex_);
    RequireWritable();
    Statement insert(db_, "INSERT INTO updates (id, version, data) VALUES (?, ?, ?)");
    insert.Text(1, id).Int(2, version).Bytes(3, Sealed(EncodeUpdate(update))).Run(path_);
  }

  void DeleteMap(const std::string& id) override {
    const std::scoped_lock lock(mutex_);
    RequireWritable();
    Transaction transaction(*this);
    Statement(db_, "DELETE FROM updates WHERE id = ?").Text(1, id).Run(path_);
    Statement(db_, "DELETE FROM maps WHERE id = ?").Text(1, id).Run(path_);
    transaction.Commit();
  }

  void Compact(const std::string& id, const OccupancyGrid& grid, std::uint64_t version) override {
    const std::scoped_lock lock(mutex_);
    RequireWritable();
    Writer cells;
    cells.PutFloats(grid.cells());
    Transaction transaction(*this);
    Statement(db_, "UPDATE maps SET cells = ?, version = ? WHERE id = ?")
        .Bytes(1, Sealed(cells.str()))
        .Int(2, version)
        .Text(3, id)
        .Run(path_);
    Statement(db_, "DELETE FROM updates WHERE id = ? AND version <= ?")
        .Text(1, id)
        .Int(2, version)
        .Run(path_);
    transaction.Commit();
  }

  void LoadAll(const Visitor& visit) override {
    const std::scoped_lock lock(mutex_);
    Statement maps(db_, "SELECT id, config, cells, version FROM maps ORDER BY id");
    while (maps.Step(path_)) {
      const std::string id = reinterpret_cast<const char*>(sqlite3_column_text(maps.get(), 0));
      try {
        const MapConfig config = DecodeConfig(Unsealed(Blob(maps.get(), 1), "its record"));
        ValidateGeometry(config.geometry);
        Validate(config.params);
        const std::string cell_bytes = Unsealed(Blob(maps.get(), 2), "its cells");
        Reader reader(cell_bytes);
        OccupancyGrid grid(config.geometry, reader.GetFloats());
        const auto snapshot_version =
            static_cast<std::uint64_t>(sqlite3_column_int64(maps.get(), 3));
        std::uint64_t version = snapshot_version;
        Statement updates(db_,
                          "SELECT version, data FROM updates WHERE id = ? AND version > ? "
                          "ORDER BY version");
        updates.Text(1, id).Int(2, version);
        while (updates.Step(path_)) {
          const auto next = static_cast<std::uint64_t>(sqlite3_column_int64(updates.get(), 0));
          if (next != version + 1) {
            throw std::runtime_error("update " + std::to_string(version + 1) + " is missing");
          }
          const MapUpdate update =
              DecodeUpdate(Unsealed(Blob(updates.get(), 1), "update " + std::to_string(next)));
          ValidateUpdate(update, config.geometry);
          ApplyUpdate(update, grid);
          version = next;
        }
        visit(id, config, std::move(grid), version, snapshot_version);
      } catch (const std::exception& e) {
        throw std::runtime_error("store " + path_ + ": map " + id +
                                 " cannot be loaded: " + e.what());
      }
    }
  }

 private:
  // A prepared statement, finalised when it goes out of scope.
  class Statement {
   public:
    Statement(sqlite3* db, const char* sql) : db_(db) {
      const int rc = sqlite3_prepare_v2(db, sql, -1, &statement_, nullptr);
      if (rc != SQLITE_OK) {
        const char* file = sqlite3_db_filename(db, "main");
        ThrowFailure(db, file != nullptr ? file : "?", rc, std::string("cannot run ") + sql);
      }
    }
    ~Statement() { sqlite3_finalize(statement_); }
    Statement(const Statement&) = delete;
    Statement& operator=(const Statement&) = delete;

    // A bind that fails (a blob past SQLite's limit) would leave NULL in its place.
    Statement& Text(int i, const std::string& text) {
      return Bound(sqlite3_bind_text64(statement_, i, text.c_str(), text.size(), SQLITE_TRANSIENT,
                                       SQLITE_UTF8));
    }
    Statement& Bytes(int i, const std::string& bytes) {
      return Bound(
          sqlite3_bind_blob64(statement_, i, bytes.data(), bytes.size(), SQLITE_TRANSIENT));
    }
    Statement& Int(int i, std::uint64_t value) {
      return Bound(sqlite3_bind_int64(statement_, i, static_cast<sqlite3_int64>(value)));
    }
    Statement& Bound(int rc) {
      if (rc != SQLITE_OK) {
        const char* file = sqlite3_db_filename(db_, "main");
        ThrowFailure(db_, file != nullptr ? file : "?", rc,
                     std::string("cannot bind a value of ") + sqlite3_sql(statement_));
      }
      return *this;
    }
    void Run(const std::string& path) {
      const int rc = sqlite3_step(statement_);
      if (rc != SQLITE_DONE) ThrowFailure(db_, path, rc, sqlite3_sql(statement_));
    }
    bool Step(const std::string& path) {
      const int rc = sqlite3_step(statement_);
      if (rc == SQLITE_ROW) return true;
      if (rc != SQLITE_DONE) ThrowFailure(db_, path, rc, sqlite3_sql(statement_));
      return false;
    }
    [[nodiscard]] sqlite3_stmt* get() const { return statement_; }

   private:
    sqlite3* db_;
    sqlite3_stmt* statement_ = nullptr;
  };

  // Rolled back unless committed, so that a failed write leaves no transaction open behind it.
  class Transaction {
   public:
    explicit Transaction(SqliteStore& store) : store_(store) { store_.Exec("BEGIN IMMEDIATE"); }
    ~Transaction() {
      if (!committed_) sqlite3_exec(store_.db_, "ROLLBACK", nullptr, nullptr, nullptr);
    }
    Transaction(const Transaction&) = delete;
    Transaction& operator=(const Transaction&) = delete;
    void Commit() {
      store_.Exec("COMMIT");
      committed_ = true;
    }

   private:
    SqliteStore& store_;
    bool committed_ = false;
  };

  void Connect(const char* name, int flags) {
    const int rc = sqlite3_open_v2(name, &db_, flags | SQLITE_OPEN_FULLMUTEX, nullptr);
    if (rc == SQLITE_OK) return;
    const std::string message = db_ != nullptr ? sqlite3_errmsg(db_) : "out of memory";
    const int system_errno = db_ != nullptr ? sqlite3_system_errno(db_) : 0;
    sqlite3_close(db_);
    db_ = nullptr;
    throw std::runtime_error(
        "cannot open store " + path_ + ": " + message +
        (system_errno != 0 ? ": " + std::string(std::strerror(system_errno)) : std::string()));
  }

  void RequireWritable() const {
    if (read_only_) {
      throw StoreError(StoreFailure::kReadOnly,
                       "store " + path_ +
                           " was opened read-only (the file or its directory "
                           "cannot be written)");
    }
  }

  // SQLite's own check of the file's structure; a damaged file is named and refused.
  void CheckIntegrity() {
    Statement check(db_, "PRAGMA quick_check");
    while (check.Step(path_)) {
      const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(check.get(), 0));
      if (text == nullptr || std::string(text) != "ok") {
        throw std::runtime_error("store " + path_ +
                                 " is damaged: " + (text != nullptr ? text : "?"));
      }
    }
  }

  void CreateTables() {
    Exec(
        "CREATE TABLE IF NOT EXISTS maps (id TEXT PRIMARY KEY, config BLOB NOT NULL, "
        "cells BLOB NOT NULL, version INTEGER NOT NULL)");
    Exec(
        "CREATE TABLE IF NOT EXISTS updates (id TEXT NOT NULL, version INTEGER NOT NULL, "
        "data BLOB NOT NULL, PRIMARY KEY (id, version))");
  }

  // A new store is made whole under another name and renamed into place: a first start cut
  // short (a full disk, a kill) then leaves no empty file, which RefuseEmptyFile would take for
  // a truncated store. What such a start left under the other name is started afresh.
  void CreateIfMissing(const std::string& data_dir) {
    if (std::filesystem::exists(path_)) return;
    const std::string creating = path_ + ".creating";
    std::error_code ignored;
    std::filesystem::remove(creating, ignored);
    std::filesystem::remove(creating + "-journal", ignored);
    Connect(creating.c_str(), SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
    try {
      Exec("PRAGMA synchronous=FULL");
      CreateTables();
    } catch (...) {
      sqlite3_close(db_);
      db_ = nullptr;
      throw;
    }
    sqlite3_close(db_);  // no journal is left in rollback mode once the tables are made
    db_ = nullptr;
    std::error_code error = SyncFile(creating);
    if (!error) std::filesystem::rename(creating, path_, error);
    if (!error) error = SyncFile(data_dir);
    if (error) {
      throw std::runtime_error("cannot create store " + path_ + ": " + error.message());
    }
  }

  // SQLite takes an empty file for a new database, so a store truncated to nothing would come
  // up with no maps and no warning. The server's own store is never empty once created.
  void RefuseEmptyFile() const {
    std::error_code error;
    const auto size = std::filesystem::file_size(path_, error);
    if (error || size != 0 || std::filesystem::exists(path_ + "-wal")) return;
    throw std::runtime_error("store " + path_ +
                             " is empty (0 bytes) but a store is never empty once written: it "
                             "was truncated or damaged. Restore it from a copy, or remove it to "
                             "start with no maps");
  }

  // A log damaged before committed transactions is refused, or, when asked, kept as a copy
  // and opened as SQLite reads it.
  void CheckLog(const StoreOptions& options) const {
    const std::string log = path_ + "-wal";
    const std::optional<LogDamage> damage = FindLogDamage(log);
    if (!damage) return;
    const std::string what = "store " + path_ + ": its write-ahead log " + log +
                             " is damaged at frame " + std::to_string(damage->frame) + " of " +
                             std::to_string(damage->frames) + ", and " +
                             std::to_string(damage->later_commits) +
                             " committed transactions follow the damage, which SQLite would "
                             "drop without an error";
    if (!options.drop_damaged_log) {
      throw std::runtime_error(what +
                               ". Nothing was changed. Restore the data directory from a copy, "
                               "or start with --drop-damaged-log to keep what precedes the "
                               "damage (the damaged log is kept beside it)");
    }
    const std::string kept = log + ".damaged-" + std::to_string(UnixMillis());
    std::error_code error;
    std::filesystem::copy_file(log, kept, error);
    if (!error) error = SyncFile(kept);
    if (!error) error = SyncFile(std::filesystem::path(path_).parent_path().string());
    if (error) {
      std::error_code ignored;
      std::filesystem::remove(kept, ignored);
      throw std::runtime_error(what + ", and it cannot be kept as " + kept + ": " +
                               error.message() + ". Nothing was changed");
    }
    spdlog::warn("{}; dropping them as asked (--drop-damaged-log); the damaged log is kept as {}",
                 what, kept);
  }

  // Folds the log into the main file and empties it once SQLite has read it at start. What its
  // recovery passed over (a write torn by a crash, or damage dropped as asked) would otherwise
  // stay behind the frames written next, and a later start would take it for damage. A
  // failure (a full disk) leaves the log as it was, to be folded in later.
  void EmptyLog() {
    const int rc =
        sqlite3_wal_checkpoint_v2(db_, nullptr, SQLITE_CHECKPOINT_TRUNCATE, nullptr, nullptr);
    if (rc != SQLITE_OK) {
      spdlog::warn("store {}: the write-ahead log could not be folded into it at start: {}", path_,
                   sqlite3_errmsg(db_));
    }
  }

  void Exec(const char* sql) {
    const int rc = sqlite3_exec(db_, sql, nullptr, nullptr, nullptr);
    if (rc != SQLITE_OK) ThrowFailure(db_, path_, rc, sql);
  }

  DataDirectoryLock lock_;  // first in, last out: held while the database is open
  std::string path_;
  sqlite3* db_ = nullptr;
  bool read_only_ = false;
  std::mutex mutex_;
};

}  // namespace

std::unique_ptr<Store> Store::Open(const std::string& data_dir, const StoreOptions& options) {
  return std::make_unique<SqliteStore>(data_dir, options);
}

}  // namespace fcmi::server
