#include "incremental_plan.hpp"

#include <algorithm>
#include <array>
#include <limits>
#include <utility>

namespace fcmi::detail {

ChangedColumns::ChangedColumns(std::span<const std::size_t> cells, int width, bool x_major) {
  std::vector<std::pair<int, int>> at;  // (major, minor)
  at.reserve(cells.size());
  for (const std::size_t index : cells) {
    const int x = static_cast<int>(index % static_cast<std::size_t>(width));
    const int y = static_cast<int>(index / static_cast<std::size_t>(width));
    at.emplace_back(x_major ? x : y, x_major ? y : x);
  }
  std::sort(at.begin(), at.end());
  at.erase(std::unique(at.begin(), at.end()), at.end());
  for (const auto& [major, minor] : at) {
    if (majors_.empty() || majors_.back() != major) {
      majors_.push_back(major);
      run_begin_.push_back(runs_.size());
      runs_.push_back({minor, minor});
    } else if (runs_.back().hi + 1 == minor) {
      runs_.back().hi = minor;
    } else {
      runs_.push_back({minor, minor});
    }
  }
  run_begin_.push_back(runs_.size());
}

namespace {

constexpr int kVectorRays = 16;
constexpr int kMaxPhases = 8;

// Optical depth along the rays of one 16-ray vector, in every phase, walked step by step.
template <typename T>
class DepthWalker {
 public:
  DepthWalker(const AngleLayout& layout, const RateLines<T>& rates, int ray0)
      : layout_(layout), rates_(rates), ray0_(ray0) {}

  // Walks steps from `from` towards `to` (exclusive, either direction) until every ray in every
  // phase has crossed kForgetDepth; returns that step, or `to` if it is not reached.
  int WalkUntilForgotten(int from, int to) {
    depth_.fill(0.0);
    const int dir = to >= from ? 1 : -1;
    for (int s = from; s != to; s += dir) {
      if (AllForgottenAfter(s)) return s;
    }
    return to;
  }

 private:
  bool AllForgottenAfter(int s) {
    bool all = true;
    const int phases = static_cast<int>(layout_.phases.size());
    for (int p = 0; p < phases; ++p) {
      const LayoutStep& step = layout_.phases[static_cast<std::size_t>(p)].steps[s];
      const T* line = rates_.lambda + static_cast<std::ptrdiff_t>(step.major) * rates_.stride;
      for (int k = 0; k < kVectorRays; ++k) {
        double& depth = depth_[static_cast<std::size_t>(p) * kVectorRays + k];
        if (depth >= kForgetDepth) continue;
        const int ray = ray0_ + k;
        // Outside the grid the ray is blocked: nothing behind it counts.
        if (ray < -step.max_row || ray >= layout_.minor_size - step.min_row) {
          depth = std::numeric_limits<double>::infinity();
          continue;
        }
        for (int i = 0; i < step.piece_count; ++i) {
          depth += static_cast<double>(line[ray + step.pieces[i].row]) * step.pieces[i].width;
        }
        all = all && depth >= kForgetDepth;
      }
    }
    return all;
  }

  const AngleLayout& layout_;
  const RateLines<T>& rates_;
  int ray0_;
  std::array<double, static_cast<std::size_t>(kMaxPhases* kVectorRays)> depth_{};
};

// Steps at which a change touches each vector of rays, in ascending order.
std::vector<std::vector<int>> ChangedSteps(const AngleLayout& layout, const ChangedColumns& changed,
                                           RaySpan rays) {
  const auto vectors =
      static_cast<std::size_t>((rays.last - rays.first + kVectorRays - 1) / kVectorRays);
  std::vector<std::vector<int>> steps_of(vectors);
  const std::vector<LayoutStep>& lead = layout.phases[0].steps;
  const int steps = static_cast<int>(lead.size());
  const bool walk_down = steps > 1 && lead[0].major > lead[1].major;
  std::vector<std::size_t> columns(changed.majors().size());
  for (std::size_t c = 0; c < columns.size(); ++c) columns[c] = c;
  if (walk_down) std::reverse(columns.begin(), columns.end());
  for (const std::size_t column : columns) {
    const int major = changed.majors()[column];
    const int s = walk_down ? steps - 1 - major : major;
    for (const PhaseLayout& phase : layout.phases) {
      const LayoutStep& step = phase.steps[static_cast<std::size_t>(s)];
      for (int i = 0; i < step.piece_count; ++i) {
        const int row = step.pieces[i].row;
        for (const MinorRun& run : changed.Runs(column)) {
          const int lo = std::max(run.lo - row, rays.first);
          const int hi = std::min(run.hi - row, rays.last - 1);
          if (lo > hi) continue;
          for (int v = (lo - rays.first) / kVectorRays; v <= (hi - rays.first) / kVectorRays; ++v) {
            std::vector<int>& list = steps_of[static_cast<std::size_t>(v)];
            if (list.empty() || list.back() != s) list.push_back(s);
          }
        }
      }
    }
  }
  return steps_of;
}

// Splits the changed steps of one vector into windows that do not overlap.
template <typename T>
void VectorWindows(const AngleLayout& layout, const RateLines<T>& rates, int ray0,
                   const std::vector<int>& changes, std::vector<SweepWindow>& out) {
  const int steps = static_cast<int>(layout.phases[0].steps.size());
  DepthWalker<T> walker(layout, rates, ray0);
  // Starting one step before the first change walks backwards towards step 0.
  int start = std::max(0, walker.WalkUntilForgotten(changes[0] - 1, -1));
  std::size_t i = 0;
  while (true) {
    const int next = i + 1 < changes.size() ? changes[i + 1] : steps;
    const int forgotten = walker.WalkUntilForgotten(changes[i] + 1, next);
    if (forgotten == next && i + 1 < changes.size()) {
      ++i;
      continue;
    }
    // A sample falls inside a step: one more step makes sure the whole depth lies before it.
    const int end = std::min(steps, forgotten + 2);
    if (i + 1 == changes.size()) {
      out.push_back({ray0, ray0 + kVectorRays, start, end});
      return;
    }
    const int next_start = next < end ? end - 1 : walker.WalkUntilForgotten(next - 1, end - 1);
    if (next_start < end) {
      ++i;
      continue;
    }
    out.push_back({ray0, ray0 + kVectorRays, start, end});
    start = next_start;
    ++i;
  }
}

double Area(const SweepWindow& w) {
  return static_cast<double>(w.ray_last - w.ray_first) * (w.step_end - w.step_begin);
}

// Joins neighbouring vectors that have one window each into one wider window when that adds
// little work: fewer, longer work items cost less to hand out and read whole cache lines.
// Windows stay narrow enough that a compact change still spreads over a few threads; the
// limit is fixed so that the result does not depend on the thread count.
void MergeNeighbours(std::vector<SweepWindow>& windows, std::vector<bool>& single) {
  constexpr double kMaxExtraWork = 1.25;
  constexpr int kMaxMergedRays = 64;
  std::vector<SweepWindow> merged;
  std::size_t i = 0;
  while (i < windows.size()) {
    SweepWindow current = windows[i];
    double area = Area(current);
    std::size_t j = i + 1;
    while (single[i] && j < windows.size() && single[j] &&
           windows[j].ray_first == current.ray_last &&
           current.ray_last - current.ray_first + kVectorRays <= kMaxMergedRays) {
      const SweepWindow joined{current.ray_first, windows[j].ray_last,
                               std::min(current.step_begin, windows[j].step_begin),
                               std::max(current.step_end, windows[j].step_end)};
      if (Area(joined) > kMaxExtraWork * (area + Area(windows[j]))) break;
      area += Area(windows[j]);
      current = joined;
      ++j;
    }
    merged.push_back(current);
    i = j;
  }
  windows = std::move(merged);
}

}  // namespace

template <typename T>
std::vector<SweepWindow> PlanWindows(const AngleLayout& layout, const ChangedColumns& changed,
                                     const RateLines<T>& rates) {
  const RaySpan rays = LayoutRays(layout);
  const std::vector<std::vector<int>> steps_of = ChangedSteps(layout, changed, rays);
  std::vector<SweepWindow> windows;
  std::vector<bool> single;  // per window: the only one of its vector
  for (std::size_t v = 0; v < steps_of.size(); ++v) {
    if (steps_of[v].empty()) continue;
    const std::size_t before = windows.size();
    VectorWindows(layout, rates, rays.first + static_cast<int>(v) * kVectorRays, steps_of[v],
                  windows);
    single.resize(windows.size(), windows.size() == before + 1);
  }
  MergeNeighbours(windows, single);
  return windows;
}

double WindowWork(const AngleLayout& layout, std::span<const SweepWindow> windows) {
  double work = 0.0;
  for (const SweepWindow& w : windows) {
    work += static_cast<double>(w.ray_last - w.ray_first) * (w.step_end - w.step_begin);
  }
  return work * static_cast<double>(layout.phases.size());
}

template std::vector<SweepWindow> PlanWindows(const AngleLayout&, const ChangedColumns&,
                                              const RateLines<float>&);
template std::vector<SweepWindow> PlanWindows(const AngleLayout&, const ChangedColumns&,
                                              const RateLines<double>&);

}  // namespace fcmi::detail
