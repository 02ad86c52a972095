#include "compute_command.hpp"

#include <chrono>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "angles.hpp"
#include "fcmi/io/heatmap.hpp"
#include "fcmi/io/map_io.hpp"
#include "fcmi/io/npy.hpp"
#include "fcmi/io/output_files.hpp"
#include "fcmi/map_state.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/thread_pool.hpp"
#include "fcmi/viewpoints.hpp"
#include "named_outputs.hpp"
#include "progress_bar.hpp"
#include "report.hpp"
#include "validators.hpp"

namespace fcmi::cli {

namespace {

struct ComputedSurface {
  Surface<float> surface;  // what is written and ranked
  SurfaceStats stats;      // from the surface in the precision it was computed in
  double seconds = 0.0;
  std::optional<BestHeadingSurface> best_heading;  // with a limited field of view and no heading
  std::optional<MapState> state;                   // for conditioned 360 degree selection
};

using Output = NamedOutput;

// Every output can be written, and no two of them, nor an output and an input, are one file.
std::vector<Output> ResolveOutputs(const ComputeArgs& args) {
  return ResolveNamedOutputs(
      {{"--out", &args.out}, {"--best-heading-out", &args.best_heading_out}, {"--png", &args.png}});
}

OccupancyGrid LoadInput(const ComputeArgs& args, const io::MapLoadOptions& options,
                        const std::vector<Output>& outputs) {
  CheckNotInput(outputs, args.input, "the input map");
  if (!outputs.empty() && io::IsMapYaml(args.input)) {
    std::filesystem::path image;
    try {
      image = io::ReadMapYaml(args.input).image;
    } catch (const io::MapError&) {
      // LoadMap reports it.
    }
    if (!image.empty()) CheckNotInput(outputs, image, "the map image");
  }
  return io::LoadMap(args.input, options);
}

MiParams ParamsFrom(const ComputeArgs& args) {
  MiParams params = args.params;
  params.semantics = args.semantics == "metre" ? Semantics::kPerMetre : Semantics::kPerCell;
  Validate(params);
  return params;
}

bool LimitedFieldOfView(const ComputeArgs& args) { return args.fov_deg < 360.0; }

// Combinations the options cannot express, reported as usage errors.
void CheckCombinations(const ComputeArgs& args, bool heading_given) {
  const bool limited = LimitedFieldOfView(args);
  if (heading_given && !limited) throw UsageError("--heading needs --fov below 360");
  if (heading_given && args.conditioned) {
    throw UsageError("--conditioned picks each viewpoint's heading; leave out --heading");
  }
  if (!args.best_heading_out.empty() && (!limited || heading_given)) {
    throw UsageError("--best-heading-out needs --fov below 360 and no --heading");
  }
  if (limited && args.precision == "f64") {
    throw UsageError("--precision f64 applies to 360 degree surfaces only");
  }
}

int HeadingIndex(const ComputeArgs& args, const OccupancyGrid& grid) {
  return NearestHeadingIndex(args.params.beams,
                             GridHeading(grid.geometry(), args.heading_deg * kRadiansPerDegree));
}

// The world heading (radians) of the beam a fixed-heading surface is computed for.
double BeamWorldHeading(const ComputeArgs& args, const OccupancyGrid& grid) {
  return WorldHeading(grid.geometry(), BeamHeading(HeadingIndex(args, grid), args.params.beams));
}

ComputedSurface Compute(const OccupancyGrid& grid, const MiParams& params, const ComputeArgs& args,
                        bool heading_given) {
  ProgressBar bar;
  SurfaceOptions options;
  options.threads = args.threads;
  options.rays_per_cell = args.rays_per_cell;
  if (bar.enabled()) {
    options.progress = [&bar](double fraction) { bar.Update(fraction); };
  }
  ComputedSurface result;
  const auto start = std::chrono::steady_clock::now();
  const double fov = args.fov_deg * kRadiansPerDegree;
  if (LimitedFieldOfView(args) && heading_given) {
    result.surface = ComputeHeadingSurface(grid, params, fov, HeadingIndex(args, grid), options);
  } else if (LimitedFieldOfView(args)) {
    result.best_heading = ComputeBestHeading(grid, params, fov, args.heading_step, options);
    result.surface = {grid.geometry(), result.best_heading->mi};
  } else if (args.conditioned) {
    // Conditioned selection keeps the surface current in double between picks.
    MapStateOptions state_options;
    state_options.threads = args.threads;
    state_options.rays_per_cell = args.rays_per_cell;
    result.state.emplace(grid, params, state_options);
    result.surface = ToFloatSurface(result.state->surface());
  } else if (args.precision == "f64") {
    result.surface = ToFloatSurface(ComputeSurfaceF64(grid, params, options));
  } else {
    result.surface = ComputeSurface(grid, params, options);
  }
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result.stats =
      result.state ? ComputeStats(result.state->surface().mi) : ComputeStats(result.surface.mi);
  bar.Finish();
  return result;
}

std::vector<Viewpoint> PickViewpoints(const ComputeArgs& args, const OccupancyGrid& grid,
                                      const MiParams& params, const ComputedSurface& computed,
                                      double separation, bool heading_given) {
  ViewpointQuery query;
  query.k = args.top;
  query.min_separation_m = separation;
  query.candidates.require_known_free = args.candidates == "free";
  query.candidates.clearance_m = args.clearance_m;
  if (args.top == 0) return {};
  if (args.conditioned) {
    FleetOptions fleet;
    fleet.fov = LimitedFieldOfView(args) ? args.fov_deg * kRadiansPerDegree : kFullCircle;
    fleet.heading_step = args.heading_step;
    fleet.rays_per_cell = args.rays_per_cell;
    std::optional<ThreadPool> pool;
    if (LimitedFieldOfView(args)) fleet.pool = &pool.emplace(args.threads);
    return computed.state ? ConditionedViewpoints(*computed.state, query, fleet)
                          : ConditionedViewpoints(grid, params, query, fleet);
  }
  if (computed.best_heading) return TopViewpoints(*computed.best_heading, grid, query);
  std::vector<Viewpoint> top = TopViewpoints(computed.surface, grid, query);
  if (heading_given) {
    const double heading = BeamWorldHeading(args, grid);
    for (Viewpoint& v : top) v.heading = heading;
  }
  return top;
}

int ThreadsUsed(int requested) { return requested > 0 ? requested : DefaultThreadCount(); }

std::string HeatmapTitle(Semantics semantics) {
  // Lengths are in cells under either semantics; only the rates are read per metre.
  return semantics == Semantics::kPerMetre ? "MI (nat-cells, p per metre)" : "MI (nat-cells)";
}

io::HeatmapOptions HeatmapOptionsFor(const MiParams& params) {
  io::HeatmapOptions options;
  options.title = HeatmapTitle(params.semantics);
  return options;
}

// All outputs or none: each is staged beside its target, and only when every one has been
// written are they renamed into place.
void WriteOutputs(const std::vector<Output>& outputs, const OccupancyGrid& grid,
                  const MiParams& params, const ComputedSurface& computed,
                  const std::vector<Viewpoint>& top) {
  io::OutputSet staged;
  for (const Output& output : outputs) {
    const std::string_view option = output.option;
    std::string bytes;
    if (option == "--out") {
      bytes = io::EncodeNpy(computed.surface.mi, grid.height(), grid.width());
    } else if (option == "--best-heading-out") {
      bytes = io::EncodeNpy(computed.best_heading->WorldHeadings(), grid.height(), grid.width());
    } else {
      bytes =
          io::EncodePng(io::RenderHeatmap(computed.surface, grid, top, HeatmapOptionsFor(params)));
    }
    staged.Stage(output.target, std::move(bytes));
  }
  staged.Commit();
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
  app_->add_option("--threads", args_.threads,
                   "Worker threads; 0 uses every CPU this process may use")
      ->check(ClosedRange(0, 4096))
      ->capture_default_str();
  app_->add_option("--precision", args_.precision, "Arithmetic of the computation")
      ->check(CLI::IsMember({"f32", "f64"}))
      ->capture_default_str();
  app_->add_option("--rays-per-cell", args_.rays_per_cell,
                   "Parallel rays per cell width at each angle")
      ->check(ClosedRange(1, 8))
      ->capture_default_str();
  placement_.Add(*app_);
  app_->add_option("--out", args_.out,
                   "Write the surface as a float32 .npy array, shape (height, width), "
                   "element [y][x] for cell (x, y); '-' or /dev/stdout for standard output");
  app_->add_option("--png", args_.png,
                   "Write a heatmap picture of the surface as a PNG ('-' for standard output)");
  app_->add_option("--top", args_.top, "Print the K best viewpoints (0 for none)")
      ->check(ClosedRange(0, 100000))
      ->capture_default_str();
  separation_option_ =
      app_->add_option("--min-separation", args_.min_separation_m,
                       "Least distance in metres between listed viewpoints (default 10 cells)");
  separation_option_->check(AtLeast(0.0));
  app_->add_option("--clearance", args_.clearance_m,
                   "Least distance in metres from a viewpoint to an occupied or unknown cell "
                   "or the map's edge")
      ->check(AtLeast(0.0))
      ->capture_default_str();
  app_->add_option("--candidates", args_.candidates,
                   "Cells a viewpoint may be in: 'free' (known free, occupancy below 0.25) or "
                   "'any'")
      ->check(CLI::IsMember({"free", "any"}))
      ->capture_default_str();
  app_->add_flag("--conditioned", args_.conditioned,
                 "Pick the viewpoints for a fleet: each pick is conditioned on the scans of "
                 "the picks before it, so they do not repeat one another's information");
  app_->add_option("--fov", args_.fov_deg,
                   "Sensor field of view in degrees; below 360 the surface is each cell's best "
                   "heading, or the --heading one")
      ->check(OpenClosedRange(0.0, 360.0))
      ->capture_default_str();
  heading_option_ = app_->add_option(
      "--heading", args_.heading_deg,
      "Sensor heading in degrees, world frame, counter-clockwise from +x (rounded to the beam "
      "spacing); needs --fov");
  heading_option_->check(ClosedRange(-360.0, 360.0));
  app_->add_option("--heading-step", args_.heading_step,
                   "Beams between the headings tried for the best heading")
      ->check(ClosedRange(1, 100000))
      ->capture_default_str();
  app_->add_option("--best-heading-out", args_.best_heading_out,
                   "Write each cell's best heading (radians, world frame) as a float32 .npy "
                   "array; needs --fov below 360");
  app_->add_flag("--json", args_.json,
                 "Print the summary as JSON on stdout (on stderr when an output is stdout)");
}

int ComputeCommand::Run() const {
  const bool heading_given = heading_option_->count() > 0;
  CheckCombinations(args_, heading_given);
  if (args_.heading_step > args_.params.beams) {
    throw UsageError("--heading-step must not exceed --beams");
  }
  const io::MapLoadOptions load = placement_.LoadOptions();
  const std::vector<Output> outputs = ResolveOutputs(args_);
  const OccupancyGrid grid = LoadInput(args_, load, outputs);
  const MiParams params = ParamsFrom(args_);
  // A map too large to draw fails before the compute and before --out is written.
  if (!args_.png.empty())
    (void)io::ComputeHeatmapLayout(grid.geometry(), HeatmapOptionsFor(params));
  const ComputedSurface computed = Compute(grid, params, args_, heading_given);
  const double separation = separation_option_->count() > 0
                                ? args_.min_separation_m
                                : args_.min_separation_cells * grid.geometry().resolution;
  const std::vector<Viewpoint> top =
      PickViewpoints(args_, grid, params, computed, separation, heading_given);
  WriteOutputs(outputs, grid, params, computed, top);

  ComputeReport report;
  report.input = args_.input;
  report.geometry = grid.geometry();
  report.params = params;
  // The conditioned 360 degree selection keeps its surface in double whatever was asked.
  report.precision =
      args_.conditioned && !LimitedFieldOfView(args_) ? std::string("f64") : args_.precision;
  report.threads = ThreadsUsed(args_.threads);
  report.rays_per_cell = args_.rays_per_cell;
  report.simd = ActiveSimdTarget();
  report.seconds = computed.seconds;
  report.stats = computed.stats;
  report.min_separation_m = separation;
  report.clearance_m = args_.clearance_m;
  report.conditioned = args_.conditioned;
  report.fov_deg = args_.fov_deg;
  if (heading_given) {
    report.heading_deg = BeamWorldHeading(args_, grid) * kDegreesPerRadian;
    report.requested_heading_deg = args_.heading_deg;
  }
  report.best_heading_path = args_.best_heading_out;
  report.top = top;
  report.top_requested = args_.top;
  report.candidates = args_.candidates;
  report.surface_path = args_.out;
  report.heatmap_path = args_.png;
  const std::string text = args_.json ? FormatJson(report) : FormatSummary(report);
  PrintSummary(outputs, text);
  return 0;
}

}  // namespace fcmi::cli
