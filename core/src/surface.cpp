#include "fcmi/surface.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <new>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <string>

#include "fcmi/cell_rates.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"
#include "fcmi/thread_pool.hpp"
#include "sweep.hpp"

namespace fcmi {

namespace {

using detail::AxisClassBuffers;

// Largest grid whose two axis classes are swept side by side on several threads (each class
// then keeps to its own threads' caches; see SweepBeams). That holds both classes' buffers at
// once, 12 more bytes per cell in float. Larger grids sweep one class after the other: their
// angles have windows enough for the threads anyway, and both classes' buffers would outgrow
// the shared cache (two threads at 1000 x 1000 ran 5% faster one class at a time, while
// 100 x 100 and 250 x 250 ran 4-5% faster side by side and 500 x 500 alike).
constexpr std::size_t kSideBySideMaxCells = std::size_t{1} << 19;

template <typename T>
Surface<T> ComputeSurfaceImpl(const OccupancyGrid& grid, const MiParams& params,
                              const SurfaceOptions& options) {
  Validate(params);
  ValidateInformationWeights(options.information_weights, grid.geometry());
  ValidateRaysPerCell(options.rays_per_cell);
  std::optional<ThreadPool> own_pool;
  ThreadPool* pool = options.pool;
  if (pool == nullptr) pool = &own_pool.emplace(options.threads);

  Surface<T> surface{grid.geometry(), std::vector<T>(grid.geometry().CellCount(), T(0))};
  const std::vector<int> beams = detail::AllBeams(params.beams);
  const auto weight = static_cast<T>(kFullCircle / params.beams);
  const detail::LayoutOptions layout{options.rays_per_cell, options.sample_rule};
  int done = 0;
  const auto report = [&](int beams_swept) {
    if (options.progress) options.progress(static_cast<double>(done + beams_swept) / params.beams);
  };
  if (detail::SweepsClassesSideBySide(*pool) &&
      grid.geometry().CellCount() <= kSideBySideMaxCells) {
    AxisClassBuffers<T> x_major(grid, params, true, *pool, options.information_weights);
    AxisClassBuffers<T> y_major(grid, params, false, *pool, options.information_weights);
    detail::SweepBeamsInBothClasses(x_major, y_major, grid.width(), grid.height(), params, layout,
                                    beams, weight, *pool, report);
    x_major.AddInto(surface.mi, *pool);
    y_major.AddInto(surface.mi, *pool);
  } else {
    for (const bool x_major : {true, false}) {
      AxisClassBuffers<T> buffers(grid, params, x_major, *pool, options.information_weights);
      AxisClassBuffers<T>* const one[] = {&buffers};
      done += detail::SweepBeams<T>(one, grid.width(), grid.height(), params, layout, beams, weight,
                                    *pool, report);
      buffers.AddInto(surface.mi, *pool);
    }
  }
  for (T& value : surface.mi) value = std::max(value, T(0));
  return surface;
}

}  // namespace

void ValidateInformationWeights(std::span<const float> weights, const GridGeometry& geometry) {
  if (weights.empty()) return;
  if (weights.size() != geometry.CellCount()) {
    throw std::invalid_argument("information weights have " + std::to_string(weights.size()) +
                                " values, expected " + std::to_string(geometry.CellCount()));
  }
  for (const float w : weights) {
    if (!(w >= 0.0F && w <= 1.0F)) {
      throw std::invalid_argument("information weights must lie in [0, 1]");
    }
  }
}

Surface<float> ComputeSurface(const OccupancyGrid& grid, const MiParams& params,
                              const SurfaceOptions& options) {
  return ComputeSurfaceImpl<float>(grid, params, options);
}

Surface<double> ComputeSurfaceF64(const OccupancyGrid& grid, const MiParams& params,
                                  const SurfaceOptions& options) {
  return ComputeSurfaceImpl<double>(grid, params, options);
}

Surface<float> ToFloatSurface(const Surface<double>& surface) {
  return {surface.geometry, std::vector<float>(surface.mi.begin(), surface.mi.end())};
}

void ReleaseCachedMemory() { detail::ReleaseCachedBuffers(); }

const char* ActiveSimdTarget() { return detail::SweepTargetName(); }

bool LimitSimdTarget(std::string_view name) { return detail::LimitSweepTarget(name); }

}  // namespace fcmi
