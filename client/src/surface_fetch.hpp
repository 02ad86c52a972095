#pragma once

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

// Reassembles the chunks of a GetSurface call (float32 or uint16).
[[nodiscard]] FetchedSurface FetchSurface(Remote& remote, const v1::GetSurfaceRequest& request);
// Adds one chunk to a surface being reassembled.
void AddChunk(const v1::SurfaceChunk& chunk, FetchedSurface& surface);

// The map's cells over a region, for drawing.
// The protocol's form of a region.
[[nodiscard]] v1::Region RegionMessage(const CellRect& region);

[[nodiscard]] OccupancyGrid FetchRegionGrid(Remote& remote, const std::string& id,
                                            const CellRect& region);

// A heatmap of a fetched surface over its map region, titled with the version, with the
// viewpoints ringed.
[[nodiscard]] io::RgbImage RenderSurfaceHeatmap(const FetchedSurface& surface,
                                                const OccupancyGrid& region_grid,
                                                const std::vector<Viewpoint>& marks);

// The same heatmap, written as a PNG.
void WriteSurfacePng(const std::string& path, const FetchedSurface& surface,
                     const OccupancyGrid& region_grid, const std::vector<Viewpoint>& marks);

}  // namespace fcmi::cli
