#include "fcmi/surface.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <new>
#include <numeric>
#include <optional>
#include <stdexcept>

#include "fcmi/cell_rates.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"
#include "fcmi/thread_pool.hpp"
#include "surface_kernel.hpp"

namespace fcmi {

namespace {

using detail::kLinePad;
using detail::kRayChunk;

// Rates and the running sum of one axis class (x-major or y-major angles), line by line.
// A zero-initialised array backed by transparent huge pages where the kernel allows: the
// sweep reads one short run per major line, so 4 KiB pages would cost a TLB miss per run.
template <typename T>
class LargeBuffer {
 public:
  explicit LargeBuffer(std::size_t size, T fill) {
    constexpr std::size_t kHugePage = std::size_t{2} << 20;
    constexpr std::size_t kCacheLine = 64;
    // Small maps fit the TLB anyway: do not round them up to a whole huge page.
    const bool huge = size * sizeof(T) >= kHugePage;
    const std::size_t align = huge ? kHugePage : kCacheLine;
    const std::size_t bytes = (size * sizeof(T) + align - 1) / align * align;
    data_.reset(static_cast<T*>(std::aligned_alloc(align, bytes)));
    if (!data_) throw std::bad_alloc();
    if (huge) madvise(data_.get(), bytes, MADV_HUGEPAGE);
    std::fill(data_.get(), data_.get() + size, fill);
  }
  [[nodiscard]] T* data() { return data_.get(); }
  [[nodiscard]] const T* data() const { return data_.get(); }
  T& operator[](std::size_t i) { return data_.get()[i]; }
  const T& operator[](std::size_t i) const { return data_.get()[i]; }

 private:
  struct Free {
    void operator()(T* p) const { std::free(p); }
  };
  std::unique_ptr<T, Free> data_;
};

template <typename T>
class AxisClassBuffers {
 public:
  AxisClassBuffers(const OccupancyGrid& grid, const MiParams& params, bool x_major,
                   ThreadPool& pool)
      : x_major_(x_major),
        major_size_(x_major ? grid.width() : grid.height()),
        minor_size_(x_major ? grid.height() : grid.width()),
        stride_(minor_size_ + 2 * kLinePad),
        lambda_(Size(), Blocked(params).lambda),
        g_(Size(), Blocked(params).g),
        out_(Size(), T(0)) {
    pool.ParallelFor(static_cast<std::size_t>(major_size_),
                     [&](std::size_t major) { FillLine(grid, params, static_cast<int>(major)); });
  }

  [[nodiscard]] detail::RateLines<T> Rates() const {
    return {lambda_.data() + kLinePad, g_.data() + kLinePad, stride_};
  }
  [[nodiscard]] T* Out() { return out_.data() + kLinePad; }
  // Adds to the output at (major, minor); minor may lie in the padding.
  void AddSample(int major, int minor, T value) {
    out_[static_cast<std::size_t>(static_cast<std::ptrdiff_t>(major) * stride_ + kLinePad +
                                  minor)] += value;
  }

  void AddInto(std::vector<T>& surface, int width, int height) const {
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        surface[static_cast<std::size_t>(y) * width + x] += out_[Offset(x, y)];
      }
    }
  }

 private:
  // One major line of rates. Real maps hold long runs of equal values, so the last rate is
  // reused rather than recomputed (two logarithms per cell).
  void FillLine(const OccupancyGrid& grid, const MiParams& params, int major) {
    const double resolution = grid.geometry().resolution;
    float last_value = 0.0F;
    CellRate<T> last_rate{};
    bool have_last = false;
    const std::size_t line = static_cast<std::size_t>(major) * stride_ + kLinePad;
    for (int minor = 0; minor < minor_size_; ++minor) {
      const float value = x_major_ ? grid.at(major, minor) : grid.at(minor, major);
      if (!have_last || value != last_value) {
        last_rate = MakeCellRate<T>(CellLambda(value, params, resolution), params.ln_lambda);
        last_value = value;
        have_last = true;
      }
      lambda_[line + minor] = last_rate.lambda;
      g_[line + minor] = last_rate.g;
    }
  }

  [[nodiscard]] std::size_t Size() const {
    return static_cast<std::size_t>(major_size_) * static_cast<std::size_t>(stride_);
  }
  static CellRate<T> Blocked(const MiParams& params) {
    return MakeCellRate<T>(std::exp(params.ln_lambda), params.ln_lambda);
  }
  [[nodiscard]] std::size_t Offset(int x, int y) const {
    const int major = x_major_ ? x : y;
    const int minor = x_major_ ? y : x;
    return static_cast<std::size_t>(major) * stride_ + kLinePad + minor;
  }

  bool x_major_;
  int major_size_;
  int minor_size_;
  std::ptrdiff_t stride_;
  LargeBuffer<T> lambda_;
  LargeBuffer<T> g_;
  LargeBuffer<T> out_;
};

// Beams theta and theta + pi run along the same lines in opposite directions, so one work
// item sweeps both: the rates of its rays are then read from cache the second time.
std::vector<std::vector<int>> BeamGroups(int beams, bool x_major) {
  std::vector<std::vector<int>> groups;
  const double dtheta = kFullCircle / beams;
  const bool paired = beams % 2 == 0;
  const int count = paired ? beams / 2 : beams;
  for (int j = 0; j < count; ++j) {
    if (IsXMajor(dtheta * j) != x_major) continue;
    groups.push_back(paired ? std::vector<int>{j, j + beams / 2} : std::vector<int>{j});
  }
  return groups;
}

// Rays per work item, from the geometry alone (never the thread count, so that results do not
// depend on it). Long column runs amortise the per-column work, which measured faster than
// small cache-sized chunks; eight chunks per angle still share out over a few threads.
int ChunkRays(int rays) { return std::clamp(rays / 8 / 16 * 16, 32, kRayChunk); }

template <typename T>
void SweepGroup(const std::vector<AngleLayout>& layouts, AxisClassBuffers<T>& buffers, T weight,
                T blocked_b1, ThreadPool& pool) {
  int first = layouts[0].phases[0].ray_begin;
  int last = layouts[0].phases[0].ray_end;
  for (const PhaseLayout& phase : layouts[0].phases) {
    first = std::min(first, phase.ray_begin);
    last = std::max(last, phase.ray_end);
  }
  const int chunk_rays = ChunkRays(last - first);
  const int chunks = (last - first + chunk_rays - 1) / chunk_rays;
  // The last ray of a chunk may sample one row past the chunk's rows (in phases above the
  // first); the kernel sets that sample aside, and it is added after the loop, chunk by chunk,
  // so that no two items write one cell and each cell's sum runs in a fixed order.
  const std::size_t steps = layouts[0].phases[0].steps.size();
  std::vector<T> spill(static_cast<std::size_t>(chunks) * layouts.size() * steps, T(0));
  // Middle chunks cross the most columns: hand them out first so that the short ones at the
  // ends fill in behind them.
  std::vector<int> order(static_cast<std::size_t>(chunks));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return std::abs(2 * a + 1 - chunks) < std::abs(2 * b + 1 - chunks);
  });
  pool.ParallelFor(order.size(), [&](std::size_t item) {
    const int chunk = order[item];
    detail::SweepTask<T> task;
    task.rates = buffers.Rates();
    task.out = buffers.Out();
    task.weight = weight;
    task.blocked_b1 = blocked_b1;
    task.ray_first = first + chunk * chunk_rays;
    task.ray_last = task.ray_first + chunk_rays;
    for (std::size_t l = 0; l < layouts.size(); ++l) {
      task.minor_size = layouts[l].minor_size;
      task.phases = layouts[l].phases.data();
      task.phase_count = static_cast<int>(layouts[l].phases.size());
      task.spill = spill.data() + (static_cast<std::size_t>(chunk) * layouts.size() + l) * steps;
      detail::SweepRays(task);
    }
  });
  for (int chunk = 0; chunk < chunks; ++chunk) {
    const int next_first = first + (chunk + 1) * chunk_rays;
    for (std::size_t l = 0; l < layouts.size(); ++l) {
      const T* set_aside =
          spill.data() + (static_cast<std::size_t>(chunk) * layouts.size() + l) * steps;
      const std::vector<LayoutStep>& lead = layouts[l].phases[0].steps;
      for (std::size_t st = 0; st < steps; ++st) {
        if (set_aside[st] == T(0)) continue;
        buffers.AddSample(lead[st].major, next_first + lead[st].sample_row, set_aside[st]);
      }
    }
  }
}

template <typename T>
Surface<T> ComputeSurfaceImpl(const OccupancyGrid& grid, const MiParams& params,
                              const SurfaceOptions& options) {
  Validate(params);
  if (options.rays_per_cell < 1 || options.rays_per_cell > 8) {
    throw std::invalid_argument("rays_per_cell must be in 1..8");
  }
  std::optional<ThreadPool> own_pool;
  ThreadPool* pool = options.pool;
  if (pool == nullptr) pool = &own_pool.emplace(options.threads);

  const int width = grid.width();
  const int height = grid.height();
  Surface<T> surface{grid.geometry(), std::vector<T>(grid.geometry().CellCount(), T(0))};
  const double dtheta = kFullCircle / params.beams;
  const T weight = static_cast<T>(dtheta);
  const T blocked_b1 = BeamState<T>::Blocked(params.ln_lambda).b1;
  int done = 0;
  for (const bool x_major : {true, false}) {
    AxisClassBuffers<T> buffers(grid, params, x_major, *pool);
    for (const std::vector<int>& group : BeamGroups(params.beams, x_major)) {
      std::vector<AngleLayout> layouts;
      layouts.reserve(group.size());
      for (const int j : group) {
        layouts.push_back(BuildAngleLayout(width, height, dtheta * j, options.rays_per_cell,
                                           options.sample_rule, x_major));
      }
      SweepGroup(layouts, buffers, weight, blocked_b1, *pool);
      done += static_cast<int>(group.size());
      if (options.progress) options.progress(static_cast<double>(done) / params.beams);
    }
    buffers.AddInto(surface.mi, width, height);
  }
  for (T& value : surface.mi) value = std::max(value, T(0));
  return surface;
}

}  // namespace

Surface<float> ComputeSurface(const OccupancyGrid& grid, const MiParams& params,
                              const SurfaceOptions& options) {
  return ComputeSurfaceImpl<float>(grid, params, options);
}

Surface<double> ComputeSurfaceF64(const OccupancyGrid& grid, const MiParams& params,
                                  const SurfaceOptions& options) {
  return ComputeSurfaceImpl<double>(grid, params, options);
}

const char* ActiveSimdTarget() { return detail::SweepTargetName(); }

bool LimitSimdTarget(std::string_view name) { return detail::LimitSweepTarget(name); }

}  // namespace fcmi
