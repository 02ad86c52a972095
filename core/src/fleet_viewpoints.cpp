// Conditioned, greedy viewpoint selection for several robots.
#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "fcmi/cell_rates.hpp"
#include "fcmi/field_of_view.hpp"
#include "fcmi/map_state.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"
#include "fcmi/ray_trace.hpp"
#include "fcmi/thread_pool.hpp"
#include "fcmi/viewpoints.hpp"
#include "viewpoint_selection.hpp"

namespace fcmi {

namespace {

// Below this transmittance a beam measures nothing more worth conditioning on.
constexpr double kNegligibleReach = 1e-6;

// The original map's per-cell rates and, per cell, the probability that no chosen scan has
// measured it: the information weight of the conditioned map. It starts from the weights the
// map already carries (empty: all 1), so that scans multiply into them.
class MeasurementBelief {
 public:
  MeasurementBelief(const OccupancyGrid& grid, const MiParams& params,
                    std::span<const float> prior_weights)
      : grid_(grid),
        lambda_(grid.geometry().CellCount()),
        not_measured_(prior_weights.begin(), prior_weights.end()),
        reach_(grid.geometry().CellCount(), 0.0),
        changed_(grid.geometry().CellCount(), 0) {
    if (not_measured_.empty()) not_measured_.assign(lambda_.size(), 1.0);
    const double resolution = grid.geometry().resolution;
    for (std::size_t i = 0; i < lambda_.size(); ++i) {
      lambda_[i] = CellLambda(grid.cells()[i], params, resolution);
    }
  }

  // Takes in a scan along `thetas` (grid frame) from `start`: a cell is measured with the
  // largest probability that one of the beams reaches it.
  void Scan(GridPoint start, std::span<const double> thetas) {
    std::vector<std::size_t> touched;
    for (const double theta : thetas) {
      double transmittance = 1.0;
      TraceRay(grid_.geometry(), start, theta, [&](std::size_t cell, double length) {
        if (transmittance < kNegligibleReach) return;
        if (reach_[cell] == 0.0) touched.push_back(cell);
        reach_[cell] = std::max(reach_[cell], transmittance);
        transmittance *= std::exp(-lambda_[cell] * length);
      });
    }
    for (const std::size_t cell : touched) {
      not_measured_[cell] *= 1.0 - reach_[cell];
      reach_[cell] = 0.0;
      if (changed_[cell] == 0) changed_cells_.push_back(cell);
      changed_[cell] = 1;
    }
  }

  // The new weights of the cells scans touched since the last call, each cell once: many
  // scans over the same cells (claims of robots standing together) take no more memory.
  std::vector<CellValue> TakeChanges() {
    std::vector<CellValue> weights;
    weights.reserve(changed_cells_.size());
    const auto width = static_cast<std::size_t>(grid_.width());
    for (const std::size_t cell : changed_cells_) {
      changed_[cell] = 0;
      weights.push_back({static_cast<int>(cell % width), static_cast<int>(cell / width),
                         static_cast<float>(not_measured_[cell])});
    }
    changed_cells_.clear();
    return weights;
  }

 private:
  const OccupancyGrid& grid_;
  std::vector<double> lambda_;
  std::vector<double> not_measured_;
  std::vector<double> reach_;          // of the scan being taken in, 0 elsewhere
  std::vector<std::uint8_t> changed_;  // 1 for the cells in changed_cells_

  std::vector<std::size_t> changed_cells_;  // since the last TakeChanges
};

// The beam angles (grid frame) of a scan with the given field of view at a grid heading.
std::vector<double> ScanAngles(int beams, double fov, double grid_heading) {
  const double dtheta = kFullCircle / beams;
  const BeamWindow window = FieldOfViewWindow(beams, fov);
  const int heading = IsFullCircle(fov) ? 0 : NearestHeadingIndex(beams, grid_heading);
  std::vector<double> thetas;
  for (int t = 0; t < window.count; ++t) {
    const int j = ((heading + window.first + t) % beams + beams) % beams;
    thetas.push_back(j * dtheta);
  }
  return thetas;
}

// The best allowed cell of a surface, or none.
template <typename T>
std::optional<std::size_t> BestCandidate(std::span<const T> mi,
                                         const std::vector<std::uint8_t>& mask,
                                         const GridGeometry& geometry,
                                         const detail::TakenPoints& taken) {
  std::optional<std::size_t> best;
  for (std::size_t i = 0; i < mi.size(); ++i) {
    if (mask[i] == 0 || !(mi[i] >= T(kLeastViewpointMi)) || (best && mi[i] <= mi[*best])) {
      continue;
    }
    const int x = static_cast<int>(i % static_cast<std::size_t>(geometry.width));
    const int y = static_cast<int>(i / static_cast<std::size_t>(geometry.width));
    if (taken.FarEnough(x, y)) best = i;
  }
  return best;
}

void ValidateFleet(const FleetOptions& fleet, const MiParams& params) {
  (void)FieldOfViewWindow(params.beams, fleet.fov);
  ValidateRaysPerCell(fleet.rays_per_cell);
  if (fleet.heading_step < 1 || fleet.heading_step > params.beams) {
    throw std::invalid_argument("heading step must be in 1.." + std::to_string(params.beams));
  }
  for (std::size_t i = 0; i < fleet.claimed.size(); ++i) {
    const ClaimedPose& c = fleet.claimed[i];
    if (!std::isfinite(c.position.x) || !std::isfinite(c.position.y) ||
        (c.heading && !std::isfinite(*c.heading))) {
      throw std::invalid_argument("claimed pose " + std::to_string(i) + " is not finite");
    }
    if (!IsFullCircle(fleet.fov) && !c.heading) {
      throw std::invalid_argument("claimed pose " + std::to_string(i) +
                                  " needs a heading when the field of view is limited");
    }
  }
}

}  // namespace

namespace {

// `state`, when given, is the map (with any information weights it carries); its surface is
// reused with 360 degree sensors.
std::vector<Viewpoint> SelectConditioned(const OccupancyGrid& grid, const MiParams& params,
                                         const MapState* state, const ViewpointQuery& query,
                                         const FleetOptions& fleet) {
  const GridGeometry& geometry = grid.geometry();
  detail::ValidateQuery(grid, query);
  ValidateFleet(fleet, params);
  const std::vector<std::uint8_t> mask = CandidateMask(grid, query.candidates);
  const bool limited = !IsFullCircle(fleet.fov);
  const std::span<const float> prior_weights =
      state != nullptr ? state->information_weights() : std::span<const float>{};
  MeasurementBelief belief(grid, params, prior_weights);
  detail::TakenPoints taken(geometry, query.min_separation_m);
  auto take_in = [&](GridPoint start, double grid_heading) {
    belief.Scan(start, ScanAngles(params.beams, fleet.fov, grid_heading));
    taken.Add(start);
  };
  // Claims first, then picks, each one unit of work.
  const double units = static_cast<double>(fleet.claimed.size()) + query.k;
  double units_done = 0;
  const auto report = [&](double share_of_unit) {
    if (fleet.progress) fleet.progress((units_done + share_of_unit) / units);
  };
  for (const ClaimedPose& claim : fleet.claimed) {
    report(0);
    take_in(grid.WorldToGrid(claim.position), GridHeading(geometry, claim.heading.value_or(0.0)));
    ++units_done;
  }
  // 360 degrees: a private copy of the map state, kept current incrementally. A limited field
  // of view: the best-heading sweep redone with the weights before each pick.
  bool built = false;  // outlives the state, whose passes ask it
  std::optional<MapState> conditioned;
  std::vector<float> weights;
  std::optional<ThreadPool> own_pool;
  ThreadPool* pool = fleet.pool;
  if (!limited && query.k > 0) {
    // Its passes report within the pick they serve (the first, building it, at the pick's
    // start), so that the caller can stop them.
    const auto within_pick = [&report, &built](double share) { report(built ? share : 0.0); };
    if (state != nullptr) {
      conditioned.emplace(state->Clone({.pool = pool, .progress = within_pick}));
    } else {
      MapStateOptions options;
      options.pool = pool;
      options.progress = within_pick;
      conditioned.emplace(grid, params, options);
    }
    built = true;
  } else if (limited) {
    weights.assign(prior_weights.begin(), prior_weights.end());
    if (weights.empty()) weights.assign(geometry.CellCount(), 1.0F);
    if (pool == nullptr) pool = &own_pool.emplace();  // one for every pick
  }
  std::vector<Viewpoint> picked;
  while (static_cast<int>(picked.size()) < query.k) {
    report(0);
    std::optional<std::size_t> best;
    std::optional<double> grid_heading;
    if (!limited) {
      conditioned->SubmitInformationWeights(belief.TakeChanges());
      conditioned->Refresh();
      best = BestCandidate<double>(conditioned->surface().mi, mask, geometry, taken);
      if (!best) break;
      picked.push_back({});
      picked.back().mi = conditioned->surface().mi[*best];
    } else {
      for (const CellValue& c : belief.TakeChanges()) {
        weights[geometry.Index(c.x, c.y)] = c.value;
      }
      SurfaceOptions options;
      options.information_weights = weights;
      options.pool = pool;
      options.rays_per_cell = fleet.rays_per_cell;
      if (fleet.progress) options.progress = report;
      const BestHeadingSurface surface =
          ComputeBestHeading(grid, params, fleet.fov, fleet.heading_step, options);
      best = BestCandidate<float>(surface.mi, mask, geometry, taken);
      if (!best) break;
      picked.push_back({});
      picked.back().mi = surface.mi[*best];
      grid_heading = BeamHeading(surface.heading_index[*best], params.beams);
      picked.back().heading = WorldHeading(geometry, *grid_heading);
    }
    Viewpoint& v = picked.back();
    v.cell_x = static_cast<int>(*best % static_cast<std::size_t>(geometry.width));
    v.cell_y = static_cast<int>(*best / static_cast<std::size_t>(geometry.width));
    v.world = grid.CellCentreWorld(v.cell_x, v.cell_y);
    take_in({v.cell_x + 0.5, v.cell_y + 0.5}, grid_heading.value_or(0.0));
    ++units_done;
  }
  if (fleet.progress) fleet.progress(1.0);  // also when fewer than k cells could be picked
  return picked;
}

}  // namespace

std::vector<Viewpoint> ConditionedViewpoints(const MapState& state, const ViewpointQuery& query,
                                             const FleetOptions& fleet) {
  return SelectConditioned(state.grid(), state.params(), &state, query, fleet);
}

std::vector<Viewpoint> ConditionedViewpoints(const OccupancyGrid& grid, const MiParams& params,
                                             const ViewpointQuery& query,
                                             const FleetOptions& fleet) {
  Validate(params);
  return SelectConditioned(grid, params, nullptr, query, fleet);
}

}  // namespace fcmi
