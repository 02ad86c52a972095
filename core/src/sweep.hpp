#pragma once

// The machinery shared by the full, incremental and field-of-view passes: per-cell rates laid
// out line by line for one axis class, and sweeps of blocks of rays over ranges of steps.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "fcmi/beam_recursion.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"
#include "fcmi/ray_layout.hpp"
#include "rate_kernel.hpp"
#include "surface_kernel.hpp"

namespace fcmi {
class ThreadPool;
}

namespace fcmi::detail {

// A filled array backed by transparent huge pages where the kernel allows: the sweep reads
// one short run per major line, so 4 KiB pages would cost a TLB miss per run. Its memory goes
// back to a small process-wide cache when it is destroyed (see ReleaseCachedMemory): the next
// surface of the same size reuses it instead of faulting in fresh pages.
template <typename T>
class LargeBuffer {
 public:
  // `capacity` (elements, at least `size`) lets buffers of different sizes share blocks.
  LargeBuffer(std::size_t size, T fill, std::size_t capacity = 0);
  // Contents undefined: for owners that write every element before reading any.
  static LargeBuffer Unfilled(std::size_t size, std::size_t capacity);
  LargeBuffer(const LargeBuffer& other);
  LargeBuffer& operator=(const LargeBuffer&) = delete;
  LargeBuffer(LargeBuffer&&) noexcept = default;
  LargeBuffer& operator=(LargeBuffer&&) noexcept = default;
  [[nodiscard]] T* data() { return data_.get(); }
  [[nodiscard]] const T* data() const { return data_.get(); }
  T& operator[](std::size_t i) { return data_.get()[i]; }
  const T& operator[](std::size_t i) const { return data_.get()[i]; }

 private:
  struct Free {
    std::size_t bytes = 0;
    void operator()(T* p) const;
  };
  LargeBuffer() = default;
  void Allocate(std::size_t size, std::size_t capacity);
  std::size_t size_ = 0;
  std::size_t capacity_ = 0;
  std::unique_ptr<T, Free> data_;
};

// Rates and the running sum of one axis class (x-major or y-major angles), line by line, with
// kLinePad blocked cells before and after each line.
template <typename T>
class AxisClassBuffers {
 public:
  // `weights`: empty, or one information weight per cell, row-major (see RateLines).
  AxisClassBuffers(const OccupancyGrid& grid, const MiParams& params, bool x_major,
                   ThreadPool& pool, std::span<const float> weights = {});

  [[nodiscard]] bool x_major() const { return x_major_; }
  [[nodiscard]] RateLines<T> Rates() const {
    return {lambda_.data() + kLinePad, g_.data() + kLinePad, stride_,
            weight_ ? weight_->data() + kLinePad : nullptr, shortcut_cells_.data()};
  }
  [[nodiscard]] T* Out() { return out_.data() + kLinePad; }
  // Adds to the output at (major, minor); minor may lie in the padding.
  void AddSample(int major, int minor, T value) { out_[Offset(major, minor)] += value; }
  [[nodiscard]] T OutAt(int x, int y) const { return out_[CellOffset(x, y)]; }
  // surface (row-major) += the output, rows spread over the pool.
  void AddInto(std::span<T> surface, ThreadPool& pool) const;
  void ClearOut(ThreadPool& pool);
  // Rewrites the rates of cell (x, y) from its occupancy.
  void SetRate(int x, int y, float occupancy);
  // Sets the information weight of cell (x, y), enabling weights (all 1) on first use.
  void SetWeight(int x, int y, float weight);
  // The rate lambda of cell (x, y), per cell length.
  [[nodiscard]] T LambdaAt(int x, int y) const { return lambda_[CellOffset(x, y)]; }

 private:
  void FillLine(const OccupancyGrid& grid, int major);
  [[nodiscard]] std::size_t Size() const {
    return static_cast<std::size_t>(major_size_) * static_cast<std::size_t>(stride_);
  }
  // The larger Size() of the two axis classes: the buffers of both take blocks of this size,
  // so one class's memory serves the other's next.
  [[nodiscard]] std::size_t Capacity() const {
    const auto w = static_cast<std::size_t>(width_);
    const auto h = static_cast<std::size_t>(height_);
    const std::size_t pad = std::size_t{2} * kLinePad;
    return std::max(w * (h + pad), h * (w + pad));
  }
  [[nodiscard]] std::size_t Offset(int major, int minor) const {
    return static_cast<std::size_t>(static_cast<std::ptrdiff_t>(major) * stride_ + kLinePad +
                                    minor);
  }
  [[nodiscard]] std::size_t CellOffset(int x, int y) const {
    return x_major_ ? Offset(x, y) : Offset(y, x);
  }

  RateConstants rate_constants_;
  bool x_major_;
  int width_;
  int height_;
  int major_size_;
  int minor_size_;
  std::ptrdiff_t stride_;
  CellRate<T> blocked_;  // the rates of the padding
  LargeBuffer<T> lambda_;
  LargeBuffer<T> g_;
  LargeBuffer<T> out_;
  std::optional<LargeBuffer<T>> weight_;
  std::vector<std::int32_t> shortcut_cells_;  // per major line, see RateLines
};

// One work item: rays [ray_first, ray_last) of an angle group over steps [step_begin,
// step_end). Rays start blocked at step_begin. ray_last - ray_first is a multiple of 16 and
// at most kRayChunk.
struct SweepWindow {
  int ray_first = 0;
  int ray_last = 0;
  int step_begin = 0;
  int step_end = 0;
};

struct StepRange {
  int begin = 0;
  int end = 0;
};

// The steps of the window's range at which some ray of the window crosses the grid in some
// phase: one run, as a ray's rows move one way along the walk. Outside it the window's rays
// stay blocked and sample nothing. Empty (begin == end) when there are none.
[[nodiscard]] StepRange TouchedSteps(const AngleLayout& layout, const SweepWindow& window);

// The rays every phase of a layout covers, [first, last).
struct RaySpan {
  int first = 0;
  int last = 0;
};
// Frees the memory LargeBuffer keeps for reuse.
void ReleaseCachedBuffers();

[[nodiscard]] RaySpan LayoutRays(const AngleLayout& layout);

// Windows that cover all rays of a layout over all of its steps, in chunks.
[[nodiscard]] std::vector<SweepWindow> FullWindows(const AngleLayout& layout);

// One axis class's part of a parallel loop: every window swept over each of `layouts` in turn
// (layouts of one ray geometry, such as theta and theta + pi), adding weight * sample_weight * d1
// into buffers->Out(). Windows must not share a (ray, step); the result is then the same for
// any thread count. `alongside`, when set, runs on the pool with the windows (work that must
// not touch the buffers).
template <typename T>
struct SweepJob {
  std::span<const AngleLayout> layouts;
  std::span<const SweepWindow> windows;
  AxisClassBuffers<T>* buffers = nullptr;
  std::function<void()> alongside;
};

// Runs jobs of different buffers in one parallel loop, each job's items contiguous.
template <typename T>
void SweepJobs(std::span<const SweepJob<T>> jobs, T weight, T blocked_b1, ThreadPool& pool);

struct LayoutOptions {
  int rays_per_cell = 2;
  SampleRule sample_rule = SampleRule::kCentreLine;
};

// Sweeps the beams of `beams` into the buffers of their axis class, among `classes` (theta and
// theta + pi together when both are listed), each with `weight`: beams of a class missing from
// `classes` are skipped. The classes' beam groups are swept side by side, one loop per group
// index. beams_done(n) reports the beams swept so far in this call; returns their number.
template <typename T>
int SweepBeams(std::span<AxisClassBuffers<T>* const> classes, int width, int height,
               const MiParams& params, const LayoutOptions& layout, std::span<const int> beams,
               T weight, ThreadPool& pool, const std::function<void(int)>& beams_done = {});

// Whether SweepBeamsInBothClasses puts the classes side by side on this pool: when it has more
// than one thread. One thread sweeps one class after the other (its caches then hold one
// class's rates and sums at a time).
[[nodiscard]] bool SweepsClassesSideBySide(const ThreadPool& pool);

// SweepBeams over both classes, side by side or one after the other (above).
template <typename T>
int SweepBeamsInBothClasses(AxisClassBuffers<T>& x_major, AxisClassBuffers<T>& y_major, int width,
                            int height, const MiParams& params, const LayoutOptions& layout,
                            std::span<const int> beams, T weight, ThreadPool& pool,
                            const std::function<void(int)>& beams_done = {});

// Every beam index, 0..beams-1.
[[nodiscard]] std::vector<int> AllBeams(int beams);

// The listed beams of an axis class (each once) grouped for one sweep each: theta and
// theta + pi share a ray geometry. Groups go in order of their first beam.
[[nodiscard]] std::vector<std::vector<int>> BeamGroups(int beams, bool x_major,
                                                       std::span<const int> listed);

}  // namespace fcmi::detail
