#pragma once

#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "fcmi/io/error.hpp"

namespace fcmi::io {

// A 2-D NumPy array in C order, converted to T (double, or float).
template <typename T>
struct BasicNpyArray {
  std::string dtype;      // as written in the header, e.g. "<f4"
  int height = 0;         // shape[0]
  int width = 0;          // shape[1]
  std::vector<T> values;  // row-major: values[y * width + x] is element [y][x]

  [[nodiscard]] T at(int y, int x) const {
    return values[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                  static_cast<std::size_t>(x)];
  }
};
using NpyArray = BasicNpyArray<double>;
using NpyFloatArray = BasicNpyArray<float>;

// What a .npy header says, checked: its dtype and shape.
struct NpyInfo {
  std::string dtype;
  int height = 0;
  int width = 0;
};

// Reads a .npy file (format versions 1, 2 and 3) holding a 2-D little-endian array of
// float32/float64 ('<f4', '<f8') or integers ('|u1', '|i1', '<u2', '<i2', '<u4', '<i4',
// '<u8', '<i8', '|b1'). Throws IoError for anything else or any inconsistency.
// `check_header`, when given, sees the header before any data is read, so that a caller can
// refuse a dtype or size (by throwing) before a wrong file of gigabytes is read.
[[nodiscard]] NpyArray ReadNpy(const std::filesystem::path& path,
                               const std::function<void(const NpyInfo&)>& check_header = {});
// The same, each value rounded to float as it is decoded: no double copy of a large array.
[[nodiscard]] NpyFloatArray ReadNpyFloat(
    const std::filesystem::path& path,
    const std::function<void(const NpyInfo&)>& check_header = {});

// The bytes of a .npy file (version 1.0) of a 2-D array in C order, shape (height, width), as
// '<f4' or '<f8'. Throws std::invalid_argument when the values do not fill the shape.
[[nodiscard]] std::string EncodeNpy(std::span<const float> data, int height, int width);
[[nodiscard]] std::string EncodeNpy(std::span<const double> data, int height, int width);

// Writes a 2-D array in C order, shape (height, width), as '<f4' or '<f8'. The file is
// written next to its destination and renamed, so a failed write leaves no partial file.
// Throws IoError.
void WriteNpy(const std::filesystem::path& path, std::span<const float> data, int height,
              int width);
void WriteNpy(const std::filesystem::path& path, std::span<const double> data, int height,
              int width);

}  // namespace fcmi::io
