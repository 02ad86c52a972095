#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "fcmi/ray_layout.hpp"

namespace fcmi::detail {

// Per-cell rates of one axis class, stored major-line by major-line with `pad` blocked cells
// before and after each line, so whole vectors of rays can read past the grid's edge.
template <typename T>
struct RateLines {
  const T* lambda = nullptr;  // each points at (major 0, minor 0)
  const T* g = nullptr;
  std::ptrdiff_t stride = 0;  // elements between consecutive major lines
  // Optional information weights rho in [0, 1] (conditioning): a cell's information terms are
  // scaled by rho, its attenuation is not. nullptr means 1 everywhere.
  const T* weight = nullptr;
  // Optional, per major line: how many of its cells (padding not counted) could take one of
  // the kernel's shortcuts for clear or opaque cells (IsShortcutRate). In lines with none, the
  // kernel skips the test for them. nullptr: every line is tested.
  const std::int32_t* shortcut_cells = nullptr;
};

// The kernel's shortcuts: a piece is opaque beyond this s = lambda w (e^-s is exactly 0 in
// T), clear at or below this rate (every term but the translation is under 1e-18).
template <typename T>
inline constexpr T kOpaqueS = sizeof(T) == 4 ? T(104) : T(746);
template <typename T>
inline constexpr T kClearRate = T(1e-20);

// Whether a cell of this rate could be swept as clear or opaque without an exp (for some
// piece width up to the longest chord, sqrt 2): such cells make the kernel test for them.
template <typename T>
[[nodiscard]] constexpr bool IsShortcutRate(T lambda) {
  constexpr T kLongestChord = T(1.4142136);
  return (lambda <= kClearRate<T>) | (lambda * kLongestChord > kOpaqueS<T>);
}

template <typename T>
struct SweepTask {
  const PhaseLayout* phases = nullptr;  // all phases of one angle, swept in lockstep
  int phase_count = 0;
  RateLines<T> rates;
  T* out = nullptr;  // same layout as the rates; each sample adds weight * sample_weight * d1
  T weight = 0;      // the beam's angular width
  int minor_size = 0;
  int ray_first = 0;  // rays [ray_first, ray_last): at most kRayChunk, a multiple of 16
  int ray_last = 0;
  // Steps [step_begin, step_end) of every phase; the rays start blocked at step_begin.
  int step_begin = 0;
  int step_end = 0;
  T blocked_b1 = 0;  // b1 = d1 = 1 / Lambda of the blocked state
  // Per step from step_begin: the sample of the chunk's last ray when it falls on the next
  // chunk's first row (phases above the first can reach one row further); added by the caller
  // afterwards.
  T* spill = nullptr;
};

// Rays [0, rays), one per minor row, each crossing one piece of `width` in every major line
// 0..lines-1 in turn and adding weight * d1 after each into `out` (laid out like the rates):
// the kernel's piece code without a layout, as in a stand-alone loop of rays in lockstep. The
// benchmark measures the cost of one evaluation with it; tests check it against the recursion.
template <typename T>
struct StraightSweepTask {
  RateLines<T> rates;
  T* out = nullptr;
  T weight = 0;
  T width = 1;
  T blocked_b1 = 0;  // the state the rays start in
  int rays = 0;      // at most the minor size of the lines
  int lines = 0;
};

// Most rays per work item; work items are multiples of 16 rays, a multiple of every SIMD width.
inline constexpr int kRayChunk = 512;
// Blocked cells on each side of a major line: one vector plus one cell.
inline constexpr int kLinePad = 32;

void SweepRays(const SweepTask<float>& task);
void SweepRays(const SweepTask<double>& task);
void SweepStraightRays(const StraightSweepTask<float>& task);
void SweepStraightRays(const StraightSweepTask<double>& task);
const char* SweepTargetName();
// The kernel's float e^x for x <= 0 (exactly 0 below -87), as the sweeps run it, for tests.
void KernelExpNonPositive(std::span<const float> x, std::span<float> out);
// The kernel's float gamma(2, s) = 1 - e^-s (1 + s) for s >= 0, as the sweeps run it, for tests.
void KernelGamma2(std::span<const float> s, std::span<float> out);
bool LimitSweepTarget(std::string_view name);

}  // namespace fcmi::detail
