// The moment recursion against direct numerical integration of Theorems 1-2 on random lines.
#include "fcmi/line_recursion.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "fcmi/beam_recursion.hpp"
#include "fcmi/cell_rates.hpp"

namespace fcmi {
namespace {

struct Line {
  std::vector<double> lambda;  // per cell
  std::vector<double> width;
};

Line RandomLine(std::mt19937_64& rng, int cells) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Line line;
  for (int i = 0; i < cells; ++i) {
    const double u = unit(rng);
    // Mostly partly known cells, some nearly free, a few nearly opaque.
    const double lambda = u < 0.1 ? 1e-9 : (u < 0.95 ? 3.0 * unit(rng) : 8.0 + 12.0 * unit(rng));
    line.lambda.push_back(lambda);
    line.width.push_back(0.2 + 1.2 * unit(rng));
  }
  return line;
}

// Gauss-Legendre nodes and weights on [-1, 1], by Newton iteration on P_n.
struct Quadrature {
  std::vector<double> x, w;
  explicit Quadrature(int n) {
    for (int i = 0; i < n; ++i) {
      double z = std::cos(M_PI * (i + 0.75) / (n + 0.5));
      double dp = 0.0;
      for (int it = 0; it < 100; ++it) {
        double p0 = 1.0, p1 = z;
        for (int k = 2; k <= n; ++k) {
          const double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = n * (z * p1 - p0) / (z * z - 1.0);
        const double dz = p1 / dp;
        z -= dz;
        if (std::abs(dz) < 1e-16) break;
      }
      x.push_back(z);
      w.push_back(2.0 / ((1.0 - z * z) * dp * dp));
    }
  }
  template <typename F>
  double Integrate(double a, double b, int pieces, F f) const {
    double sum = 0.0;
    const double h = (b - a) / pieces;
    for (int p = 0; p < pieces; ++p) {
      const double mid = a + (p + 0.5) * h;
      for (std::size_t i = 0; i < x.size(); ++i) sum += w[i] * f(mid + 0.5 * h * x[i]);
    }
    return sum * 0.5 * h;
  }
};

struct Moments {
  double alpha;  // -int f r^k ln f dr
  double beta;   // int f r^k dr
};

// f(r) = lambda(r) exp(-int_0^r lambda) on the line, then rate Lambda behind its end
// (Theorem 2). The mass that passes the last cell is integrated in v = Lambda (r - L).
Moments Integrate(const Line& line, int k, double ln_lambda, bool include_tail = true) {
  const Quadrature gl(12);
  double start = 0.0;
  double log_mass = 0.0;  // ln P(the beam reaches this cell)
  Moments m{0.0, 0.0};
  for (std::size_t i = 0; i < line.lambda.size(); ++i) {
    const double lambda = line.lambda[i];
    const double end = start + line.width[i];
    const int pieces = 8 + static_cast<int>(4.0 * lambda * line.width[i]);
    m.beta += gl.Integrate(start, end, pieces, [&](double r) {
      return lambda * std::exp(log_mass - lambda * (r - start)) * std::pow(r, k);
    });
    m.alpha += gl.Integrate(start, end, pieces, [&](double r) {
      const double log_f = std::log(lambda) + log_mass - lambda * (r - start);
      return -std::exp(log_f) * std::pow(r, k) * log_f;
    });
    log_mass -= lambda * line.width[i];
    start = end;
  }
  if (!include_tail) return m;
  const double length = start;
  const double inv_lambda = std::exp(-ln_lambda);
  const double mass = std::exp(log_mass);
  m.beta += gl.Integrate(0.0, 60.0, 60, [&](double v) {
    return mass * std::exp(-v) * std::pow(length + v * inv_lambda, k);
  });
  m.alpha += gl.Integrate(0.0, 60.0, 60, [&](double v) {
    const double log_f = ln_lambda + log_mass - v;
    return -mass * std::exp(-v) * std::pow(length + v * inv_lambda, k) * log_f;
  });
  return m;
}

template <int N>
LineMoments<N> Walk(const Line& line, double ln_lambda) {
  LineMoments<N> moments(ln_lambda);
  for (std::size_t i = line.lambda.size(); i-- > 0;) moments.Cross(line.lambda[i], line.width[i]);
  return moments;
}

template <int N>
void ExpectAgreesWithIntegration(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const double ln_lambda = 100.0 * std::log(2.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Line line = RandomLine(rng, 100);
    const LineMoments<N> moments = Walk<N>(line, ln_lambda);
    const Moments exact = Integrate(line, N - 1, ln_lambda);
    const double mi = exact.alpha - (1.0 - ln_lambda) * exact.beta;
    EXPECT_NEAR(moments.beta(N - 1), exact.beta, 1e-6 * std::abs(exact.beta)) << "trial " << trial;
    EXPECT_NEAR(moments.alpha(N - 1), exact.alpha, 1e-6 * std::abs(exact.alpha))
        << "trial " << trial;
    EXPECT_NEAR(moments.Information(), mi, 1e-6 * std::abs(mi)) << "trial " << trial;
    EXPECT_GT(mi, 0.0);
  }
}

TEST(LineRecursion, OneDimensionMatchesIntegration) { ExpectAgreesWithIntegration<1>(11); }
TEST(LineRecursion, TwoDimensionsMatchIntegration) { ExpectAgreesWithIntegration<2>(12); }
TEST(LineRecursion, ThreeDimensionsMatchIntegration) { ExpectAgreesWithIntegration<3>(13); }

TEST(LineRecursion, OmittingThePassingMassWouldFail) {
  // On a transparent line a third of the mass passes the last cell; an integration that
  // forgets it is far outside the tolerance, so the tests above can fail.
  std::mt19937_64 rng(5);
  Line line = RandomLine(rng, 100);
  for (double& l : line.lambda) l = 0.01;
  const double ln_lambda = 100.0 * std::log(2.0);
  const LineMoments<2> walked = Walk<2>(line, ln_lambda);
  const Moments with_tail = Integrate(line, 1, ln_lambda, true);
  const Moments without_tail = Integrate(line, 1, ln_lambda, false);
  EXPECT_NEAR(walked.beta(1), with_tail.beta, 1e-6 * with_tail.beta);
  EXPECT_GT(std::abs(walked.beta(1) - without_tail.beta), 0.1 * with_tail.beta);
}

// Opaque cells at rate Lambda, for every ln Lambda the parameters allow: powers of s beyond
// the double range must not turn into inf * 0.
template <int N>
void ExpectFiniteAtLargeLambda() {
  std::mt19937_64 rng(30 + N);
  for (const double ln_lambda : {232.46, 360.0, 700.0}) {
    Line line = RandomLine(rng, 60);
    for (std::size_t i = 0; i < line.lambda.size(); i += 9) line.lambda[i] = std::exp(ln_lambda);
    const LineMoments<N> moments = Walk<N>(line, ln_lambda);
    EXPECT_TRUE(std::isfinite(moments.Information())) << "N " << N << ", ln Lambda " << ln_lambda;
    for (int k = 0; k < N; ++k) {
      EXPECT_TRUE(std::isfinite(moments.alpha(k)) && std::isfinite(moments.beta(k)))
          << "N " << N << ", ln Lambda " << ln_lambda << ", k " << k;
    }
    if constexpr (N == 2) {
      auto state = BeamState<double>::Blocked(ln_lambda);
      for (std::size_t i = line.lambda.size(); i-- > 0;) {
        Advance(state, MakeCellRate<double>(line.lambda[i], ln_lambda), line.width[i]);
      }
      EXPECT_NEAR(moments.Information(), state.d1, 1e-9 * std::abs(state.d1)) << ln_lambda;
    }
  }
}

TEST(LineRecursion, OpaqueCellsStayFiniteForEveryAllowedLambda) {
  ExpectFiniteAtLargeLambda<1>();
  ExpectFiniteAtLargeLambda<2>();
  ExpectFiniteAtLargeLambda<3>();
  ExpectFiniteAtLargeLambda<4>();
  ExpectFiniteAtLargeLambda<5>();
}

TEST(LineRecursion, DeltaFormMatchesMomentForm) {
  std::mt19937_64 rng(21);
  for (const double ln_lambda : {100.0 * std::log(2.0), std::log(9e100), 10.0}) {
    for (int trial = 0; trial < 20; ++trial) {
      const Line line = RandomLine(rng, 100);
      const LineMoments<2> moments = Walk<2>(line, ln_lambda);
      auto state = BeamState<double>::Blocked(ln_lambda);
      for (std::size_t i = line.lambda.size(); i-- > 0;) {
        Advance(state, MakeCellRate<double>(line.lambda[i], ln_lambda), line.width[i]);
      }
      EXPECT_NEAR(state.d1, moments.Information(), 1e-9 * std::abs(moments.Information()));
      EXPECT_NEAR(state.b1, moments.beta(1), 1e-9 * moments.beta(1));
      EXPECT_NEAR(state.b0, 1.0, 1e-12);
    }
  }
}

}  // namespace
}  // namespace fcmi
