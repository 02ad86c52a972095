#pragma once

#include "common.hpp"

namespace fcmi::server {

// Validates one update request and applies it; returns the new version. Throws RpcError.
std::uint64_t ApplyUpdate(ServiceContext& service, const v1::UpdateMapRequest& request);

}  // namespace fcmi::server
