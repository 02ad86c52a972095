#include "apply_update.hpp"

namespace fcmi::server {

grpc::Status UpdateMap(ServiceContext& service, const v1::UpdateMapRequest& request,
                       v1::UpdateMapResponse* reply) {
  return Guarded([&] { reply->set_version(ApplyUpdate(service, request)); });
}

}  // namespace fcmi::server
