#include <cstdio>
#include <string>

#include "json_writer.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"

namespace fcmi::cli {

namespace {

// Every limit is an unsigned integer field: read them by reflection, so that one added to the
// protocol is printed without a change here.
template <typename Each>
void ForEachLimit(const v1::ServerLimits& limits, Each each) {
  const auto* descriptor = v1::ServerLimits::GetDescriptor();
  const auto* reflection = v1::ServerLimits::GetReflection();
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const auto* field = descriptor->field(i);
    const bool wide = field->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_UINT64;
    each(field->name(), wide ? reflection->GetUInt64(limits, field)
                             : std::uint64_t{reflection->GetUInt32(limits, field)});
  }
}

class InfoCommand final : public RemoteCommand {
 public:
  explicit InfoCommand(CLI::App& app)
      : RemoteCommand(app, "info",
                      "Show the server's release, compute threads and the limits on one call") {
    AddConnectionOptions();
  }
  int Run() override {
    Remote remote(remote_);
    const std::optional<v1::ServerInfo>& info = remote.ServerInfo();
    if (!info) {
      throw RemoteError("server info: the server at " + remote_.server +
                            " does not offer GetServerInfo (an older fcmi-server)",
                        kFailed);
    }
    if (remote_.json) {
      JsonWriter json;
      json.BeginObject();
      json.String("server", remote_.server);
      json.String("version", info->version());
      json.Integer("compute_threads", info->compute_threads());
      json.BeginObject("limits");
      ForEachLimit(info->limits(), [&](const std::string& name, std::uint64_t value) {
        json.Integer(name, static_cast<long long>(value));
      });
      json.EndObject();
      json.EndObject();
      std::printf("%s\n", json.str().c_str());
      return kOk;
    }
    std::printf("fcmi-server %s at %s, %u compute threads\n", info->version().c_str(),
                remote_.server.c_str(), info->compute_threads());
    ForEachLimit(info->limits(), [](const std::string& name, std::uint64_t value) {
      std::printf("  %-24s %llu\n", name.c_str(), static_cast<unsigned long long>(value));
    });
    return kOk;
  }
};

}  // namespace

std::unique_ptr<Command> MakeInfoCommand(CLI::App& app) {
  return std::make_unique<InfoCommand>(app);
}

}  // namespace fcmi::cli
