#pragma once

#include <cmath>
#include <numbers>

namespace fcmi {

// How a cell's occupancy probability p becomes a vacancy v per cell length.
enum class Semantics {
  kPerCell,   // v = 1 - p: p is the chance that a beam is stopped within one cell
  kPerMetre,  // v = (1 - p) ^ resolution: p is per metre, so results do not depend on resolution
};

// The most beams a scan may have.
inline constexpr int kMaxBeams = 100000;

// Parameters of the mutual-information quantity (see docs/definition.md).
struct MiParams {
  // Beams of a 360 degree scan, at angles 2 pi j / beams.
  int beams = 200;
  // ln(Lambda), the log of the barely-distorted noise rate. The paper's 2^100.
  double ln_lambda = 100.0 * std::numbers::ln2;
  // Occupancy probability given to unknown cells. 0.5 is the occupancy-grid convention;
  // lower values favour frontiers, higher values favour large unseen volumes.
  double p_unknown = 0.5;
  Semantics semantics = Semantics::kPerCell;
};

// How Validate names the fields in its messages (a caller may use its own protocol's names).
struct ParamNames {
  const char* beams = "beams";
  const char* ln_lambda = "ln_lambda";
  const char* p_unknown = "p_unknown";
};

// Throws std::invalid_argument with a message naming the bad field.
void Validate(const MiParams& params, const ParamNames& names = {});

}  // namespace fcmi
