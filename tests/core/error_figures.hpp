#pragma once

// Error figures of an estimate against a truth over sampled cells, as the accuracy targets
// define them.
#include <algorithm>
#include <cmath>
#include <vector>

namespace fcmi::testing {

struct ErrorFigures {
  double relative_l1;  // sum |estimate - truth| / sum truth
  double median;       // of |estimate - truth| / truth over cells above 10% of the maximum
  double p95;
};

inline ErrorFigures Figures(const std::vector<double>& estimate, const std::vector<double>& truth) {
  const double peak = *std::max_element(truth.begin(), truth.end());
  double error = 0.0;
  double total = 0.0;
  std::vector<double> relative;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    error += std::abs(estimate[i] - truth[i]);
    total += truth[i];
    if (truth[i] > 0.1 * peak) relative.push_back(std::abs(estimate[i] - truth[i]) / truth[i]);
  }
  std::sort(relative.begin(), relative.end());
  return {error / total, relative[relative.size() / 2],
          relative[static_cast<std::size_t>(0.95 * static_cast<double>(relative.size() - 1))]};
}

// Largest |estimate - truth| over cells, as a fraction of the truth's maximum.
template <typename A, typename B>
double MaxErrorOverMax(const std::vector<A>& estimate, const std::vector<B>& truth) {
  const double peak = *std::max_element(truth.begin(), truth.end());
  double worst = 0.0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    worst = std::max(worst, std::abs(static_cast<double>(estimate[i]) - truth[i]) / peak);
  }
  return worst;
}

}  // namespace fcmi::testing
