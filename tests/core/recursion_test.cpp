#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "fcmi/beam_recursion.hpp"
#include "fcmi/cell_rates.hpp"

namespace fcmi {
namespace {

// gamma(k, s) by its defining integral: composite Simpson in long double.
long double GammaByIntegral(int k, long double s) {
  const int n = 2 * static_cast<int>(2000 * std::max<long double>(1, s));
  const long double h = s / n;
  long double sum = 0;
  for (int i = 0; i <= n; ++i) {
    const long double t = i * h;
    const long double f = std::pow(t, k - 1) * std::exp(-t);
    sum += f * (i == 0 || i == n ? 1 : (i % 2 == 1 ? 4 : 2));
  }
  return sum * h / 3;
}

template <typename T>
void ExpectGammasAccurate(double tolerance) {
  for (double s : {1e-7, 1e-4, 0.01, 0.1, 0.3, 0.4999, 0.5, 0.5001, 0.9, 2.0, 7.0, 30.0}) {
    const LowerGammas<T> g = ComputeLowerGammas(static_cast<T>(s));
    const long double ref[3] = {GammaByIntegral(1, s), GammaByIntegral(2, s),
                                GammaByIntegral(3, s)};
    EXPECT_NEAR(g.g1, ref[0], tolerance * ref[0]) << "s = " << s;
    EXPECT_NEAR(g.g2, ref[1], tolerance * ref[1]) << "s = " << s;
    EXPECT_NEAR(g.g3, ref[2], tolerance * ref[2]) << "s = " << s;
  }
}

TEST(LowerGammas, DoubleIsAccurateAcrossTheSeriesSwitch) { ExpectGammasAccurate<double>(1e-12); }
TEST(LowerGammas, FloatIsAccurateAcrossTheSeriesSwitch) { ExpectGammasAccurate<float>(2e-6); }

TEST(LowerGammas, LimitsAreExact) {
  const LowerGammas<double> zero = ComputeLowerGammas(0.0);
  EXPECT_EQ(zero.g1, 0.0);
  EXPECT_EQ(zero.g3, 0.0);
  const LowerGammas<float> huge = ComputeLowerGammas(1e30F);
  EXPECT_EQ(huge.q, 0.0F);
  EXPECT_EQ(huge.g1, 1.0F);
  EXPECT_EQ(huge.g2, 1.0F);
  EXPECT_EQ(huge.g3, 2.0F);
}

template <typename T>
void ExpectStableForAllProbabilities(double ln_lambda) {
  MiParams params;
  params.ln_lambda = ln_lambda;
  const std::vector<float> probabilities{0.0F, 1e-30F, 1e-7F,        1e-3F,
                                         0.5F, 0.999F, 1.0F - 1e-7F, 1.0F};
  for (const float p : probabilities) {
    for (const float w : {0.0F, 1e-6F, 0.5F, 1.4142F}) {
      auto state = BeamState<T>::Blocked(ln_lambda);
      const CellRate<T> rate = MakeCellRate<T>(CellLambda(p, params, 1.0), ln_lambda);
      for (int i = 0; i < 50; ++i) Advance(state, rate, static_cast<T>(w));
      EXPECT_TRUE(std::isfinite(state.d1) && std::isfinite(state.b1) && std::isfinite(state.d0))
          << "p = " << p << " w = " << w;
      EXPECT_GE(state.d1, -1e-6) << "p = " << p << " w = " << w;
      EXPECT_NEAR(state.b0, 1.0, 1e-5);
    }
  }
}

TEST(BeamRecursion, FiniteAndNonNegativeDouble) {
  ExpectStableForAllProbabilities<double>(100 * std::log(2.0));
  ExpectStableForAllProbabilities<double>(std::log(9e100));
}
TEST(BeamRecursion, FiniteAndNonNegativeFloat) {
  ExpectStableForAllProbabilities<float>(100 * std::log(2.0));
  ExpectStableForAllProbabilities<float>(std::log(9e100));
}

TEST(BeamRecursion, OccupiedCellResetsToTheBlockedState) {
  const double ln_lambda = 100 * std::log(2.0);
  const MiParams params;
  auto state = BeamState<double>::Blocked(ln_lambda);
  Advance(state, MakeCellRate<double>(0.7, ln_lambda), 5.0);
  ASSERT_GT(state.d1, 1.0);
  Advance(state, MakeCellRate<double>(CellLambda(1.0F, params, 1.0), ln_lambda), 0.3);
  const auto blocked = BeamState<double>::Blocked(ln_lambda);
  EXPECT_NEAR(state.b0, blocked.b0, 1e-12);
  EXPECT_NEAR(state.d0, blocked.d0, 1e-12);
  EXPECT_NEAR(state.d1, blocked.d1, 1e-40);
}

TEST(BeamRecursion, FreeCellOnlyTranslates) {
  const double ln_lambda = 100 * std::log(2.0);
  auto state = BeamState<double>::Blocked(ln_lambda);
  Advance(state, MakeCellRate<double>(0.4, ln_lambda), 3.0);
  const auto before = state;
  Advance(state, MakeCellRate<double>(kMinRate, ln_lambda), 2.5);
  EXPECT_NEAR(state.b1, before.b1 + 2.5 * before.b0, 1e-12);
  EXPECT_NEAR(state.d1, before.d1 + 2.5 * before.d0, 1e-10);
  EXPECT_NEAR(state.d0, before.d0, 1e-20);
}

TEST(BeamRecursion, SplittingAPieceChangesNothing) {
  const double ln_lambda = 100 * std::log(2.0);
  for (const double lambda : {1e-6, 0.2, 0.69, 3.0, 40.0}) {
    const CellRate<double> rate = MakeCellRate<double>(lambda, ln_lambda);
    auto whole = BeamState<double>::Blocked(ln_lambda);
    Advance(whole, MakeCellRate<double>(0.5, ln_lambda), 4.0);
    auto split = whole;
    Advance(whole, rate, 1.3);
    Advance(split, rate, 0.4);
    Advance(split, rate, 0.9);
    EXPECT_NEAR(split.d1, whole.d1, 1e-11 * whole.d1) << lambda;
    EXPECT_NEAR(split.b1, whole.b1, 1e-11 * whole.b1) << lambda;
  }
}

}  // namespace
}  // namespace fcmi
