#include "compute_command.hpp"

#include <chrono>
#include <cstdio>
#include <vector>

#include "fcmi/io/heatmap.hpp"
#include "fcmi/io/map_io.hpp"
#include "fcmi/io/npy.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/thread_pool.hpp"
#include "fcmi/viewpoints.hpp"
#include "progress_bar.hpp"
#include "report.hpp"
#include "validators.hpp"

namespace fcmi::cli {

namespace {

struct ComputedSurface {
  Surface<float> surface;  // what is written and ranked
  SurfaceStats stats;      // from the surface in the precision it was computed in
  double seconds = 0.0;
};

OccupancyGrid LoadInput(const ComputeArgs& args, bool resolution_given) {
  io::MapLoadOptions options;
  if (resolution_given) {
    options.resolution_override = args.resolution;
  }
  return io::LoadMap(args.input, options);
}

MiParams ParamsFrom(const ComputeArgs& args) {
  MiParams params = args.params;
  params.semantics = args.semantics == "metre" ? Semantics::kPerMetre : Semantics::kPerCell;
  Validate(params);
  return params;
}

Surface<float> ToFloat(const Surface<double>& surface) {
  return {surface.geometry, std::vector<float>(surface.mi.begin(), surface.mi.end())};
}

ComputedSurface Compute(const OccupancyGrid& grid, const MiParams& params,
                        const ComputeArgs& args) {
  ProgressBar bar;
  SurfaceOptions options;
  options.threads = args.threads;
  options.rays_per_cell = args.rays_per_cell;
  if (bar.enabled()) {
    options.progress = [&bar](double fraction) { bar.Update(fraction); };
  }
  ComputedSurface result;
  const auto start = std::chrono::steady_clock::now();
  if (args.precision == "f64") {
    const Surface<double> surface = ComputeSurfaceF64(grid, params, options);
    result.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    result.stats = ComputeStats(surface.mi);
    result.surface = ToFloat(surface);
  } else {
    result.surface = ComputeSurface(grid, params, options);
    result.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    result.stats = ComputeStats(result.surface.mi);
  }
  bar.Finish();
  return result;
}

int ThreadsUsed(int requested) { return requested > 0 ? requested : DefaultThreadCount(); }

std::string HeatmapTitle(Semantics semantics) {
  return semantics == Semantics::kPerMetre ? "MI (metres)" : "MI (cells)";
}

void WriteOutputs(const ComputeArgs& args, const OccupancyGrid& grid, const MiParams& params,
                  const ComputedSurface& computed, const std::vector<Viewpoint>& top) {
  if (!args.out.empty()) {
    io::WriteNpy(args.out, computed.surface.mi, grid.height(), grid.width());
  }
  if (!args.png.empty()) {
    io::HeatmapOptions options;
    options.title = HeatmapTitle(params.semantics);
    io::WriteHeatmapPng(args.png, computed.surface, grid, top, options);
  }
}

}  // namespace

ComputeCommand::ComputeCommand(CLI::App& parent)
    : app_(parent.add_subcommand("compute", "Compute the MI surface of a map file")) {
  AddOptions();
}

void ComputeCommand::AddOptions() {
  app_->add_option("input", args_.input,
                   "Map: a map_server .yaml/.yml file or a 2-D float .npy array of occupancy "
                   "probabilities (NaN = unknown)")
      ->required();
  app_->add_option("--beams", args_.params.beams, "Beams per 360 degree scan")
      ->check(ClosedRange(1, 100000))
      ->capture_default_str();
  app_->add_option("--ln-lambda", args_.params.ln_lambda,
                   "ln of the sensor's noise rate Lambda (default 100 ln 2)")
      ->check(OpenClosedRange(0.0, 700.0))
      ->capture_default_str();
  app_->add_option("--unknown-prior", args_.params.p_unknown,
                   "Occupancy probability given to unknown cells")
      ->check(ClosedRange(0.0, 1.0))
      ->capture_default_str();
  app_->add_option("--semantics", args_.semantics,
                   "Whether a cell's probability is per cell or per metre of beam")
      ->check(CLI::IsMember({"cell", "metre"}))
      ->capture_default_str();
  app_->add_option("--threads", args_.threads, "Worker threads; 0 uses every core")
      ->check(ClosedRange(0, 4096))
      ->capture_default_str();
  app_->add_option("--precision", args_.precision, "Arithmetic of the computation")
      ->check(CLI::IsMember({"f32", "f64"}))
      ->capture_default_str();
  app_->add_option("--rays-per-cell", args_.rays_per_cell,
                   "Parallel rays per cell width at each angle")
      ->check(ClosedRange(1, 8))
      ->capture_default_str();
  resolution_option_ = app_->add_option(
      "--resolution", args_.resolution,
      "Metres per cell: sets it for .npy input (default 1), overrides a YAML file's value");
  resolution_option_->check(Positive());
  app_->add_option("--out", args_.out,
                   "Write the surface as a float32 .npy array, shape (height, width), "
                   "element [y][x] for cell (x, y)");
  app_->add_option("--png", args_.png, "Write a heatmap picture of the surface as a PNG");
  app_->add_option("--top", args_.top, "Print the K best viewpoints (0 for none)")
      ->check(ClosedRange(0, 100000))
      ->capture_default_str();
  separation_option_ =
      app_->add_option("--min-separation", args_.min_separation_m,
                       "Least distance in metres between listed viewpoints (default 10 cells)");
  separation_option_->check(AtLeast(0.0));
  app_->add_flag("--json", args_.json, "Print the summary as JSON on stdout");
}

int ComputeCommand::Run() const {
  const OccupancyGrid grid = LoadInput(args_, resolution_option_->count() > 0);
  const MiParams params = ParamsFrom(args_);
  const ComputedSurface computed = Compute(grid, params, args_);
  const double separation = separation_option_->count() > 0
                                ? args_.min_separation_m
                                : args_.min_separation_cells * grid.geometry().resolution;
  const std::vector<Viewpoint> top = TopViewpoints(computed.surface, grid, args_.top, separation);
  WriteOutputs(args_, grid, params, computed, top);

  ComputeReport report;
  report.input = args_.input;
  report.geometry = grid.geometry();
  report.params = params;
  report.precision = args_.precision;
  report.threads = ThreadsUsed(args_.threads);
  report.rays_per_cell = args_.rays_per_cell;
  report.simd = ActiveSimdTarget();
  report.seconds = computed.seconds;
  report.stats = computed.stats;
  report.min_separation_m = separation;
  report.top = top;
  report.surface_path = args_.out;
  report.heatmap_path = args_.png;
  const std::string text = args_.json ? FormatJson(report) : FormatSummary(report);
  std::fputs(text.c_str(), stdout);
  return 0;
}

}  // namespace fcmi::cli
