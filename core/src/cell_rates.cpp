#include "fcmi/cell_rates.hpp"

#include <algorithm>
#include <cmath>

namespace fcmi {

double CellLambda(float occupancy, const MiParams& params, double resolution) {
  const double p = OccupancyGrid::IsUnknown(occupancy) ? params.p_unknown : occupancy;
  const double max_rate = std::exp(params.ln_lambda);
  if (p >= 1.0) return max_rate;
  // -log1p(-p) keeps precision for nearly free cells.
  double lambda = -std::log1p(-p);
  if (params.semantics == Semantics::kPerMetre) lambda *= resolution;
  return std::clamp(lambda, kMinRate, max_rate);
}

template <typename T>
CellRate<T> MakeCellRate(double lambda, double ln_lambda) {
  return {static_cast<T>(std::min(lambda, kMaxStoredRate)),
          static_cast<T>(ln_lambda - std::log(lambda) - 1.0), static_cast<T>(1.0 / lambda)};
}

template <typename T>
std::vector<CellRate<T>> ComputeCellRates(const OccupancyGrid& grid, const MiParams& params) {
  Validate(params);
  const auto cells = grid.cells();
  std::vector<CellRate<T>> rates(cells.size());
  const double resolution = grid.geometry().resolution;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    rates[i] = MakeCellRate<T>(CellLambda(cells[i], params, resolution), params.ln_lambda);
  }
  return rates;
}

template CellRate<float> MakeCellRate<float>(double, double);
template CellRate<double> MakeCellRate<double>(double, double);
template std::vector<CellRate<float>> ComputeCellRates<float>(const OccupancyGrid&,
                                                              const MiParams&);
template std::vector<CellRate<double>> ComputeCellRates<double>(const OccupancyGrid&,
                                                                const MiParams&);

}  // namespace fcmi
