#pragma once

#include <cstdint>
#include <optional>
#include <vector>

namespace fcmi {

// The family of parallel rays that covers the grid at one beam angle, the same for the full,
// incremental and field-of-view passes.
//
// Rays run along the "major" axis (x when |cos| >= |sin|, else y) and are spaced
// 1 / rays_per_cell cells apart along the "minor" axis. Rays of one phase are integer minor
// shifts of each other, so they share one geometry: a list of steps, one per major index in
// walk order (far end first), each holding up to three constant-rate pieces. Ray k's pieces
// lie in minor row k + piece.row. In every major column each ray of a phase samples exactly
// one cell and each cell is sampled by exactly one ray of the phase, at the ray point nearest
// the cell's centre.
struct LayoutPiece {
  std::int32_t row = 0;  // minor index for ray 0
  float width = 0.0F;    // length of the ray inside the piece, in cells
};

struct LayoutStep {
  std::int32_t major = 0;
  std::int32_t sample_row = 0;  // minor index, for ray 0, of the cell that gets the sample
  std::int32_t min_row = 0;     // smallest and largest piece row, for ray 0
  std::int32_t max_row = 0;
  std::uint8_t piece_count = 0;   // 1..3
  std::uint8_t sample_after = 0;  // the sample is the state after pieces[0..sample_after]
  bool repeats_first = false;     // two equal pieces of one cell with the sample between
  // The piece from the sampled cell's centre line to a column edge, or -1. Its width is the
  // same for every ray and phase of the angle, so phases that sample a cell can share its update.
  std::int8_t half_piece = -1;
  float sample_weight = 1.0F;  // share of the cell's value this sample carries
  LayoutPiece pieces[3];
};

// Whether two phases' steps of one column sample the same cells with half pieces of one
// width, so that one update of each cell's half piece serves both.
[[nodiscard]] inline bool SharesHalfPieces(const LayoutStep& a, const LayoutStep& b) {
  return a.half_piece >= 0 && b.half_piece >= 0 && a.sample_row == b.sample_row &&
         a.pieces[a.half_piece].width == b.pieces[b.half_piece].width;
}

// The rays k of a phase whose pieces in this step lie in some minor row of the grid:
// [first, last), those with 0 <= k + row < minor_size for a piece row.
struct RayRange {
  std::int32_t first = 0;
  std::int32_t last = 0;
};
[[nodiscard]] inline RayRange RaysInGrid(const LayoutStep& step, int minor_size) {
  return {-step.max_row, minor_size - step.min_row};
}

struct PhaseLayout {
  std::vector<LayoutStep> steps;  // walk order: from the far end towards the sensor
  std::int32_t ray_begin = 0;     // rays k in [ray_begin, ray_end) touch the grid
  std::int32_t ray_end = 0;
};

struct AngleLayout {
  double theta = 0.0;
  bool x_major = true;
  int major_size = 0;  // cells along the major axis
  int minor_size = 0;
  std::vector<PhaseLayout> phases;
};

// Where on its crossing a ray samples a cell.
enum class SampleRule {
  kNearestToCentre,  // the ray point nearest the cell centre, kept inside the cell
  kCentreLine,       // where the ray crosses the cell's centre line across the major axis
};

[[nodiscard]] bool IsXMajor(double theta);
// The axis of beam `beam` of `beams` (at 2 pi beam / beams), the same for theta and theta + pi
// (either axis is valid at 45 degrees, where rounding could pick differently for the two).
[[nodiscard]] bool BeamIsXMajor(int beam, int beams);

// Throws std::invalid_argument unless rays_per_cell is in 1..8, the layouts built.
void ValidateRaysPerCell(int rays_per_cell);

// Throws std::invalid_argument for a bad size or rays_per_cell outside 1..8. `x_major` forces
// the axis (either is valid at 45 degrees, where rounding could pick differently for theta
// and theta + pi); forcing the axis that is not theta's major one (beyond rounding at 45
// degrees) throws std::invalid_argument too. BeamIsXMajor always gives a valid choice.
[[nodiscard]] AngleLayout BuildAngleLayout(int width, int height, double theta, int rays_per_cell,
                                           SampleRule rule = SampleRule::kCentreLine,
                                           std::optional<bool> x_major = std::nullopt);

// The layout of theta + pi from that of theta (`layout`, built with the centre-line rule):
// the same lines walked the other way, so the same cells, pieces and samples with the steps
// and each step's pieces in reverse. `theta` is the new layout's angle.
[[nodiscard]] AngleLayout MirroredLayout(const AngleLayout& layout, double theta);

// The layout of beam `beam` of `beams` (at 2 pi beam / beams, on the BeamIsXMajor axis), the
// same for every pass. With an even number of beams and the centre-line rule, beam j and
// beam j + beams / 2 share their lines: the second half's layouts are the first half's
// mirrored, from `opposite` (beam j's layout) when given, which halves the building of a
// pair. Throws as BuildAngleLayout does.
[[nodiscard]] AngleLayout BuildBeamLayout(int width, int height, int beam, int beams,
                                          int rays_per_cell,
                                          SampleRule rule = SampleRule::kCentreLine,
                                          const AngleLayout* opposite = nullptr);

}  // namespace fcmi
