#include "pnm.hpp"

#include <stb/stb_image.h>

#include <cctype>
#include <fstream>
#include <memory>
#include <string>
#include <string_view>

namespace fcmi::io::detail {

namespace {

constexpr std::size_t kMaxHeaderBytes = 4096;  // comments included

class HeaderScanner {
 public:
  explicit HeaderScanner(std::string text) : text_(std::move(text)) {}

  // The next decimal number, skipping whitespace and '#' comments.
  std::optional<long> Number() {
    SkipSpaceAndComments();
    long value = 0;
    const std::size_t start = pos_;
    while (pos_ < text_.size() && std::isdigit(static_cast<unsigned char>(text_[pos_])) != 0 &&
           pos_ - start < 9) {
      value = value * 10 + (text_[pos_++] - '0');
    }
    return pos_ > start ? std::optional<long>(value) : std::nullopt;
  }

  // The data starts after exactly one whitespace byte following maxval.
  [[nodiscard]] std::optional<std::size_t> DataOffset() const {
    if (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_])) != 0) {
      return pos_ + 1;
    }
    return std::nullopt;
  }

 private:
  void SkipSpaceAndComments() {
    while (pos_ < text_.size()) {
      if (text_[pos_] == '#') {
        while (pos_ < text_.size() && text_[pos_] != '\n') {
          ++pos_;
        }
      } else if (std::isspace(static_cast<unsigned char>(text_[pos_])) != 0) {
        ++pos_;
      } else {
        return;
      }
    }
  }

  std::string text_;
  std::size_t pos_ = 2;  // after the magic
};

struct StbiFree {
  void operator()(std::uint16_t* pixels) const { stbi_image_free(pixels); }
};

bool HasPnmMagic(std::string_view text) {
  return text.size() >= 2 && text[0] == 'P' && (text[1] == '5' || text[1] == '6');
}

}  // namespace

bool IsPnmFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[2] = {};
  in.read(magic, 2);
  return HasPnmMagic({magic, static_cast<std::size_t>(in.gcount())});
}

std::optional<PnmHeader> ReadPnmHeader(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string text(kMaxHeaderBytes, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  if (!HasPnmMagic(text)) return std::nullopt;
  HeaderScanner scanner(text);
  const std::optional<long> width = scanner.Number();
  const std::optional<long> height = scanner.Number();
  const std::optional<long> maxval = scanner.Number();
  const std::optional<std::size_t> offset = scanner.DataOffset();
  if (!width || !height || !maxval || !offset) {
    return std::nullopt;
  }
  PnmHeader header;
  header.width = static_cast<int>(*width);
  header.height = static_cast<int>(*height);
  header.channels = text[1] == '5' ? 1 : 3;
  header.sixteen_bit = *maxval > 255;
  header.maxval = *maxval;
  header.data_offset = *offset;
  return header;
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
