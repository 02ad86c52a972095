#include "apply_update.hpp"

namespace fcmi::server {

std::uint64_t ApplyUpdate(ServiceContext& service, const v1::UpdateMapRequest& request) {
  ValidateMapId(request.map_id());
  const auto entry = service.registry.Find(request.map_id());
  MapUpdate update = ToUpdate(request, entry->config().geometry, service.limits);
  std::optional<std::uint64_t> expected;
  if (request.has_expected_version()) expected = request.expected_version();
  return service.registry.Update(entry, std::move(update), expected);
}

}  // namespace fcmi::server
