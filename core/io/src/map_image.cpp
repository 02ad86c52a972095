#include <stb/stb_image.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "fcmi/io/map_io.hpp"
#include "files.hpp"
#include "pnm.hpp"

namespace fcmi::io {

namespace fs = std::filesystem;

namespace {

struct StbiFree {
  void operator()(std::uint16_t* pixels) const { stbi_image_free(pixels); }
};

struct DecodedImage {
  int width = 0;
  int height = 0;
  int channels = 0;  // 1 grey, 2 grey + alpha, 3 RGB, 4 RGBA
  std::unique_ptr<std::uint16_t[], StbiFree> pixels;
};

[[noreturn]] void Fail(const fs::path& path, const std::string& problem) {
  detail::FailMap(path, problem);
}

void CheckPnmLength(const fs::path& image, const detail::PnmHeader& header) {
  std::error_code error;
  const std::uintmax_t size = fs::file_size(image, error);
  const std::uint64_t needed = header.data_offset + header.DataBytes();
  if (!error && size < needed) {
    Fail(image, "cannot decode map image: " + std::to_string(header.width) + " x " +
                    std::to_string(header.height) + " PNM data is truncated (" +
                    std::to_string(size) + " of " + std::to_string(needed) + " bytes)");
  }
}

std::size_t SampleCount(const DecodedImage& image) {
  return static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height) *
         static_cast<std::size_t>(image.channels);
}

void SwapBytes(DecodedImage& image) {
  const std::size_t count = SampleCount(image);
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint16_t v = image.pixels[i];
    image.pixels[i] = static_cast<std::uint16_t>((v >> 8) | (v << 8));
  }
}

// Brings samples of a PNM whose white level is not the full range (maxval 100, or 1023 in a
// 16-bit file) onto 0..65535, as map_server reads them relative to maxval.
void ScaleToMaxval(DecodedImage& image, const detail::PnmHeader& header) {
  const long full = header.sixteen_bit ? 65535 : 255;
  if (header.maxval == full) return;
  const std::size_t count = SampleCount(image);
  for (std::size_t i = 0; i < count; ++i) {
    // 8-bit samples arrive widened by repeating the byte (v * 257).
    const double sample = header.sixteen_bit ? image.pixels[i] : image.pixels[i] / 257.0;
    const double scaled = std::round(std::min(sample, static_cast<double>(header.maxval)) *
                                     65535.0 / static_cast<double>(header.maxval));
    image.pixels[i] = static_cast<std::uint16_t>(scaled);
  }
}

// stb_image allocates the whole image before it reads the data: the cap is checked first, on
// the dimensions stb_image itself reads, so that no header it accepts escapes.
void CheckImageSize(const fs::path& image) {
  int width = 0;
  int height = 0;
  int channels = 0;
  if (stbi_info(image.c_str(), &width, &height, &channels) == 0) return;  // decoding says why
  detail::RequireMapCells(
      image, static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(height),
      "map image is " + std::to_string(width) + " x " + std::to_string(height) + " pixels");
}

// Only PNG and binary Netpbm pass. stb_image decodes JPEG, BMP, GIF and more too: a map in
// one of them (or misnamed) would load with its compression artefacts read as obstacles. The
// Netpbm formats stb_image does not read are named, with the one to convert to.
void CheckFormat(const fs::path& image) {
  std::ifstream in(image, std::ios::binary);
  std::array<char, 8> magic{};
  in.read(magic.data(), magic.size());
  const std::string_view start(magic.data(), static_cast<std::size_t>(in.gcount()));
  if (start == std::string_view("\x89PNG\r\n\x1a\n", 8) || detail::HasPnmMagic(start)) return;
  const char* problem =
      "it is neither a PNG nor a binary PGM/PPM (P5/P6) image; convert it to PGM or PNG";
  if (start.size() >= 2 && start[0] == 'P') {
    switch (start[1]) {
      case '1':
        problem = "ASCII (P1) PBM is not supported; convert it to binary PGM (P5)";
        break;
      case '2':
        problem = "ASCII (P2) PGM is not supported; convert it to binary PGM (P5)";
        break;
      case '3':
        problem = "ASCII (P3) PPM is not supported; convert it to binary PPM (P6) or PGM (P5)";
        break;
      case '4':
        problem = "PBM (P4) is not supported; convert it to binary PGM (P5)";
        break;
      default:
        break;
    }
  }
  Fail(image, std::string("cannot decode map image: ") + problem);
}

// Always 16 bits per channel: stb_image widens 8-bit images by repeating the byte, so the
// high byte is the 8-bit value either way, as map_server reads 16-bit images.
DecodedImage Decode(const MapYaml& meta) {
  const fs::path& image = meta.image;
  if (const std::optional<std::string> problem = detail::UnreadableFileProblem(image)) {
    const std::string what = *problem == "file not found" ? "not found" : *problem;
    Fail(image, "map image " + what +
                    (meta.yaml.empty() ? std::string()
                                       : " (check the 'image' key of " + meta.yaml.string() + ")"));
  }
  CheckFormat(image);
  const detail::PnmHeaderRead read = detail::ReadPnmHeader(image);
  if (!read.problem.empty()) {
    Fail(image, "cannot decode map image: not a valid PGM/PPM image: " + read.problem);
  }
  const std::optional<detail::PnmHeader>& pnm = read.header;
  if (pnm) CheckPnmLength(image, *pnm);
  CheckImageSize(image);
  DecodedImage decoded;
  decoded.pixels.reset(
      stbi_load_16(image.c_str(), &decoded.width, &decoded.height, &decoded.channels, 0));
  if (!decoded.pixels) {
    const char* reason = stbi_failure_reason();
    Fail(image, std::string("cannot decode map image: ") + (reason != nullptr ? reason : "?"));
  }
  if (pnm && (decoded.width != pnm->width || decoded.height != pnm->height)) {
    // The corrections below rely on the header as this loader read it.
    Fail(image, "cannot decode map image: its PGM/PPM header reads as " +
                    std::to_string(pnm->width) + " x " + std::to_string(pnm->height) +
                    " pixels here and " + std::to_string(decoded.width) + " x " +
                    std::to_string(decoded.height) + " to the image decoder");
  }
  if (pnm && pnm->sixteen_bit && detail::StbSwapsPnm16()) {
    SwapBytes(decoded);
  }
  if (pnm) ScaleToMaxval(decoded, *pnm);
  return decoded;
}

float Classify(double p, const MapYaml& meta) {
  if (p > meta.occupied_thresh) {
    return 1.0F;
  }
  if (p < meta.free_thresh) {
    return 0.0F;
  }
  if (meta.mode == MapMode::kTrinary) {
    return OccupancyGrid::kUnknown;
  }
  // map_server's scale mode maps [free_thresh, occupied_thresh] linearly onto [0, 1].
  const double span = meta.occupied_thresh - meta.free_thresh;
  const double value = span > 0.0 ? (p - meta.free_thresh) / span : p;
  return static_cast<float>(std::clamp(value, 0.0, 1.0));
}

float PixelToOccupancy(const std::uint16_t* pixel, int channels, const MapYaml& meta) {
  const bool has_alpha = channels == 2 || channels == 4;
  if (has_alpha && (pixel[channels - 1] >> 8) == 0) {
    return OccupancyGrid::kUnknown;
  }
  const int colours = channels >= 3 ? 3 : 1;
  int sum = 0;
  for (int c = 0; c < colours; ++c) {
    sum += pixel[c] >> 8;
  }
  const double average = static_cast<double>(sum) / colours;
  // Raw mode reads the value as it is, without `negate`: ROS 2 nav2's map_server does so (ROS 1's
  // map_server negates first), and maps written for nav2 are the ones met today.
  if (meta.mode == MapMode::kRaw) {
    const long percent = std::lround(average);
    return percent > 100 ? OccupancyGrid::kUnknown : static_cast<float>(percent) / 100.0F;
  }
  const double p = meta.negate ? average / 255.0 : (255.0 - average) / 255.0;
  return Classify(p, meta);
}

// The image's top row is the grid's last row: grid row 0 lies at the origin, at the bottom.
std::vector<float> ToCells(const DecodedImage& image, const MapYaml& meta) {
  const auto width = static_cast<std::size_t>(image.width);
  const auto height = static_cast<std::size_t>(image.height);
  const auto channels = static_cast<std::size_t>(image.channels);
  std::vector<float> cells(width * height);
  for (std::size_t row = 0; row < height; ++row) {
    const std::size_t y = height - 1 - row;
    for (std::size_t x = 0; x < width; ++x) {
      const std::uint16_t* pixel = image.pixels.get() + (row * width + x) * channels;
      cells[y * width + x] = PixelToOccupancy(pixel, image.channels, meta);
    }
  }
  return cells;
}

}  // namespace

OccupancyGrid LoadMapImage(const MapYaml& meta) {
  const DecodedImage image = Decode(meta);
  GridGeometry geometry;
  geometry.width = image.width;
  geometry.height = image.height;
  geometry.resolution = meta.resolution;
  geometry.origin = meta.origin;
  try {
    return {geometry, ToCells(image, meta)};
  } catch (const std::invalid_argument& e) {
    Fail(meta.image, e.what());
  }
}

}  // namespace fcmi::io
