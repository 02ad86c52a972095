#include "fcmi/simulated_gain.hpp"

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "fcmi/cell_rates.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_trace.hpp"

namespace fcmi {

namespace {

double BinaryEntropy(double p) {
  if (p <= 0.0 || p >= 1.0) return 0.0;
  return -p * std::log(p) - (1.0 - p) * std::log1p(-p);
}

// The chance that a cell stops a beam: one minus the vacancy per cell the engine gives it, so
// that per-metre semantics scale with the resolution here as they do in the surface.
double StopProbability(float occupancy, const MiParams& params, double resolution) {
  return -std::expm1(-CellLambda(occupancy, params, resolution));
}

}  // namespace

double SimulatedInformationGain(const OccupancyGrid& grid, const MiParams& params, GridPoint start,
                                const SimulationOptions& options) {
  return SimulatedJointInformationGain(grid, params, std::span(&start, 1), options);
}

double SimulatedJointInformationGain(const OccupancyGrid& grid, const MiParams& params,
                                     std::span<const GridPoint> starts,
                                     const SimulationOptions& options) {
  Validate(params);
  if (options.beams < 1) {
    throw std::invalid_argument("beams must be positive, got " + std::to_string(options.beams));
  }
  if (options.samples < 1) {
    throw std::invalid_argument("samples must be positive, got " + std::to_string(options.samples));
  }
  const GridGeometry& geometry = grid.geometry();
  const std::size_t cells = geometry.CellCount();
  std::vector<double> probability(cells);
  std::vector<double> entropy(cells);
  for (std::size_t i = 0; i < cells; ++i) {
    probability[i] = StopProbability(grid.cells()[i], params, geometry.resolution);
    entropy[i] = BinaryEntropy(probability[i]);
  }
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  // Cells are drawn lazily: a world only needs the cells some beam reaches.
  std::vector<int> drawn_in(cells, -1);
  std::vector<char> occupied(cells, 0);
  std::vector<int> seen_in(cells, -1);
  double total = 0.0;
  for (int sample = 0; sample < options.samples; ++sample) {
    double gain = 0.0;
    // One world per sample for all scans: a cell two scans see counts once.
    for (const GridPoint start : starts) {
      for (int j = 0; j < options.beams; ++j) {
        const double theta = kFullCircle * j / options.beams;
        bool stopped = false;
        TraceRay(geometry, start, theta, [&](std::size_t cell, double) {
          if (stopped) return;
          if (drawn_in[cell] != sample) {
            drawn_in[cell] = sample;
            occupied[cell] = uniform(rng) < probability[cell] ? 1 : 0;
          }
          if (seen_in[cell] != sample) {
            seen_in[cell] = sample;
            gain += entropy[cell];
          }
          stopped = occupied[cell] != 0;
        });
      }
    }
    total += gain;
  }
  return total / options.samples;
}

}  // namespace fcmi
