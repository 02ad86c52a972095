#pragma once

// Which rays a set of changed cells touches, and which stretch of each ray the change can
// reach: the windows an incremental pass re-sweeps.

#include <cstddef>
#include <span>
#include <vector>

#include "fcmi/ray_layout.hpp"
#include "sweep.hpp"

namespace fcmi::detail {

// An inclusive run [lo, hi] of changed minor indices in one major column.
struct MinorRun {
  int lo = 0;
  int hi = 0;
};

// Changed cells of one axis class, column by column.
class ChangedColumns {
 public:
  // `cells` are row-major indices into a width x height grid.
  ChangedColumns(std::span<const std::size_t> cells, int width, bool x_major);

  [[nodiscard]] const std::vector<int>& majors() const { return majors_; }  // ascending
  [[nodiscard]] std::span<const MinorRun> Runs(std::size_t column) const {
    return std::span(runs_).subspan(run_begin_[column],
                                    run_begin_[column + 1] - run_begin_[column]);
  }

 private:
  std::vector<int> majors_;
  std::vector<std::size_t> run_begin_;  // runs of majors_[i] are [run_begin_[i], run_begin_[i + 1])
  std::vector<MinorRun> runs_;
};

// Optical depth beyond which a state no longer depends on what lies behind it, for double:
// e^-40 is about 4e-18.
inline constexpr double kForgetDepth = 40.0;

// Windows (16 rays each) that cover every (ray, step) whose sample a change can move: from
// where the ray's state stops depending on anything before the first change (optical depth
// kForgetDepth), to where the difference has decayed by the same depth after the last.
// Changes on one ray far enough apart get separate windows. `rates` are the ones before the
// change; only unchanged cells are read.
template <typename T>
[[nodiscard]] std::vector<SweepWindow> PlanWindows(const AngleLayout& layout,
                                                   const ChangedColumns& changed,
                                                   const RateLines<T>& rates);

// Rays times steps times phases: the work measure of windows, comparable across passes.
[[nodiscard]] double WindowWork(const AngleLayout& layout, std::span<const SweepWindow> windows);

}  // namespace fcmi::detail
