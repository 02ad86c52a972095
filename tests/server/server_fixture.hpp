#pragma once

// An in-process fcmi-server on 127.0.0.1 with an ephemeral port, and a stub to call it.

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <random>
#include <string>

#include "fcmi/grid.hpp"
#include "fcmi/v1/fcmi.grpc.pb.h"
#include "fcmi_server.hpp"

namespace fcmi::server::testing {

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override { Start(); }
  void TearDown() override {
    stub_.reset();
    server_.reset();
    if (!data_dir_.empty()) std::filesystem::remove_all(data_dir_);
  }

  // (Re)starts the server; with a data directory the store persists across restarts.
  void Start() {
    stub_.reset();
    server_.reset();
    options_.listen_address = "127.0.0.1:0";
    options_.worker_threads = 2;
    options_.in_memory = data_dir_.empty();
    options_.data_dir = data_dir_;
    server_ = std::make_unique<FcmiServer>(options_);
    channel_ = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->port()),
                                   grpc::InsecureChannelCredentials());
    stub_ = v1::Fcmi::NewStub(channel_);
  }

  // A data directory of the test's own, removed at its end; Start uses it.
  void UseFreshDataDir() {
    data_dir_ = (std::filesystem::temp_directory_path() /
                 ("fcmi-server-test-" + std::to_string(std::random_device{}())))
                    .string();
  }
  void UseStore() {
    UseFreshDataDir();
    Start();
  }

  static v1::CreateMapRequest MapRequest(const std::string& id, const OccupancyGrid& grid,
                                         std::uint32_t beams = 64) {
    v1::CreateMapRequest request;
    request.set_map_id(id);
    auto* g = request.mutable_geometry();
    g->set_width(static_cast<std::uint32_t>(grid.width()));
    g->set_height(static_cast<std::uint32_t>(grid.height()));
    g->set_resolution(grid.geometry().resolution);
    for (const float v : grid.cells()) request.mutable_cells()->mutable_occupancy()->add_values(v);
    request.mutable_settings()->mutable_sensor()->set_beams(beams);
    return request;
  }

  // A map of unknown cells (no cells sent), 0.05 m per cell.
  static v1::CreateMapRequest UnknownMapRequest(const std::string& id, std::uint32_t width,
                                                std::uint32_t height, std::uint32_t beams) {
    v1::CreateMapRequest request;
    request.set_map_id(id);
    request.mutable_geometry()->set_width(width);
    request.mutable_geometry()->set_height(height);
    request.mutable_geometry()->set_resolution(0.05);
    request.mutable_settings()->mutable_sensor()->set_beams(beams);
    return request;
  }

  grpc::Status Create(const v1::CreateMapRequest& request, v1::MapInfo* info = nullptr) {
    grpc::ClientContext context;
    v1::MapInfo reply;
    const grpc::Status status = stub_->CreateMap(&context, request, &reply);
    if (info != nullptr) *info = reply;
    return status;
  }

  grpc::Status Delete(const std::string& id) {
    grpc::ClientContext context;
    v1::DeleteMapRequest request;
    request.set_map_id(id);
    v1::DeleteMapResponse reply;
    return stub_->DeleteMap(&context, request, &reply);
  }

  grpc::Status GetMap(const v1::GetMapRequest& request, v1::GetMapResponse* reply) {
    grpc::ClientContext context;
    return stub_->GetMap(&context, request, reply);
  }

  ServerOptions options_;
  std::string data_dir_;
  std::unique_ptr<FcmiServer> server_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Fcmi::Stub> stub_;
};

}  // namespace fcmi::server::testing
