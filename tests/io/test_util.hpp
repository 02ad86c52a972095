#pragma once

// Test utilities shared by the io and CLI tests. They write and read test files by hand (or with
// stb/libpng directly) so that expectations never come from the code under test.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace fcmi::io::testing {

// A fresh directory under the system temp directory, removed with everything in it.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  [[nodiscard]] const std::filesystem::path& path() const { return path_; }
  [[nodiscard]] std::filesystem::path operator/(std::string_view name) const {
    return path_ / name;
  }

 private:
  std::filesystem::path path_;
};

void WriteFile(const std::filesystem::path& path, std::string_view bytes);
[[nodiscard]] std::string ReadFile(const std::filesystem::path& path);
// The names of output temporaries (".fcmi-*", or "*.tmp") in `directory` and below.
[[nodiscard]] std::vector<std::string> OutputTemporaries(const std::filesystem::path& directory);

// 8-bit PNG with 1 (grey), 2 (grey + alpha), 3 (RGB) or 4 (RGBA) channels, top row first.
void WritePng8(const std::filesystem::path& path, int width, int height, int channels,
               const std::vector<std::uint8_t>& pixels);
// 16-bit greyscale PNG, top row first.
void WritePng16(const std::filesystem::path& path, int width, int height,
                const std::vector<std::uint16_t>& pixels);
// A program's exit status (128 + signal if killed) and what it printed.
struct CommandResult {
  int status = -1;
  std::string out;
  std::string err;
};
// Runs `binary args...` through the shell with stdin from /dev/null, capturing stdout and
// stderr in files under `scratch`.
[[nodiscard]] CommandResult RunCommand(const std::filesystem::path& binary,
                                       const std::vector<std::string>& args,
                                       const std::filesystem::path& scratch);

// The same with stdout sent to `stdout_file` (appended to it when `append`) instead of
// captured; `out` is left empty.
[[nodiscard]] CommandResult RunCommandInto(const std::filesystem::path& binary,
                                           const std::vector<std::string>& args,
                                           const std::filesystem::path& stdout_file, bool append,
                                           const std::filesystem::path& scratch);

// The numbers after every `"key": ` in a JSON text, in order (enough for the tools' output).
[[nodiscard]] std::vector<double> JsonNumbers(const std::string& json, const std::string& key);

// Binary PGM (P5) with maxval 255 or 65535, top row first.
void WritePgm(const std::filesystem::path& path, int width, int height, int maxval,
              const std::vector<std::uint16_t>& pixels);

// A .npy file assembled byte by byte: magic, version, length field, header text, payload.
[[nodiscard]] std::string NpyBytes(int major_version, std::string_view header_dict,
                                   std::string_view payload);
[[nodiscard]] std::string FloatBytes(const std::vector<float>& values);
[[nodiscard]] std::string DoubleBytes(const std::vector<double>& values);

// A minimal reader for '<f4' .npy files written by the tool, independent of fcmi_io.
struct SimpleNpy {
  std::string header;
  std::vector<std::size_t> shape;
  std::vector<float> values;
};
[[nodiscard]] SimpleNpy ParseNpyFloat32(const std::string& bytes);

// Width and height from a PNG's IHDR chunk or a PGM header.
struct ImageSize {
  int width = 0;
  int height = 0;
};
[[nodiscard]] ImageSize PngHeaderSize(const std::filesystem::path& path);
[[nodiscard]] ImageSize PgmHeaderSize(const std::filesystem::path& path);

}  // namespace fcmi::io::testing
