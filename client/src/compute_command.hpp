#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "fcmi/params.hpp"
#include "map_options.hpp"

namespace fcmi::cli {

struct ComputeArgs {
  std::string input;
  MiParams params;
  std::string semantics = "cell";
  int threads = 0;
  std::string precision = "f32";
  int rays_per_cell = 2;
  std::string out;
  std::string png;
  int top = 5;
  double min_separation_cells = 10.0;  // the default, in cells of the loaded map
  double min_separation_m = 0.0;
  double clearance_m = 0.0;
  std::string candidates = "free";
  bool conditioned = false;
  double fov_deg = 360.0;
  double heading_deg = 0.0;
  int heading_step = 1;
  std::string best_heading_out;
  bool json = false;
};

// `fcmi compute INPUT [options]`: the MI surface of a map file, offline.
class ComputeCommand {
 public:
  explicit ComputeCommand(CLI::App& parent);

  [[nodiscard]] bool selected() const { return app_->parsed(); }
  // Throws on bad input; the caller turns exceptions into an exit status.
  [[nodiscard]] int Run() const;

 private:
  void AddOptions();

  CLI::App* app_;
  ComputeArgs args_;
  MapPlacementOptions placement_;  // --resolution, --origin
  CLI::Option* separation_option_ = nullptr;
  CLI::Option* heading_option_ = nullptr;
};

}  // namespace fcmi::cli
