// The SIMD per-cell rates that the sweeps use against the scalar definition
// (MakeCellRate(CellLambda(...))), on edge values and random ones, for every tail length.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "fcmi/cell_rates.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/surface.hpp"
#include "rate_kernel.hpp"
#include "simd_targets.hpp"

namespace fcmi {
namespace {

template <typename T>
void ExpectClose(T actual, double expected, double relative, const char* what, float value) {
  EXPECT_LE(std::abs(static_cast<double>(actual) - expected),
            relative * std::max(1.0, std::abs(expected)))
      << what << " of occupancy " << value;
}

template <typename T>
void CheckRates(const MiParams& params, double resolution, const std::vector<float>& values) {
  // Float results come from float lanes: within about an ulp of the scalar ones.
  const double tolerance = sizeof(T) == 4 ? 1.5e-7 : 1e-13;
  const auto constants = detail::RateConstants::From(params, resolution);
  for (std::size_t n = 1; n <= values.size(); n += n < 40 ? 1 : 97) {
    std::vector<T> lambda(n, T(-1));
    std::vector<T> g(n, T(-1));
    detail::ComputeRates(constants, values.data(), n, lambda.data(), g.data());
    for (std::size_t i = 0; i < n; ++i) {
      const double expected_lambda = CellLambda(values[i], params, resolution);
      const CellRate<double> expected = MakeCellRate<double>(expected_lambda, params.ln_lambda);
      ExpectClose(lambda[i], expected.lambda, tolerance, "lambda", values[i]);
      ExpectClose(g[i], expected.g, tolerance, "g", values[i]);
    }
  }
}

TEST(CellRates, SimdRatesMatchTheScalarDefinition) {
  std::vector<float> values = {0.0F, 1e-30F, 1e-12F, 1e-7F,      1e-3F, 0.25F,
                               0.5F, 0.75F,  0.999F, 0.9999999F, 1.0F,  OccupancyGrid::kUnknown};
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  while (values.size() < 600) values.push_back(unit(rng));
  testing::ForEachSimdTarget([&](const char* /*target*/) {
    for (const double p_unknown : {0.5, 1.0}) {
      for (const double ln_lambda : {MiParams{}.ln_lambda, 10.0}) {
        MiParams per_cell{.ln_lambda = ln_lambda, .p_unknown = p_unknown};
        MiParams per_metre = per_cell;
        per_metre.semantics = Semantics::kPerMetre;
        CheckRates<float>(per_cell, 1.0, values);
        CheckRates<double>(per_cell, 1.0, values);
        CheckRates<float>(per_metre, 0.05, values);
        CheckRates<double>(per_metre, 0.05, values);
      }
    }
  });
}

}  // namespace
}  // namespace fcmi
