#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>

#include "fcmi/io/output_files.hpp"
#include "json_writer.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"
#include "surface_fetch.hpp"
#include "validators.hpp"
#include "viewpoint_request.hpp"

namespace fcmi::cli {

namespace {

// Reads a watch's events on its own thread and keeps only the newest one not yet taken: a
// consumer slower than the changes (drawing pictures, say) skips to the latest version
// instead of working through the events the transport had already buffered.
class LatestEvent {
 public:
  LatestEvent(grpc::ClientContext& context, grpc::ClientReader<v1::WatchEvent>& reader)
      : context_(context), thread_([this, &reader] { ReadAll(reader); }) {}
  // Ends the call first if it is still open, so that an early exit cannot leave the thread
  // waiting for events forever; a call that ended keeps its own status.
  ~LatestEvent() {
    {
      const std::scoped_lock lock(mutex_);
      if (!ended_) context_.TryCancel();
    }
    thread_.join();
  }
  LatestEvent(const LatestEvent&) = delete;
  LatestEvent& operator=(const LatestEvent&) = delete;

  // The newest event, waiting for one; nullopt once the stream has ended.
  std::optional<v1::WatchEvent> Take() {
    std::unique_lock lock(mutex_);
    arrived_.wait(lock, [&] { return latest_.has_value() || ended_; });
    return std::exchange(latest_, std::nullopt);
  }

 private:
  void ReadAll(grpc::ClientReader<v1::WatchEvent>& reader) {
    v1::WatchEvent event;
    while (reader.Read(&event)) {
      const std::scoped_lock lock(mutex_);
      latest_ = event;
      arrived_.notify_one();
    }
    const std::scoped_lock lock(mutex_);
    ended_ = true;
    arrived_.notify_one();
  }

  grpc::ClientContext& context_;
  std::mutex mutex_;
  std::condition_variable arrived_;
  std::optional<v1::WatchEvent> latest_;
  bool ended_ = false;
  std::thread thread_;  // last: it starts once the rest is ready
};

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
    // Before the watch: its pictures come long after the first table.
    if (!png_dir_.empty()) io::CheckOutputDirectory(png_dir_);
    Remote remote(remote_);
    v1::WatchRequest request;
    *request.mutable_viewpoints() = ViewpointsRequest(id_, args_);
    // A watch runs until stopped: no deadline on the call, but --timeout for the connection.
    remote.WaitForConnection();
    grpc::ClientContext context;
    remote.Authorize(context);
    auto reader = remote.stub().Watch(&context, request);
    int seen = 0;
    {
      LatestEvent events(context, *reader);
      while (const std::optional<v1::WatchEvent> event = events.Take()) {
        Print(event->viewpoints());
        if (!png_dir_.empty()) Picture(remote, request, event->viewpoints());
        CheckStandardOutput();  // a reader gone for good ends the watch
        if (count_ > 0 && ++seen >= count_) break;
      }
    }  // the reading thread has finished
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

  void Picture(Remote& remote, const v1::WatchRequest& watch,
               const v1::GetViewpointsResponse& reply) const {
    v1::GetSurfaceRequest request;
    request.set_map_id(id_);
    // The surface the viewpoints were picked on: with a limited field of view, the best
    // heading's.
    if (watch.viewpoints().has_field_of_view()) {
      *request.mutable_field_of_view() = watch.viewpoints().field_of_view();
    }
    const FetchedSurface surface = FetchSurface(remote, request);
    // The server serves only its newest surface: when this reader has fallen behind, that is
    // not the surface these viewpoints were picked on, and a picture would mix two versions.
    if (surface.version != reply.version()) {
      std::fprintf(stderr, "fcmi: note: no picture of version %llu: the map is at version %llu\n",
                   static_cast<unsigned long long>(reply.version()),
                   static_cast<unsigned long long>(surface.version));
      return;
    }
    std::vector<Viewpoint> marks;
    for (const auto& v : reply.viewpoints()) {
      marks.push_back({static_cast<int>(v.cell_x()),
                       static_cast<int>(v.cell_y()),
                       {v.x(), v.y()},
                       v.mi(),
                       std::nullopt});
    }
    // Made only now: a watch that fails before its first picture leaves no directory behind.
    std::filesystem::create_directories(png_dir_);
    const std::string path = png_dir_ + "/" + id_ + "-v" + std::to_string(reply.version()) + ".png";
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
