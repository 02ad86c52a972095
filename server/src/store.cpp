#include "store.hpp"

#include <sqlite3.h>
#include <zlib.h>

#include <cstring>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <vector>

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

class SqliteStore final : public Store {
 public:
  explicit SqliteStore(const std::string& data_dir) : path_(data_dir + "/fcmi.sqlite3") {
    std::error_code error;
    std::filesystem::create_directories(data_dir, error);
    if (error)
      throw std::runtime_error("cannot create data directory " + data_dir + ": " + error.message());
    if (sqlite3_open_v2(path_.c_str(), &db_,
                        SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                        nullptr) != SQLITE_OK) {
      const std::string message = db_ != nullptr ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      throw std::runtime_error("cannot open store " + path_ + ": " + message);
    }
    // WAL with full sync: a committed update survives a crash or power loss.
    try {
      CheckIntegrity();
      Exec("PRAGMA journal_mode=WAL");
      Exec("PRAGMA synchronous=FULL");
      Exec(
          "CREATE TABLE IF NOT EXISTS maps (id TEXT PRIMARY KEY, config BLOB NOT NULL, "
          "cells BLOB NOT NULL, version INTEGER NOT NULL)");
      Exec(
          "CREATE TABLE IF NOT EXISTS updates (id TEXT NOT NULL, version INTEGER NOT NULL, "
          "data BLOB NOT NULL, PRIMARY KEY (id, version))");
    } catch (...) {
      // A refused store must not keep its handle: the destructor does not run for it.
      sqlite3_close(db_);
      throw;
    }
  }

  ~SqliteStore() override { sqlite3_close(db_); }
  SqliteStore(const SqliteStore&) = delete;
  SqliteStore& operator=(const SqliteStore&) = delete;

  void PutMap(const std::string& id, const MapConfig& config, const OccupancyGrid& grid,
              std::uint64_t version) override {
    const std::scoped_lock lock(mutex_);
    Writer cells;
    cells.PutFloats(grid.cells());
    Statement insert(db_, "INSERT INTO maps (id, config, cells, version) VALUES (?, ?, ?, ?)");
    insert.Text(1, id)
        .Bytes(2, Sealed(EncodeConfig(config)))
        .Bytes(3, Sealed(cells.str()))
        .Int(4, version)
        .Run(path_);
  }

  void AppendUpdate(const std::string& id, std::uint64_t version,
                    const MapUpdate& update) override {
    const std::scoped_lock lock(mutex_);
    Statement insert(db_, "INSERT INTO updates (id, version, data) VALUES (?, ?, ?)");
    insert.Text(1, id).Int(2, version).Bytes(3, Sealed(EncodeUpdate(update))).Run(path_);
  }

  void DeleteMap(const std::string& id) override {
    const std::scoped_lock lock(mutex_);
    Exec("BEGIN");
    Statement(db_, "DELETE FROM updates WHERE id = ?").Text(1, id).Run(path_);
    Statement(db_, "DELETE FROM maps WHERE id = ?").Text(1, id).Run(path_);
    Exec("COMMIT");
  }

  void Compact(const std::string& id, const OccupancyGrid& grid, std::uint64_t version) override {
    const std::scoped_lock lock(mutex_);
    Writer cells;
    cells.PutFloats(grid.cells());
    Exec("BEGIN");
    Statement(db_, "UPDATE maps SET cells = ?, version = ? WHERE id = ?")
        .Bytes(1, Sealed(cells.str()))
        .Int(2, version)
        .Text(3, id)
        .Run(path_);
    Statement(db_, "DELETE FROM updates WHERE id = ? AND version <= ?")
        .Text(1, id)
        .Int(2, version)
        .Run(path_);
    Exec("COMMIT");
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
        auto version = static_cast<std::uint64_t>(sqlite3_column_int64(maps.get(), 3));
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
        visit(id, config, std::move(grid), version);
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
      if (sqlite3_prepare_v2(db, sql, -1, &statement_, nullptr) != SQLITE_OK) {
        const char* file = sqlite3_db_filename(db, "main");
        throw std::runtime_error(std::string("store ") + (file != nullptr ? file : "?") +
                                 ": cannot run " + sql + ": " + sqlite3_errmsg(db));
      }
    }
    ~Statement() { sqlite3_finalize(statement_); }
    Statement(const Statement&) = delete;
    Statement& operator=(const Statement&) = delete;

    Statement& Text(int i, const std::string& text) {
      sqlite3_bind_text(statement_, i, text.c_str(), static_cast<int>(text.size()),
                        SQLITE_TRANSIENT);
      return *this;
    }
    Statement& Bytes(int i, const std::string& bytes) {
      sqlite3_bind_blob64(statement_, i, bytes.data(), bytes.size(), SQLITE_TRANSIENT);
      return *this;
    }
    Statement& Int(int i, std::uint64_t value) {
      sqlite3_bind_int64(statement_, i, static_cast<sqlite3_int64>(value));
      return *this;
    }
    void Run(const std::string& path) {
      const int rc = sqlite3_step(statement_);
      if (rc != SQLITE_DONE) Throw(path, rc);
    }
    bool Step(const std::string& path) {
      const int rc = sqlite3_step(statement_);
      if (rc == SQLITE_ROW) return true;
      if (rc != SQLITE_DONE) Throw(path, rc);
      return false;
    }
    [[nodiscard]] sqlite3_stmt* get() const { return statement_; }

   private:
    [[noreturn]] void Throw(const std::string& path, int rc) const {
      throw std::runtime_error("store " + path + ": " + sqlite3_errstr(rc) + " (" +
                               sqlite3_errmsg(db_) + ")");
    }
    sqlite3* db_;
    sqlite3_stmt* statement_ = nullptr;
  };

  // SQLite's own check of the file's structure; a damaged file is named and refused.
  void CheckIntegrity() {
    Statement check(db_, "PRAGMA quick_check");
    while (check.Step(path_)) {
      const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(check.get(), 0));
      if (text == nullptr || std::string(text) != "ok") {
        throw std::runtime_error("store " + path_ + " is damaged: " + (text ? text : "?"));
      }
    }
  }

  void Exec(const char* sql) {
    char* message = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &message) != SQLITE_OK) {
      const std::string text = message != nullptr ? message : "unknown error";
      sqlite3_free(message);
      throw std::runtime_error("store " + path_ + ": " + sql + ": " + text);
    }
  }

  std::string path_;
  sqlite3* db_ = nullptr;
  std::mutex mutex_;
};

}  // namespace

std::unique_ptr<Store> Store::Open(const std::string& data_dir) {
  return std::make_unique<SqliteStore>(data_dir);
}

}  // namespace fcmi::server
