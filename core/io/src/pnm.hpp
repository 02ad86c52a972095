#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace fcmi::io::detail {

// What a binary PGM/PPM (P5/P6) header says. stb_image 2.27 neither notices truncated PNM
// data nor reads 16-bit PNM samples big-endian as the format requires, so the loader checks
// the first and corrects the second.
struct PnmHeader {
  int width = 0;
  int height = 0;
  int channels = 0;  // 1 for P5, 3 for P6
  bool sixteen_bit = false;
  long maxval = 255;  // the white level; samples are 0..maxval
  std::uint64_t data_offset = 0;

  [[nodiscard]] std::uint64_t DataBytes() const {
    return static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(height) *
           static_cast<std::uint64_t>(channels) * (sixteen_bit ? 2U : 1U);
  }
};

// Whether a file's first bytes are the binary PGM/PPM magic, P5 or P6.
[[nodiscard]] bool HasPnmMagic(std::string_view start);

// The header of a P5/P6 file: neither set when the file is not one, `problem` (what is wrong,
// to follow "the file is not a valid PGM/PPM image: ") when its header is malformed.
struct PnmHeaderRead {
  std::optional<PnmHeader> header;
  std::string problem;
};

[[nodiscard]] PnmHeaderRead ReadPnmHeader(const std::filesystem::path& path);

// Whether this build of stb_image returns 16-bit PNM samples with their bytes swapped.
[[nodiscard]] bool StbSwapsPnm16();

}  // namespace fcmi::io::detail
