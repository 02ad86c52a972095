#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace fcmi::server {

// Damage in a SQLite write-ahead log that SQLite itself would pass over in silence: it reads
// the log up to the first frame that fails its checksum and drops everything after it, so a
// damaged frame in the middle of the log loses every transaction committed after it.
struct LogDamage {
  std::int64_t frame = 0;          // the first bad frame, counted from 1
  std::int64_t frames = 0;         // whole frames in the file
  std::int64_t later_commits = 0;  // intact commit frames of the same log after the bad one
};

// Reads the log at `path` frame by frame (the file format of sqlite.org/fileformat2.html)
// without opening it with SQLite. Returns the damage only where it is certain that committed,
// synced transactions follow it: at least two intact commit frames of the log's generation
// after the bad frame. With full sync SQLite writes a transaction only once the one before is
// on disk, so an earlier commit frame followed by another was acknowledged. A bad frame in the
// last transaction (a write torn by a crash, never acknowledged) is no damage, and neither is
// damage to the commit frame of the one before it, which cannot be told from that. A missing,
// unreadable or foreign file gives nullopt, and so does a header that fails its checksum: the
// header is rewritten when the log starts afresh, so a torn header over frames already folded
// into the main file looks the same. Each commit is taken for one transaction, as SQLite writes
// them with its default powersafe overwrite (no padding frames).
[[nodiscard]] std::optional<LogDamage> FindLogDamage(const std::string& path);

}  // namespace fcmi::server
