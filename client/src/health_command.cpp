#include <cstdio>

#include "grpc/health/v1/health.grpc.pb.h"
#include "remote.hpp"
#include "remote_commands.hpp"

namespace fcmi::cli {

namespace {

class HealthCommand final : public RemoteCommand {
 public:
  explicit HealthCommand(CLI::App& app)
      : RemoteCommand(app, "health", "Check that the server is up and serving") {
    AddConnectionOptions();
  }
  int Run() override {
    Remote remote(remote_);
    auto health = grpc::health::v1::Health::NewStub(remote.channel());
    grpc::health::v1::HealthCheckResponse reply;
    auto context = remote.Context();
    remote.Check(health->Check(context.get(), {}, &reply), "health check");
    const bool serving = reply.status() == grpc::health::v1::HealthCheckResponse::SERVING;
    const std::string status =
        grpc::health::v1::HealthCheckResponse::ServingStatus_Name(reply.status());
    if (remote_.json) {
      std::printf("{\n  \"server\": \"%s\",\n  \"status\": \"%s\"\n}\n", remote_.server.c_str(),
                  status.c_str());
    } else {
      std::printf("%s %s\n", remote_.server.c_str(), status.c_str());
    }
    return serving ? kOk : kNotServing;
  }
};

}  // namespace

std::unique_ptr<Command> MakeHealthCommand(CLI::App& app) {
  return std::make_unique<HealthCommand>(app);
}

}  // namespace fcmi::cli
