#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace fcmi {

// Pose of the corner of cell (0, 0) in the world frame, as in a ROS OccupancyGrid.
struct Origin {
  double x = 0.0;
  double y = 0.0;
  double yaw = 0.0;
};

struct GridGeometry {
  int width = 0;
  int height = 0;
  double resolution = 1.0;  // metres per cell side
  Origin origin;

  [[nodiscard]] std::size_t CellCount() const {
    return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  }
  [[nodiscard]] std::size_t Index(int x, int y) const {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
           static_cast<std::size_t>(x);
  }
  [[nodiscard]] bool Contains(int x, int y) const {
    return x >= 0 && y >= 0 && x < width && y < height;
  }
};

// A point in grid coordinates (cells; the centre of cell (x, y) is (x + 0.5, y + 0.5)).
struct GridPoint {
  double x = 0.0;
  double y = 0.0;
};

struct WorldPoint {
  double x = 0.0;
  double y = 0.0;
};

// Grid coordinates are cells from the corner of cell (0, 0), along the map's own axes.
[[nodiscard]] GridPoint WorldToGrid(const GridGeometry& geometry, WorldPoint p);
[[nodiscard]] WorldPoint GridToWorld(const GridGeometry& geometry, GridPoint g);

// Occupancy probabilities per cell, row-major (index y * width + x), row 0 at the origin.
// A cell is either a probability in [0, 1] or unknown; unknown cells take the prior given
// to the computation (MiParams::p_unknown), so the prior can change without a reload.
class OccupancyGrid {
 public:
  static constexpr float kUnknown = -1.0F;

  OccupancyGrid() = default;
  // Throws std::invalid_argument on bad geometry, a size mismatch or a value that is
  // neither in [0, 1] nor kUnknown (NaN included).
  OccupancyGrid(GridGeometry geometry, std::vector<float> cells);

  // All cells unknown.
  static OccupancyGrid Unknown(GridGeometry geometry);
  // ROS int8 occupancy: -1 is unknown, 0..100 is a percentage.
  static OccupancyGrid FromRosInt8(GridGeometry geometry, std::span<const std::int8_t> values);
  // Log-odds l = ln(p / (1 - p)); +-inf are allowed and mean certain.
  static OccupancyGrid FromLogOdds(GridGeometry geometry, std::span<const float> log_odds);

  [[nodiscard]] const GridGeometry& geometry() const { return geometry_; }
  [[nodiscard]] int width() const { return geometry_.width; }
  [[nodiscard]] int height() const { return geometry_.height; }
  [[nodiscard]] std::span<const float> cells() const { return cells_; }
  [[nodiscard]] float at(int x, int y) const { return cells_[geometry_.Index(x, y)]; }
  [[nodiscard]] static bool IsUnknown(float value) { return value < 0.0F; }

  // Throws std::invalid_argument for an invalid value.
  void Set(int x, int y, float value);

  [[nodiscard]] GridPoint WorldToGrid(WorldPoint p) const {
    return fcmi::WorldToGrid(geometry_, p);
  }
  [[nodiscard]] WorldPoint GridToWorld(GridPoint g) const {
    return fcmi::GridToWorld(geometry_, g);
  }
  [[nodiscard]] WorldPoint CellCentreWorld(int x, int y) const {
    return GridToWorld({x + 0.5, y + 0.5});
  }

 private:
  GridGeometry geometry_;
  std::vector<float> cells_;
};

// Throws std::invalid_argument with a message naming the problem.
void ValidateGeometry(const GridGeometry& geometry);

// One ROS int8 value (-1 unknown, 0..100 percent) as an occupancy; nullopt outside -1..100.
[[nodiscard]] std::optional<float> OccupancyFromRosInt8(std::int8_t value);
// One log-odds value (+-inf allowed) as an occupancy probability; NaN stays NaN.
[[nodiscard]] float OccupancyFromLogOdds(float log_odds);
[[nodiscard]] bool IsValidOccupancy(float value);

}  // namespace fcmi
