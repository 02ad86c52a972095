#include "test_util.hpp"

#include <png.h>
#include <stb/stb_image_write.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <bit>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace fcmi::io::testing {

namespace fs = std::filesystem;

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  path_ = fs::temp_directory_path() /
          ("fcmi-test-" + std::to_string(getpid()) + "-" + std::to_string(counter++));
  fs::remove_all(path_);
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ignored;
  fs::remove_all(path_, ignored);
}

void WriteFile(const fs::path& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) {
    throw std::runtime_error("cannot write test file " + path.string());
  }
}

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

std::vector<std::string> OutputTemporaries(const fs::path& directory) {
  std::vector<std::string> names;
  for (const fs::directory_entry& entry : fs::recursive_directory_iterator(directory)) {
    const std::string name = entry.path().filename().string();
    if (name.starts_with(".fcmi-") || name.ends_with(".tmp")) names.push_back(name);
  }
  return names;
}

void WritePng8(const fs::path& path, int width, int height, int channels,
               const std::vector<std::uint8_t>& pixels) {
  if (stbi_write_png(path.c_str(), width, height, channels, pixels.data(), width * channels) == 0) {
    throw std::runtime_error("cannot write test PNG " + path.string());
  }
}

void WritePng16(const fs::path& path, int width, int height,
                const std::vector<std::uint16_t>& pixels) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(width);
  image.height = static_cast<png_uint_32>(height);
  image.format = PNG_FORMAT_LINEAR_Y;  // 16-bit grey, stored exactly
  if (png_image_write_to_file(&image, path.c_str(), 0, pixels.data(), 0, nullptr) == 0) {
    throw std::runtime_error("cannot write test PNG " + path.string());
  }
}

void WritePgm(const fs::path& path, int width, int height, int maxval,
              const std::vector<std::uint16_t>& pixels) {
  std::string bytes = "P5\n" + std::to_string(width) + " " + std::to_string(height) + "\n" +
                      std::to_string(maxval) + "\n";
  for (const std::uint16_t v : pixels) {
    if (maxval > 255) {
      bytes.push_back(static_cast<char>(v >> 8));  // PGM samples are big-endian
    }
    bytes.push_back(static_cast<char>(v & 0xFF));
  }
  WriteFile(path, bytes);
}

std::string NpyBytes(int major_version, std::string_view header_dict, std::string_view payload) {
  std::string out = "\x93NUMPY";
  out.push_back(static_cast<char>(major_version));
  out.push_back('\0');
  const auto length = static_cast<std::uint32_t>(header_dict.size());
  const int length_bytes = major_version == 1 ? 2 : 4;
  for (int i = 0; i < length_bytes; ++i) {
    out.push_back(static_cast<char>((length >> (8 * i)) & 0xFF));
  }
  out += header_dict;
  out += payload;
  return out;
}

namespace {

// Little-endian bytes of each value, whatever the host's byte order.
template <typename Float, typename Bits>
std::string LittleEndianBytes(const std::vector<Float>& values) {
  std::string out;
  for (const Float v : values) {
    const auto bits = std::bit_cast<Bits>(v);
    for (std::size_t i = 0; i < sizeof(Bits); ++i) {
      out.push_back(static_cast<char>((bits >> (8 * i)) & 0xFF));
    }
  }
  return out;
}

}  // namespace

std::string FloatBytes(const std::vector<float>& values) {
  return LittleEndianBytes<float, std::uint32_t>(values);
}

std::string DoubleBytes(const std::vector<double>& values) {
  return LittleEndianBytes<double, std::uint64_t>(values);
}

SimpleNpy ParseNpyFloat32(const std::string& bytes) {
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0 || bytes[6] != 1) {
    throw std::runtime_error("not a version 1 .npy file");
  }
  const std::size_t length = static_cast<unsigned char>(bytes[8]) |
                             (static_cast<std::size_t>(static_cast<unsigned char>(bytes[9])) << 8);
  SimpleNpy npy;
  npy.header = bytes.substr(10, length);
  if (npy.header.find("'descr': '<f4'") == std::string::npos ||
      npy.header.find("'fortran_order': False") == std::string::npos) {
    throw std::runtime_error("unexpected header " + npy.header);
  }
  std::size_t pos = npy.header.find("'shape': (") + 10;
  while (npy.header[pos] != ')') {
    std::size_t used = 0;
    npy.shape.push_back(std::stoul(npy.header.substr(pos), &used));
    pos += used;
    while (npy.header[pos] == ',' || npy.header[pos] == ' ') {
      ++pos;
    }
  }
  const std::string data = bytes.substr(10 + length);
  npy.values.resize(data.size() / 4);
  for (std::size_t i = 0; i < npy.values.size(); ++i) {
    std::uint32_t bits = 0;
    for (int b = 0; b < 4; ++b) {
      bits |= static_cast<std::uint32_t>(static_cast<unsigned char>(data[4 * i + b])) << (8 * b);
    }
    npy.values[i] = std::bit_cast<float>(bits);
  }
  return npy;
}

ImageSize PngHeaderSize(const fs::path& path) {
  const std::string bytes = ReadFile(path);
  if (bytes.size() < 24 || bytes.compare(12, 4, "IHDR") != 0) {
    throw std::runtime_error("not a PNG: " + path.string());
  }
  const auto be32 = [&](std::size_t at) {
    int v = 0;
    for (std::size_t i = 0; i < 4; ++i) {
      v = (v << 8) | static_cast<unsigned char>(bytes[at + i]);
    }
    return v;
  };
  return {be32(16), be32(20)};
}

ImageSize PgmHeaderSize(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string magic;
  ImageSize size;
  in >> magic;
  // Skip comment lines between the magic and the size.
  while (in >> std::ws && in.peek() == '#') {
    std::string comment;
    std::getline(in, comment);
  }
  in >> size.width >> size.height;
  if (magic != "P5" || !in) {
    throw std::runtime_error("not a binary PGM: " + path.string());
  }
  return size;
}

namespace {
std::string Quote(const std::string& text) {
  std::string quoted = "'";
  for (const char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}
}  // namespace

std::vector<double> JsonNumbers(const std::string& json, const std::string& key) {
  std::vector<double> values;
  const std::string needle = "\"" + key + "\": ";
  for (std::size_t at = json.find(needle); at != std::string::npos;
       at = json.find(needle, at + 1)) {
    values.push_back(std::strtod(json.c_str() + at + needle.size(), nullptr));
  }
  return values;
}

namespace {

CommandResult RunShell(const fs::path& binary, const std::vector<std::string>& args,
                       const std::string& stdout_redirect, const fs::path& scratch) {
  std::string command = Quote(binary.string());
  for (const std::string& arg : args) command.append(" ").append(Quote(arg));
  const auto err = scratch / "stderr.txt";
  command.append(" ").append(stdout_redirect);
  command.append(" 2>").append(Quote(err.string())).append(" </dev/null");
  const int raw = std::system(command.c_str());
  CommandResult run;
  run.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  run.err = ReadFile(err);
  return run;
}

}  // namespace

CommandResult RunCommand(const std::filesystem::path& binary, const std::vector<std::string>& args,
                         const std::filesystem::path& scratch) {
  const auto out = scratch / "stdout.txt";
  // Appended, not "+": GCC 12 warns falsely (-Wrestrict) about operator+ on a literal.
  std::string redirect = ">";
  redirect += Quote(out.string());
  CommandResult run = RunShell(binary, args, redirect, scratch);
  run.out = ReadFile(out);
  return run;
}

CommandResult RunCommandInto(const std::filesystem::path& binary,
                             const std::vector<std::string>& args,
                             const std::filesystem::path& stdout_file, bool append,
                             const std::filesystem::path& scratch) {
  return RunShell(binary, args, (append ? ">>" : ">") + Quote(stdout_file.string()), scratch);
}

}  // namespace fcmi::io::testing
