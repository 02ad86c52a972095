#include <cstdio>

#include "json_writer.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"
#include "viewpoint_request.hpp"

namespace fcmi::cli {

namespace {

class ViewpointsCommand final : public RemoteCommand {
 public:
  explicit ViewpointsCommand(CLI::App& app)
      : RemoteCommand(app, "viewpoints", "The best places to scan from, as a table or JSON") {
    AddMapId();
    AddViewpointOptions(*app_, args_);
    AddConnectionOptions();
  }
  int Run() override {
    Remote remote(remote_);
    v1::GetViewpointsResponse reply;
    auto context = remote.Context();
    remote.Check(remote.stub().GetViewpoints(context.get(), ViewpointsRequest(id_, args_), &reply),
                 "viewpoints of " + id_);
    if (remote_.json) {
      std::printf("%s\n", ViewpointsJson(id_, reply).c_str());
    } else {
      std::printf("%s", ViewpointTable(reply).c_str());
    }
    return kOk;
  }

 private:
  ViewpointArgs args_;
};

}  // namespace

std::unique_ptr<Command> MakeViewpointsCommand(CLI::App& app) {
  return std::make_unique<ViewpointsCommand>(app);
}

}  // namespace fcmi::cli
