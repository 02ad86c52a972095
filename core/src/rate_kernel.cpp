// Per-cell rates with SIMD logarithms, compiled once per instruction set; the widest one the
// CPU supports is picked at run time.
#include "rate_kernel.hpp"

#include <cmath>
#include <cstddef>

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

// CellLambda and MakeCellRate, lane by lane.
template <class D>
HWY_INLINE void RatesOf(D d, const RateConstants& k, hn::Vec<D> occupancy, hn::Vec<D>& lambda,
                        hn::Vec<D>& g) {
  const auto max_rate = hn::Set(d, k.max_rate);
  const auto p = hn::IfThenElse(hn::Lt(occupancy, hn::Zero(d)), hn::Set(d, k.p_unknown), occupancy);
  // -log1p(-p) keeps precision for nearly free cells; p = 1 is opaque.
  const auto rate = hn::Mul(hn::Neg(hn::Log1p(d, hn::Neg(p))), hn::Set(d, k.scale));
  const auto clipped = hn::Min(hn::Max(rate, hn::Set(d, kMinRate)), max_rate);
  const auto full = hn::IfThenElse(hn::Ge(p, hn::Set(d, 1.0)), max_rate, clipped);
  g = hn::Sub(hn::Set(d, k.ln_lambda - 1.0), hn::Log(d, full));
  lambda = hn::Min(full, hn::Set(d, kMaxStoredRate));
}

template <class D>
HWY_INLINE void StoreAs(D d, hn::Vec<D> v, double* out) {
  hn::StoreU(v, d, out);
}

template <class D>
HWY_INLINE void StoreAs(D /*d*/, hn::Vec<D> v, float* out) {
  const hn::Rebind<float, D> df;
  hn::StoreU(hn::DemoteTo(df, v), df, out);
}

template <typename T>
void RatesImpl(const RateConstants& k, const float* occupancy, std::size_t n, T* lambda_out,
               T* g_out) {
  const hn::ScalableTag<double> d;
  const hn::Rebind<float, decltype(d)> df;
  const std::size_t lanes = hn::Lanes(d);
  hn::Vec<decltype(d)> lambda;
  hn::Vec<decltype(d)> g;
  std::size_t i = 0;
  for (; i + lanes <= n; i += lanes) {
    RatesOf(d, k, hn::PromoteTo(d, hn::LoadU(df, occupancy + i)), lambda, g);
    StoreAs(d, lambda, lambda_out + i);
    StoreAs(d, g, g_out + i);
  }
  if (i == n) return;
  // The last partial vector, through padded copies.
  HWY_ALIGN float in[hn::MaxLanes(d)] = {};
  HWY_ALIGN T lambda_tail[hn::MaxLanes(d)];
  HWY_ALIGN T g_tail[hn::MaxLanes(d)];
  for (std::size_t j = 0; i + j < n; ++j) in[j] = occupancy[i + j];
  RatesOf(d, k, hn::PromoteTo(d, hn::Load(df, in)), lambda, g);
  StoreAs(d, lambda, lambda_tail);
  StoreAs(d, g, g_tail);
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
