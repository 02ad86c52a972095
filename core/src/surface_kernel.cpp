// The SIMD beam kernel, compiled once per instruction set; the widest one the CPU supports
// is picked at run time.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "surface_kernel.cpp"
#include "hwy/foreach_target.h"  // IWYU pragma: keep

#include "hwy/highway.h"
#include "hwy/contrib/math/math-inl.h"
#include "surface_kernel.hpp"

HWY_BEFORE_NAMESPACE();
namespace fcmi::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

template <class D>
struct Lanes4 {
  hn::Vec<D> b0, b1, d0, d1;
};

// gamma(3, s) series as in beam_recursion.hpp, Horner form, times 1 / (2 q s^3).
template <class D>
HWY_INLINE hn::Vec<D> Gamma3SeriesSum(D d, hn::Vec<D> s) {
  using T = hn::TFromD<D>;
  constexpr int kTerms = sizeof(T) == 4 ? 8 : 15;
  // c_n = 1 / (n + 3)!
  double coefficients[kTerms];
  double c = 1.0 / 6.0;
  for (int n = 0; n < kTerms; ++n) {
    coefficients[n] = c;
    c /= (n + 4);
  }
  auto sum = hn::Set(d, static_cast<T>(coefficients[kTerms - 1]));
  for (int n = kTerms - 2; n >= 0; --n) {
    sum = hn::MulAdd(sum, s, hn::Set(d, static_cast<T>(coefficients[n])));
  }
  return sum;
}

// Crosses one piece of width w for all lanes (formulas of fcmi::Advance).
template <class D>
HWY_INLINE void AdvanceLanes(D d, Lanes4<D>& st, hn::Vec<D> lambda, hn::Vec<D> g,
                             hn::Vec<D> inv_lambda, hn::Vec<D> w) {
  using T = hn::TFromD<D>;
  const auto one = hn::Set(d, T(1));
  const auto two = hn::Set(d, T(2));
  const auto half = hn::Set(d, T(0.5));
  const auto s = hn::Mul(lambda, w);
  const auto q = hn::Exp(d, hn::Neg(s));
  const auto qs = hn::Mul(q, s);
  const auto qss = hn::Mul(qs, s);
  // Closed forms, accurate for large s.
  const auto g1c = hn::Sub(one, q);
  const auto g2c = hn::Sub(g1c, qs);
  const auto g3c = hn::NegMulAdd(qs, s, hn::Mul(two, g2c));
  // Series upward from gamma(3), accurate for small s.
  const auto g3s = hn::Mul(hn::Mul(two, qss), hn::Mul(s, Gamma3SeriesSum(d, s)));
  const auto g2s = hn::Mul(half, hn::Add(g3s, qss));
  const auto g1s = hn::Add(g2s, qs);
  const auto small = hn::Lt(s, hn::Set(d, T(0.5)));
  const auto g1 = hn::IfThenElse(small, g1s, g1c);
  const auto g2 = hn::IfThenElse(small, g2s, g2c);
  const auto g3 = hn::IfThenElse(small, g3s, g3c);

  const auto t = hn::MulAdd(s, st.b0, st.d0);
  const auto b0 = hn::MulAdd(q, st.b0, g1);
  const auto b1 = hn::MulAdd(q, hn::MulAdd(w, st.b0, st.b1), hn::Mul(g2, inv_lambda));
  const auto d0 = hn::MulAdd(q, t, hn::MulAdd(g1, g, g2));
  const auto d1_tail = hn::MulAdd(s, st.b1, hn::MulAdd(w, t, st.d1));
  const auto d1 = hn::MulAdd(q, d1_tail, hn::Mul(hn::MulAdd(g2, g, g3), inv_lambda));
  st = {b0, b1, d0, d1};
}

template <typename T>
void SweepImpl(const SweepTask<T>& task) {
  using D = hn::ScalableTag<T>;
  const D d;
  const int lanes = static_cast<int>(hn::Lanes(d));
  const RateLines<T>& r = task.rates;
  const auto weight = hn::Set(d, task.weight);
  for (int k = task.ray_first; k < task.ray_last; k += lanes) {
    Lanes4<D> st{hn::Set(d, T(1)), hn::Set(d, task.blocked_b1), hn::Zero(d),
                           hn::Set(d, task.blocked_b1)};
    for (const LayoutStep& step : task.phase->steps) {
      // Skip columns where every lane is outside the grid (they stay blocked).
      if (k + lanes <= -step.max_row || k >= task.minor_size - step.min_row) continue;
      const std::ptrdiff_t line = static_cast<std::ptrdiff_t>(step.major) * r.stride + k;
      for (int p = 0; p < step.piece_count; ++p) {
        const LayoutPiece& piece = step.pieces[p];
        const std::ptrdiff_t at = line + piece.row;
        AdvanceLanes(d, st, hn::LoadU(d, r.lambda + at), hn::LoadU(d, r.g + at),
                     hn::LoadU(d, r.inv_lambda + at), hn::Set(d, static_cast<T>(piece.width)));
        if (p == step.sample_after) {
          T* out = task.out + line + step.sample_row;
          hn::StoreU(hn::MulAdd(st.d1, weight, hn::LoadU(d, out)), d, out);
        }
      }
    }
  }
}

void SweepF32(const SweepTask<float>& task) { SweepImpl(task); }
void SweepF64(const SweepTask<double>& task) { SweepImpl(task); }
const char* TargetName() { return hwy::TargetName(HWY_TARGET); }

}  // namespace fcmi::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace fcmi::detail {

HWY_EXPORT(SweepF32);
HWY_EXPORT(SweepF64);
HWY_EXPORT(TargetName);

void SweepRays(const SweepTask<float>& task) { HWY_DYNAMIC_DISPATCH(SweepF32)(task); }
void SweepRays(const SweepTask<double>& task) { HWY_DYNAMIC_DISPATCH(SweepF64)(task); }
const char* SweepTargetName() { return HWY_DYNAMIC_DISPATCH(TargetName)(); }

}  // namespace fcmi::detail
#endif
