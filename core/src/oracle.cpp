#include "fcmi/oracle.hpp"

#include <bit>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "fcmi/cell_rates.hpp"
#include "fcmi/field_of_view.hpp"
#include "fcmi/number_text.hpp"
#include "fcmi/ray_trace.hpp"
#include "fcmi/surface.hpp"

namespace fcmi {

namespace {
struct Piece {
  std::size_t cell;
  double length;
};
}  // namespace

PoseEvaluator::PoseEvaluator(const OccupancyGrid& grid, const MiParams& params,
                             std::span<const float> information_weights)
    : geometry_(grid.geometry()),
      params_(params),
      rates_(ComputeCellRates<double>(grid, params)),
      weights_(information_weights.begin(), information_weights.end()) {
  ValidateInformationWeights(information_weights, geometry_);
}

PoseEvaluator::PoseEvaluator(const OccupancyGrid* borrowed, const MiParams& params)
    : geometry_(borrowed->geometry()), params_(params), borrowed_(borrowed) {
  Validate(params_);
}

PoseEvaluator PoseEvaluator::OverBorrowedGrid(const OccupancyGrid& grid, const MiParams& params) {
  return {&grid, params};
}

CellRate<double> PoseEvaluator::RateOf(std::size_t cell, LastRate& last) const {
  if (borrowed_ == nullptr) return rates_[cell];
  // Neighbouring cells of real maps mostly hold equal values: the rate is computed again only
  // where the value changes along the ray (compared as bits: unknown is a NaN).
  const float value = borrowed_->cells()[cell];
  const auto bits = std::bit_cast<std::uint32_t>(value);
  if (!last.valid || bits != last.bits) {
    last = {
        true, bits,
        MakeCellRate<double>(CellLambda(value, params_, geometry_.resolution), params_.ln_lambda)};
  }
  return last.rate;
}

double PoseEvaluator::BeamDensity(GridPoint start, double theta) const {
  thread_local std::vector<Piece> pieces;
  pieces.clear();
  TraceRay(geometry_, start, theta, [&](std::size_t cell, double length) {
    pieces.push_back({cell, length});
  });
  auto state = BeamState<double>::Blocked(params_.ln_lambda);
  LastRate last;
  // From the far end back to the pose (clang 14 cannot compile views::reverse here).
  for (std::size_t k = pieces.size(); k-- > 0;) {
    const Piece& piece = pieces[k];
    const double rho = weights_.empty() ? 1.0 : weights_[piece.cell];
    Advance(state, RateOf(piece.cell, last), piece.length, rho);
  }
  return pieces.empty() ? 0.0 : std::max(0.0, state.d1);
}

bool InFieldOfView(double theta, double heading, double fov) {
  // Bounds that fall on a beam within rounding count as on it, as in FieldOfViewWindow.
  if (IsFullCircle(fov)) return true;
  // However narrow the field, the beam along the heading is in it.
  const double from_heading = AngleDifference(theta, heading);
  if (std::abs(from_heading) <= kFieldOfViewTolerance) return true;
  double offset = std::fmod(from_heading + fov / 2.0 + kFieldOfViewTolerance, kFullCircle);
  if (offset < 0) offset += kFullCircle;
  return offset < fov;
}

double PoseEvaluator::Evaluate(GridPoint start, double heading, double fov, int beams) const {
  if (!std::isfinite(heading)) {
    throw std::invalid_argument("heading must be finite, got " + NumberText(heading));
  }
  (void)FieldOfViewWindow(1, fov);  // the range check every field of view gets
  const int n = beams > 0 ? beams : params_.beams;
  // As for MiParams: the field-of-view tolerance is far below the spacing of this many beams.
  if (n > kMaxBeams) {
    throw std::invalid_argument("beams must be in 1.." + std::to_string(kMaxBeams) + ", got " +
                                std::to_string(n));
  }
  const double dtheta = kFullCircle / n;
  double sum = 0.0;
  for (int j = 0; j < n; ++j) {
    const double theta = dtheta * j;
    if (InFieldOfView(theta, heading, fov)) sum += BeamDensity(start, theta);
  }
  return sum * dtheta;
}

double PoseEvaluator::EvaluateWorld(WorldPoint pose, double heading, double fov) const {
  // Headings are world angles; beams are laid out in the grid frame.
  return Evaluate(WorldToGrid(geometry_, pose), GridHeading(geometry_, heading), fov);
}

double PoseEvaluator::EvaluateCell(int x, int y, int beams) const {
  return Evaluate({x + 0.5, y + 0.5}, 0.0, kFullCircle, beams);
}

}  // namespace fcmi
