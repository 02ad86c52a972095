#include "apply_update.hpp"

namespace fcmi::server {

grpc::Status StreamUpdates(ServiceContext& service, grpc::ServerContext& context,
                           grpc::ServerReader<v1::UpdateMapRequest>& reader,
                           v1::StreamUpdatesResponse* reply,
                           const std::function<grpc::Status(const std::string&)>& authorize) {
  return Guarded([&] {
    v1::UpdateMapRequest request;
    std::uint64_t applied = 0;
    while (reader.Read(&request)) {
      try {
        const grpc::Status allowed = authorize(request.map_id());
        if (!allowed.ok()) Fail(allowed.error_code(), allowed.error_message());
        reply->set_version(ApplyUpdate(service, request));
      } catch (...) {
        // Say which update failed, whatever failed it; the ones before it stay applied.
        const grpc::Status failed = StatusOfCurrentException();
        Fail(failed.error_code(),
             "update " + std::to_string(applied) + ": " + failed.error_message());
      }
      reply->set_updates(++applied);
    }
    Require(!context.IsCancelled(), grpc::StatusCode::CANCELLED,
            "the stream was cancelled after " + std::to_string(applied) + " updates");
  });
}

}  // namespace fcmi::server
