// The SIMD beam kernel, compiled once per instruction set; the widest one the CPU supports
// is picked at run time.
#include "surface_kernel.hpp"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <utility>
#include <vector>

// This file re-includes itself once per target; the order of these includes matters.
// clang-format off
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "surface_kernel.cpp"
#include "hwy/foreach_target.h"  // IWYU pragma: keep
#include "hwy/highway.h"
#include "hwy/contrib/math/math-inl.h"
// clang-format on

HWY_BEFORE_NAMESPACE();
namespace fcmi::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// The beam state per lane. b0 = E[R^0] is identically 1 (the blocked state has it, and
// every piece maps 1 to q + (1 - q)), so it is not stored.
template <class D>
struct Lanes3 {
  hn::Vec<D> b1, d0, d1;
};

// gamma(2, s) for s < 0.5 in double: q s^2 sum_n s^n / (n + 2)!, 15 terms.
template <class D>
HWY_INLINE hn::Vec<D> Gamma2Series(D d, hn::Vec<D> qs, hn::Vec<D> s) {
  // c_n = 1 / (n + 2)!
  constexpr int kTerms = 15;
  double coefficients[kTerms];
  double c = 0.5;
  for (int n = 0; n < kTerms; ++n) {
    coefficients[n] = c;
    c /= (n + 3);
  }
  auto sum = hn::Set(d, coefficients[kTerms - 1]);
  for (int n = kTerms - 2; n >= 0; --n) {
    sum = hn::MulAdd(sum, s, hn::Set(d, coefficients[n]));
  }
  return hn::Mul(hn::Mul(qs, s), sum);
}

// 2^n p for float vectors, n integer-valued: one instruction with AVX-512, else the exponent
// bits of `shifted` (0x4B400000 + n, see ExpNonPositive).
template <class D>
HWY_INLINE hn::Vec<D> TimesPowerOfTwo(D d, hn::Vec<D> p, hn::Vec<D> n, hn::Vec<D> shifted) {
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
  if constexpr (hn::MaxLanes(d) == 16) {
    (void)shifted;
    return hn::Vec<D>{_mm512_scalef_ps(p.raw, n.raw)};
  }
#endif
  (void)n;
  const hn::RebindToSigned<D> di;
  const auto exponent =
      hn::ShiftLeft<23>(hn::Add(hn::BitCast(di, shifted), hn::Set(di, 127 - 0x4B400000)));
  return hn::Mul(p, hn::BitCast(d, exponent));
}

// e^x for x <= 0 in float, reduced: e^x = 2^n (1 + r + r^2 tail) with |r| <= ln 2 / 2 and tail
// a degree-4 polynomial in r fitted to (e^r - 1 - r) / r^2 for relative error (by
// scripts/fit-kernel-polynomials.py; e^r to about 1.2e-7 evaluated in float). The tail is kept
// apart for gamma(2) (see PieceExpAndGamma2). With a fused multiply-add one constant for ln 2
// suffices: its rounding error times n (at most 126) stays below 2.4e-7 in r, that much only where
// e^x is about 2e-38, and below 6e-8 where e^x matters (n above -30). Where n = 0, r = x exactly.
template <class D>
struct ReducedExp {
  hn::Vec<D> shifted;  // 1.5 * 2^23 + n: n in the low mantissa bits
  hn::Vec<D> n, r, r2, tail;
};

template <class D>
HWY_INLINE ReducedExp<D> ReduceExp(D d, hn::Vec<D> x) {
  // Adding 1.5 * 2^23 rounds to an integer held in the low mantissa bits.
  const auto shift = hn::Set(d, 12582912.0F);
  const auto shifted = hn::MulAdd(x, hn::Set(d, 1.44269504088896341F), shift);
  const auto n = hn::Sub(shifted, shift);
#if HWY_NATIVE_FMA
  const auto r = hn::NegMulAdd(n, hn::Set(d, 0.693147180559945F), x);
#else
  // Without a fused multiply-add, n ln 2 is rounded before the subtraction (up to 4e-6 in r):
  // ln 2 in two parts, the first exact in n times it.
  auto r = hn::NegMulAdd(n, hn::Set(d, 0.693145751953125F), x);
  r = hn::NegMulAdd(n, hn::Set(d, 1.428606765330187e-6F), r);
#endif
  // Pairs of terms, then Horner's scheme in r^2: a shorter chain than Horner's in r.
  const auto r2 = hn::Mul(r, r);
  const auto p23 = hn::MulAdd(hn::Set(d, 0.16666577756404877F), r, hn::Set(d, 0.5F));
  const auto p45 =
      hn::MulAdd(hn::Set(d, 8.36313795298338e-3F), r, hn::Set(d, 4.166685417294502e-2F));
  const auto tail = hn::MulAdd(hn::MulAdd(hn::Set(d, 1.3901276979595423e-3F), r2, p45), r2, p23);
  return {shifted, n, r, r2, tail};
}

// e^x from its reduction, 0 below e^-87. Lanes below -87 are not clamped: whatever the
// reduction makes of them (even inf or NaN), this sets them to exactly 0, which opaque lanes
// need (q s^2 with s near 1e30).
template <class D>
HWY_INLINE hn::Vec<D> ExpFromReduced(D d, const ReducedExp<D>& e, hn::Vec<D> x) {
  const auto p = hn::MulAdd(e.r2, e.tail, hn::Add(e.r, hn::Set(d, 1.0F)));
  const auto result = TimesPowerOfTwo(d, p, e.n, e.shifted);
  return hn::IfThenZeroElse(hn::Lt(x, hn::Set(d, -87.0F)), result);
}

// e^x for x <= 0; in float lighter than the general hn::Exp, which handles the whole range.
template <class D>
HWY_INLINE hn::Vec<D> ExpNonPositive(D d, hn::Vec<D> x) {
  if constexpr (sizeof(hn::TFromD<D>) == 8) {
    return hn::Exp(d, x);
  } else {
    return ExpFromReduced(d, ReduceExp(d, x), x);
  }
}

// 1 / lambda, computed rather than stored: one array less to stream through per sweep.
// In float, the hardware estimate and one Newton step are accurate to about 2^-24.
template <class D>
HWY_INLINE hn::Vec<D> Reciprocal(D d, hn::Vec<D> lambda) {
  using T = hn::TFromD<D>;
  if constexpr (sizeof(T) == 4) {
    const auto estimate = hn::ApproximateReciprocal(lambda);
    return hn::Mul(estimate, hn::NegMulAdd(lambda, estimate, hn::Set(d, T(2))));
  } else {
    return hn::Div(hn::Set(d, T(1)), lambda);
  }
}

// The state behind an opaque piece (q = 0: gamma(1) = gamma(2) = 1), whatever came before it.
template <class D>
HWY_INLINE Lanes3<D> OpaqueState(D d, hn::Vec<D> g, hn::Vec<D> inv_lambda) {
  using T = hn::TFromD<D>;
  return {inv_lambda, hn::Add(g, hn::Set(d, T(1))),
          hn::Mul(hn::Add(g, hn::Set(d, T(2))), inv_lambda)};
}

// What crossing one piece of width w does to a state (fcmi::Advance), split from the
// application so that two equal pieces share one exp. Written as a map whose state-free
// parts are gathered into the constants k_*: each new state component is then at most two
// FMAs from the old ones, which keeps the chain through a column's pieces short.
//   b1' = q b1 + k_b1,  d0' = q d0 + k_d0,  d1' = q (d1 + w d0) + q s b1 + k_d1
// with k_b1 = gamma(1) / lambda, k_d0 = gamma(1) (1 + G), k_d1 = gamma(2) (2 + G) / lambda:
// the opaque state weighted by gamma(1), gamma(1) and gamma(2) (the terms of fcmi::Advance
// regrouped, using gamma(3) + q s^2 = 2 gamma(2) and gamma(2) + q s = gamma(1)).
template <class D>
struct PieceCoefficients {
  hn::Vec<D> q, qs, w, k_b1, k_d0, k_d1;
};

template <class D>
HWY_INLINE hn::Vec<D> ClosedGamma2(D d, hn::Vec<D> q, hn::Vec<D> qs) {
  return hn::Sub(hn::Sub(hn::Set(d, hn::TFromD<D>(1)), q), qs);
}

// q = e^-s, q s and gamma(2, s) = 1 - e^-s (1 + s) of a piece: gamma(2) in a form without
// cancellation where s is small, the closed form elsewhere, written with q s so that s near
// 1e30 (opaque cells) gives 0, not 0 * inf. In float, where the exp needs no scaling (s below
// about ln 2 / 2), r = -s and q = 1 - s + s^2 tail exactly as computed, so
// gamma(2) = s^2 (1 - tail (1 + s)): four operations fewer than a series of its own. In double,
// the positive series for s < 0.5. (Results through references: returned in a struct, the
// values were also stored to the stack.)
template <class D>
HWY_INLINE void PieceExpAndGamma2(D d, hn::Vec<D> s, hn::Vec<D>& q, hn::Vec<D>& qs,
                                  hn::Vec<D>& g2) {
  using T = hn::TFromD<D>;
  const auto x = hn::Neg(s);
  if constexpr (sizeof(T) == 4) {
    const ReducedExp<D> e = ReduceExp(d, x);
    q = ExpFromReduced(d, e, x);
    qs = hn::Mul(q, s);
    const auto one = hn::Set(d, T(1));
    const auto unscaled = hn::Mul(e.r2, hn::NegMulAdd(e.tail, hn::Add(s, one), one));
    g2 = hn::IfThenElse(hn::Eq(e.n, hn::Zero(d)), unscaled, ClosedGamma2(d, q, qs));
  } else {
    q = ExpNonPositive(d, x);
    qs = hn::Mul(q, s);
    g2 = hn::IfThenElse(hn::Lt(s, hn::Set(d, T(0.5))), Gamma2Series(d, qs, s),
                        ClosedGamma2(d, q, qs));
  }
}

template <class D>
HWY_INLINE PieceCoefficients<D> Coefficients(D d, hn::Vec<D> lambda, hn::Vec<D> g,
                                             hn::Vec<D> inv_lambda, hn::Vec<D> w) {
  hn::Vec<D> q, qs, g2;
  PieceExpAndGamma2(d, hn::Mul(lambda, w), q, qs, g2);
  // gamma(1) follows upward, adding a positive term, so it stays accurate.
  const auto g1 = hn::Add(g2, qs);
  const Lanes3<D> opaque = OpaqueState(d, g, inv_lambda);
  // k_d0 = g1 opaque.d0, fused.
  return {q, qs, w, hn::Mul(g1, opaque.b1), hn::MulAdd(g1, g, g1), hn::Mul(g2, opaque.d1)};
}

template <class D>
HWY_INLINE void Apply(const PieceCoefficients<D>& c, Lanes3<D>& st) {
  const auto d1 = hn::MulAdd(c.q, hn::MulAdd(c.w, st.d0, st.d1), hn::MulAdd(c.qs, st.b1, c.k_d1));
  st = {hn::MulAdd(c.q, st.b1, c.k_b1), hn::MulAdd(c.q, st.d0, c.k_d0), d1};
}

template <typename T>
struct alignas(64) StateScratch {
  T b1[kRayChunk];
  T d0[kRayChunk];
  T d1[kRayChunk];
};

template <class D>
HWY_INLINE Lanes3<D> LoadState(D d, const StateScratch<hn::TFromD<D>>& st, int i) {
  return {hn::Load(d, st.b1 + i), hn::Load(d, st.d0 + i), hn::Load(d, st.d1 + i)};
}

template <class D>
HWY_INLINE void StoreState(D d, const Lanes3<D>& v, StateScratch<hn::TFromD<D>>& st, int i) {
  hn::Store(v.b1, d, st.b1 + i);
  hn::Store(v.d0, d, st.d0 + i);
  hn::Store(v.d1, d, st.d1 + i);
}

// Lanes that are fully opaque or perfectly clear have exact coefficients without an exp, and
// real maps are mostly made of them: vectors of only such lanes skip the general path.
template <class D>
struct PieceClass {
  hn::Mask<D> opaque;
  hn::Mask<D> clear;
};

template <class D>
HWY_INLINE PieceClass<D> Classify(D d, hn::Vec<D> lambda, hn::Vec<D> w) {
  using T = hn::TFromD<D>;
  return {hn::Gt(hn::Mul(lambda, w), hn::Set(d, kOpaqueS<T>)),
          hn::Le(lambda, hn::Set(d, kClearRate<T>))};
}

// What a whole vector of lanes is: every lane opaque, every lane clear, each lane one or the
// other (exact coefficients without an exp), or general.
enum class VectorKind { kOpaque, kClear, kKnown, kGeneral };

template <class D>
HWY_INLINE VectorKind KindOf(D d, const PieceClass<D>& lanes) {
  // Uncertain maps have vectors of only general lanes: one test sends them on.
  const auto known = hn::Or(lanes.opaque, lanes.clear);
  if (hn::AllFalse(d, known)) return VectorKind::kGeneral;
  if (hn::AllTrue(d, lanes.opaque)) return VectorKind::kOpaque;
  if (hn::AllTrue(d, lanes.clear)) return VectorKind::kClear;
  return hn::AllTrue(d, known) ? VectorKind::kKnown : VectorKind::kGeneral;
}

// KindOf, except in lines with no clear or opaque cells (`plain`, see RateLines), where every
// vector is general without the test: the general path is right for any lane, and the test
// is a tenth of an evaluation. Deciding by the line, not the lanes, keeps the choice the same
// in every pass over a map.
template <bool kPlain, class D>
HWY_INLINE VectorKind KindUnlessPlain(D d, hn::Vec<D> lambda, hn::Vec<D> w, PieceClass<D>& kind) {
  if constexpr (kPlain) {
    return VectorKind::kGeneral;
  } else {
    kind = Classify(d, lambda, w);
    return KindOf(d, kind);
  }
}

// Coefficients for lanes that are each opaque (q = 0: gamma(1) = gamma(2) = 1) or clear
// (q = 1, nothing added but the width to b1 and its transport of d0 into d1).
template <class D>
HWY_INLINE PieceCoefficients<D> KnownCoefficients(D d, const PieceClass<D>& kind, hn::Vec<D> g,
                                                  hn::Vec<D> inv_lambda, hn::Vec<D> w) {
  using T = hn::TFromD<D>;
  const Lanes3<D> opaque = OpaqueState(d, g, inv_lambda);
  return {hn::IfThenZeroElse(kind.opaque, hn::Set(d, T(1))),
          hn::Zero(d),
          w,
          hn::IfThenElse(kind.opaque, opaque.b1, w),
          hn::IfThenElseZero(kind.opaque, opaque.d0),
          hn::IfThenElseZero(kind.opaque, opaque.d1)};
}

// The information weight rho scales what a cell tells (its s in the transport of d0 into d1,
// and its own terms), not what it hides (q and b1).
template <class D>
HWY_INLINE void WeighInformation(hn::Vec<D> rho, PieceCoefficients<D>& c) {
  c.qs = hn::Mul(c.qs, rho);
  c.k_d0 = hn::Mul(c.k_d0, rho);
  c.k_d1 = hn::Mul(c.k_d1, rho);
}

// Crosses `times` equal pieces with the coefficients c, weighed by `rho` where it is set,
// calling after_first after the first.
template <class D, class AfterFirst>
HWY_INLINE void ApplyPieces(D d, PieceCoefficients<D> c, const hn::TFromD<D>* rho, int times,
                            Lanes3<D>& st, AfterFirst after_first) {
  if (rho != nullptr) WeighInformation(hn::LoadU(d, rho), c);
  for (int i = 0; i < times; ++i) {
    Apply(c, st);
    if (i == 0) after_first();
  }
}

// Crosses `times` equal pieces of one cell per lane, calling after_first between them.
// `rho` points at the lanes' information weights, or is null; `plain` as in KindUnlessPlain.
template <bool kPlain, class D, class AfterFirst>
HWY_INLINE void CrossPieces(D d, hn::Vec<D> lambda, hn::Vec<D> g, hn::Vec<D> inv_lambda,
                            hn::Vec<D> w, const hn::TFromD<D>* rho, int times, Lanes3<D>& st,
                            AfterFirst after_first) {
  PieceClass<D> kind;
  const VectorKind vector = KindUnlessPlain<kPlain>(d, lambda, w, kind);
  // The general path first, as the branch not taken: laid out after the opaque and clear
  // paths, it cost a taken branch per piece on uncertain maps (3% of the sweep).
  if (HWY_LIKELY(vector == VectorKind::kGeneral)) {
    ApplyPieces(d, Coefficients(d, lambda, g, inv_lambda, w), rho, times, st, after_first);
    return;
  }
  if (vector == VectorKind::kOpaque) {
    st = OpaqueState(d, g, inv_lambda);
    if (rho != nullptr) {
      const auto weight = hn::LoadU(d, rho);
      st.d0 = hn::Mul(st.d0, weight);
      st.d1 = hn::Mul(st.d1, weight);
    }
    after_first();
    return;
  }
  if (vector == VectorKind::kClear) {
    for (int i = 0; i < times; ++i) {
      st.b1 = hn::Add(w, st.b1);
      st.d1 = hn::MulAdd(w, st.d0, st.d1);
      if (i == 0) after_first();
    }
    return;
  }
  ApplyPieces(d, KnownCoefficients(d, kind, g, inv_lambda, w), rho, times, st, after_first);
}

// The update of the half piece (see LayoutStep::half_piece) for the cells of a vector of rows,
// made once for the phases that sample those cells.
template <class D>
struct SharedPiece {
  PieceCoefficients<D> c;
  bool opaque;  // every lane
  bool clear;
};

template <bool kPlain, class D>
HWY_INLINE SharedPiece<D> HalfPieceUpdate(D d, const RateLines<hn::TFromD<D>>& r, std::ptrdiff_t at,
                                          hn::Vec<D> w) {
  const auto lambda = hn::LoadU(d, r.lambda + at);
  const auto g = hn::LoadU(d, r.g + at);
  const auto inv_lambda = Reciprocal(d, lambda);
  PieceClass<D> kind;
  const VectorKind vector = KindUnlessPlain<kPlain>(d, lambda, w, kind);
  auto c = vector == VectorKind::kGeneral ? Coefficients(d, lambda, g, inv_lambda, w)
                                          : KnownCoefficients(d, kind, g, inv_lambda, w);
  if (r.weight != nullptr) WeighInformation(hn::LoadU(d, r.weight + at), c);
  return {c, vector == VectorKind::kOpaque, vector == VectorKind::kClear};
}

// CrossPieces with the update made beforehand. CrossPieces keeps its own copy of these short
// paths: built on a PieceUpdate made first, the unshared path measured 2-6% slower.
template <class D, class AfterFirst>
HWY_INLINE void CrossShared(const SharedPiece<D>& u, int times, Lanes3<D>& st,
                            AfterFirst after_first) {
  if (u.opaque) {
    st = {u.c.k_b1, u.c.k_d0, u.c.k_d1};
    after_first();
    return;
  }
  for (int i = 0; i < times; ++i) {
    if (u.clear) {
      st.b1 = hn::Add(u.c.w, st.b1);
      st.d1 = hn::MulAdd(u.c.w, st.d0, st.d1);
    } else {
      Apply(u.c, st);
    }
    if (i == 0) after_first();
  }
}

// One major column for one vector of rays. With `spill` set, the last lane's sample is added
// there instead of to the output; with `sample_value` set, the sample is put there instead.
// `half`, when set, is the update of the step's half piece; `plain` as in KindUnlessPlain.
template <bool kPlain, class D>
HWY_INLINE void CrossColumn(D d, const LayoutStep& step, const RateLines<hn::TFromD<D>>& r,
                            std::ptrdiff_t line, hn::Vec<D> weight, hn::TFromD<D>* out_line,
                            hn::TFromD<D>* spill, Lanes3<D>& st,
                            const SharedPiece<D>* half = nullptr,
                            hn::Vec<D>* sample_value = nullptr) {
  using T = hn::TFromD<D>;
  auto sample = [&] {
    if (sample_value != nullptr) {
      *sample_value = hn::Mul(st.d1, weight);
      return;
    }
    T* out = out_line + step.sample_row;
    if (spill == nullptr) {
      hn::StoreU(hn::MulAdd(st.d1, weight, hn::LoadU(d, out)), d, out);
      return;
    }
    const auto value = hn::Mul(st.d1, weight);
    // The last lane's cell belongs to the next chunk, which may be writing it right now: set
    // its value aside, and add the others lane by lane (this is one vector in a chunk).
    const size_t lanes = hn::Lanes(d);
    HWY_ALIGN T values[hn::MaxLanes(d)];
    hn::Store(value, d, values);
    for (size_t j = 0; j + 1 < lanes; ++j) out[j] += values[j];
    *spill += values[lanes - 1];
  };
  // Inlined by force: a call would pass the vectors through memory.
  auto cross = [&](int p, int times, auto after_first) HWY_ATTR __attribute__((always_inline)) {
    if (half != nullptr && p == step.half_piece) {
      CrossShared(*half, times, st, after_first);
      return;
    }
    const std::ptrdiff_t at = line + step.pieces[p].row;
    const auto lambda = hn::LoadU(d, r.lambda + at);
    CrossPieces<kPlain>(d, lambda, hn::LoadU(d, r.g + at), Reciprocal(d, lambda),
                        hn::Set(d, static_cast<T>(step.pieces[p].width)),
                        r.weight != nullptr ? r.weight + at : nullptr, times, st, after_first);
  };
  if (step.repeats_first) {
    // Two equal halves of one cell: one set of coefficients, the sample between them.
    cross(0, 2, sample);
    return;
  }
  for (int p = 0; p < step.piece_count; ++p) {
    if (p == step.sample_after) {
      cross(p, 1, sample);
    } else {
      cross(p, 1, [] {});
    }
  }
}

// The vectors [begin, end) of a chunk's rays that cross the grid in a step; the rays whose
// pieces are all outside the grid there stay blocked and are skipped. Empty: begin == end.
struct VectorSpan {
  int begin = 0;
  int end = 0;
  [[nodiscard]] bool Empty() const { return begin == end; }
  [[nodiscard]] bool Holds(int i) const { return i >= begin && i < end; }
  // The smallest span holding both (the vectors of two phases overlap or touch).
  [[nodiscard]] VectorSpan Union(const VectorSpan& other) const {
    if (Empty()) return other;
    if (other.Empty()) return *this;
    return {std::min(begin, other.begin), std::max(end, other.end)};
  }
};

template <typename T>
VectorSpan StepVectors(const SweepTask<T>& task, const LayoutStep& step, int lanes) {
  const RayRange rays = RaysInGrid(step, task.minor_size);
  const int lo = std::max(task.ray_first, rays.first);
  const int hi = std::min(task.ray_last, rays.last);
  if (lo >= hi) return {};
  const int begin = ((lo - task.ray_first) / lanes) * lanes;
  return {begin, begin + (hi - task.ray_first - begin + lanes - 1) / lanes * lanes};
}

// Both phases of a column, vector by vector, sharing the half pieces' updates. Their samples
// land on the same cells and are added in one read-modify-write: phase 1 reading the vector
// phase 0 has just stored would stall.
template <bool kPlain, class D>
HWY_INLINE void SweepSharedColumn(D d, const SweepTask<hn::TFromD<D>>& task,
                                  std::vector<StateScratch<hn::TFromD<D>>>& scratch, int s) {
  using T = hn::TFromD<D>;
  const int lanes = static_cast<int>(hn::Lanes(d));
  const RateLines<T> r = task.rates;
  const int first = task.ray_first;
  const LayoutStep* steps[2] = {&task.phases[0].steps[s], &task.phases[1].steps[s]};
  const VectorSpan spans[2] = {StepVectors(task, *steps[0], lanes),
                               StepVectors(task, *steps[1], lanes)};
  const LayoutStep& lead = *steps[0];
  const std::ptrdiff_t major_offset = static_cast<std::ptrdiff_t>(lead.major) * r.stride;
  const auto width = hn::Set(d, static_cast<T>(lead.pieces[lead.half_piece].width));
  const hn::Vec<D> weight[2] = {hn::Set(d, task.weight * static_cast<T>(steps[0]->sample_weight)),
                                hn::Set(d, task.weight * static_cast<T>(steps[1]->sample_weight))};
  const VectorSpan both = spans[0].Union(spans[1]);
  for (int i = both.begin; i < both.end; i += lanes) {
    const std::ptrdiff_t line = major_offset + first + i;
    const SharedPiece<D> half = HalfPieceUpdate<kPlain>(d, r, line + lead.sample_row, width);
    auto samples = hn::Zero(d);
    for (int p = 0; p < 2; ++p) {
      if (!spans[p].Holds(i)) continue;
      Lanes3<D> st = LoadState(d, scratch[static_cast<std::size_t>(p)], i);
      hn::Vec<D> value = hn::Zero(d);
      CrossColumn<kPlain>(d, *steps[p], r, line, weight[p], task.out + line, nullptr, st, &half,
                          &value);
      StoreState(d, st, scratch[static_cast<std::size_t>(p)], i);
      samples = hn::Add(samples, value);
    }
    T* out = task.out + line + lead.sample_row;
    hn::StoreU(hn::Add(hn::LoadU(d, out), samples), d, out);
  }
}

// Whether a major line has no cells for the kernel's clear and opaque shortcuts.
template <typename T>
HWY_INLINE bool PlainLine(const RateLines<T>& r, int major) {
  return r.shortcut_cells != nullptr && r.shortcut_cells[major] == 0;
}

// A prefetch with the non-temporal hint: a column's lines are used while the column is swept
// and not again before the next angle, by when a large map has pushed them out of every
// private cache anyway. Measured 1-2% faster than the plain hint at 1000 x 1000 and above.
template <typename T>
HWY_INLINE void PrefetchForOneUse(const T* p) {
  __builtin_prefetch(p, 0, 0);
}

// Asks for the rates and sums of a step's column ahead of its sweep. On large maps a
// chunk's band of the grid outgrows the core's cache, and the hardware prefetchers, which
// follow runs within a page, start each column's run cold.
template <typename T>
HWY_INLINE void PrefetchColumn(const SweepTask<T>& task, const LayoutStep& step) {
  constexpr int kLineElements = 64 / sizeof(T);
  // The cells of every phase's pieces: other phases lie at most one row from the first's.
  const int lo = std::max(task.ray_first + step.min_row - 1, -kLinePad);
  const int hi = std::min(task.ray_last + step.max_row + 1, task.minor_size + kLinePad);
  const std::ptrdiff_t line = static_cast<std::ptrdiff_t>(step.major) * task.rates.stride;
  for (int minor = lo; minor < hi; minor += kLineElements) {
    PrefetchForOneUse(task.rates.lambda + line + minor);
    PrefetchForOneUse(task.rates.g + line + minor);
    PrefetchForOneUse(task.out + line + minor);
  }
}

// Every phase's step s for the chunk's rays; kPlain as in KindUnlessPlain.
template <bool kPlain, class D>
HWY_INLINE void SweepColumn(D d, const SweepTask<hn::TFromD<D>>& task,
                            std::vector<StateScratch<hn::TFromD<D>>>& scratch, int s) {
  using T = hn::TFromD<D>;
  const int lanes = static_cast<int>(hn::Lanes(d));
  const RateLines<T> r = task.rates;
  const int first = task.ray_first;
  if (task.phase_count == 2 && SharesHalfPieces(task.phases[0].steps[s], task.phases[1].steps[s])) {
    SweepSharedColumn<kPlain>(d, task, scratch, s);
    return;
  }
  for (int p = 0; p < task.phase_count; ++p) {
    const LayoutStep& step = task.phases[p].steps[s];
    const VectorSpan span = StepVectors(task, step, lanes);
    const std::ptrdiff_t major_offset = static_cast<std::ptrdiff_t>(step.major) * r.stride;
    const auto weight = hn::Set(d, task.weight * static_cast<T>(step.sample_weight));
    // Phases above the first can put the chunk's last ray one row into the next chunk.
    const bool reaches_next = step.sample_row > task.phases[0].steps[s].sample_row;
    for (int i = span.begin; i < span.end; i += lanes) {
      const std::ptrdiff_t line = major_offset + first + i;
      const bool last_vector = first + i + lanes == task.ray_last;
      Lanes3<D> st = LoadState(d, scratch[p], i);
      CrossColumn<kPlain>(
          d, step, r, line, weight, task.out + line,
          reaches_next && last_vector ? task.spill + (s - task.step_begin) : nullptr, st);
      StoreState(d, st, scratch[p], i);
    }
  }
}

template <typename T>
void SweepImpl(const SweepTask<T>& given) {
  using D = hn::ScalableTag<T>;
  const D d;
  // Local copies: the output stores could alias the caller's task, whose fields would then be
  // read again after each store.
  const SweepTask<T> task = given;
  const int phases = task.phase_count;
  // One state per ray and phase; kept per thread, as it is too large for the stack.
  thread_local std::vector<StateScratch<T>> scratch;
  scratch.resize(static_cast<std::size_t>(phases));
  const int rays = task.ray_last - task.ray_first;
  for (StateScratch<T>& state : scratch) {
    for (int i = 0; i < rays; ++i) {
      state.b1[i] = state.d1[i] = task.blocked_b1;
      state.d0[i] = 0;
    }
  }
  // Sweep front: every ray of the chunk, in every phase, crosses one column before any
  // crosses the next, so each column's rates are read once, as one contiguous run.
  for (int s = task.step_begin; s < task.step_end; ++s) {
    if (s + 1 < task.step_end) PrefetchColumn(task, task.phases[0].steps[s + 1]);
    if (PlainLine(task.rates, task.phases[0].steps[s].major)) {
      SweepColumn<true>(d, task, scratch, s);
    } else {
      SweepColumn<false>(d, task, scratch, s);
    }
  }
}

template <typename T>
void StraightImpl(const StraightSweepTask<T>& task) {
  using D = hn::ScalableTag<T>;
  const D d;
  const int lanes = static_cast<int>(hn::Lanes(d));
  const RateLines<T>& r = task.rates;
  const auto width = hn::Set(d, task.width);
  const auto weight = hn::Set(d, task.weight);
  // Rays past the last row read the lines' padding (blocked cells) and write the output's.
  for (int first = 0; first < task.rays; first += lanes) {
    Lanes3<D> st{hn::Set(d, task.blocked_b1), hn::Zero(d), hn::Set(d, task.blocked_b1)};
    for (int line = 0; line < task.lines; ++line) {
      const std::ptrdiff_t at = static_cast<std::ptrdiff_t>(line) * r.stride + first;
      T* out = task.out + at;
      const auto lambda = hn::LoadU(d, r.lambda + at);
      const auto g = hn::LoadU(d, r.g + at);
      const T* rho = r.weight != nullptr ? r.weight + at : nullptr;
      auto sample = [&] { hn::StoreU(hn::MulAdd(st.d1, weight, hn::LoadU(d, out)), d, out); };
      if (PlainLine(r, line)) {
        CrossPieces<true>(d, lambda, g, Reciprocal(d, lambda), width, rho, 1, st, sample);
      } else {
        CrossPieces<false>(d, lambda, g, Reciprocal(d, lambda), width, rho, 1, st, sample);
      }
    }
  }
}

void StraightF32(const StraightSweepTask<float>& task) { StraightImpl(task); }
void StraightF64(const StraightSweepTask<double>& task) { StraightImpl(task); }
void SweepF32(const SweepTask<float>& task) { SweepImpl(task); }
void SweepF64(const SweepTask<double>& task) { SweepImpl(task); }
const char* TargetName() { return hwy::TargetName(HWY_TARGET); }

// out[i] = f(in[i]) for a vector function f, a vector at a time (for tests).
template <class VectorFunction>
void MapFloats(const float* in, float* out, std::size_t count, const VectorFunction& f) {
  const hn::ScalableTag<float> d;
  const std::size_t lanes = hn::Lanes(d);
  HWY_ALIGN float buffer[hn::MaxLanes(d)];
  for (std::size_t i = 0; i < count; i += lanes) {
    const std::size_t n = std::min(lanes, count - i);
    std::fill_n(buffer, lanes, 0.0F);
    std::copy_n(in + i, n, buffer);
    hn::Store(f(d, hn::Load(d, buffer)), d, buffer);
    std::copy_n(buffer, n, out + i);
  }
}

void ExpNonPositiveF32(const float* x, float* out, std::size_t count) {
  MapFloats(x, out, count, [](auto d, auto v) HWY_ATTR { return ExpNonPositive(d, v); });
}

void Gamma2F32(const float* s, float* out, std::size_t count) {
  MapFloats(s, out, count, [](auto d, auto v) HWY_ATTR {
    decltype(v) q, qs, g2;
    PieceExpAndGamma2(d, v, q, qs, g2);
    return g2;
  });
}

}  // namespace fcmi::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
#if defined(__x86_64__) || defined(__i386__)
#include <xmmintrin.h>
#endif

namespace fcmi::detail {

namespace {

// Flushes subnormal inputs and results to zero while the kernel runs, then restores the
// caller's mode. Clear cells (rate 1e-30) and blocked states (1 / Lambda) meet in products
// far below 1e-38; their subnormal results change nothing at the precision of the sum, but
// each one costs a microcode assist, which made structured maps twice as slow.
class FlushSubnormals {
 public:
#if defined(__x86_64__) || defined(__i386__)
  FlushSubnormals() : saved_(_mm_getcsr()) {
    _mm_setcsr(saved_ | kFlushToZero | kDenormalsAreZero);
  }
  ~FlushSubnormals() { _mm_setcsr(saved_); }

 private:
  static constexpr unsigned kFlushToZero = 0x8000;
  static constexpr unsigned kDenormalsAreZero = 0x0040;
  unsigned saved_;
#endif
 public:
  FlushSubnormals(const FlushSubnormals&) = delete;
  FlushSubnormals& operator=(const FlushSubnormals&) = delete;
};

}  // namespace

HWY_EXPORT(SweepF32);
HWY_EXPORT(SweepF64);
HWY_EXPORT(TargetName);
HWY_EXPORT(StraightF32);
HWY_EXPORT(StraightF64);
HWY_EXPORT(ExpNonPositiveF32);
HWY_EXPORT(Gamma2F32);

namespace {
// Runs one of the dispatched kernels with subnormals flushed.
template <class... Params, class... Args>
void RunFlushed(void (*kernel)(Params...), Args&&... args) {
  const FlushSubnormals flush;
  kernel(std::forward<Args>(args)...);
}
}  // namespace

void SweepRays(const SweepTask<float>& task) { RunFlushed(HWY_DYNAMIC_DISPATCH(SweepF32), task); }
void SweepRays(const SweepTask<double>& task) { RunFlushed(HWY_DYNAMIC_DISPATCH(SweepF64), task); }
void SweepStraightRays(const StraightSweepTask<float>& task) {
  RunFlushed(HWY_DYNAMIC_DISPATCH(StraightF32), task);
}
void SweepStraightRays(const StraightSweepTask<double>& task) {
  RunFlushed(HWY_DYNAMIC_DISPATCH(StraightF64), task);
}
const char* SweepTargetName() { return HWY_DYNAMIC_DISPATCH(TargetName)(); }

void KernelExpNonPositive(std::span<const float> x, std::span<float> out) {
  RunFlushed(HWY_DYNAMIC_DISPATCH(ExpNonPositiveF32), x.data(), out.data(),
             std::min(x.size(), out.size()));
}

void KernelGamma2(std::span<const float> s, std::span<float> out) {
  RunFlushed(HWY_DYNAMIC_DISPATCH(Gamma2F32), s.data(), out.data(), std::min(s.size(), out.size()));
}

bool LimitSweepTarget(std::string_view name) {
  // Targets are bits; wider instruction sets have lower bit values. Start from all of them.
  hwy::DisableTargets(0);
  const std::int64_t usable = hwy::SupportedTargets() & HWY_TARGETS;
  for (std::int64_t bit = 1; bit != 0 && bit <= usable; bit <<= 1) {
    if ((usable & bit) == 0 || name != hwy::TargetName(bit)) continue;
    hwy::DisableTargets(static_cast<std::int64_t>(bit - 1));
    return true;
  }
  return false;
}

}  // namespace fcmi::detail
#endif
