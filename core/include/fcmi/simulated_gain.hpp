#pragma once

#include <cstdint>
#include <span>

#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"

namespace fcmi {

struct SimulationOptions {
  int samples = 200;       // simulated worlds per pose
  int beams = 720;         // beams of the simulated scan (dense, so that far cells are seen)
  std::uint64_t seed = 1;  // fixed seed: the estimate is reproducible
};

// Monte Carlo information gain of a 360 degree scan from `start` (the paper's Fig. 5): draw a
// world with each cell occupied with its probability, cast the scan until each beam hits an
// occupied cell or leaves the map, and add up the binary entropies (nats) of the cells the scan
// observed. Averaged over samples. A cell's probability is read under params.semantics, as the
// surface reads it (per metre: the cell's vacancy is (1 - p)^resolution), and its entropy is
// that of the resulting per-cell probability. Throws std::invalid_argument for bad parameters
// (Validate) and for samples or beams below 1.
[[nodiscard]] double SimulatedInformationGain(const OccupancyGrid& grid, const MiParams& params,
                                              GridPoint start, const SimulationOptions& options);

// The joint gain of 360 degree scans from all of `starts` in one drawn world: a cell that
// several scans observe counts once. This is what a fleet's viewpoints gain together.
[[nodiscard]] double SimulatedJointInformationGain(const OccupancyGrid& grid,
                                                   const MiParams& params,
                                                   std::span<const GridPoint> starts,
                                                   const SimulationOptions& options);

}  // namespace fcmi
