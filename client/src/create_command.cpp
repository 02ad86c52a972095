#include <cstdio>

#include "angles.hpp"
#include "fcmi/io/map_io.hpp"
#include "json_writer.hpp"
#include "map_options.hpp"
#include "progress_bar.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"
#include "upload.hpp"
#include "validators.hpp"

namespace fcmi::cli {

namespace {

class CreateCommand final : public RemoteCommand {
 public:
  explicit CreateCommand(CLI::App& app)
      : RemoteCommand(app, "create", "Create a map on the server from a map file") {
    AddMapId("Map ID: 1-64 of [A-Za-z0-9._-]");
    app_->add_option("map", path_, "map_server .yaml or .npy grid")->required();
    placement_.Add(*app_);
    app_->add_option("--beams", beams_, "Beams per 360 degree scan")
        ->check(ClosedRange(1, 100000))
        ->capture_default_str();
    app_->add_option("--ln-lambda", ln_lambda_, "ln of the noise rate")
        ->check(OpenClosedRange(0, 700))
        ->capture_default_str();
    app_->add_option("--unknown-prior", prior_, "Occupancy of unknown cells")
        ->check(ClosedRange(0, 1))
        ->capture_default_str();
    app_->add_option("--semantics", semantics_, "cell or metre")
        ->check(CLI::IsMember({"cell", "metre"}))
        ->capture_default_str();
    app_->add_option("--fov", fov_deg_, "The robots' field of view in degrees")
        ->check(OpenClosedRange(0, 360))
        ->capture_default_str();
    AddConnectionOptions();
  }

  int Run() override {
    const OccupancyGrid grid = io::LoadMap(path_, placement_.LoadOptions());
    Remote remote(remote_);
    v1::CreateMapRequest request = Request(grid);
    // Larger maps are streamed in bands after the create call, with a progress bar, each band
    // one update.
    const bool streamed = grid.cells().size() > CellsPerMessage(remote);
    if (!streamed) FillOccupancy(grid.cells(), request.mutable_cells());
    v1::MapInfo info;
    auto context = remote.Context();
    remote.Check(remote.stub().CreateMap(context.get(), request, &info), "create " + id_);
    if (streamed) info.set_version(UploadOrDelete(remote, grid));
    if (remote_.json) {
      JsonWriter json;
      json.BeginObject();
      WriteMapJson(json, info);
      json.EndObject();
      std::printf("%s\n", json.str().c_str());
    } else {
      std::printf("created %s\n", MapLine(info).c_str());
    }
    return kOk;
  }

 private:
  [[nodiscard]] v1::CreateMapRequest Request(const OccupancyGrid& grid) const {
    v1::CreateMapRequest request;
    request.set_map_id(id_);
    auto* g = request.mutable_geometry();
    g->set_width(static_cast<std::uint32_t>(grid.width()));
    g->set_height(static_cast<std::uint32_t>(grid.height()));
    g->set_resolution(grid.geometry().resolution);
    g->mutable_origin()->set_x(grid.geometry().origin.x);
    g->mutable_origin()->set_y(grid.geometry().origin.y);
    g->mutable_origin()->set_yaw(grid.geometry().origin.yaw);
    auto* s = request.mutable_settings();
    s->set_unknown_prior(prior_);
    s->set_semantics(semantics_ == "metre" ? v1::SEMANTICS_PER_METRE : v1::SEMANTICS_PER_CELL);
    s->mutable_sensor()->set_beams(static_cast<std::uint32_t>(beams_));
    s->mutable_sensor()->set_ln_lambda(ln_lambda_);
    s->mutable_sensor()->set_fov(fov_deg_ * kRadiansPerDegree);
    return request;
  }

  // Upload, and if it fails, the map it was filling deleted: a map with only some of its cells
  // would otherwise stay behind, and a second try would find its ID taken.
  std::uint64_t UploadOrDelete(Remote& remote, const OccupancyGrid& grid) const {
    try {
      return Upload(remote, grid);
    } catch (const RemoteError& e) {
      v1::DeleteMapRequest request;
      request.set_map_id(id_);
      v1::DeleteMapResponse reply;
      auto context = remote.Context();
      const bool deleted = remote.stub().DeleteMap(context.get(), request, &reply).ok();
      throw RemoteError(
          std::string(e.what()) + (deleted ? "; the partly uploaded map was deleted"
                                           : "; map " + id_ +
                                                 " holds only part of its cells: delete "
                                                 "it with 'fcmi delete " +
                                                 id_ + "'"),
          e.status());
    }
  }

  // Streams the cells in bands of rows; returns the version after the last band.
  std::uint64_t Upload(Remote& remote, const OccupancyGrid& grid) const {
    ProgressBar bar;
    v1::StreamUpdatesResponse reply;
    auto context = remote.Context();
    auto writer = remote.stub().StreamUpdates(context.get(), &reply);
    const auto width = static_cast<std::size_t>(grid.width());
    ForEachBand(grid.width(), grid.height(), CellsPerPatch(remote), [&](int y, int rows) {
      v1::UpdateMapRequest update;
      update.set_map_id(id_);
      v1::Patch* patch = update.add_patches();
      patch->set_y(static_cast<std::uint32_t>(y));
      patch->set_width(static_cast<std::uint32_t>(grid.width()));
      patch->set_height(static_cast<std::uint32_t>(rows));
      FillOccupancy(grid.cells().subspan(static_cast<std::size_t>(y) * width,
                                         static_cast<std::size_t>(rows) * width),
                    patch->mutable_cells());
      if (!writer->Write(update)) return false;
      if (bar.enabled()) bar.Update(static_cast<double>(y + rows) / grid.height());
      return true;
    });
    writer->WritesDone();
    remote.Check(writer->Finish(), "upload " + id_);
    bar.Finish();
    return reply.version();
  }

  MapPlacementOptions placement_;  // --resolution, --origin
  std::string path_;
  int beams_ = 200;
  double ln_lambda_ = 69.31471805599453;
  double prior_ = 0.5;
  std::string semantics_ = "cell";
  double fov_deg_ = 360.0;
};

}  // namespace

std::unique_ptr<Command> MakeCreateCommand(CLI::App& app) {
  return std::make_unique<CreateCommand>(app);
}

}  // namespace fcmi::cli
