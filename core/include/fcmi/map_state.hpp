#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <unordered_map>
#include <vector>

#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"
#include "fcmi/ray_layout.hpp"
#include "fcmi/surface.hpp"

namespace fcmi {

class ThreadPool;

// New occupancy values for a rectangle of cells, row-major from cell (x, y).
struct CellPatch {
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
  std::vector<float> values;  // width * height probabilities in [0, 1] or kUnknown
};

struct CellValue {
  int x = 0;
  int y = 0;
  float value = 0.0F;
};

// Absolute values, so applying one update twice leaves the map as applying it once. Patches
// apply first, then cells, each in order.
struct MapUpdate {
  std::vector<CellPatch> patches;
  std::vector<CellValue> cells;
};

// Throws std::invalid_argument naming the first patch or cell that lies outside the grid, has
// the wrong number of values or holds a value that is neither a probability nor kUnknown.
void ValidateUpdate(const MapUpdate& update, const GridGeometry& geometry);

// Writes a validated update into a grid: patches, then cells, in order.
void ApplyUpdate(const MapUpdate& update, OccupancyGrid& grid);

struct MapStateOptions {
  // Worker threads when no pool is given; <= 0 means DefaultThreadCount().
  int threads = 0;
  ThreadPool* pool = nullptr;
  int rays_per_cell = 2;
  SampleRule sample_rule = SampleRule::kCentreLine;
  // Re-anchoring: a full recompute after this many incremental passes, or once the estimated
  // accumulated rounding error relative to the largest MI exceeds max_relative_drift.
  int max_incremental_passes = 500;
  double max_relative_drift = 1e-9;
  // A pass that would sweep more than this fraction of a full pass's work (scattered changes
  // touch most rays) runs as a full pass instead, which is then cheaper: an incremental ray-step
  // costs about 2.5 times a full pass's (narrow windows, two halves).
  double max_work_fraction = 0.35;
  // Incremental passes need every beam's ray layout (about beams x rays_per_cell x the longer
  // side x 48 bytes). Up to this size they are built once and kept; above it each pass builds
  // them again, a few at a time, which bounds the memory at the cost of some time per pass
  // (and a pass can then also fail for want of memory, as a sweep can).
  std::size_t max_kept_layout_bytes = std::size_t{256} << 20;
  // Called with the fraction done after each beam of a full pass (the first one included) and
  // each beam of an incremental pass. Something it throws abandons the pass and propagates (a
  // shutdown's way to stop a long pass); see Refresh for what the state is then.
  std::function<void(double)> progress;
};

struct RefreshStats {
  bool full = false;               // a full recompute rather than an incremental pass
  std::size_t merged_updates = 0;  // Submit calls merged into this pass
  std::size_t changed_cells = 0;   // cells whose value actually changed
  // Ray-steps an incremental pass sweeps (both halves) over a full pass's; for a full pass, the
  // fraction planned before it was chosen (at least max_work_fraction if planning stopped).
  double work_fraction = 0.0;
  double drift_estimate = 0.0;  // relative error bound accumulated since the last full pass
};

// A map, its per-cell rates and its current 360 degree MI surface (in double), kept up to
// date by incremental passes. Only the work a change affects is redone: for each angle, the
// rays that cross a changed cell, and on each ray the stretch from where its state stops
// depending on what lies before the change to where the change has died out (optical depth
// 40 on either side). Each pass subtracts the old samples of those stretches and adds the new.
//
// Submit may be called from any thread at any time, also while Refresh runs; updates queued
// meanwhile are merged into the next pass. Refresh, Recompute and the readers must not run
// concurrently with each other (a caller that needs that takes its own snapshot).
class MapState {
 public:
  // Computes the first surface. Throws std::invalid_argument for invalid parameters.
  MapState(OccupancyGrid grid, const MiParams& params, MapStateOptions options = {});
  ~MapState();
  MapState(MapState&& other) noexcept;
  MapState& operator=(MapState&& other) noexcept;
  MapState(const MapState&) = delete;
  MapState& operator=(const MapState&) = delete;

  // What a copy runs on. Not the source's pool, which the source may be using meanwhile (a
  // pool serves one caller at a time), nor its progress callback, which may refer to what the
  // source belongs to.
  struct CloneOptions {
    ThreadPool* pool =
        nullptr;  // none: a pool of its own of `threads` (<= 0: DefaultThreadCount())
    int threads = 0;
    std::function<void(double)> progress;
  };
  // A deep copy (grid, rates, surface), for what-if computations; the copy has no queue.
  [[nodiscard]] MapState Clone(CloneOptions options) const;

  // Validates (see ValidateUpdate) and queues an update.
  void Submit(const MapUpdate& update);
  // Queues information weights (conditioning, see SurfaceOptions::information_weights): per
  // cell, the probability in [0, 1] that it has not been measured. Applied by the next Refresh
  // as incrementally as an update. Throws std::invalid_argument for a cell outside the grid or
  // a weight outside [0, 1].
  void SubmitInformationWeights(const std::vector<CellValue>& weights);
  [[nodiscard]] bool HasPending() const;

  // Applies everything queued and brings the surface up to date. If it throws (a progress
  // callback, or want of memory), what it took from the queue goes back in, surface() stays the
  // last finished pass's, and the next Refresh recomputes in full: a pass abandoned half-way
  // leaves the per-angle sums half-subtracted, which no incremental pass could build on.
  RefreshStats Refresh();
  // A full recompute from the grid (re-anchoring). If it throws, the next Refresh recomputes.
  void Recompute();

  [[nodiscard]] const OccupancyGrid& grid() const { return grid_; }
  [[nodiscard]] const Surface<double>& surface() const { return surface_; }
  [[nodiscard]] const MiParams& params() const { return params_; }
  [[nodiscard]] int passes_since_anchor() const { return passes_since_anchor_; }
  // The bytes of the ray layouts kept between passes (0 when each pass builds them).
  [[nodiscard]] std::size_t kept_layout_bytes() const;
  // Empty until weights are first submitted; then one per cell, row-major.
  [[nodiscard]] std::span<const float> information_weights() const { return weights_; }

 private:
  struct Engine;
  struct CloneTag {};
  MapState(const MapState& other, CloneOptions options, CloneTag /*tag*/);
  struct Changes;
  [[nodiscard]] Changes TakeChanges();
  // Puts changes taken by a failed pass back, behind anything submitted since.
  void Requeue(Changes& changes);
  RefreshStats RefreshWith(const Changes& changes);
  void Apply(const Changes& changes);
  void Compose();

  OccupancyGrid grid_;
  MiParams params_;
  MapStateOptions options_;
  std::unique_ptr<Engine> engine_;
  Surface<double> surface_;
  std::vector<float> weights_;
  int passes_since_anchor_ = 0;
  double drift_estimate_ = 0.0;
  // Set while a pass changes the per-angle sums, cleared when it finishes: still set, the
  // sums are a failed pass's, and only a full recompute is right.
  bool sums_unfinished_ = false;

  struct Queue {
    std::mutex mutex;
    std::unordered_map<std::size_t, float> values;   // cell index -> latest value
    std::unordered_map<std::size_t, float> weights;  // cell index -> latest weight
    std::size_t updates = 0;
  };
  std::unique_ptr<Queue> queue_ = std::make_unique<Queue>();
};

}  // namespace fcmi
