#include "fcmi/io/npy.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "fcmi/io/error.hpp"
#include "files.hpp"

namespace fcmi::io {

namespace fs = std::filesystem;

namespace {

constexpr std::string_view kMagic = "\x93NUMPY";
constexpr std::size_t kPreludeSize = 8;  // magic plus the two version bytes
// A real header is a few hundred bytes; a larger length field means a corrupt file.
constexpr std::uint32_t kMaxHeaderLength = 1U << 20;
// Far beyond any occupancy grid; keeps the size arithmetic below clear of overflow.
constexpr std::uint64_t kMaxElements = std::uint64_t{1} << 40;

[[noreturn]] void Fail(const fs::path& path, const std::string& problem) {
  throw IoError(detail::Message(path, problem));
}

struct NpyHeader {
  std::string descr;
  bool fortran_order = false;
  std::vector<std::uint64_t> shape;
};

// Parses the Python dict literal of a .npy header, e.g.
// {'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }
class HeaderParser {
 public:
  HeaderParser(const fs::path& path, std::string_view text) : path_(path), text_(text) {}

  NpyHeader Parse() {
    NpyHeader header;
    bool seen_descr = false;
    bool seen_order = false;
    bool seen_shape = false;
    Expect('{');
    while (!Consume('}')) {
      const std::string key = ParseString();
      Expect(':');
      if (key == "descr") {
        header.descr = ParseString();
        seen_descr = true;
      } else if (key == "fortran_order") {
        header.fortran_order = ParseBool();
        seen_order = true;
      } else if (key == "shape") {
        header.shape = ParseShape();
        seen_shape = true;
      } else {
        Bad("unexpected key '" + key + "'");
      }
      if (!Consume(',')) {
        Expect('}');
        break;
      }
    }
    if (!seen_descr || !seen_order || !seen_shape) {
      Bad("'descr', 'fortran_order' and 'shape' are all required");
    }
    return header;
  }

 private:
  [[noreturn]] void Bad(const std::string& what) const {
    Fail(path_, "corrupt .npy header: " + what);
  }

  void SkipSpace() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' ||
                                   text_[pos_] == '\n' || text_[pos_] == '\r')) {
      ++pos_;
    }
  }

  bool Consume(char c) {
    SkipSpace();
    if (pos_ < text_.size() && text_[pos_] == c) {
      ++pos_;
      return true;
    }
    return false;
  }

  void Expect(char c) {
    if (!Consume(c)) {
      Bad(std::string("expected '") + c + "'");
    }
  }

  bool ConsumeWord(std::string_view word) {
    SkipSpace();
    if (text_.substr(pos_, word.size()) == word) {
      pos_ += word.size();
      return true;
    }
    return false;
  }

  std::string ParseString() {
    SkipSpace();
    if (pos_ >= text_.size() || (text_[pos_] != '\'' && text_[pos_] != '"')) {
      Bad("expected a quoted string");
    }
    const char quote = text_[pos_++];
    const std::size_t end = text_.find(quote, pos_);
    if (end == std::string_view::npos) {
      Bad("unterminated string");
    }
    std::string value(text_.substr(pos_, end - pos_));
    pos_ = end + 1;
    return value;
  }

  bool ParseBool() {
    if (ConsumeWord("True")) {
      return true;
    }
    if (ConsumeWord("False")) {
      return false;
    }
    Bad("'fortran_order' must be True or False");
  }

  std::uint64_t ParseDimension() {
    SkipSpace();
    const std::size_t start = pos_;
    std::uint64_t value = 0;
    while (pos_ < text_.size() && text_[pos_] >= '0' && text_[pos_] <= '9') {
      value = value * 10 + static_cast<std::uint64_t>(text_[pos_] - '0');
      if (value > kMaxElements) {
        Bad("array dimension is too large");
      }
      ++pos_;
    }
    if (pos_ == start) {
      Bad("'shape' must be a tuple of non-negative integers");
    }
    // Python 2 era writers append L to longs.
    if (pos_ < text_.size() && text_[pos_] == 'L') {
      ++pos_;
    }
    return value;
  }

  std::vector<std::uint64_t> ParseShape() {
    Expect('(');
    std::vector<std::uint64_t> shape;
    while (!Consume(')')) {
      shape.push_back(ParseDimension());
      if (!Consume(',')) {
        Expect(')');
        break;
      }
    }
    return shape;
  }

  const fs::path& path_;
  std::string_view text_;
  std::size_t pos_ = 0;
};

template <std::size_t N>
using UIntOfSize = std::conditional_t<
    N == 1, std::uint8_t,
    std::conditional_t<N == 2, std::uint16_t,
                       std::conditional_t<N == 4, std::uint32_t, std::uint64_t>>>;

// Little-endian bytes to T, independent of the host's byte order.
template <typename T>
double DecodeLittle(const unsigned char* bytes) {
  using U = UIntOfSize<sizeof(T)>;
  U bits = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) {
    bits = static_cast<U>(bits | (static_cast<U>(bytes[i]) << (8 * i)));
  }
  return static_cast<double>(std::bit_cast<T>(bits));
}

double DecodeBool(const unsigned char* bytes) { return bytes[0] != 0 ? 1.0 : 0.0; }

struct Dtype {
  std::string_view descr;
  std::size_t size;
  double (*decode)(const unsigned char*);
};

constexpr std::array kDtypes = {
    Dtype{"<f4", 4, &DecodeLittle<float>},
    Dtype{"<f8", 8, &DecodeLittle<double>},
    Dtype{"|u1", 1, &DecodeLittle<std::uint8_t>},
    Dtype{"|i1", 1, &DecodeLittle<std::int8_t>},
    Dtype{"<u2", 2, &DecodeLittle<std::uint16_t>},
    Dtype{"<i2", 2, &DecodeLittle<std::int16_t>},
    Dtype{"<u4", 4, &DecodeLittle<std::uint32_t>},
    Dtype{"<i4", 4, &DecodeLittle<std::int32_t>},
    Dtype{"<u8", 8, &DecodeLittle<std::uint64_t>},
    Dtype{"<i8", 8, &DecodeLittle<std::int64_t>},
    Dtype{"|b1", 1, &DecodeBool},
};

const Dtype& FindDtype(const fs::path& path, const std::string& descr) {
  for (const Dtype& dtype : kDtypes) {
    if (dtype.descr == descr) {
      return dtype;
    }
  }
  Fail(path, "dtype '" + descr +
                 "' is not supported; use little-endian float32 ('<f4') or float64 ('<f8')");
}

std::string ShapeText(const std::vector<std::uint64_t>& shape) {
  std::string text = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    text += (i > 0 ? ", " : "") + std::to_string(shape[i]);
  }
  return text + (shape.size() == 1 ? ",)" : ")");
}

void CheckShape(const fs::path& path, const NpyHeader& header) {
  if (header.shape.size() != 2) {
    Fail(path, "expected a 2-D array (height, width), got shape " + ShapeText(header.shape));
  }
  const std::uint64_t limit = std::numeric_limits<int>::max();
  if (header.shape[0] > limit || header.shape[1] > limit ||
      header.shape[0] * header.shape[1] > kMaxElements) {
    Fail(path, "array shape " + ShapeText(header.shape) + " is too large");
  }
}

std::uint64_t FileSize(const fs::path& path) {
  std::error_code error;
  const std::uintmax_t size = fs::file_size(path, error);
  if (error) {
    Fail(path, "cannot read file: " + error.message());
  }
  return size;
}

std::string ReadBytes(std::ifstream& in, const fs::path& path, std::size_t count,
                      const char* what) {
  std::string bytes(count, '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(count));
  if (static_cast<std::size_t>(in.gcount()) != count) {
    Fail(path, std::string("truncated .npy file: ") + what + " ends early");
  }
  return bytes;
}

// Reads the magic, version and header; leaves `in` at the first data byte.
NpyHeader ReadHeader(std::ifstream& in, const fs::path& path, std::uint64_t file_size,
                     std::uint64_t& data_offset) {
  const std::string prelude = ReadBytes(in, path, kPreludeSize, "the preamble");
  if (std::string_view(prelude).substr(0, kMagic.size()) != kMagic) {
    Fail(path, "not a .npy file (bad magic bytes)");
  }
  const auto major = static_cast<unsigned char>(prelude[6]);
  if (major < 1 || major > 3) {
    Fail(path, "unsupported .npy format version " + std::to_string(major) + " (expected 1-3)");
  }
  const std::size_t length_bytes = major == 1 ? 2 : 4;
  const std::string length_field = ReadBytes(in, path, length_bytes, "the header length");
  const auto* raw = reinterpret_cast<const unsigned char*>(length_field.data());
  const auto header_length = static_cast<std::uint32_t>(
      major == 1 ? DecodeLittle<std::uint16_t>(raw) : DecodeLittle<std::uint32_t>(raw));
  data_offset = kPreludeSize + length_bytes + header_length;
  if (data_offset > file_size) {
    Fail(path, "truncated .npy file: the header ends early");
  }
  if (header_length > kMaxHeaderLength) {
    Fail(path, "the .npy header is " + std::to_string(header_length) +
                   " bytes long, more than the " + std::to_string(kMaxHeaderLength) +
                   " this reader takes (numpy writes a few hundred)");
  }
  const std::string text = ReadBytes(in, path, header_length, "the header");
  return HeaderParser(path, text).Parse();
}

// Decodes the data straight into T, a block of bytes at a time, so that the file's bytes are
// never held whole beside the values.
template <typename T>
std::vector<T> DecodeData(std::ifstream& in, const fs::path& path, const Dtype& dtype,
                          std::uint64_t count, std::uint64_t available) {
  const std::uint64_t needed = count * dtype.size;
  if (available < needed) {
    Fail(path, "truncated .npy file: expected " + std::to_string(needed) + " data bytes, found " +
                   std::to_string(available));
  }
  if (available > needed) {
    Fail(path, "corrupt .npy file: " + std::to_string(available - needed) +
                   " unexpected bytes after the data");
  }
  constexpr std::uint64_t kBlockElements = 1U << 16;
  std::vector<T> values;
  values.reserve(count);
  for (std::uint64_t first = 0; first < count; first += kBlockElements) {
    const std::uint64_t n = std::min(kBlockElements, count - first);
    const std::string bytes = ReadBytes(in, path, n * dtype.size, "the data");
    const auto* raw = reinterpret_cast<const unsigned char*>(bytes.data());
    for (std::uint64_t i = 0; i < n; ++i) {
      values.push_back(static_cast<T>(dtype.decode(raw + i * dtype.size)));
    }
  }
  return values;
}

template <typename T>
std::vector<T> RowMajor(const std::vector<T>& column_major, int height, int width) {
  std::vector<T> out(column_major.size());
  const auto h = static_cast<std::size_t>(height);
  const auto w = static_cast<std::size_t>(width);
  for (std::size_t x = 0; x < w; ++x) {
    for (std::size_t y = 0; y < h; ++y) out[y * w + x] = column_major[x * h + y];
  }
  return out;
}

template <typename T>
void AppendLittle(std::string& out, T value) {
  using U = UIntOfSize<sizeof(T)>;
  const auto bits = std::bit_cast<U>(value);
  for (std::size_t i = 0; i < sizeof(T); ++i) {
    out.push_back(static_cast<char>((bits >> (8 * i)) & 0xFFU));
  }
}

// Version 1.0 header, padded with spaces so that the data starts on a 64-byte boundary.
std::string MakeHeader(std::string_view descr, int height, int width) {
  std::string dict = "{'descr': '" + std::string(descr) + "', 'fortran_order': False, 'shape': (" +
                     std::to_string(height) + ", " + std::to_string(width) + "), }";
  const std::size_t unpadded = kPreludeSize + 2 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict.push_back('\n');
  std::string out(kMagic);
  out.push_back('\x01');
  out.push_back('\x00');
  AppendLittle(out, static_cast<std::uint16_t>(dict.size()));
  return out + dict;
}

template <typename T>
std::string EncodeTyped(std::span<const T> data, int height, int width, std::string_view descr) {
  if (height < 0 || width < 0 ||
      data.size() != static_cast<std::size_t>(height) * static_cast<std::size_t>(width)) {
    throw std::invalid_argument("WriteNpy: " + std::to_string(data.size()) +
                                " values do not fill shape (" + std::to_string(height) + ", " +
                                std::to_string(width) + ")");
  }
  std::string bytes = MakeHeader(descr, height, width);
  bytes.reserve(bytes.size() + data.size() * sizeof(T));
  for (const T value : data) {
    AppendLittle(bytes, value);
  }
  return bytes;
}

}  // namespace

namespace {

// An open .npy file with its header read and checked, positioned at the data.
struct OpenedNpy {
  std::ifstream in;
  std::uint64_t file_size = 0;
  std::uint64_t data_offset = 0;
  NpyHeader header;
  const Dtype* dtype = nullptr;
};

OpenedNpy OpenNpy(const fs::path& path) {
  if (const std::optional<std::string> problem = detail::UnreadableFileProblem(path)) {
    Fail(path, *problem);
  }
  OpenedNpy opened;
  opened.file_size = FileSize(path);
  opened.in.open(path, std::ios::binary);
  if (!opened.in) {
    Fail(path, "cannot open for reading");
  }
  opened.header = ReadHeader(opened.in, path, opened.file_size, opened.data_offset);
  opened.dtype = &FindDtype(path, opened.header.descr);
  CheckShape(path, opened.header);
  return opened;
}

}  // namespace

namespace {

template <typename T>
BasicNpyArray<T> ReadTyped(const fs::path& path,
                           const std::function<void(const NpyInfo&)>& check_header) {
  OpenedNpy opened = OpenNpy(path);
  const NpyHeader& header = opened.header;
  if (check_header) {
    check_header(
        {header.descr, static_cast<int>(header.shape[0]), static_cast<int>(header.shape[1])});
  }
  BasicNpyArray<T> array;
  array.dtype = header.descr;
  array.height = static_cast<int>(header.shape[0]);
  array.width = static_cast<int>(header.shape[1]);
  array.values = DecodeData<T>(opened.in, path, *opened.dtype, header.shape[0] * header.shape[1],
                               opened.file_size - opened.data_offset);
  // Column-major data (np.save of a transposed array): element [y][x] is at x * height + y.
  if (header.fortran_order) array.values = RowMajor(array.values, array.height, array.width);
  return array;
}

}  // namespace

NpyArray ReadNpy(const fs::path& path, const std::function<void(const NpyInfo&)>& check_header) {
  return ReadTyped<double>(path, check_header);
}

NpyFloatArray ReadNpyFloat(const fs::path& path,
                           const std::function<void(const NpyInfo&)>& check_header) {
  return ReadTyped<float>(path, check_header);
}

std::string EncodeNpy(std::span<const float> data, int height, int width) {
  return EncodeTyped(data, height, width, "<f4");
}

std::string EncodeNpy(std::span<const double> data, int height, int width) {
  return EncodeTyped(data, height, width, "<f8");
}

void WriteNpy(const fs::path& path, std::span<const float> data, int height, int width) {
  detail::WriteFileAtomically(path, EncodeNpy(data, height, width));
}

void WriteNpy(const fs::path& path, std::span<const double> data, int height, int width) {
  detail::WriteFileAtomically(path, EncodeNpy(data, height, width));
}

}  // namespace fcmi::io
