#include "fcmi/reference_fcmi.hpp"

#include <cmath>

#include "fcmi/beam_recursion.hpp"
#include "fcmi/cell_rates.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"

namespace fcmi {

namespace {

// Moments of the 2D case (n = 2): k = 0 and 1.
struct Moments {
  double alpha[2];
  double beta[2];
};

Moments InitialMoments(double ln_lambda) {
  // alpha_k = Lambda^-k ((k+1)! - k! ln Lambda), beta_k = Lambda^-k k!
  const double inv = std::exp(-ln_lambda);
  return {{1.0 - ln_lambda, inv * (2.0 - ln_lambda)}, {1.0, inv}};
}

// Lines 17-22 of Algorithm 1.
void UpdateMoments(Moments& m, double lambda, double w) {
  const double s = lambda * w;
  const LowerGammas<double> g = ComputeLowerGammas(s);
  const double gamma[4] = {0.0, g.g1, g.g2, g.g3};  // gamma[k + 1] = gamma(k + 1, s)
  const double log_lambda = std::log(lambda);
  const double binomial[2][2] = {{1, 0}, {1, 1}};
  for (int k = 1; k >= 0; --k) {
    double a = 0.0;
    double b = 0.0;
    for (int i = 0; i <= k; ++i) {
      const double wp = std::pow(w, k - i) * binomial[k][i];
      a += wp * (m.alpha[i] + s * m.beta[i]);
      b += wp * m.beta[i];
    }
    const double inv_pow = std::pow(lambda, -k);
    m.alpha[k] = g.q * a + inv_pow * (gamma[k + 2] - gamma[k + 1] * log_lambda);
    m.beta[k] = g.q * b + inv_pow * gamma[k + 1];
  }
}

}  // namespace

Surface<double> ComputeSurfaceReference(const OccupancyGrid& grid, const MiParams& params) {
  Validate(params);
  const GridGeometry& geometry = grid.geometry();
  const std::vector<CellRate<double>> rates = ComputeCellRates<double>(grid, params);
  std::vector<double> lambda(rates.size());
  for (std::size_t i = 0; i < rates.size(); ++i) {
    lambda[i] = CellLambda(grid.cells()[i], params, geometry.resolution);
  }
  Surface<double> surface{geometry, std::vector<double>(geometry.CellCount(), 0.0)};
  const double dtheta = kFullCircle / params.beams;
  for (int j = 0; j < params.beams; ++j) {
    const AngleLayout layout = BuildAngleLayout(grid.width(), grid.height(), dtheta * j, 1);
    const PhaseLayout& phase = layout.phases.front();
    auto cell_index = [&](int major, int minor) {
      return layout.x_major ? geometry.Index(major, minor) : geometry.Index(minor, major);
    };
    for (int k = phase.ray_begin; k < phase.ray_end; ++k) {
      Moments m = InitialMoments(params.ln_lambda);
      for (const LayoutStep& step : phase.steps) {
        for (int p = 0; p < step.piece_count; ++p) {
          const int row = k + step.pieces[p].row;
          const bool inside = row >= 0 && row < layout.minor_size;
          if (!inside) {
            m = InitialMoments(params.ln_lambda);
            continue;
          }
          UpdateMoments(m, lambda[cell_index(step.major, row)], step.pieces[p].width);
          const bool leaves_sampled_cell =
              row == k + step.sample_row &&
              (p + 1 == step.piece_count || step.pieces[p + 1].row != step.pieces[p].row);
          if (leaves_sampled_cell) {
            // Lines 23-24.
            surface.mi[cell_index(step.major, row)] +=
                (m.alpha[1] - (1.0 - params.ln_lambda) * m.beta[1]) * dtheta;
          }
        }
      }
    }
  }
  for (double& v : surface.mi) v = std::max(v, 0.0);
  return surface;
}

}  // namespace fcmi
