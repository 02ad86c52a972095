#include "surface_fetch.hpp"

#include <cmath>
#include <optional>

#include "fcmi/io/heatmap.hpp"
#include "upload.hpp"

namespace fcmi::cli {

namespace {

// A surface reassembled chunk by chunk, each checked against the ones before it.
class SurfaceAssembly {
 public:
  explicit SurfaceAssembly(std::string what) : what_(std::move(what)) {}

  void Add(const v1::SurfaceChunk& chunk) {
    if (done_) Fail("a chunk arrived after the last one");
    const CellRect region{
        static_cast<int>(chunk.region().x()), static_cast<int>(chunk.region().y()),
        static_cast<int>(chunk.region().width()), static_cast<int>(chunk.region().height())};
    if (!started_) {
      CheckRegion(chunk.region());
      surface_.version = chunk.version();
      surface_.region = region;
    } else if (chunk.version() != surface_.version || !SameRegion(region, surface_.region)) {
      Fail("chunks of different versions or regions");
    }
    if (chunk.first_row() != next_row_) {
      Fail("rows from " + std::to_string(chunk.first_row()) + " where row " +
           std::to_string(next_row_) + " was next");
    }
    if (chunk.rows() > static_cast<std::uint32_t>(surface_.region.height) - next_row_) {
      Fail("more rows than the region's " + std::to_string(surface_.region.height));
    }
    const std::size_t cells = static_cast<std::size_t>(chunk.rows()) * surface_.region.width;
    AddValues(chunk, cells);
    if (!chunk.best_heading().empty() || (started_ && !surface_.best_heading.empty())) {
      CheckCount("best headings", static_cast<std::size_t>(chunk.best_heading_size()), cells);
      surface_.best_heading.insert(surface_.best_heading.end(), chunk.best_heading().begin(),
                                   chunk.best_heading().end());
    }
    started_ = true;
    next_row_ += chunk.rows();
    done_ = chunk.last();
  }

  // The whole surface, once the call has ended well.
  FetchedSurface Finish() {
    if (!done_) Fail("the stream ended before the chunk marked last");
    if (next_row_ != static_cast<std::uint32_t>(surface_.region.height)) {
      Fail(std::to_string(next_row_) + " rows of the region's " +
           std::to_string(surface_.region.height));
    }
    if (!surface_.best_heading.empty() && surface_.best_heading.size() != surface_.mi.size()) {
      Fail("best headings for only some rows");
    }
    return std::move(surface_);
  }

 private:
  [[noreturn]] void Fail(const std::string& problem) const {
    throw RemoteError("the server sent a malformed " + what_ + ": " + problem, kFailed);
  }

  static bool SameRegion(const CellRect& a, const CellRect& b) {
    return a.x == b.x && a.y == b.y && a.width == b.width && a.height == b.height;
  }

  void CheckRegion(const v1::Region& region) const {
    constexpr std::uint32_t kMaxSide = 1U << 30;  // as CellIndex: within an int
    if (region.width() == 0 || region.height() == 0 || region.width() > kMaxSide ||
        region.height() > kMaxSide || region.x() > kMaxSide || region.y() > kMaxSide) {
      Fail("region " + std::to_string(region.width()) + " x " + std::to_string(region.height()));
    }
  }

  void CheckCount(const char* what, std::size_t count, std::size_t cells) const {
    if (count != cells) {
      Fail(std::to_string(count) + " " + what + " for " + std::to_string(cells) + " cells");
    }
  }

  void AddValues(const v1::SurfaceChunk& chunk, std::size_t cells) {
    const std::string& codes = chunk.uint16_le();
    if (codes.empty()) {
      CheckCount("values", static_cast<std::size_t>(chunk.values_size()), cells);
      surface_.mi.insert(surface_.mi.end(), chunk.values().begin(), chunk.values().end());
      return;
    }
    if (!chunk.values().empty()) Fail("both float32 and uint16 values in one chunk");
    if (codes.size() % 2 != 0) Fail("an odd number of uint16 bytes");
    CheckCount("uint16 values", codes.size() / 2, cells);
    for (std::size_t i = 0; i < codes.size(); i += 2) {
      const unsigned code = static_cast<unsigned char>(codes[i]) |
                            (static_cast<unsigned>(static_cast<unsigned char>(codes[i + 1])) << 8);
      surface_.mi.push_back(static_cast<float>(code * chunk.scale()));
    }
  }

  std::string what_;
  FetchedSurface surface_;
  bool started_ = false;  // a chunk has been added
  std::uint32_t next_row_ = 0;
  bool done_ = false;  // the chunk marked last has been added
};

// One GetMap reply of the rows [y, y + rows) of `region`.
v1::GetMapResponse FetchBand(Remote& remote, const std::string& id, const CellRect& region, int y,
                             int rows) {
  v1::GetMapRequest request;
  request.set_map_id(id);
  request.set_include_cells(true);
  *request.mutable_region() = RegionMessage({region.x, region.y + y, region.width, rows});
  v1::GetMapResponse reply;
  auto context = remote.Context();
  remote.Check(remote.stub().GetMap(context.get(), request, &reply), "get " + id);
  const std::size_t cells = static_cast<std::size_t>(region.width) * static_cast<std::size_t>(rows);
  if (static_cast<std::size_t>(reply.cells().values_size()) != cells) {
    throw RemoteError("the server sent " + std::to_string(reply.cells().values_size()) +
                          " cells of map " + id + " for a region of " + std::to_string(cells),
                      kFailed);
  }
  return reply;
}

// The region's cells, band by band, once.
RegionCells FetchBands(Remote& remote, const std::string& id, const CellRect& region) {
  std::vector<float> cells;
  cells.reserve(static_cast<std::size_t>(region.width) * static_cast<std::size_t>(region.height));
  std::optional<v1::GridGeometry> geometry;
  RegionCells result;
  ForEachBand(region.width, region.height, CellsPerMessage(remote), [&](int y, int rows) {
    const v1::GetMapResponse reply = FetchBand(remote, id, region, y, rows);
    const std::uint64_t version = reply.info().version();
    result.first_version = geometry ? std::min(result.first_version, version) : version;
    result.last_version = geometry ? std::max(result.last_version, version) : version;
    if (!geometry) geometry = reply.info().geometry();
    for (const float v : reply.cells().values()) {
      cells.push_back(v == -1.0F ? OccupancyGrid::kUnknown : v);
    }
    return true;
  });
  const v1::GridGeometry& g = *geometry;
  // The region's own geometry: its corner cell's world pose.
  const GridGeometry full{static_cast<int>(g.width()),
                          static_cast<int>(g.height()),
                          g.resolution(),
                          {g.origin().x(), g.origin().y(), g.origin().yaw()}};
  const WorldPoint corner =
      GridToWorld(full, {static_cast<double>(region.x), static_cast<double>(region.y)});
  const GridGeometry local{
      region.width, region.height, g.resolution(), {corner.x, corner.y, g.origin().yaw()}};
  result.grid = OccupancyGrid(local, std::move(cells));
  return result;
}

}  // namespace

FetchedSurface FetchSurface(Remote& remote, const v1::GetSurfaceRequest& request) {
  auto context = remote.Context();
  auto reader = remote.stub().GetSurface(context.get(), request);
  SurfaceAssembly assembly("surface of " + request.map_id());
  v1::SurfaceChunk chunk;
  while (reader->Read(&chunk)) assembly.Add(chunk);
  remote.Check(reader->Finish(), "surface of " + request.map_id());
  return assembly.Finish();
}

v1::Region RegionMessage(const CellRect& region) {
  v1::Region message;
  message.set_x(static_cast<std::uint32_t>(region.x));
  message.set_y(static_cast<std::uint32_t>(region.y));
  message.set_width(static_cast<std::uint32_t>(region.width));
  message.set_height(static_cast<std::uint32_t>(region.height));
  return message;
}

RegionCells FetchRegionGrid(Remote& remote, const std::string& id, const CellRect& region) {
  constexpr int kTries = 3;
  RegionCells cells = FetchBands(remote, id, region);
  for (int tries = 1; tries < kTries && cells.first_version != cells.last_version; ++tries) {
    cells = FetchBands(remote, id, region);
  }
  return cells;
}

std::string SurfaceHeatmapTitle(std::uint64_t surface_version, const RegionCells& walls) {
  std::string title = "MI (nat-cells), version " + std::to_string(surface_version);
  if (walls.first_version != walls.last_version) {
    title += ", walls from versions " + std::to_string(walls.first_version) + "-" +
             std::to_string(walls.last_version);
  } else if (walls.first_version != surface_version) {
    title += ", walls from version " + std::to_string(walls.first_version);
  }
  return title;
}

io::RgbImage RenderSurfaceHeatmap(const FetchedSurface& surface, const RegionCells& walls,
                                  const std::vector<Viewpoint>& marks) {
  io::HeatmapOptions options;
  options.title = SurfaceHeatmapTitle(surface.version, walls);
  const OccupancyGrid& region_grid = walls.grid;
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
                     const RegionCells& walls, const std::vector<Viewpoint>& marks) {
  io::WritePng(path, RenderSurfaceHeatmap(surface, walls, marks));
}

}  // namespace fcmi::cli
