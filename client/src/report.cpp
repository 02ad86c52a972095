#include "report.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>

#include "angles.hpp"
#include "fcmi/viewpoints.hpp"
#include "json_writer.hpp"

namespace fcmi::cli {

namespace {

// printf into a std::string; the summary is a handful of lines.
[[gnu::format(printf, 2, 3)]] void Append(std::string& out, const char* format, ...) {
  va_list args;
  va_start(args, format);
  va_list measure;
  va_copy(measure, args);
  const int length = std::vsnprintf(nullptr, 0, format, measure);
  va_end(measure);
  if (length > 0) {
    // Sized to the line: a path can be thousands of bytes long.
    const std::size_t at = out.size();
    out.resize(at + static_cast<std::size_t>(length) + 1);
    std::vsnprintf(out.data() + at, static_cast<std::size_t>(length) + 1, format, args);
    out.resize(at + static_cast<std::size_t>(length));
  }
  va_end(args);
}

// Why fewer viewpoints than asked for were listed: every candidate cell was used, too close to
// one listed, or expects no information (no candidate at all when none was listed).
void AppendShortfall(std::string& out, const ComputeReport& report) {
  const std::string cells =
      report.candidates == "free" ? "known free cell (occupancy below 0.25)" : "cell";
  if (report.top.empty()) {
    Append(out,
           "\nno viewpoint: no %s expects information (MI of at least %g) and is at least "
           "%g m (--clearance) from every occupied or unknown cell and the map's edge\n",
           cells.c_str(), kLeastViewpointMi, report.clearance_m);
  } else {
    Append(out,
           "only %zu of %d viewpoints: no other %s with MI of at least %g and %g m clearance is at "
           "least %g m (--min-separation) from those listed\n",
           report.top.size(), report.top_requested, cells.c_str(), kLeastViewpointMi,
           report.clearance_m, report.min_separation_m);
  }
}

void AppendTopTable(std::string& out, const ComputeReport& report) {
  Append(out, "\ntop %zu viewpoints (at least %g m apart, %g m clearance%s)\n", report.top.size(),
         report.min_separation_m, report.clearance_m,
         report.conditioned ? ", each conditioned on those before" : "");
  const bool headings = std::any_of(report.top.begin(), report.top.end(),
                                    [](const Viewpoint& v) { return v.heading.has_value(); });
  Append(out, "%4s  %12s  %12s  %12s", "rank", "x (m)", "y (m)", "MI");
  Append(out, headings ? "  %12s\n" : "\n", "heading (deg)");
  for (std::size_t i = 0; i < report.top.size(); ++i) {
    const Viewpoint& v = report.top[i];
    Append(out, "%4zu  %12.3f  %12.3f  %12.4g", i + 1, v.world.x, v.world.y, v.mi);
    if (headings) {
      Append(out, "  %12.1f\n", v.heading.value_or(0.0) * kDegreesPerRadian);
    } else {
      Append(out, "\n");
    }
  }
}

void WriteTopJson(JsonWriter& json, const ComputeReport& report) {
  json.BeginArray("top");
  for (std::size_t i = 0; i < report.top.size(); ++i) {
    const Viewpoint& v = report.top[i];
    json.BeginObject();
    json.Integer("rank", static_cast<long long>(i) + 1);
    json.Integer("cell_x", v.cell_x);
    json.Integer("cell_y", v.cell_y);
    json.Number("x", v.world.x);
    json.Number("y", v.world.y);
    json.Number("mi", v.mi);
    if (v.heading) {
      json.Number("heading", *v.heading);
    } else {
      json.Null("heading");
    }
    json.EndObject();
  }
  json.EndArray();
}

void PathOrNull(JsonWriter& json, std::string_view key, const std::string& path) {
  if (path.empty()) {
    json.Null(key);
  } else {
    json.String(key, path);
  }
}

}  // namespace

template <typename T>
SurfaceStats ComputeStats(const std::vector<T>& values) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  double sum = 0.0;
  std::size_t count = 0;
  for (const T value : values) {
    const auto v = static_cast<double>(value);
    if (std::isfinite(v)) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
      sum += v;
      ++count;
    }
  }
  if (count == 0) {
    return {};
  }
  return {lo, hi, sum / static_cast<double>(count)};
}

template SurfaceStats ComputeStats(const std::vector<float>&);
template SurfaceStats ComputeStats(const std::vector<double>&);

const char* SemanticsName(Semantics semantics) {
  return semantics == Semantics::kPerMetre ? "metre" : "cell";
}

std::string FormatSummary(const ComputeReport& report) {
  const GridGeometry& g = report.geometry;
  std::string out;
  Append(out, "map       %s: %d x %d cells, %g m/cell\n", report.input.c_str(), g.width, g.height,
         g.resolution);
  Append(out, "params    %d beams, ln lambda %g, unknown prior %g, %s semantics\n",
         report.params.beams, report.params.ln_lambda, report.params.p_unknown,
         SemanticsName(report.params.semantics));
  Append(out, "compute   %.3f s, %s, %d threads, %d rays/cell, SIMD %s\n", report.seconds,
         report.precision.c_str(), report.threads, report.rays_per_cell, report.simd.c_str());
  if (report.fov_deg >= 360.0) {
    Append(out, "sensor    360 deg\n");
  } else if (report.heading_deg) {
    Append(out, "sensor    %g deg field of view, heading %g deg", report.fov_deg,
           *report.heading_deg);
    const double requested = report.requested_heading_deg.value_or(*report.heading_deg);
    if (std::abs(std::remainder(requested - *report.heading_deg, 360.0)) > 1e-9) {
      Append(out, " (the beam nearest the requested %g deg)", requested);
    }
    Append(out, "\n");
  } else {
    Append(out, "sensor    %g deg field of view, best heading per cell\n", report.fov_deg);
  }
  Append(out, "MI        max %.6g, mean %.6g, min %.6g\n", report.stats.max, report.stats.mean,
         report.stats.min);
  if (!report.surface_path.empty()) {
    Append(out, "wrote     %s\n", report.surface_path.c_str());
  }
  for (const std::string* path : {&report.heatmap_path, &report.best_heading_path}) {
    if (!path->empty()) Append(out, "wrote     %s\n", path->c_str());
  }
  if (!report.top.empty()) {
    AppendTopTable(out, report);
  }
  if (static_cast<int>(report.top.size()) < report.top_requested) {
    AppendShortfall(out, report);
  }
  return out;
}

std::string FormatJson(const ComputeReport& report) {
  const GridGeometry& g = report.geometry;
  JsonWriter json;
  json.BeginObject();
  json.String("input", report.input);
  json.Integer("width", g.width);
  json.Integer("height", g.height);
  json.Number("resolution", g.resolution);
  json.BeginArray("origin");
  json.Number("", g.origin.x);
  json.Number("", g.origin.y);
  json.Number("", g.origin.yaw);
  json.EndArray();
  json.Integer("beams", report.params.beams);
  json.Number("ln_lambda", report.params.ln_lambda);
  json.Number("unknown_prior", report.params.p_unknown);
  json.String("semantics", SemanticsName(report.params.semantics));
  json.String("precision", report.precision);
  json.Integer("threads", report.threads);
  json.Integer("rays_per_cell", report.rays_per_cell);
  json.String("simd", report.simd);
  json.Number("seconds", report.seconds);
  json.Number("max_mi", report.stats.max);
  json.Number("mean_mi", report.stats.mean);
  json.Number("min_mi", report.stats.min);
  json.Number("fov_deg", report.fov_deg);
  if (report.heading_deg) {
    json.Number("heading_deg", *report.heading_deg);
  } else {
    json.Null("heading_deg");
  }
  if (report.requested_heading_deg) {
    json.Number("requested_heading_deg", *report.requested_heading_deg);
  } else {
    json.Null("requested_heading_deg");
  }
  json.Number("min_separation_m", report.min_separation_m);
  json.Number("clearance_m", report.clearance_m);
  json.Bool("conditioned", report.conditioned);
  WriteTopJson(json, report);
  PathOrNull(json, "surface", report.surface_path);
  PathOrNull(json, "heatmap", report.heatmap_path);
  PathOrNull(json, "best_heading", report.best_heading_path);
  json.EndObject();
  return json.str() + "\n";
}

}  // namespace fcmi::cli
