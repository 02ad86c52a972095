#include "sweep.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <mutex>
#include <new>
#include <numeric>
#include <utility>

#include "fcmi/cell_rates.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/thread_pool.hpp"
#include "rate_kernel.hpp"

namespace fcmi::detail {

namespace {

constexpr std::size_t kHugePage = std::size_t{2} << 20;

// Memory of destroyed buffers, kept for the next ones of the same size. Touching fresh pages
// costs a fault per 4 KiB page, which on a virtual machine took a sixth of a 281 x 281
// surface's time (14 us per page); a planner computing surfaces of one map over and over pays
// it once. Bounded, so a long-lived process gives back most of what a large map took.
class BlockCache {
 public:
  static BlockCache& Instance() {
    // Never destroyed: buffers in other static objects may be freed after it would be.
    static auto* const cache = new BlockCache();
    return *cache;
  }

  // A kept block of exactly `bytes`, or null. On a miss the kept blocks are freed before the
  // caller allocates, so that they never add to a pass's peak.
  void* Take(std::size_t bytes) {
    const std::scoped_lock lock(mutex_);
    const auto it = std::find_if(blocks_.begin(), blocks_.end(),
                                 [&](const Block& block) { return block.bytes == bytes; });
    if (it == blocks_.end()) {
      FreeAll();
      return nullptr;
    }
    void* data = it->data;
    kept_bytes_ -= bytes;
    blocks_.erase(it);
    return data;
  }

  // Keeps the block, giving back the oldest ones beyond the bounds. Called from destructors:
  // it allocates nothing (the list's room is reserved) and cannot throw.
  void Give(void* data, std::size_t bytes) noexcept {
    if (bytes > kMaxKeptBytes) {
      std::free(data);
      return;
    }
    const std::scoped_lock lock(mutex_);
    blocks_.push_back({data, bytes});
    kept_bytes_ += bytes;
    while (kept_bytes_ > kMaxKeptBytes || blocks_.size() > kMaxBlocks) {
      std::free(blocks_.front().data);
      kept_bytes_ -= blocks_.front().bytes;
      blocks_.erase(blocks_.begin());
    }
  }

  void Release() {
    const std::scoped_lock lock(mutex_);
    FreeAll();
  }

 private:
  struct Block {
    void* data;
    std::size_t bytes;
  };
  // Two surfaces' rates and sums (three arrays per axis class).
  static constexpr std::size_t kMaxBlocks = 12;
  static constexpr std::size_t kMaxKeptBytes = std::size_t{256} << 20;

  BlockCache() { blocks_.reserve(kMaxBlocks + 1); }

  // With mutex_ held; keeps the list's room.
  void FreeAll() {
    for (const Block& block : blocks_) std::free(block.data);
    blocks_.clear();
    kept_bytes_ = 0;
  }

  std::mutex mutex_;
  std::vector<Block> blocks_;  // oldest first
  std::size_t kept_bytes_ = 0;
};

}  // namespace

template <typename T>
void LargeBuffer<T>::Allocate(std::size_t size, std::size_t capacity) {
  constexpr std::size_t kCacheLine = 64;
  capacity = std::max(size, capacity);
  // Small maps fit the TLB anyway: do not round them up to a whole huge page.
  const bool huge = capacity * sizeof(T) >= kHugePage;
  const std::size_t align = huge ? kHugePage : kCacheLine;
  // The size decides the alignment, so a kept block of the same size has the right one.
  const std::size_t bytes = (capacity * sizeof(T) + align - 1) / align * align;
  void* data = BlockCache::Instance().Take(bytes);
  if (data == nullptr) {
    data = std::aligned_alloc(align, bytes);
    if (data == nullptr) throw std::bad_alloc();
    if (huge) madvise(data, bytes, MADV_HUGEPAGE);
  }
  data_ = std::unique_ptr<T, Free>(static_cast<T*>(data), Free{bytes});
  size_ = size;
  capacity_ = capacity;
}

template <typename T>
LargeBuffer<T>::LargeBuffer(std::size_t size, T fill, std::size_t capacity) {
  Allocate(size, capacity);
  std::fill(data_.get(), data_.get() + size, fill);
}

template <typename T>
LargeBuffer<T> LargeBuffer<T>::Unfilled(std::size_t size, std::size_t capacity) {
  LargeBuffer buffer;
  buffer.Allocate(size, capacity);
  return buffer;
}

template <typename T>
LargeBuffer<T>::LargeBuffer(const LargeBuffer& other) {
  Allocate(other.size_, other.capacity_);
  std::copy(other.data_.get(), other.data_.get() + size_, data_.get());
}

template <typename T>
void LargeBuffer<T>::Free::operator()(T* p) const {
  BlockCache::Instance().Give(p, bytes);
}

namespace {
template <typename T>
CellRate<T> BlockedRate(const MiParams& params) {
  return MakeCellRate<T>(std::exp(params.ln_lambda), params.ln_lambda);
}
}  // namespace

template <typename T>
AxisClassBuffers<T>::AxisClassBuffers(const OccupancyGrid& grid, const MiParams& params,
                                      bool x_major, ThreadPool& pool,
                                      std::span<const float> weights)
    : rate_constants_(RateConstants::From(params, grid.geometry().resolution)),
      x_major_(x_major),
      width_(grid.width()),
      height_(grid.height()),
      major_size_(x_major ? grid.width() : grid.height()),
      minor_size_(x_major ? grid.height() : grid.width()),
      stride_(minor_size_ + 2 * kLinePad),
      blocked_(BlockedRate<T>(params)),
      lambda_(LargeBuffer<T>::Unfilled(Size(), Capacity())),
      g_(LargeBuffer<T>::Unfilled(Size(), Capacity())),
      out_(LargeBuffer<T>::Unfilled(Size(), Capacity())),
      shortcut_cells_(static_cast<std::size_t>(major_size_), 0) {
  // Every line is written whole here, so fresh memory is first touched on all threads.
  pool.ParallelFor(static_cast<std::size_t>(major_size_),
                   [&](std::size_t major) { FillLine(grid, static_cast<int>(major)); });
  if (!weights.empty()) {
    weight_.emplace(Size(), T(1), Capacity());
    for (int y = 0; y < height_; ++y) {
      for (int x = 0; x < width_; ++x) {
        (*weight_)[CellOffset(x, y)] = weights[static_cast<std::size_t>(y) * width_ + x];
      }
    }
  }
}

template <typename T>
void AxisClassBuffers<T>::SetWeight(int x, int y, float weight) {
  if (!weight_) weight_.emplace(Size(), T(1), Capacity());
  (*weight_)[CellOffset(x, y)] = weight;
}

template <typename T>
void AxisClassBuffers<T>::FillLine(const OccupancyGrid& grid, int major) {
  thread_local std::vector<float> values;
  values.resize(static_cast<std::size_t>(minor_size_));
  for (int minor = 0; minor < minor_size_; ++minor) {
    values[static_cast<std::size_t>(minor)] =
        x_major_ ? grid.at(major, minor) : grid.at(minor, major);
  }
  const std::size_t line = Offset(major, 0);
  // The padding on both sides is blocked, and no sample has been added yet.
  const auto pad = [&](LargeBuffer<T>& buffer, T value) {
    std::fill_n(buffer.data() + line - kLinePad, kLinePad, value);
    std::fill_n(buffer.data() + line + minor_size_, kLinePad, value);
  };
  pad(lambda_, blocked_.lambda);
  pad(g_, blocked_.g);
  std::fill_n(out_.data() + line - kLinePad, stride_, T(0));
  ComputeRates(rate_constants_, values.data(), values.size(), lambda_.data() + line,
               g_.data() + line);
  // Summed without branches, so that the compiler vectorises the count.
  const T* lambda = lambda_.data() + line;
  std::int32_t shortcuts = 0;
  for (int minor = 0; minor < minor_size_; ++minor) {
    shortcuts += static_cast<std::int32_t>(IsShortcutRate(lambda[minor]));
  }
  shortcut_cells_[static_cast<std::size_t>(major)] = shortcuts;
}

template <typename T>
void AxisClassBuffers<T>::SetRate(int x, int y, float occupancy) {
  // The same SIMD path as FillLine, so that an updated cell's rates match a full rebuild's.
  const std::size_t at = CellOffset(x, y);
  const bool was_shortcut = IsShortcutRate(lambda_[at]);
  ComputeRates(rate_constants_, &occupancy, 1, lambda_.data() + at, g_.data() + at);
  const int major = x_major_ ? x : y;
  shortcut_cells_[static_cast<std::size_t>(major)] +=
      static_cast<int>(IsShortcutRate(lambda_[at])) - static_cast<int>(was_shortcut);
}

template <typename T>
void AxisClassBuffers<T>::AddInto(std::span<T> surface, ThreadPool& pool) const {
  constexpr int kRowsPerItem = 16;
  const int items = (height_ + kRowsPerItem - 1) / kRowsPerItem;
  pool.ParallelFor(static_cast<std::size_t>(items), [&](std::size_t item) {
    const int first = static_cast<int>(item) * kRowsPerItem;
    for (int y = first; y < std::min(height_, first + kRowsPerItem); ++y) {
      T* row = surface.data() + static_cast<std::size_t>(y) * width_;
      for (int x = 0; x < width_; ++x) row[x] += out_[CellOffset(x, y)];
    }
  });
}

template <typename T>
void AxisClassBuffers<T>::ClearOut(ThreadPool& pool) {
  pool.ParallelFor(static_cast<std::size_t>(major_size_), [&](std::size_t major) {
    T* line = out_.data() + Offset(static_cast<int>(major), -kLinePad);
    std::fill(line, line + stride_, T(0));
  });
}

void ReleaseCachedBuffers() { BlockCache::Instance().Release(); }

RaySpan LayoutRays(const AngleLayout& layout) {
  RaySpan rays{layout.phases[0].ray_begin, layout.phases[0].ray_end};
  for (const PhaseLayout& phase : layout.phases) {
    rays.first = std::min(rays.first, phase.ray_begin);
    rays.last = std::max(rays.last, phase.ray_end);
  }
  return rays;
}

namespace {
// Rays per work item, from the geometry alone (never the thread count, so that results do not
// depend on it). Long column runs amortise the per-column work (about 30 cycles per column of
// an item), which measured faster than small cache-sized chunks; eight chunks per angle still
// share out over a few threads. Below 64 rays the per-column work costs more on small maps
// than the finer share gives two threads.
int ChunkRays(int rays) { return std::clamp(rays / 8 / 16 * 16, 64, kRayChunk); }
}  // namespace

std::vector<SweepWindow> FullWindows(const AngleLayout& layout) {
  const RaySpan rays = LayoutRays(layout);
  const int chunk_rays = ChunkRays(rays.last - rays.first);
  const int chunks = (rays.last - rays.first + chunk_rays - 1) / chunk_rays;
  const int steps = static_cast<int>(layout.phases[0].steps.size());
  std::vector<SweepWindow> windows;
  windows.reserve(static_cast<std::size_t>(chunks));
  // In ray order: the pool gives each thread a contiguous share, so one thread sweeps the same
  // band of the grid at every angle, and that band's rates and sums stay in its core's cache.
  for (int chunk = 0; chunk < chunks; ++chunk) {
    const int first = rays.first + chunk * chunk_rays;
    windows.push_back({first, first + chunk_rays, 0, steps});
  }
  return windows;
}

namespace {

// The last ray of a window may sample one row past the window's rays (in phases above the
// first): the kernel sets those samples aside, as they land on the first rows of the windows
// that start where this one ends over some of its steps, its successors, which may be
// sweeping them at that moment. They are added after the successors' own samples, by
// whichever of the window and its successors finishes last. So no two items write one cell,
// each cell's sum runs in the same order for any thread count, and the loop needs no serial
// pass afterwards: one cost up to a tenth of a two-thread 250 x 250 surface, waiting on cache
// lines the other core had just written.
class SpillHandOff {
 public:
  explicit SpillHandOff(std::span<const SweepWindow> windows)
      : predecessors_(windows.size()), pending_(windows.size()) {
    // (first ray, window), sorted: the windows starting at a ray are one run of it.
    std::vector<std::pair<int, std::size_t>> by_first_ray;
    by_first_ray.reserve(windows.size());
    for (std::size_t w = 0; w < windows.size(); ++w)
      by_first_ray.emplace_back(windows[w].ray_first, w);
    std::sort(by_first_ray.begin(), by_first_ray.end());
    for (std::size_t u = 0; u < windows.size(); ++u) {
      int successors = 0;
      const int ray = windows[u].ray_last;
      auto it = std::lower_bound(by_first_ray.begin(), by_first_ray.end(),
                                 std::pair<int, std::size_t>{ray, 0});
      for (; it != by_first_ray.end() && it->first == ray; ++it) {
        const SweepWindow& next = windows[it->second];
        if (next.step_begin >= windows[u].step_end || windows[u].step_begin >= next.step_end) {
          continue;
        }
        predecessors_[it->second].push_back(u);
        ++successors;
      }
      pending_[u].store(1 + successors, std::memory_order_relaxed);
    }
  }

  // Window w has been swept: runs add(u) for every window u, w included, whose set-aside
  // samples can now be added.
  template <class Add>
  void Finished(std::size_t w, const Add& add) {
    const auto release = [&](std::size_t u) {
      if (pending_[u].fetch_sub(1, std::memory_order_acq_rel) == 1) add(u);
    };
    release(w);
    for (const std::size_t u : predecessors_[w]) release(u);
  }

 private:
  std::vector<std::vector<std::size_t>> predecessors_;  // windows whose successor w is
  std::vector<std::atomic<int>> pending_;  // per window: itself + successors unfinished
};

}  // namespace

StepRange TouchedSteps(const AngleLayout& layout, const SweepWindow& window) {
  StepRange touched{window.step_end, window.step_begin};
  for (const PhaseLayout& phase : layout.phases) {
    const auto first = phase.steps.begin() + window.step_begin;
    const auto last = phase.steps.begin() + window.step_end;
    if (first == last) continue;
    // The rays in the grid lie wholly above or below the window's before and after the run.
    const auto above = [&](const LayoutStep& s) {
      return RaysInGrid(s, layout.minor_size).first >= window.ray_last;
    };
    const auto below = [&](const LayoutStep& s) {
      return RaysInGrid(s, layout.minor_size).last <= window.ray_first;
    };
    const auto not_above = [&](const LayoutStep& s) { return !above(s); };
    const auto not_below = [&](const LayoutStep& s) { return !below(s); };
    // Along the walk the rays in the grid move one way.
    const bool falling = first->min_row <= (last - 1)->min_row;
    const auto begin = falling ? std::partition_point(first, last, above)
                               : std::partition_point(first, last, below);
    const auto end = falling ? std::partition_point(first, last, not_below)
                             : std::partition_point(first, last, not_above);
    if (begin >= end) continue;
    touched.begin = std::min(touched.begin, static_cast<int>(begin - phase.steps.begin()));
    touched.end = std::max(touched.end, static_cast<int>(end - phase.steps.begin()));
  }
  if (touched.begin >= touched.end) return {window.step_begin, window.step_begin};
  return touched;
}

namespace {

// The set-aside samples of one job's windows, and their hand-off. Each window sweeps each
// layout over the steps where its rays cross the grid only: on a long, thin grid most
// windows cross it in a few of its many steps.
template <typename T>
class JobSpills {
 public:
  explicit JobSpills(const SweepJob<T>& job) : job_(job), hand_off_(job.windows) {
    const std::size_t layouts = job.layouts.size();
    ranges_.reserve(job.windows.size() * layouts);
    at_.assign(job.windows.size() * layouts + 1, 0);
    for (std::size_t w = 0; w < job.windows.size(); ++w) {
      for (std::size_t l = 0; l < layouts; ++l) {
        ranges_.push_back(TouchedSteps(job.layouts[l], job.windows[w]));
        const std::size_t i = ranges_.size() - 1;
        at_[i + 1] = at_[i] + static_cast<std::size_t>(ranges_[i].end - ranges_[i].begin);
      }
    }
    values_.assign(at_.back(), T(0));
  }

  // The steps window w sweeps layout l over.
  [[nodiscard]] StepRange Range(std::size_t w, std::size_t l) const { return ranges_[Index(w, l)]; }
  // Where window w's kernel task for layout l sets its samples aside, one per step of Range.
  [[nodiscard]] T* For(std::size_t w, std::size_t l) { return values_.data() + at_[Index(w, l)]; }

  void Finished(std::size_t w) {
    hand_off_.Finished(w, [&](std::size_t u) { Add(u); });
  }

 private:
  [[nodiscard]] std::size_t Index(std::size_t w, std::size_t l) const {
    return w * job_.layouts.size() + l;
  }

  void Add(std::size_t w) {
    const SweepWindow& window = job_.windows[w];
    for (std::size_t l = 0; l < job_.layouts.size(); ++l) {
      const T* set_aside = For(w, l);
      const StepRange range = Range(w, l);
      const std::vector<LayoutStep>& lead = job_.layouts[l].phases[0].steps;
      for (int st = 0; st < range.end - range.begin; ++st) {
        if (set_aside[st] == T(0)) continue;
        const LayoutStep& step =
            lead[static_cast<std::size_t>(range.begin) + static_cast<std::size_t>(st)];
        job_.buffers->AddSample(step.major, window.ray_last + step.sample_row, set_aside[st]);
      }
    }
  }

  const SweepJob<T>& job_;
  std::vector<StepRange> ranges_;  // per window and layout
  std::vector<std::size_t> at_;    // where each range's values start
  std::vector<T> values_;
  SpillHandOff hand_off_;
};

template <typename T>
void SweepOneWindow(const SweepJob<T>& job, std::size_t w, T weight, T blocked_b1,
                    JobSpills<T>& spills) {
  const SweepWindow& window = job.windows[w];
  SweepTask<T> task;
  task.rates = job.buffers->Rates();
  task.out = job.buffers->Out();
  task.weight = weight;
  task.blocked_b1 = blocked_b1;
  task.ray_first = window.ray_first;
  task.ray_last = window.ray_last;
  for (std::size_t l = 0; l < job.layouts.size(); ++l) {
    const StepRange steps = spills.Range(w, l);
    if (steps.begin == steps.end) continue;
    task.step_begin = steps.begin;
    task.step_end = steps.end;
    task.minor_size = job.layouts[l].minor_size;
    task.phases = job.layouts[l].phases.data();
    task.phase_count = static_cast<int>(job.layouts[l].phases.size());
    task.spill = spills.For(w, l);
    SweepRays(task);
  }
  spills.Finished(w);
}

}  // namespace

template <typename T>
void SweepJobs(std::span<const SweepJob<T>> jobs, T weight, T blocked_b1, ThreadPool& pool) {
  // Job j's items start at first_item[j]: its `alongside` first, handed out with the job's
  // windows, then the windows in order.
  std::vector<std::size_t> first_item(jobs.size() + 1, 0);
  std::vector<JobSpills<T>> spills;
  spills.reserve(jobs.size());
  for (std::size_t j = 0; j < jobs.size(); ++j) {
    first_item[j + 1] = first_item[j] + (jobs[j].alongside ? 1 : 0) + jobs[j].windows.size();
    spills.emplace_back(jobs[j]);
  }
  pool.ParallelFor(first_item.back(), [&](std::size_t item) {
    std::size_t j = 0;
    while (item >= first_item[j + 1]) ++j;
    const SweepJob<T>& job = jobs[j];
    std::size_t w = item - first_item[j];
    if (job.alongside) {
      if (w == 0) {
        job.alongside();
        return;
      }
      --w;
    }
    SweepOneWindow(job, w, weight, blocked_b1, spills[j]);
  });
}

namespace {
std::vector<AngleLayout> GroupLayouts(std::span<const int> group, int width, int height,
                                      const MiParams& params, const LayoutOptions& layout) {
  std::vector<AngleLayout> layouts;
  layouts.reserve(group.size());
  for (const int j : group) {
    // A group is a beam and the one opposite it, in that order.
    const bool follows_opposite =
        !layouts.empty() && params.beams % 2 == 0 && j - group.front() == params.beams / 2;
    layouts.push_back(BuildBeamLayout(width, height, j, params.beams, layout.rays_per_cell,
                                      layout.sample_rule,
                                      follows_opposite ? &layouts.front() : nullptr));
  }
  return layouts;
}

// The beam groups of one axis class that `beams` lists, and the layouts of the group being
// swept and of the next.
template <typename T>
class ClassSweep {
 public:
  ClassSweep(AxisClassBuffers<T>& buffers, int width, int height, const MiParams& params,
             const LayoutOptions& layout, std::span<const int> beams)
      : buffers_(buffers), width_(width), height_(height), params_(params), layout_(layout) {
    groups_ = BeamGroups(params.beams, buffers.x_major(), beams);
    if (!groups_.empty()) current_ = LayoutsOf(0);
  }

  [[nodiscard]] std::size_t Groups() const { return groups_.size(); }

  // The job of group g (the groups go in order); its `alongside` builds the next group's
  // layouts: built in between, they were a serial part of every group that left the other
  // threads idle (a sixth of the time at 250 x 250).
  SweepJob<T> Job(std::size_t g) {
    windows_ = FullWindows(current_[0]);
    std::function<void()> build_next;
    if (g + 1 < groups_.size()) build_next = [this, g] { next_ = LayoutsOf(g + 1); };
    return {current_, windows_, &buffers_, std::move(build_next)};
  }

  // Group g has been swept: returns its beams.
  int Done(std::size_t g) {
    current_ = std::move(next_);
    return static_cast<int>(groups_[g].size());
  }

 private:
  [[nodiscard]] std::vector<AngleLayout> LayoutsOf(std::size_t g) const {
    return GroupLayouts(groups_[g], width_, height_, params_, layout_);
  }

  AxisClassBuffers<T>& buffers_;
  int width_;
  int height_;
  const MiParams& params_;
  LayoutOptions layout_;
  std::vector<std::vector<int>> groups_;
  std::vector<AngleLayout> current_;
  std::vector<AngleLayout> next_;
  std::vector<SweepWindow> windows_;
};
}  // namespace

template <typename T>
int SweepBeams(std::span<AxisClassBuffers<T>* const> classes, int width, int height,
               const MiParams& params, const LayoutOptions& layout, std::span<const int> beams,
               T weight, ThreadPool& pool, const std::function<void(int)>& beams_done) {
  const T blocked_b1 = BeamState<T>::Blocked(params.ln_lambda).b1;
  std::vector<ClassSweep<T>> sweeps;
  sweeps.reserve(classes.size());
  std::size_t groups = 0;
  for (AxisClassBuffers<T>* buffers : classes) {
    sweeps.emplace_back(*buffers, width, height, params, layout, beams);
    groups = std::max(groups, sweeps.back().Groups());
  }
  // Group g of every class in one loop: the classes write separate buffers, so the loop has
  // more items and each thread's contiguous share stays mostly in one class (its rates, sums
  // and layouts then stay in that core's cache).
  int done = 0;
  std::vector<SweepJob<T>> jobs;
  for (std::size_t g = 0; g < groups; ++g) {
    jobs.clear();
    for (ClassSweep<T>& sweep : sweeps) {
      if (g < sweep.Groups()) jobs.push_back(sweep.Job(g));
    }
    SweepJobs<T>(jobs, weight, blocked_b1, pool);
    for (ClassSweep<T>& sweep : sweeps) {
      if (g < sweep.Groups()) done += sweep.Done(g);
    }
    if (beams_done) beams_done(done);
  }
  return done;
}

template <typename T>
int SweepBeamsInBothClasses(AxisClassBuffers<T>& x_major, AxisClassBuffers<T>& y_major, int width,
                            int height, const MiParams& params, const LayoutOptions& layout,
                            std::span<const int> beams, T weight, ThreadPool& pool,
                            const std::function<void(int)>& beams_done) {
  AxisClassBuffers<T>* both[] = {&x_major, &y_major};
  if (SweepsClassesSideBySide(pool)) {
    return SweepBeams<T>(both, width, height, params, layout, beams, weight, pool, beams_done);
  }
  int done = 0;
  for (AxisClassBuffers<T>* buffers : both) {
    done += SweepBeams<T>(std::span(&buffers, 1), width, height, params, layout, beams, weight,
                          pool, [&](int in_class) {
                            if (beams_done) beams_done(done + in_class);
                          });
  }
  return done;
}

bool SweepsClassesSideBySide(const ThreadPool& pool) { return pool.size() > 1; }

std::vector<int> AllBeams(int beams) {
  std::vector<int> all(static_cast<std::size_t>(beams));
  std::iota(all.begin(), all.end(), 0);
  return all;
}

std::vector<std::vector<int>> BeamGroups(int beams, bool x_major, std::span<const int> listed) {
  // O(listed), not O(beams): a best-heading sweep asks for a beam or two at a time.
  const bool paired = beams % 2 == 0;
  std::vector<std::pair<int, int>> members;  // (the group's first beam, the beam)
  members.reserve(listed.size());
  for (const int j : listed) {
    const int lead = paired ? j % (beams / 2) : j;
    if (BeamIsXMajor(lead, beams) == x_major) members.emplace_back(lead, j);
  }
  std::sort(members.begin(), members.end());
  members.erase(std::unique(members.begin(), members.end()), members.end());
  std::vector<std::vector<int>> groups;
  for (std::size_t i = 0; i < members.size(); ++i) {
    if (i == 0 || members[i].first != members[i - 1].first) groups.emplace_back();
    groups.back().push_back(members[i].second);
  }
  return groups;
}

template class LargeBuffer<float>;
template class LargeBuffer<double>;
template class AxisClassBuffers<float>;
template class AxisClassBuffers<double>;
template void SweepJobs(std::span<const SweepJob<float>>, float, float, ThreadPool&);
template void SweepJobs(std::span<const SweepJob<double>>, double, double, ThreadPool&);
template int SweepBeams(std::span<AxisClassBuffers<float>* const>, int, int, const MiParams&,
                        const LayoutOptions&, std::span<const int>, float, ThreadPool&,
                        const std::function<void(int)>&);
template int SweepBeams(std::span<AxisClassBuffers<double>* const>, int, int, const MiParams&,
                        const LayoutOptions&, std::span<const int>, double, ThreadPool&,
                        const std::function<void(int)>&);
template int SweepBeamsInBothClasses(AxisClassBuffers<float>&, AxisClassBuffers<float>&, int, int,
                                     const MiParams&, const LayoutOptions&, std::span<const int>,
                                     float, ThreadPool&, const std::function<void(int)>&);
template int SweepBeamsInBothClasses(AxisClassBuffers<double>&, AxisClassBuffers<double>&, int, int,
                                     const MiParams&, const LayoutOptions&, std::span<const int>,
                                     double, ThreadPool&, const std::function<void(int)>&);

}  // namespace fcmi::detail
