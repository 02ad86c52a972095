#pragma once

// Text and JSON renderings of server replies shared by the subcommands.

#include <string>
#include <vector>

#include "fcmi/v1/fcmi.pb.h"
#include "json_writer.hpp"

namespace fcmi::cli {

void WriteMapJson(JsonWriter& json, const v1::MapInfo& info);
[[nodiscard]] std::string MapLine(const v1::MapInfo& info);
// "rank x y heading MI" table, or JSON objects in an array named "viewpoints".
[[nodiscard]] std::string ViewpointTable(const v1::GetViewpointsResponse& reply);
// {"map_id": ..., "version": ..., "viewpoints": [...]}, indented over several lines.
std::string ViewpointsJson(const std::string& map_id, const v1::GetViewpointsResponse& reply);

// "x,y" or "x,y,z" into numbers; throws std::invalid_argument naming `what`.
[[nodiscard]] std::vector<double> ParseNumbers(const std::string& text, std::size_t min,
                                               std::size_t max, const std::string& what);

}  // namespace fcmi::cli
