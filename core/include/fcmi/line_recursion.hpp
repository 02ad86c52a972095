#pragma once

// The moment recursion of the paper (Corollaries 1-4, Algorithm 1 lines 8-22) for dimensions
// n = 1 .. 5: alpha_k ~ E[R^k I(R)] and beta_k ~ E[R^k] for k = 0 .. n-1, walked from the far
// end of a line back to its start. It is the readable form of the algebra; the engine runs the
// equivalent delta form (beam_recursion.hpp) for n = 2.

#include <array>
#include <cmath>

#include "fcmi/beam_recursion.hpp"

namespace fcmi {

template <int N>
class LineMoments {
  static_assert(N >= 1 && N <= 5, "dimension 1..5");

 public:
  // The state behind the line: occupied space at rate Lambda (Algorithm 1 lines 8-11).
  explicit LineMoments(double ln_lambda) : ln_lambda_(ln_lambda) {
    double factorial = 1.0;  // k!
    for (int k = 0; k < N; ++k) {
      if (k > 0) factorial *= k;
      const double scale = std::exp(-k * ln_lambda);
      alpha_[k] = scale * ((k + 1) * factorial - factorial * ln_lambda);
      beta_[k] = scale * factorial;
    }
  }

  // Crosses a piece of length w with rate lambda (> 0, already clipped to Lambda). Finite for
  // every ln Lambda that Validate accepts.
  void Cross(double lambda, double w) {
    const double s = lambda * w;
    const double q = std::exp(-s);
    const auto gamma = IncompleteGammas(s);  // gamma[k] = gamma(k, s), k = 1 .. N+1
    const double log_lambda = std::log(lambda);
    for (int k = N - 1; k >= 0; --k) {
      double a = 0.0;
      double b = 0.0;
      for (int i = 0; i <= k; ++i) {
        const double wp = Binomial(k, i) * std::pow(w, k - i);
        a += wp * (alpha_[i] + s * beta_[i]);
        b += wp * beta_[i];
      }
      const double inv_pow = std::pow(lambda, -k);
      alpha_[k] = Attenuated(q, a) + inv_pow * (gamma[k + 2] - gamma[k + 1] * log_lambda);
      beta_[k] = Attenuated(q, b) + inv_pow * gamma[k + 1];
    }
  }

  [[nodiscard]] double alpha(int k) const { return alpha_[k]; }
  [[nodiscard]] double beta(int k) const { return beta_[k]; }
  // Mutual information density of the beam (Algorithm 1 lines 23-24, before d theta).
  [[nodiscard]] double Information() const {
    return alpha_[N - 1] - (1.0 - ln_lambda_) * beta_[N - 1];
  }

 private:
  static double Binomial(int n, int k) {
    double r = 1.0;
    for (int i = 1; i <= k; ++i) r = r * (n - k + i) / i;
    return r;
  }

  // q x, where an opaque piece (q = 0) hides x even when x overflowed: at rate Lambda, powers
  // of s pass the double range for ln Lambda above about 355 / k.
  static double Attenuated(double q, double x) { return q == 0.0 ? 0.0 : q * x; }

  // gamma(k, s) for k = 1 .. N+1, upward from a series where the closed form cancels.
  static std::array<double, N + 2> IncompleteGammas(double s) {
    std::array<double, N + 2> g{};
    const double q = std::exp(-s);
    if (s < 1.0) {
      // gamma(N+1, s) = N! e^-s sum_{i>N} s^i / i!, then gamma(k) = (gamma(k+1) + s^k e^-s) / k.
      double term = 1.0;
      for (int i = 1; i <= N + 1; ++i) term *= s / i;  // s^(N+1) / (N+1)!
      double sum = 0.0;
      for (int i = N + 1; i < N + 40 && term > 1e-18 * sum; ++i) {
        sum += term;
        term *= s / (i + 1);
      }
      double factorial = 1.0;
      for (int i = 2; i <= N; ++i) factorial *= i;
      g[N + 1] = factorial * q * sum;
      for (int k = N; k >= 1; --k) g[k] = (g[k + 1] + std::pow(s, k) * q) / k;
      return g;
    }
    // gamma(k+1, s) = k gamma(k, s) - s^k e^-s, from gamma(1, s) = 1 - e^-s.
    g[1] = 1.0 - q;
    for (int k = 1; k <= N; ++k) g[k + 1] = k * g[k] - Attenuated(q, std::pow(s, k));
    return g;
  }

  double ln_lambda_;
  std::array<double, N> alpha_{};
  std::array<double, N> beta_{};
};

}  // namespace fcmi
