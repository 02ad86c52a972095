#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>
#include <span>
#include <vector>

#include "fcmi/beam_recursion.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"

namespace fcmi {

inline constexpr double kFullCircle = 2.0 * std::numbers::pi;

// Bounds of a field of view within this many radians of a beam count as on it: more than the
// rounding of a heading kept as a float (at most 4e-7 rad within one turn), so that a
// reported heading selects the same beams again, and far less than the spacing of the most
// beams allowed (2 pi / 100000).
inline constexpr double kFieldOfViewTolerance = 1e-6;

// Whether a field of view is the whole circle, by the same tolerance.
[[nodiscard]] inline bool IsFullCircle(double fov) {
  return fov >= kFullCircle - kFieldOfViewTolerance;
}

// The angle in [-pi, pi] of the direction (cos a, sin a). Beyond one half turn it is taken
// from cos and sin themselves, whose argument reduction is exact, so that a heading many turns
// out points where the map's own rotation (the cos and sin of its yaw) says. std::remainder
// by the double nearest 2 pi would drift from that by about 2.4e-16 rad per turn: 2.4 rad at
// 1e17 rad.
[[nodiscard]] inline double ReduceAngle(double a) {
  if (std::abs(a) <= std::numbers::pi) return a;
  return std::atan2(std::sin(a), std::cos(a));
}

// a - b as an angle in [-pi, pi]. Each is reduced first, so that a heading or yaw far beyond
// one turn keeps its direction, which a - b itself would round away.
[[nodiscard]] inline double AngleDifference(double a, double b) {
  return std::remainder(ReduceAngle(a) - ReduceAngle(b), kFullCircle);
}

// A world heading in the map's grid frame, and a grid-frame heading in the world, both in
// [-pi, pi]: the map's yaw turns one into the other.
[[nodiscard]] inline double GridHeading(const GridGeometry& geometry, double world_heading) {
  return AngleDifference(world_heading, geometry.origin.yaw);
}
[[nodiscard]] inline double WorldHeading(const GridGeometry& geometry, double grid_heading) {
  return AngleDifference(grid_heading, -geometry.origin.yaw);
}

// The grid-frame heading of beam `index` of `beams`, 2 pi index / beams.
[[nodiscard]] inline double BeamHeading(int index, int beams) {
  return index * kFullCircle / beams;
}

// The definition itself: for each beam, a true ray from the exact pose, walked back with the
// delta recursion in double precision. O(ray length) per beam. It is the test oracle and the
// exact per-pose query of the public API.
class PoseEvaluator {
 public:
  // `information_weights`: empty, or one per cell (see SurfaceOptions::information_weights).
  // Computes every cell's rate up front (24 bytes per cell): for many poses.
  PoseEvaluator(const OccupancyGrid& grid, const MiParams& params,
                std::span<const float> information_weights = {});
  // Computes each rate as a ray crosses its cell, from `grid`, which must outlive the
  // evaluator: for a few poses on a large map, with no memory in proportion to the map (a
  // server answering many such calls at once). The same results, more time per crossing.
  [[nodiscard]] static PoseEvaluator OverBorrowedGrid(const OccupancyGrid& grid,
                                                      const MiParams& params);

  // MI density of one beam (d1, before multiplying by the beam width).
  [[nodiscard]] double BeamDensity(GridPoint start, double theta) const;

  // Sum over beams theta_j = 2 pi j / beams with theta_j in [heading - fov/2, heading + fov/2),
  // each weighted by 2 pi / beams. beams <= 0 uses params.beams. Poses outside the map give 0
  // (space outside the map is occupied). Throws std::invalid_argument for a heading that is
  // not finite, or a field of view outside (0, 2 pi].
  [[nodiscard]] double Evaluate(GridPoint start, double heading = 0.0, double fov = kFullCircle,
                                int beams = 0) const;
  [[nodiscard]] double EvaluateWorld(WorldPoint pose, double heading = 0.0,
                                     double fov = kFullCircle) const;
  // At the centre of cell (x, y), 360 degrees.
  [[nodiscard]] double EvaluateCell(int x, int y, int beams = 0) const;

  [[nodiscard]] const MiParams& params() const { return params_; }
  [[nodiscard]] const GridGeometry& geometry() const { return geometry_; }

 private:
  PoseEvaluator(const OccupancyGrid* borrowed, const MiParams& params);
  // The rate last computed along a ray, for a borrowing evaluator.
  struct LastRate {
    bool valid = false;
    std::uint32_t bits = 0;
    CellRate<double> rate{};
  };
  [[nodiscard]] CellRate<double> RateOf(std::size_t cell, LastRate& last) const;

  GridGeometry geometry_;
  MiParams params_;
  std::vector<CellRate<double>> rates_;  // empty when borrowing
  const OccupancyGrid* borrowed_ = nullptr;
  std::vector<float> weights_;  // empty: all 1
};

// Whether beam angle theta (radians) lies in [heading - fov/2, heading + fov/2) modulo 2 pi.
[[nodiscard]] bool InFieldOfView(double theta, double heading, double fov);

}  // namespace fcmi
