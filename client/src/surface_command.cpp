#include <algorithm>
#include <iomanip>
#include <sstream>
#include <string_view>

#include "angles.hpp"
#include "fcmi/io/heatmap.hpp"
#include "fcmi/io/npy.hpp"
#include "fcmi/io/output_files.hpp"
#include "fcmi/oracle.hpp"
#include "named_outputs.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"
#include "surface_fetch.hpp"
#include "validators.hpp"

namespace fcmi::cli {

namespace {

class SurfaceCommand final : public RemoteCommand {
 public:
  explicit SurfaceCommand(CLI::App& app)
      : RemoteCommand(app, "surface", "Fetch a map's MI surface as .npy and/or PNG") {
    AddMapId();
    app_->add_option("--out", out_, "Write the surface as a float32 .npy (rows of the region)");
    app_->add_option("--png", png_, "Write a heatmap over the map, with colour bar and version");
    app_->add_option("--roi", roi_, "Region of interest x,y,width,height in cells");
    app_->add_option("--fov", fov_deg_, "Field of view in degrees (default: the map's)")
        ->check(OpenClosedRange(0, 360));
    heading_ =
        app_->add_option("--heading", heading_deg_, "A fixed heading in degrees, world frame");
    heading_->check(ClosedRange(-360, 360));
    best_ = app_->add_flag("--best-heading", best_heading_, "Each cell's best heading");
    heading_->excludes(best_);
    best_out_ = app_->add_option("--best-heading-out", best_heading_out_,
                                 "Write each cell's best heading (float32 radians, world frame) "
                                 "as .npy; needs a field of view below 360 degrees");
    heading_->excludes(best_out_);
    app_->add_option("--encoding", encoding_, "float32 or uint16 on the wire")
        ->check(CLI::IsMember({"float32", "uint16"}))
        ->capture_default_str();
    AddConnectionOptions();
  }

  int Run() override {
    Remote remote(remote_);
    v1::GetSurfaceRequest request;
    request.set_map_id(id_);
    if (!roi_.empty()) {
      const std::vector<double> r = ParseNumbers(roi_, 4, 4, "--roi");
      const std::string what = "--roi " + roi_;
      *request.mutable_region() = RegionMessage(
          {static_cast<int>(CellIndex(r[0], what)), static_cast<int>(CellIndex(r[1], what)),
           static_cast<int>(CellIndex(r[2], what)), static_cast<int>(CellIndex(r[3], what))});
    }
    request.set_encoding(encoding_ == "uint16" ? v1::SURFACE_ENCODING_UINT16
                                               : v1::SURFACE_ENCODING_FLOAT32);
    if (fov_deg_ > 0) request.mutable_field_of_view()->set_fov(fov_deg_ * kRadiansPerDegree);
    if (heading_->count() > 0) {
      if (fov_deg_ <= 0) {
        RequireLimitedMapFieldOfView(remote);
      } else if (IsFullCircle(fov_deg_ * kRadiansPerDegree)) {
        throw UsageError("--heading needs a field of view below 360 degrees: lower --fov");
      }
      request.mutable_field_of_view()->set_heading_rad(heading_deg_ * kRadiansPerDegree);
    } else if (best_heading_ || !best_heading_out_.empty()) {
      request.mutable_field_of_view()->set_best_heading(true);
    }
    // Checked before the fetch; written all or none.
    const std::vector<NamedOutput> outputs = ResolveNamedOutputs(
        {{"--out", &out_}, {"--png", &png_}, {"--best-heading-out", &best_heading_out_}});
    const FetchedSurface surface = FetchSurface(remote, request);
    if (!best_heading_out_.empty() && surface.best_heading.empty()) {
      throw UsageError(
          "--best-heading-out: the surface of " + id_ +
          " is a 360 degree one, without headings; give --fov below 360 (nothing was written)");
    }
    io::OutputSet staged;
    for (const NamedOutput& output : outputs) {
      staged.Stage(output.target, Encode(remote, surface, output.option));
    }
    staged.Commit();
    float peak = 0.0F;
    for (const float v : surface.mi) peak = std::max(peak, v);
    PrintSummary(outputs, Summary(surface, peak));
    return kOk;
  }

 private:
  // What is printed once the outputs are written: a line, or --json.
  [[nodiscard]] std::string Summary(const FetchedSurface& surface, float peak) const {
    const CellRect& r = surface.region;
    std::ostringstream text;
    if (remote_.json) {
      text << std::setprecision(9) << "{\n  \"map_id\": \"" << id_
           << "\",\n  \"version\": " << surface.version << ",\n  \"region\": [" << r.x << ", "
           << r.y << ", " << r.width << ", " << r.height << "],\n  \"max_mi\": " << peak << "\n}\n";
      return text.str();
    }
    text << std::setprecision(6) << id_ << " version " << surface.version << ": " << r.width
         << " x " << r.height << " cells at (" << r.x << ", " << r.y << "), max MI " << peak
         << "\n";
    for (const std::string* path : {&out_, &png_, &best_heading_out_}) {
      if (!path->empty()) text << "wrote " << *path << "\n";
    }
    return text.str();
  }

  // --heading without --fov takes the map's field of view: a usage error when that is the
  // whole circle, as for `compute`, not a refusal from the server.
  void RequireLimitedMapFieldOfView(Remote& remote) const {
    const double fov = remote.MapInfoOf(id_).settings().sensor().fov();
    if (fov <= 0 || IsFullCircle(fov)) {
      throw UsageError("--heading needs a field of view below 360 degrees, and map " + id_ +
                       "'s sensor sees all around: give --fov");
    }
  }

  // What the output named by `option` gets.
  std::string Encode(Remote& remote, const FetchedSurface& surface, std::string_view option) const {
    const CellRect& region = surface.region;
    if (option == "--out") return io::EncodeNpy(surface.mi, region.height, region.width);
    if (option == "--best-heading-out") {
      return io::EncodeNpy(surface.best_heading, region.height, region.width);
    }
    return io::EncodePng(RenderSurfaceHeatmap(surface, FetchRegionGrid(remote, id_, region), {}));
  }

  CLI::Option* heading_ = nullptr;
  CLI::Option* best_ = nullptr;
  CLI::Option* best_out_ = nullptr;
  std::string best_heading_out_;
  std::string out_;
  std::string png_;
  std::string roi_;
  double fov_deg_ = 0.0;
  double heading_deg_ = 0.0;
  bool best_heading_ = false;
  std::string encoding_ = "float32";
};

}  // namespace

std::unique_ptr<Command> MakeSurfaceCommand(CLI::App& app) {
  return std::make_unique<SurfaceCommand>(app);
}

}  // namespace fcmi::cli
