#include "convert.hpp"

#include <cmath>
#include <limits>

#include "fcmi/number_text.hpp"

namespace fcmi::server {

namespace {
using grpc::StatusCode;

constexpr std::size_t kMaxIdLength = 64;
// The most a v1::Viewpoint takes in a reply: four doubles, two uint32s, tags and its length.
constexpr std::uint64_t kMaxViewpointBytes = 4 * 9 + 2 * 6 + 2;

std::string Str(std::uint64_t v) { return std::to_string(v); }

float OccupancyOrUnknown(float value) { return value == -1.0F ? OccupancyGrid::kUnknown : value; }

}  // namespace

void Fail(grpc::StatusCode code, const std::string& message) { throw RpcError(code, message); }

void ValidateMapId(const std::string& id, const std::string& field) {
  Require(!id.empty() && id.size() <= kMaxIdLength, StatusCode::INVALID_ARGUMENT,
          field + " must be 1 to 64 characters, got " + Str(id.size()));
  for (const char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    Require(ok, StatusCode::INVALID_ARGUMENT,
            field + " may only hold letters, digits, '.', '_' and '-'");
  }
  Require(id.front() != '.' && id.front() != '-', StatusCode::INVALID_ARGUMENT,
          field + " must not start with '.' or '-'");
}

GridGeometry ToGeometry(const v1::GridGeometry& g, const ServerLimits& limits) {
  Require(g.width() > 0 && g.height() > 0, StatusCode::INVALID_ARGUMENT,
          "geometry.width and geometry.height must be positive");
  const std::uint64_t cells = std::uint64_t{g.width()} * g.height();
  Require(cells <= limits.max_cells_per_map, StatusCode::RESOURCE_EXHAUSTED,
          "geometry: " + Str(cells) + " cells exceed the limit of " +
              Str(limits.max_cells_per_map) + " per map");
  // A surface is sent in chunks of whole rows (ServerLimits::MaxSide).
  const std::uint32_t max_side = limits.MaxSide();
  Require(g.width() <= max_side && g.height() <= max_side, StatusCode::INVALID_ARGUMENT,
          "geometry: " + Str(g.width()) + " x " + Str(g.height()) + " cells; a side may have at " +
              "most " + Str(max_side) + " cells on this server");
  Require(std::isfinite(g.resolution()) && g.resolution() > 0.0, StatusCode::INVALID_ARGUMENT,
          "geometry.resolution must be a positive number of metres");
  Require(std::isfinite(g.origin().x()) && std::isfinite(g.origin().y()) &&
              std::isfinite(g.origin().yaw()),
          StatusCode::INVALID_ARGUMENT, "geometry.origin must be finite");
  GridGeometry geometry{static_cast<int>(g.width()),
                        static_cast<int>(g.height()),
                        g.resolution(),
                        {g.origin().x(), g.origin().y(), g.origin().yaw()}};
  try {
    ValidateGeometry(geometry);
  } catch (const std::invalid_argument& e) {
    Fail(StatusCode::INVALID_ARGUMENT, std::string("geometry: ") + e.what());
  }
  return geometry;
}

MapConfig ToConfig(const v1::CreateMapRequest& request, const ServerLimits& limits) {
  Require(request.has_geometry(), StatusCode::INVALID_ARGUMENT, "geometry is required");
  MapConfig config;
  config.geometry = ToGeometry(request.geometry(), limits);
  const v1::MapSettings& s = request.settings();
  if (s.has_unknown_prior()) config.params.p_unknown = s.unknown_prior();
  config.params.semantics =
      s.semantics() == v1::SEMANTICS_PER_METRE ? Semantics::kPerMetre : Semantics::kPerCell;
  Require(v1::Semantics_IsValid(s.semantics()), StatusCode::INVALID_ARGUMENT,
          "settings.semantics is not a known value");
  const v1::SensorSettings& sensor = s.sensor();
  // The default counts against the limit too: the server may be started below it.
  const bool beams_given = sensor.beams() != 0;
  const std::uint64_t beams =
      beams_given ? sensor.beams() : static_cast<std::uint64_t>(config.params.beams);
  Require(beams <= limits.max_beams, StatusCode::INVALID_ARGUMENT,
          beams_given ? "settings.sensor.beams " + Str(beams) + " exceeds the limit of " +
                            Str(limits.max_beams)
                      : "settings.sensor.beams is unset and its default of " + Str(beams) +
                            " beams is above this server's limit of " + Str(limits.max_beams) +
                            ": set at most " + Str(limits.max_beams));
  config.params.beams = static_cast<int>(beams);
  if (sensor.ln_lambda() != 0.0) config.params.ln_lambda = sensor.ln_lambda();
  try {
    Validate(config.params, {.beams = "settings.sensor.beams",
                             .ln_lambda = "settings.sensor.ln_lambda",
                             .p_unknown = "settings.unknown_prior"});
  } catch (const std::invalid_argument& e) {
    Fail(StatusCode::INVALID_ARGUMENT, e.what());
  }
  config.fov = ToFieldOfViewAngle(sensor.fov(), config, "settings.sensor.fov");
  return config;
}

void FillGeometry(const GridGeometry& geometry, v1::GridGeometry* out) {
  out->set_width(static_cast<std::uint32_t>(geometry.width));
  out->set_height(static_cast<std::uint32_t>(geometry.height));
  out->set_resolution(geometry.resolution);
  out->mutable_origin()->set_x(geometry.origin.x);
  out->mutable_origin()->set_y(geometry.origin.y);
  out->mutable_origin()->set_yaw(geometry.origin.yaw);
}

void FillSettings(const MapConfig& config, v1::MapSettings* settings) {
  settings->set_unknown_prior(config.params.p_unknown);
  settings->set_semantics(config.params.semantics == Semantics::kPerMetre ? v1::SEMANTICS_PER_METRE
                                                                          : v1::SEMANTICS_PER_CELL);
  settings->mutable_sensor()->set_beams(static_cast<std::uint32_t>(config.params.beams));
  settings->mutable_sensor()->set_ln_lambda(config.params.ln_lambda);
  settings->mutable_sensor()->set_fov(config.fov);
}

std::vector<float> ToOccupancy(const v1::CellValues& cells, std::size_t count,
                               const std::string& field) {
  std::vector<float> out;
  // Checked before the values are given memory: a few bytes claiming a large patch take none.
  auto expect_count = [&](std::size_t got) {
    Require(got == count, StatusCode::INVALID_ARGUMENT,
            field + " has " + Str(got) + " values, expected " + Str(count));
    out.resize(count);
  };
  switch (cells.encoding_case()) {
    case v1::CellValues::kOccupancy: {
      const auto& values = cells.occupancy().values();
      expect_count(static_cast<std::size_t>(values.size()));
      for (std::size_t i = 0; i < count; ++i) {
        const float v = OccupancyOrUnknown(values[static_cast<int>(i)]);
        Require(IsValidOccupancy(v), StatusCode::INVALID_ARGUMENT,
                field + ".occupancy[" + Str(i) + "] = " + NumberText(values[static_cast<int>(i)]) +
                    " is neither in [0, 1] nor unknown (-1)");
        out[i] = v;
      }
      break;
    }
    case v1::CellValues::kRosInt8: {
      const std::string& bytes = cells.ros_int8();
      expect_count(bytes.size());
      for (std::size_t i = 0; i < count; ++i) {
        const auto raw = static_cast<std::int8_t>(bytes[i]);
        const std::optional<float> p = OccupancyFromRosInt8(raw);
        Require(
            p.has_value(), StatusCode::INVALID_ARGUMENT,
            field + ".ros_int8[" + Str(i) + "] = " + std::to_string(raw) + " is outside -1..100");
        out[i] = *p;
      }
      break;
    }
    case v1::CellValues::kLogOdds: {
      const auto& values = cells.log_odds().values();
      expect_count(static_cast<std::size_t>(values.size()));
      for (std::size_t i = 0; i < count; ++i) {
        const float l = values[static_cast<int>(i)];
        Require(!std::isnan(l), StatusCode::INVALID_ARGUMENT,
                field + ".log_odds[" + Str(i) + "] is NaN");
        out[i] = OccupancyFromLogOdds(l);
      }
      break;
    }
    case v1::CellValues::ENCODING_NOT_SET:
      Fail(StatusCode::INVALID_ARGUMENT, field + " holds no values (set one encoding)");
  }
  return out;
}

MapUpdate ToUpdate(const v1::UpdateMapRequest& request, const GridGeometry& geometry,
                   const ServerLimits& limits) {
  // An empty update would still take a version, and look to its readers like a change.
  Require(request.patches_size() > 0 || request.has_cells(), StatusCode::INVALID_ARGUMENT,
          "the update changes nothing: give patches or cells");
  Require(static_cast<std::uint64_t>(request.patches_size()) <= limits.max_patches_per_update,
          StatusCode::RESOURCE_EXHAUSTED,
          "patches: " + Str(request.patches_size()) + " patches exceed the limit of " +
              Str(limits.max_patches_per_update) +
              " per update (--max-patches-per-update): merge them, or send them as cells");
  MapUpdate update;
  for (int i = 0; i < request.patches_size(); ++i) {
    const v1::Patch& p = request.patches(i);
    const std::string name = "patches[" + std::to_string(i) + "]";
    Require(p.width() > 0 && p.height() > 0, StatusCode::INVALID_ARGUMENT,
            name + ": width and height must be positive");
    // A patch that cannot fit the map is malformed, however the limit is set.
    Require(std::uint64_t{p.x()} + p.width() <= static_cast<std::uint64_t>(geometry.width) &&
                std::uint64_t{p.y()} + p.height() <= static_cast<std::uint64_t>(geometry.height),
            StatusCode::INVALID_ARGUMENT,
            name + ": " + Str(p.width()) + " x " + Str(p.height()) + " at (" + Str(p.x()) + ", " +
                Str(p.y()) + ") does not fit in the " + Str(geometry.width) + " x " +
                Str(geometry.height) + " map");
    const std::uint64_t cells = std::uint64_t{p.width()} * p.height();
    Require(cells <= limits.max_patch_cells, StatusCode::RESOURCE_EXHAUSTED,
            name + ": " + Str(cells) + " cells exceed the patch limit of " +
                Str(limits.max_patch_cells));
    update.patches.push_back({static_cast<int>(p.x()), static_cast<int>(p.y()),
                              static_cast<int>(p.width()), static_cast<int>(p.height()),
                              ToOccupancy(p.cells(), cells, name + ".cells")});
  }
  if (request.has_cells()) {
    const v1::SparseCells& sparse = request.cells();
    Require(sparse.x_size() == sparse.y_size(), StatusCode::INVALID_ARGUMENT,
            "cells: x has " + Str(sparse.x_size()) + " entries and y " + Str(sparse.y_size()));
    const auto count = static_cast<std::size_t>(sparse.x_size());
    Require(count > 0, StatusCode::INVALID_ARGUMENT,
            "cells lists no cells: give their cells.x, cells.y and values in cells.cells, or "
            "leave cells unset");
    Require(count <= limits.max_patch_cells, StatusCode::RESOURCE_EXHAUSTED,
            "cells: " + Str(count) + " cells exceed the limit of " + Str(limits.max_patch_cells));
    const std::vector<float> values =
        ToOccupancy(sparse.cells(), count, "cells.cells (the values of the cells listed)");
    for (std::size_t i = 0; i < count; ++i) {
      const auto x = sparse.x(static_cast<int>(i));
      const auto y = sparse.y(static_cast<int>(i));
      Require(x < static_cast<std::uint32_t>(geometry.width) &&
                  y < static_cast<std::uint32_t>(geometry.height),
              StatusCode::INVALID_ARGUMENT,
              "cells[" + Str(i) + "] = (" + Str(x) + ", " + Str(y) + ") lies outside the " +
                  Str(geometry.width) + " x " + Str(geometry.height) + " map");
      update.cells.push_back({static_cast<int>(x), static_cast<int>(y), values[i]});
    }
  }
  return update;
}

CellRect ToRegion(const v1::Region& region, bool present, const GridGeometry& geometry,
                  const std::string& field) {
  if (!present) return {0, 0, geometry.width, geometry.height};
  Require(region.width() > 0 && region.height() > 0, StatusCode::INVALID_ARGUMENT,
          field + ": width and height must be positive");
  Require(
      std::uint64_t{region.x()} + region.width() <= static_cast<std::uint64_t>(geometry.width) &&
          std::uint64_t{region.y()} + region.height() <=
              static_cast<std::uint64_t>(geometry.height),
      StatusCode::INVALID_ARGUMENT,
      field + ": " + Str(region.width()) + " x " + Str(region.height()) + " at (" +
          Str(region.x()) + ", " + Str(region.y()) + ") leaves the map");
  return {static_cast<int>(region.x()), static_cast<int>(region.y()),
          static_cast<int>(region.width()), static_cast<int>(region.height())};
}

double ToFieldOfViewAngle(double fov, const MapConfig& config, const std::string& field) {
  if (fov == 0.0) return config.fov;
  Require(fov > 0.0 && fov <= kFullCircle + kFieldOfViewTolerance, StatusCode::INVALID_ARGUMENT,
          field + " must be in (0, 2 pi] radians");
  return IsFullCircle(fov) ? kFullCircle : fov;
}

FieldOfViewRequest ToFieldOfView(const v1::FieldOfView& fov, bool present, const MapConfig& config,
                                 const std::string& field) {
  FieldOfViewRequest out;
  out.fov = present ? ToFieldOfViewAngle(fov.fov(), config, field + ".fov") : config.fov;
  if (present && fov.heading_case() == v1::FieldOfView::kHeadingRad) {
    Require(std::isfinite(fov.heading_rad()), StatusCode::INVALID_ARGUMENT,
            field + ".heading_rad must be finite");
    Require(out.fov < kFullCircle, StatusCode::INVALID_ARGUMENT,
            field + ".heading_rad needs a field of view below 2 pi");
    out.heading = fov.heading_rad();
  }
  return out;
}

ViewpointQuery ToViewpointQuery(const v1::GetViewpointsRequest& request,
                                const GridGeometry& geometry, const ServerLimits& limits) {
  Require(request.k() >= 1 && request.k() <= limits.max_viewpoints, StatusCode::INVALID_ARGUMENT,
          "k must be in 1.." + Str(limits.max_viewpoints));
  // Refused up front, with a way out, rather than failing in gRPC's send with its own words.
  const std::uint64_t reply_bytes = std::uint64_t{request.k()} * kMaxViewpointBytes;
  Require(reply_bytes + ServerLimits::kReplyOverheadBytes <= limits.max_message_bytes,
          StatusCode::RESOURCE_EXHAUSTED,
          "k = " + Str(request.k()) + " viewpoints may take up to " + Str(reply_bytes) +
              " bytes, over this server's message limit of " + Str(limits.max_message_bytes) +
              " bytes: ask for a smaller k, or raise the server's --max-message-bytes");
  Require(std::isfinite(request.min_separation_m()) && request.min_separation_m() >= 0.0,
          StatusCode::INVALID_ARGUMENT, "min_separation_m must be a non-negative number");
  Require(std::isfinite(request.clearance_m()) && request.clearance_m() >= 0.0,
          StatusCode::INVALID_ARGUMENT, "clearance_m must be a non-negative number");
  ViewpointQuery query;
  query.k = static_cast<int>(request.k());
  query.min_separation_m = request.min_separation_m();
  query.candidates.clearance_m = request.clearance_m();
  query.candidates.require_known_free = !request.any_cell();
  if (request.has_region()) {
    query.candidates.region = ToRegion(request.region(), true, geometry, "region");
  }
  if (!request.mask().empty()) {
    Require(request.mask().size() == geometry.CellCount(), StatusCode::INVALID_ARGUMENT,
            "mask has " + Str(request.mask().size()) + " bytes, expected one per cell (" +
                Str(geometry.CellCount()) + ")");
    query.candidates.mask.assign(request.mask().begin(), request.mask().end());
  }
  return query;
}

void RequirePoseCount(int count, const ServerLimits& limits, const std::string& field) {
  Require(static_cast<std::size_t>(count) <= limits.max_poses, StatusCode::INVALID_ARGUMENT,
          field + ": " + std::to_string(count) + " poses exceed the limit of " +
              std::to_string(limits.max_poses));
}

void RequireTraceWork(std::uint64_t scans, int beams_in_view, const GridGeometry& geometry,
                      const ServerLimits& limits, const std::string& fewer) {
  const std::uint64_t ray_cells = static_cast<std::uint64_t>(geometry.width) + geometry.height;
  const std::uint64_t work = scans * static_cast<std::uint64_t>(beams_in_view) * ray_cells;
  Require(work <= limits.max_pose_work, StatusCode::RESOURCE_EXHAUSTED,
          std::to_string(scans) + " scans of " + std::to_string(beams_in_view) +
              " beams each may trace up to " + std::to_string(work) +
              " cells, over this server's limit of " + std::to_string(limits.max_pose_work) +
              " (--max-pose-work): send fewer " + fewer);
}

std::vector<ClaimedPose> ToClaims(const v1::GetViewpointsRequest& request,
                                  const ServerLimits& limits) {
  RequirePoseCount(request.claimed_size(), limits, "claimed");
  std::vector<ClaimedPose> claims;
  for (int i = 0; i < request.claimed_size(); ++i) {
    const v1::Pose& p = request.claimed(i);
    Require(std::isfinite(p.x()) && std::isfinite(p.y()) &&
                (!p.has_heading() || std::isfinite(p.heading())),
            StatusCode::INVALID_ARGUMENT, "claimed[" + std::to_string(i) + "] is not finite");
    ClaimedPose claim{{p.x(), p.y()}, std::nullopt};
    if (p.has_heading()) claim.heading = p.heading();
    claims.push_back(claim);
  }
  return claims;
}

void FillViewpoint(const Viewpoint& v, v1::Viewpoint* out) {
  out->set_x(v.world.x);
  out->set_y(v.world.y);
  if (v.heading) out->set_heading(*v.heading);
  out->set_mi(v.mi);
  out->set_cell_x(static_cast<std::uint32_t>(v.cell_x));
  out->set_cell_y(static_cast<std::uint32_t>(v.cell_y));
}

std::vector<float> Crop(std::span<const float> full, int width, const CellRect& r) {
  std::vector<float> out;
  out.reserve(static_cast<std::size_t>(r.width) * r.height);
  for (int y = r.y; y < r.y + r.height; ++y) {
    const auto row = full.begin() + static_cast<std::ptrdiff_t>(y) * width;
    out.insert(out.end(), row + r.x, row + r.x + r.width);
  }
  return out;
}

}  // namespace fcmi::server
