#pragma once

#include <cstddef>

#include "fcmi/params.hpp"

namespace fcmi::detail {

// The per-cell rates of MakeCellRate(CellLambda(...)) for n occupancy values with SIMD
// logarithms, stored as T: in double lanes for double (a few ulp from the scalar functions),
// in float lanes for float (about an ulp of float from them). Random maps have a distinct value
// in every cell, and two scalar logarithms per cell and axis class were most of a full
// surface's fixed cost.
struct RateConstants {
  double p_unknown;
  double scale;     // resolution for per-metre semantics, else 1
  double max_rate;  // Lambda = e^ln_lambda
  double ln_lambda;

  static RateConstants From(const MiParams& params, double resolution);
};

void ComputeRates(const RateConstants& constants, const float* occupancy, std::size_t n,
                  float* lambda, float* g);
void ComputeRates(const RateConstants& constants, const float* occupancy, std::size_t n,
                  double* lambda, double* g);

}  // namespace fcmi::detail
