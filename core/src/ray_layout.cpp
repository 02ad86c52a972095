#include "fcmi/ray_layout.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numbers>
#include <stdexcept>
#include <string>

namespace fcmi {

namespace {

// Pieces of one major column before the sample splits one of them, in walk order.
struct Segment {
  double from;  // major coordinate where the walk enters the piece
  double to;
  std::int32_t row;
};

struct PhaseGeometry {
  double offset;   // minor coordinate of ray 0 at major coordinate 0
  double slope;    // d minor / d major, in [-1, 1]
  double length;   // ray length per unit of major, sqrt(1 + slope^2)
  bool walk_down;  // the walk visits major indices from high to low
  SampleRule rule;
  int phases;

  [[nodiscard]] double Minor(double major) const { return offset + major * slope; }
  [[nodiscard]] std::int32_t RowAt(double major) const {
    return static_cast<std::int32_t>(std::floor(Minor(major)));
  }
};

int ColumnSegments(const PhaseGeometry& g, int major, Segment out[2]) {
  const double far = g.walk_down ? major + 1.0 : major;
  const double near = g.walk_down ? major : major + 1.0;
  const double lo = std::min(g.Minor(far), g.Minor(near));
  const double hi = std::max(g.Minor(far), g.Minor(near));
  const double crossing_minor = std::floor(lo) + 1.0;
  if (g.slope == 0.0 || crossing_minor >= hi) {
    out[0] = {far, near, g.RowAt(0.5 * (far + near))};
    return 1;
  }
  const double crossing = (crossing_minor - g.offset) / g.slope;
  out[0] = {far, crossing, g.RowAt(0.5 * (far + crossing))};
  out[1] = {crossing, near, g.RowAt(0.5 * (crossing + near))};
  return 2;
}

// The point of the ray nearest the centre of the cell it samples, kept inside that cell.
double SamplePoint(const PhaseGeometry& g, int major, std::int32_t row, const Segment* segments,
                   int count) {
  const double centre_line = major + 0.5;
  if (g.rule == SampleRule::kCentreLine) return centre_line;
  const double e = g.Minor(centre_line) - (row + 0.5);
  double foot = centre_line - e * g.slope / (1.0 + g.slope * g.slope);
  for (int i = 0; i < count; ++i) {
    if (segments[i].row != row) continue;
    const double lo = std::min(segments[i].from, segments[i].to);
    const double hi = std::max(segments[i].from, segments[i].to);
    foot = std::clamp(foot, lo, hi);
  }
  return foot;
}

// The phases' samples of a cell sit 1 / phases apart across the cell's centre line, two of
// them on either side of its centre. Tent weights interpolate them to the centre (they add up
// to 1 over the phases), which removes the first-order error of starting off-centre.
float SampleWeight(const PhaseGeometry& g, int major, std::int32_t row) {
  if (g.phases == 1) return 1.0F;
  const double offset = g.Minor(major + 0.5) - (row + 0.5);
  return static_cast<float>(std::max(0.0, 1.0 - g.phases * std::abs(offset)));
}

// Finds the piece of the sampled cell that runs from its centre line to a column edge and
// gives it exactly the half chord's width, which the geometry gives only up to rounding.
void MarkHalfPiece(const PhaseGeometry& g, LayoutStep& step) {
  if (g.rule != SampleRule::kCentreLine) return;
  const auto half = static_cast<float>(0.5 * g.length);
  for (int i = 0; i < step.piece_count; ++i) {
    LayoutPiece& piece = step.pieces[i];
    const bool at_edge = i == 0 || i == step.piece_count - 1;
    if (piece.row != step.sample_row || !at_edge || std::abs(piece.width - half) > 1e-5F * half) {
      continue;
    }
    piece.width = half;
    if (step.half_piece < 0) step.half_piece = static_cast<std::int8_t>(i);
  }
}

LayoutStep BuildStep(const PhaseGeometry& g, int major) {
  Segment segments[2];
  const int count = ColumnSegments(g, major, segments);
  LayoutStep step;
  step.major = major;
  step.sample_row = g.RowAt(major + 0.5);
  step.sample_weight = SampleWeight(g, major, step.sample_row);
  const double sample = SamplePoint(g, major, step.sample_row, segments, count);
  constexpr double kMinWidth = 1e-9;
  for (int i = 0; i < count; ++i) {
    const Segment& seg = segments[i];
    const double to_sample = std::abs(sample - seg.from);
    const double whole = std::abs(seg.to - seg.from);
    const bool holds_sample = seg.row == step.sample_row && to_sample <= whole;
    if (holds_sample && to_sample > kMinWidth && whole - to_sample > kMinWidth) {
      step.pieces[step.piece_count++] = {seg.row, static_cast<float>(to_sample * g.length)};
      step.sample_after = step.piece_count - 1;
      step.pieces[step.piece_count++] = {seg.row,
                                         static_cast<float>((whole - to_sample) * g.length)};
      continue;
    }
    step.pieces[step.piece_count++] = {seg.row, static_cast<float>(whole * g.length)};
    if (holds_sample) {
      // The sample sits on an end of this piece.
      step.sample_after = to_sample <= kMinWidth ? step.piece_count - 2 : step.piece_count - 1;
    }
  }
  MarkHalfPiece(g, step);
  step.repeats_first = step.piece_count == 2 && step.sample_after == 0 &&
                       step.pieces[0].row == step.pieces[1].row &&
                       step.pieces[0].width == step.pieces[1].width;
  step.min_row = step.max_row = step.pieces[0].row;
  for (int i = 1; i < step.piece_count; ++i) {
    step.min_row = std::min(step.min_row, step.pieces[i].row);
    step.max_row = std::max(step.max_row, step.pieces[i].row);
  }
  return step;
}

PhaseLayout BuildPhase(const PhaseGeometry& g, int major_size, int minor_size) {
  PhaseLayout phase;
  phase.steps.reserve(static_cast<std::size_t>(major_size));
  std::int32_t begin = 0;
  std::int32_t end = 0;
  for (int i = 0; i < major_size; ++i) {
    const int major = g.walk_down ? major_size - 1 - i : i;
    phase.steps.push_back(BuildStep(g, major));
    const RayRange rays = RaysInGrid(phase.steps.back(), minor_size);
    begin = i == 0 ? rays.first : std::min(begin, rays.first);
    end = i == 0 ? rays.last : std::max(end, rays.last);
  }
  phase.ray_begin = begin;
  phase.ray_end = end;
  return phase;
}

// A forced axis must be the angle's major one: the geometry needs |slope| <= 1, and clamping a
// steeper slope would silently build rays at another angle. Rounding may put theta and
// theta + pi at 45 degrees on either side, so a hair past 1 is allowed.
void CheckForcedAxis(double along, double across, bool x_major) {
  constexpr double kTolerance = 1e-9;
  if (!(std::abs(across) <= std::abs(along) * (1.0 + kTolerance))) {
    throw std::invalid_argument(std::string("layout forced to the ") + (x_major ? "x" : "y") +
                                " axis at an angle whose major axis is the other one");
  }
}

}  // namespace

bool IsXMajor(double theta) { return std::abs(std::cos(theta)) >= std::abs(std::sin(theta)); }

bool BeamIsXMajor(int beam, int beams) {
  const int lead = beams % 2 == 0 ? beam % (beams / 2) : beam;
  return IsXMajor(2.0 * std::numbers::pi / beams * lead);
}

void ValidateRaysPerCell(int rays_per_cell) {
  if (rays_per_cell < 1 || rays_per_cell > 8) {
    throw std::invalid_argument("rays_per_cell must be in 1..8");
  }
}

AngleLayout BuildAngleLayout(int width, int height, double theta, int rays_per_cell,
                             SampleRule rule, std::optional<bool> x_major) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("layout needs a non-empty grid");
  ValidateRaysPerCell(rays_per_cell);
  AngleLayout layout;
  layout.theta = theta;
  layout.x_major = x_major.value_or(IsXMajor(theta));
  layout.major_size = layout.x_major ? width : height;
  layout.minor_size = layout.x_major ? height : width;
  const double along = layout.x_major ? std::cos(theta) : std::sin(theta);
  const double across = layout.x_major ? std::sin(theta) : std::cos(theta);
  if (x_major) CheckForcedAxis(along, across, *x_major);
  // The clamp only absorbs rounding at 45 degrees.
  const double slope = std::clamp(across / along, -1.0, 1.0);
  for (int p = 0; p < rays_per_cell; ++p) {
    // Beams point along +direction, so the walk starts at the far end of that direction.
    const PhaseGeometry g{(p + 0.5) / rays_per_cell,
                          slope,
                          std::sqrt(1.0 + slope * slope),
                          along > 0.0,
                          rule,
                          rays_per_cell};
    layout.phases.push_back(BuildPhase(g, layout.major_size, layout.minor_size));
  }
  return layout;
}

namespace {
// A step walked the other way: the sample is between the same two pieces, and of two half
// pieces (a cell halved by its centre line) the first in the new order is still piece 0.
LayoutStep MirroredStep(const LayoutStep& step) {
  LayoutStep mirrored = step;
  const int n = step.piece_count;
  for (int i = 0; i < n; ++i) mirrored.pieces[i] = step.pieces[n - 1 - i];
  mirrored.sample_after = static_cast<std::uint8_t>(n - 2 - step.sample_after);
  if (step.half_piece >= 0) {
    const LayoutPiece& half = step.pieces[step.half_piece];
    const LayoutPiece& other = step.pieces[step.half_piece == 0 ? n - 1 : 0];
    const bool both = other.row == half.row && other.width == half.width;
    mirrored.half_piece = static_cast<std::int8_t>(both ? 0 : n - 1 - step.half_piece);
  }
  return mirrored;
}
}  // namespace

AngleLayout MirroredLayout(const AngleLayout& layout, double theta) {
  AngleLayout mirrored;
  mirrored.theta = theta;
  mirrored.x_major = layout.x_major;
  mirrored.major_size = layout.major_size;
  mirrored.minor_size = layout.minor_size;
  mirrored.phases.reserve(layout.phases.size());
  for (const PhaseLayout& phase : layout.phases) {
    PhaseLayout& out = mirrored.phases.emplace_back();
    out.ray_begin = phase.ray_begin;
    out.ray_end = phase.ray_end;
    out.steps.reserve(phase.steps.size());
    std::transform(phase.steps.rbegin(), phase.steps.rend(), std::back_inserter(out.steps),
                   MirroredStep);
  }
  return mirrored;
}

AngleLayout BuildBeamLayout(int width, int height, int beam, int beams, int rays_per_cell,
                            SampleRule rule, const AngleLayout* opposite) {
  const double theta = 2.0 * std::numbers::pi / beams * beam;
  const bool x_major = BeamIsXMajor(beam, beams);
  // Only the centre-line rule keeps every sample strictly between two pieces.
  if (beams % 2 != 0 || beam < beams / 2 || rule != SampleRule::kCentreLine) {
    return BuildAngleLayout(width, height, theta, rays_per_cell, rule, x_major);
  }
  if (opposite != nullptr) return MirroredLayout(*opposite, theta);
  const int lead = beam - beams / 2;
  return MirroredLayout(BuildAngleLayout(width, height, 2.0 * std::numbers::pi / beams * lead,
                                         rays_per_cell, rule, x_major),
                        theta);
}

}  // namespace fcmi
