// list, get and delete: the map lifecycle beyond creation.
#include <cstdio>

#include "json_writer.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"

namespace fcmi::cli {

namespace {

class ListCommand final : public RemoteCommand {
 public:
  explicit ListCommand(CLI::App& app) : RemoteCommand(app, "list", "List the server's maps") {
    AddConnectionOptions();
  }
  int Run() override {
    Remote remote(remote_);
    std::vector<v1::MapInfo> maps;
    std::string token;
    do {
      v1::ListMapsRequest request;
      request.set_page_token(token);
      request.set_page_size(1000);
      v1::ListMapsResponse page;
      auto context = remote.Context();
      remote.Check(remote.stub().ListMaps(context.get(), request, &page), "list");
      maps.insert(maps.end(), page.maps().begin(), page.maps().end());
      token = page.next_page_token();
    } while (!token.empty());
    if (remote_.json) {
      JsonWriter json;
      json.BeginObject();
      json.BeginArray("maps");
      for (const auto& m : maps) {
        json.BeginObject();
        WriteMapJson(json, m);
        json.EndObject();
      }
      json.EndArray();
      json.EndObject();
      std::printf("%s\n", json.str().c_str());
    } else {
      for (const auto& m : maps) std::printf("%s\n", MapLine(m).c_str());
      if (maps.empty()) std::printf("no maps\n");
    }
    return kOk;
  }
};

class GetCommand final : public RemoteCommand {
 public:
  explicit GetCommand(CLI::App& app)
      : RemoteCommand(app, "get", "Show a map's metadata and version") {
    AddMapId();
    AddConnectionOptions();
  }
  int Run() override {
    Remote remote(remote_);
    const v1::MapInfo info = remote.MapInfoOf(id_);
    if (remote_.json) {
      JsonWriter json;
      json.BeginObject();
      WriteMapJson(json, info);
      json.EndObject();
      std::printf("%s\n", json.str().c_str());
    } else {
      std::printf("%s\n", MapLine(info).c_str());
    }
    return kOk;
  }
};

class DeleteCommand final : public RemoteCommand {
 public:
  explicit DeleteCommand(CLI::App& app)
      : RemoteCommand(app, "delete", "Delete a map and everything stored for it") {
    AddMapId();
    AddConnectionOptions();
  }
  int Run() override {
    Remote remote(remote_);
    v1::DeleteMapRequest request;
    request.set_map_id(id_);
    v1::DeleteMapResponse reply;
    auto context = remote.Context();
    remote.Check(remote.stub().DeleteMap(context.get(), request, &reply), "delete " + id_);
    if (remote_.json) {
      std::printf("{\n  \"deleted\": \"%s\"\n}\n", id_.c_str());
    } else {
      std::printf("deleted %s\n", id_.c_str());
    }
    return kOk;
  }
};

}  // namespace

std::unique_ptr<Command> MakeListCommand(CLI::App& app) {
  return std::make_unique<ListCommand>(app);
}
std::unique_ptr<Command> MakeGetCommand(CLI::App& app) { return std::make_unique<GetCommand>(app); }
std::unique_ptr<Command> MakeDeleteCommand(CLI::App& app) {
  return std::make_unique<DeleteCommand>(app);
}

}  // namespace fcmi::cli
