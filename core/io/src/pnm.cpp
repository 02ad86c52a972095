#include "pnm.hpp"

#include <stb/stb_image.h>

#include <cctype>
#include <cstdint>
#include <fstream>
#include <istream>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace fcmi::io::detail {

namespace {

// Reads a P5/P6 header from the stream as stb_image does: numbers separated by whitespace
// and '#' comments that end at a line feed or carriage return.
class HeaderScanner {
 public:
  explicit HeaderScanner(std::istream& in) : in_(in) {}

  // The next decimal number; `what` names it in the problem.
  std::optional<long> Number(const char* what, std::string& problem) {
    SkipSpaceAndComments();
    long value = 0;
    int digits = 0;
    while (std::isdigit(in_.peek()) != 0) {
      value = value * 10 + (in_.get() - '0');
      ++offset_;
      if (++digits > kMaxDigits) {
        problem =
            std::string("its ") + what + " has more than " + std::to_string(kMaxDigits) + " digits";
        return std::nullopt;
      }
    }
    if (digits == 0) {
      problem = std::string("its header has no ") + what;
      return std::nullopt;
    }
    return value;
  }

  // The data starts after exactly one whitespace byte following maxval.
  std::optional<std::uint64_t> DataOffset() {
    if (std::isspace(in_.get()) == 0) return std::nullopt;
    return offset_ + 1;
  }

 private:
  static constexpr int kMaxDigits = 9;  // 999999999 fits a long; any real size is far smaller

  void SkipSpaceAndComments() {
    for (int c = in_.peek(); c != std::char_traits<char>::eof(); c = in_.peek()) {
      if (c == '#') {
        while (c != std::char_traits<char>::eof() && c != '\n' && c != '\r') {
          in_.get();
          ++offset_;
          c = in_.peek();
        }
      } else if (std::isspace(c) != 0) {
        in_.get();
        ++offset_;
      } else {
        return;
      }
    }
  }

  std::istream& in_;
  std::uint64_t offset_ = 2;  // after the magic
};

struct StbiFree {
  void operator()(std::uint16_t* pixels) const { stbi_image_free(pixels); }
};

}  // namespace

bool HasPnmMagic(std::string_view text) {
  return text.size() >= 2 && text[0] == 'P' && (text[1] == '5' || text[1] == '6');
}

PnmHeaderRead ReadPnmHeader(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[2] = {};
  in.read(magic, 2);
  if (!HasPnmMagic({magic, static_cast<std::size_t>(in.gcount())})) return {};
  PnmHeaderRead read;
  HeaderScanner scanner(in);
  const std::optional<long> width = scanner.Number("width", read.problem);
  if (!width) return read;
  const std::optional<long> height = scanner.Number("height", read.problem);
  if (!height) return read;
  const std::optional<long> maxval = scanner.Number("maxval", read.problem);
  if (!maxval) return read;
  const std::optional<std::uint64_t> offset = scanner.DataOffset();
  if (!offset) {
    read.problem = "its maxval is not followed by one whitespace byte before the data";
    return read;
  }
  if (*width < 1 || *height < 1) {
    read.problem = "it is " + std::to_string(*width) + " x " + std::to_string(*height) + " pixels";
    return read;
  }
  if (*maxval < 1 || *maxval > 65535) {
    read.problem = "its maxval " + std::to_string(*maxval) + " is outside 1..65535";
    return read;
  }
  PnmHeader header;
  header.width = static_cast<int>(*width);
  header.height = static_cast<int>(*height);
  header.channels = magic[1] == '5' ? 1 : 3;
  header.sixteen_bit = *maxval > 255;
  header.maxval = *maxval;
  header.data_offset = *offset;
  read.header = header;
  return read;
}

bool StbSwapsPnm16() {
  static const bool swaps = [] {
    // One 16-bit sample, 0x0102 in the big-endian order the format prescribes.
    constexpr unsigned char kProbe[] = {'P', '5', '\n', '1', ' ',  '1',  '\n', '6',
                                        '5', '5', '3',  '5', '\n', 0x01, 0x02};
    int width = 0;
    int height = 0;
    int channels = 0;
    const std::unique_ptr<std::uint16_t[], StbiFree> pixels(
        stbi_load_16_from_memory(kProbe, sizeof(kProbe), &width, &height, &channels, 1));
    return pixels != nullptr && pixels[0] == 0x0201;
  }();
  return swaps;
}

}  // namespace fcmi::io::detail
