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
  const auto rows = static_cast<std::size_t>(result.region.height);
  float peak = 0.0F;
  for (std::size_t y = 0; y < rows; ++y) {
    for (const float v : result.RegionRow(result.mi, static_cast<int>(y))) peak = std::max(peak, v);
  }
  const double scale = peak > 0.0F ? peak / 65535.0 : 1.0;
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
    std::string codes;
    if (uint16) codes.reserve(count * width * 2);
    for (std::size_t y = first; y < first + count; ++y) {
      const std::span<const float> row = result.RegionRow(result.mi, static_cast<int>(y));
      if (uint16) {
        for (const float v : row) {
          const auto code =
              static_cast<std::uint16_t>(std::clamp(std::lround(v / scale), 0L, 65535L));
          codes.push_back(static_cast<char>(code & 0xFF));
          codes.push_back(static_cast<char>(code >> 8));
        }
      } else {
        chunk.mutable_values()->Add(row.begin(), row.end());
      }
      if (headings) {
        const std::span<const float> h = result.RegionRow(result.best_heading, static_cast<int>(y));
        chunk.mutable_best_heading()->Add(h.begin(), h.end());
      }
    }
    if (uint16) {
      chunk.set_uint16_le(std::move(codes));
      chunk.set_scale(scale);
    }
    chunk.set_last(first + count >= rows);
    if (!send(std::move(chunk))) return false;
  }
  return true;
}

}  // namespace fcmi::server
