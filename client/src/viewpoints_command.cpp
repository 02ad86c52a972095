#include <cstdio>

#include "json_writer.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"
#include "viewpoint_request.hpp"

namespace fcmi::cli {

namespace {

class ViewpointsCommand final : public Command {
 public:
  explicit ViewpointsCommand(CLI::App& app)
      : app_(app.add_subcommand("viewpoints", "The best places to scan from, as a table or JSON")) {
    app_->add_option("id", id_, "Map ID")->required();
    AddViewpointOptions(*app_, args_);
    AddRemoteOptions(*app_, remote_);
  }
  [[nodiscard]] bool selected() const override { return app_->parsed(); }
  int Run() override {
    Remote remote(remote_);
    v1::GetViewpointsResponse reply;
    auto context = remote.Context();
    remote.Check(remote.stub().GetViewpoints(context.get(), ViewpointsRequest(id_, args_), &reply),
                 "viewpoints of " + id_);
    if (remote_.json) {
      JsonWriter json;
      json.BeginObject();
      json.String("map_id", id_);
      WriteViewpointsJson(json, reply);
      json.EndObject();
      std::printf("%s\n", json.str().c_str());
    } else {
      std::printf("%s", ViewpointTable(reply).c_str());
    }
    return kOk;
  }

 private:
  CLI::App* app_;
  RemoteOptions remote_;
  ViewpointArgs args_;
  std::string id_;
};

}  // namespace

std::unique_ptr<Command> MakeViewpointsCommand(CLI::App& app) {
  return std::make_unique<ViewpointsCommand>(app);
}

}  // namespace fcmi::cli
