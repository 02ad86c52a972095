#include "surface_fetch.hpp"

#include <cmath>

#include "fcmi/io/heatmap.hpp"

namespace fcmi::cli {

void AddChunk(const v1::SurfaceChunk& chunk, FetchedSurface& surface) {
  surface.version = chunk.version();
  surface.region = {static_cast<int>(chunk.region().x()), static_cast<int>(chunk.region().y()),
                    static_cast<int>(chunk.region().width()),
                    static_cast<int>(chunk.region().height())};
  if (chunk.first_row() == 0) {
    surface.mi.clear();
    surface.best_heading.clear();
  }
  if (!chunk.uint16_le().empty()) {
    const std::string& codes = chunk.uint16_le();
    for (std::size_t i = 0; i + 1 < codes.size(); i += 2) {
      const unsigned code = static_cast<unsigned char>(codes[i]) |
                            (static_cast<unsigned>(static_cast<unsigned char>(codes[i + 1])) << 8);
      surface.mi.push_back(static_cast<float>(code * chunk.scale()));
    }
  } else {
    surface.mi.insert(surface.mi.end(), chunk.values().begin(), chunk.values().end());
  }
  surface.best_heading.insert(surface.best_heading.end(), chunk.best_heading().begin(),
                              chunk.best_heading().end());
}

FetchedSurface FetchSurface(Remote& remote, const v1::GetSurfaceRequest& request) {
  auto context = remote.Context();
  auto reader = remote.stub().GetSurface(context.get(), request);
  FetchedSurface surface;
  v1::SurfaceChunk chunk;
  while (reader->Read(&chunk)) AddChunk(chunk, surface);
  remote.Check(reader->Finish(), "surface of " + request.map_id());
  return surface;
}

v1::Region RegionMessage(const CellRect& region) {
  v1::Region message;
  message.set_x(static_cast<std::uint32_t>(region.x));
  message.set_y(static_cast<std::uint32_t>(region.y));
  message.set_width(static_cast<std::uint32_t>(region.width));
  message.set_height(static_cast<std::uint32_t>(region.height));
  return message;
}

OccupancyGrid FetchRegionGrid(Remote& remote, const std::string& id, const CellRect& region) {
  v1::GetMapRequest request;
  request.set_map_id(id);
  request.set_include_cells(true);
  *request.mutable_region() = RegionMessage(region);
  v1::GetMapResponse reply;
  auto context = remote.Context();
  remote.Check(remote.stub().GetMap(context.get(), request, &reply), "get " + id);
  const auto& g = reply.info().geometry();
  const auto width = static_cast<int>(g.width());
  std::vector<float> cells;
  cells.reserve(static_cast<std::size_t>(region.width) * region.height);
  if (static_cast<std::size_t>(reply.cells().values_size()) != cells.capacity()) {
    throw std::runtime_error("the server sent " + std::to_string(reply.cells().values_size()) +
                             " cells of map " + id + " for a region of " +
                             std::to_string(cells.capacity()));
  }
  for (const float v : reply.cells().values()) {
    cells.push_back(v == -1.0F ? OccupancyGrid::kUnknown : v);
  }
  // The region's own geometry: its corner cell's world pose.
  GridGeometry full{width,
                    static_cast<int>(g.height()),
                    g.resolution(),
                    {g.origin().x(), g.origin().y(), g.origin().yaw()}};
  const WorldPoint corner =
      GridToWorld(full, {static_cast<double>(region.x), static_cast<double>(region.y)});
  const GridGeometry geometry{
      region.width, region.height, g.resolution(), {corner.x, corner.y, g.origin().yaw()}};
  return {geometry, std::move(cells)};
}

io::RgbImage RenderSurfaceHeatmap(const FetchedSurface& surface, const OccupancyGrid& region_grid,
                                  const std::vector<Viewpoint>& marks) {
  io::HeatmapOptions options;
  options.title = "MI (nat-cells), version " + std::to_string(surface.version);
  const Surface<float> s{region_grid.geometry(), surface.mi};
  // Marks in region coordinates.
  std::vector<Viewpoint> local;
  for (Viewpoint v : marks) {
    v.cell_x -= surface.region.x;
    v.cell_y -= surface.region.y;
    if (region_grid.geometry().Contains(v.cell_x, v.cell_y)) local.push_back(v);
  }
  return io::RenderHeatmap(s, region_grid, local, options);
}

void WriteSurfacePng(const std::string& path, const FetchedSurface& surface,
                     const OccupancyGrid& region_grid, const std::vector<Viewpoint>& marks) {
  io::WritePng(path, RenderSurfaceHeatmap(surface, region_grid, marks));
}

}  // namespace fcmi::cli
