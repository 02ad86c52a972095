#include <cmath>
#include <cstdio>
#include <optional>

#include "fcmi/grid.hpp"
#include "fcmi/io/error.hpp"
#include "fcmi/io/map_io.hpp"
#include "fcmi/number_text.hpp"
#include "fcmi/oracle.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"
#include "upload.hpp"
#include "validators.hpp"

namespace fcmi::cli {

namespace {

class UpdateCommand final : public RemoteCommand {
 public:
  explicit UpdateCommand(CLI::App& app)
      : RemoteCommand(app, "update", "Write patches or cells into a map; prints the new version") {
    AddMapId();
    app_->add_option("--patch", patches_,
                     "Patch file (.npy, map_server .yaml, or a PGM/PNG image); repeatable");
    app_->add_option("--at", at_, "Cell x,y of the patches' corner (default 0,0)");
    app_->add_option("--at-world", at_world_, "World x,y in metres of the patches' corner");
    app_->add_option("--cell", cells_,
                     "One cell x,y,p (p in [0, 1], or -1 for unknown); repeatable");
    app_->add_flag("--stream", stream_,
                   "Send each patch file as its own update over one stream (high rate)");
    expected_ = app_->add_option("--expected-version", expected_version_,
                                 "Apply only if the map is at this version");
    AddConnectionOptions();
  }

  int Run() override {
    if (patches_.empty() && cells_.empty()) throw UsageError("give --patch files or --cell values");
    if (!at_.empty() && !at_world_.empty()) throw UsageError("give --at or --at-world, not both");
    if (stream_ && !cells_.empty()) throw UsageError("--stream sends patch files only");
    Remote remote(remote_);
    std::vector<v1::UpdateMapRequest> updates;
    for (const std::string& file : patches_) {
      const OccupancyGrid patch = LoadPatchFile(file);
      const bool placed_by_file = io::IsMapYaml(file);
      if (placed_by_file) CheckPatchFrame(MapGeometry(remote), patch, file);
      const auto [x, y] = !at_.empty() || !at_world_.empty() || !placed_by_file
                              ? Corner(remote)
                              : CornerOfPatch(MapGeometry(remote), patch, file);
      v1::UpdateMapRequest update = NewRequest();
      AddPatch(update, patch, x, y);
      updates.push_back(std::move(update));
    }
    if (!stream_) updates = {Merged(updates)};
    const std::uint64_t version = stream_ ? Stream(remote, updates) : Send(remote, updates[0]);
    if (remote_.json) {
      std::printf("{\n  \"map_id\": \"%s\",\n  \"version\": %llu\n}\n", id_.c_str(),
                  static_cast<unsigned long long>(version));
    } else {
      std::printf("%s version %llu\n", id_.c_str(), static_cast<unsigned long long>(version));
    }
    return kOk;
  }

 private:
  [[nodiscard]] v1::UpdateMapRequest NewRequest() const {
    v1::UpdateMapRequest request;
    request.set_map_id(id_);
    return request;
  }

  // All patches and the --cell values in one request.
  [[nodiscard]] v1::UpdateMapRequest Merged(
      const std::vector<v1::UpdateMapRequest>& patches) const {
    v1::UpdateMapRequest request = NewRequest();
    for (const auto& p : patches) *request.add_patches() = p.patches(0);
    std::vector<float> values;
    for (const std::string& cell : cells_) {
      const std::vector<double> v = ParseNumbers(cell, 3, 3, "--cell");
      request.mutable_cells()->add_x(CellIndex(v[0], "--cell '" + cell + "'"));
      request.mutable_cells()->add_y(CellIndex(v[1], "--cell '" + cell + "'"));
      if (v[2] != -1.0 && !IsValidOccupancy(static_cast<float>(v[2]))) {
        throw UsageError("--cell '" + cell +
                         "': the occupancy must be a probability in [0, 1], or -1 for unknown");
      }
      values.push_back(v[2] == -1.0 ? OccupancyGrid::kUnknown : static_cast<float>(v[2]));
    }
    if (!values.empty()) FillOccupancy(values, request.mutable_cells()->mutable_cells());
    if (expected_->count() > 0) request.set_expected_version(expected_version_);
    return request;
  }

  static void AddPatch(v1::UpdateMapRequest& request, const OccupancyGrid& patch, int x, int y) {
    v1::Patch* p = request.add_patches();
    p->set_x(static_cast<std::uint32_t>(x));
    p->set_y(static_cast<std::uint32_t>(y));
    p->set_width(static_cast<std::uint32_t>(patch.width()));
    p->set_height(static_cast<std::uint32_t>(patch.height()));
    FillOccupancy(patch.cells(), p->mutable_cells());
  }

  // The patches' corner in cells: --at, or --at-world through the map's geometry.
  std::pair<int, int> Corner(Remote& remote) {
    if (!at_.empty()) {
      const std::vector<double> v = ParseNumbers(at_, 2, 2, "--at");
      return {static_cast<int>(CellIndex(v[0], "--at")), static_cast<int>(CellIndex(v[1], "--at"))};
    }
    if (at_world_.empty()) return {0, 0};
    const std::vector<double> v = ParseNumbers(at_world_, 2, 2, "--at-world");
    const GridGeometry& map = MapGeometry(remote);
    const GridPoint p = OnGridLines(WorldToGrid(map, {v[0], v[1]}));
    if (!(p.x >= 0.0 && p.y >= 0.0 && p.x < map.width && p.y < map.height)) {
      throw UsageError("--at-world " + at_world_ + " lies outside the map (cell " +
                       NumberText(p.x) + ", " + NumberText(p.y) + " of " +
                       std::to_string(map.width) + " x " + std::to_string(map.height) + ")");
    }
    return {static_cast<int>(std::floor(p.x)), static_cast<int>(std::floor(p.y))};
  }

  // The map's geometry, fetched once (without its cells).
  const GridGeometry& MapGeometry(Remote& remote) {
    if (map_geometry_) return *map_geometry_;
    const v1::MapInfo info = remote.MapInfoOf(id_);
    const auto& g = info.geometry();
    return map_geometry_.emplace(GridGeometry{static_cast<int>(g.width()),
                                              static_cast<int>(g.height()),
                                              g.resolution(),
                                              {g.origin().x(), g.origin().y(), g.origin().yaw()}});
  }

  // A world point's grid coordinates, those within a millionth of a cell of a grid line moved
  // onto it: 0.3 m at 0.1 m per cell is the corner of cell 3, not 2.9999999999999996.
  static GridPoint OnGridLines(GridPoint p) {
    auto snap = [](double v) {
      const double line = std::round(v);
      return std::abs(v - line) <= kOnGridLine ? line : v;
    };
    return {snap(p.x), snap(p.y)};
  }
  static constexpr double kOnGridLine = 1e-6;

  // A map_server patch states its resolution and yaw: they must be the map's, as the server
  // takes a patch cell for a map cell.
  static void CheckPatchFrame(const GridGeometry& map, const OccupancyGrid& patch,
                              const std::string& file) {
    const GridGeometry& own = patch.geometry();
    if (std::abs(own.resolution - map.resolution) > 1e-9 * map.resolution) {
      throw io::MapError(file + ": resolution " + NumberText(own.resolution) +
                         " m/cell is not the map's " + NumberText(map.resolution) +
                         " m/cell; resample the patch to the map's resolution");
    }
    if (std::abs(AngleDifference(own.origin.yaw, map.origin.yaw)) > 1e-9) {
      throw io::MapError(file + ": origin yaw " + NumberText(own.origin.yaw) +
                         " rad is not the map's " + NumberText(map.origin.yaw) + " rad");
    }
  }

  // Where a map_server patch's origin puts it: on a cell corner of the map, inside it.
  static std::pair<int, int> CornerOfPatch(const GridGeometry& map, const OccupancyGrid& patch,
                                           const std::string& file) {
    const Origin& origin = patch.geometry().origin;
    const GridPoint p = OnGridLines(WorldToGrid(map, {origin.x, origin.y}));
    const std::string where = "its origin (" + NumberText(origin.x) + ", " + NumberText(origin.y) +
                              ") is at cell " + NumberText(p.x) + ", " + NumberText(p.y) +
                              " of the map";
    if (p.x != std::floor(p.x) || p.y != std::floor(p.y)) {
      throw io::MapError(file + ": " + where +
                         ", not on a cell corner; give --at or --at-world to place it");
    }
    if (!(p.x >= 0.0 && p.y >= 0.0 && p.x < map.width && p.y < map.height)) {
      throw io::MapError(file + ": " + where + ", outside its " + std::to_string(map.width) +
                         " x " + std::to_string(map.height) + " cells");
    }
    return {static_cast<int>(p.x), static_cast<int>(p.y)};
  }

  std::uint64_t Send(Remote& remote, const v1::UpdateMapRequest& request) const {
    v1::UpdateMapResponse reply;
    auto context = remote.Context();
    remote.Check(remote.stub().UpdateMap(context.get(), request, &reply), "update " + id_);
    return reply.version();
  }

  std::uint64_t Stream(Remote& remote, const std::vector<v1::UpdateMapRequest>& updates) const {
    v1::StreamUpdatesResponse reply;
    auto context = remote.Context();
    auto writer = remote.stub().StreamUpdates(context.get(), &reply);
    for (std::size_t i = 0; i < updates.size(); ++i) {
      v1::UpdateMapRequest update = updates[i];
      // The stream applies in order: the first update carries the version the map must have.
      if (i == 0 && expected_->count() > 0) update.set_expected_version(expected_version_);
      if (!writer->Write(update)) break;
    }
    writer->WritesDone();
    remote.Check(writer->Finish(), "update " + id_);
    return reply.version();
  }

  CLI::Option* expected_ = nullptr;
  std::vector<std::string> patches_;
  std::vector<std::string> cells_;
  std::string at_;
  std::string at_world_;
  bool stream_ = false;
  std::uint64_t expected_version_ = 0;
  std::optional<GridGeometry> map_geometry_;
};

}  // namespace

std::unique_ptr<Command> MakeUpdateCommand(CLI::App& app) {
  return std::make_unique<UpdateCommand>(app);
}

}  // namespace fcmi::cli
