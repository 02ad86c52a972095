#include "write_ahead_log.hpp"

#include <array>
#include <cstddef>
#include <fstream>
#include <span>
#include <vector>

namespace fcmi::server {

namespace {

constexpr std::size_t kHeaderBytes = 32;
constexpr std::size_t kFrameHeaderBytes = 24;
constexpr std::uint32_t kMagicLittleEndian = 0x377f0682;  // checksum words little-endian
constexpr std::uint32_t kMagicBigEndian = 0x377f0683;
constexpr std::uint32_t kFormatVersion = 3007000;

// The header fields are big-endian whatever the checksum's byte order.
std::uint32_t BigEndian(std::span<const unsigned char> bytes, std::size_t at) {
  return (std::uint32_t{bytes[at]} << 24) | (std::uint32_t{bytes[at + 1]} << 16) |
         (std::uint32_t{bytes[at + 2]} << 8) | std::uint32_t{bytes[at + 3]};
}

// A checksum word, in the byte order the log's magic number names.
std::uint32_t Word(std::span<const unsigned char> bytes, std::size_t at, bool big_endian) {
  if (big_endian) return BigEndian(bytes, at);
  return (std::uint32_t{bytes[at + 3]} << 24) | (std::uint32_t{bytes[at + 2]} << 16) |
         (std::uint32_t{bytes[at + 1]} << 8) | std::uint32_t{bytes[at]};
}

// SQLite's running checksum: pairs of 32-bit words, each sum feeding the other.
struct Checksum {
  std::uint32_t s0 = 0;
  std::uint32_t s1 = 0;
  bool operator==(const Checksum&) const = default;

  void Add(std::span<const unsigned char> bytes, bool big_endian) {
    for (std::size_t i = 0; i + 8 <= bytes.size(); i += 8) {
      s0 += Word(bytes, i, big_endian) + s1;
      s1 += Word(bytes, i + 4, big_endian) + s0;
    }
  }
};

bool ValidPageSize(std::uint32_t size) {
  return size >= 512 && size <= 65536 && (size & (size - 1)) == 0;
}

struct LogHeader {
  bool big_endian = false;
  std::uint32_t page_size = 0;
  std::uint32_t salt1 = 0;
  std::uint32_t salt2 = 0;
  Checksum checksum;
};

std::optional<LogHeader> ReadHeader(std::span<const unsigned char> bytes) {
  const std::uint32_t magic = BigEndian(bytes, 0);
  if (magic != kMagicLittleEndian && magic != kMagicBigEndian) return std::nullopt;
  LogHeader header;
  header.big_endian = magic == kMagicBigEndian;
  header.page_size = BigEndian(bytes, 8);
  if (BigEndian(bytes, 4) != kFormatVersion || !ValidPageSize(header.page_size)) {
    return std::nullopt;
  }
  header.salt1 = BigEndian(bytes, 16);
  header.salt2 = BigEndian(bytes, 20);
  header.checksum = {BigEndian(bytes, 24), BigEndian(bytes, 28)};
  Checksum computed;
  computed.Add(bytes.first(24), header.big_endian);
  if (!(computed == header.checksum)) return std::nullopt;
  return header;
}

}  // namespace

std::optional<LogDamage> FindLogDamage(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::array<unsigned char, kHeaderBytes> header_bytes{};
  if (!file.read(reinterpret_cast<char*>(header_bytes.data()), header_bytes.size())) {
    return std::nullopt;
  }
  const std::optional<LogHeader> header = ReadHeader(header_bytes);
  if (!header) return std::nullopt;
  std::vector<unsigned char> frame(kFrameHeaderBytes + header->page_size);
  const std::span<const unsigned char> bytes(frame);
  LogDamage damage;
  // Each frame's checksum continues the one stored in the frame before it, so frames after a
  // damaged one can still be checked on their own.
  Checksum previous = header->checksum;
  while (file.read(reinterpret_cast<char*>(frame.data()),
                   static_cast<std::streamsize>(frame.size()))) {
    ++damage.frames;
    Checksum computed = previous;
    computed.Add(bytes.first(8), header->big_endian);
    computed.Add(bytes.subspan(kFrameHeaderBytes), header->big_endian);
    const Checksum stored{BigEndian(bytes, 16), BigEndian(bytes, 20)};
    previous = stored;
    const bool intact = BigEndian(bytes, 0) != 0 && BigEndian(bytes, 8) == header->salt1 &&
                        BigEndian(bytes, 12) == header->salt2 && computed == stored;
    const bool commit = BigEndian(bytes, 4) != 0;
    if (damage.frame == 0) {
      if (!intact) damage.frame = damage.frames;
    } else if (intact && commit) {
      ++damage.later_commits;
    }
  }
  if (damage.frame == 0 || damage.later_commits < 2) return std::nullopt;
  return damage;
}

}  // namespace fcmi::server
