#pragma once

#include <functional>
#include <span>
#include <string_view>
#include <vector>

#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"
#include "fcmi/ray_layout.hpp"

namespace fcmi {

class ThreadPool;

enum class Precision { kFloat32, kFloat64 };

struct SurfaceOptions {
  // Worker threads when no pool is given; <= 0 means DefaultThreadCount().
  int threads = 0;
  // Parallel rays per cell width along the minor axis. Each cell is sampled exactly this
  // many times per angle; 2 averages out most of the angular aliasing of thin beams.
  int rays_per_cell = 2;
  // Where each ray samples the cells it crosses.
  SampleRule sample_rule = SampleRule::kCentreLine;
  // Optional shared pool; when set, `threads` is ignored.
  ThreadPool* pool = nullptr;
  // Called from the calling thread with the fraction of work done, in [0, 1].
  std::function<void(double)> progress;
  // Empty, or one information weight in [0, 1] per cell, row-major: the probability that the
  // cell has not been measured yet (conditioning, see docs/definition.md). Must outlive the call.
  std::span<const float> information_weights;
};

// Throws std::invalid_argument unless `weights` is empty or holds one value in [0, 1] per cell.
void ValidateInformationWeights(std::span<const float> weights, const GridGeometry& geometry);

// The MI of a 360 degree scan from the centre of every cell, row-major like the grid.
template <typename T>
struct Surface {
  GridGeometry geometry;
  std::vector<T> mi;

  [[nodiscard]] T at(int x, int y) const { return mi[geometry.Index(x, y)]; }
};

// A double surface rounded to float, for storage and the wire.
[[nodiscard]] Surface<float> ToFloatSurface(const Surface<double>& surface);

// The fast FCMI pass (parallel-ray layout, SIMD, threads). Deterministic for a fixed input,
// whatever the thread count. Throws std::invalid_argument for invalid parameters.
[[nodiscard]] Surface<float> ComputeSurface(const OccupancyGrid& grid, const MiParams& params,
                                            const SurfaceOptions& options = {});
[[nodiscard]] Surface<double> ComputeSurfaceF64(const OccupancyGrid& grid, const MiParams& params,
                                                const SurfaceOptions& options = {});

// The passes keep the working memory of their last surfaces (at most 256 MiB) for the next
// ones of the same size, which then skip the page faults of fresh memory. This gives it back,
// for example after the last surface of a large map.
void ReleaseCachedMemory();

// Name of the SIMD instruction set the fast pass dispatches to on this CPU.
[[nodiscard]] const char* ActiveSimdTarget();
// Restricts the dispatch to the named target (as ActiveSimdTarget spells it, e.g. "AVX2") or
// narrower ones, to measure what each instruction set gives. False if the CPU lacks it.
bool LimitSimdTarget(std::string_view name);

}  // namespace fcmi
