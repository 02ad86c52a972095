#pragma once

#include <span>
#include <vector>

#include "fcmi/beam_recursion.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"

namespace fcmi {

// Smallest rate used: keeps 1/lambda finite in float32; its effect is below 1e-29.
inline constexpr double kMinRate = 1e-30;
// Largest rate stored for computing s = lambda * w in float32; e^-s is 0 long before it.
inline constexpr double kMaxStoredRate = 1e30;

// lambda = -ln(vacancy per cell) for one occupancy value under the given parameters,
// clipped to [kMinRate, Lambda].
[[nodiscard]] double CellLambda(float occupancy, const MiParams& params, double resolution);

template <typename T>
[[nodiscard]] CellRate<T> MakeCellRate(double lambda, double ln_lambda);

// Rates for every cell, row-major like the grid.
template <typename T>
[[nodiscard]] std::vector<CellRate<T>> ComputeCellRates(const OccupancyGrid& grid,
                                                        const MiParams& params);

}  // namespace fcmi
