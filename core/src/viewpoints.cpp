#include "fcmi/viewpoints.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "fcmi/distance_transform.hpp"
#include "fcmi/oracle.hpp"
#include "viewpoint_selection.hpp"

namespace fcmi {

namespace {

void ValidateCandidateOptions(const OccupancyGrid& grid, const CandidateOptions& options) {
  if (!(options.free_threshold >= 0.0F && options.free_threshold <= options.occupied_threshold &&
        options.occupied_threshold <= 1.0F)) {
    throw std::invalid_argument(
        "thresholds must satisfy 0 <= free_threshold <= occupied_threshold <= 1");
  }
  if (!std::isfinite(options.clearance_m) || options.clearance_m < 0.0) {
    throw std::invalid_argument("clearance must be a non-negative number of metres");
  }
  if (!options.mask.empty() && options.mask.size() != grid.geometry().CellCount()) {
    throw std::invalid_argument("candidate mask has " + std::to_string(options.mask.size()) +
                                " cells, expected " + std::to_string(grid.geometry().CellCount()));
  }
  if (options.region) {
    const CellRect& r = *options.region;
    if (r.width <= 0 || r.height <= 0 || r.x < 0 || r.y < 0 ||
        static_cast<std::int64_t>(r.x) + r.width > grid.width() ||
        static_cast<std::int64_t>(r.y) + r.height > grid.height()) {
      throw std::invalid_argument(
          "region of interest " + std::to_string(r.width) + " x " + std::to_string(r.height) +
          " at (" + std::to_string(r.x) + ", " + std::to_string(r.y) + ") is empty or leaves the " +
          std::to_string(grid.width()) + " x " + std::to_string(grid.height()) + " grid");
    }
  }
}

bool InRegion(const std::optional<CellRect>& region, int x, int y) {
  return !region || (x >= region->x && y >= region->y && x < region->x + region->width &&
                     y < region->y + region->height);
}

}  // namespace

std::vector<std::uint8_t> CandidateMask(const OccupancyGrid& grid,
                                        const CandidateOptions& options) {
  ValidateCandidateOptions(grid, options);
  const GridGeometry& geometry = grid.geometry();
  const std::span<const float> cells = grid.cells();
  std::vector<float> clearance;
  if (options.clearance_m > 0.0) {
    std::vector<std::uint8_t> obstacle(cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const bool blocks =
          OccupancyGrid::IsUnknown(cells[i]) || cells[i] >= options.occupied_threshold;
      obstacle[i] = blocks ? 1 : 0;
    }
    clearance = DistanceToObstacles(geometry, obstacle);
  }
  const double needed_cells = options.clearance_m / geometry.resolution + 0.5;
  std::vector<std::uint8_t> mask(cells.size(), 0);
  for (int y = 0; y < geometry.height; ++y) {
    for (int x = 0; x < geometry.width; ++x) {
      const std::size_t i = geometry.Index(x, y);
      const float value = cells[i];
      const bool free = !OccupancyGrid::IsUnknown(value) && value < options.free_threshold;
      const bool candidate = (!options.require_known_free || free) &&
                             InRegion(options.region, x, y) &&
                             (options.mask.empty() || options.mask[i] != 0) &&
                             (clearance.empty() || clearance[i] >= needed_cells);
      mask[i] = candidate ? 1 : 0;
    }
  }
  return mask;
}

namespace detail {

TakenPoints::TakenPoints(const GridGeometry& geometry, double min_separation_m)
    : min_cells_(min_separation_m / geometry.resolution),
      bucket_cells_(std::max(1.0, min_separation_m / geometry.resolution)) {}

std::int64_t TakenPoints::BucketOf(double coordinate) const {
  // A claim may lie anywhere in the world. Clamping moves only buckets far beyond the map's
  // 2^20 cells, whose points are out of reach of every cell anyway.
  constexpr double kFarthest = 1 << 30;
  return static_cast<std::int64_t>(
      std::clamp(std::floor(coordinate / bucket_cells_), -kFarthest, kFarthest));
}

std::uint64_t TakenPoints::Key(std::int64_t bx, std::int64_t by) {
  return (static_cast<std::uint64_t>(bx) << 32) ^ static_cast<std::uint32_t>(by);
}

bool TakenPoints::FarEnough(int x, int y) const {
  const double cx = x + 0.5;
  const double cy = y + 0.5;
  // Every point within the separation, or in the cell, is in one of the 3 x 3 buckets around
  // the centre's, as a bucket is at least that wide.
  const std::int64_t bx = BucketOf(cx);
  const std::int64_t by = BucketOf(cy);
  for (std::int64_t i = bx - 1; i <= bx + 1; ++i) {
    for (std::int64_t j = by - 1; j <= by + 1; ++j) {
      const auto it = buckets_.find(Key(i, j));
      if (it == buckets_.end()) continue;
      for (const GridPoint& p : it->second) {
        const double dx = p.x - cx;
        const double dy = p.y - cy;
        const bool same_cell = std::floor(p.x) == x && std::floor(p.y) == y;
        if (same_cell || dx * dx + dy * dy < min_cells_ * min_cells_) return false;
      }
    }
  }
  return true;
}

void TakenPoints::Add(GridPoint point) {
  // A claim whose grid coordinates overflow (a finite world point half the range of doubles
  // from a map's origin) is farther than any cell; its bucket would be undefined.
  if (!std::isfinite(point.x) || !std::isfinite(point.y)) return;
  buckets_[Key(BucketOf(point.x), BucketOf(point.y))].push_back(point);
}

void ValidateQuery(const OccupancyGrid& grid, const ViewpointQuery& query) {
  if (query.k < 0) throw std::invalid_argument("k must not be negative");
  if (!std::isfinite(query.min_separation_m) || query.min_separation_m < 0.0) {
    throw std::invalid_argument("minimum separation must be a non-negative number of metres");
  }
  ValidateCandidateOptions(grid, query.candidates);
}

}  // namespace detail

namespace {

template <typename T>
std::vector<Viewpoint> SortedTop(std::span<const T> mi, const GridGeometry& surface_geometry,
                                 const OccupancyGrid& grid, const ViewpointQuery& query,
                                 const BestHeadingSurface* headings) {
  detail::ValidateQuery(grid, query);
  const GridGeometry& geometry = grid.geometry();
  // The same cell count is not enough: a transposed surface would put every pick elsewhere.
  if (surface_geometry.width != geometry.width || surface_geometry.height != geometry.height) {
    throw std::invalid_argument("the surface is " + std::to_string(surface_geometry.width) + " x " +
                                std::to_string(surface_geometry.height) + " cells, the grid " +
                                std::to_string(geometry.width) + " x " +
                                std::to_string(geometry.height));
  }
  if (mi.size() != geometry.CellCount()) {
    throw std::invalid_argument("the surface holds " + std::to_string(mi.size()) + " values for " +
                                std::to_string(geometry.CellCount()) + " cells");
  }
  const std::vector<std::uint8_t> mask = CandidateMask(grid, query.candidates);
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < mi.size(); ++i) {
    if (mask[i] != 0 && mi[i] >= T(kLeastViewpointMi)) order.push_back(i);
  }
  // Best first, ties by lower index. The picks nearly always come from the top few thousand
  // candidates, so those are sorted first and the rest only if they run out.
  auto better = [&](std::size_t a, std::size_t b) {
    return mi[a] > mi[b] || (mi[a] == mi[b] && a < b);
  };
  const std::size_t head =
      std::min(order.size(), std::size_t{4096} + 256 * static_cast<std::size_t>(query.k));
  std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(head), order.end(),
                    better);
  std::vector<Viewpoint> picked;
  detail::TakenPoints taken(geometry, query.min_separation_m);
  for (std::size_t n = 0; n < order.size(); ++n) {
    if (static_cast<int>(picked.size()) >= query.k) break;
    if (n == head) std::sort(order.begin() + static_cast<std::ptrdiff_t>(n), order.end(), better);
    const std::size_t index = order[n];
    const int x = static_cast<int>(index % static_cast<std::size_t>(geometry.width));
    const int y = static_cast<int>(index / static_cast<std::size_t>(geometry.width));
    if (!taken.FarEnough(x, y)) continue;
    Viewpoint v{x, y, grid.CellCentreWorld(x, y), static_cast<double>(mi[index]), std::nullopt};
    if (headings != nullptr) v.heading = WorldHeading(geometry, headings->HeadingAt(x, y));
    picked.push_back(v);
    taken.Add({x + 0.5, y + 0.5});
  }
  return picked;
}

}  // namespace

std::vector<Viewpoint> TopViewpoints(const Surface<float>& surface, const OccupancyGrid& grid,
                                     const ViewpointQuery& query) {
  return SortedTop<float>(surface.mi, surface.geometry, grid, query, nullptr);
}

std::vector<Viewpoint> TopViewpoints(const Surface<double>& surface, const OccupancyGrid& grid,
                                     const ViewpointQuery& query) {
  return SortedTop<double>(surface.mi, surface.geometry, grid, query, nullptr);
}

std::vector<Viewpoint> TopViewpoints(const BestHeadingSurface& surface, const OccupancyGrid& grid,
                                     const ViewpointQuery& query) {
  if (surface.beams < 1 || surface.heading_index.size() != surface.mi.size()) {
    throw std::invalid_argument("the best-heading surface holds " +
                                std::to_string(surface.heading_index.size()) + " headings of " +
                                std::to_string(surface.beams) + " beams for " +
                                std::to_string(surface.mi.size()) + " values");
  }
  return SortedTop<float>(surface.mi, surface.geometry, grid, query, &surface);
}

}  // namespace fcmi
