#include <cstdio>
#include <filesystem>

#include "json_writer.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"
#include "surface_fetch.hpp"
#include "validators.hpp"
#include "viewpoint_request.hpp"

namespace fcmi::cli {

namespace {

class WatchCommand final : public RemoteCommand {
 public:
  explicit WatchCommand(CLI::App& app)
      : RemoteCommand(app, "watch", "Print each new version's top viewpoints as it arrives") {
    AddMapId();
    AddViewpointOptions(*app_, args_);
    app_->add_option("--png-dir", png_dir_, "Write one heatmap per version into this directory");
    app_->add_option("--count", count_, "Stop after this many versions (0: until interrupted)")
        ->check(AtLeast(0))
        ->capture_default_str();
    AddConnectionOptions();
  }

  int Run() override {
    Remote remote(remote_);
    if (!png_dir_.empty()) std::filesystem::create_directories(png_dir_);
    v1::WatchRequest request;
    *request.mutable_viewpoints() = ViewpointsRequest(id_, args_);
    // A watch runs until stopped: no deadline.
    grpc::ClientContext context;
    if (!remote_.token.empty()) context.AddMetadata("authorization", "Bearer " + remote_.token);
    auto reader = remote.stub().Watch(&context, request);
    v1::WatchEvent event;
    int seen = 0;
    while (reader->Read(&event)) {
      Print(event.viewpoints());
      if (!png_dir_.empty()) Picture(remote, event.viewpoints());
      std::fflush(stdout);
      if (count_ > 0 && ++seen >= count_) {
        context.TryCancel();
        break;
      }
    }
    const grpc::Status status = reader->Finish();
    if (count_ > 0 && seen >= count_) return kOk;
    remote.Check(status, "watch " + id_);
    return kOk;
  }

 private:
  void Print(const v1::GetViewpointsResponse& reply) const {
    if (remote_.json) {
      // One JSON object per line, so that a script can read the stream line by line.
      std::string line = ViewpointsJson(id_, reply);
      std::erase(line, '\n');
      std::printf("%s\n", line.c_str());
    } else {
      std::printf("%s\n", ViewpointTable(reply).c_str());
    }
  }

  void Picture(Remote& remote, const v1::GetViewpointsResponse& reply) const {
    v1::GetSurfaceRequest request;
    request.set_map_id(id_);
    const FetchedSurface surface = FetchSurface(remote, request);
    std::vector<Viewpoint> marks;
    for (const auto& v : reply.viewpoints()) {
      marks.push_back({static_cast<int>(v.cell_x()),
                       static_cast<int>(v.cell_y()),
                       {v.x(), v.y()},
                       v.mi(),
                       std::nullopt});
    }
    const std::string path = png_dir_ + "/" + id_ + "-v" + std::to_string(surface.version) + ".png";
    WriteSurfacePng(path, surface, FetchRegionGrid(remote, id_, surface.region), marks);
  }

  ViewpointArgs args_;
  std::string png_dir_;
  int count_ = 0;
};

}  // namespace

std::unique_ptr<Command> MakeWatchCommand(CLI::App& app) {
  return std::make_unique<WatchCommand>(app);
}

}  // namespace fcmi::cli
