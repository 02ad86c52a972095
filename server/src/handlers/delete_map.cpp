#include "common.hpp"

namespace fcmi::server {

grpc::Status DeleteMap(ServiceContext& service, const v1::DeleteMapRequest& request) {
  return Guarded([&] {
    ValidateMapId(request.map_id());
    service.registry.Delete(request.map_id());
  });
}

}  // namespace fcmi::server
