#include "fcmi/map_state.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "fcmi/number_text.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"
#include "fcmi/thread_pool.hpp"
#include "incremental_plan.hpp"
#include "sweep.hpp"

namespace fcmi {

namespace {

std::string CellName(int x, int y) {
  std::string name = "(";
  name.append(std::to_string(x)).append(", ").append(std::to_string(y)).append(")");
  return name;
}

void ValidatePatch(const CellPatch& patch, std::size_t index, const GridGeometry& geometry) {
  const std::string name = "patch " + std::to_string(index);
  if (patch.width <= 0 || patch.height <= 0) {
    throw std::invalid_argument(name + ": width and height must be positive, got " +
                                std::to_string(patch.width) + " x " + std::to_string(patch.height));
  }
  // 64-bit sums: x + width must not overflow for hostile sizes.
  if (patch.x < 0 || patch.y < 0 ||
      static_cast<std::int64_t>(patch.x) + patch.width > geometry.width ||
      static_cast<std::int64_t>(patch.y) + patch.height > geometry.height) {
    throw std::invalid_argument(name + ": " + std::to_string(patch.width) + " x " +
                                std::to_string(patch.height) + " at " + CellName(patch.x, patch.y) +
                                " does not fit in the " + std::to_string(geometry.width) + " x " +
                                std::to_string(geometry.height) + " grid");
  }
  const std::size_t expected =
      static_cast<std::size_t>(patch.width) * static_cast<std::size_t>(patch.height);
  if (patch.values.size() != expected) {
    throw std::invalid_argument(name + ": has " + std::to_string(patch.values.size()) +
                                " values, expected " + std::to_string(expected));
  }
  for (std::size_t i = 0; i < patch.values.size(); ++i) {
    if (!IsValidOccupancy(patch.values[i])) {
      const int x = patch.x + static_cast<int>(i % static_cast<std::size_t>(patch.width));
      const int y = patch.y + static_cast<int>(i / static_cast<std::size_t>(patch.width));
      throw std::invalid_argument(name + ": value " + NumberText(patch.values[i]) + " at cell " +
                                  CellName(x, y) +
                                  " is neither a probability in [0, 1] nor unknown (-1)");
    }
  }
}

}  // namespace

void ValidateUpdate(const MapUpdate& update, const GridGeometry& geometry) {
  for (std::size_t i = 0; i < update.patches.size(); ++i) {
    ValidatePatch(update.patches[i], i, geometry);
  }
  for (std::size_t i = 0; i < update.cells.size(); ++i) {
    const CellValue& cell = update.cells[i];
    const std::string name = "cell " + std::to_string(i) + " " + CellName(cell.x, cell.y);
    if (!geometry.Contains(cell.x, cell.y)) {
      throw std::invalid_argument(name + " lies outside the " + std::to_string(geometry.width) +
                                  " x " + std::to_string(geometry.height) + " grid");
    }
    if (!IsValidOccupancy(cell.value)) {
      throw std::invalid_argument(name + ": value " + NumberText(cell.value) +
                                  " is neither a probability in [0, 1] nor unknown (-1)");
    }
  }
}

void ApplyUpdate(const MapUpdate& update, OccupancyGrid& grid) {
  for (const CellPatch& p : update.patches) {
    for (int row = 0; row < p.height; ++row) {
      for (int col = 0; col < p.width; ++col) {
        grid.Set(p.x + col, p.y + row, p.values[static_cast<std::size_t>(row) * p.width + col]);
      }
    }
  }
  for (const CellValue& c : update.cells) grid.Set(c.x, c.y, c.value);
}

namespace {

// Beam j's ray layout; the same for every pass over a map.
AngleLayout BeamLayout(const OccupancyGrid& grid, const MiParams& params,
                       const MapStateOptions& options, std::size_t j) {
  return BuildBeamLayout(grid.width(), grid.height(), static_cast<int>(j), params.beams,
                         options.rays_per_cell, options.sample_rule);
}

// About what every beam's layout takes.
std::size_t LayoutBytes(const OccupancyGrid& grid, const MiParams& params,
                        const MapStateOptions& options) {
  return static_cast<std::size_t>(params.beams) * static_cast<std::size_t>(options.rays_per_cell) *
         static_cast<std::size_t>(std::max(grid.width(), grid.height())) * sizeof(LayoutStep);
}

}  // namespace

struct MapState::Engine {
  Engine(const OccupancyGrid& grid, const MiParams& params, const MapStateOptions& options)
      : pool(options.pool != nullptr ? options.pool : &own_pool.emplace(options.threads)),
        x_major(grid, params, true, *pool),
        y_major(grid, params, false, *pool) {
    // Every change touches nearly every angle, so the layouts are kept when they fit.
    const bool keep = LayoutBytes(grid, params, options) <= options.max_kept_layout_bytes;
    if (keep) layouts.resize(static_cast<std::size_t>(params.beams));
    std::vector<double> work(static_cast<std::size_t>(params.beams));
    pool->ParallelFor(work.size(), [&](std::size_t j) {
      AngleLayout layout = BeamLayout(grid, params, options, j);
      work[j] = detail::WindowWork(layout, detail::FullWindows(layout));
      if (keep) layouts[j] = std::move(layout);
    });
    for (const double w : work) full_work += w;  // in beam order, for any thread count
  }
  Engine(const Engine& other, ThreadPool* given_pool, int threads)
      : pool(given_pool != nullptr ? given_pool : &own_pool.emplace(threads)),
        x_major(other.x_major),
        y_major(other.y_major),
        layouts(other.layouts),
        full_work(other.full_work) {}

  detail::AxisClassBuffers<double>& Buffers(bool x) { return x ? x_major : y_major; }

  std::optional<ThreadPool> own_pool;
  ThreadPool* pool;
  detail::AxisClassBuffers<double> x_major;
  detail::AxisClassBuffers<double> y_major;
  std::vector<AngleLayout> layouts;  // one per beam, or none when they are built per pass
  double full_work = 0.0;            // WindowWork of a full pass
};

namespace {

// A NaN would turn the comparisons that choose full passes and re-anchoring off in silence.
void ValidateOptions(const MapStateOptions& options) {
  ValidateRaysPerCell(options.rays_per_cell);
  if (options.max_incremental_passes < 0) {
    throw std::invalid_argument("max_incremental_passes must not be negative");
  }
  if (!(options.max_relative_drift >= 0.0)) {
    throw std::invalid_argument("max_relative_drift must be a non-negative number");
  }
  if (!(options.max_work_fraction >= 0.0)) {
    throw std::invalid_argument("max_work_fraction must be a non-negative number");
  }
}

}  // namespace

MapState::MapState(OccupancyGrid grid, const MiParams& params, MapStateOptions options)
    : grid_(std::move(grid)), params_(params), options_(std::move(options)) {
  Validate(params_);
  ValidateOptions(options_);
  engine_ = std::make_unique<Engine>(grid_, params_, options_);
  surface_ = {grid_.geometry(), std::vector<double>(grid_.geometry().CellCount(), 0.0)};
  Recompute();
}

MapState::~MapState() = default;
MapState::MapState(MapState&&) noexcept = default;
MapState& MapState::operator=(MapState&&) noexcept = default;

namespace {
// The source's options with what the copy runs on.
MapStateOptions CopyOptions(MapStateOptions source, MapState::CloneOptions options) {
  source.pool = options.pool;
  source.threads = options.threads;
  source.progress = std::move(options.progress);
  return source;
}
}  // namespace

MapState::MapState(const MapState& other, CloneOptions options, CloneTag /*tag*/)
    : grid_(other.grid_),
      params_(other.params_),
      options_(CopyOptions(other.options_, std::move(options))),
      engine_(std::make_unique<Engine>(*other.engine_, options_.pool, options_.threads)),
      surface_(other.surface_),
      weights_(other.weights_),
      passes_since_anchor_(other.passes_since_anchor_),
      drift_estimate_(other.drift_estimate_),
      sums_unfinished_(other.sums_unfinished_) {}

std::size_t MapState::kept_layout_bytes() const {
  return engine_->layouts.empty() ? 0 : LayoutBytes(grid_, params_, options_);
}

MapState MapState::Clone(CloneOptions options) const {
  return {*this, std::move(options), CloneTag{}};
}

void MapState::Submit(const MapUpdate& update) {
  ValidateUpdate(update, grid_.geometry());
  const GridGeometry& geometry = grid_.geometry();
  const std::scoped_lock lock(queue_->mutex);
  for (const CellPatch& patch : update.patches) {
    for (int row = 0; row < patch.height; ++row) {
      for (int col = 0; col < patch.width; ++col) {
        queue_->values[geometry.Index(patch.x + col, patch.y + row)] =
            patch.values[static_cast<std::size_t>(row) * patch.width + col];
      }
    }
  }
  for (const CellValue& cell : update.cells) {
    queue_->values[geometry.Index(cell.x, cell.y)] = cell.value;
  }
  ++queue_->updates;
}

bool MapState::HasPending() const {
  const std::scoped_lock lock(queue_->mutex);
  return queue_->updates > 0;
}

void MapState::SubmitInformationWeights(const std::vector<CellValue>& weights) {
  const GridGeometry& geometry = grid_.geometry();
  for (std::size_t i = 0; i < weights.size(); ++i) {
    const CellValue& w = weights[i];
    if (!geometry.Contains(w.x, w.y) || !(w.value >= 0.0F && w.value <= 1.0F)) {
      throw std::invalid_argument("information weight " + std::to_string(i) + " at " +
                                  CellName(w.x, w.y) + " lies outside the grid or outside [0, 1]");
    }
  }
  const std::scoped_lock lock(queue_->mutex);
  for (const CellValue& w : weights) queue_->weights[geometry.Index(w.x, w.y)] = w.value;
  ++queue_->updates;
}

// What a pass changes: new occupancy values and new information weights, by cell index.
struct MapState::Changes {
  // As taken from the queue, to be put back if the pass fails.
  std::unordered_map<std::size_t, float> taken_values;
  std::unordered_map<std::size_t, float> taken_weights;
  std::size_t taken_updates = 0;
  // Those that differ from what the map holds.
  std::vector<std::pair<std::size_t, float>> values;
  std::vector<std::pair<std::size_t, float>> weights;
  std::vector<std::size_t> cells;  // every cell either touches, ascending
};

MapState::Changes MapState::TakeChanges() {
  Changes changes;
  {
    const std::scoped_lock lock(queue_->mutex);
    changes.taken_values.swap(queue_->values);
    changes.taken_weights.swap(queue_->weights);
    changes.taken_updates = std::exchange(queue_->updates, 0);
  }
  try {
    const std::span<const float> cells = grid_.cells();
    for (const auto& [index, value] : changes.taken_values) {
      if (cells[index] != value) changes.values.emplace_back(index, value);
    }
    for (const auto& [index, weight] : changes.taken_weights) {
      const float current = weights_.empty() ? 1.0F : weights_[index];
      if (current != weight) changes.weights.emplace_back(index, weight);
    }
    for (const auto& c : changes.values) changes.cells.push_back(c.first);
    for (const auto& c : changes.weights) changes.cells.push_back(c.first);
    std::sort(changes.cells.begin(), changes.cells.end());
    changes.cells.erase(std::unique(changes.cells.begin(), changes.cells.end()),
                        changes.cells.end());
  } catch (...) {
    Requeue(changes);
    throw;
  }
  return changes;
}

void MapState::Requeue(Changes& changes) {
  const std::scoped_lock lock(queue_->mutex);
  // Moves the nodes back (no copies: at most a rehash allocates); a cell submitted since
  // keeps its newer value.
  queue_->values.merge(changes.taken_values);
  queue_->weights.merge(changes.taken_weights);
  queue_->updates += std::max<std::size_t>(changes.taken_updates, 1);
}

void MapState::Apply(const Changes& changes) {
  const auto width = static_cast<std::size_t>(grid_.width());
  for (const auto& [index, value] : changes.values) {
    const int x = static_cast<int>(index % width);
    const int y = static_cast<int>(index / width);
    grid_.Set(x, y, value);
    engine_->x_major.SetRate(x, y, value);
    engine_->y_major.SetRate(x, y, value);
  }
  if (!changes.weights.empty() && weights_.empty()) {
    weights_.assign(grid_.geometry().CellCount(), 1.0F);
  }
  for (const auto& [index, weight] : changes.weights) {
    const int x = static_cast<int>(index % width);
    const int y = static_cast<int>(index / width);
    weights_[index] = weight;
    engine_->x_major.SetWeight(x, y, weight);
    engine_->y_major.SetWeight(x, y, weight);
  }
}

void MapState::Compose() {
  std::fill(surface_.mi.begin(), surface_.mi.end(), 0.0);
  engine_->x_major.AddInto(surface_.mi, *engine_->pool);
  engine_->y_major.AddInto(surface_.mi, *engine_->pool);
  for (double& value : surface_.mi) value = std::max(value, 0.0);
}

void MapState::Recompute() {
  const detail::LayoutOptions layout{options_.rays_per_cell, options_.sample_rule};
  sums_unfinished_ = true;
  engine_->x_major.ClearOut(*engine_->pool);
  engine_->y_major.ClearOut(*engine_->pool);
  detail::SweepBeamsInBothClasses(
      engine_->x_major, engine_->y_major, grid_.width(), grid_.height(), params_, layout,
      detail::AllBeams(params_.beams), kFullCircle / params_.beams, *engine_->pool,
      [&](int beams_swept) {
        if (options_.progress) options_.progress(static_cast<double>(beams_swept) / params_.beams);
      });
  Compose();
  sums_unfinished_ = false;
  passes_since_anchor_ = 0;
  drift_estimate_ = 0.0;
}

namespace {

// Angles planned first to project the work of a pass.
constexpr std::size_t kPlanSample = 10;

// The windows of one beam for an incremental pass.
struct BeamPlan {
  std::size_t beam = 0;
  bool x_major = true;
  std::vector<detail::SweepWindow> windows;
};

}  // namespace

RefreshStats MapState::Refresh() {
  Changes changes = TakeChanges();
  try {
    return RefreshWith(changes);
  } catch (...) {
    Requeue(changes);
    throw;
  }
}

RefreshStats MapState::RefreshWith(const Changes& changes) {
  RefreshStats stats;
  stats.merged_updates = changes.taken_updates;
  stats.changed_cells = changes.cells.size();
  if (changes.cells.empty() && !sums_unfinished_) {
    stats.drift_estimate = drift_estimate_;
    return stats;
  }
  const std::vector<std::size_t>& indices = changes.cells;

  const bool anchor_due = sums_unfinished_ ||
                          passes_since_anchor_ >= options_.max_incremental_passes ||
                          drift_estimate_ >= options_.max_relative_drift;
  const double dtheta = kFullCircle / params_.beams;
  std::vector<BeamPlan> plans;
  double work = 0.0;
  if (!anchor_due) {
    const detail::ChangedColumns by_x(indices, grid_.width(), true);
    const detail::ChangedColumns by_y(indices, grid_.width(), false);
    plans.resize(static_cast<std::size_t>(params_.beams));
    const double work_limit = options_.max_work_fraction * engine_->full_work;
    std::atomic<double> planned{0.0};
    auto plan = [&](std::size_t j) {
      if (planned.load(std::memory_order_relaxed) > work_limit) return;
      std::optional<AngleLayout> built;
      const AngleLayout& layout = engine_->layouts.empty()
                                      ? built.emplace(BeamLayout(grid_, params_, options_, j))
                                      : engine_->layouts[j];
      plans[j] = {j, layout.x_major,
                  detail::PlanWindows(layout, layout.x_major ? by_x : by_y,
                                      engine_->Buffers(layout.x_major).Rates())};
      planned.fetch_add(2.0 * detail::WindowWork(layout, plans[j].windows),
                        std::memory_order_relaxed);
    };
    // Scattered changes touch nearly every ray, and planning them costs about as much as a
    // full pass: a sample of the angles first tells whether an incremental pass can pay off.
    const std::size_t stride = std::max<std::size_t>(1, plans.size() / kPlanSample);
    std::vector<std::size_t> sample;
    std::vector<std::size_t> rest;
    for (std::size_t j = 0; j < plans.size(); ++j) (j % stride == 0 ? sample : rest).push_back(j);
    engine_->pool->ParallelFor(sample.size(), [&](std::size_t i) { plan(sample[i]); });
    const double projected =
        planned.load() * static_cast<double>(plans.size()) / static_cast<double>(sample.size());
    if (projected <= work_limit) {
      engine_->pool->ParallelFor(rest.size(), [&](std::size_t i) { plan(rest[i]); });
      work = planned.load();
    } else {
      work = projected;
    }
  }
  stats.work_fraction = work / engine_->full_work;
  // From here on the rates or sums change: until the pass ends, only a full pass is right.
  sums_unfinished_ = true;
  if (anchor_due || stats.work_fraction > options_.max_work_fraction) {
    Apply(changes);
    Recompute();
    stats.full = true;
    return stats;
  }
  const double blocked_b1 = BeamState<double>::Blocked(params_.ln_lambda).b1;
  // Each loop sweeps a beam of each axis class that has one left: they write separate sums,
  // and each class's beams still go in order. Half the loops, whose handing out costs more than
  // the work of a small change.
  std::vector<const BeamPlan*> by_class[2];
  for (const BeamPlan& plan : plans) {
    if (!plan.windows.empty()) by_class[plan.x_major ? 0 : 1].push_back(&plan);
  }
  std::vector<std::vector<const BeamPlan*>> loops(std::max(by_class[0].size(), by_class[1].size()));
  for (const std::vector<const BeamPlan*>& plans_of_class : by_class) {
    for (std::size_t i = 0; i < plans_of_class.size(); ++i) loops[i].push_back(plans_of_class[i]);
  }
  std::size_t swept = 0;
  // Layouts not kept: each loop's are built while the loop before is swept, as a full pass
  // builds its next group's (1.66-1.73 -> 1.45-1.58 times the kept layouts' time for a
  // 64 x 64 patch at 2000 x 2000).
  const bool build = engine_->layouts.empty();
  auto build_layouts = [&](std::size_t i) {
    std::vector<AngleLayout> built;
    for (const BeamPlan* plan : loops[i]) {
      built.push_back(BeamLayout(grid_, params_, options_, plan->beam));
    }
    return built;
  };
  auto sweep = [&](double weight) {
    std::vector<AngleLayout> current =
        build && !loops.empty() ? build_layouts(0) : std::vector<AngleLayout>();
    std::vector<AngleLayout> next;
    for (std::size_t i = 0; i < loops.size(); ++i) {
      std::vector<detail::SweepJob<double>> jobs;
      for (std::size_t k = 0; k < loops[i].size(); ++k) {
        const BeamPlan& plan = *loops[i][k];
        const AngleLayout* layout = build ? &current[k] : &engine_->layouts[plan.beam];
        jobs.push_back({std::span(layout, 1), plan.windows, &engine_->Buffers(plan.x_major), {}});
      }
      if (build && i + 1 < loops.size()) jobs[0].alongside = [&] { next = build_layouts(i + 1); };
      detail::SweepJobs<double>(jobs, weight, blocked_b1, *engine_->pool);
      current = std::exchange(next, {});
      if (options_.progress) {
        options_.progress(0.5 * static_cast<double>(++swept) / static_cast<double>(loops.size()));
      }
    }
  };
  sweep(-dtheta);  // the old samples, with the old rates
  Apply(changes);
  sweep(dtheta);
  Compose();
  sums_unfinished_ = false;
  ++passes_since_anchor_;
  // Each pass rounds every touched sample twice, and cuts each stretch where the change has
  // decayed by e^-40 (times a state of at most the map's size).
  drift_estimate_ +=
      4.0 * params_.beams * options_.rays_per_cell * std::numeric_limits<double>::epsilon() +
      std::exp(-detail::kForgetDepth) * (grid_.width() + grid_.height());
  stats.drift_estimate = drift_estimate_;
  return stats;
}

}  // namespace fcmi
