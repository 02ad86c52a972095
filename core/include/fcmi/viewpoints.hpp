#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <vector>

#include "fcmi/field_of_view.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/surface.hpp"

namespace fcmi {

class MapState;

// A rectangle of cells: x in [x, x + width), y in [y, y + height).
struct CellRect {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};

// Which cells a robot may scan from.
struct CandidateOptions {
  // Only cells known to be free: not unknown, occupancy below free_threshold.
  bool require_known_free = true;
  float free_threshold = 0.25F;
  // Obstacles for the clearance: unknown cells, cells at or above this occupancy, and the
  // space outside the map.
  float occupied_threshold = 0.65F;
  // Metres from the cell's centre to the nearest obstacle cell (its centre distance less half
  // a cell), by an exact Euclidean distance transform. 0 disables the check.
  double clearance_m = 0.0;
  std::optional<CellRect> region;  // only cells inside it
  std::vector<std::uint8_t> mask;  // empty, or one byte per cell (row-major): 0 excludes it
};

// One byte per cell, row-major: 1 for a candidate. Throws std::invalid_argument for a mask of
// the wrong size, a region that is empty or leaves the grid, thresholds out of order, or a
// negative or non-finite clearance.
[[nodiscard]] std::vector<std::uint8_t> CandidateMask(const OccupancyGrid& grid,
                                                      const CandidateOptions& options);

// The least MI (nat-cells) a viewpoint must expect. Below it a cell has nothing to tell: the
// rate clip leaves about 1e-25 everywhere on a fully known map, and incremental passes about
// 1e-12 on occupied cells. A planner must see that nothing is left to explore, not be sent to
// such cells.
inline constexpr double kLeastViewpointMi = 1e-9;

struct Viewpoint {
  int cell_x = 0;
  int cell_y = 0;
  WorldPoint world;  // centre of the cell
  double mi = 0.0;   // conditioned on earlier picks and claims, when selection is conditioned
  std::optional<double> heading;  // world frame, radians; set when the field of view is limited
};

struct ViewpointQuery {
  int k = 1;
  double min_separation_m = 0.0;  // between any two picks, and from claimed poses
  CandidateOptions candidates;
};

// The k best candidates by MI, greedily, each at least min_separation_m from those already
// picked (non-maximum suppression). Ties break by lower cell index. Throws
// std::invalid_argument as CandidateMask does, or for k < 0 or a negative separation.
[[nodiscard]] std::vector<Viewpoint> TopViewpoints(const Surface<float>& surface,
                                                   const OccupancyGrid& grid,
                                                   const ViewpointQuery& query);
[[nodiscard]] std::vector<Viewpoint> TopViewpoints(const Surface<double>& surface,
                                                   const OccupancyGrid& grid,
                                                   const ViewpointQuery& query);
// With each pick's best heading.
[[nodiscard]] std::vector<Viewpoint> TopViewpoints(const BestHeadingSurface& surface,
                                                   const OccupancyGrid& grid,
                                                   const ViewpointQuery& query);

// A viewpoint another robot already holds: its scan conditions the selection.
struct ClaimedPose {
  WorldPoint position;
  std::optional<double> heading;  // world frame; required when the field of view is limited
};

struct FleetOptions {
  std::vector<ClaimedPose> claimed;
  double fov = kFullCircle;  // the robots' sensor field of view
  int heading_step = 1;      // headings considered, in beams, when fov < 2 pi
  int rays_per_cell = 2;     // of the surfaces between picks when fov < 2 pi
  // Pool for the surfaces between picks with a limited field of view; null: one of its own,
  // of DefaultThreadCount() threads, for all picks.
  ThreadPool* pool = nullptr;
  // Called with the share of the work done (claims taken in, then picks), also from inside
  // each pick's surface; may throw to abandon the selection.
  std::function<void(double)> progress;
};

// Greedy selection for a fleet. After each pick (and first for every claimed pose), the map
// is conditioned on the scan expected from it: each cell's information is weighted by the
// probability that no chosen scan has measured it, prod (1 - P(a beam reaches the cell)), with
// the reach probability the transmittance along the scan's beams on the original map (as the
// paper's reference code conditions). The weight scales what a cell tells, not what it hides,
// so a later robot still sees through or is blocked by the same cells. With 360 degree
// sensors the surface is brought up to date incrementally between picks; with a limited field
// of view the best-heading sweep is redone. Each pick's MI is its gain given the earlier picks
// and claims, and given the information weights the map state already carries (they multiply
// with the scans'). Throws std::invalid_argument for bad options.
[[nodiscard]] std::vector<Viewpoint> ConditionedViewpoints(const MapState& state,
                                                           const ViewpointQuery& query,
                                                           const FleetOptions& fleet = {});
// The same from a grid; with 360 degree sensors it builds the map state first.
[[nodiscard]] std::vector<Viewpoint> ConditionedViewpoints(const OccupancyGrid& grid,
                                                           const MiParams& params,
                                                           const ViewpointQuery& query,
                                                           const FleetOptions& fleet = {});

}  // namespace fcmi
