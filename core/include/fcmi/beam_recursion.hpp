#pragma once

// The delta recursion of one beam, walked from the far end back to the sensor
// (docs/definition.md). Scalar and generic in the floating-point type; the SIMD kernel
// mirrors these formulas lane by lane.

#include <cmath>

namespace fcmi {

// Below this s = lambda * w the closed forms of the incomplete gammas lose digits to
// cancellation, so a series is used instead.
inline constexpr double kGammaSeriesLimit = 0.5;

template <typename T>
struct LowerGammas {
  T q;   // e^-s
  T g1;  // gamma(1, s) = 1 - e^-s
  T g2;  // gamma(2, s)
  T g3;  // gamma(3, s)
};

// gamma(3, s) = 2 e^-s sum_{n>=0} s^(n+3) / (n+3)!: all terms positive, so no
// cancellation. For s < 0.5 the terms left out are below the type's epsilon.
template <typename T>
T Gamma3Series(T s, T q) {
  constexpr int kTerms = sizeof(T) == 4 ? 8 : 15;
  T term = static_cast<T>(1.0 / 6.0);
  T sum = term;
  for (int n = 1; n < kTerms; ++n) {
    term *= s / static_cast<T>(n + 3);
    sum += term;
  }
  return 2 * q * s * s * s * sum;
}

template <typename T>
LowerGammas<T> ComputeLowerGammas(T s) {
  const T q = std::exp(-s);
  const T qs = q * s;
  if (s < static_cast<T>(kGammaSeriesLimit)) {
    // Upward from gamma(3): every step adds positive terms.
    const T g3 = Gamma3Series(s, q);
    const T g2 = (g3 + qs * s) / 2;
    return {q, g2 + qs, g2, g3};
  }
  const T g1 = 1 - q;
  const T g2 = g1 - qs;
  return {q, g1, g2, 2 * g2 - qs * s};
}

// Per-cell quantities the recursion needs, with lambda clipped to [kMinRate, Lambda].
template <typename T>
struct CellRate {
  T lambda;      // rate per cell length, further capped for the float range (only used in s)
  T g;           // G = lnL - ln(lambda) - 1
  T inv_lambda;  // 1 / lambda
};

template <typename T>
struct BeamState {
  T b0;
  T b1;
  T d0;
  T d1;

  // The state beyond the map or behind an occupied cell: everything stops there.
  static BeamState Blocked(double ln_lambda) {
    const T inv = static_cast<T>(std::exp(-ln_lambda));
    return {1, inv, 0, inv};
  }
};

// Crosses one constant-rate piece of length w (cells), from its far end to its near end.
// `rho` in [0, 1] weights the cell's information (conditioning on earlier scans): the terms
// that carry what the cell tells, s in the transport of d0 and d1 and the cell's own terms,
// are scaled by rho; what it hides (q, b0, b1) is not. rho = 0 makes a cell a known mixture
// of free and occupied with the same transmittance.
template <typename T>
void Advance(BeamState<T>& state, const CellRate<T>& cell, T w, T rho = T(1)) {
  const T s = cell.lambda * w;
  const LowerGammas<T> g = ComputeLowerGammas(s);
  const T t = state.d0 + rho * s * state.b0;
  const BeamState<T> old = state;
  state.b0 = g.q * old.b0 + g.g1;
  state.b1 = g.q * (w * old.b0 + old.b1) + g.g2 * cell.inv_lambda;
  state.d0 = g.q * t + rho * (g.g2 + g.g1 * cell.g);
  state.d1 =
      g.q * (w * t + old.d1 + rho * s * old.b1) + rho * (g.g3 + g.g2 * cell.g) * cell.inv_lambda;
}

}  // namespace fcmi
