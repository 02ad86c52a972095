#include "fcmi/field_of_view.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "fcmi/number_text.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"
#include "fcmi/thread_pool.hpp"
#include "sweep.hpp"

namespace fcmi {

namespace {

using detail::AxisClassBuffers;

void ValidateOptions(const SurfaceOptions& options, const OccupancyGrid& grid) {
  ValidateInformationWeights(options.information_weights, grid.geometry());
  ValidateRaysPerCell(options.rays_per_cell);
}

int Wrap(int j, int beams) { return ((j % beams) + beams) % beams; }

std::vector<int> WindowBeams(const BeamWindow& window, int beams, int heading_index) {
  std::vector<int> list;
  list.reserve(static_cast<std::size_t>(window.count));
  for (int t = 0; t < window.count; ++t)
    list.push_back(Wrap(heading_index + window.first + t, beams));
  return list;
}

// Both axis classes' buffers, and the sweep of a list of beams into them.
class WindowSums {
 public:
  WindowSums(const OccupancyGrid& grid, const MiParams& params, const SurfaceOptions& options,
             ThreadPool& pool)
      : grid_(grid),
        params_(params),
        layout_{options.rays_per_cell, options.sample_rule},
        pool_(pool),
        x_major_(grid, params, true, pool, options.information_weights),
        y_major_(grid, params, false, pool, options.information_weights) {}

  // each_beam(n) runs after every beam group swept (a beam or pair in each axis class), n the
  // beams swept so far: progress reports and cancellation checks then come often, however
  // wide the window.
  void Add(std::span<const int> beams, float sign, const std::function<void(int)>& each_beam) {
    const auto weight = static_cast<float>(sign * kFullCircle / params_.beams);
    detail::SweepBeamsInBothClasses<float>(x_major_, y_major_, grid_.width(), grid_.height(),
                                           params_, layout_, beams, weight, pool_, each_beam);
  }

  // The current window sums, row-major.
  void Read(std::vector<float>& out) {
    std::fill(out.begin(), out.end(), 0.0F);
    x_major_.AddInto(out, pool_);
    y_major_.AddInto(out, pool_);
  }

 private:
  const OccupancyGrid& grid_;
  const MiParams& params_;
  detail::LayoutOptions layout_;
  ThreadPool& pool_;
  AxisClassBuffers<float> x_major_;
  AxisClassBuffers<float> y_major_;
};

// The beams of `list` outside the window at `heading_index`: O(list), as a best-heading sweep
// asks for every heading.
std::vector<int> OutsideWindow(const std::vector<int>& list, const BeamWindow& window, int beams,
                               int heading_index) {
  std::vector<int> out;
  for (const int j : list) {
    if (Wrap(j - heading_index - window.first, beams) >= window.count) out.push_back(j);
  }
  return out;
}

}  // namespace

BeamWindow FieldOfViewWindow(int beams, double fov) {
  if (beams <= 0) throw std::invalid_argument("beams must be positive");
  if (!(fov > 0.0) || fov > kFullCircle + kFieldOfViewTolerance) {
    throw std::invalid_argument("field of view must be in (0, 2 pi] radians, got " +
                                NumberText(fov));
  }
  if (IsFullCircle(fov)) return {0, beams};
  // Offsets t with -half <= t < half, in beams.
  const double dtheta = kFullCircle / beams;
  const double half = fov / 2.0 / dtheta;
  const double tolerance = kFieldOfViewTolerance / dtheta;
  // Offset 0 always lies inside, so the window is never empty, however narrow the view.
  const int first = std::min(0, static_cast<int>(std::ceil(-half - tolerance)));
  const int last = std::max(0, static_cast<int>(std::ceil(half - tolerance)) - 1);
  return {first, last - first + 1};
}

int NearestHeadingIndex(int beams, double heading) {
  if (beams <= 0) throw std::invalid_argument("beams must be positive");
  if (!std::isfinite(heading)) throw std::invalid_argument("heading must be finite");
  // Within one turn first: the heading in beam spacings could be past any int.
  const double turn = ReduceAngle(heading);
  // Halves round up, not away from zero: +pi and -pi are one direction, and pick one beam.
  return Wrap(static_cast<int>(std::floor(turn / (kFullCircle / beams) + 0.5)), beams);
}

double BestHeadingSurface::HeadingAt(int x, int y) const {
  return BeamHeading(heading_index[geometry.Index(x, y)], beams);
}

std::vector<float> BestHeadingSurface::WorldHeadings() const {
  std::vector<float> headings(heading_index.size());
  for (int y = 0; y < geometry.height; ++y) {
    for (int x = 0; x < geometry.width; ++x) {
      headings[geometry.Index(x, y)] = static_cast<float>(WorldHeading(geometry, HeadingAt(x, y)));
    }
  }
  return headings;
}

Surface<float> ComputeHeadingSurface(const OccupancyGrid& grid, const MiParams& params, double fov,
                                     int heading_index, const SurfaceOptions& options) {
  Validate(params);
  ValidateOptions(options, grid);
  const BeamWindow window = FieldOfViewWindow(params.beams, fov);
  std::optional<ThreadPool> own_pool;
  ThreadPool& pool = options.pool != nullptr ? *options.pool : own_pool.emplace(options.threads);
  WindowSums sums(grid, params, options, pool);
  // Any index names a heading: reduced first, so that the window's beams cannot overflow.
  const std::vector<int> beams =
      WindowBeams(window, params.beams, Wrap(heading_index, params.beams));
  sums.Add(beams, 1.0F, [&](int swept) {
    if (options.progress) {
      options.progress(std::min(1.0, swept / static_cast<double>(beams.size())));
    }
  });
  Surface<float> surface{grid.geometry(), std::vector<float>(grid.geometry().CellCount())};
  sums.Read(surface.mi);
  for (float& value : surface.mi) value = std::max(value, 0.0F);
  if (options.progress) options.progress(1.0);
  return surface;
}

BestHeadingSurface ComputeBestHeading(const OccupancyGrid& grid, const MiParams& params, double fov,
                                      int heading_step, const SurfaceOptions& options) {
  Validate(params);
  ValidateOptions(options, grid);
  if (heading_step < 1 || heading_step > params.beams) {
    throw std::invalid_argument("heading step must be in 1.." + std::to_string(params.beams) +
                                " beams, got " + std::to_string(heading_step));
  }
  const BeamWindow window = FieldOfViewWindow(params.beams, fov);
  std::optional<ThreadPool> own_pool;
  ThreadPool& pool = options.pool != nullptr ? *options.pool : own_pool.emplace(options.threads);
  WindowSums sums(grid, params, options, pool);
  const std::size_t cells = grid.geometry().CellCount();
  BestHeadingSurface best{grid.geometry(), params.beams,
                          std::vector<float>(cells, -std::numeric_limits<float>::infinity()),
                          std::vector<std::int32_t>(cells, 0)};
  std::vector<float> current(cells);
  std::vector<int> previous;
  int previous_heading = 0;
  const int headings = (params.beams + heading_step - 1) / heading_step;
  for (int k = 0; k < headings; ++k) {
    const int heading = k * heading_step;
    const std::vector<int> beams = WindowBeams(window, params.beams, heading);
    const double done = static_cast<double>(k) / headings;
    auto report = [&](int /*swept*/) {
      if (options.progress) options.progress(done);
    };
    sums.Add(k == 0 ? beams : OutsideWindow(beams, window, params.beams, previous_heading), 1.0F,
             report);
    sums.Add(OutsideWindow(previous, window, params.beams, heading), -1.0F, report);
    previous = beams;
    previous_heading = heading;
    sums.Read(current);
    for (std::size_t i = 0; i < cells; ++i) {
      if (current[i] > best.mi[i]) {
        best.mi[i] = current[i];
        best.heading_index[i] = heading;
      }
    }
    if (options.progress) options.progress(static_cast<double>(k + 1) / headings);
  }
  for (float& value : best.mi) value = std::max(value, 0.0F);
  return best;
}

}  // namespace fcmi
