#include "fcmi/grid.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

namespace fcmi {

namespace {
constexpr int kMaxSide = 1 << 20;
}

void ValidateGeometry(const GridGeometry& geometry) {
  if (geometry.width <= 0 || geometry.height <= 0) {
    throw std::invalid_argument("grid width and height must be positive, got " +
                                std::to_string(geometry.width) + " x " +
                                std::to_string(geometry.height));
  }
  if (geometry.width > kMaxSide || geometry.height > kMaxSide) {
    throw std::invalid_argument("grid side exceeds " + std::to_string(kMaxSide) + " cells");
  }
  if (!std::isfinite(geometry.resolution) || geometry.resolution <= 0.0) {
    throw std::invalid_argument("grid resolution must be a positive number of metres");
  }
  if (!std::isfinite(geometry.origin.x) || !std::isfinite(geometry.origin.y) ||
      !std::isfinite(geometry.origin.yaw)) {
    throw std::invalid_argument("grid origin must be finite");
  }
  // Every world coordinate of the map must be finite too (a corner at 1e308 m is not).
  const double extent = std::max(geometry.width, geometry.height) * geometry.resolution;
  if (!std::isfinite(std::abs(geometry.origin.x) + std::abs(geometry.origin.y) + 2.0 * extent)) {
    throw std::invalid_argument("grid of " + std::to_string(geometry.width) + " x " +
                                std::to_string(geometry.height) +
                                " cells reaches past finite world coordinates at its resolution");
  }
}

bool IsValidOccupancy(float value) {
  return value == OccupancyGrid::kUnknown || (value >= 0.0F && value <= 1.0F);
}

OccupancyGrid::OccupancyGrid(GridGeometry geometry, std::vector<float> cells)
    : geometry_(geometry), cells_(std::move(cells)) {
  ValidateGeometry(geometry_);
  if (cells_.size() != geometry_.CellCount()) {
    throw std::invalid_argument("grid has " + std::to_string(cells_.size()) + " cells, expected " +
                                std::to_string(geometry_.CellCount()));
  }
  for (std::size_t i = 0; i < cells_.size(); ++i) {
    if (!IsValidOccupancy(cells_[i])) {
      throw std::invalid_argument("cell " + std::to_string(i) +
                                  " is not an occupancy probability in [0, 1]");
    }
  }
}

OccupancyGrid OccupancyGrid::Unknown(GridGeometry geometry) {
  ValidateGeometry(geometry);
  return {geometry, std::vector<float>(geometry.CellCount(), kUnknown)};
}

std::optional<float> OccupancyFromRosInt8(std::int8_t value) {
  if (value == -1) return OccupancyGrid::kUnknown;
  if (value >= 0 && value <= 100) return static_cast<float>(value) / 100.0F;
  return std::nullopt;
}

float OccupancyFromLogOdds(float log_odds) {
  const double l = log_odds;
  // p = 1 / (1 + e^-l), written so that neither tail overflows.
  return static_cast<float>(l >= 0.0 ? 1.0 / (1.0 + std::exp(-l))
                                     : std::exp(l) / (1.0 + std::exp(l)));
}

OccupancyGrid OccupancyGrid::FromRosInt8(GridGeometry geometry,
                                         std::span<const std::int8_t> values) {
  ValidateGeometry(geometry);
  std::vector<float> cells(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) {
    const std::optional<float> p = OccupancyFromRosInt8(values[i]);
    if (!p) {
      throw std::invalid_argument("ROS occupancy value " + std::to_string(values[i]) + " at cell " +
                                  std::to_string(i) + " is outside -1..100");
    }
    cells[i] = *p;
  }
  return {geometry, std::move(cells)};
}

OccupancyGrid OccupancyGrid::FromLogOdds(GridGeometry geometry, std::span<const float> log_odds) {
  ValidateGeometry(geometry);
  std::vector<float> cells(log_odds.size());
  for (std::size_t i = 0; i < log_odds.size(); ++i) {
    if (std::isnan(log_odds[i])) {
      throw std::invalid_argument("log-odds value at cell " + std::to_string(i) + " is NaN");
    }
    cells[i] = OccupancyFromLogOdds(log_odds[i]);
  }
  return {geometry, std::move(cells)};
}

void OccupancyGrid::Set(int x, int y, float value) {
  if (!geometry_.Contains(x, y)) {
    throw std::invalid_argument("cell (" + std::to_string(x) + ", " + std::to_string(y) +
                                ") is outside the grid");
  }
  if (!IsValidOccupancy(value)) {
    throw std::invalid_argument("occupancy must be in [0, 1] or unknown");
  }
  cells_[geometry_.Index(x, y)] = value;
}

GridPoint WorldToGrid(const GridGeometry& geometry, WorldPoint p) {
  const double c = std::cos(geometry.origin.yaw);
  const double s = std::sin(geometry.origin.yaw);
  const double dx = p.x - geometry.origin.x;
  const double dy = p.y - geometry.origin.y;
  return {(c * dx + s * dy) / geometry.resolution, (-s * dx + c * dy) / geometry.resolution};
}

WorldPoint GridToWorld(const GridGeometry& geometry, GridPoint g) {
  const double c = std::cos(geometry.origin.yaw);
  const double s = std::sin(geometry.origin.yaw);
  const double gx = g.x * geometry.resolution;
  const double gy = g.y * geometry.resolution;
  return {geometry.origin.x + c * gx - s * gy, geometry.origin.y + s * gx + c * gy};
}

}  // namespace fcmi
