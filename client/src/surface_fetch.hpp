#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "fcmi/grid.hpp"
#include "fcmi/io/heatmap.hpp"
#include "fcmi/viewpoints.hpp"
#include "remote.hpp"

namespace fcmi::cli {

// A surface as the server streamed it.
struct FetchedSurface {
  std::uint64_t version = 0;
  CellRect region;
  std::vector<float> mi;            // region, row-major
  std::vector<float> best_heading;  // empty unless the best-heading surface
};

// Reassembles the chunks of a GetSurface call (float32 or uint16), checking that they tile the
// region once, in order, and end with the one marked last. Throws RemoteError.
[[nodiscard]] FetchedSurface FetchSurface(Remote& remote, const v1::GetSurfaceRequest& request);

// The protocol's form of a region.
[[nodiscard]] v1::Region RegionMessage(const CellRect& region);

// A map's cells over a region, for drawing, with the map versions they were read at: a large
// region comes in bands of rows, and the map may change between two of them.
struct RegionCells {
  OccupancyGrid grid;
  std::uint64_t first_version = 0;  // the oldest band's
  std::uint64_t last_version = 0;   // the newest band's
};

// Fetches the cells in bands that fit the server's message limit (CellsPerMessage); bands of
// different versions are fetched again a few times before they are returned as they are. Throws
// RemoteError.
[[nodiscard]] RegionCells FetchRegionGrid(Remote& remote, const std::string& id,
                                          const CellRect& region);

// "MI (nat-cells), version N", naming the walls' version(s) where they are not the surface's.
[[nodiscard]] std::string SurfaceHeatmapTitle(std::uint64_t surface_version,
                                              const RegionCells& walls);

// A heatmap of a fetched surface over its map region, titled with the version(s), with the
// viewpoints ringed.
[[nodiscard]] io::RgbImage RenderSurfaceHeatmap(const FetchedSurface& surface,
                                                const RegionCells& walls,
                                                const std::vector<Viewpoint>& marks);

// The same heatmap, written as a PNG.
void WriteSurfacePng(const std::string& path, const FetchedSurface& surface,
                     const RegionCells& walls, const std::vector<Viewpoint>& marks);

}  // namespace fcmi::cli
