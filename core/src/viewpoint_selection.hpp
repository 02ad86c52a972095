#pragma once

// Pieces shared by the plain and the conditioned viewpoint selections.

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "fcmi/grid.hpp"
#include "fcmi/viewpoints.hpp"

namespace fcmi::detail {

// The points taken so far (grid coordinates), bucketed by position so that the test of one
// candidate looks at the points near it only: with thousands of picks or claims, testing every
// candidate cell against all of them took minutes on large maps.
class TakenPoints {
 public:
  TakenPoints(const GridGeometry& geometry, double min_separation_m);

  // Whether cell (x, y)'s centre is at least the separation from every point taken, and no
  // point lies in the cell itself (a cell is never taken twice, even with no separation).
  [[nodiscard]] bool FarEnough(int x, int y) const;
  void Add(GridPoint point);

 private:
  [[nodiscard]] std::int64_t BucketOf(double coordinate) const;
  [[nodiscard]] static std::uint64_t Key(std::int64_t bx, std::int64_t by);

  double min_cells_;
  double bucket_cells_;  // the side of a bucket, at least the separation and one cell
  std::unordered_map<std::uint64_t, std::vector<GridPoint>> buckets_;
};

void ValidateQuery(const OccupancyGrid& grid, const ViewpointQuery& query);

}  // namespace fcmi::detail
