#include <cstdio>
#include <string>

#include "json_writer.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"

namespace fcmi::cli {

namespace {

// The limits, read by reflection, so that one added to the protocol is printed without a change
// here. All are unsigned integers; a field of another type would be skipped.
template <typename Each>
void ForEachLimit(const v1::ServerLimits& limits, Each each) {
  using google::protobuf::FieldDescriptor;
  const auto* descriptor = v1::ServerLimits::GetDescriptor();
  const auto* reflection = v1::ServerLimits::GetReflection();
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const FieldDescriptor* field = descriptor->field(i);
    if (field->is_repeated()) continue;
    if (field->cpp_type() == FieldDescriptor::CPPTYPE_UINT64) {
      each(field->name(), reflection->GetUInt64(limits, field));
    } else if (field->cpp_type() == FieldDescriptor::CPPTYPE_UINT32) {
      each(field->name(), std::uint64_t{reflection->GetUInt32(limits, field)});
    }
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
        json.Unsigned(name, value);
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
