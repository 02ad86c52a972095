// Per-cell rates with SIMD logarithms, compiled once per instruction set; the widest one the
// CPU supports is picked at run time.
#include "rate_kernel.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "fcmi/cell_rates.hpp"

// This file re-includes itself once per target; the order of these includes matters.
// clang-format off
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "rate_kernel.cpp"
#include "hwy/foreach_target.h"  // IWYU pragma: keep
#include "hwy/highway.h"
#include "hwy/contrib/math/math-inl.h"
// clang-format on

HWY_BEFORE_NAMESPACE();
namespace fcmi::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// CellLambda and MakeCellRate, lane by lane, in double or float lanes. Lambda itself may pass
// the float range (ln Lambda above 88), so opaque cells take ln Lambda and the stored cap
// directly, and the logarithm of a clipped rate is capped at ln Lambda rather than taken of
// Lambda.
template <class D>
HWY_INLINE void RatesOf(D d, const RateConstants& k, hn::Vec<D> occupancy, hn::Vec<D>& lambda,
                        hn::Vec<D>& g) {
  using T = hn::TFromD<D>;
  const auto p = hn::IfThenElse(hn::Lt(occupancy, hn::Zero(d)),
                                hn::Set(d, static_cast<T>(k.p_unknown)), occupancy);
  const auto opaque = hn::Ge(p, hn::Set(d, T(1)));
  // -log1p(-p) keeps precision for nearly free cells; p = 1 is opaque.
  const auto rate = hn::Mul(hn::Neg(hn::Log1p(d, hn::Neg(p))), hn::Set(d, static_cast<T>(k.scale)));
  const double largest = std::min(k.max_rate, static_cast<double>(std::numeric_limits<T>::max()));
  const auto clipped = hn::Min(hn::Max(rate, hn::Set(d, static_cast<T>(kMinRate))),
                               hn::Set(d, static_cast<T>(largest)));
  const auto ln_lambda = hn::Set(d, static_cast<T>(k.ln_lambda));
  // ln of min(rate, Lambda); opaque lanes (whose rate may be inf or NaN) take ln Lambda.
  const auto ln_full = hn::IfThenElse(opaque, ln_lambda, hn::Min(hn::Log(d, clipped), ln_lambda));
  g = hn::Sub(hn::Set(d, static_cast<T>(k.ln_lambda - 1.0)), ln_full);
  const auto stored_max = hn::Set(d, static_cast<T>(std::min(k.max_rate, kMaxStoredRate)));
  lambda = hn::IfThenElse(opaque, stored_max, hn::Min(clipped, stored_max));
}

// The rates of n occupancies into T, a vector at a time (float lanes for float, double lanes
// for double); the last partial vector through padded copies.
template <typename T>
void RatesImpl(const RateConstants& k, const float* occupancy, std::size_t n, T* lambda_out,
               T* g_out) {
  const hn::ScalableTag<T> d;
  const hn::Rebind<float, decltype(d)> df;
  const std::size_t lanes = hn::Lanes(d);
  const auto rates_of = [&](const float* in, T* lambda_at, T* g_at) HWY_ATTR {
    hn::Vec<decltype(d)> lambda;
    hn::Vec<decltype(d)> g;
    if constexpr (sizeof(T) == 4) {
      RatesOf(d, k, hn::LoadU(d, in), lambda, g);
    } else {
      RatesOf(d, k, hn::PromoteTo(d, hn::LoadU(df, in)), lambda, g);
    }
    hn::StoreU(lambda, d, lambda_at);
    hn::StoreU(g, d, g_at);
  };
  std::size_t i = 0;
  for (; i + lanes <= n; i += lanes) rates_of(occupancy + i, lambda_out + i, g_out + i);
  if (i == n) return;
  HWY_ALIGN float in[hn::MaxLanes(d)] = {};
  HWY_ALIGN T lambda_tail[hn::MaxLanes(d)];
  HWY_ALIGN T g_tail[hn::MaxLanes(d)];
  for (std::size_t j = 0; i + j < n; ++j) in[j] = occupancy[i + j];
  rates_of(in, lambda_tail, g_tail);
  for (std::size_t j = 0; i + j < n; ++j) {
    lambda_out[i + j] = lambda_tail[j];
    g_out[i + j] = g_tail[j];
  }
}

void RatesF32(const RateConstants& k, const float* occupancy, std::size_t n, float* lambda,
              float* g) {
  RatesImpl(k, occupancy, n, lambda, g);
}
void RatesF64(const RateConstants& k, const float* occupancy, std::size_t n, double* lambda,
              double* g) {
  RatesImpl(k, occupancy, n, lambda, g);
}

}  // namespace fcmi::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace fcmi::detail {

HWY_EXPORT(RatesF32);
HWY_EXPORT(RatesF64);

RateConstants RateConstants::From(const MiParams& params, double resolution) {
  return {params.p_unknown, params.semantics == Semantics::kPerMetre ? resolution : 1.0,
          std::exp(params.ln_lambda), params.ln_lambda};
}

void ComputeRates(const RateConstants& constants, const float* occupancy, std::size_t n,
                  float* lambda, float* g) {
  HWY_DYNAMIC_DISPATCH(RatesF32)(constants, occupancy, n, lambda, g);
}

void ComputeRates(const RateConstants& constants, const float* occupancy, std::size_t n,
                  double* lambda, double* g) {
  HWY_DYNAMIC_DISPATCH(RatesF64)(constants, occupancy, n, lambda, g);
}

}  // namespace fcmi::detail
#endif
