#pragma once

// The options that say how a map file is placed in the world, shared by `compute` and `create`.

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "fcmi/io/map_io.hpp"
#include "remote_format.hpp"
#include "validators.hpp"

namespace fcmi::cli {

class MapPlacementOptions {
 public:
  // Adds --resolution and --origin to `app`.
  void Add(CLI::App& app) {
    resolution_ = app.add_option(
        "--resolution", resolution_m_,
        "Metres per cell: sets it for .npy input (default 1), overrides a YAML file's value");
    resolution_->check(Positive());
    app.add_option("--origin", origin_,
                   "World pose X,Y,YAW (metres, metres, radians) of cell (0, 0)'s corner: sets "
                   "it for .npy input (default 0,0,0), overrides a YAML file's origin");
  }

  // The loader's options; throws UsageError for an --origin that is not three finite numbers.
  [[nodiscard]] io::MapLoadOptions LoadOptions() const {
    io::MapLoadOptions options;
    if (resolution_->count() > 0) options.resolution_override = resolution_m_;
    if (!origin_.empty()) {
      const std::vector<double> pose = ParseNumbers(origin_, 3, 3, "--origin");
      options.origin_override = Origin{pose[0], pose[1], pose[2]};
    }
    return options;
  }

 private:
  CLI::Option* resolution_ = nullptr;
  double resolution_m_ = 1.0;
  std::string origin_;
};

}  // namespace fcmi::cli
