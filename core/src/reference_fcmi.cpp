#include "fcmi/reference_fcmi.hpp"

#include <algorithm>

#include "fcmi/cell_rates.hpp"
#include "fcmi/line_recursion.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"

namespace fcmi {

namespace {

// One ray of one phase, walked with the moment recursion, adding its samples to the surface.
void WalkRay(const PhaseLayout& phase, const AngleLayout& layout, int ray,
             const std::vector<double>& lambda, const GridGeometry& geometry, double ln_lambda,
             double dtheta, std::vector<double>& mi) {
  auto index = [&](int major, int minor) {
    return layout.x_major ? geometry.Index(major, minor) : geometry.Index(minor, major);
  };
  LineMoments<2> moments(ln_lambda);
  for (const LayoutStep& step : phase.steps) {
    for (int p = 0; p < step.piece_count; ++p) {
      const int row = ray + step.pieces[p].row;
      if (row < 0 || row >= layout.minor_size) {
        moments = LineMoments<2>(ln_lambda);  // outside the map is occupied
      } else {
        moments.Cross(lambda[index(step.major, row)], step.pieces[p].width);
      }
      const int sample_row = ray + step.sample_row;
      if (p == step.sample_after && sample_row >= 0 && sample_row < layout.minor_size) {
        mi[index(step.major, sample_row)] += moments.Information() * dtheta * step.sample_weight;
      }
    }
  }
}

}  // namespace

Surface<double> ComputeSurfaceReference(const OccupancyGrid& grid, const MiParams& params,
                                        int rays_per_cell) {
  Validate(params);
  const GridGeometry& geometry = grid.geometry();
  std::vector<double> lambda(geometry.CellCount());
  for (std::size_t i = 0; i < lambda.size(); ++i) {
    lambda[i] = CellLambda(grid.cells()[i], params, geometry.resolution);
  }
  Surface<double> surface{geometry, std::vector<double>(geometry.CellCount(), 0.0)};
  const double dtheta = kFullCircle / params.beams;
  for (int j = 0; j < params.beams; ++j) {
    const AngleLayout layout =
        BuildBeamLayout(grid.width(), grid.height(), j, params.beams, rays_per_cell);
    for (const PhaseLayout& phase : layout.phases) {
      for (int k = phase.ray_begin; k < phase.ray_end; ++k) {
        WalkRay(phase, layout, k, lambda, geometry, params.ln_lambda, dtheta, surface.mi);
      }
    }
  }
  for (double& v : surface.mi) v = std::max(v, 0.0);
  return surface;
}

}  // namespace fcmi
