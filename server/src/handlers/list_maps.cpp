#include "common.hpp"

namespace fcmi::server {

namespace {
constexpr std::uint32_t kDefaultPage = 100;
constexpr std::uint32_t kMaxPage = 1000;
}  // namespace

grpc::Status ListMaps(ServiceContext& service, const v1::ListMapsRequest& request,
                      v1::ListMapsResponse* reply,
                      const std::function<bool(const std::string&)>& visible) {
  return Guarded([&] {
    Require(request.page_size() <= kMaxPage, grpc::StatusCode::INVALID_ARGUMENT,
            "page_size must be at most " + std::to_string(kMaxPage));
    // The page token is the last ID of the previous page.
    if (!request.page_token().empty()) ValidateMapId(request.page_token(), "page_token");
    const std::size_t size = request.page_size() == 0 ? kDefaultPage : request.page_size();
    // One more than the page tells whether another page follows.
    const auto maps = service.registry.List(request.page_token(), size + 1, visible);
    for (std::size_t i = 0; i < std::min(size, maps.size()); ++i) {
      FillInfo(*maps[i], reply->add_maps());
    }
    if (maps.size() > size) reply->set_next_page_token(maps[size - 1]->id());
  });
}

}  // namespace fcmi::server
