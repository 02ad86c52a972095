#pragma once

// The ray layouts of beam groups, kept for the next surfaces of the same map size: a layout
// depends on the grid's size, the angle and the layout options only, and building those of a
// small map took 6% of its one-thread surface (13% at 100 x 100), more on two threads.

#include <cstddef>
#include <memory>
#include <span>
#include <vector>

#include "fcmi/ray_layout.hpp"

namespace fcmi::detail {

struct LayoutOptions {
  int rays_per_cell = 2;
  SampleRule sample_rule = SampleRule::kCentreLine;
};

// The layouts of beams `group` (indices of `beams` around the circle) on a width x height grid,
// in the given axis class: from the cache, or built and kept (at most 64 MiB of layouts, the
// least recently used given back first).
[[nodiscard]] std::shared_ptr<const std::vector<AngleLayout>> GroupLayouts(
    std::span<const int> group, int beams, int width, int height, const LayoutOptions& options,
    bool x_major);

// Gives back the memory of the kept layouts.
void ReleaseCachedLayouts();

// The bytes of steps the cache keeps.
[[nodiscard]] std::size_t CachedLayoutBytes();

// The most the cache keeps.
inline constexpr std::size_t kMaxCachedLayoutBytes = std::size_t{64} << 20;

}  // namespace fcmi::detail
