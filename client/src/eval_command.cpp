#include <cstdio>

#include "angles.hpp"
#include "json_writer.hpp"
#include "remote.hpp"
#include "remote_commands.hpp"
#include "remote_format.hpp"
#include "validators.hpp"

namespace fcmi::cli {

namespace {

class EvalCommand final : public RemoteCommand {
 public:
  explicit EvalCommand(CLI::App& app)
      : RemoteCommand(app, "eval", "Exact MI of scans from given poses") {
    AddMapId();
    app_->add_option("--pose", poses_, "x,y[,heading in degrees] in world metres; repeatable")
        ->required();
    app_->add_option("--fov", fov_deg_, "Field of view in degrees (default: the map's)")
        ->check(OpenClosedRange(0, 360));
    AddConnectionOptions();
  }
  int Run() override {
    Remote remote(remote_);
    v1::EvaluatePosesRequest request;
    request.set_map_id(id_);
    if (fov_deg_ > 0) request.set_fov(fov_deg_ * kRadiansPerDegree);
    for (const std::string& text : poses_) {
      const std::vector<double> v = ParseNumbers(text, 2, 3, "--pose");
      v1::Pose* pose = request.add_poses();
      pose->set_x(v[0]);
      pose->set_y(v[1]);
      if (v.size() == 3) pose->set_heading(v[2] * kRadiansPerDegree);
    }
    v1::EvaluatePosesResponse reply;
    auto context = remote.Context();
    remote.Check(remote.stub().EvaluatePoses(context.get(), request, &reply), "eval on " + id_);
    // Each value is printed beside its pose: one more or fewer would pair them wrongly.
    if (reply.mi_size() != request.poses_size()) {
      throw RemoteError("eval on " + id_ + ": the server sent " + std::to_string(reply.mi_size()) +
                            " MI values for " + std::to_string(request.poses_size()) + " poses",
                        kFailed);
    }
    if (remote_.json) {
      JsonWriter json;
      json.BeginObject();
      json.String("map_id", id_);
      json.Integer("version", static_cast<long long>(reply.version()));
      json.BeginArray("poses");
      for (int i = 0; i < reply.mi_size(); ++i) {
        json.BeginObject();
        json.Number("x", request.poses(i).x());
        json.Number("y", request.poses(i).y());
        if (request.poses(i).has_heading()) {
          json.Number("heading", request.poses(i).heading());
        } else {
          json.Null("heading");
        }
        json.Number("mi", reply.mi(i));
        json.EndObject();
      }
      json.EndArray();
      json.EndObject();
      std::printf("%s\n", json.str().c_str());
    } else {
      std::printf("version %llu\n%12s  %12s  %13s  %12s\n",
                  static_cast<unsigned long long>(reply.version()), "x (m)", "y (m)",
                  "heading (deg)", "MI");
      for (int i = 0; i < reply.mi_size(); ++i) {
        const v1::Pose& pose = request.poses(i);
        char heading[32] = "-";
        if (pose.has_heading()) {
          std::snprintf(heading, sizeof(heading), "%.1f", pose.heading() * kDegreesPerRadian);
        }
        std::printf("%12.3f  %12.3f  %13s  %12.6g\n", pose.x(), pose.y(), heading, reply.mi(i));
      }
    }
    return kOk;
  }

 private:
  std::vector<std::string> poses_;
  double fov_deg_ = 0.0;
};

}  // namespace

std::unique_ptr<Command> MakeEvalCommand(CLI::App& app) {
  return std::make_unique<EvalCommand>(app);
}

}  // namespace fcmi::cli
