#pragma once

// Where the frames of a SQLite write-ahead log lie, read from its header
// (sqlite.org/fileformat2.html), for tests that damage a log on purpose.

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace fcmi::server::testing {

struct LogLayout {
  std::size_t page_size = 0;
  std::size_t frames = 0;
  // Where frame `frame` (counted from 1) starts: its 24-byte header, then its page.
  [[nodiscard]] std::size_t FrameOffset(std::size_t frame) const {
    return kHeaderBytes + (frame - 1) * (kFrameHeaderBytes + page_size);
  }
  static constexpr std::size_t kHeaderBytes = 32;
  static constexpr std::size_t kFrameHeaderBytes = 24;
};

inline LogLayout LayoutOf(const std::string& log) {
  const auto byte = [&](std::size_t i) { return std::size_t{static_cast<unsigned char>(log[i])}; };
  LogLayout layout;
  if (log.size() < LogLayout::kHeaderBytes) return layout;
  layout.page_size = (byte(8) << 24) | (byte(9) << 16) | (byte(10) << 8) | byte(11);
  if (layout.page_size == 0) return layout;
  layout.frames =
      (log.size() - LogLayout::kHeaderBytes) / (LogLayout::kFrameHeaderBytes + layout.page_size);
  return layout;
}

// Whether frame `frame` ends a transaction (its header holds the database size after it).
inline bool IsCommit(const std::string& log, const LogLayout& layout, std::size_t frame) {
  const std::size_t at = layout.FrameOffset(frame) + 4;
  return log[at] != 0 || log[at + 1] != 0 || log[at + 2] != 0 || log[at + 3] != 0;
}

// Flips one bit of frame `frame`'s page in `log`.
inline void DamageFrame(std::string& log, const LogLayout& layout, std::size_t frame) {
  log[layout.FrameOffset(frame) + LogLayout::kFrameHeaderBytes + 100] ^= 0x10;
}

// The copies of a damaged log the store keeps in `dir` (fcmi.sqlite3-wal.damaged-<unix ms>).
inline std::vector<std::filesystem::path> DamagedLogCopies(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> copies;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().filename().string().starts_with("fcmi.sqlite3-wal.damaged-")) {
      copies.push_back(entry.path());
    }
  }
  return copies;
}

}  // namespace fcmi::server::testing
