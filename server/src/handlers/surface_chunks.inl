// Template part of common.hpp: chunking a surface into messages of whole rows.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstring>

namespace fcmi::server {

template <typename Send>
bool SendSurfaceChunks(const SurfaceResult& result, v1::SurfaceEncoding encoding,
                       const ServerLimits& limits, Send&& send) {
  const bool uint16 = encoding == v1::SURFACE_ENCODING_UINT16;
  const bool headings = !result.best_heading.empty();
  const auto width = static_cast<std::size_t>(result.region.width);
  const std::size_t bytes_per_row = SurfaceRowBytes(result.region.width, encoding, headings);
  // ToGeometry's side limit makes a row fit.
  const std::size_t rows_per_chunk =
      std::max<std::size_t>(1, limits.ChunkPayloadBytes() / bytes_per_row);
  float peak = 0.0F;
  for (const float v : result.mi) peak = std::max(peak, v);
  const double scale = peak > 0.0F ? peak / 65535.0 : 1.0;
  const auto rows = static_cast<std::size_t>(result.region.height);
  for (std::size_t first = 0; first < rows; first += rows_per_chunk) {
    const std::size_t count = std::min(rows_per_chunk, rows - first);
    v1::SurfaceChunk chunk;
    chunk.set_version(result.version);
    v1::Region* region = chunk.mutable_region();
    region->set_x(static_cast<std::uint32_t>(result.region.x));
    region->set_y(static_cast<std::uint32_t>(result.region.y));
    region->set_width(static_cast<std::uint32_t>(result.region.width));
    region->set_height(static_cast<std::uint32_t>(result.region.height));
    chunk.set_first_row(static_cast<std::uint32_t>(first));
    chunk.set_rows(static_cast<std::uint32_t>(count));
    const auto begin = result.mi.begin() + static_cast<std::ptrdiff_t>(first * width);
    const auto end = begin + static_cast<std::ptrdiff_t>(count * width);
    if (uint16) {
      std::string codes(count * width * 2, '\0');
      std::size_t at = 0;
      for (auto it = begin; it != end; ++it) {
        const auto code =
            static_cast<std::uint16_t>(std::clamp(std::lround(*it / scale), 0L, 65535L));
        codes[at++] = static_cast<char>(code & 0xFF);
        codes[at++] = static_cast<char>(code >> 8);
      }
      chunk.set_uint16_le(std::move(codes));
      chunk.set_scale(scale);
    } else {
      chunk.mutable_values()->Add(begin, end);
    }
    if (headings) {
      const auto hb = result.best_heading.begin() + static_cast<std::ptrdiff_t>(first * width);
      chunk.mutable_best_heading()->Add(hb, hb + static_cast<std::ptrdiff_t>(count * width));
    }
    chunk.set_last(first + count >= rows);
    if (!send(std::move(chunk))) return false;
  }
  return true;
}

}  // namespace fcmi::server
