#include "remote_format.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "angles.hpp"
#include "validators.hpp"

namespace fcmi::cli {

void WriteMapJson(JsonWriter& json, const v1::MapInfo& info) {
  json.String("map_id", info.map_id());
  json.Integer("width", info.geometry().width());
  json.Integer("height", info.geometry().height());
  json.Number("resolution", info.geometry().resolution());
  json.Number("origin_x", info.geometry().origin().x());
  json.Number("origin_y", info.geometry().origin().y());
  json.Number("origin_yaw", info.geometry().origin().yaw());
  json.Integer("beams", info.settings().sensor().beams());
  json.Number("ln_lambda", info.settings().sensor().ln_lambda());
  json.Number("fov", info.settings().sensor().fov());
  json.Number("unknown_prior", info.settings().unknown_prior());
  json.Integer("version", static_cast<long long>(info.version()));
  json.Integer("surface_version", static_cast<long long>(info.surface_version()));
  json.Bool("surface_ready", info.surface_ready());
  json.Integer("created_unix_ms", info.created_unix_ms());
}

std::string MapLine(const v1::MapInfo& info) {
  char surface[64];
  if (info.surface_ready()) {
    std::snprintf(surface, sizeof(surface), "surface %llu",
                  static_cast<unsigned long long>(info.surface_version()));
  } else {
    std::snprintf(surface, sizeof(surface), "surface pending");
  }
  char line[512];
  std::snprintf(line, sizeof(line), "%-24s %6u x %-6u %8.3g m/cell  version %llu (%s)",
                info.map_id().c_str(), info.geometry().width(), info.geometry().height(),
                info.geometry().resolution(), static_cast<unsigned long long>(info.version()),
                surface);
  return line;
}

std::string ViewpointTable(const v1::GetViewpointsResponse& reply) {
  std::string out;
  char line[256];
  std::snprintf(line, sizeof(line), "version %llu\n%4s  %12s  %12s  %13s  %12s\n",
                static_cast<unsigned long long>(reply.version()), "rank", "x (m)", "y (m)",
                "heading (deg)", "MI");
  out += line;
  for (int i = 0; i < reply.viewpoints_size(); ++i) {
    const v1::Viewpoint& v = reply.viewpoints(i);
    char heading[32] = "-";
    if (v.has_heading())
      std::snprintf(heading, sizeof(heading), "%.1f", v.heading() * kDegreesPerRadian);
    std::snprintf(line, sizeof(line), "%4d  %12.3f  %12.3f  %13s  %12.4g\n", i + 1, v.x(), v.y(),
                  heading, v.mi());
    out += line;
  }
  return out;
}

std::string ViewpointsJson(const std::string& map_id, const v1::GetViewpointsResponse& reply) {
  JsonWriter json;
  json.BeginObject();
  json.String("map_id", map_id);
  json.Integer("version", static_cast<long long>(reply.version()));
  json.BeginArray("viewpoints");
  for (int i = 0; i < reply.viewpoints_size(); ++i) {
    const v1::Viewpoint& v = reply.viewpoints(i);
    json.BeginObject();
    json.Integer("rank", i + 1);
    json.Number("x", v.x());
    json.Number("y", v.y());
    if (v.has_heading()) {
      json.Number("heading", v.heading());
    } else {
      json.Null("heading");
    }
    json.Number("mi", v.mi());
    json.Integer("cell_x", v.cell_x());
    json.Integer("cell_y", v.cell_y());
    json.EndObject();
  }
  json.EndArray();
  json.EndObject();
  return json.str();
}

std::vector<double> ParseNumbers(const std::string& text, std::size_t min, std::size_t max,
                                 const std::string& what) {
  std::vector<double> values;
  std::stringstream stream(text);
  std::string part;
  // getline yields no empty field after a final comma: "3,4," would pass as "3,4".
  if (!text.empty() && text.back() == ',') {
    throw UsageError(what + " '" + text + "': '' is not a number");
  }
  while (std::getline(stream, part, ',')) {
    std::size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(part, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != part.size() || !std::isfinite(v)) {
      throw UsageError(what + " '" + text + "': '" + part + "' is not a number");
    }
    values.push_back(v);
  }
  if (values.size() < min || values.size() > max) {
    throw UsageError(what + " '" + text + "' needs " + std::to_string(min) +
                     (min == max ? "" : " to " + std::to_string(max)) + " comma-separated numbers");
  }
  return values;
}

}  // namespace fcmi::cli
